"""Solve for the planar transform: screen many starts, polish the best, refine the best.

See :mod:`.problem` for the goals, :mod:`.screening` and :mod:`.polish` for the two stages.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from meshmap.placement import dense, targets
from meshmap.placement.combination import COMPROMISE, EXACT_COMPROMISE, GoalCombination
from meshmap.placement.goals import AXES
from meshmap.placement.polish import polish, refine
from meshmap.placement.problem import (
    Array,
    Problem,
    Solution,
    evaluate,
    rank_key,
    target_thetas,
)
from meshmap.placement.screening import screen, starts
from meshmap.placement.separable import reaim, separable_rows
from meshmap.tolerances import DIVERGED, NEAR_FEASIBLE, SAME_START, UNMET

#: Starts for the screening, and how many of the best are polished (way points alone are
#: cheap to polish, and their local optima many: more of them).
STARTS = 32
POLISHED = 3
POLISHED_TARGETS_ONLY = 12
#: Rounds of each candidate compromise's refinement (they choose the basin; the best of them
#: is finished, :func:`_finishing`). Two, three and eight (a refinement's own) gave every
#: result of ``place_cases.py --infeasible --bounded 45`` the same to the bit, eight in
#: 1.3-1.7x the time of two where a compromise was sought; one moved two feasible
#: placements by rounding.
CANDIDATE_ROUNDS = 2
#: A start whose least-squares refinement still misses a goal by more than this fraction of
#: the size (a thousand times the tolerance of a met goal) cannot meet the goals: its
#: constrained refinement is skipped.
PROBE_MISSED = 1e-6
#: A way point beyond a bound side the whole path keeps by more than this fraction of the size
#: makes the placement infeasible, known before any search (a thousand times the tolerance of
#: a met goal: the path meets a way point only to that tolerance).
CONFLICT = 1e-6


def solve(problem: Problem, seed: int = 0, n_starts: int = STARTS,
          n_polished: int | None = None) -> Solution:
    """Screen ``n_starts`` starts, polish the best ``n_polished`` distinct ones, refine the
    best of those (:func:`refine`) and return it.

    Separable goals (:mod:`.separable`): every start is re-aimed by a global search over the
    rows' directions, and the best is refined directly (polished first only if that fails).
    Way points alone (:mod:`.targets`): K is eliminated in closed form and the way points'
    thetas are searched from every start.

    Where :mod:`.dense` applies (way points alone, affine or similarity K, at most as many
    way points as parameters), its certified global optimum is returned instead; the
    solution's ``optimality`` says which (``certified`` or ``best found`` with why).

    Way points with bounds: the way points alone are placed first; that optimum is returned
    when the bounds are inside ones it keeps (:func:`_bounds_inactive`), else it is one more
    start (:func:`_from_free`). A way point beyond a bound side the whole path keeps
    (:func:`way_point_conflicts`) makes the placement infeasible before the search, said in
    ``optimality["infeasible"]``.
    """
    t0 = time.perf_counter()
    free = _without_bounds(problem, seed, n_starts, n_polished)
    inactive = _bounds_inactive(problem, free)
    if inactive is not None:
        inactive.seconds = time.perf_counter() - t0
        return inactive
    why = dense.why_not(problem)
    if why is None:
        # way points alone: the dense method's certified optimum (starts are not needed)
        found = dense.solve_dense(problem)
        if found is not None:
            found.starts = 0
            found.seconds = time.perf_counter() - t0
            return found
        why = "no consistent thetas at the dense grid's resolution"
    conflicts = way_point_conflicts(problem)
    solution = _solve_local(problem, seed, n_starts, n_polished, free, bool(conflicts))
    solution.optimality = {"status": "best found", "why": why}
    if conflicts:
        solution.optimality["infeasible"] = "; ".join(conflicts)
    solution.seconds = time.perf_counter() - t0
    return solution


def _finishing(problem: Problem) -> GoalCombination:
    """How the best compromise found is finished: with every exact bound's miss counted at
    whichever extreme is global (:data:`EXACT_COMPROMISE`), except for a rigid K (its norm
    is an equality, which would leave the rounds to SLSQP) or without exact bounds, where
    the compromise's own rounds finish it."""
    if any(g.mode == "equal" for g in problem.goals) and not problem.transform.unit_scale:
        return EXACT_COMPROMISE
    return COMPROMISE


