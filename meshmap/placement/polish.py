"""Polish: the exact problem from one start, by SLSQP with analytic Jacobians.

:func:`polish` runs rounds on :class:`_Window` problems (every extreme fixed where
root-finding put it, points either side of it that must stay inside), relocating the extremes
and shrinking the window between rounds; :func:`refine` finishes with the extremes tracked
inside SLSQP (:class:`_Tracked`), which reaches the exact optimum the windows only approach.
Gauss-Newton projections put the equalities at machine precision.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from meshmap.placement import newton
from meshmap.placement.extremes import Extremes
from meshmap.placement.piecewise import window_maxima
from meshmap.placement.problem import (
    Array,
    Problem,
    Solution,
    evaluate,
    rank_key,
    target_residuals,
    target_shifts,
    target_thetas,
)
from meshmap.tolerances import (
    AT_CORNER,
    FTOL_TRACKED,
    FTOL_WINDOW,
    GOAL_MET,
    MOVED_TRACKED,
    MOVED_WINDOW,
    OBJECTIVE_SETTLED,
    PROJECTED,
    TRACK_STEP,
)

Index = NDArray[np.int64]

#: Weight of ``p^T Q p`` beside the least-squares misses (it only breaks their ties).
LEAST_SQUARES_WEIGHT = 1e-9
#: The windows' spacing shrinks to no less than this fraction of the theta range.
WINDOW_FLOOR = 1e-9
#: Samples of the window in which a tracked extreme is relocated on a piecewise-linear chart.
TRACK_WINDOW = 9
#: A constrained round "brought the goals no nearer" when its worst miss is above this share
#: of the least of the rounds before (a least-squares round, when it did not lower the least
#: misses so far); that many such rounds in a row end a tracked polish
#: (:func:`_polish_tracked`), and a windowed one (:func:`polish`) when SLSQP ran each to its
#: iteration limit.
STALL = 0.9
STALLED_ROUNDS = 2
#: SLSQP's status at its iteration limit.
SLSQP_ITERATION_LIMIT = 9


class _Cached:
    """``state(z)``: everything at ``z``, computed once for SLSQP's separate calls to the
    objective, the constraints and their Jacobians (subclasses define ``_compute``)."""

    _key: bytes | None = None
    _state: object = None

    def state(self, z: Array):
        key = z.tobytes()
        if key != self._key:
            self._state = self._compute(z)
            self._key = key
        return self._state


class _Window(_Cached):
    """One round's problem for SLSQP, all thetas of the extremes fixed.

    Variables are ``z = [p, thetas of the flat targets]``. Each exact bound's global extreme
    (located by root-finding) is an equality; every local extreme of a bounded column, and
    ``WINDOW`` points either side of it at spacing ``delta``, must stay inside the bound; a
    ridge line's extreme must reach it. The window keeps the round from moving an extreme past
    its neighbours unseen; each round relocates the extremes and shrinks ``delta``.

    In the compromise (:class:`~meshmap.placement.combination.Compromise`) every inside
    bound gets a slack variable, appended to ``z``, as in :class:`_Tracked`.
    """

    WINDOW = 3

    def __init__(self, problem: Problem, sol: Solution, shifts: Array, delta: float) -> None:
        pr = problem
        self.pr, self.d, self.k = pr, pr.transform.size, len(pr.targets)
        self.shifts = shifts
        lo, hi = pr.theta_range
        offsets = delta * np.arange(-self.WINDOW, self.WINDOW + 1)
        theta, col, row_sign, value, is_eq, owner = [], [], [], [], [], []

        def add(g: int, t: Array, sign: float, equal: bool) -> None:
            theta.append(t)
            row_sign.append(np.full(len(t), sign))
            is_eq.append(np.full(len(t), equal))
            col.append(np.full(len(t), pr.goals[g].column))
            value.append(np.full(len(t), sol.values[g]))
            owner.append(np.full(len(t), g))

        for g, (goal, ext) in enumerate(zip(pr.goals, sol.extremes)):
            best = ext.theta[ext.best: ext.best + 1]
            if goal.mode == "reach":  # side * (f - value) >= 0 at the global extreme
                add(g, best, -goal.side, False)
                continue
            constrained = pr.combination.constrains(goal.mode)
            if goal.mode == "equal" and constrained:
                add(g, best, goal.side, True)
            if constrained:
                add(g, np.unique(np.clip((ext.theta[:, None] + offsets).ravel(), lo, hi)),
                    goal.side, False)
        cat = (lambda x, dt=float: np.concatenate(x).astype(dt) if x else np.zeros(0, dt))
        self.theta, self.col = cat(theta), cat(col, int)
        self.sign, self.value, self.is_eq = cat(row_sign), cat(value), cat(is_eq, bool)
        self.slacks = _slacks(pr)
        self.slack_of = _slack_of(self.slacks, cat(owner, int))
        self.basis = pr.transform.basis(pr.pattern(self.theta))
        self.ls_goals = [(g, e) for g, (goal, e) in enumerate(zip(pr.goals, sol.extremes))
                         if goal.mode == "equal" and not pr.combination.constrains(goal.mode)]

    def _compute(self, z: Array) -> dict:
        pr, d, k = self.pr, self.d, self.k
        n = len(z)
        p = z[:d]
        out: dict = {}
        if k:
            out["t_val"], out["t_jac"] = target_residuals(pr, z, self.shifts)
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
        scale = self.pr.q_scale
        if self.pr.combination.equations_constrained:
            g = np.zeros_like(z)
            g[:d] = Q @ p / scale
            return 0.5 * float(p @ Q @ p) / scale, g
        res, jac = self.residuals(z)
        reg = LEAST_SQUARES_WEIGHT
        g = 2 * res @ jac
        g[:d] += reg * Q @ p / scale
        return float(res @ res) + 0.5 * reg * float(p @ Q @ p) / scale, g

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
        if self.slacks:
            val, jac = _slack_residuals(len(self.slacks), z)
            vals.append(val)
            jacs.append(jac)
        return np.concatenate(vals), np.concatenate(jacs)

    def start_slacks(self, z: Array) -> Array:
        """The least slacks that meet the inequalities at ``z`` (without slacks)."""
        return _least_slacks(self.slacks, self.slack_of, self.sign,
                             self.state(z)["f"] if len(self.theta) else np.zeros(0), self.value)

    def equalities(self, z: Array) -> tuple[Array, Array]:
        """Flat targets, exact bounds at their global extremes, the rigid norm."""
        st = self.state(z)
        vals, jacs = [], []
        if self.pr.combination.equations_constrained:
            if "t_val" in st:
                vals.append(st["t_val"])
                jacs.append(st["t_jac"])
            if np.any(self.is_eq):
                vals.append(st["f"][self.is_eq] - self.value[self.is_eq])
                jacs.append(st["f_jac"][self.is_eq])
        _add_norm_row(self.pr, z, vals, jacs)
        return _stack(vals, jacs, len(z))

    def inequalities(self, z: Array) -> tuple[Array, Array]:
        """``sign * (value - f) >= 0`` at the window points; ordered way points."""
        st = self.state(z)
        vals, jacs = [], []
        ineq = ~self.is_eq
        if np.any(ineq):
            s = self.sign[ineq]
            val, jac = s * (self.value[ineq] - st["f"][ineq]), -s[:, None] * st["f_jac"][ineq]
            _allow_slacks(len(self.slacks), self.slack_of[ineq], z, val, jac)
            vals.append(val)
            jacs.append(jac)
        _add_order_rows(self.pr, z, vals, jacs)
        return _stack(vals, jacs, len(z))


def _slacks(problem: Problem) -> list[int]:
    """The goals that get a slack variable: the inside bounds, in the compromise; the exact
    bounds too, in the exact compromise (which only :func:`refine` runs)."""
    if not problem.combination.inside_slack:
        return []
    modes = ("below", "equal") if problem.combination.exact_slack else ("below",)
    return [g for g, goal in enumerate(problem.goals) if goal.mode in modes]


def _slack_of(slacks: list[int], owner: Index) -> Index:
    """Each row's slack (its index among ``slacks``) from the goal that owns the row; -1 for
    none."""
    out = np.full(len(owner), -1)
    for i, g in enumerate(slacks):
        out[owner == g] = i
    return out


def _allow_slacks(count: int, slack_of: Index, z: Array, val: Array, jac: Array) -> None:
    """Add to inequality rows ``val >= 0`` (Jacobian ``jac``) their bound's slack, the last
    ``count`` variables of ``z`` (``slack_of``: each row's, -1 for none), in place."""
    if not count:
        return
    has = np.flatnonzero(slack_of >= 0)
    col = len(z) - count + slack_of[has]
    val[has] += z[col]
    jac[has, col] = 1.0


def _slack_residuals(count: int, z: Array) -> tuple[Array, Array]:
    """The last ``count`` variables of ``z`` as residuals (the slacks' squares join the
    least squares), and their Jacobian."""
    rows = np.zeros((count, len(z)))
    rows[:, len(z) - count:] = np.eye(count)
    return z[len(z) - count:], rows


def _start(task, p: Array, th: Array) -> Array:
    """``z0`` of a round: the parameters, the thetas, and the least slacks that meet the
    task's inequalities there (none outside the compromise)."""
    z0 = np.r_[p, th]
    return np.r_[z0, task.start_slacks(z0)] if task.slacks else z0


def _least_slacks(slacks: list[int], slack_of: Index, sign: Array, f: Array,
                  value: Array) -> Array:
    """Each slack's least value that meets its rows ``sign * (value - f) + slack >= 0``."""
    out = np.zeros(len(slacks))
    has = slack_of >= 0
    np.maximum.at(out, slack_of[has], sign[has] * (f[has] - value[has]))
    return out


def _slsqp(task, z0: Array, d: int, theta_range: tuple[float, float], maxiter: int,
           ftol: float, slacks: int = 0):
    """Run SLSQP on ``task`` (``objective``, ``equalities``, ``inequalities`` with
    Jacobians); the first ``d`` variables are free, the last ``slacks`` at least 0, the
    rest thetas within the range."""
    from scipy.optimize import minimize

    cons = []
    if task.equalities(z0)[0].size:
        cons.append({"type": "eq", "fun": lambda z: task.equalities(z)[0],
                     "jac": lambda z: task.equalities(z)[1]})
    if task.inequalities(z0)[0].size:
        cons.append({"type": "ineq", "fun": lambda z: task.inequalities(z)[0],
                     "jac": lambda z: task.inequalities(z)[1]})
    return minimize(task.objective, z0, jac=True, method="SLSQP",
                    bounds=([(None, None)] * d + [theta_range] * (len(z0) - d - slacks)
                            + [(0.0, None)] * slacks),
                    constraints=cons, options={"maxiter": maxiter, "ftol": ftol})


def _add_norm_row(pr: Problem, z: Array, vals: list[Array], jacs: list[Array]) -> None:
    """Append the rigid family's ``a^2 + b^2 - 1 = 0`` (nothing for the other families)."""
    d = pr.transform.size
    norm = pr.transform.norm_condition(z[:d])
    if norm is not None:
        row = np.zeros((1, len(z)))
        row[0, :d] = norm[1]
        vals.append(np.atleast_1d(norm[0]))
        jacs.append(row)


def _add_order_rows(pr: Problem, z: Array, vals: list[Array], jacs: list[Array]) -> None:
    """With ``ordered``, append ``theta_{i+1} - theta_i >= 0`` for the way points' thetas."""
    k = pr.waypoint_count
    if not pr.ordered or k < 2:
        return
    d = pr.transform.size
    rows = np.zeros((k - 1, len(z)))
    rows[np.arange(k - 1), d + np.arange(k - 1)] = -1.0
    rows[np.arange(k - 1), d + np.arange(1, k)] = 1.0
    vals.append(np.diff(z[d: d + k]))
    jacs.append(rows)


def _stack(vals: list[Array], jacs: list[Array], n: int) -> tuple[Array, Array]:
    if not vals:
        return np.zeros(0), np.zeros((0, n))
    return np.concatenate(vals), np.concatenate(jacs)


def polish(problem: Problem, p: Array, rounds: int = 8) -> Solution:
    """Solve the exact problem from ``p`` with rounds of SLSQP on :class:`_Window` problems
    (fixed extremes: fast and steady), relocating every extreme and shrinking the window
    between rounds, each round ending with a Gauss-Newton projection onto the equalities.
    Under constraints, :data:`STALLED_ROUNDS` rounds in a row at SLSQP's iteration limit
    that bring the goals no nearer (:data:`STALL`) end it."""
    th = target_thetas(problem, p)
    lo, hi = problem.theta_range
    delta = 8 * (hi - lo) / max(problem.samples - 1, 1)
    floor = WINDOW_FLOOR * (hi - lo)
    sol = evaluate(problem, p, th, 0)
    stalled, nearest = 0, sol.violation
    for it in range(rounds):
        touches = _touches(sol)
        win = _Window(problem, sol, target_shifts(problem, p, th), delta)
        z0, ns = _start(win, p, th), len(win.slacks)
        res = _slsqp(win, z0, len(p), (lo, hi), maxiter=100, ftol=FTOL_WINDOW, slacks=ns)
        z = res.x if np.all(np.isfinite(res.x)) else z0
        z = _project(win, z, lo, hi)
        z[: len(p)] = problem.transform.feasible(z[: len(p)])
        moved = np.linalg.norm(z[: len(p)] - p) / (1 + np.linalg.norm(p))
        p, th = z[: len(p)], z[len(p): len(z) - ns]
        before = sol.objective
        sol = evaluate(problem, p, th, it + 1)
        shift = np.max(np.abs(_touches(sol) - touches), initial=0.0)
        settled = (abs(before - sol.objective) <= OBJECTIVE_SETTLED * abs(before)
                   and shift < 0.5 * delta)
        if settled:  # the extremes and the objective have settled: tighten the window
            delta = max(0.25 * delta, floor)
        if problem.combination.round_settled(moved, sol, problem.scale, step=MOVED_WINDOW):
            break
        # rounds at SLSQP's iteration limit that bring the goals no nearer than the nearest
        # round so far, STALLED_ROUNDS in a row: an infeasible start would run every round
        # to that limit (the rounds SLSQP ends otherwise, at a failed line search, are not
        # counted: the goals a later round meets can be beyond one)
        if problem.combination.equations_constrained:
            stuck = (res.status == SLSQP_ITERATION_LIMIT and not problem.met(sol)
                     and sol.violation > STALL * nearest)
            stalled = stalled + 1 if stuck else 0
            nearest = min(nearest, sol.violation)
            if stalled == STALLED_ROUNDS:
                break
    return sol


def refine(problem: Problem, sol: Solution, rounds: int = 8) -> Solution:
    """Finish a polished solution with the extremes tracked inside SLSQP (:class:`_Tracked`),
    which reaches the exact optimum the windows only approach, in at most ``rounds`` rounds;
    the better of the two."""
    refined = _polish_tracked(problem, sol.p, sol.target_theta, rounds)
    return refined if rank_key(problem, refined) < rank_key(problem, sol) else sol


class _Tracked(_Cached):
    """The exact problem for SLSQP, extremes tracked; variables ``z = [p, thetas of the flat targets]``.

    Each goal's local extremes, located once per round, are *tracked* as ``p`` moves: Newton
    steps on the analytic derivative along the path (its own derivative by central
    differences) keep each at its stationary point; on a piecewise-linear chart each is
    relocated exactly instead (:meth:`_track_piecewise`). Extremes at corners of the pattern and
    at the ends of the range stay where they are.

    In the compromise (:class:`~meshmap.placement.combination.Compromise`) every inside
    bound gets a slack variable, appended to ``z``: the most its path may pass it by. The
    slack's square joins the misses, and the inequalities at the bound's extremes allow it:
    the least sum of squares is then the least of the misses as
    :func:`~meshmap.placement.problem.evaluate` counts them (each bound's at its global
    extreme), and the inequalities are always compatible. In the exact compromise
    (:class:`~meshmap.placement.combination.ExactCompromise`) every exact bound gets one as
    well: at least its miss at each extreme, and at least the shortfall of the touch point
    (the reverse inequality there); its rounds are solved by
    :func:`~meshmap.placement.newton.slack_least_squares`.
    """

    def __init__(self, problem: Problem, extremes: list[Extremes], values: Array,
                 shifts: Array) -> None:
        self.pr = problem
        self.d = problem.transform.size
        self.shifts = shifts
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
                            <= AT_CORNER * (1 + abs(hi)), axis=1)
        self.slacks = _slacks(problem)
        self.slack_of = _slack_of(self.slacks, self.owner)
        slacked = self.slack_of >= 0
        # exact bounds: equality at the touch point, inequalities at the others; with a
        # slack (the exact compromise), inequalities at every extreme and the reverse one at
        # the touch point: the slack is at least the bound's miss on either side
        self.is_eq = self.touch & (self.mode == "equal") & ~slacked
        constrained = np.array([problem.combination.constrains(m) for m in self.mode], bool)
        ineq = (constrained | slacked) & ~self.is_eq
        reverse = self.touch & (self.mode == "equal") & slacked
        self.ineq_rows = np.r_[np.flatnonzero(ineq), np.flatnonzero(reverse)]
        flip = np.where(self.mode == "reach", -1.0, 1.0) * self.sign
        self.ineq_sign = np.r_[flip[ineq], -flip[reverse]]
        self.step = 1e-6 * (hi - lo)
        self.max_move = 10 * (hi - lo) / max(problem.samples, 2)
        self.last = self.theta0.copy()

    def _compute(self, z: Array) -> tuple:
        pr, d = self.pr, self.d
        p = z[:d]
        t_val = t_jac = None
        if pr.targets:
            t_val, t_jac = target_residuals(pr, z, self.shifts)
        e_val = e_jac = None
        if len(self.theta0):
            if pr.surface.smooth:
                theta = self._track(p)
            else:
                theta, moving = self._track_piecewise(p)
            basis = pr.transform.basis(pr.pattern(theta))
            vals, grad, _ = pr.path(p, theta)
            rows = np.arange(len(theta))
            e_val = vals[rows, self.column]
            g = grad[rows, self.column, :]
            if not pr.surface.smooth:
                g[~self.fixed] = moving
            e_jac = np.einsum("nj,njd->nd", g, basis)
        return t_val, t_jac, e_val, e_jac

    def _track_piecewise(self, p: Array) -> tuple[Array, Array]:
        """The tracked extremes at ``p`` on a piecewise-linear chart, which has no curvature
        for Newton steps: each is relocated exactly (inside a face or at an edge crossing,
        :func:`~meshmap.placement.piecewise.window_maxima`) as the largest in a window of
        ``max_move`` either side of where it was. Returns the thetas and, for the free ones,
        the flat gradients of their values as the path moves."""
        theta = self.last.copy()
        free = ~self.fixed
        if not np.any(free):
            return theta, np.zeros((0, 2))
        lo, hi = self.pr.theta_range
        offsets = self.max_move * np.linspace(-1.0, 1.0, TRACK_WINDOW)
        windows = np.clip(theta[free][:, None] + offsets, lo, hi)
        flat, at = self.pr.flat_path(p)
        theta[free], moving = window_maxima(flat, at, windows, self.column[free],
                                            self.sign[free], self.pr.scale)
        self.last = theta
        return theta, moving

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
        idx, col3, sign3 = np.arange(3 * n), np.tile(col, 3), np.tile(sign, 3)
        for _ in range(8):
            _, slope = columns(np.concatenate([t, t + h, t - h]))
            g = slope[idx, col3] * sign3
            curv = (g[n: 2 * n] - g[2 * n:]) / (2 * h)
            ok = curv < 0
            step = np.clip(np.where(ok, -g[:n] / np.where(ok, curv, -1.0), 0.0),
                           -self.max_move, self.max_move)
            t = np.clip(t + step, lo, hi)
            if np.max(np.abs(step)) < TRACK_STEP * (1 + abs(hi)):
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
            sel = self.ineq_rows
            if len(sel):
                # equal/below: side * (value - f) >= 0; reach: side * (f - value) >= 0
                s = self.ineq_sign
                rows = np.zeros((len(sel), len(z)))
                rows[:, : self.d] = -s[:, None] * e_jac[sel]
                val = s * (self.value[sel] - e_val[sel])
                _allow_slacks(len(self.slacks), self.slack_of[sel], z, val, rows)
                vals.append(val)
                jacs.append(rows)
        return vals, jacs

    # what SLSQP asks for -----------------------------------------------------------------
    def objective(self, z: Array) -> tuple[float, Array]:
        d, Q = self.d, self.pr.Q
        p = z[:d]
        if self.pr.combination.equations_constrained:
            g = np.zeros_like(z)
            # scaled so its Hessian is Q / max eig(Q): SLSQP's first quasi-Newton matrix is I
            g[:d] = Q @ p / self.pr.q_scale
            return 0.5 * float(p @ Q @ p) / self.pr.q_scale, g
        res, jac = self.residuals(z)
        reg = LEAST_SQUARES_WEIGHT * self.pr.q_scale
        g = 2 * res @ jac
        g[:d] += 2 * reg * Q @ p
        return float(res @ res) + reg * float(p @ Q @ p), g

    def checkpoint(self) -> Array:
        """Where the extremes are tracked from (for :meth:`restore`)."""
        return self.last.copy()

    def restore(self, kept: Array) -> None:
        """Track the extremes from ``kept`` again (a trial that moved them was rejected)."""
        self.last, self._key = kept.copy(), None

    def tie_hessian(self, n: int) -> Array:
        """Least squares: the Hessian of :meth:`objective`'s tie-breaking ``p^T Q p`` term,
        over the ``n`` variables of ``z``."""
        out = np.zeros((n, n))
        out[: self.d, : self.d] = 2 * LEAST_SQUARES_WEIGHT * self.pr.q_scale * self.pr.Q
        return out

    def residuals(self, z: Array) -> tuple[Array, Array]:
        """Least squares: the flat targets' misses, the exact bounds' misses at their tracked
        global extremes and the ridge lines' (zero where reached), with their Jacobian."""
        v1, j1 = self._pieces(z, "targets")
        v2, j2 = self._pieces(z, "equal")
        _, _, e_val, e_jac = self.state(z)
        sel = self.touch & (self.mode == "reach")
        if e_val is not None and np.any(sel):
            # the path's range must reach the line: side * (f - value) >= 0
            gap = self.sign[sel] * (e_val[sel] - self.value[sel])
            short = gap < 0
            rows = np.zeros((int(sel.sum()), len(z)))
            rows[:, : self.d] = np.where(short[:, None], self.sign[sel][:, None] * e_jac[sel],
                                         0.0)
            v2, j2 = v2 + [np.where(short, gap, 0.0)], j2 + [rows]
        if self.slacks:
            val, jac = _slack_residuals(len(self.slacks), z)
            v2, j2 = v2 + [val], j2 + [jac]
        return _stack(v1 + v2, j1 + j2, len(z))

    def start_slacks(self, z: Array) -> Array:
        """The least slacks that meet the inequalities at ``z`` (without slacks): each
        bound's largest miss at its tracked extremes, 0 where none."""
        e_val = self.state(z)[2]
        sel = self.ineq_rows
        return _least_slacks(self.slacks, self.slack_of[sel], self.ineq_sign,
                             e_val[sel] if e_val is not None else np.zeros(0), self.value[sel])

    def equalities(self, z: Array) -> tuple[Array, Array]:
        """Flat targets, exact bounds at their tracked extremes, the rigid norm."""
        vals, jacs = [], []
        if self.pr.combination.equations_constrained:
            v1, j1 = self._pieces(z, "targets")
            v2, j2 = self._pieces(z, "equal")
            vals, jacs = v1 + v2, j1 + j2
        _add_norm_row(self.pr, z, vals, jacs)
        return _stack(vals, jacs, len(z))

    def inequalities(self, z: Array) -> tuple[Array, Array]:
        """Other extremes inside their bounds, ridge lines reached, ordered way points."""
        vals, jacs = self._pieces(z, "ineq")
        _add_order_rows(self.pr, z, vals, jacs)
        return _stack(vals, jacs, len(z))


