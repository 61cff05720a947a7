"""The settings of one G-code job: a printer profile with the job's own choices."""

from __future__ import annotations

from dataclasses import dataclass

from meshmap.errors import ParameterError
from meshmap.limits import check_count
from meshmap.printing.extrusion import e_per_mm as rectangle_e_per_mm
from meshmap.printing.profiles import (
    DEFAULT_PRINTER,
    MAX_LENGTH,
    Profile,
    check_range,
    load_profile,
)

__all__ = ["MAX_DECIMALS", "MAX_LAYERS", "GcodeSettings", "gcode_settings"]

#: The most layers a job may repeat its path in.
MAX_LAYERS = 10_000
#: The most decimals a position may be written with (E takes two more).
MAX_DECIMALS = 6


@dataclass(frozen=True)
class GcodeSettings:
    """Everything the G-code writer needs besides the path.

    Attributes
    ----------
    profile : Profile
        The printer, with the job's overrides applied (bed, nozzle, filament, feeds, start and
        end code, extrusion mode).
    origin : (3,) float
        Machine coordinates of the model's origin: ``machine = model + origin``.
    e_per_mm : float
        Filament per millimetre of path (see :mod:`meshmap.printing.extrusion`).
    e_per_mm_given : bool
        Whether ``e_per_mm`` was given (``--e-per-mm``) rather than computed from the bead.
    z_offset : float
        The nozzle tip's offset from the surface for the first layer (mm, >= 0).
    offset_along : str
        ``z`` (along +Z) or ``normal`` (along the surface normal turned towards the nozzle).
    layers : int
        How many times the path is printed, each layer ``layer_height`` further out.
    decimals : int
        Decimals of positions and feeds (E takes two more).
    start_source, end_source : str
        Where the start and end code came from: the profile or a file.
    """

    profile: Profile
    origin: tuple[float, float, float]
    e_per_mm: float
    e_per_mm_given: bool
    z_offset: float
    offset_along: str
    layers: int
    decimals: int
    start_source: str
    end_source: str

    @property
    def offsets(self) -> list[float]:
        """The tip's offset from the surface in each layer (mm)."""
        return [self.z_offset + k * self.profile.layer_height for k in range(self.layers)]

    def as_dict(self) -> dict:
        """JSON-ready settings (the start and end code by their source only)."""
        p = self.profile
        return {
            "printer": p.name, "printer_source": p.source, "bed": list(p.bed),
            "origin": list(self.origin), "nozzle_diameter": p.nozzle_diameter,
            "filament_diameter": p.filament_diameter, "line_width": p.line_width,
            "layer_height": p.layer_height, "e_per_mm": self.e_per_mm,
            "e_per_mm_from": "--e-per-mm" if self.e_per_mm_given else
            "line width x layer height / filament area",
            "feed": p.feed, "travel_feed": p.travel_feed, "z_feed": p.z_feed,
            "retract": p.retract, "retract_feed": p.retract_feed,
            "travel_clearance": p.travel_clearance, "extrusion": p.extrusion,
            "z_offset": self.z_offset, "offset_along": self.offset_along,
            "layers": self.layers, "decimals": self.decimals,
            "start_gcode": self.start_source, "end_gcode": self.end_source,
        }


def gcode_settings(printer: str = DEFAULT_PRINTER, *, overrides: dict | None = None,
                   origin: object = None, e_per_mm: float | None = None,
                   z_offset: float | None = None, offset_along: str = "z", layers: int = 1,
                   decimals: int = 4, start_source: str | None = None,
                   end_source: str | None = None) -> GcodeSettings:
    """The settings of a job: the profile ``printer`` with ``overrides`` (profile keys, each
    checked), and the job's own values, checked.

    Parameters
    ----------
    printer : str
        A built-in profile's name or a profile file.
    overrides : dict, optional
        Profile keys and their values (``{"feed": 900.0}``); None values are ignored.
    origin : (3,) float, optional
        The model's origin in machine coordinates; default the profile's, else the bed's
        centre in X and Y and 0 in Z.
    e_per_mm : float, optional
        Filament per mm of path; default from the bead (rectangle) and the filament.
    z_offset : float, optional
        The first layer's offset from the surface (default one layer height: the bead is
        laid between the surface and the tip).
    offset_along : {"z", "normal"}
    layers : int
        1 to :data:`MAX_LAYERS`.
    decimals : int
        1 to :data:`MAX_DECIMALS`.
    start_source, end_source : str, optional
        The files the start and end code in ``overrides`` were read from.

    Raises
    ------
    ParameterError, UnknownNameError, InputError
        A bad value, an unknown printer, a bad profile file.

    Examples
    --------
    >>> s = gcode_settings("lulzbot-taz5", overrides={"layer_height": 0.3}, layers=2)
    >>> s.profile.filament_diameter, s.offsets, s.origin
    (2.85, [0.3, 0.6], (149.0, 137.5, 0.0))
    """
    profile = load_profile(printer)
    given = {k: v for k, v in (overrides or {}).items() if v is not None}
    if given:
        profile = profile.replace(**given)
    if origin is None:
        origin = profile.origin if profile.origin is not None else (
            profile.bed[0] / 2, profile.bed[1] / 2, 0.0)
    else:
        origin = profile.replace(origin=origin).origin
    if e_per_mm is None:
        ratio = rectangle_e_per_mm(profile.line_width, profile.layer_height,
                                   profile.filament_diameter)
    else:
        ratio = check_range(e_per_mm, "--e-per-mm", 0.0, 100.0)
    if z_offset is None:
        z_offset = profile.layer_height
    else:
        z_offset = check_range(z_offset, "--z-offset", 0.0, MAX_LENGTH, low_open=False)
    if offset_along not in ("z", "normal"):
        raise ParameterError(f"--offset-along must be z or normal, got {offset_along!r}")
    layers = check_count(layers, "--layers", minimum=1, limit=MAX_LAYERS)
    decimals = check_count(decimals, "--decimals", minimum=1, limit=MAX_DECIMALS)
    source = f"profile {profile.name}"
    return GcodeSettings(profile=profile, origin=tuple(origin), e_per_mm=float(ratio),
                         e_per_mm_given=e_per_mm is not None, z_offset=float(z_offset),
                         offset_along=offset_along, layers=layers, decimals=decimals,
                         start_source=start_source or source, end_source=end_source or source)
