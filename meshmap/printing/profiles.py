"""Printer profiles: what a printer is (bed, nozzle, filament, feeds, start and end code).

A profile is a TOML file of flat keys (the built-in ones ship in ``profiles/`` beside this
module; ``meshmap printers`` lists them). A user's own file names the keys it changes and
takes the others from ``base`` (a built-in profile, ``generic-marlin`` by default)::

    base = "lulzbot-taz5"
    name = "my-taz"
    filament_diameter = 2.9
    start_gcode = \"\"\"
    G28
    \"\"\"

Every value a profile gives can be overridden on the command line (:mod:`meshmap.cli.gcode_stage`).
Lengths are in millimetres, feeds in millimetres per minute.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
import os
import sys
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from meshmap.errors import InputError, ParameterError, UnknownNameError

__all__ = ["DEFAULT_PRINTER", "MAX_CODE_BYTES", "MAX_FEED", "MAX_LENGTH", "Profile",
           "builtin_names", "check_range", "check_value", "load_profile"]

#: The profile used when none is named.
DEFAULT_PRINTER = "generic-marlin"
#: The largest length any setting may have, in mm (no printer is 10 m wide).
MAX_LENGTH = 10_000.0
#: The largest feed, in mm/min.
MAX_FEED = 1_000_000.0
#: The largest start or end code, in bytes.
MAX_CODE_BYTES = 1_000_000
#: The largest profile file, in bytes.
_MAX_PROFILE_BYTES = 2 * MAX_CODE_BYTES + 100_000

#: Each key of a profile: its kind and the option that overrides it.
KEYS: dict[str, tuple[str, str]] = {
    "bed": ("box", "--bed"),
    "origin": ("point", "--origin"),
    "nozzle_diameter": ("length", "--nozzle-diameter"),
    "filament_diameter": ("length", "--filament-diameter"),
    "line_width": ("length", "--line-width"),
    "layer_height": ("length", "--layer-height"),
    "feed": ("feed", "--feed"),
    "travel_feed": ("feed", "--travel-feed"),
    "z_feed": ("feed", "--z-feed"),
    "retract": ("gap", "--retract"),
    "retract_feed": ("feed", "--retract-feed"),
    "travel_clearance": ("gap", "--travel-clearance"),
    "extrusion": ("extrusion", "--extrusion"),
    "start_gcode": ("code", "--start-gcode"),
    "end_gcode": ("code", "--end-gcode"),
}
_META = ("name", "description", "base")


@dataclass(frozen=True)
class Profile:
    """A printer, as a profile file describes it.

    Attributes
    ----------
    name, description : str
        What the printer is, for people.
    source : str
        ``built in``, or the file the profile was read from.
    bed : (3,) float
        The machine's volume, X, Y and Z, from 0 in each axis (mm).
    origin : (3,) float or None
        Where the model's origin goes in machine coordinates; None: the bed's centre in X and
        Y, 0 in Z.
    nozzle_diameter, filament_diameter, line_width, layer_height : float
        In mm.
    feed, travel_feed, z_feed, retract_feed : float
        Printing, horizontal travel, vertical travel and retraction feeds, in mm/min.
    retract : float
        Filament pulled back before each travel and pushed again after it (mm; 0: none).
    travel_clearance : float
        How far above the highest surface point under a travel the nozzle passes (mm).
    extrusion : str
        ``relative`` (``M83``) or ``absolute`` (``M82``) E values.
    start_gcode, end_gcode : str
        The code before and after the job: heating, homing, parking.
    """

    name: str
    description: str
    source: str
    bed: tuple[float, float, float]
    origin: tuple[float, float, float] | None
    nozzle_diameter: float
    filament_diameter: float
    line_width: float
    layer_height: float
    feed: float
    travel_feed: float
    z_feed: float
    retract: float
    retract_feed: float
    travel_clearance: float
    extrusion: str
    start_gcode: str
    end_gcode: str

    def replace(self, what: str = "", **values: object) -> Profile:
        """The profile with ``values`` (profile keys) changed, each checked; ``what`` says
        where they come from for a message (option names are used when empty)."""
        checked = {key: check_value(key, value, what) for key, value in values.items()}
        return dataclasses.replace(self, **checked)

    def as_dict(self) -> dict:
        """JSON-ready description, the start and end code included."""
        return {f.name: (list(v) if isinstance(v := getattr(self, f.name), tuple) else v)
                for f in dataclasses.fields(self)}


def check_value(key: str, value: object, what: str = "") -> object:
    """``value`` checked as the profile key ``key``: a number, a box, a point or a text.

    Parameters
    ----------
    key : str
        A key of :data:`KEYS`.
    value : object
        The value (numbers may be int or float; a box or point a sequence of three).
    what : str
        Where the value comes from (``printer profile my.toml``), for the message; empty for
        a command-line option, which the message then names.

    Raises
    ------
    ParameterError
        A value of the wrong type, not finite, or out of range.
    """
    kind, option = KEYS[key]
    name = f"{what}: {key}" if what else option
    if kind in ("box", "point"):
        if isinstance(value, (str, bytes)) or not hasattr(value, "__len__") or len(value) != 3:
            raise ParameterError(f"{name} must be three numbers, got {value!r}")
        out = tuple(_number(v, name) for v in value)
        if kind == "box" and not all(0 < v <= MAX_LENGTH for v in out):
            raise ParameterError(f"{name} must be three lengths in (0, {MAX_LENGTH:g}] mm,"
                                 f" got {value!r}")
        if kind == "point" and not all(abs(v) <= MAX_LENGTH for v in out):
            raise ParameterError(f"{name} must be within {MAX_LENGTH:g} mm, got {value!r}")
        return out
    if kind == "extrusion":
        if value not in ("relative", "absolute"):
            raise ParameterError(f"{name} must be relative or absolute, got {value!r}")
        return value
    if kind == "code":
        if not isinstance(value, str):
            raise ParameterError(f"{name} must be text, got {value!r}")
        if len(value.encode("utf-8")) > MAX_CODE_BYTES:
            raise ParameterError(f"{name} is over the limit of {MAX_CODE_BYTES:,} bytes")
        if "\0" in value:
            raise ParameterError(f"{name} holds a NUL character: not G-code")
        return value
    number = _number(value, name)
    if kind == "feed" and not 0 < number <= MAX_FEED:
        raise ParameterError(f"{name} must be a feed in (0, {MAX_FEED:g}] mm/min, got {value!r}")
    if kind == "length" and not 0 < number <= MAX_LENGTH:
        raise ParameterError(f"{name} must be a length in (0, {MAX_LENGTH:g}] mm, got {value!r}")
    if kind == "gap" and not 0 <= number <= MAX_LENGTH:
        raise ParameterError(f"{name} must be a length in [0, {MAX_LENGTH:g}] mm, got {value!r}")
    return number


def check_range(value: object, name: str, low: float, high: float, low_open: bool = True
                ) -> float:
    """``value`` as a finite float in ``(low, high]`` (``[low, high]`` unless ``low_open``),
    or :class:`ParameterError` naming ``name``.

    >>> check_range(2, "--e-per-mm", 0.0, 100.0)
    2.0
    """
    number = _number(value, name)
    if not (number > low if low_open else number >= low) or number > high:
        interval = f"{'(' if low_open else '['}{low:g}, {high:g}]"
        raise ParameterError(f"{name} must be in {interval}, got {value!r}")
    return number


def _number(value: object, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(
            value):
        raise ParameterError(f"{name} must be a finite number, got {value!r}")
    return float(value)


def _profiles_dir():
    return resources.files("meshmap.printing") / "profiles"


def builtin_names() -> list[str]:
    """The built-in profiles' names, sorted."""
    return sorted(p.name[:-5] for p in _profiles_dir().iterdir() if p.name.endswith(".toml"))


