"""Solve for the planar transform: screening from many starts, then a constrained polish.

Unknowns are the transform's parameters ``p`` (see :mod:`.transforms`) and one theta per flat
target (a way point, or a point-shaped rim). Goals become:

* **flat targets**: ``uv(theta_i) = target_i`` (modulo the chart's periods), linear in ``p`` for
  a fixed theta;
* **extreme goals** on a column along the path (a world coordinate, or the flat coordinate
  across a ridge line): ``equal`` (exact bounds: the global extreme equals the value, every
  other local extreme stays inside), ``below`` (inside bounds: every local extreme stays
  inside) and ``reach`` (a ridge line: the path's range across it contains the line).

Extremes are located by root-finding (:mod:`.extremes`) and *tracked* while ``p`` moves, so
each constraint is on the extreme itself, with the envelope theorem's gradient.

**Screening** runs damped Gauss-Newton from many starts at once (numpy, batched): assign each
target's theta on the samples, take each extreme on the samples, solve the linearised goals
(one small KKT or Levenberg-Marquardt solve per start), repeat. **Polish** takes the best few
and solves the exact problem with SLSQP (analytic Jacobians), relocating every extreme
between rounds, then a Gauss-Newton projection puts the equalities at machine precision.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from ..patterns import Pattern
from ..surface import Surface
from .extremes import Extremes, locate_extremes
from .goals import BoundSide, Waypoint
from .transforms import Transform

Array = NDArray[np.float64]

#: Starts for the screening, and how many of the best are polished (way points alone are
#: cheap to polish, and their local optima many: more of them).
STARTS = 32
POLISHED = 3
POLISHED_TARGETS_ONLY = 12
SCREEN_SAMPLES = 384
SCREEN_ITERATIONS = 25
#: A polished candidate is feasible when every goal is met to this fraction of the size.
FEASIBLE = 1e-9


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
    least_squares: bool = False
    periods: tuple[float | None, float | None] = (None, None)
    scale: float = 1.0
    theta: Array = field(init=False)

    def __post_init__(self) -> None:
        lo, hi = self.theta_range
        self.theta = np.union1d(np.linspace(lo, hi, self.samples),
                                self.pattern.breakpoints(lo, hi))
        self._across = np.array(self.across).reshape(-1, 2)

    # the path ----------------------------------------------------------------------------
    def flat(self, p: Array, theta: Array) -> Array:
        """(..., n) thetas -> (..., n, 2) placed pattern for parameters (..., size)."""
        m = self.transform.linear_part(p)
        t = self.transform.translation(p)
        return np.einsum("...ij,...nj->...ni", m, self.pattern(theta)) + t[..., None, :]

    def path(self, p: Array, theta: Array) -> tuple[Array, Array, Array]:
        """Columns along the path, their flat gradients, and ``d uv / d theta``.

        Returns ``values (..., n, c)``, ``d values / d uv (..., n, c, 2)`` and
        ``d uv / d theta (..., n, 2)`` for parameters ``p`` of shape ``(..., size)``.
        """
        m = self.transform.linear_part(p)
        uv = self.flat(p, theta)
        pts, _, jac = self.surface.evaluate(uv)
        duv = np.einsum("...ij,...nj->...ni", m, self.pattern.derivative(theta))
        if len(self._across):
            flat_cols = uv @ self._across.T
            pts = np.concatenate([pts, flat_cols], axis=-1)
            grads = np.broadcast_to(self._across, jac.shape[:-2] + self._across.shape)
            jac = np.concatenate([jac, grads], axis=-2)
        return pts, jac, duv

    def columns(self, p: Array):
        """``theta -> (values, d values / d theta)`` for one parameter vector."""

        def f(theta: Array) -> tuple[Array, Array]:
            vals, grad, duv = self.path(p, theta)
            return vals, np.einsum("...cj,...j->...c", grad, duv)

        return f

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
    total: float = 0.0  # sum of the goals' misses (the penalty of the merit function)
    starts: int = 0
    seconds: float = 0.0


# ---------------------------------------------------------------------------------------------
# starts and screening: many starts at once
# ---------------------------------------------------------------------------------------------
def starts(problem: Problem, count: int, rng: np.random.Generator) -> Array:
    """(count, size) deterministic starts: orientations around the circle, mirrored or not,
    rows tilted independently (affine), sized and centred on the goals."""
    tr = problem.transform
    r = problem.pattern(np.linspace(*problem.theta_range, 512))
    centre = r.mean(axis=0)
    radius = max(float(np.sqrt(np.mean(np.sum((r - centre) ** 2, axis=1)))), 1e-300)
    goal_uv, goal_radius = _goal_extent(problem)
    scale = goal_radius / radius
    n_angles = count // 2 if tr.name == "affine" else count
    angles = np.linspace(0, 2 * np.pi, n_angles, endpoint=False)
    out = []
    for k in range(count):
        angle = angles[k % n_angles] + 0.1 * rng.standard_normal()
        p = tr.start(scale * np.exp(0.3 * rng.standard_normal()), angle, k >= n_angles,
                     np.zeros(2))
        m = tr.linear_part(p)
        if tr.name == "affine":  # tilt the second row on its own: the rows may differ
            tilt = rng.uniform(-0.6, 0.6)
            m[1] = np.array([[np.cos(tilt), -np.sin(tilt)], [np.sin(tilt), np.cos(tilt)]]) @ m[1]
        out.append(tr.params(m, goal_uv - m @ centre))
    return np.array(out)


def _goal_extent(problem: Problem) -> tuple[Array, float]:
    """Centre and radius of the goals in flat coordinates: the way points' spread, else the
    flat image of the bound box's centre and its smallest half-width (so that the start fits
    inside every bound and meets no other branch of a bounded coordinate)."""
    surface = problem.surface
    pts = np.array([t.target for t in problem.targets]).reshape(-1, 2)
    if len(pts) >= 2:
        c = pts.mean(axis=0)
        return c, max(float(np.sqrt(np.mean(np.sum((pts - c) ** 2, axis=1)))),
                      1e-3 * surface.size)
    lo, hi = np.full(3, np.nan), np.full(3, np.nan)
    for g in problem.goals:
        (hi if g.bound.side > 0 else lo)[g.bound.axis] = g.bound.value
    for t in problem.targets:
        if t.side is not None:
            (hi if t.side.side > 0 else lo)[t.side.axis] = t.side.value
    centre = np.array(getattr(surface, "chart_center", np.zeros(3)), dtype=np.float64)
    both = np.isfinite(lo) & np.isfinite(hi)
    centre[both] = 0.5 * (lo[both] + hi[both])
    one = np.isfinite(lo) ^ np.isfinite(hi)
    centre[one] = np.where(np.isfinite(lo), lo, hi)[one]
    foot, _ = surface.project(centre)
    uv = np.asarray(surface.inverse(foot), dtype=np.float64)
    if len(pts):
        uv = pts[0]
    half = 0.5 * (hi - lo)[both]
    radius = float(np.min(half)) if half.size else 0.25 * surface.size
    return uv, radius


def screen(problem: Problem, p: Array) -> tuple[Array, Array]:
    """Damped Gauss-Newton on the goals from each start (rows of ``p``), with minimum-||K||
    steps once a start is nearly feasible. Returns the parameters and each one's violation
    on the screening samples."""
    lo, hi = problem.theta_range
    theta = np.union1d(np.linspace(lo, hi, SCREEN_SAMPLES), problem.pattern.breakpoints(lo, hi))
    basis = problem.transform.basis(problem.pattern(theta))  # (n, 2, d)
    Q = problem.Q
    W = _inverse_sqrt(Q)
    mu = np.full(len(p), 1e-2)
    rows, rhs, viol = _linearise(problem, p, theta, basis)
    for _ in range(SCREEN_ITERATIONS):
        near = viol < 1e-2 * problem.scale
        ata = np.einsum("smi,smj->sij", rows, rows)
        damp = (mu * (np.einsum("sii->s", ata) / len(Q) + 1e-300))[:, None]
        q = np.linalg.solve(ata + damp[:, :, None] * Q,
                            (np.einsum("smi,sm->si", rows, rhs) + damp * (p @ Q))[..., None])[..., 0]
        if np.any(near):
            with np.errstate(invalid="ignore", over="ignore"):
                q[near] = np.einsum("ij,sjk,sk->si", W,
                                    np.linalg.pinv(rows[near] @ W, rcond=1e-10), rhs[near])
        q = np.where(np.all(np.isfinite(q), axis=1)[:, None], q, p)
        q = problem.transform.feasible(q)
        new_rows, new_rhs, new_viol = _linearise(problem, q, theta, basis)
        better = new_viol < np.where(near, viol + 1e-9 * problem.scale, viol)
        mu = np.where(better, mu / 3, mu * 4)
        p = np.where(better[:, None], q, p)
        rows = np.where(better[:, None, None], new_rows, rows)
        rhs = np.where(better[:, None], new_rhs, rhs)
        viol = np.where(better, new_viol, viol)
    return p, viol


def _inverse_sqrt(Q: Array) -> Array:
    w, v = np.linalg.eigh(Q)
    return (v / np.sqrt(w)) @ v.T


def _linearise(problem: Problem, p: Array, theta: Array, basis: Array):
    """Rows ``A q = b`` of the linearised goals at each start, and each start's violation.

    Goals that are met impose nothing (their rows are zero): an ``inside`` bound acts as an
    equality only while it is crossed, a ridge line only while it is not reached.
    """
    s = len(p)
    pick = np.arange(s)
    vals, grad, _ = problem.path(p, theta)  # (s, n, c), (s, n, c, 2)
    flat = problem.flat(p, theta)
    rows, rhs, viol = [], [], np.zeros(s)
    for t in problem.targets:
        delta = flat - t.target
        gap = np.sum((delta - problem.shift(delta)) ** 2, axis=-1)
        j = np.argmin(gap, axis=1)
        rows.append(basis[j])
        rhs.append(t.target + problem.shift(flat[pick, j] - t.target))
        viol = np.maximum(viol, np.sqrt(gap[pick, j]))
    if problem.goals:
        cols = np.array([g.column for g in problem.goals])
        signs = np.array([g.side for g in problem.goals])
        values = problem.goal_values(vals[..., cols].min(axis=1), vals[..., cols].max(axis=1))
        for k, g in enumerate(problem.goals):
            f = vals[..., g.column]
            j = np.argmax(signs[k] * f, axis=1)
            fj = f[pick, j]
            miss = fj - values[:, k]
            if g.mode == "equal":
                active, bad = np.ones(s, bool), np.abs(miss)
            elif g.mode == "below":
                bad = np.maximum(signs[k] * miss, 0)
                active = bad > 0
            else:  # reach
                bad = np.maximum(-signs[k] * miss, 0)
                active = bad > 0
            dp = np.einsum("sj,sjd->sd", grad[pick, j, g.column, :], basis[j])
            rows.append(np.where(active[:, None, None], dp[:, None, :], 0.0))
            rhs.append(np.where(active, values[:, k] - fj + np.einsum("sd,sd->s", dp, p),
                                0.0)[:, None])
            viol = np.maximum(viol, bad)
    norm = problem.transform.norm_condition(p)
    if norm is not None:
        value, g = norm
        rows.append(g[:, None, :])
        rhs.append((np.einsum("sd,sd->s", g, p) - value)[:, None])
        viol = np.maximum(viol, np.abs(value) * problem.scale)
    return np.concatenate(rows, axis=1), np.concatenate(rhs, axis=1), viol


# ---------------------------------------------------------------------------------------------
# polish: one start, the exact problem
# ---------------------------------------------------------------------------------------------
class _Window:
    """One round's problem for SLSQP, all thetas of the extremes fixed.

    Variables are ``z = [p, thetas of the flat targets]``. Each exact bound's global extreme
    (located by root-finding) is an equality; every local extreme of a bounded column, and
    ``WINDOW`` points either side of it at spacing ``delta``, must stay inside the bound; a
    ridge line's extreme must reach it. The window keeps the round from moving an extreme past
    its neighbours unseen; each round relocates the extremes and shrinks ``delta``.
    """

    WINDOW = 3

    def __init__(self, problem: Problem, sol: Solution, shifts: Array, delta: float) -> None:
        pr = problem
        self.pr, self.d, self.k = pr, pr.transform.size, len(pr.targets)
        self.shifts = shifts
        lo, hi = pr.theta_range
        offsets = delta * np.arange(-self.WINDOW, self.WINDOW + 1)
        theta, col, row_sign, value, is_eq = [], [], [], [], []

        def add(t: Array, sign: float, equal: bool, goal: ExtremeGoal, v: float) -> None:
            theta.append(t)
            row_sign.append(np.full(len(t), sign))
            is_eq.append(np.full(len(t), equal))
            col.append(np.full(len(t), goal.column))
            value.append(np.full(len(t), v))

        for g, (goal, ext) in enumerate(zip(pr.goals, sol.extremes)):
            v = sol.values[g]
            best = ext.theta[ext.best: ext.best + 1]
            if goal.mode == "reach":  # side * (f - value) >= 0 at the global extreme
                add(best, -goal.side, False, goal, v)
                continue
            if goal.mode == "equal" and not pr.least_squares:
                add(best, goal.side, True, goal, v)
            if goal.mode == "below" or not pr.least_squares:
                add(np.unique(np.clip((ext.theta[:, None] + offsets).ravel(), lo, hi)),
                    goal.side, False, goal, v)
        cat = (lambda x, dt=float: np.concatenate(x).astype(dt) if x else np.zeros(0, dt))
        self.theta, self.col = cat(theta), cat(col, int)
        self.sign, self.value, self.is_eq = cat(row_sign), cat(value), cat(is_eq, bool)
        self.basis = pr.transform.basis(pr.pattern(self.theta))
        self.touch_res = np.zeros(0)  # least squares: exact bounds' misses
        self.ls_goals = [(g, e) for g, (goal, e) in enumerate(zip(pr.goals, sol.extremes))
                         if goal.mode == "equal" and pr.least_squares]
        self._key: bytes | None = None
        self._state: dict = {}

    def state(self, z: Array) -> dict:
        key = z.tobytes()
        if key != self._key:
            self._state = self._compute(z)
            self._key = key
        return self._state

    def _compute(self, z: Array) -> dict:
        pr, d, k = self.pr, self.d, self.k
        n = len(z)
        p, th = z[:d], z[d:]
        out: dict = {}
        if k:
            basis = pr.transform.basis(pr.pattern(th))
            dr = pr.pattern.derivative(th) @ pr.transform.linear_part(p).T
            out["t_val"] = (np.einsum("kjd,d->kj", basis, p)
                            - np.array([t.target for t in pr.targets]) - self.shifts).ravel()
            jac = np.zeros((2 * k, n))
            jac[:, :d] = basis.reshape(2 * k, d)
            jac[np.arange(2 * k), d + np.repeat(np.arange(k), 2)] = dr.ravel()
            out["t_jac"] = jac
        if len(self.theta):
            rows = np.arange(len(self.theta))
            vals, grad, _ = pr.path(p, self.theta)
            f = vals[rows, self.col]
            jac = np.zeros((len(f), n))
            jac[:, :d] = np.einsum("mj,mjd->md", grad[rows, self.col, :], self.basis)
            out["f"], out["f_jac"] = f, jac
        return out

    def objective(self, z: Array) -> tuple[float, Array]:
        """``p^T Q p / 2`` scaled to a Hessian of at most I; least squares: the goals' SSE."""
        d, Q = self.d, self.pr.Q
        p = z[:d]
        scale = float(np.max(np.linalg.eigvalsh(Q)))
        g = np.zeros_like(z)
        if self.pr.least_squares:
            res, jac = self.residuals(z)
            reg = 1e-9
            g = 2 * res @ jac
            g[:d] += reg * Q @ p / scale
            return float(res @ res) + 0.5 * reg * float(p @ Q @ p) / scale, g
        g[:d] = Q @ p / scale
        return 0.5 * float(p @ Q @ p) / scale, g

    def residuals(self, z: Array) -> tuple[Array, Array]:
        """Least squares: the flat targets' misses and the exact bounds' misses."""
        st = self.state(z)
        vals = [st.get("t_val", np.zeros(0))]
        jacs = [st.get("t_jac", np.zeros((0, len(z))))]
        if self.ls_goals:
            pr, d = self.pr, self.d
            theta = np.array([e.theta[e.best] for _, e in self.ls_goals])
            col = np.array([pr.goals[g].column for g, _ in self.ls_goals])
            rows = np.arange(len(theta))
            v, grad, _ = pr.path(z[:d], theta)
            jac = np.zeros((len(theta), len(z)))
            jac[:, :d] = np.einsum("mj,mjd->md", grad[rows, col, :],
                                   pr.transform.basis(pr.pattern(theta)))
            vals.append(v[rows, col] - np.array([pr.goals[g].value for g, _ in self.ls_goals]))
            jacs.append(jac)
        return np.concatenate(vals), np.concatenate(jacs)

    def equalities(self, z: Array) -> tuple[Array, Array]:
        """Flat targets, exact bounds at their global extremes, the rigid norm."""
        st = self.state(z)
        vals, jacs = [], []
        if not self.pr.least_squares:
            if "t_val" in st:
                vals.append(st["t_val"])
                jacs.append(st["t_jac"])
            if np.any(self.is_eq):
                vals.append(st["f"][self.is_eq] - self.value[self.is_eq])
                jacs.append(st["f_jac"][self.is_eq])
        norm = self.pr.transform.norm_condition(z[: self.d])
        if norm is not None:
            row = np.zeros((1, len(z)))
            row[0, : self.d] = norm[1]
            vals.append(np.atleast_1d(norm[0]))
            jacs.append(row)
        return _stack(vals, jacs, len(z))

    def inequalities(self, z: Array) -> tuple[Array, Array]:
        """``sign * (value - f) >= 0`` at the window points; ordered way points."""
        st = self.state(z)
        vals, jacs = [], []
        ineq = ~self.is_eq
        if np.any(ineq):
            s = self.sign[ineq]
            vals.append(s * (self.value[ineq] - st["f"][ineq]))
            jacs.append(-s[:, None] * st["f_jac"][ineq])
        if self.pr.ordered and self.k > 1:
            d, k = self.d, self.k
            rows = np.zeros((k - 1, len(z)))
            rows[np.arange(k - 1), d + np.arange(k - 1)] = -1.0
            rows[np.arange(k - 1), d + np.arange(1, k)] = 1.0
            vals.append(np.diff(z[d: d + k]))
            jacs.append(rows)
        return _stack(vals, jacs, len(z))


