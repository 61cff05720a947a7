"""``place``: choose K so the mapped pattern meets way points and bounds (eqs. 23, 25, 26)."""

from __future__ import annotations

import dataclasses
import warnings
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from meshmap.errors import ParameterError
from meshmap.limits import (
    MAX_PATH_SAMPLES,
    MAX_SOLVER_SAMPLES,
    MAX_STARTS,
    PATH_SAMPLE_BYTES,
    SOLVER_SAMPLE_BYTES,
    START_BYTES,
    check_count,
)
from meshmap.mapping import MappedPath, map_pattern
from meshmap.patterns import Pattern
from meshmap.placement.combination import CONSTRAINED, LEAST_SQUARES
from meshmap.placement.goals import AXES, Bound, BoundSide, Waypoint, bound_sides, project_waypoints
from meshmap.placement.problem import ExtremeGoal, FlatTarget, Problem, Solution
from meshmap.placement.solver import solve
from meshmap.placement.transforms import Transform, transform_family
from meshmap.placement.within import Within, check_radius, place_within
from meshmap.surface import Surface
from meshmap.tolerances import AXIS_ALIGNED, COLLAPSED, GOAL_MET, RANK_ONE

Array = NDArray[np.float64]


@dataclass
class Placement:
    """A placed pattern and how well it meets its goals.

    Attributes
    ----------
    K : (3, 3) float
        The planar transform of eq. (9).
    path : MappedPath
        The placed pattern, sampled; the samples include each way point's theta and each
        theta where a bound is attained.
    waypoints : list of dict
        Per way point: ``point``, ``projected``, ``offset``, ``theta``, ``distance`` (from the
        path at ``theta`` to the projected point).
    bounds : list of dict
        Per bound side: ``axis``, ``side``, ``target``, ``achieved`` (the path's extreme, by
        root-finding), ``error``, ``theta``, ``kind``.
    verdict : str
        ``feasible``, ``over-determined`` or ``infeasible``.
    E_cd : float
        The paper's condition error: the sum of squared goal errors.
    method : str
        How it was found: ``general`` (screening, polish, refinement), ``separable`` (each
        row of K aimed by a global search), ``way points`` (K in closed form) or ``dense``
        (a dense cover of the way points' thetas, certified).
    optimality : dict
        ``status``: ``certified`` (the global optimum at the stated ``resolution``, with the
        count of distinct ``local_minima`` found) or ``best found`` (with ``why`` it is not
        certified).
    """

    K: Array
    path: MappedPath
    transform: str
    objective: str
    objective_value: float
    norm2: float
    waypoints: list[dict]
    bounds: list[dict]
    equations: int
    dof: int
    verdict: str
    E_cd: float
    max_error: float
    solve_time: float
    starts: int
    method: str = "general"
    optimality: dict | None = None
    waypoint_radius: float | None = None
    exact: dict | None = None
    within: dict | None = None

    def as_dict(self) -> dict:
        """JSON-ready report (the path's own report is added by the caller)."""
        out = {
            "K": self.K.tolist(),
            "transform": self.transform,
            "objective": self.objective,
            "objective_value": self.objective_value,
            "norm2": self.norm2,
            "E_cd": self.E_cd,
            "max_error": self.max_error,
            "verdict": self.verdict,
            "equations": self.equations,
            "dof": self.dof,
            "waypoints": self.waypoints,
            "bounds": self.bounds,
            "solve_time": self.solve_time,
            "starts": self.starts,
            "method": self.method,
            "optimality": self.optimality,
        }
        if self.waypoint_radius is not None:
            out.update(waypoint_radius=self.waypoint_radius, exact=self.exact,
                       within=self.within)
        return out

    @property
    def toolpath(self) -> MappedPath:
        """The placed path with this placement in its report (under ``placement``)."""
        return self.path.with_report(placement=self.as_dict())


