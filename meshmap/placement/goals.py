"""Placement goals: way points on the surface and bounds on world coordinates.

Way points are projected onto the surface and their flat coordinates become the targets. A
bound ``z = MIN:MAX`` becomes one *side* per finite end. A side whose value is the surface's
own extreme along that axis (``y = 1`` on a unit cylinder around z) is a *rim*: there the
coordinate is stationary on the surface, so "the path's maximum equals it" is a degenerate
equation. meshmap states it as what it means instead: the path reaches the ridge where the
extreme is attained, a point (the top of a sphere: a way point) or a line (a generator of the
cylinder: one equation across it).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from meshmap.errors import OutsideDomainError, ParameterError
from meshmap.surface import Surface
from meshmap.tolerances import RIDGE_CHECKS, RIDGE_LINE, RIM, RIM_PROBE, WAYPOINT_OFFSET

Array = NDArray[np.float64]

AXES = ("x", "y", "z")
BOUND_MODES = ("exact", "inside")
_BOUND = re.compile(r"^\s*([xyzXYZ])\s*=\s*([^:]*):([^:]*)$")


@dataclass(frozen=True)
class Bound:
    """Bounds on one world coordinate; ``None`` leaves a side open."""

    axis: str
    low: float | None = None
    high: float | None = None

    def __post_init__(self) -> None:
        if self.axis not in AXES:
            raise ParameterError(f"bound axis must be x, y or z, got {self.axis!r}")
        for value in (self.low, self.high):
            if value is not None and not math.isfinite(value):
                raise ParameterError(f"bound on {self.axis} must be finite numbers")
        if self.low is None and self.high is None:
            raise ParameterError(f"bound on {self.axis} has neither a minimum nor a maximum")
        if self.low is not None and self.high is not None and not self.low < self.high:
            raise ParameterError(
                f"bound on {self.axis}: the minimum {self.low:g} must be below the maximum"
                f" {self.high:g}"
            )


def parse_bound(text: str) -> Bound:
    """``"z=-1:2"`` (either side may be empty: ``"y=0.5:"``) -> :class:`Bound`."""
    match = _BOUND.match(text)
    if not match:
        raise ParameterError(f"--bounds {text!r}: expected AXIS=MIN:MAX, e.g. z=-1:2")
    ends = []
    for cell in match.group(2, 3):
        cell = cell.strip()
        try:
            ends.append(float(cell) if cell else None)
        except ValueError:
            raise ParameterError(f"--bounds {text!r}: {cell!r} is not a number") from None
    return Bound(match.group(1).lower(), ends[0], ends[1])


@dataclass
class Waypoint:
    """A way point, its projection onto the surface and its flat coordinates there."""

    point: Array
    projected: Array
    offset: float
    uv: Array


def project_waypoints(
    surface: Surface, points: ArrayLike, tolerance: float | None = None, project: bool = False
) -> list[Waypoint]:
    """Project way points onto the surface; refuse any farther off than ``tolerance``.

    Parameters
    ----------
    surface : Surface
    points : (n, 3) float
    tolerance : float, optional
        Largest accepted offset; ``1e-3 * surface.size`` by default.
    project : bool
        Accept any offset (measured points are never exactly on the surface).
    """
    pts = np.atleast_2d(np.asarray(points, dtype=np.float64))
    if pts.ndim != 2 or pts.shape[1] != 3 or len(pts) == 0:
        raise ParameterError(f"way points must be rows of x, y, z, got shape {pts.shape}")
    if not np.all(np.isfinite(pts)):
        raise ParameterError("way points must be finite numbers")
    tol = WAYPOINT_OFFSET * surface.size if tolerance is None else float(tolerance)
    if not tol >= 0:
        raise ParameterError(f"the way point tolerance must be >= 0, got {tolerance}")
    foot, offset = surface.project(pts)
    uv = surface.inverse(foot)
    out = []
    for i, (p, f, d, w) in enumerate(zip(pts, foot, offset, uv)):
        if d > tol and not project:
            raise ParameterError(
                f"way point {i + 1} ({_xyz(p)}) is {d:.3g} off the surface (tolerance"
                f" {tol:.3g}); use --project-waypoints to place it at {_xyz(f)}"
            )
        if not (np.all(np.isfinite(w)) and surface.contains(w)):
            raise OutsideDomainError(
                f"way point {i + 1} ({_xyz(p)}) is outside the {surface.map_name} map's domain"
                " (a singular point or a seam); move it or choose another map or --center"
            )
        out.append(Waypoint(point=p, projected=f, offset=float(d), uv=np.asarray(w, float)))
    return out


def _xyz(p: Array) -> str:
    return ", ".join(f"{c:.6g}" for c in p)


@dataclass
class BoundSide:
    """One side of a bound: ``side * coordinate <= side * value`` along the path.

    ``kind`` is ``level`` (an ordinary bound), ``rim-point`` or ``rim-line`` (the surface's own
    extreme, reached at a point or along a line of flat coordinates), or ``always`` (every path
    meets it: a rim in ``inside`` mode, or a plane's constant coordinate).
    """

    axis: int
    side: float  # +1: maximum, -1: minimum
    value: float
    kind: str = "level"
    #: Flat coordinates of one point of the ridge (rims).
    ridge_uv: Array | None = None
    #: Unit flat direction across a ridge line (rim-line).
    across: Array | None = None


def bound_sides(surface: Surface, bounds: list[Bound], mode: str) -> list[BoundSide]:
    """The sides of ``bounds``, checked against the surface's coordinate ranges.

    Raises :class:`ParameterError` for a bound outside the surface's range (no path on the
    surface can reach it) or an axis bounded twice.
    """
    if mode not in BOUND_MODES:
        raise ParameterError(f"unknown bounds mode {mode!r} (modes: {', '.join(BOUND_MODES)})")
    seen: set[str] = set()
    out = []
    tol = RIM * surface.size
    for bound in bounds:
        if bound.axis in seen:
            raise ParameterError(f"--bounds gives {bound.axis} twice; give each axis once")
        seen.add(bound.axis)
        axis = AXES.index(bound.axis)
        e = np.zeros(3)
        e[axis] = 1.0
        top, top_at = surface.support(e)
        bottom, bottom_at = surface.support(-e)
        bottom = -bottom
        span = f"its {bound.axis} range is [{bottom:.6g}, {top:.6g}]"
        for side, value in ((-1.0, bound.low), (1.0, bound.high)):
            if value is None:
                continue
            name = f"{bound.axis} {'max' if side > 0 else 'min'} {value:g}"
            extreme, at = (top, top_at) if side > 0 else (bottom, bottom_at)
            opposite = bottom if side > 0 else top
            beyond = side * (value - extreme) > -tol  # at or past the surface's own extreme
            if side * (value - opposite) < -tol or (mode == "exact" and side * (value - extreme) > tol):
                raise ParameterError(f"bound {name} lies outside the surface: {span}")
            if mode == "inside":
                out.append(BoundSide(axis, side, value, kind="always" if beyond else "level"))
            elif beyond:
                out.append(_rim(surface, axis, side, extreme, at, name, span, opposite))
            else:
                if abs(value - opposite) <= tol:
                    raise ParameterError(
                        f"bound {name} would put the path's whole {bound.axis} range at the"
                        f" surface's other extreme ({span})"
                    )
                out.append(BoundSide(axis, side, value))
    return out


def _rim(surface: Surface, axis: int, side: float, extreme: float, at: Array | None,
         name: str, span: str, opposite: float) -> BoundSide:
    """A bound at the surface's own extreme: classify its ridge from the flat Hessian (on a
    piecewise-linear chart, from the vertices at the extreme: :func:`_rim_piecewise`)."""
    if at is None:
        return BoundSide(axis, side, extreme, kind="always")
    uv = np.asarray(surface.inverse(at), dtype=np.float64)
    if not (np.all(np.isfinite(uv)) and surface.contains(uv)):
        raise ParameterError(
            f"bound {name} is the surface's extreme ({span}), reached only where the"
            f" {surface.map_name} map does not go; choose another map or --center"
        )
    if not surface.smooth:
        return _rim_piecewise(surface, axis, side, extreme, at, uv, name, span, opposite)
    hessian = flat_hessian(surface, uv, axis)
    values, vectors = np.linalg.eigh(hessian)
    big = np.max(np.abs(values))
    if big == 0:  # the coordinate is constant on the surface (a plane): always met
        return BoundSide(axis, side, extreme, kind="always")
    if np.min(np.abs(values)) < RIDGE_LINE * big:
        across = vectors[:, np.argmax(np.abs(values))]
        return BoundSide(axis, side, extreme, kind="rim-line", ridge_uv=uv, across=across)
    return BoundSide(axis, side, extreme, kind="rim-point", ridge_uv=uv)


def _rim_piecewise(surface: Surface, axis: int, side: float, extreme: float, at: Array,
                   uv: Array, name: str, span: str, opposite: float) -> BoundSide:
    """A bound at a piecewise-linear surface's own extreme, which is reached at vertices.

    The support in directions tilted a little off the axis (by ``RIM_PROBE``, to every side)
    returns the vertices at the extreme farthest along each tilt: one vertex is a point rim;
    vertices on a line whose flat segment stays at the extreme (checked at ``RIDGE_CHECKS``
    points) are a line rim; a coordinate constant on the surface is always met. Anything else
    (separate peaks of one height, a level plateau) is refused.
    """
    tol = RIM * surface.size
    if abs(extreme - opposite) <= tol:  # the coordinate is constant on the surface
        return BoundSide(axis, side, extreme, kind="always")
    e = np.zeros(3)
    e[axis] = side
    others = np.eye(3)[[i for i in range(3) if i != axis]]
    tilts = np.array([[1, 0], [-1, 0], [0, 1], [0, -1], [1, 1], [-1, -1], [1, -1], [-1, 1]],
                     dtype=np.float64) @ others
    found = [np.asarray(at, dtype=np.float64)]
    for t in tilts:
        _, point = surface.support(e + RIM_PROBE * t / np.linalg.norm(t))
        if point is not None and side * (point[axis] - extreme) >= -tol:
            found.append(np.asarray(point, dtype=np.float64))
    pts = np.array(found)
    across = (pts - pts[0]) @ others.T  # (k, 2): spread on the plane of the extreme
    if np.max(np.linalg.norm(across, axis=1)) <= tol:
        return BoundSide(axis, side, extreme, kind="rim-point", ridge_uv=uv)
    centred = across - across.mean(axis=0)
    _, sv, vt = np.linalg.svd(centred, full_matrices=False)
    where = f"bound {name} is the surface's extreme ({span})"
    if sv[-1] > tol:
        raise ParameterError(
            f"{where}, reached on a level part of the surface, not at a point or along a"
            " line; give a bound below it"
        )
    along = centred @ vt[0]
    ends = pts[[int(np.argmin(along)), int(np.argmax(along))]]
    flat = np.asarray(surface.inverse(ends), dtype=np.float64)
    s = np.linspace(0.0, 1.0, RIDGE_CHECKS)[:, None]
    line = flat[0] + s * (flat[1] - flat[0])
    on = np.asarray(surface.point(line), dtype=np.float64)[:, axis]
    if not (np.all(np.isfinite(flat)) and np.all(surface.contains(line))
            and np.max(np.abs(on - extreme)) <= tol):
        raise ParameterError(
            f"{where}, reached at separate places that no straight ridge of the flat map"
            " joins; give a bound below it"
        )
    direction = flat[1] - flat[0]
    normal = np.array([-direction[1], direction[0]]) / np.linalg.norm(direction)
    return BoundSide(axis, side, extreme, kind="rim-line", ridge_uv=0.5 * (flat[0] + flat[1]),
                     across=normal)


def flat_hessian(surface: Surface, uv: Array, axis: int) -> Array:
    """(..., 2, 2) Hessian in flat coordinates of world coordinate ``axis``, by central
    differences of the analytic Jacobian (steps 1e-5 of the surface's size)."""
    h = 1e-5 * surface.size
    steps = h * np.eye(2)
    cols = [
        (surface.jacobian(uv + s)[..., axis, :] - surface.jacobian(uv - s)[..., axis, :]) / (2 * h)
        for s in steps
    ]
    hess = np.stack(cols, axis=-1)
    return 0.5 * (hess + np.swapaxes(hess, -1, -2))
