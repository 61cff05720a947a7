"""The moves of a 3-axis print job, before they are written as G-code.

:func:`build_program` turns a toolpath and :class:`~meshmap.printing.settings.GcodeSettings`
into a :class:`Program`: the nozzle tip of every sample in every layer (the surface point,
moved out by the layer's offset, plus the origin), the runs it prints (the path's pieces, in
every layer), the height of each travel between runs (clear of the surface:
:mod:`meshmap.printing.travel`), the safe height of the first approach and the last
retreat, and the estimates (length, filament, time). It refuses, before anything is
written, a job that leaves the machine's volume, offsets that fold the offset surface
(:mod:`meshmap.printing.layers`), and jobs larger than the limits.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from meshmap.errors import ParameterError
from meshmap.limits import GCODE_MOVE_BYTES, MAX_GCODE_MOVES, check_count
from meshmap.printing.layers import build_direction, check_folds
from meshmap.printing.settings import GcodeSettings
from meshmap.printing.travel import height_field
from meshmap.surface import Array
from meshmap.toolpath import Toolpath

__all__ = ["Program", "build_program"]


@dataclass(frozen=True, eq=False)
class Program:
    """A print job's moves and estimates.

    Attributes
    ----------
    settings : GcodeSettings
    base : (n, 3) float
        The samples in machine coordinates (``point + origin``).
    direction : (n, 3) float
        The unit direction of the offsets at each sample.
    runs : list of slice
        The pieces of the path that are printed (two samples or more), in order; each layer
        prints them all.
    travel_z : (layers * len(runs) - 1,) float
        The height of each travel between consecutive runs, in print order.
    safe_z : float
        The height of the first approach and of the last retreat.
    sign : float
        +1 or -1: the offsets along the normal go along ``sign`` times the outward normal.
    radius : float or None
        The smallest radius of curvature towards the offsets along the path (None along z).
    """

    settings: GcodeSettings
    base: Array
    direction: Array
    runs: list[slice]
    travel_z: Array
    safe_z: float
    sign: float
    radius: float | None

    @property
    def offsets(self) -> list[float]:
        """Each layer's offset from the surface."""
        return self.settings.offsets

    def tips(self, layer: int) -> Array:
        """(n, 3) the nozzle tip at every sample in ``layer`` (0-based), machine coordinates."""
        return self.base + self.offsets[layer] * self.direction

    def ends(self) -> tuple[Array, Array]:
        """(layers * runs, 3) the first and last tip of every run, in print order."""
        first = np.array([r.start for r in self.runs])
        last = np.array([r.stop - 1 for r in self.runs])
        d = np.repeat(np.asarray(self.offsets), len(self.runs))[:, None]
        tile = len(self.offsets)
        return (np.tile(self.base[first], (tile, 1)) + d * np.tile(self.direction[first],
                                                                    (tile, 1)),
                np.tile(self.base[last], (tile, 1)) + d * np.tile(self.direction[last],
                                                                   (tile, 1)))

    def summary(self) -> dict:
        """JSON-ready account: the settings, the travels and the estimates."""
        s, p = self.settings, self.settings.profile
        printed = 0.0
        drawn = np.zeros(max(len(self.base) - 1, 0), dtype=bool)
        for r in self.runs:
            drawn[r.start:r.stop - 1] = True
        for layer in range(len(self.offsets)):  # a loop over layers, vectorised over samples
            seg = np.linalg.norm(np.diff(self.tips(layer), axis=0), axis=1)
            printed += float(np.sum(seg[drawn]))
        start, end = self.ends()
        up = np.sum(self.travel_z - end[:-1, 2]) + np.sum(self.travel_z - start[1:, 2])
        up += (self.safe_z - start[0, 2]) + (self.safe_z - end[-1, 2])
        across = float(np.sum(np.linalg.norm(start[1:, :2] - end[:-1, :2], axis=1)))
        retracts = len(self.travel_z) + 1 if p.retract > 0 else 0
        minutes = (printed / p.feed + across / p.travel_feed + float(up) / p.z_feed
                   + retracts * 2 * p.retract / p.retract_feed)
        filament = printed * s.e_per_mm
        return {
            **s.as_dict(),
            "offsets": [self.offsets[0], self.offsets[-1]],
            "normal_sign": self.sign if s.offset_along == "normal" else None,
            "min_radius_of_curvature": self.radius,
            "runs": len(self.runs) * len(self.offsets),
            "travels": len(self.travel_z),
            "safe_z": self.safe_z,
            "printed_length": printed,
            "travel_length": across + float(up),
            "filament_length": filament,
            "filament_volume": filament * math.pi * p.filament_diameter ** 2 / 4,
            "time": 60 * minutes,
        }