def is_profile_file(text: str) -> bool:
    """Whether ``--printer`` names a file rather than a built-in profile."""
    return text.lower().endswith(".toml") or os.sep in text or "/" in text


def load_profile(name: str = DEFAULT_PRINTER) -> Profile:
    """A built-in profile by name, or a profile file (``.toml``, or a path).

    Raises
    ------
    UnknownNameError
        No built-in profile has that name.
    InputError
        The file is missing, too large, not TOML, or holds an unknown key.
    ParameterError
        A value of the file is of the wrong type or out of range.
    """
    if is_profile_file(name):
        return _read_file(Path(name))
    if name not in builtin_names():
        raise UnknownNameError(f"unknown printer {name!r} (printers: {', '.join(builtin_names())};"
                               " or a profile file, FILE.toml)")
    doc = _parse((_profiles_dir() / f"{name}.toml").read_text(encoding="utf-8"), name)
    return _build(doc, None, "built in", name)


def _parse(text: str, label: str) -> dict:
    if sys.version_info >= (3, 11):
        import tomllib
    else:  # pragma: no cover - Python 3.10
        import tomli as tomllib
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise InputError(f"{label}: not a TOML printer profile ({err})") from None


def _read_file(path: Path) -> Profile:
    from meshmap.tables import _read_text

    label = str(path)
    text = _read_text(path, f"printer profile {label}", max_bytes=_MAX_PROFILE_BYTES)
    doc = _parse(text, label)
    base = doc.pop("base", DEFAULT_PRINTER)
    if not isinstance(base, str) or is_profile_file(base) or base not in builtin_names():
        raise InputError(f"{label}: base must name a built-in printer"
                         f" ({', '.join(builtin_names())}), got {base!r}")
    return _build(doc, load_profile(base), label, path.stem)


def _build(doc: dict, base: Profile | None, source: str, default_name: str) -> Profile:
    """A profile from a parsed file: its keys checked, the others from ``base``."""
    label = "built-in printer profile " + default_name if base is None else \
        f"printer profile {source}"
    unknown = sorted(set(doc) - set(KEYS) - set(_META))
    if unknown:
        raise InputError(f"{label}: unknown key {unknown[0]!r} (keys: "
                         f"{', '.join(['base', 'name', 'description', *KEYS])})")
    for key in ("name", "description"):
        if key in doc and not isinstance(doc[key], str):
            raise InputError(f"{label}: {key} must be text, got {doc[key]!r}")
    values = {key: check_value(key, doc[key], label) for key in KEYS if key in doc}
    if base is None:
        missing = [key for key in KEYS if key not in values and key != "origin"]
        if missing:  # pragma: no cover - a built-in profile is complete
            raise InputError(f"{label}: missing {', '.join(missing)}")
        values.setdefault("origin", None)
        return Profile(name=doc.get("name", default_name),
                       description=doc.get("description", ""), source=source, **values)
    description = doc.get("description", f"{base.name} with {', '.join(values) or 'no'} changes")
    return dataclasses.replace(base, name=doc.get("name", default_name), description=description,
                               source=source, **values)
