"""Curves on a surface through measured 3D points (the paper's section IV).

The points are projected onto the surface, back-projected to flat coordinates ``(u, v)`` in a
chart chosen to keep them clear of its singular points and seams, unwrapped across periodic
seams, interpolated by a cubic spline in ``(u, v)`` (scipy), and mapped back. The path lies on
the surface exactly, passes through the projected points, and is C2 in ``(u, v)``. With
``within``, the spline is instead the smoothest within a distance of the points
(:mod:`meshmap.smoothing`).
"""

from __future__ import annotations

import dataclasses
import math
import numbers
import warnings
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.interpolate import CubicSpline

from meshmap.distortion import distortion
from meshmap.errors import InputError, OutsideDomainError, ParameterError
from meshmap.limits import MAX_PATH_SAMPLES, PATH_SAMPLE_BYTES, check_count, human_bytes
from meshmap.sampling import Curve, sample_between
from meshmap.surface import MAP_KINDS, Domain, Surface, as_points
from meshmap.tolerances import FOLLOWS, REPEATED_POINT, SPLINE_OFFSET
from meshmap.toolpath import Toolpath, unit_tangents

Array = NDArray[np.float64]

KNOTS = ("chord", "centripetal")
BOUNDARY = ("not-a-knot", "natural", "clamped")


def drop_repeats(points: Array, tol: float) -> NDArray[np.bool_]:
    """Which points to keep: not those closer than ``tol`` to their predecessor (a warning
    counts them)."""
    keep = np.ones(len(points), dtype=bool)
    keep[1:] = np.linalg.norm(np.diff(points, axis=0), axis=1) > tol
    dropped = int(np.sum(~keep))
    if dropped:
        warnings.warn(f"dropped {dropped} duplicate consecutive point(s)", stacklevel=3)
    return keep


def unwrap(uv: Array, domain: Domain) -> Array:
    """Make periodic flat coordinates continuous along the sequence (shortest steps)."""
    steps = domain.reduce(np.diff(uv, axis=0))
    return np.concatenate([uv[:1], uv[:1] + np.cumsum(steps, axis=0)])


def choose_chart(
    surface: Surface, projected: Array, closed: bool, keep: bool = False
) -> tuple[Surface, Array, str]:
    """A chart that holds the points clear of its singular points, and their flat coordinates.

    For a centred map, candidate chart centres are the projection of the points' centroid
    and the points themselves; the one farthest (in its least distance) from the chart's
    singular points wins. If the points still leave the map's domain (for example a loop
    around a cone's apex, wider than its development's sector), the surface's other maps are
    tried, strongest kind first. Returns the surface, the unwrapped flat coordinates and a
    note saying what was chosen. With ``keep`` the surface's own chart is used as given (the
    user chose its centre), or refused if it cannot hold the points.
    """
    sequence = np.vstack([projected, projected[:1]]) if closed else projected
    if keep:
        uv = unwrap(surface.inverse(sequence), surface.domain())
        if not _follows(surface, uv, sequence):
            raise ParameterError(
                f"the points cross a seam or singular point of the {surface.map_name} map as"
                " centred; move --center or leave it out to let meshmap choose"
            )
        return surface, uv, f"the {surface.map_name} map ({surface.map_kind}), as centred"
    options = {m.name: m for m in surface.maps()}
    order = [surface.map_name] + sorted(
        (m for m in options if m != surface.map_name),
        key=lambda m: MAP_KINDS.index(options[m].kind))
    for map_name in order:
        cand = _clearest(surface, map_name, projected, sequence) if options[map_name].centred \
            else surface.with_chart(map_name)
        if cand is None:
            continue
        uv = unwrap(cand.inverse(sequence), cand.domain())
        if _follows(cand, uv, sequence):
            note = f"the {map_name} map ({cand.map_kind})"
            if map_name != surface.map_name:
                note += f", since the points cross a seam of the {surface.map_name} map"
            return cand, uv, note
    raise OutsideDomainError(
        "no map of this surface holds all the points clear of its seams and singular points"
        " (for example the apex of a cone); split the points into pieces"
    )