def _polish_tracked(problem: Problem, p: Array, th: Array, rounds: int = 8,
                    maxiter: int = 200) -> Solution:
    """Solve the exact problem from ``p``: SLSQP with tracked extremes; relocate every
    extreme and repeat until a round changes nothing and every goal is met.

    In the least-squares sense the round with the least misses whose path keeps to the
    chart's domain is returned when the last one's misses are larger by more than rounding
    (:func:`_less_missed`): a round can end with larger misses than the one before it, when
    another local extreme than the one tracked becomes the global one as ``p`` moves. Under
    constraints the last round is returned: it meets them to the polish's precision, where an
    earlier one of smaller objective may only come near."""
    lo, hi = problem.theta_range
    sol = best = evaluate(problem, p, th, 0)
    stalled, nearest = 0, sol.violation
    for it in range(rounds):
        shifts = target_shifts(problem, p, th)
        exact = _Tracked(problem, sol.extremes, sol.values, shifts)
        z0, ns = _start(exact, p, th), len(exact.slacks)
        res = _newton(problem, exact, z0, len(p), (lo, hi))
        if res is None:
            res = _slsqp(exact, z0, len(p), (lo, hi), maxiter=maxiter, ftol=FTOL_TRACKED,
                         slacks=ns)
        z = res.x if np.all(np.isfinite(res.x)) else z0
        z = _project(exact, z, lo, hi)
        z[: len(p)] = problem.transform.feasible(z[: len(p)])
        moved = np.linalg.norm(z[: len(p)] - p) / (1 + np.linalg.norm(p))
        p, th = z[: len(p)], z[len(p): len(z) - ns]
        sol = evaluate(problem, p, th, it + 1)
        improved = _less_missed(problem, sol, best)
        if improved and _inside(problem, p):
            best = sol
        if problem.combination.round_settled(moved, sol, problem.scale, step=MOVED_TRACKED,
                                             converged=res.status == 0):
            break
        # rounds that brought the goals no nearer than the nearest round so far,
        # STALLED_ROUNDS in a row: the goals are out of this start's reach (an infeasible
        # placement would otherwise run every round, most to the iteration limit); in the
        # least-squares sense, rounds that did not lower the least misses so far
        if problem.combination.equations_constrained:
            stuck = not problem.met(sol) and sol.violation > STALL * nearest
        else:
            stuck = not improved
        stalled = stalled + 1 if stuck else 0
        nearest = min(nearest, sol.violation)
        if stalled == STALLED_ROUNDS:
            break
    return best if _less_missed(problem, best, sol) else sol