def place(
    pattern: Pattern,
    surface: Surface,
    waypoints: ArrayLike | None = None,
    bounds: list[Bound] | None = None,
    *,
    theta_range: tuple[float, float] | None = None,
    bounds_mode: str = "exact",
    transform: str | Transform = "affine",
    objective: str = "paper",
    ordered: bool = False,
    waypoint_tolerance: float | None = None,
    project_waypoints_: bool = False,
    samples: int = 130,
    solver_samples: int = 2000,
    seed: int = 0,
    starts: int = 32,
    waypoint_radius: float | None = None,
) -> Placement:
    """Find K so that the mapped pattern passes through way points and meets bounds.

    Parameters
    ----------
    pattern : Pattern
    surface : Surface
    waypoints : (n, 3) float, optional
        World points the path must pass through (projected onto the surface first).
    bounds : list of Bound, optional
        Bounds on world coordinates (see :func:`~meshmap.placement.parse_bound`).
    theta_range : (2,) float, optional
        The pattern's range; its default when omitted.
    bounds_mode : {"exact", "inside"}
        ``exact`` (the paper): the path's extremes equal the bounds; ``inside``: stay within.
    transform : {"affine", "similarity", "rigid"} or Transform
        The family of K (6, 4 or 3 degrees of freedom), by name or as one of
        :data:`~meshmap.placement.TRANSFORMS`.
    objective : {"paper", "shape"}
        ``paper``: min ||K||_F^2; ``shape``: least departure of M from a scaled rotation.
    ordered : bool
        Visit the way points in the given order along theta.
    waypoint_tolerance : float, optional
        Largest accepted way point offset from the surface (default 1e-3 of its size).
    project_waypoints_ : bool
        Accept way points farther off than the tolerance (they are projected).
    samples : int
        Samples of the exported path (evenly spaced by arc length, plus the goals' thetas).
    solver_samples : int
        Samples that bracket the extremes for root-finding.
    seed : int
        Seed of the starts (the result is deterministic for a seed).
    starts : int
        Starts of the search; more find better placements where there are many local optima
        (several way points), at a cost in time.
    waypoint_radius : float, optional
        R >= 0: pass each way point within R (the 3D distance from its projection to the
        nearest point of the path) with the least objective, instead of exactly
        (:mod:`meshmap.placement.within`: the exact placement first, then cone programs for
        fixed thetas). None or 0: exactly, the placement as without it. Affine or similarity
        K, way points without bounds.

    Returns
    -------
    Placement

    Raises
    ------
    ParameterError
        Way points off the surface, bounds outside it, on a pattern of several pieces or at
        a piecewise-linear surface's extreme reached on no point or straight ridge, no goals,
        a placement that would collapse the pattern, or a way point radius that is not a
        finite length >= 0, comes without way points, with bounds or a rigid K, or cannot be
        met.
    UnknownNameError
        An unknown transform or objective.
    """
    tr = transform_family(transform)
    Q, q0 = tr.objective(objective)
    check_count(samples, "samples", minimum=2, limit=MAX_PATH_SAMPLES,
                bytes_each=PATH_SAMPLE_BYTES)
    check_count(solver_samples, "solver samples", minimum=2, limit=MAX_SOLVER_SAMPLES,
                bytes_each=SOLVER_SAMPLE_BYTES)
    check_count(starts, "starts", minimum=1, limit=MAX_STARTS, bytes_each=START_BYTES)
    check_count(seed, "seed", minimum=0, limit=2**63 - 1)
    radius = check_radius(waypoint_radius, waypoints is not None, bool(bounds), tr)
    if theta_range is None:
        theta_range = pattern.default_theta
    theta_range = (float(theta_range[0]), float(theta_range[1]))
    if not theta_range[1] > theta_range[0]:
        raise ParameterError(f"theta range must increase, got {theta_range}")
    pieces = len(pattern.piece_ranges(*theta_range))
    if bounds and pieces > 1:
        raise ParameterError(
            f"bounds on a pattern of {pieces} pieces are not supported (the path's extremes"
            " would be sought on the travels between them too); place it through way points"
        )
    wps = [] if waypoints is None else project_waypoints(
        surface, waypoints, waypoint_tolerance, project_waypoints_)
    sides = bound_sides(surface, list(bounds or []), bounds_mode)
    if not wps and not any(s.kind != "always" for s in sides):
        raise ParameterError("nothing to place: give way points or bounds the path must meet")
    periods = surface.domain().periods
    rims, goals, across = _side_goals(sides, bounds_mode, periods)
    targets = [FlatTarget(w.uv, waypoint=w) for w in wps] + rims
    equations = len(wps) + (sum(s.kind != "always" for s in sides) if bounds_mode == "exact"
                            else 0)
    over = equations > tr.dof
    if over:
        warnings.warn(
            f"over-determined: {equations} equations (way points count 1 each, exact bounds 1"
            f" each) for the {tr.dof} degrees of freedom of"
            f" {'an' if tr.name[0] in 'aeiou' else 'a'} {tr.name} K; solving in the"
            " least-squares sense, each miss is reported"
            + ("; the placement within the way point radius starts from it" if radius else ""),
            UserWarning, stacklevel=2)
    problem = Problem(
        pattern=pattern, surface=surface, transform=tr, Q=Q, q0=q0, theta_range=theta_range,
        targets=targets, goals=goals, across=across, ordered=ordered, samples=solver_samples,
        combination=LEAST_SQUARES if over else CONSTRAINED, periods=periods, scale=surface.size,
    )
    sol = solve(problem, seed=seed, n_starts=starts)
    exact = found = None
    if radius:
        exact = sol
        sol, found = _solve_within(problem, sol, wps, radius)
    K = tr.K(sol.p)
    extent = pattern(np.linspace(*theta_range, 257))
    flat = _check_not_collapsed(K, float(np.ptp(extent, axis=0).max()), surface.size)
    extra = [sol.target_theta] + [e.theta[e.best: e.best + 1] for e in sol.extremes]
    path = map_pattern(surface, pattern, theta_range, samples=samples, K=K,
                       include_theta=np.concatenate(extra), allow_flat=flat)
    placed = _report(problem, sol, K, path, wps, sides, bounds_mode, objective, equations, over)
    return placed if found is None else _within_report(placed, tr.K(exact.p), exact, found,
                                                       radius)


