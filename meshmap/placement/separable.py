"""Separable goals: re-aim each row of K by a global search over its direction.

When every goal's column depends on one flat coordinate only (on the unit cylinder ``z = u``
and ``y = sin v``; on a plane ``x = u``, ``y = v``), there are no way points, and the objective
does not couple the rows of an affine K, each row ``(m, t)`` of K is a problem of its own: the
goals see the row only through the range ``[low, low + width]`` of its flat coordinate
``w(theta) = m . r(theta) + t`` along the path (the path is continuous, so its image is that
whole interval). Writing ``m = s (cos phi, sin phi)``, the range is
``[s g(phi) + t, s h(phi) + t]`` with ``h`` and ``g`` the support values of the pattern,
``max`` and ``min`` of ``(cos phi, sin phi) . r``; so for a given range

    s = width / (h - g),    t = low - s g,

and the row's cost is a function of ``phi`` alone. :func:`reaim` keeps each start's ranges
(its goals are then met exactly as before) and gives each row the direction of least cost, by a
dense search over ``phi``: the local solver would otherwise have to walk there along ridges
where the path's extremes trade places, which is slow. The search is global in ``phi``; the
ranges themselves are refined afterwards by the local solver.
"""

from __future__ import annotations

import numpy as np

from meshmap.placement.problem import Array, Problem
from meshmap.tolerances import NO_EXTENT

#: Directions of the dense search, the finer ones tried within a step of the best, and the
#: directions of the pass that finds the support points.
DIRECTIONS = 1024
FINE = 17
COARSE_DIRECTIONS = 512


def separable_rows(problem: Problem, p: Array) -> list[int] | None:
    """The rows of K that carry goals when the problem is separable (see the module
    docstring), else None. ``p`` are starts whose paths sample where the columns are tested:
    a column depends on one flat coordinate when its derivative in the other is exactly zero
    there (a structural zero of an analytic chart; a posed surface mixes the coordinates)."""
    pr = problem
    if pr.transform.row_slices is None or pr.targets or not pr.goals:
        return None
    first, second = pr.transform.row_slices
    if np.any(np.abs(pr.Q[first, second]) > 0):
        return None
    theta = pr.theta[:: max(1, len(pr.theta) // 64)]
    _, grad, _ = pr.path(p, theta)  # (s, n, c, 2)
    rows = set()
    for g in pr.goals:
        d = grad[..., g.column, :]
        on_u, on_v = np.all(d[..., 1] == 0), np.all(d[..., 0] == 0)
        if on_u == on_v:  # both (a constant column) or neither (coupled)
            return None
        rows.add(0 if on_u else 1)
    return sorted(rows)


def reaim(problem: Problem, p: Array, rows: list[int]) -> Array:
    """Starts ``p`` (s, 6) with each listed row of K turned to the direction of least cost
    that keeps its flat range along the path (on the problem's samples): the best of
    ``DIRECTIONS`` directions, then of ``FINE`` more within a step of it."""
    r = problem.pattern(problem.theta)  # (n, 2)
    support = _support_points(r)
    step = 2 * np.pi / DIRECTIONS
    coarse = np.arange(DIRECTIONS) * step
    out = np.array(p, dtype=np.float64, copy=True)
    pick = np.arange(len(out))
    for row in rows:
        cols = problem.transform.row_slices[row]
        w = r @ out[:, cols][:, :2].T + out[:, cols][:, 2]  # (n, s)
        low, width = w.min(axis=0), np.ptp(w, axis=0)
        Qr = problem.Q[cols, cols]
        cost, _ = _row_cost(coarse[None, :], support, low, width, Qr, rows=False)
        phi = coarse[np.argmin(cost, axis=1)][:, None] + step * np.linspace(-1, 1, FINE)
        cost, v = _row_cost(phi, support, low, width, Qr)
        best = np.argmin(cost, axis=1)
        before = np.einsum("si,ij,sj->s", out[:, cols], Qr, out[:, cols])
        better = cost[pick, best] < before
        out[better, cols] = v[pick, best][better]
    return out


def _row_cost(phi: Array, support: Array, low: Array, width: Array, Qr: Array,
              rows: bool = True) -> tuple[Array, Array | None]:
    """For directions ``phi`` (1 or s, D) and each start's range ``[low, low + width]``
    (s,): the row ``v = (s cos phi, s sin phi, shift)`` keeping that range, and its cost
    ``v^T Q_r v`` (inf where the pattern has no extent along phi); ``rows=False``: the
    cost alone."""
    u = np.stack([np.cos(phi), np.sin(phi)], axis=-1)  # (., D, 2)
    proj = u @ support.T  # (., D, m)
    h, g = proj.max(axis=-1), proj.min(axis=-1)
    spread = h - g
    ok = spread > NO_EXTENT * max(float(np.max(spread)), 1e-300)
    scale = width[:, None] / np.where(ok, spread, np.inf)  # (s, D)
    shift = low[:, None] - scale * g
    # v^T Q_r v term by term
    qmm = np.einsum("...i,ij,...j->...", u, Qr[:2, :2], u)
    cost = scale * scale * qmm + 2 * scale * shift * (u @ Qr[:2, 2]) + shift * shift * Qr[2, 2]
    cost = np.where(ok, cost, np.inf)
    if not rows:
        return cost, None
    return cost, np.stack([scale * u[..., 0], scale * u[..., 1], shift], axis=-1)  # (s, D, 3)


def _support_points(r: Array) -> Array:
    """The samples that are the farthest along some direction (the convex hull's vertices,
    as far as ``COARSE_DIRECTIONS`` directions and their neighbours find them)."""
    phi = np.linspace(0.0, 2 * np.pi, COARSE_DIRECTIONS, endpoint=False)
    proj = np.stack([np.cos(phi), np.sin(phi)], axis=1) @ r.T  # (C, n)
    idx = np.unique(np.argmax(proj, axis=1))
    # neighbours along the pattern: a support point between two coarse directions
    idx = np.unique(np.clip((idx[:, None] + np.arange(-3, 4)).ravel(), 0, len(r) - 1))
    return r[idx]