def _slsqp(task, z0: Array, d: int, theta_range: tuple[float, float], maxiter: int,
           ftol: float):
    """Run SLSQP on ``task`` (``objective``, ``equalities``, ``inequalities`` with
    Jacobians); the first ``d`` variables are free, the rest thetas within the range."""
    from scipy.optimize import minimize

    cons = []
    if task.equalities(z0)[0].size:
        cons.append({"type": "eq", "fun": lambda z: task.equalities(z)[0],
                     "jac": lambda z: task.equalities(z)[1]})
    if task.inequalities(z0)[0].size:
        cons.append({"type": "ineq", "fun": lambda z: task.inequalities(z)[0],
                     "jac": lambda z: task.inequalities(z)[1]})
    return minimize(task.objective, z0, jac=True, method="SLSQP",
                    bounds=[(None, None)] * d + [theta_range] * (len(z0) - d),
                    constraints=cons, options={"maxiter": maxiter, "ftol": ftol})


def _stack(vals: list[Array], jacs: list[Array], n: int) -> tuple[Array, Array]:
    if not vals:
        return np.zeros(0), np.zeros((0, n))
    return np.concatenate(vals), np.concatenate(jacs)


def target_thetas(problem: Problem, p: Array) -> Array:
    """Each flat target's theta: its nearest sample (in order along theta if ``ordered``,
    by dynamic programming over the samples)."""
    if not problem.targets:
        return np.zeros(0)
    theta = problem.theta
    flat = problem.flat(p, theta)
    cost = []
    for t in problem.targets:
        delta = flat - t.target
        cost.append(np.sum((delta - problem.shift(delta)) ** 2, axis=-1))
    cost = np.array(cost)
    if not problem.ordered:
        return theta[np.argmin(cost, axis=1)]
    total, choices = cost[0].copy(), []
    for row in cost[1:]:
        best = np.minimum.accumulate(total)
        arg = np.maximum.accumulate(np.where(total == best, np.arange(len(total)), 0))
        choices.append(arg)
        total = best + row
    j = int(np.argmin(total))
    picks = [j]
    for arg in reversed(choices):
        j = int(arg[j])
        picks.append(j)
    return theta[np.array(picks[::-1])]


