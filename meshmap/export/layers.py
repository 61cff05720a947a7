"""What pictures and 3D files show of a toolpath besides its samples: the surface patch under
it, the way points it was placed through, the bounds it meets and the ranges where a nozzle
collides; and the settings that size them (:class:`SceneSettings`).

Way points are a placement's (``report["placement"]["waypoints"]``: their points projected
onto the surface, at the path parameter ``theta`` that meets them) or a spline's measured
points (``report["points"]``, at their ``t``). Bounds are a placement's
(``report["placement"]["bounds"]``). Collisions are the parameter ranges of
``report["clearance"]["ranges"]`` (the nozzle clearance check).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from meshmap.errors import ParameterError
from meshmap.limits import MAX_PATCH_RESOLUTION, check_count
from meshmap.patch import Patch, surface_patch
from meshmap.surface import Array
from meshmap.toolpath import Toolpath

__all__ = ["SceneSettings", "Waypoint", "bounds", "collision_ranges", "collision_segments", "oriented_faces",
           "parameter_values", "patch", "waypoints"]


@dataclass(frozen=True)
class SceneSettings:
    """Sizes of what a picture or 3D file shows.

    Attributes
    ----------
    resolution : int
        Grid cells of the surface patch along its larger side (2 to
        :data:`~meshmap.patch.MAX_PATCH_RESOLUTION`).
    margin : float or None
        How far the patch reaches beyond the path's flat box, in flat units (None: the
        patch's default, a tenth of the box).
    tube_width : float or None
        Diameter of the path's tube in a GLB file, in the surface's length unit (None: a
        hundredth of the patch's diagonal).
    """

    resolution: int = 120
    margin: float | None = None
    tube_width: float | None = None

    def __post_init__(self) -> None:
        check_count(self.resolution, "the patch resolution", minimum=2,
                    limit=MAX_PATCH_RESOLUTION)
        for name, flag, low in (("margin", "the patch margin", 0.0),
                                ("tube_width", "the tube width", None)):
            value = getattr(self, name)
            if value is None:
                continue
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not (
                    math.isfinite(value) and (value >= 0 if low is not None else value > 0)):
                need = "a length >= 0" if low is not None else "a length > 0"
                raise ParameterError(f"{flag} must be {need}, got {value!r}")


@dataclass(frozen=True)
class Waypoint:
    """A point the path was made to pass through.

    Attributes
    ----------
    point : (3,) float
        On the surface (the given point projected onto it).
    given : (3,) float
        As given, before projection.
    parameter : float
        The path parameter where the path meets it.
    """

    point: Array
    given: Array
    parameter: float


def patch(toolpath: Toolpath, settings: SceneSettings | None = None) -> Patch:
    """The surface around the path as a triangle mesh (:func:`meshmap.patch.surface_patch`)."""
    s = settings or SceneSettings()
    return surface_patch(toolpath.surface, toolpath.uv, margin=s.margin, resolution=s.resolution)


def oriented_faces(mesh: Patch) -> Array:
    """The patch's faces wound so that each one's normal (right-hand rule) points the way its
    vertices' surface normals do (a chart that reverses orientation winds them the other
    way): what renderers and mesh tools assume."""
    a, b, c = (mesh.vertices[mesh.faces[:, k]] for k in range(3))
    agree = np.sum(np.cross(b - a, c - a) * mesh.normals[mesh.faces].sum(axis=1), axis=1) >= 0
    return np.where(agree[:, None], mesh.faces, mesh.faces[:, [0, 2, 1]])


def waypoints(toolpath: Toolpath) -> list[Waypoint]:
    """The way points of a placed path, or the measured points of a spline; none otherwise."""
    report = toolpath.report
    rows = (report.get("placement") or {}).get("waypoints")
    if rows:
        return [Waypoint(np.asarray(r["projected"], float), np.asarray(r["point"], float),
                         float(r["theta"])) for r in rows]
    rows = report.get("points")
    if rows and isinstance(rows[0], dict) and "projected" in rows[0]:
        return [Waypoint(np.asarray(r["projected"], float), np.asarray(r["input"], float),
                         float(r["t"])) for r in rows]
    return []


def bounds(toolpath: Toolpath) -> list[dict]:
    """The placement's bound sides: ``axis`` (x, y or z), ``side`` (min, max), ``target``,
    ``achieved``, ``theta`` (where the path attains it), ``kind`` and ``mode``."""
    return list((toolpath.report.get("placement") or {}).get("bounds") or [])


def collision_ranges(toolpath: Toolpath) -> list[tuple[float, float, str]]:
    """``(start, end, kind)`` of every parameter range where the nozzle collides."""
    clearance = toolpath.report.get("clearance") or {}
    return [(float(r["start"]), float(r["end"]), str(r.get("kind", "")))
            for r in clearance.get("ranges") or []]


def collision_segments(toolpath: Toolpath, parameter: Array | None = None) -> Array:
    """(m - 1,) bool: whether each step between consecutive parameters (the samples' by
    default) overlaps a collision range by some length; a range of one parameter value marks
    the steps either side of it.

    Examples
    --------
    >>> import math
    >>> from meshmap import make_pattern, make_surface, map_pattern
    >>> path = map_pattern(make_surface("plane", {}), make_pattern("spiral"), (0, 1), samples=5)
    >>> t = path.parameter.tolist()
    >>> hit = path.with_report(clearance={"ranges": [{"start": t[1], "end": t[2]}]})
    >>> collision_segments(hit).tolist()
    [False, True, False, False]
    """
    t = toolpath.parameter if parameter is None else np.asarray(parameter, dtype=np.float64)
    ranges = np.array([r[:2] for r in collision_ranges(toolpath)], dtype=np.float64)
    red = np.zeros(max(len(t) - 1, 0), dtype=bool)
    if not len(ranges) or not len(red):
        return red
    wide = ranges[ranges[:, 1] > ranges[:, 0]]
    if len(wide):
        order = np.argsort(wide[:, 0])
        start, reach = wide[order, 0], np.maximum.accumulate(wide[order, 1])
        j = np.searchsorted(start, t[1:], side="left") - 1
        red |= (j >= 0) & (reach[np.maximum(j, 0)] > t[:-1])
    point = ranges[ranges[:, 1] <= ranges[:, 0], 0]
    point = point[(point >= t[0]) & (point <= t[-1])]
    for side in ("left", "right"):  # the step ending at the value and the one starting there
        red[np.clip(np.searchsorted(t, point, side=side) - 1, 0, len(red) - 1)] = True
    return red


def parameter_values(toolpath: Toolpath, parameter: Array, values: Array) -> Array:
    """``values`` (one row a sample) interpolated at ``parameter`` along the path."""
    v = np.asarray(values, dtype=np.float64)
    p = np.asarray(parameter, dtype=np.float64)
    return np.column_stack([np.interp(p, toolpath.parameter, v[:, k])
                            for k in range(v.shape[1])]) if len(p) else np.zeros((0, v.shape[1]))