def _clearest(surface: Surface, map_name: str, projected: Array, sequence: Array
              ) -> Surface | None:
    """The surface with the chart ``map_name`` centred where the points stay farthest from
    its singular points: at their centroid's projection or at one of them (None if no
    candidate centre is allowed, e.g. all at a cone's apex)."""
    centroid, _ = surface.project(projected.mean(axis=0))
    step = max(1, len(projected) // 16)
    best, best_clear = None, -math.inf
    for centre in [centroid, *projected[::step]]:
        try:
            cand = surface.with_chart(map_name, centre)
        except ParameterError:  # e.g. a centre at a cone's apex
            continue
        sing = cand.singular_points()
        clear = (np.min(np.linalg.norm(sequence[:, None] - sing[None], axis=-1))
                 if len(sing) else math.inf)
        if clear > best_clear:
            best, best_clear = cand, clear
        if not math.isfinite(clear):
            break
    return best


def _follows(surface: Surface, uv: Array, sequence: Array) -> bool:
    """Whether the flat polyline through ``uv`` stays in the domain and follows the points.

    Each flat segment, mapped to the surface, must stay within one chord length of the 3D
    chord between its two points; a segment that jumps across a seam or a cut (e.g. the edge
    of a cone's development) does not.
    """
    if not (np.all(np.isfinite(uv)) and np.all(surface.contains(uv))):
        return False
    # the points' own magnitude too: a cone's size is 1 whatever the points' scale
    scale = max(surface.size, float(np.max(np.abs(sequence))))
    if np.max(np.linalg.norm(surface.point(uv) - sequence, axis=-1)) > FOLLOWS * scale:
        return False
    f = np.linspace(0.0, 1.0, 9)[1:-1, None, None]
    mid_uv = uv[:-1] + f * np.diff(uv, axis=0)
    if not np.all(surface.contains(mid_uv)):
        return False
    mid = surface.point(mid_uv)
    chord_pts = sequence[:-1] + f * np.diff(sequence, axis=0)
    chord = np.linalg.norm(np.diff(sequence, axis=0), axis=1)
    return bool(np.all(np.linalg.norm(mid - chord_pts, axis=-1) <= chord))


class SplineCurve(Curve):
    """A cubic spline in flat coordinates, mapped onto the surface: ``t -> surface(uv(t))``.

    ``uv(t) = spline(t) + (t / T) drift``: a closed loop that goes round a periodic seam
    drifts by whole periods over its length ``T``, while ``spline`` itself is periodic.
    """

    def __init__(self, surface: Surface, spline: CubicSpline, knot_t: Array, drift: Array
                 ) -> None:
        self.surface, self.spline, self.knot_t, self.drift = surface, spline, knot_t, drift
        self.bounds = (float(knot_t[0]), float(knot_t[-1]))

    def flat(self, t: ArrayLike) -> Array:
        """(m,) -> (m, 2) the spline in flat coordinates (with the seam drift of a loop)."""
        t = np.asarray(t, dtype=np.float64)
        return self.spline(t) + (t / self.knot_t[-1])[..., None] * self.drift

    def flat_derivative(self, t: ArrayLike, order: int = 1) -> Array:
        """(m,) -> (m, 2) derivative of :meth:`flat` of the given order."""
        t = np.asarray(t, dtype=np.float64)
        d = self.spline(t, order)
        return d + self.drift / self.knot_t[-1] if order == 1 else d

    def __call__(self, t: ArrayLike) -> Array:
        """(m,) -> (m, 3) points of the path."""
        return self.surface.point(self.flat(t))

    def derivative(self, t: ArrayLike) -> Array:
        """(m,) -> (m, 3) d point / dt = J(uv) uv'(t)."""
        jac = self.surface.jacobian(self.flat(t))
        return np.einsum("...ij,...j->...i", jac, self.flat_derivative(t))

    def breakpoints(self, start: float, end: float) -> Array:
        """The knots, where the third derivative jumps (quadrature panels end there)."""
        k = self.knot_t
        return k[(k > start) & (k < end)]


@dataclass(frozen=True, eq=False, kw_only=True)
class SplinePath(Toolpath):
    """A spline on a surface through given points, sampled: a
    :class:`~meshmap.toolpath.Toolpath` whose parameter ``t`` is the spline's.

    Attributes
    ----------
    curve : SplineCurve
        The continuous path (its ``spline`` in flat coordinates, and the seam ``drift``).
    input_points, projected : (n, 3) float
        The points as given and projected onto the surface; ``offsets`` (n,) between them.
    knot_t : (n,) float
        Spline parameter of each point (chord or centripetal; a loop's first point again
        at the end).
    knot_uv : (n, 2) float
        Flat coordinates of the points.
    is_input : (m,) bool
        Which samples are the (projected) input points; with ``within``, each point's nearest
        point of the path.
    knots, bc, chart_note : str
        The knot rule, the end conditions and which chart was chosen, for people.
    """

    curve: SplineCurve
    input_points: Array
    projected: Array
    offsets: Array
    knot_t: Array
    knot_uv: Array
    is_input: NDArray[np.bool_]
    knots: str
    bc: str
    chart_note: str

    @property
    def t(self) -> Array:
        """(m,) spline parameter of each sample."""
        return self.parameter

    @property
    def spline(self) -> CubicSpline:
        """The cubic spline in flat coordinates (periodic for a loop)."""
        return self.curve.spline

    @property
    def drift(self) -> Array:
        """(2,) flat drift of a loop round a periodic seam over its length (else zero)."""
        return self.curve.drift

    def flat(self, t: ArrayLike) -> Array:
        """(m,) -> (m, 2) the spline in flat coordinates."""
        return self.curve.flat(t)


def fit_spline(
    surface: Surface,
    points: ArrayLike,
    *,
    knots: str = "chord",
    bc: str = "not-a-knot",
    closed: bool = False,
    samples: int | None = None,
    spacing: float | None = None,
    tolerance: float | None = None,
    project: bool = False,
    keep_chart: bool = False,
    within: float | ArrayLike | None = None,
) -> SplinePath:
    """A cubic spline on ``surface`` through ``points`` (or within a distance of them), sampled.

    Parameters
    ----------
    surface : Surface
        The surface (any meshmap surface).
    points : (n, 3) float
        Points on or near the surface, in path order. Consecutive duplicates are dropped with
        a warning; for a closed path a last point equal to the first is dropped too.
    knots : {"chord", "centripetal"}
        Spline parameter: cumulative distance between consecutive points, or its square root.
    bc : {"not-a-knot", "natural", "clamped"}
        End conditions of an open spline (scipy's meanings; ``clamped`` is zero end
        derivative). A closed path is periodic (C2 across its start).
    closed : bool
        Close the path into a loop.
    samples : int, optional
        Total samples (>= the number of points); default 20 segments per interval.
    spacing : float, optional
        Instead of ``samples``: the largest distance along the surface between samples.
    tolerance : float, optional
        Largest allowed distance from a point to the surface; default 1e-3 of the points'
        extent (bounding-box diagonal).
    project : bool
        Accept points farther than ``tolerance`` (they are projected; offsets are reported).
    keep_chart : bool
        Use the surface's chart as it is centred, instead of choosing the centre (and, if
        needed, the map) that keeps the points clear of seams and singular points.
    within : float or (n,) float, optional
        Instead of passing through the points: the spline of least bending energy whose
        nearest point to each projected point is within this 3D distance of it (one for all,
        or one a point; 0 passes the point exactly). Solved as a convex program
        (:mod:`meshmap.smoothing`); the report's ``within`` compares it with the
        interpolating spline.

    Returns
    -------
    SplinePath
        The input points (or, with ``within``, their nearest curve points) are among the
        samples.
    """
    pts = as_points(points, "points")
    if pts.ndim != 2:
        raise InputError(f"points must be a list of x,y,z rows, got shape {pts.shape}")
    if knots not in KNOTS:
        raise ParameterError(f"unknown knots {knots!r} (choose {', '.join(KNOTS)})")
    if bc not in BOUNDARY:
        raise ParameterError(f"unknown end condition {bc!r} (choose {', '.join(BOUNDARY)})")
    if samples is not None and spacing is not None:
        raise ParameterError("give either samples or spacing, not both")
    within_arr = None if within is None else _check_within(within, len(pts))
    finite = np.all(np.isfinite(pts), axis=1)
    if not np.all(finite):
        warnings.warn(f"dropped {int(np.sum(~finite))} row(s) with NaN or inf", stacklevel=2)
    index = np.flatnonzero(finite)
    extent = float(np.linalg.norm(np.ptp(pts[index], axis=0))) if len(index) else 0.0
    index = index[drop_repeats(pts[index], REPEATED_POINT * max(extent, surface.size))]
    if closed and len(index) > 2 and (np.linalg.norm(pts[index[-1]] - pts[index[0]])
                                      <= REPEATED_POINT * extent):
        index = index[:-1]
    pts = pts[index]
    need = 3 if closed else 2
    if len(pts) < need:
        raise InputError(f"a {'closed ' if closed else ''}spline needs at least {need} distinct"
                         f" points, got {len(pts)}")
    projected, offsets = surface.project(pts)
    if tolerance is not None and not (isinstance(tolerance, numbers.Real)
                                      and math.isfinite(tolerance) and tolerance >= 0):
        raise ParameterError(f"the tolerance must be a distance >= 0, got {tolerance!r}")
    tol = SPLINE_OFFSET * extent if tolerance is None else float(tolerance)
    worst = int(np.argmax(offsets))
    if offsets[worst] > tol and not project:
        raise ParameterError(
            f"point {worst + 1} ({', '.join(f'{x:g}' for x in pts[worst])}) is"
            f" {offsets[worst]:.3g} off the surface (tolerance {tol:.3g});"
            " use --project to project the points onto it"
        )
    surface_c, uv, note = choose_chart(surface, projected, closed, keep=keep_chart)
    seq = np.vstack([projected, projected[:1]]) if closed else projected
    chord = np.linalg.norm(np.diff(seq, axis=0), axis=1)
    step = np.sqrt(chord) if knots == "centripetal" else chord
    t = np.concatenate([[0.0], np.cumsum(step)])
    if closed:
        drift = uv[-1] - uv[0]  # a whole number of periods when the loop goes round a seam
        spline = CubicSpline(t, uv - (t / t[-1])[:, None] * drift, bc_type="periodic", axis=0)
    else:
        drift = np.zeros(2)
        spline = CubicSpline(t, uv, bc_type=bc, axis=0)
    end_bc = "periodic" if closed else bc
    parts = dict(surface=surface_c, pts=pts, projected=projected, offsets=offsets, t=t, uv=uv,
                 drift=drift, closed=closed, knots=knots, bc=end_bc, note=note,
                 samples=samples, spacing=spacing)
    interpolating = _spline_path(spline, t[:-1] if closed else t, **parts)
    if within_arr is None:
        return interpolating
    from meshmap.convex import SOLVER
    from meshmap.smoothing import smoothest_within

    tol_pts = within_arr[index] if within_arr.ndim else np.full(len(pts), float(within_arr))
    fit = smoothest_within(surface_c, t, uv[: len(pts)], projected, tol_pts, bc, closed, drift)
    path = _spline_path(fit.spline, fit.point_t, **parts)
    report = dict(path.report)
    for row, d, a, r in zip(report["points"], fit.deviation, fit.active, tol_pts):
        row.update(deviation=float(d), active=bool(a), within=float(r))
    report["within"] = {
        "solver": SOLVER,
        "alternations": fit.alternations,
        "solver_seconds": fit.solver_seconds,
        "max_deviation": float(fit.deviation.max()),
        "active": int(np.sum(fit.active)),
        "bending_energy": fit.energy,
        "bending_energy_interpolating": fit.energy_interpolating,
        "smoother": (fit.energy_interpolating / fit.energy if fit.energy > 0 else math.inf),
        "max_turn_deg": path.max_turn_deg,
        "max_turn_deg_interpolating": interpolating.max_turn_deg,
    }
    if fit.stopped:
        warnings.warn(f"the tolerance fit stopped early: {fit.stopped}", stacklevel=2)
        report["within"]["stopped"] = fit.stopped
    return dataclasses.replace(path, report=report,
                               name=path.name.replace("spline through", "spline within"))


def _check_within(within: float | ArrayLike, n: int) -> Array:
    """The tolerance(s) of a spline within its points: one finite distance >= 0, or one a
    point."""
    arr = np.asarray(within, dtype=np.float64) if not isinstance(within, str) else None
    if arr is None or arr.ndim > 1 or (arr.ndim == 1 and len(arr) != n):
        raise ParameterError(f"the tolerance within the points must be a distance or one a"
                             f" point ({n}), got {within!r}")
    bad = ~(np.isfinite(arr) & (arr >= 0))
    if np.any(bad):
        which = f" (point {int(np.flatnonzero(bad)[0]) + 1})" if arr.ndim else ""
        value = arr.flat[int(np.flatnonzero(bad.ravel())[0])]
        raise ParameterError(f"the tolerance within the points must be a distance >= 0{which},"
                             f" got {value:g}")
    return arr


def _spline_path(spline: CubicSpline, point_t: Array, *, surface: Surface,
                 pts: Array, projected: Array, offsets: Array, t: Array, uv: Array,
                 drift: Array, closed: bool, knots: str, bc: str, note: str,
                 samples: int | None, spacing: float | None) -> SplinePath:
    """The sampled path of ``spline`` (knots ``t``), each point's curve parameter among the
    samples."""
    curve = SplineCurve(surface, spline, t, drift)
    breaks = np.unique(np.concatenate([t[[0, -1]], point_t]))
    theta = _sample_t(curve, samples, spacing, breaks)
    uv_s = curve.flat(theta)
    points_s, normals_s, jac = surface.evaluate(uv_s)
    report = {
        "chart": note,
        "knots": knots,
        "bc": bc,
        "points": [
            {"input": p.tolist(), "projected": q.tolist(), "offset": float(d), "t": float(k)}
            for p, q, d, k in zip(pts, projected, offsets, point_t)
        ],
        "max_offset": float(offsets.max()),
    }
    return SplinePath(
        surface=surface, parameter_name="t", parameter=theta, uv=uv_s, points=points_s,
        normals=normals_s,
        tangents=unit_tangents(np.einsum("...ij,...j->...i", jac, curve.flat_derivative(theta)),
                               points_s),
        distortion=distortion(jac, points_s, uv_s), report=report, closed=closed,
        name=f"{'closed ' if closed else ''}spline through {len(pts)} points",
        curve=curve, input_points=pts, projected=projected, offsets=offsets, knot_t=t,
        knot_uv=uv, is_input=np.isin(theta, point_t), knots=knots, bc=bc,
        chart_note=note,
    )


def _sample_t(curve: SplineCurve, samples: int | None, spacing: float | None,
              breaks: Array) -> Array:
    """The samples' parameters, evenly spaced on the surface between ``breaks``."""
    t = breaks
    n_int = len(t) - 1
    if spacing is not None:
        if not (isinstance(spacing, numbers.Real) and math.isfinite(spacing) and spacing > 0):
            raise ParameterError(f"spacing must be a length > 0, got {spacing!r}")
        _, lengths = sample_between(curve, t, np.ones(n_int, dtype=np.intp))
        counts = np.maximum(1, np.ceil(lengths / spacing - 1e-9))
        total = float(counts.sum()) + 1
        if not total <= MAX_PATH_SAMPLES:
            raise ParameterError(
                f"spacing {spacing:g} makes {total:,.0f} samples, over the limit of"
                f" {MAX_PATH_SAMPLES:,} (about {human_bytes(total * PATH_SAMPLE_BYTES)} of"
                " memory); use a larger spacing")
        counts = counts.astype(np.intp)
    elif samples is not None:
        samples = check_count(samples, "samples", minimum=n_int + 1, limit=MAX_PATH_SAMPLES,
                              bytes_each=PATH_SAMPLE_BYTES)  # the points are among them
        _, lengths = sample_between(curve, t, np.ones(n_int, dtype=np.intp))
        segments = int(samples) - 1
        share = lengths / lengths.sum() * segments
        counts = np.maximum(1, np.floor(share)).astype(np.intp)
        while counts.sum() < segments:  # largest remainders first
            counts[np.argmax(share - counts)] += 1
        while counts.sum() > segments:
            counts[np.argmax(np.where(counts > 1, counts - share, -np.inf))] -= 1
    else:
        counts = np.full(n_int, 20, dtype=np.intp)
    theta, _ = sample_between(curve, t, counts)
    return theta
