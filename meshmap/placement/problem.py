"""The placement problem: its goals, the path's columns, and how far a K is from meeting them.

Unknowns are the transform's parameters ``p`` (see :mod:`.transforms`) and one theta per flat
target (a way point, or a point-shaped rim). Goals are:

* **flat targets**: ``uv(theta_i) = target_i`` (modulo the chart's periods), linear in ``p`` for
  a fixed theta;
* **extreme goals** on a column along the path (a world coordinate, or the flat coordinate
  across a ridge line): ``equal`` (exact bounds: the global extreme equals the value, every
  other local extreme stays inside), ``below`` (inside bounds: every local extreme stays
  inside) and ``reach`` (a ridge line: the path's range across it contains the line).

:func:`evaluate` measures every goal on the continuous path, extremes located by root-finding
(:mod:`.extremes`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from meshmap.patterns import Pattern
from meshmap.placement import piecewise
from meshmap.placement.combination import CONSTRAINED, GoalCombination
from meshmap.placement.extremes import Extremes, locate_extremes
from meshmap.placement.goals import BoundSide, Waypoint
from meshmap.placement.transforms import Transform
from meshmap.surface import Surface
from meshmap.tolerances import GOAL_MET

Array = NDArray[np.float64]

#: Theta arrays whose pattern points a problem keeps (a solver's windows and samples), and
#: the least size of an array kept.
RECENT = 4
CACHED_SIZE = 64


@dataclass
class FlatTarget:
    """``uv(theta) = target`` modulo the periods: a way point or a point-shaped rim."""

    target: Array  # (2,)
    waypoint: Waypoint | None = None
    side: BoundSide | None = None


@dataclass
class ExtremeGoal:
    """A goal on the extreme of one column along the path (see the module docstring)."""

    column: int
    side: float  # +1: the path's maximum, -1: its minimum
    value: float
    mode: str  # "equal", "below" or "reach"
    bound: BoundSide
    #: The value repeats with this period (a ridge line on a periodic chart).
    period: float | None = None


@dataclass
class Problem:
    """Everything the solver needs, in one place."""

    pattern: Pattern
    surface: Surface
    transform: Transform
    Q: Array
    q0: float
    theta_range: tuple[float, float]
    targets: list[FlatTarget]
    goals: list[ExtremeGoal]
    #: Unit flat directions: column ``3 + j`` is ``across[j] . uv`` (ridge lines).
    across: list[Array] = field(default_factory=list)
    ordered: bool = False
    samples: int = 2000
    #: How the goals are combined: met as constraints, or least squares (over-determined).
    combination: GoalCombination = CONSTRAINED
    periods: tuple[float | None, float | None] = (None, None)
    scale: float = 1.0
    theta: Array = field(init=False)
    #: ``Q``'s largest eigenvalue: the solvers scale ``p^T Q p`` by it.
    q_scale: float = field(init=False)
    #: The pattern's points and derivatives at the last few theta arrays the path was asked
    #: for: a solver asks for the same samples at many K.
    _recent: list = field(init=False, default_factory=list, repr=False, compare=False)

    def __post_init__(self) -> None:
        lo, hi = self.theta_range
        theta = np.union1d(np.linspace(lo, hi, self.samples), self.pattern.breakpoints(lo, hi))
        # a pattern in pieces: way points are sought on the pieces, not on the travels
        self.theta = theta[~self.pattern.on_travel(theta)]
        self._across = np.array(self.across).reshape(-1, 2)
        self.q_scale = float(np.max(np.linalg.eigvalsh(self.Q)))

    # the path ----------------------------------------------------------------------------
    def flat(self, p: Array, theta: Array, mt: Array | None = None) -> Array:
        """(..., n) thetas -> (..., n, 2) placed pattern for parameters (..., size)
        (``mt``: M transposed, when the caller has it)."""
        if mt is None:
            mt = np.swapaxes(self.transform.linear_part(p), -1, -2)
        return self._placed(p, theta, mt)[0]

    def path(self, p: Array, theta: Array) -> tuple[Array, Array, Array]:
        """Columns along the path, their flat gradients, and ``d uv / d theta``.

        Returns ``values (..., n, c)``, ``d values / d uv (..., n, c, 2)`` and
        ``d uv / d theta (..., n, 2)`` for parameters ``p`` of shape ``(..., size)``.
        """
        mt = np.swapaxes(self.transform.linear_part(p), -1, -2)
        uv, dr = self._placed(p, theta, mt)
        pts, jac = self.at(uv)
        return pts, jac, (self.pattern.derivative(theta) if dr is None else dr) @ mt

    def _placed(self, p: Array, theta: Array, mt: Array) -> tuple[Array, Array | None]:
        """The placed pattern ``r M^T + T`` at ``theta``, and the pattern's derivative there
        when it was at hand (None: not evaluated)."""
        known = self._pattern_known(theta)
        r, dr = (self.pattern(theta), None) if known is None else known
        return r @ mt + self.transform.translation(p)[..., None, :], dr

    def _pattern_known(self, theta: Array) -> tuple[Array, Array] | None:
        """The pattern's points and derivatives at ``theta``, kept for the last few arrays of
        :data:`CACHED_SIZE` thetas or more asked for (not to be written to); None for fewer
        thetas, which are cheaper evaluated than looked up."""
        theta = np.asarray(theta, dtype=np.float64)
        if theta.size < CACHED_SIZE:
            return None
        for seen, r, dr in self._recent:
            if seen.shape == theta.shape and np.array_equal(seen, theta):
                return r, dr
        r, dr = self.pattern.value_and_derivative(theta)
        self._recent = [(theta.copy(), r, dr), *self._recent[:RECENT - 1]]
        return r, dr

    def at(self, uv: Array) -> tuple[Array, Array]:
        """Columns at flat points ``uv`` (..., 2) and their flat gradients (..., c, 2)."""
        pts, jac = self.surface.point_and_jacobian(uv)
        if len(self._across):
            flat_cols = uv @ self._across.T
            pts = np.concatenate([pts, flat_cols], axis=-1)
            grads = np.broadcast_to(self._across, jac.shape[:-2] + self._across.shape)
            jac = np.concatenate([jac, grads], axis=-2)
        return pts, jac

    def column(self, c: int, pts: Array, uv: Array) -> Array:
        """Column ``c`` (...,) from world points (..., 3) and flat points (..., 2)."""
        return pts[..., c] if c < 3 else uv @ self._across[c - 3]

    def column_gradient(self, c: int, jac: Array) -> Array:
        """Flat gradient (..., 2) of column ``c`` from the surface's Jacobians (..., 3, 2)."""
        if c < 3:
            return jac[..., c, :]
        return np.broadcast_to(self._across[c - 3], jac.shape[:-2] + (2,))

    def columns(self, p: Array):
        """``theta -> (values, d values / d theta)`` for one parameter vector."""

        def f(theta: Array) -> tuple[Array, Array]:
            vals, grad, duv = self.path(p, theta)
            return vals, np.einsum("...cj,...j->...c", grad, duv)

        return f

    def flat_path(self, p: Array) -> tuple[piecewise.Flat, piecewise.At]:
        """``theta -> (uv, d uv / d theta)`` for one parameter vector, and :meth:`at`."""
        mt = np.swapaxes(self.transform.linear_part(p), -1, -2)

        def flat(theta: Array) -> tuple[Array, Array]:
            return self.flat(p, theta, mt), self.pattern.derivative(theta) @ mt

        return flat, self.at

    def extremes(self, p: Array, sides: list[tuple[int, float]]) -> list[Extremes]:
        """Every local maximum of ``side * column`` along the path for parameters ``p``, by
        root-finding on the samples' brackets; on a piecewise-linear chart also at the
        path's edge crossings (:mod:`.piecewise`)."""
        if self.surface.smooth:
            return locate_extremes(self.columns(p), self.theta, sides)
        flat, at = self.flat_path(p)
        return piecewise.locate_extremes(flat, at, self.theta, sides, self.scale)

    def met(self, sol: Solution) -> bool:
        """Whether ``sol`` meets every goal (to ``GOAL_MET`` of the surface's size)."""
        return sol.violation <= GOAL_MET * self.scale

    @property
    def waypoint_count(self) -> int:
        """How many flat targets are way points (they come first; point rims follow)."""
        return sum(t.waypoint is not None for t in self.targets)

    def shift(self, delta: Array) -> Array:
        """Multiples of the periods nearest ``delta`` (..., 2)."""
        out = np.zeros_like(delta)
        for axis, period in enumerate(self.periods):
            if period:
                out[..., axis] = period * np.round(delta[..., axis] / period)
        return out

    def goal_values(self, low: Array, high: Array) -> Array:
        """Each goal's value, a periodic one moved to the copy nearest the path's range
        ``[low, high]`` of its column (arrays of shape (..., goals))."""
        out = np.array([g.value for g in self.goals], dtype=np.float64) + 0 * low
        for k, g in enumerate(self.goals):
            if g.period:
                mid = 0.5 * (low[..., k] + high[..., k])
                out[..., k] = g.value + g.period * np.round((mid - g.value) / g.period)
        return out