def way_point_conflicts(problem: Problem) -> list[str]:
    """Way points whose own x, y or z breaks a bound side that the whole path must keep (an
    inside bound, or an exact bound, whose extreme is the path's), by more than
    :data:`CONFLICT` of the size: no placement through them meets it. In words."""
    out = []
    for i, t in enumerate(problem.targets, 1):
        if t.waypoint is None:
            continue
        for g in problem.goals:
            if g.column >= len(AXES) or g.mode not in ("below", "equal"):
                continue
            excess = g.side * (float(t.waypoint.projected[g.column]) - g.value)
            if excess > CONFLICT * problem.scale:
                out.append(f"way point {i} is {excess:.3g} {'above' if g.side > 0 else 'below'}"
                           f" the {AXES[g.column]} {'max' if g.side > 0 else 'min'}"
                           f" {g.value:.6g} that the path must keep")
    return out


def _without_bounds(problem: Problem, seed: int, n_starts: int, n_polished: int | None
                    ) -> Solution | None:
    """For way points with bounds: the placement through the way points alone (certified
    where :mod:`.dense` applies), else None. Also None for an over-determined placement with
    bounds other than ``inside`` ones: the start from it (:func:`_from_free`) is for goals met
    as constraints, and on Fig. 4 (six way points, four bound sides) it tripled the time for
    the same compromise."""
    if not problem.goals or not problem.targets:
        return None
    if any(t.waypoint is None for t in problem.targets):
        return None
    inside_only = all(g.mode == "below" for g in problem.goals)
    if not inside_only and not problem.combination.equations_constrained:
        return None
    return solve(dataclasses.replace(problem, goals=[], across=[]), seed, n_starts, n_polished)


def _bounds_inactive(problem: Problem, free: Solution | None) -> Solution | None:
    """Way points with ``inside`` bounds only: the placement without the bounds (``free``),
    when its path keeps inside them, with the bounds' extremes (None otherwise).

    Inside bounds are inequalities: adding them cannot lower the least objective, so an
    optimum of the way points alone that meets them is an optimum with them, and its
    certificate (:mod:`.dense`) carries over. Bounds that are not inactive cost the solve
    without them on top of the general search (where it is a start, :func:`_solve_local`)."""
    if free is None or any(g.mode != "below" for g in problem.goals):
        return None
    bounded = evaluate(problem, free.p, free.target_theta)
    if not problem.met(bounded):
        return None
    return dataclasses.replace(bounded, starts=free.starts, method=free.method, optimality=dict(
        free.optimality or {}, bounds="inactive: the optimum without them keeps inside them"))


def _from_free(problem: Problem, compromise: Problem, free: Solution
               ) -> tuple[Solution | None, Solution | None]:
    """From the way points' optimum without the bounds (a start near the least ``p^T Q p``,
    whose path is bent onto the bounds: where the screened starts' polish runs off after goals
    it cannot meet exactly, this one often meets them all), the candidate and a compromise.

    The least-squares compromise of every goal is solved from it; when that meets every
    goal, the constrained refinement from it is the candidate (else None), and the compromise
    is one more for the least-squares fallback. (Over-determined placements, solved in the
    least-squares sense, have no such start: :func:`_without_bounds`.) ``compromise``: the
    problem with its goals combined as the compromise."""
    # a solution's misses do not depend on how the goals are combined: the compromise is
    # the constrained refinement's start as it is
    least = refine(compromise, evaluate(compromise, free.p, free.target_theta))
    if not problem.met(least):
        return None, least
    refined = refine(problem, least)
    return (refined if problem.met(refined) else least), least