def _solve_within(problem: Problem, sol: Solution, wps: list[Waypoint], radius: float
                  ) -> tuple[Solution, Within]:
    """The exact solution ``sol`` moved to the least objective within ``radius``."""
    k = len(wps)
    found = place_within(problem, sol.p, sol.target_theta[:k],
                         np.array([w.projected for w in wps]), radius)
    return dataclasses.replace(
        sol, p=found.p, target_theta=found.theta, objective=found.objective,
        seconds=sol.seconds + found.seconds, method="within radius",
        optimality={"status": "best found",
                    "why": "convex only for fixed thetas: started from the exact placement's"
                           " thetas, alternated with re-projections"}), found


def _within_report(placed: Placement, K: Array, exact: Solution, found: Within, radius: float
                   ) -> Placement:
    """The placement's report with each way point's radius, distance and activity, the
    misses measured beyond the radius, and the exact placement beside it."""
    errors = []
    for row, r_lin, active in zip(placed.waypoints, found.linear_radius, found.active):
        row.update(radius=radius, active=bool(active), linear_radius=float(r_lin))
        errors.append(max(0.0, row["distance"] - radius))
    errors_arr = np.array(errors)
    max_error = float(np.max(errors_arr))
    return dataclasses.replace(
        placed, verdict="feasible" if max_error <= GOAL_MET * placed.path.surface.size
        else "infeasible", E_cd=float(errors_arr @ errors_arr), max_error=max_error,
        waypoint_radius=radius,
        exact={"K": K.tolist(), "norm2": float(np.sum(K**2)), "objective_value": exact.objective,
               "method": exact.method, "optimality": exact.optimality,
               "solve_time": exact.seconds},
        within=found.report())


