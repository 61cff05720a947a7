"""The surface families meshmap knows, each in its standard form with its maps."""

from __future__ import annotations

import importlib

from meshmap.analytic import Shape
from meshmap.errors import UnknownNameError

#: Module names, in the order ``meshmap surfaces`` lists them.
_MODULES = ("plane", "cylinder", "cone", "sphere", "ellipsoid", "paraboloid", "torus",
            "hyperboloid", "hyperboloid_two", "hyperbolic_paraboloid")


def _load() -> dict[str, type[Shape]]:
    out: dict[str, type[Shape]] = {}
    for mod in _MODULES:
        shape = importlib.import_module(f"{__name__}.{mod}").SHAPE
        out[shape.name] = shape
    return out


SURFACES: dict[str, type[Shape]] = _load()


def shape_class(kind: str) -> type[Shape]:
    """The :class:`Shape` class for a surface name, or :class:`UnknownNameError`."""
    try:
        return SURFACES[kind]
    except KeyError:
        known = ", ".join(SURFACES)
        raise UnknownNameError(f"unknown surface {kind!r} (surfaces: {known})") from None