def _solve_local(problem: Problem, seed: int, n_starts: int, n_polished: int | None,
                 free: Solution | None = None, infeasible: bool = False) -> Solution:
    """The local searches of :func:`solve` (where the dense method does not apply), with the
    way points' optimum without the bounds (``free``) as one more start where given;
    ``infeasible`` (known beforehand: :func:`way_point_conflicts`) goes straight to the
    least-squares compromise."""
    t0 = time.perf_counter()
    if n_polished is None:
        n_polished = POLISHED if problem.goals else POLISHED_TARGETS_ONLY
    p, violation = screen(problem, starts(problem, n_starts, np.random.default_rng(seed)))
    rows = separable_rows(problem, p)
    if rows:
        p = reaim(problem, p, rows)
    objective = np.einsum("si,ij,sj->s", p, problem.Q, p)
    near = violation < NEAR_FEASIBLE * problem.scale
    rank = np.lexsort((objective, np.where(near, 0.0, violation)))
    chosen: list[Array] = []
    for i in rank:
        if len(chosen) == n_polished:
            break
        if np.all(np.isfinite(p[i])) and all(
                np.linalg.norm(p[i] - c) > SAME_START * (1 + np.linalg.norm(c)) for c in chosen):
            chosen.append(p[i])
    solution = None
    if targets.applies(problem):
        # way points alone: K in closed form, the thetas searched from every start (each is
        # cheap, and the local optima many)
        direct = targets.solve_targets(problem, [p[i] for i in rank if np.all(np.isfinite(p[i]))])
        if problem.met(direct):
            solution = dataclasses.replace(direct, method="way points")
    if rows:
        # re-aimed starts are at the best orientation for their ranges with every goal
        # nearly met: the windows' careful walk is not needed, the tracked solve finishes
        direct = refine(problem, evaluate(problem, chosen[0], target_thetas(problem, chosen[0])))
        if problem.met(direct):
            solution = dataclasses.replace(direct, method="separable")
    polished = [] if solution is not None else sorted(
        (polish(problem, c) for c in chosen), key=lambda x: rank_key(problem, x))
    least = None
    compromise = dataclasses.replace(problem, combination=COMPROMISE)
    if free is not None and solution is None and problem.combination.equations_constrained:
        # the start from the way points' own optimum competes with the polished ones (which
        # are still refined, from the best, until one meets every goal)
        solution, least = _from_free(problem, compromise, free)
    # a polish that ran off (goals missed by a thousand sizes) is not worth refining
    kept = [c for c in polished if c.violation <= DIVERGED * problem.scale]
    polished = kept or polished[:1]
    # goals no polished start comes near are not met by refining either: straight to the
    # least-squares compromise
    hopeless = (bool(polished) and problem.combination.equations_constrained
                and (infeasible or min(c.violation for c in polished) > UNMET * problem.scale))
    # refine the best; while the result misses a goal, the next best too. A start that
    # misses a goal is refined in the least-squares sense first: where that still misses one
    # (by more than PROBE_MISSED), its constrained refinement (several times the cost) is
    # skipped, and the least-squares result waits for the compromise
    probed: dict[int, Solution] = {}
    for i, candidate in enumerate([] if hopeless else polished):
        if problem.combination.equations_constrained and not problem.met(candidate):
            probed[i] = refine(compromise, candidate)
            if probed[i].violation > PROBE_MISSED * problem.scale:
                continue
        refined = refine(problem, candidate)
        if solution is None or rank_key(problem, refined) < rank_key(problem, solution):
            solution = refined
        if problem.combination.settled(solution, problem.scale):
            break
    if solution is None:  # hopeless, or no start could meet every goal
        solution = polished[0]
    if not problem.combination.settled(solution, problem.scale):
        # no start meets every goal: the best compromise is the least-squares one
        # from the best two polished starts polished again in the least-squares sense, and from
        # the best three refined as they are (their basins differ: any may be the best), in a
        # few rounds each; the best of them is finished
        tried = [refine(compromise, polish(compromise, c.p), CANDIDATE_ROUNDS)
                 for c in polished[:2]]
        tried += [probed[i] if i in probed else refine(compromise, c, CANDIDATE_ROUNDS)
                  for i, c in enumerate(polished[:3])]
        tried += [least] if least is not None else []
        fallback = min(tried, key=lambda x: rank_key(compromise, x))
        if not problem.met(fallback):
            finishing = dataclasses.replace(problem, combination=_finishing(problem))
            finished = refine(finishing, evaluate(finishing, fallback.p, fallback.target_theta))
            if rank_key(compromise, finished) < rank_key(compromise, fallback):
                fallback = finished
        if rank_key(compromise, fallback) < rank_key(compromise, solution):
            solution = fallback
    solution.starts = n_starts
    solution.seconds = time.perf_counter() - t0
    return solution
