"""Screening: damped Gauss-Newton from many starts at once (numpy, batched).

Each iteration assigns every flat target's theta on the samples, takes every extreme on the
samples, and solves the linearised goals (one small Levenberg-Marquardt or minimum-||K|| KKT
solve per start). It only has to land starts in the right basins; :mod:`.polish` does the rest.
"""

from __future__ import annotations

import numpy as np

from meshmap.placement.problem import Array, Problem
from meshmap.tolerances import SCREEN_NEAR, SCREEN_RCOND, SCREEN_SLACK

#: Samples and iterations of the screening.
SCREEN_SAMPLES = 384
SCREEN_ITERATIONS = 25


def starts(problem: Problem, count: int, rng: np.random.Generator) -> Array:
    """(count, size) deterministic starts: orientations around the circle, mirrored or not
    (families with mirror images), rows tilted independently (families whose rows are
    parameters of their own), sized and centred on the goals."""
    tr = problem.transform
    r = problem.pattern(np.linspace(*problem.theta_range, 512))
    centre = r.mean(axis=0)
    radius = max(float(np.sqrt(np.mean(np.sum((r - centre) ** 2, axis=1)))), 1e-300)
    goal_uv, goal_radius = _goal_extent(problem)
    scale = goal_radius / radius
    n_angles = max(count // 2, 1) if tr.mirrored_starts else count
    angles = np.linspace(0, 2 * np.pi, n_angles, endpoint=False)
    # one way point: it may sit anywhere along the pattern (the least ||K|| usually puts it
    # far from the pattern's centre), so each start puts it at its own theta
    lo, hi = problem.theta_range
    single = problem.waypoint_count == 1
    if single:  # (drawn only then: other problems keep their starts)
        at = problem.pattern(lo + (hi - lo) * (np.arange(count) + rng.uniform(size=count))
                             / count)
    out = []
    for k in range(count):
        angle = angles[k % n_angles] + 0.1 * rng.standard_normal()
        p = tr.start(scale * np.exp(0.3 * rng.standard_normal()), angle, k >= n_angles,
                     np.zeros(2))
        m = tr.linear_part(p)
        if tr.row_slices is not None:  # tilt the second row on its own: the rows may differ
            tilt = rng.uniform(-0.6, 0.6)
            m[1] = np.array([[np.cos(tilt), -np.sin(tilt)], [np.sin(tilt), np.cos(tilt)]]) @ m[1]
        out.append(tr.params(m, goal_uv - m @ (at[k] if single else centre)))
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
    centre = np.array(surface.chart_center, dtype=np.float64)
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
    theta = theta[~problem.pattern.on_travel(theta)]  # a pattern in pieces: not on travels
    basis = problem.transform.basis(problem.pattern(theta))  # (n, 2, d)
    Q = problem.Q
    W = _inverse_sqrt(Q)
    mu = np.full(len(p), 1e-2)
    rows, rhs, viol = _linearise(problem, p, theta, basis)
    for _ in range(SCREEN_ITERATIONS):
        near = viol < SCREEN_NEAR * problem.scale
        ata = np.einsum("smi,smj->sij", rows, rows)
        damp = (mu * (np.einsum("sii->s", ata) / len(Q) + 1e-300))[:, None]
        q = np.linalg.solve(ata + damp[:, :, None] * Q,
                            (np.einsum("smi,sm->si", rows, rhs) + damp * (p @ Q))[..., None])[..., 0]
        if np.any(near):
            with np.errstate(invalid="ignore", over="ignore"):
                q[near] = np.einsum("ij,sjk,sk->si", W,
                                    np.linalg.pinv(rows[near] @ W, rcond=SCREEN_RCOND), rhs[near])
        q = np.where(np.all(np.isfinite(q), axis=1)[:, None], q, p)
        q = problem.transform.feasible(q)
        new_rows, new_rhs, new_viol = _linearise(problem, q, theta, basis)
        better = new_viol < np.where(near, viol + SCREEN_SLACK * problem.scale, viol)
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
    flat = (p @ basis.reshape(-1, basis.shape[-1]).T).reshape(s, -1, 2)  # (s, n, 2)
    pts, jac = problem.surface.point_and_jacobian(flat)  # (s, n, 3), (s, n, 3, 2)
    rows, rhs, viol = [], [], np.zeros(s)
    for t in problem.targets:
        delta = flat - t.target
        gap = np.sum((delta - problem.shift(delta)) ** 2, axis=-1)
        j = np.argmin(gap, axis=1)
        rows.append(basis[j])
        rhs.append(t.target + problem.shift(flat[pick, j] - t.target))
        viol = np.maximum(viol, np.sqrt(gap[pick, j]))
    if problem.goals:
        signs = np.array([g.side for g in problem.goals])
        by_column = {g.column: problem.column(g.column, pts, flat) for g in problem.goals}
        vals = np.stack([by_column[g.column] for g in problem.goals], axis=1)  # (s, goals, n)
        values = problem.goal_values(vals.min(axis=2), vals.max(axis=2))
        for k, g in enumerate(problem.goals):
            f = vals[:, k]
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
            dp = np.einsum("sj,sjd->sd", problem.column_gradient(g.column, jac[pick, j]),
                           basis[j])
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