def _less_missed(problem: Problem, a: Solution, b: Solution) -> bool:
    """In the least-squares sense, whether ``a``'s misses are less than ``b``'s by more than
    rounding (their root sums of squares ``GOAL_MET`` of the size apart); never under
    constraints."""
    return (not problem.combination.equations_constrained
            and np.sqrt(a.sse) < np.sqrt(b.sse) - GOAL_MET * problem.scale)


def _inside(problem: Problem, p: Array) -> bool:
    """Whether the path's samples for ``p`` lie in the chart's domain."""
    return bool(np.all(problem.surface.contains(problem.flat(p, problem.theta))))


def _newton(problem: Problem, task: _Tracked, z0: Array, d: int,
            theta_range: tuple[float, float]) -> newton.Result | None:
    """The round by :mod:`.newton` where it converges (SLSQP is not run), else None."""
    kept = task.checkpoint()
    if problem.combination.equations_constrained:
        res = newton.kkt_solve(task, z0, problem.scale, d, theta_range)
    elif problem.combination.exact_slack:
        res = newton.slack_least_squares(task, z0, d, theta_range, len(task.slacks))
    else:
        res = newton.gauss_newton(task, z0)
    if res is None:  # SLSQP starts where the extremes were, not where Newton left them
        task.restore(kept)
    return res


def _touches(sol: Solution) -> Array:
    """Thetas of each goal's global extreme."""
    return np.array([e.theta[e.best] for e in sol.extremes])


def _project(win: _Window | _Tracked, z: Array, lo: float, hi: float,
             steps: int = 4) -> Array:
    """Gauss-Newton steps onto the equalities (minimum-norm corrections); none in the
    least-squares sense, where the equations are not constraints."""
    if not win.pr.combination.equations_constrained:
        return z
    for _ in range(steps):
        c, jac = win.equalities(z)
        if c.size == 0 or np.max(np.abs(c)) < PROJECTED * win.pr.scale:
            break
        z = z + np.linalg.lstsq(jac, -c, rcond=None)[0]
        z[win.d:] = np.clip(z[win.d:], lo, hi)
    return z