def polish(problem: Problem, p: Array, rounds: int = 8) -> Solution:
    """Solve the exact problem from ``p`` with rounds of SLSQP on :class:`_Window` problems
    (fixed extremes: fast and steady), relocating every extreme and shrinking the window
    between rounds, each round ending with a Gauss-Newton projection onto the equalities."""
    th = target_thetas(problem, p)
    lo, hi = problem.theta_range
    delta = 8 * (hi - lo) / max(problem.samples - 1, 1)
    floor = 1e-9 * (hi - lo)
    sol = evaluate(problem, p, th, 0)
    for it in range(rounds):
        touches = _touches(sol)
        win = _Window(problem, sol, _shifts(problem, p, th), delta)
        z0 = np.r_[p, th]
        res = _slsqp(win, z0, len(p), (lo, hi), maxiter=100, ftol=1e-14)
        z = res.x if np.all(np.isfinite(res.x)) else z0
        z = _project(win, z, lo, hi)
        z[: len(p)] = problem.transform.feasible(z[: len(p)])
        moved = np.linalg.norm(z[: len(p)] - p) / (1 + np.linalg.norm(p))
        p, th = z[: len(p)], z[len(p):]
        before = sol.objective
        sol = evaluate(problem, p, th, it + 1)
        shift = np.max(np.abs(_touches(sol) - touches), initial=0.0)
        settled = abs(before - sol.objective) <= 1e-9 * abs(before) and shift < 0.5 * delta
        if settled:  # the extremes and the objective have settled: tighten the window
            delta = max(0.25 * delta, floor)
        if problem.least_squares:
            if moved < 1e-10:
                break
        elif moved < 1e-11 and delta == floor and sol.violation <= 1e-12 * problem.scale:
            break
    return sol


