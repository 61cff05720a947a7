"""Small Newton solves of a polish round: active-set SQP and Gauss-Newton without SciPy, and a
Levenberg-Marquardt for least squares with slack variables.

The tracked polish (:class:`~meshmap.placement.polish._Tracked`) ends where a start is already
in its optimum's basin: the objective is ``p^T Q p`` (constrained regime) or the equations'
sum of squares (least squares), the constraints are the goals at their tracked extremes with
exact Jacobians. There a Newton step on the KKT conditions of the active constraints (or a
Gauss-Newton step on the residuals) converges in a few iterations, at a fraction of SLSQP's
cost and without importing ``scipy.optimize``. :func:`kkt_solve` and :func:`gauss_newton`
return ``None`` whenever they cannot certify their answer (no convergence, an inequality's
multiplier of the wrong sign, a constraint left violated): the caller then runs SLSQP.
:func:`slack_least_squares` is the exact compromise's round (its inequalities are each
slack's rows, its subproblems small quadratic programs solved by SciPy's NNLS).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from meshmap.placement.problem import Array

#: Newton iterations before giving up (SLSQP takes over).
ITERATIONS = 40
#: Iterations without the constraints' curvature in the Newton matrix (nearly linear
#: constraints converge without it, and it costs a Jacobian per variable).
CURVED = 3
#: Converged when the step is at most this, relative to ``1 + ||z||``, ...
STEP = 1e-13
#: ... every constraint met to this (absolute, in the constraints' units: the surface's) ...
MET = 1e-13
#: ... and every active inequality's multiplier at least ``-MULTIPLIER`` times the largest.
MULTIPLIER = 1e-9


@dataclass
class Result:
    """What the polish reads of a solve: the point and whether it converged (``status`` 0)."""

    x: Array
    status: int = 0


def kkt_solve(task, z0: Array, scale: float, d: int, theta_range: tuple[float, float],
              iterations: int = ITERATIONS) -> Result | None:
    """Minimise ``task.objective`` (a quadratic: its gradient ``g`` and Hessian ``H`` from two
    gradient calls) subject to ``task.equalities(z) = 0`` and ``task.inequalities(z) >= 0``,
    from ``z0``, by Newton steps on the KKT conditions of the equalities and the active
    inequalities (those met with equality or violated). ``None`` when it does not converge
    to a KKT point (see the module docstring); variables past the first ``d`` are thetas,
    which must end inside ``theta_range``."""
    n = len(z0)
    task = _Ranged(task, d, theta_range)
    z = np.array(z0, dtype=np.float64)
    _, g0 = task.objective(z)
    H = np.empty((n, n))
    for i in range(n):  # the objective is quadratic: its Hessian is exact from differences
        e = np.zeros(n)
        e[i] = 1.0
        H[:, i] = task.objective(z + e)[1] - g0
    H = 0.5 * (H + H.T)
    tol = MET * scale
    lo, hi = theta_range
    active: Array | None = None
    W = np.zeros((n, n))  # the constraints' curvature, weighted by their multipliers
    for it in range(iterations):
        _, g = task.objective(z)
        ce, je = task.equalities(z)
        ci, ji = task.inequalities(z)
        if active is None:
            active = ci <= tol
        while True:  # the step, with every inequality it would cross made active
            A = np.concatenate([je, ji[active]])
            c = np.concatenate([ce, ci[active]])
            m = len(c)
            if m > n:
                return None
            kkt = np.block([[H + W, A.T], [A, np.zeros((m, m))]])
            try:
                sol = np.linalg.solve(kkt, np.concatenate([-g, -c]))
            except np.linalg.LinAlgError:
                return None
            if not np.all(np.isfinite(sol)):
                return None
            dz, lam = sol[:n], -sol[n:]
            trial = z + dz
            ct, _ = task.inequalities(trial)
            crossed = ~active & (ct < -tol)
            if not np.any(crossed):
                break
            active = active | crossed
            task.inequalities(z)  # (the tracked extremes back where they were)
        lam_ineq = lam[len(ce):]
        z = trial
        if it >= CURVED:  # not settled in a few steps: the constraints' curvature matters
            W = _curvature(task, z, active, -lam)
        if np.linalg.norm(dz) <= STEP * (1 + np.linalg.norm(z)):
            big = max(float(np.max(np.abs(lam), initial=0.0)), 1e-300)
            drop = lam_ineq < -MULTIPLIER * big
            if np.any(drop):  # an inequality that pulls the wrong way: release it
                idx = np.flatnonzero(active)
                active = active.copy()
                active[idx[drop]] = False
                continue
            ce, _ = task.equalities(z)
            ci, _ = task.inequalities(z)
            if np.max(np.abs(ce), initial=0.0) <= tol and np.min(ci, initial=0.0) >= -tol:
                z[d:] = np.clip(z[d:], lo, hi)  # (met to the tolerance: exactly inside)
                return Result(z)
    return None


class _Ranged:
    """A task whose inequalities also keep the thetas (variables past ``d``) in range."""

    def __init__(self, task, d: int, theta_range: tuple[float, float]) -> None:
        self.task, self.d, self.range = task, d, theta_range

    def objective(self, z: Array) -> tuple[float, Array]:
        return self.task.objective(z)

    def equalities(self, z: Array) -> tuple[Array, Array]:
        return self.task.equalities(z)

    def inequalities(self, z: Array) -> tuple[Array, Array]:
        ci, ji = self.task.inequalities(z)
        k = len(z) - self.d
        if k == 0:
            return ci, ji
        lo, hi = self.range
        eye = np.zeros((k, len(z)))
        eye[np.arange(k), self.d + np.arange(k)] = 1.0
        return (np.concatenate([ci, z[self.d:] - lo, hi - z[self.d:]]),
                np.concatenate([ji.reshape(-1, len(z)), eye, -eye]))


def _curvature(task, z: Array, active: Array, y: Array) -> Array:
    """``d/dz (A(z)^T y)``: the active constraints' Hessians weighted by ``y``, by forward
    differences of their Jacobians (the tracked extremes move with ``z``, as they should)."""
    n = len(z)

    def pull(at: Array) -> Array:
        _, je = task.equalities(at)
        _, ji = task.inequalities(at)
        return np.concatenate([je, ji[active]]).T @ y

    base = pull(z)
    W = np.empty((n, n))
    for j in range(n):
        h = 1e-7 * (1 + abs(z[j]))
        step = z.copy()
        step[j] += h
        W[:, j] = (pull(step) - base) / h
    task.inequalities(z)  # (the tracked extremes back at z)
    return 0.5 * (W + W.T)


def gauss_newton(task, z0: Array, iterations: int = ITERATIONS) -> Result | None:
    """Least squares without constraints: Levenberg-Marquardt on ``task.residuals`` (the
    misses and their Jacobian), accepted steps lowering ``task.objective``. ``None`` when
    the task has constraints or the iteration does not settle."""
    z = np.array(z0, dtype=np.float64)
    if task.equalities(z)[0].size or task.inequalities(z)[0].size:
        return None
    f, _ = task.objective(z)
    mu = 1e-3
    for _ in range(iterations):
        r, J = task.residuals(z)
        jtj = J.T @ J
        grad = J.T @ r
        diag = np.maximum(np.diag(jtj), 1e-12 * max(float(np.max(np.diag(jtj))), 1e-300))
        while mu < 1e12:
            try:
                dz = np.linalg.solve(jtj + mu * np.diag(diag), -grad)
            except np.linalg.LinAlgError:
                return None
            trial = z + dz
            ft, _ = task.objective(trial)
            if np.isfinite(ft) and ft <= f:
                break
            mu *= 10
        else:
            return Result(z)  # no step lowers the sum: a minimum to working precision
        done = (f - ft) <= 1e-15 * max(f, 1e-300) or (
            np.linalg.norm(dz) <= STEP * (1 + np.linalg.norm(z)))
        z, f = trial, ft
        mu = max(mu / 10, 1e-12)
        if done:
            return Result(z)
    return None


def slack_least_squares(task, z0: Array, d: int, theta_range: tuple[float, float],
                        slacks: int, iterations: int = ITERATIONS) -> Result | None:
    """Least squares whose last ``slacks`` variables are slacks, each at least the misses of
    the rows ``task.inequalities(z) >= 0`` it appears in (a bound's misses at its local
    extremes) and its square one of ``task.residuals``, from ``z0``.

    Levenberg-Marquardt on the Lagrangian: each step minimises the Gauss-Newton model of the
    sum, with the rows' curvature weighted by their multipliers of the step before (by
    differences of their Jacobians), subject to the rows linearised (:func:`inequality_qp`).
    Each trial's slacks are then the least that meet its rows (``task.start_slacks``): the
    sum a step must lower is the true one, every bound's miss at its largest extreme. A
    trial that raises it is tried again with the rows shifted by their curvature there (a
    second-order correction), then with more damping (Nielsen's update). Variables ``d`` to
    the slacks are thetas, kept inside ``theta_range``.

    ``None`` when the task has equalities (SLSQP takes those); else the point, ``status`` 1
    when ``iterations`` did not settle it (a round of the polish: the next round relocates
    the extremes). ``task`` also gives ``tie_hessian(n)`` (the Hessian of the objective
    beyond its residuals) and ``checkpoint()`` / ``restore(kept)`` of its tracked extremes,
    which a rejected trial must not move."""
    n = len(z0)
    free = n - slacks
    lo, hi = theta_range
    z = np.array(z0, dtype=np.float64)
    if task.equalities(z)[0].size:
        return None
    z[free:] = task.start_slacks(z[:free])
    f, g = task.objective(z)
    mu = 1e-3
    k = free - d
    in_range = np.zeros((2 * k, n))  # the thetas' rows: theta - lo >= 0, hi - theta >= 0
    in_range[np.arange(k), d + np.arange(k)] = 1.0
    in_range[k + np.arange(k), d + np.arange(k)] = -1.0
    lam = None
    for _ in range(iterations):
        _, J = task.residuals(z)
        ci, A = task.inequalities(z)
        A = A.reshape(-1, n)
        kept = task.checkpoint()
        jtj = J.T @ J
        H = 2 * jtj + task.tie_hessian(n)
        if lam is not None and np.any(lam[: len(ci)] > 0):
            H -= _row_curvature(task, z, lam[: len(ci)])
        th = z[d:free]
        G = np.concatenate([A, in_range])
        h = np.concatenate([-ci, lo - th, th - hi])
        scale = np.diag(jtj + A.T @ A)
        scale = np.maximum(scale, 1e-12 * max(float(np.max(scale)), 1e-300))
        grow = 2.0
        while mu < 1e12:
            damped = H + 2 * mu * np.diag(scale)
            step = inequality_qp(damped, g, G, h)
            if step is None:
                mu *= 10
                continue
            dz, lam_trial = step
            trial, ft, gt = _slack_trial(task, z, dz, d, free, theta_range)
            if np.isfinite(ft) and ft > f:
                # the rows at the trial beyond their linearisation, taken into the step
                beyond = task.inequalities(trial)[0] - ci - A @ (trial - z)
                task.restore(kept)
                step = inequality_qp(damped, g, G, h - np.r_[beyond, np.zeros(2 * k)])
                if step is not None:
                    dz, lam_trial = step
                    trial, ft, gt = _slack_trial(task, z, dz, d, free, theta_range)
            if np.isfinite(ft) and ft <= f:
                break
            task.restore(kept)
            mu *= grow
            grow *= 2
        else:
            task.objective(z)  # (the tracked extremes back at z)
            return Result(z)  # no step lowers the sum: a minimum to working precision
        done = (f - ft) <= 1e-15 * max(f, 1e-300) or (
            np.linalg.norm(dz) <= STEP * (1 + np.linalg.norm(z)))
        taken = trial - z
        predicted = -(g @ taken + 0.5 * taken @ H @ taken)
        ratio = (f - ft) / predicted if predicted > 0 else 0.0
        z, f, g, lam = trial, ft, gt, lam_trial
        mu = max(mu * max(1 / 3, 1 - (2 * ratio - 1) ** 3), 1e-12)
        if done:
            return Result(z)
    return Result(z, status=1)


def _slack_trial(task, z: Array, dz: Array, d: int, free: int,
                 theta_range: tuple[float, float]) -> tuple[Array, float, Array]:
    """``z + dz`` with its thetas in range and its slacks the least that meet its rows; the
    objective there and its gradient."""
    trial = z + dz
    trial[d:free] = np.clip(trial[d:free], *theta_range)
    trial[free:] = task.start_slacks(trial[:free])
    ft, gt = task.objective(trial)
    return trial, ft, gt


def _row_curvature(task, z: Array, lam: Array) -> Array:
    """``d/dz (A(z)^T lam)`` for the inequality rows: their Hessians weighted by ``lam``, by
    forward differences of their Jacobians (the tracked extremes move with ``z``)."""
    n = len(z)
    rows = lam > 0
    base = task.inequalities(z)[1].reshape(-1, n)[rows].T @ lam[rows]
    kept = task.checkpoint()
    W = np.empty((n, n))
    for j in range(n):
        step = z.copy()
        step[j] += 1e-7 * (1 + abs(z[j]))
        W[:, j] = (task.inequalities(step)[1].reshape(-1, n)[rows].T @ lam[rows] - base) / (
            step[j] - z[j])
        task.restore(kept)
    return 0.5 * (W + W.T)


def inequality_qp(H: Array, g: Array, G: Array, h: Array) -> tuple[Array, Array] | None:
    """``argmin y^T H y / 2 + g^T y`` subject to ``G y >= h`` (``H`` positive definite) and
    the constraints' multipliers: reduced to a least-distance problem, solved by
    non-negative least squares (Lawson and Hanson, *Solving Least Squares Problems*,
    ch. 23). ``None`` when ``H`` is not positive definite or the constraints are
    incompatible."""
    from scipy.optimize import nnls

    try:
        L = np.linalg.cholesky(H)
    except np.linalg.LinAlgError:
        return None
    y0 = -np.linalg.solve(L.T, np.linalg.solve(L, g))  # the unconstrained minimum
    if not len(h) or np.all(G @ y0 >= h):
        return y0, np.zeros(len(h))
    # y = y0 + L^-T x: min |x|^2 / 2 subject to G L^-T x >= h - G y0
    Gr = np.linalg.solve(L, G.T).T
    hr = h - G @ y0
    n = len(g)
    lhs = np.concatenate([Gr.T, hr[None, :]])
    rhs = np.zeros(n + 1)
    rhs[n] = 1.0
    u, _ = nnls(lhs, rhs)
    res = lhs @ u - rhs
    if res[n] > -1e-14:
        return None
    return y0 + np.linalg.solve(L.T, -res[:n] / res[n]), u / -res[n]
