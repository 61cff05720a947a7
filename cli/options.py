"""Parsing of the option values the subcommands share (``NAME=VALUE``, ``x,y,z``)."""

from __future__ import annotations


def parse_assignments(items: list[str] | None, what: str) -> dict[str, float]:
    """``["R=38.1", "a=2pi"]`` -> ``{"R": 38.1, "a": 6.28...}``; values may use ``pi``."""
    from meshmap.cli.numbers import parse_angle

    from meshmap.errors import ParameterError

    out: dict[str, float] = {}
    for item in items or []:
        name, sep, value = item.partition("=")
        name = name.strip()
        if not sep or not name or not value.strip():
            raise ParameterError(f"{what} must look like NAME=VALUE, got {item!r}")
        if name in out:
            raise ParameterError(f"{what} {name} given twice")
        try:
            out[name] = parse_angle(value)
        except ParameterError:
            raise ParameterError(f"{what} {name}: {value!r} is not a number") from None
    return out


def parse_point(text: str | None, what: str) -> list[float] | None:
    """``"1,2,3"`` -> ``[1.0, 2.0, 3.0]``."""
    if text is None:
        return None
    from meshmap.cli.numbers import parse_angle

    from meshmap.errors import ParameterError

    parts = [p for p in text.replace(" ", ",").split(",") if p]
    if len(parts) != 3:
        raise ParameterError(f"{what} must be x,y,z (three numbers), got {text!r}")
    try:
        return [parse_angle(p) for p in parts]
    except ParameterError:
        raise ParameterError(f"{what} must be x,y,z (three numbers), got {text!r}") from None