def refine(problem: Problem, sol: Solution) -> Solution:
    """Finish a polished solution with the extremes tracked inside SLSQP (:class:`_Tracked`),
    which reaches the exact optimum the windows only approach; the better of the two."""
    refined = _polish_tracked(problem, sol.p, sol.target_theta)
    return refined if _key(problem, refined) < _key(problem, sol) else sol


def _key(problem: Problem, sol: Solution) -> tuple:
    """Sort key of solutions: feasible first, then the objective (least squares: the SSE)."""
    if problem.least_squares:
        return (sol.sse, sol.objective)
    if sol.violation > FEASIBLE * problem.scale:  # infeasible: the smallest miss first
        return (True, sol.violation, sol.objective)
    return (False, sol.objective, sol.violation)


class _Tracked:
    """The exact problem for SLSQP, extremes tracked; variables ``z = [p, thetas of the flat targets]``.

    Each goal's local extremes, located once per round, are *tracked* as ``p`` moves: Newton
    steps on the analytic derivative along the path (its own derivative by central
    differences) keep each at its stationary point. Extremes at corners of the pattern and at
    the ends of the range stay where they are.
    """

    def __init__(self, problem: Problem, extremes: list[Extremes], values: Array,
                 shifts: Array, p_ref: float) -> None:
        self.pr = problem
        self.d = problem.transform.size
        self.shifts = shifts
        self.norm = p_ref
        lo, hi = problem.theta_range
        theta, owner, touch = [], [], []
        for k, (g, ext) in enumerate(zip(problem.goals, extremes)):
            keep = np.ones(len(ext.theta), bool)
            if g.mode == "reach":  # only the global extreme matters
                keep[:] = False
                keep[ext.best] = True
            theta.append(ext.theta[keep])
            owner.append(np.full(int(keep.sum()), k))
            flag = np.zeros(len(ext.theta), bool)
            if g.mode in ("equal", "reach"):
                flag[ext.best] = True
            touch.append(flag[keep])
        self.theta0 = np.concatenate(theta) if theta else np.zeros(0)
        self.owner = np.concatenate(owner).astype(int) if owner else np.zeros(0, int)
        self.touch = np.concatenate(touch) if touch else np.zeros(0, bool)
        self.mode = np.array([problem.goals[k].mode for k in self.owner])
        self.column = np.array([problem.goals[k].column for k in self.owner], dtype=int)
        self.sign = np.array([problem.goals[k].side for k in self.owner])
        self.value = values[self.owner] if len(self.owner) else np.zeros(0)
        ends = np.r_[lo, hi, problem.pattern.breakpoints(lo, hi)]
        self.fixed = np.any(np.abs(self.theta0[:, None] - ends[None, :])
                            <= 1e-9 * (1 + abs(hi)), axis=1)
        # exact bounds: equality at the touch point, inequalities at the others
        self.is_eq = self.touch & (self.mode == "equal")
        if problem.least_squares:
            self.is_ineq = self.mode == "below"
        else:
            self.is_ineq = ~self.is_eq
        self.step = 1e-6 * (hi - lo)
        self.max_move = 10 * (hi - lo) / max(problem.samples, 2)
        self.last = self.theta0.copy()
        self._key: bytes | None = None
        self._state: tuple = ()

    def state(self, z: Array) -> tuple:
        """Everything at ``z``, computed once for SLSQP's separate calls."""
        key = z.tobytes()
        if key != self._key:
            self._state = self._compute(z)
            self._key = key
        return self._state

    def _compute(self, z: Array) -> tuple:
        pr, d = self.pr, self.d
        p, th = z[:d], z[d:]
        t_val = t_jac = None
        if pr.targets:
            basis = pr.transform.basis(pr.pattern(th))  # (k, 2, d)
            dr = pr.pattern.derivative(th) @ pr.transform.linear_part(p).T
            k = len(th)
            t_val = (np.einsum("kjd,d->kj", basis, p) - np.array([t.target for t in pr.targets])
                     - self.shifts).ravel()
            t_jac = np.zeros((2 * k, len(z)))
            t_jac[:, :d] = basis.reshape(2 * k, d)
            t_jac[np.arange(2 * k), d + np.repeat(np.arange(k), 2)] = dr.ravel()
        e_val = e_jac = None
        if len(self.theta0):
            theta = self._track(p)
            basis = pr.transform.basis(pr.pattern(theta))
            vals, grad, _ = pr.path(p, theta)
            rows = np.arange(len(theta))
            e_val = vals[rows, self.column]
            e_jac = np.einsum("nj,njd->nd", grad[rows, self.column, :], basis)
        return t_val, t_jac, e_val, e_jac

    def _track(self, p: Array) -> Array:
        """The tracked extremes at ``p``: Newton steps on the derivative along the path
        from where they were last, the second derivative by central differences."""
        theta = self.last.copy()
        free = ~self.fixed
        if not np.any(free):
            return theta
        lo, hi = self.pr.theta_range
        columns = self.pr.columns(p)
        t, h = theta[free], self.step
        col, sign = self.column[free], self.sign[free]
        n = len(t)
        idx = np.arange(3 * n)
        for _ in range(8):
            _, slope = columns(np.concatenate([t, t + h, t - h]))
            g = slope[idx, np.tile(col, 3)] * np.tile(sign, 3)
            curv = (g[n: 2 * n] - g[2 * n:]) / (2 * h)
            ok = curv < 0
            step = np.clip(np.where(ok, -g[:n] / np.where(ok, curv, -1.0), 0.0),
                           -self.max_move, self.max_move)
            t = np.clip(t + step, lo, hi)
            if np.max(np.abs(step)) < 1e-12 * (1 + abs(hi)):
                break
        theta[free] = t
        self.last = theta
        return theta

    def _pieces(self, z: Array, which: str) -> tuple[list[Array], list[Array]]:
        t_val, t_jac, e_val, e_jac = self.state(z)
        vals, jacs = [], []
        if which == "targets" and t_val is not None:
            vals.append(t_val)
            jacs.append(t_jac)
        if e_val is None:
            return vals, jacs
        if which in ("equal", "targets"):
            sel = self.is_eq
            if which == "equal" and np.any(sel):
                rows = np.zeros((int(sel.sum()), len(z)))
                rows[:, : self.d] = e_jac[sel]
                vals.append(e_val[sel] - self.value[sel])
                jacs.append(rows)
        else:
            sel = self.is_ineq
            if np.any(sel):
                # equal/below: side * (value - f) >= 0; reach: side * (f - value) >= 0
                s = np.where(self.mode[sel] == "reach", -1.0, 1.0) * self.sign[sel]
                rows = np.zeros((int(sel.sum()), len(z)))
                rows[:, : self.d] = -s[:, None] * e_jac[sel]
                vals.append(s * (self.value[sel] - e_val[sel]))
                jacs.append(rows)
        return vals, jacs

    # what SLSQP asks for -----------------------------------------------------------------
    def objective(self, z: Array) -> tuple[float, Array]:
        d, Q = self.d, self.pr.Q
        p = z[:d]
        if self.pr.least_squares:
            v1, j1 = self._pieces(z, "targets")
            v2, j2 = self._pieces(z, "equal")
            res, jac = np.concatenate(v1 + v2), np.concatenate(j1 + j2)
            reg = 1e-9 * self.norm
            g = 2 * res @ jac
            g[:d] += 2 * reg * Q @ p
            return float(res @ res) + reg * float(p @ Q @ p), g
        g = np.zeros_like(z)
        # scaled so its Hessian is Q / max eig(Q): SLSQP's first quasi-Newton matrix is I
        g[:d] = Q @ p / self.norm
        return 0.5 * float(p @ Q @ p) / self.norm, g

    def equalities(self, z: Array) -> tuple[Array, Array]:
        """Flat targets, exact bounds at their tracked extremes, the rigid norm."""
        vals, jacs = [], []
        if not self.pr.least_squares:
            v1, j1 = self._pieces(z, "targets")
            v2, j2 = self._pieces(z, "equal")
            vals, jacs = v1 + v2, j1 + j2
        norm = self.pr.transform.norm_condition(z[: self.d])
        if norm is not None:
            row = np.zeros((1, len(z)))
            row[0, : self.d] = norm[1]
            vals.append(np.atleast_1d(norm[0]))
            jacs.append(row)
        return _stack(vals, jacs, len(z))

    def inequalities(self, z: Array) -> tuple[Array, Array]:
        """Other extremes inside their bounds, ridge lines reached, ordered way points."""
        vals, jacs = self._pieces(z, "ineq")
        if self.pr.ordered and len(z) > self.d + 1:
            th = z[self.d:]
            k = len(th)
            rows = np.zeros((k - 1, len(z)))
            rows[np.arange(k - 1), self.d + np.arange(k - 1)] = -1.0
            rows[np.arange(k - 1), self.d + np.arange(1, k)] = 1.0
            vals.append(np.diff(th))
            jacs.append(rows)
        return _stack(vals, jacs, len(z))