@dataclass
class Solution:
    """Parameters, target thetas, the goals' extremes and the worst miss."""

    p: Array
    target_theta: Array
    extremes: list[Extremes]
    values: Array
    objective: float
    violation: float
    sse: float
    iterations: int
    starts: int = 0
    seconds: float = 0.0
    #: How it was found: ``general``, ``separable`` or ``way points`` (see ``solver.solve``).
    method: str = "general"
    #: Whether the placement is the proven optimum (see :mod:`.dense`): ``status`` is
    #: ``certified`` or ``best found`` (with ``why``).
    optimality: dict | None = None


# ---------------------------------------------------------------------------------------------
# starts and screening: many starts at once
# ---------------------------------------------------------------------------------------------


def target_thetas(problem: Problem, p: Array) -> Array:
    """Each flat target's theta: its nearest sample (the way points in order along theta if
    ``ordered``, by dynamic programming over the samples)."""
    if not problem.targets:
        return np.zeros(0)
    theta = problem.theta
    flat = problem.flat(p, theta)
    cost = []
    for t in problem.targets:
        delta = flat - t.target
        cost.append(np.sum((delta - problem.shift(delta)) ** 2, axis=-1))
    cost = np.array(cost)
    out = theta[np.argmin(cost, axis=1)]
    k = problem.waypoint_count
    if not problem.ordered or k < 2:
        return out
    total, choices = cost[0].copy(), []
    for row in cost[1:k]:
        best = np.minimum.accumulate(total)
        arg = np.maximum.accumulate(np.where(total == best, np.arange(len(total)), 0))
        choices.append(arg)
        total = best + row
    j = int(np.argmin(total))
    picks = [j]
    for arg in reversed(choices):
        j = int(arg[j])
        picks.append(j)
    out[:k] = theta[np.array(picks[::-1])]
    return out