def build_program(toolpath: Toolpath, settings: GcodeSettings) -> Program:
    """The moves of ``toolpath`` printed with ``settings``, checked.

    Raises
    ------
    ParameterError
        Nothing to print (no piece of two samples); more moves than
        :data:`meshmap.limits.MAX_GCODE_MOVES`; an offset surface that folds; a tip or a
        travel outside the machine's volume (the first one named, with how far out).
    """
    s, prof = settings, settings.profile
    check_count(len(toolpath) * s.layers, "the G-code job's moves (samples x --layers)",
                minimum=0, limit=MAX_GCODE_MOVES, bytes_each=GCODE_MOVE_BYTES)
    runs = [p for p in toolpath.pieces if p.stop - p.start >= 2]
    if not runs:
        raise ParameterError("nothing to print: no piece of the path has two samples")
    direction, sign = build_direction(toolpath.normals, s.offset_along)
    radius = None
    if s.offset_along == "normal":
        radius = check_folds(toolpath.surface, toolpath.uv, toolpath.points, sign, s.offsets)
    origin = np.asarray(s.origin)
    base = toolpath.points + origin
    program = Program(settings=s, base=base, direction=direction, runs=runs,
                      travel_z=np.zeros(0), safe_z=0.0, sign=sign, radius=radius)
    _check_volume(program)
    field = height_field(toolpath.surface, toolpath.uv, prof.nozzle_diameter / 2)
    start, end = program.ends()
    offsets = np.repeat(np.asarray(s.offsets), len(runs))
    # between runs: clear the surface under the line, raised by the material printed so far
    # (at most the next layer's offset above the surface), and both ends
    under = field.along(end[:-1, :2] - origin[:2], start[1:, :2] - origin[:2]) + origin[2]
    travel_z = np.maximum(under + offsets[1:], np.maximum(end[:-1, 2], start[1:, 2]))
    travel_z = _round_up(travel_z + prof.travel_clearance, s.decimals)
    top, _ = toolpath.surface.support(np.array([0.0, 0.0, 1.0]))
    highest = max(field.peak, top) if math.isfinite(top) else field.peak
    safe_z = highest + origin[2] + max(s.offsets) + prof.travel_clearance
    safe_z = float(_round_up(np.array([max(safe_z, start[0, 2], end[-1, 2])]), s.decimals)[0])
    program = Program(settings=s, base=base, direction=direction, runs=runs,
                      travel_z=travel_z, safe_z=safe_z, sign=sign, radius=radius)
    _check_heights(program, end)
    return program


def _round_up(z: Array, decimals: int) -> Array:
    scale = 10.0 ** decimals
    return np.ceil(z * scale) / scale


def _volume(prof) -> str:
    x, y, z = prof.bed
    return f"the {prof.name} printer's volume, X 0..{x:g}, Y 0..{y:g}, Z 0..{z:g} mm"


def _check_volume(program: Program) -> None:
    """Refuse a tip outside the machine's volume, naming the first in print order."""
    bed = np.asarray(program.settings.profile.bed)
    used = np.zeros(len(program.base), dtype=bool)
    for r in program.runs:
        used[r] = True
    layers = len(program.offsets)
    # a tip is affine in the offset: inside in the first and the last layer, inside in all
    if all(_inside(program.tips(k)[used], bed) for k in {0, layers - 1}):
        return
    index = np.flatnonzero(used)
    for k in range(layers):
        tips = program.tips(k)[index]
        beyond = np.maximum(-tips, tips - bed)  # > 0 outside, per axis
        bad = np.any(beyond > 0, axis=1)
        if np.any(bad):
            i = int(np.argmax(bad))
            axis = int(np.argmax(beyond[i]))
            side = "min 0" if tips[i, axis] < 0 else f"max {bed[axis]:g}"
            where = ", ".join(f"{c:.6g}" for c in tips[i])
            raise ParameterError(
                f"the job leaves {_volume(program.settings.profile)}: sample {index[i]}"
                f"{f' of layer {k + 1}' if layers > 1 else ''} goes to ({where}),"
                f" {beyond[i, axis]:.6g} mm beyond {'XYZ'[axis]} {side}; move it with"
                " --origin X,Y,Z or give the machine's --bed")


def _inside(tips: Array, bed: Array) -> bool:
    return bool(np.all(tips >= 0) and np.all(tips <= bed))


def _check_heights(program: Program, end: Array) -> None:
    """Refuse a travel or the approach above the machine's volume."""
    top = program.settings.profile.bed[2]
    over = program.travel_z > top
    if np.any(over):
        t = int(np.argmax(over))
        run = program.runs[t % len(program.runs)]
        raise ParameterError(
            f"the job leaves {_volume(program.settings.profile)}: the travel after sample"
            f" {run.stop - 1} of layer {t // len(program.runs) + 1} must rise to Z"
            f" {program.travel_z[t]:.6g} to clear the surface, {program.travel_z[t] - top:.6g}"
            " mm above the top; lower the model with --origin or reduce --travel-clearance")
    if program.safe_z > top:
        raise ParameterError(
            f"the job leaves {_volume(program.settings.profile)}: the first approach and the"
            f" last retreat pass above the part at Z {program.safe_z:.6g},"
            f" {program.safe_z - top:.6g} mm above the top; lower the model with --origin or"
            " reduce --travel-clearance")