def _polish_tracked(problem: Problem, p: Array, th: Array, rounds: int = 8,
                    maxiter: int = 200) -> Solution:
    """Solve the exact problem from ``p``: SLSQP with tracked extremes; relocate every
    extreme and repeat until a round changes nothing and every goal is met."""
    lo, hi = problem.theta_range
    p_ref = float(np.max(np.linalg.eigvalsh(problem.Q)))
    sol = evaluate(problem, p, th, 0)
    for it in range(rounds):
        shifts = _shifts(problem, p, th)
        exact = _Tracked(problem, sol.extremes, sol.values, shifts, p_ref)
        z0 = np.r_[p, th]
        res = _slsqp(exact, z0, len(p), (lo, hi), maxiter=maxiter, ftol=1e-12)
        z = res.x if np.all(np.isfinite(res.x)) else z0
        if not problem.least_squares:
            z = _project(exact, z, lo, hi)
        z[: len(p)] = problem.transform.feasible(z[: len(p)])
        moved = np.linalg.norm(z[: len(p)] - p) / (1 + np.linalg.norm(p))
        p, th = z[: len(p)], z[len(p):]
        sol = evaluate(problem, p, th, it + 1)
        if problem.least_squares:
            if moved < 1e-10:
                break
        elif res.status == 0 and moved < 1e-9 and sol.violation <= 1e-12 * problem.scale:
            break
    return sol


