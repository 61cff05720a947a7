"""Way points within a radius: the least objective with each way point passed within R.

The exact placement (:func:`meshmap.placement.place`) passes every way point; measured way
points are not exact, so a user may instead ask that the path pass within a distance R of
each. For fixed thetas the placed pattern is linear in K's parameters ``p``
(``uv_j = B(r(theta_j)) p``), and "within R", the distance from the way point ``x_j`` to the
path's point linearised at a point ``y_j`` of the path (J the surface's 3x2 Jacobian there),
is a second-order cone::

    minimise    p^T Q p                        (the objective; ||E p||^2 with E^T E = Q)
    subject to  ||S(y_j) - x_j + J(y_j) (B_j p - y_j)|| <= r_j

solved by :func:`meshmap.convex.solve_within`. It starts from the exact placement's ``p`` and
thetas (that ``p`` is feasible there: the first solve is never worse) and alternates:

1. solve the cone program linearised at the last ``p``'s path points at the current thetas,
   with radii ``r_j = R``;
2. measure each way point's true distance: the nearest point of the placed path in 3D (a
   dense search of the solver's samples, refined by golden sections); a way point whose true
   distance came out above R (the linearisation's error) has its ``r_j`` shrunk by the ratio,
   and the program is solved again;
3. move to the nearest thetas (at the last ``p`` the linearised distance there is the true
   one, at most R: that ``p`` stays feasible, so the objective cannot rise but by the
   linearisation's error), proposing first the thetas of a joint step of ``p`` and the thetas
   (the path linear in each theta's step, within a trust region), kept where the cone
   program there is lower;

until the thetas or the objective settle, or ``CONE_PROGRAMS`` have been solved. At a fixed
point the linearised distances are the true ones, so it meets the first-order conditions of
the true problem. The best ``p`` whose true distances are all within R is returned (the exact
placement's when no cone solution is). Convex only for fixed thetas: the result is the best
found, not a certified optimum.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from meshmap.convex import SOLVER, solve_within
from meshmap.errors import ParameterError
from meshmap.placement.problem import Array, Problem
from meshmap.placement.transforms import Transform
from meshmap.tolerances import WITHIN_ACTIVE, WITHIN_SETTLED, WITHIN_SHRINK

#: Most cone programs solved by the alternation (each takes a few tens of milliseconds).
CONE_PROGRAMS = 40
#: Largest step of a theta in the joint proposal, a fraction of the theta range (the trust
#: region is doubled up to it after a proposal that lowered the objective, quartered after
#: one that did not).
TRUST = 3e-3
#: Golden-section steps refining each nearest theta (the bracket shrinks by 0.618 a step).
GOLDEN_STEPS = 60
_GOLDEN = (np.sqrt(5.0) - 1.0) / 2.0


@dataclass
class Within:
    """The placement within the radius.

    Attributes
    ----------
    p : (size,) float
        K's parameters.
    theta : (k,) float
        Each way point's nearest theta on the placed path (in 3D).
    distance : (k,) float
        The true distance from each projected way point to the path's point at ``theta``.
    linear_radius : (k,) float
        Each way point's radius in the cone program that gave ``p`` (R, or less where the
        linearisation's error was taken off).
    active : (k,) bool
        Each way point's cone constraint is tight (to ``WITHIN_ACTIVE`` of its radius).
    objective : float
        ``p^T Q p + c``.
    rounds : int
        Cone programs solved (a round of the alternation solves two or more).
    from_cone : bool
        ``p`` is a cone program's solution (False: the exact placement's ``p`` was the best
        within the radius).
    seconds : float
    """

    p: Array
    theta: Array
    distance: Array
    linear_radius: Array
    active: Array
    objective: float
    rounds: int
    from_cone: bool
    seconds: float = 0.0

    def report(self) -> dict:
        """The alternation's figures for the placement's report (``placement.within``)."""
        return {"rounds": self.rounds, "from_cone": self.from_cone, "solver": SOLVER,
                "solve_time": self.seconds}


def check_radius(radius: float | None, waypoints: bool, bounds: bool, transform: Transform
                 ) -> float:
    """The way point radius as a float (0 for none), or a one-line refusal.

    Parameters
    ----------
    radius : float or None
    waypoints, bounds : bool
        Whether the placement has way points, bounds.
    transform : Transform

    Raises
    ------
    ParameterError
        A radius that is not a finite length >= 0, or one > 0 without way points, with
        bounds or with a rigid K.
    """
    if radius is None:
        return 0.0
    try:
        value = float(radius)
    except (TypeError, ValueError):
        raise ParameterError(f"the way point radius must be a length, got {radius!r}") from None
    if not (math.isfinite(value) and value >= 0):
        raise ParameterError(f"the way point radius must be a finite length >= 0, got {radius}")
    if not waypoints:
        raise ParameterError("a way point radius needs way points (--waypoints)")
    if value > 0 and bounds:
        raise ParameterError("a way point radius with bounds is not supported: give way points"
                             " alone, or no radius")
    if value > 0 and transform.unit_scale:
        raise ParameterError(f"a way point radius needs K linear in its parameters: a"
                             f" {transform.name} K is not (a^2 + b^2 = 1); use --transform"
                             " similarity or affine")
    return value


def place_within(problem: Problem, p0: Array, theta0: Array, projected: Array,
                 radius: float) -> Within:
    """The least objective with each way point within ``radius`` (see the module docstring).

    Parameters
    ----------
    problem : Problem
        The placement problem of way points alone (no bounds), for a family linear in ``p``.
    p0, theta0 : (size,), (k,) float
        The exact placement's parameters and its way points' thetas.
    projected : (k, 3) float
        The way points' projections onto the surface.
    radius : float
        R > 0.

    Returns
    -------
    Within

    Raises
    ------
    ParameterError
        When no cone program from the exact thetas has a solution and the exact placement
        itself misses a way point by more than R.
    """
    t0 = time.perf_counter()
    E = np.linalg.cholesky(problem.Q).T  # ||E p||^2 = p^T Q p
    k = len(projected)
    solves = 0

    def true_cost(p: Array):
        def cost(th: Array) -> Array:
            d = problem.surface.point(problem.flat(p, th)) - projected[:, None, :]
            return np.sum(d * d, axis=-1)
        return cost

    def objective(p: Array) -> float:
        return float(p @ problem.Q @ p) + problem.q0

    def within_at(theta: Array, p_ref: Array) -> Within | None:
        """The cone program linearised at ``p_ref``'s path points at ``theta``, its radii
        shrunk until every true distance is within R (None when it has no solution)."""
        nonlocal solves
        r = np.full(k, float(radius))
        while solves < CONE_PROGRAMS:
            solves += 1
            try:
                p, residual, _ = _cone(problem, E, projected, p_ref, theta, r, radius)
            except ParameterError:
                return None
            near, d2 = _nearest(problem, true_cost(p), theta)
            d = np.sqrt(d2)
            far = ~(d <= radius)
            if not np.any(far):
                return Within(p, near, d, r, residual >= (1 - WITHIN_ACTIVE) * r, objective(p),
                              0, True)
            # the linearisation's error: shrink those radii, solve again
            r[far] *= np.where(np.isfinite(d[far]), radius / d[far], 0.5) * (1 - WITHIN_SHRINK)
        return None

    d0 = np.sqrt(true_cost(p0)(theta0[:, None])[:, 0])
    exact = None
    if np.all(d0 <= radius):
        exact = Within(p0, theta0, d0, np.full(k, float(radius)), np.zeros(k, bool),
                       objective(p0), 0, False)
    current = within_at(theta0, p0)
    if current is None:
        if exact is None:
            raise ParameterError(
                f"no placement passes every way point within {radius:.6g} (from the exact"
                " placement's thetas): raise --waypoint-radius")
        current = exact
    largest = TRUST * (problem.theta_range[1] - problem.theta_range[0])
    trust = largest
    while solves < CONE_PROGRAMS:
        # a joint step of p and the thetas proposes new thetas; where the cone program there
        # is not lower, each theta at its nearest point (the last p is feasible there: the
        # objective cannot rise but by the linearisation's error)
        found = None
        try:
            p_joint, _, stepped = _cone(problem, E, projected, current.p, current.theta,
                                        np.full(k, float(radius)), radius, trust)
            solves += 1
            proposed, _ = _nearest(problem, true_cost(p_joint), stepped)
            found = within_at(proposed, current.p)
        except ParameterError:
            pass
        joint = found is not None and found.objective < current.objective
        if not joint:
            found = within_at(current.theta, current.p)
        trust = min(2 * trust, largest) if joint else 0.25 * trust
        if found is None or not found.objective < current.objective:
            break
        moved = np.max(np.abs(found.theta - current.theta) / (1 + np.abs(current.theta)))
        gain = current.objective - found.objective
        current = found
        if moved <= WITHIN_SETTLED or gain <= WITHIN_SETTLED * abs(current.objective):
            break
    if exact is not None and exact.objective < current.objective:
        current = exact
    current.rounds = solves
    current.seconds = time.perf_counter() - t0
    return current


def _cone(problem: Problem, E: Array, projected: Array, p_ref: Array, theta: Array,
          r: Array, radius: float, trust: float | None = None
          ) -> tuple[Array, Array, Array]:
    """Solve the cone program for fixed thetas: ``(p, each cone's linearised distance,
    theta)``; with ``trust``, the thetas move too (``theta + delta``, ``|delta| <= trust``,
    the path linear in ``delta`` at ``p_ref``: a proposal of better thetas).

    Each way point's distance is linearised at the path's point ``y_j = S(B_j p_ref)``:
    ``||S(y_j) - x_j + J(y_j) (B_j p - y_j)||``, the true distance at ``p_ref`` and its
    first-order change (no period shift: ``y_j`` is on the path). The program is solved for
    ``x = (p - p_ref) / s`` with its cone rows in units of R, and its objective scaled to
    about 1: for a small R the feasible set is a small ball around ``p_ref``, and in these
    units the solver's tolerances are fractions of R, not of p.
    """
    tr = problem.transform
    k, d = len(projected), tr.size
    basis = tr.basis(problem.pattern(theta))  # (k, 2, size)
    at = np.einsum("kjd,d->kj", basis, p_ref)
    points, jac = problem.surface.point_and_jacobian(at)
    A = np.einsum("kij,kjd->kid", jac, basis).reshape(3 * k, d)
    b = (np.einsum("kij,kj->ki", jac, at) - (points - projected)).reshape(3 * k)
    s = radius / max(float(np.max(np.linalg.norm(A, axis=0))), np.finfo(float).tiny)
    g = s * float(np.linalg.norm(E, 2))
    c = 1.0 / np.sqrt(g * (float(np.linalg.norm(E @ p_ref)) + g))
    rows, rhs, radii = A * (s / radius), (b - A @ p_ref) / radius, r / radius
    objective = c * s * E
    if trust is not None:
        # each theta's step: the path's point moves by J M r'(theta) delta
        along = np.einsum("kij,kj->ki", jac,
                          problem.pattern.derivative(theta) @ tr.linear_part(p_ref).T)
        steps = np.zeros((3 * k, k))
        steps[np.arange(3 * k), np.repeat(np.arange(k), 3)] = (along * (trust / radius)).ravel()
        box = np.zeros((3 * k, d + k))
        box[3 * np.arange(k), d + np.arange(k)] = 1.0
        rows = np.vstack([np.hstack([rows, steps]), box])
        rhs = np.concatenate([rhs, np.zeros(3 * k)])
        radii = np.concatenate([radii, np.ones(k)])
        objective = np.hstack([objective, np.zeros((len(E), k))])
    sol = solve_within(objective, -c * (E @ p_ref), rows, rhs, 3, radii)
    p = p_ref + s * sol.x[:d]
    theta_out = theta if trust is None else theta + trust * sol.x[d:]
    residual = np.linalg.norm((A @ p - b).reshape(k, 3), axis=1)
    return p, residual, theta_out


def _nearest(problem: Problem, cost, theta: Array) -> tuple[Array, Array]:
    """Each way point's theta of least ``cost`` (squared distances, ``(k, m) -> (k, m)``):
    the nearest of the solver's samples (on the pattern's pieces), refined by golden sections
    between its neighbours. With ``ordered`` way points, each searches only between the
    midpoints to its neighbours' current thetas, so the order is kept."""
    grid = problem.theta
    k, n = len(theta), len(grid)
    values = cost(np.broadcast_to(grid, (k, n)))
    values = np.where(np.isnan(values), np.inf, values)
    lo = np.full(k, -np.inf)
    hi = np.full(k, np.inf)
    if problem.ordered and k > 1:
        mids = 0.5 * (theta[1:] + theta[:-1])
        lo[1:], hi[:-1] = mids, mids
        values = np.where((grid >= lo[:, None]) & (grid <= hi[:, None]), values, np.inf)
    i = np.argmin(values, axis=1)
    rows = np.arange(k)
    best_t, best_v = grid[i], values[rows, i]
    a = np.maximum(grid[np.maximum(i - 1, 0)], lo)
    b = np.minimum(grid[np.minimum(i + 1, n - 1)], hi)
    for _ in range(GOLDEN_STEPS):
        left, right = b - _GOLDEN * (b - a), a + _GOLDEN * (b - a)
        f = cost(np.stack([left, right], axis=1))
        lower = ~(f[:, 0] > f[:, 1])
        a, b = np.where(lower, a, left), np.where(lower, right, b)
    t = 0.5 * (a + b)
    v = cost(t[:, None])[:, 0]
    keep = (v < best_v) & ~problem.pattern.on_travel(t)
    return np.where(keep, t, best_t), np.where(keep, v, best_v)