def _side_goals(sides: list[BoundSide], mode: str, periods: tuple[float | None, float | None]
                ) -> tuple[list[FlatTarget], list[ExtremeGoal], list[Array]]:
    """The solver's goals for the bound sides: point rims as flat targets, the others as
    goals on an extreme (a line rim on the flat coordinate across its ridge)."""
    rims: list[FlatTarget] = []
    goals: list[ExtremeGoal] = []
    across: list[Array] = []
    for s in sides:
        if s.kind == "level":
            goals.append(ExtremeGoal(s.axis, s.side, s.value,
                                     "equal" if mode == "exact" else "below", s))
        elif s.kind == "rim-point":
            rims.append(FlatTarget(s.ridge_uv, side=s))
        elif s.kind == "rim-line":
            column = 3 + len(across)
            across.append(s.across)
            value = float(s.across @ s.ridge_uv)
            period = next((abs(per) for axis, per in enumerate(periods)
                           if per and abs(abs(s.across[axis]) - 1) < AXIS_ALIGNED), None)
            for which in (1.0, -1.0):  # the path's range across the line contains it
                goals.append(ExtremeGoal(column, which, value, "reach", s, period))
    return rims, goals, across


def _check_not_collapsed(K: Array, pattern_size: float, surface_size: float) -> bool:
    """Refuse an M of rank 0 (the placed pattern at most ``COLLAPSED`` of the surface's
    size); warn (and return True) when M has rank 1."""
    sv = np.linalg.svd(K[:2, :2], compute_uv=False)
    if sv[0] * pattern_size <= COLLAPSED * surface_size:
        raise ParameterError(
            "the placement collapses the pattern to a point (M = 0): the goals do not fix its"
            " size; add goals, use exact bounds, or --transform rigid"
        )
    if sv[1] > RANK_ONE * sv[0]:
        return False
    warnings.warn(
        f"the least ||K||^2 flattens the pattern onto a line (M has rank 1: singular values"
        f" {sv[0]:.6g} and {sv[1]:.3g}); the path runs back and forth along one curve. To keep"
        " the pattern's shape use --transform similarity or --objective shape",
        UserWarning, stacklevel=3)
    return True


def _report(problem: Problem, sol: Solution, K: Array, path: MappedPath, wps: list[Waypoint],
            sides: list[BoundSide], mode: str, objective: str, equations: int,
            over: bool) -> Placement:
    surface = problem.surface
    wp_rows, bound_rows, errors = [], [], []
    th = sol.target_theta
    for i, w in enumerate(wps):
        at = surface.point(problem.flat(sol.p, th[i: i + 1]))[0]
        d = float(np.linalg.norm(at - w.projected))
        errors.append(d)
        wp_rows.append({"point": w.point.tolist(), "projected": w.projected.tolist(),
                        "offset": w.offset, "theta": float(th[i]), "distance": d})
    # every bound checked on the continuous path, independently of how it was solved
    world = [(s.axis, s.side) for s in sides]
    found = problem.extremes(sol.p, world) if world else []
    unresolved = max((e.unresolved for e in found), default=0)
    if unresolved:
        warnings.warn(
            f"the placed path crosses edges of the {surface.map_name} chart too densely for its"
            f" {problem.samples} solver samples: between {unresolved} pairs of them its"
            " extremes are approximate; raise --solver-samples", UserWarning, stacklevel=3)
    for s, e in zip(sides, found):
        achieved, theta = float(e.value[e.best]), float(e.theta[e.best])
        if mode == "exact" and s.kind != "always":
            err = abs(achieved - s.value)
        else:
            err = max(0.0, s.side * (achieved - s.value))
        errors.append(err)
        bound_rows.append({"axis": AXES[s.axis], "side": "max" if s.side > 0 else "min",
                           "target": s.value, "kind": s.kind, "mode": mode,
                           "achieved": achieved, "error": err, "theta": theta})
    errors_arr = np.array(errors) if errors else np.zeros(1)
    max_error = float(np.max(errors_arr))
    if over:
        verdict = "over-determined"
    elif max_error <= GOAL_MET * surface.size:
        verdict = "feasible"
    else:
        verdict = "infeasible"
    return Placement(
        K=K, path=path, transform=problem.transform.name,
        objective=objective,
        objective_value=sol.objective, norm2=float(np.sum(K**2)),
        waypoints=wp_rows, bounds=bound_rows, equations=equations, dof=problem.transform.dof,
        verdict=verdict, E_cd=float(np.sum(errors_arr**2)), max_error=max_error,
        solve_time=sol.seconds, starts=sol.starts, method=sol.method,
        optimality=sol.optimality,
    )