def target_residuals(problem: Problem, z: Array, shifts: Array) -> tuple[Array, Array]:
    """The flat targets' residuals ``uv(theta_i) - target_i - shift_i`` (2 per target) and
    their Jacobian in ``z = [p, target thetas, ...]``."""
    d, k = problem.transform.size, len(problem.targets)
    p, th = z[:d], z[d: d + k]
    r, dr = problem.pattern.value_and_derivative(th)
    basis = problem.transform.basis(r)
    dr = dr @ problem.transform.linear_part(p).T
    val = (np.einsum("kjd,d->kj", basis, p) - np.array([t.target for t in problem.targets])
           - shifts).ravel()
    jac = np.zeros((2 * k, len(z)))
    jac[:, :d] = basis.reshape(2 * k, d)
    jac[np.arange(2 * k), d + np.repeat(np.arange(k), 2)] = dr.ravel()
    return val, jac


def target_shifts(problem: Problem, p: Array, th: Array) -> Array:
    """Each flat target's period shift nearest the path at its theta."""
    if not problem.targets:
        return np.zeros((0, 2))
    flat = problem.flat(p, th)
    return np.array([problem.shift(flat[i] - t.target) for i, t in enumerate(problem.targets)])


def on_pieces(problem: Problem, p: Array, th: Array) -> Array:
    """The target thetas, each one on a travel between pieces of the pattern moved to the
    nearer end of that travel (nearer its target in the plane): a way point is met by the
    drawn pieces only. The same thetas for a pattern in one piece."""
    on = problem.pattern.on_travel(th)
    if not np.any(on):
        return th
    ends, starts = problem.pattern.ends, problem.pattern.starts  # a pattern in pieces has them
    k = np.searchsorted(ends, th[on], side="left")
    before, after = ends[k - 1], starts[k]
    goal = np.array([t.target for t in problem.targets])[on]

    def miss(t: Array) -> Array:
        delta = problem.flat(p, t) - goal
        return np.linalg.norm(delta - np.array([problem.shift(d) for d in delta]), axis=-1)

    out = th.copy()
    out[on] = np.where(miss(before) <= miss(after), before, after)
    return out


def evaluate(problem: Problem, p: Array, th: Array, iterations: int = 0) -> Solution:
    """Every goal's miss for ``p`` and target thetas ``th`` (on the pattern's pieces: see
    :func:`on_pieces`), with the extremes relocated."""
    th = on_pieces(problem, p, th)
    misses = []
    if problem.targets:
        flat = problem.flat(p, th)
        for i, t in enumerate(problem.targets):
            delta = flat[i] - t.target
            misses.append(float(np.linalg.norm(delta - problem.shift(delta))))
    extremes: list[Extremes] = []
    values = np.zeros(0)
    if problem.goals:
        sides = [(g.column, g.side) for g in problem.goals]
        extremes = problem.extremes(p, sides)
        values = paired_values(problem, extremes)
        for g, e, v in zip(problem.goals, extremes, values):
            miss = e.value[e.best] - v
            misses.append(abs(miss) if g.mode == "equal"
                          else max(0.0, (g.side if g.mode == "below" else -g.side) * miss))
    norm = problem.transform.norm_condition(p)
    if norm is not None:
        misses.append(abs(float(norm[0])) * problem.scale)
    misses_arr = np.array(misses) if misses else np.zeros(1)
    return Solution(p=p, target_theta=th, extremes=extremes, values=values,
                    objective=float(p @ problem.Q @ p) + problem.q0,
                    violation=float(np.max(misses_arr)), sse=float(misses_arr @ misses_arr),
                    iterations=iterations)


def paired_values(problem: Problem, extremes: list[Extremes]) -> Array:
    """Goal values; the two sides of a ridge line share the copy nearest the path's range."""
    by_column: dict[int, list[float]] = {}
    for g, e in zip(problem.goals, extremes):
        by_column.setdefault(g.column, []).append(float(e.value[e.best]))
    low = np.array([min(by_column[g.column]) for g in problem.goals])
    high = np.array([max(by_column[g.column]) for g in problem.goals])
    return problem.goal_values(low, high)


def rank_key(problem: Problem, sol: Solution) -> tuple:
    """Sort key of solutions, the best first, as the problem's goal combination ranks them."""
    return problem.combination.rank_key(sol, problem.scale)