def _touches(sol: Solution) -> Array:
    """Thetas of each goal's global extreme."""
    return np.array([e.theta[e.best] for e in sol.extremes])


def _project(win: _Window | _Tracked, z: Array, lo: float, hi: float,
             steps: int = 4) -> Array:
    """Gauss-Newton steps onto the equalities (minimum-norm corrections)."""
    if win.pr.least_squares:
        return z
    for _ in range(steps):
        c, jac = win.equalities(z)
        if c.size == 0 or np.max(np.abs(c)) < 1e-15 * win.pr.scale:
            break
        z = z + np.linalg.lstsq(jac, -c, rcond=None)[0]
        z[win.d:] = np.clip(z[win.d:], lo, hi)
    return z


def _shifts(problem: Problem, p: Array, th: Array) -> Array:
    if not problem.targets:
        return np.zeros((0, 2))
    flat = problem.flat(p, th)
    return np.array([problem.shift(flat[i] - t.target) for i, t in enumerate(problem.targets)])


def evaluate(problem: Problem, p: Array, th: Array, iterations: int = 0) -> Solution:
    """Every goal's miss for ``p`` and target thetas ``th``, with the extremes relocated."""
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
        extremes = locate_extremes(problem.columns(p), problem.theta, sides)
        values = _paired_values(problem, extremes)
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
                    iterations=iterations, total=float(np.sum(misses_arr)))


def _paired_values(problem: Problem, extremes: list[Extremes]) -> Array:
    """Goal values; the two sides of a ridge line share the copy nearest the path's range."""
    by_column: dict[int, list[float]] = {}
    for g, e in zip(problem.goals, extremes):
        by_column.setdefault(g.column, []).append(float(e.value[e.best]))
    low = np.array([min(by_column[g.column]) for g in problem.goals])
    high = np.array([max(by_column[g.column]) for g in problem.goals])
    return problem.goal_values(low, high)


def solve(problem: Problem, seed: int = 0, n_starts: int = STARTS,
          n_polished: int | None = None) -> Solution:
    """Screen ``n_starts`` starts, polish the best ``n_polished`` distinct ones, refine the
    best of those (:func:`refine`) and return it."""
    t0 = time.perf_counter()
    if n_polished is None:
        n_polished = POLISHED if problem.goals else POLISHED_TARGETS_ONLY
    p, violation = screen(problem, starts(problem, n_starts, np.random.default_rng(seed)))
    objective = np.einsum("si,ij,sj->s", p, problem.Q, p)
    near = violation < 1e-3 * problem.scale
    rank = np.lexsort((objective, np.where(near, 0.0, violation)))
    chosen: list[Array] = []
    for i in rank:
        if len(chosen) == n_polished:
            break
        if np.all(np.isfinite(p[i])) and all(
                np.linalg.norm(p[i] - c) > 1e-6 * (1 + np.linalg.norm(c)) for c in chosen):
            chosen.append(p[i])
    polished = sorted((polish(problem, c) for c in chosen), key=lambda x: _key(problem, x))
    # refine the best; while the result misses a goal, the next best too
    solution = None
    for candidate in polished:
        refined = refine(problem, candidate)
        if solution is None or _key(problem, refined) < _key(problem, solution):
            solution = refined
        if problem.least_squares or solution.violation <= FEASIBLE * problem.scale:
            break
    assert solution is not None
    if not problem.least_squares and solution.violation > FEASIBLE * problem.scale:
        # no start meets every goal: the best compromise is the least-squares one
        compromise = dataclasses.replace(problem, least_squares=True)
        fallback = min((refine(compromise, polish(compromise, c.p)) for c in polished[:2]),
                       key=lambda x: _key(compromise, x))
        if fallback.sse < solution.sse:
            solution = fallback
    solution.starts = n_starts
    solution.seconds = time.perf_counter() - t0
    return solution
