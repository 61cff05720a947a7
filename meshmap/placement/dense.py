"""Way points alone, solved globally: a dense cover of the way points' thetas, certified.

For fixed thetas the way points ``B(r(theta_i)) p = y_i`` are linear in ``p``. With ``m``
the way points that fix a linear K (3 for affine, 2 for similarity: ``m = size / 2``):

* ``k <= m``: every tuple of thetas is feasible and the least ``p^T Q p`` is closed-form
  (``F(theta) = y^T S^-1 y``, :func:`meshmap.placement.targets._least_p`). The k-dimensional
  box of thetas is covered by a grid of spacing ``h``; every grid local minimum (no better
  neighbour among the ``3^k - 1`` around it) is refined (SLSQP on ``F``), the best kept.
* ``m < k <= size``: K is fixed by the first ``m`` ("base") way points, and every other way
  point j is met iff its target, taken back through K, lies on the pattern:
  ``r(theta_j) = q_j(theta_base)``. ``q_j`` does not depend on K: it is the same
  combination of the base pattern points as ``y_j`` is of the base targets (barycentric
  coordinates for affine K, a complex ratio for similarity), so it is a cheap sum over the
  grid. A base cell meets way point j when ``q_j`` is within ``tau_j`` of the pattern
  (a raster of the pattern's samples answers that for the whole grid), where ``tau_j`` is
  the most ``q_j`` moves within a cell (a Lipschitz bound: ``sum_i |Lambda_ji| L h / 2``
  plus the samples' spacing, ``L = max |r'|``): every base cell that holds a consistent
  tuple is kept. Each kept cell is projected onto the consistent set (Gauss-Newton,
  minimum-norm steps, all cells at once), its local minima of ``F`` among its kept
  neighbours are refined along the set (SLSQP with the misses as equalities), the best kept.

The result is ``certified`` at the grid's spacing: every local minimum of ``F`` on the set
whose basin (for the refinement) holds a grid point of that spacing is found, and the best
of them is returned. See docs/maths.md (Dense way points).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from meshmap.chunks import over_chunks
from meshmap.numerics import solve_spd_many
from meshmap.placement import targets
from meshmap.placement.problem import Array, Problem, Solution

#: Grid points per theta for the free case (by the count of way points) and for the base
#: way points of the constrained case (by the count of base way points).
FREE_GRID = {1: 4096, 2: 384, 3: 64}
BASE_GRID = {2: 384, 3: 48}
#: Grid cells evaluated at once (and projected, in the constrained case): a few hundred bytes
#: of temporaries each, so that a chunk's temporaries fit in the caches; the chunks run on
#: every core.
CELLS = 1 << 14
#: Samples of the pattern for the raster of the membership test, and the raster's cells
#: along its longer side.
CURVE_SAMPLES = 1 << 14
RASTER = 512
#: Gauss-Newton steps of the projection onto the consistent set, and its acceptance (of the
#: pattern's extent).
PROJECTION_STEPS = 5
PROJECTED_NEAR = 1e-9
#: A projected row has settled when its miss is at most this fraction of the surface's size.
SETTLED_MISS = 1e-14
#: Steps of the batched descent along the set; the distinct minima within this share of the
#: best objective are refined (at most this many).
DESCENT_STEPS = 40
DESCENDED = 256
REFINED_SHARE = 0.05
REFINED_MOST = 12
#: SLSQP iterations of each refinement.
REFINE_ITER = 60
#: Refined minima closer than this (of the theta range) are one.
SAME_MINIMUM = 1e-6
#: Objectives within this fraction of the least are tied (the copies of one minimum of a
#: symmetric pattern differ by rounding only).
TIED = 1e-11


def why_not(problem: Problem) -> str | None:
    """None when the dense method applies to ``problem``, else why not (in words)."""
    pr = problem
    if pr.goals or any(t.waypoint is None for t in pr.targets):
        return "bounds present"
    if not pr.targets:
        return "no way points"
    if pr.transform.unit_scale:
        return "rigid K is not covered by the dense method"
    if len(pr.targets) > pr.transform.size:
        return "too many way points for the dense method"
    if pr.ordered:
        return "ordered way points are not covered by the dense method"
    if any(pr.periods):
        return "periodic chart (the way points' copies are not covered)"
    lo, hi = pr.theta_range
    if len(pr.pattern.piece_ranges(lo, hi)) > 1:
        return "pattern in pieces is not covered by the dense method"
    return None


def solve_dense(problem: Problem) -> Solution | None:
    """The certified best placement (:attr:`Solution.optimality` says so), or None when no
    tuple of thetas meets the way points at the grid's resolution."""
    pr = problem
    k, m = len(pr.targets), pr.transform.size // 2
    y = np.array([t.target for t in pr.targets])
    Qinv = np.linalg.inv(pr.Q)
    if k <= m:
        zs, F, n_grid, h = _free_minima(pr, Qinv, y)
    else:
        zs, F, n_grid, h, base = _constrained_minima(pr, y)
    copy_of = _copies(zs, F)
    firsts = [i for i, j in enumerate(copy_of) if j == i]
    if k <= m:
        refined = [targets._finish(pr, Qinv, zs[i], y, REFINE_ITER) for i in firsts]
    else:
        order = np.r_[base, [i for i in range(k) if i not in base]]
        back = np.argsort(order)
        refined = []
        for i in firsts:
            x = targets._finish_constrained(
                pr, zs[i][order], lambda x: targets._square_p(pr, x, y[order]), 0,
                REFINE_ITER)
            refined.append(targets._onto_goals(pr, x[back], y))
    if not refined:
        return None
    sols = [_solution(pr, Qinv, z, y) for z in refined]
    met = [s for s in sols if pr.met(s)]
    if not met:
        return None
    # a copy counts as a distinct minimum where the one it copies was met
    copies = sum(1 for i, j in enumerate(copy_of) if j != i and pr.met(sols[firsts.index(j)]))
    distinct = _distinct([s.target_theta for s in met], pr.theta_range) + copies
    # ties (equal to rounding: a symmetric pattern's copies of one minimum) go to the least
    # thetas, so that rounding in the refinement does not decide which copy is returned
    least = min(s.objective for s in met)
    tied = [s for s in met if s.objective <= least + TIED * max(abs(least), 1e-300)]
    best = min(tied, key=lambda s: tuple(np.round(s.target_theta, 6)))
    lo, hi = pr.theta_range
    return dataclasses.replace(best, method="dense", optimality={
        "status": "certified",
        "method": "dense grid over the way points' thetas",
        "resolution": float(h),
        "grid": f"{n_grid} per theta over [{lo:.6g}, {hi:.6g}]",
        "local_minima": distinct,
        "refined": len(refined),
    })


def _copies(zs: list[Array], F: Array | None) -> list[int]:
    """For each minimum, the index of the one it copies (itself where none): minima whose
    walked ``F`` agree to :data:`TIED` are a symmetric pattern's copies of one minimum, and
    only the one of least thetas is refined (the one a tie goes to, :func:`solve_dense`).
    None for ``F`` (grid values, not walked down): every one is refined."""
    out = list(range(len(zs)))
    if F is None:
        return out
    key = [tuple(np.round(z, 6)) for z in zs]
    for i in range(len(zs)):
        tied = [j for j in range(len(zs))
                if abs(F[j] - F[i]) <= TIED * max(abs(F[i]), abs(F[j]), 1e-300)]
        out[i] = min(tied, key=lambda j: key[j])
    return out


def _solution(pr: Problem, Qinv: Array, z: Array, y: Array) -> Solution:
    """The evaluated placement for thetas ``z`` (a least-norm K for few way points, K from
    the best-conditioned square system for more)."""
    return targets._solution(pr, Qinv, z, y)


def _distinct(thetas: list[Array], theta_range: tuple[float, float]) -> int:
    """How many of the thetas differ by more than ``SAME_MINIMUM`` of the range."""
    tol = SAME_MINIMUM * (theta_range[1] - theta_range[0])
    kept: list[Array] = []
    for t in thetas:
        if all(np.max(np.abs(t - s)) > tol for s in kept):
            kept.append(t)
    return len(kept)


def _axis(pr: Problem, n: int) -> tuple[Array, float]:
    """``n`` cell centres over the theta range and their spacing."""
    lo, hi = pr.theta_range
    h = (hi - lo) / n
    return lo + h * (np.arange(n) + 0.5), h


def _grid_local_minima(values: Array, ok: Array) -> Array:
    """Flat indices of the cells of a k-dim grid with no better neighbour (NaN/unmet: worst)."""
    v = np.where(ok, values, np.inf)
    k = v.ndim
    padded = np.pad(v, 1, constant_values=np.inf)
    is_min = ok.copy()
    for offset in np.ndindex(*(3,) * k):
        if all(o == 1 for o in offset):
            continue
        sl = tuple(slice(o, o + s) for o, s in zip(offset, v.shape))
        is_min &= v <= padded[sl]
    return np.flatnonzero(is_min)


def _free_minima(pr: Problem, Qinv: Array, y: Array
                 ) -> tuple[list[Array], Array | None, int, float]:
    """Grid local minima of ``F`` over the k thetas (``k <= size / 2``), and their ``F``
    where they were walked down (None: grid cells, when there are few)."""
    k = len(pr.targets)
    n = FREE_GRID[k]
    axis, h = _axis(pr, n)
    total = n**k
    F = np.empty(total)

    def cells(start: int, stop: int) -> None:
        theta = axis[np.stack(np.unravel_index(np.arange(start, stop), (n,) * k), axis=-1)]
        F[start:stop] = _free_F(pr, Qinv, theta, y)

    for _ in over_chunks(total, cells, chunk=CELLS):
        pass
    F = F.reshape((n,) * k)
    picks = _grid_local_minima(F, np.isfinite(F))
    picks = picks[np.argsort(F.ravel()[picks])][:DESCENDED]
    z = axis[np.stack(np.unravel_index(picks, (n,) * k), axis=-1)]
    if len(z) <= REFINED_MOST:  # few: every one is refined
        return list(z), None, n, h
    z, Fz = _free_descend(pr, Qinv, z, F.ravel()[picks], y, h)
    best = _best_distinct(z, Fz, pr.theta_range)
    return [z[i] for i in best], Fz[best], n, h


def _free_descend(pr: Problem, Qinv: Array, z: Array, F: Array, y: Array, h: float
                  ) -> tuple[Array, Array]:
    """Every row of thetas ``z`` walked down ``F`` at once (:func:`_walk`): steps along minus
    its gradient (exact, :func:`targets._least_p`), within the theta range."""
    lo, hi = pr.theta_range

    def trial(z: Array, step: Array, at_z: tuple[Array, ...]):
        p, w = at_z  # the least-objective parameters and S^-1 y at z, from its own trial
        m_dr = np.einsum("nkj,nij->nki", pr.pattern.derivative(z), pr.transform.linear_part(p))
        with np.errstate(all="ignore"):
            grad = -2 * np.einsum("nkj,nkj->nk", w, m_dr)
            d = np.nan_to_num(-grad / np.linalg.norm(grad, axis=1, keepdims=True))
        moved = np.clip(z + step[:, None] * d, lo, hi)
        p, Fm, w = targets._least_p(pr, Qinv, moved, y)
        return moved, Fm, np.ones(len(z), dtype=bool), (p, w)

    p, _, w = targets._least_p(pr, Qinv, z, y)
    return _walk(z, F, h, pr.theta_range, trial, (p, w))


def _walk(z: Array, F: Array, h: float, theta_range: tuple[float, float], trial,
          state: tuple[Array, ...] = ()) -> tuple[Array, Array]:
    """Rows ``z`` with objectives ``F`` walked down at once: ``trial(z, step, at_z)`` gives
    each row's moved thetas, their objective, whether the move is allowed and what the next
    trial from there needs (``at_z``: those arrays of the rows' current thetas, starting from
    ``state``); a row keeps a move that lowers its objective and then tries a step half again
    as long, else half as long, until every step is below 1e-9 of the range or
    :data:`DESCENT_STEPS` moves."""
    lo, hi = theta_range
    z, F = z.copy(), F.copy()
    state = tuple(a.copy() for a in state)
    step = np.full(len(z), h)
    for _ in range(DESCENT_STEPS):
        # a row whose step fell below 1e-9 of the range has settled: only the others move
        rows = np.flatnonzero(step >= 1e-9 * (hi - lo))
        if not len(rows):
            break
        moved, Fm, allowed, at_moved = trial(z[rows], step[rows], tuple(a[rows] for a in state))
        better = allowed & (Fm < F[rows])
        z[rows[better]] = moved[better]
        F[rows[better]] = Fm[better]
        for kept, new in zip(state, at_moved):
            kept[rows[better]] = new[better]
        step[rows] = np.where(better, 1.5 * step[rows], 0.5 * step[rows])
    return z, F


def _free_F(pr: Problem, Qinv: Array, theta: Array, y: Array) -> Array:
    """``F(theta) = y^T S^-1 y`` for thetas (N, k); NaN where the way points are dependent
    (``det(S / (tr S / 2k)) <= 1e-12``)."""
    N, k = theta.shape
    r = pr.pattern(theta)  # (N, k, 2)
    block = _row_block(pr, Qinv)
    if block is not None:  # S = G (x) I: one k x k system for both coordinates of the targets
        Rt = np.stack([r[..., 0].T, r[..., 1].T, np.ones((k, N))])  # (3, k, N): (u, v, 1)
        Ct = np.einsum("ab,bkn->akn", block, Rt)
        G = np.empty((k, k, N))
        for i in range(k):
            for j in range(i + 1):
                G[i, j] = np.einsum("an,an->n", Ct[:, i], Rt[:, j])
        w, pivots = solve_spd_many(G, np.repeat(y[:, :, None], N, axis=2))
        F = np.einsum("ic,icn->n", y, w)
        diag = sum(G[i, i] for i in range(k))
        with np.errstate(all="ignore"):
            ok = np.all(pivots > 0, axis=0) & (np.prod(pivots / (diag / k), axis=0) ** 2 > 1e-12)
        return np.where(ok, F, np.nan)
    n2 = 2 * k
    B = pr.transform.basis(r).reshape(N, n2, pr.transform.size)
    Bt = np.ascontiguousarray(np.moveaxis(B, 0, -1))  # (2k, size, N): the rows' index last
    Ct = Qinv.T @ Bt  # (B Q^-1)^T row by row
    S = np.empty((n2, n2, N))  # B Q^-1 B^T, its lower triangle
    for i in range(n2):
        for j in range(i + 1):
            S[i, j] = np.einsum("dn,dn->n", Ct[i], Bt[j])
    w, pivots = solve_spd_many(S, np.repeat(y.reshape(n2, 1), N, axis=1))
    with np.errstate(all="ignore"):
        scale = sum(S[i, i] for i in range(n2)) / n2
        ok = np.all(pivots > 0, axis=0) & (np.prod(pivots / scale, axis=0) > 1e-12)
    return np.where(ok, y.ravel() @ w, np.nan)


def _row_block(pr: Problem, Qinv: Array) -> Array | None:
    """The 3 x 3 block of ``Q^-1`` on each row ``(m_i1, m_i2, t_i)`` of an affine K when the
    two rows are alike and apart (as for ``||K||^2``), else None: each row of K then meets
    its coordinate of the targets on its own, with the same matrix ``G = R Q1 R^T``
    (``R``: the rows ``(u_i, v_i, 1)`` of the pattern's points)."""
    if pr.transform.size != 6 or pr.transform.row_slices is None:
        return None
    first, second = pr.transform.row_slices
    block = Qinv[first, first]
    if np.array_equal(Qinv[second, second], block) and not np.any(Qinv[first, second]):
        return block
    return None


# the constrained case --------------------------------------------------------------------

def _complex(v: Array) -> Array:
    return v[..., 0] + 1j * v[..., 1]


def _coefficients(pr: Problem, y: Array, base: list[int]) -> list[list[Array]]:
    """``Lambda[j][i]`` (2x2): ``q_j = sum_i Lambda[j][i] r(theta_base_i)`` for each other
    way point j: the same combination of the base pattern points as ``y_j`` is of the base
    targets (affine: barycentric coordinates, similarity: a complex ratio)."""
    others = [j for j in range(len(y)) if j not in base]
    out = []
    if pr.transform.size == 6:
        A = np.vstack([y[base].T, np.ones(3)])  # (3, 3)
        for j in others:
            lam = np.linalg.solve(A, np.r_[y[j], 1.0])
            out.append([lam_i * np.eye(2) for lam_i in lam])
    else:
        y0, y1 = _complex(y[base[0]]), _complex(y[base[1]])
        for j in others:
            mu = (_complex(y[j]) - y0) / (y1 - y0)
            out.append([_as_matrix(1 - mu), _as_matrix(mu)])
    return out


def _as_matrix(z: complex) -> Array:
    return np.array([[z.real, -z.imag], [z.imag, z.real]])


def _scale(c: Array) -> float:
    """The spectral norm of a coefficient ``Lambda`` (:func:`_coefficients`): each is a
    scaled rotation (``lambda I``, or a complex number as a matrix), whose norm is the length
    of its first column."""
    return math.hypot(c[0, 0], c[1, 0])


def _choose_base(pr: Problem, y: Array) -> list[int]:
    """The ``m`` way points whose targets are the best-spread base (smallest combination
    coefficients of the others: the tightest membership bounds)."""
    from itertools import combinations

    m, k = pr.transform.size // 2, len(y)
    best, pick = np.inf, list(range(m))
    for subset in combinations(range(k), m):
        spread = (np.linalg.matrix_rank(np.vstack([y[list(subset)].T, np.ones(m)])) == m
                  if m == 3 else np.linalg.norm(y[subset[0]] - y[subset[1]]) > 0)
        if not spread:
            continue
        coef = _coefficients(pr, y, list(subset))
        size = sum(sum(_scale(c) for c in row) for row in coef)
        if size < best:
            best, pick = size, list(subset)
    return pick


class _Distance:
    """A lower bound on the distance from flat points to the pattern: the exact distance
    transform of a raster of the pattern's dense samples, less a cell's diagonal and half
    the samples' spacing."""

    def __init__(self, samples: Array, step: float, cells: int) -> None:
        from scipy.ndimage import distance_transform_edt

        self.lo = samples.min(axis=0)
        self.side = float(np.ptp(samples, axis=0).max()) / cells or 1.0
        self.shape = np.floor((samples.max(axis=0) - self.lo) / self.side).astype(int) + 1
        marked = np.ones(tuple(self.shape), dtype=bool)
        c = np.floor((samples - self.lo) / self.side).astype(int)
        marked[c[:, 0], c[:, 1]] = False
        self.slack = np.sqrt(2) * self.side + 0.5 * step
        dist, near = distance_transform_edt(marked, return_indices=True)
        self.dist = dist * self.side
        # the sample in each marked cell, and for every cell the nearest marked cell's
        owner = np.zeros(tuple(self.shape), dtype=np.int64)
        owner[c[:, 0], c[:, 1]] = np.arange(len(samples))
        self.nearest = owner[near[0], near[1]]

    def lower(self, q: Array) -> Array:
        """Lower bounds (...,) on the distances of points ``q`` (..., 2) to the pattern."""
        c = np.floor((q - self.lo) / self.side).astype(np.int64)
        outside = np.maximum(np.maximum(-c, c - (self.shape - 1)), 0)  # cells beyond the raster
        cc = np.clip(c, 0, self.shape - 1)
        d = self.dist[cc[..., 0], cc[..., 1]] + self.side * np.linalg.norm(outside, axis=-1)
        return d - self.slack

    def nearest_sample(self, q: Array) -> Array:
        """The index of a pattern sample near each point ``q`` (..., 2) (in the nearest
        marked cell: a start for Gauss-Newton)."""
        c = np.clip(np.floor((q - self.lo) / self.side).astype(np.int64), 0, self.shape - 1)
        return self.nearest[c[..., 0], c[..., 1]]


def _constrained_minima(pr: Problem, y: Array):
    """Base cells that hold a consistent tuple, projected onto the set; those with no better
    kept neighbour (``m < k``), with their ``F`` (walked down where the set has a dimension
    to walk)."""
    k, m = len(y), pr.transform.size // 2
    base = _choose_base(pr, y)
    others = [j for j in range(k) if j not in base]
    coef = _coefficients(pr, y, base)
    n = BASE_GRID[m]
    axis, h = _axis(pr, n)
    lo, hi = pr.theta_range
    ts = np.linspace(lo, hi, CURVE_SAMPLES)
    curve = pr.pattern(ts)
    step = float(np.max(np.linalg.norm(np.diff(curve, axis=0), axis=-1)))
    distance = _Distance(curve, step, RASTER)
    # within a cell each base theta is at most h/2 from its centre, so q_j moves at most
    # sum_i |Lambda_ji| (h/2) max |r'| over the cell i (the fastest of fine samples in it,
    # plus their spacing's worth of the next: a bound for the pattern's smooth pieces)
    fine = lo + (hi - lo) * (np.arange(n * 32 + 1) / (n * 32))
    speed = np.linalg.norm(pr.pattern.derivative(fine), axis=-1)
    cell_speed = np.maximum(speed[:-1], speed[1:]).reshape(n, 32).max(axis=1) * 1.05
    reach = 0.5 * h * cell_speed  # (n,)
    norms = [np.array([_scale(c) for c in row]) for row in coef]
    r_axis, d_axis = pr.pattern.value_and_derivative(axis)  # (n, 2) each
    d_curve = pr.pattern.derivative(ts)
    extent = float(np.ptp(curve, axis=0).max())
    met_within = PROJECTED_NEAR * max(extent, 1e-300) * 1e3

    def cells(start: int, stop: int) -> tuple[Array, Array, Array]:
        """The chunk's cells that pass the test, projected onto the set: their flat
        indices, thetas (base first) and ``F``, for those whose projection met the set."""
        idx = np.arange(start, stop)
        ijk = np.stack(np.unravel_index(idx, (n,) * m), axis=-1)
        r = r_axis[ijk]  # (N, m, 2)
        ok = np.ones(len(idx), dtype=bool)
        qs = []
        for row, nrm in zip(coef, norms):
            q = sum(r[:, i] @ row[i].T for i in range(m))
            ok &= distance.lower(q) <= reach[ijk] @ nrm
            qs.append(q)
        idx, ijk = idx[ok], ijk[ok]
        if not len(idx):
            return idx, np.empty((0, k)), np.empty(0)
        q = np.stack([q[ok] for q in qs], axis=1)  # (N, k - m, 2)
        # the other thetas: the nearest pattern sample to each q (then Gauss-Newton), where
        # the pattern's points and derivatives are known, as they are at the cells' centres
        sample = distance.nearest_sample(q.reshape(-1, 2)).reshape(len(idx), k - m)
        known = (np.concatenate([r_axis[ijk], curve[sample]], axis=1),
                 np.concatenate([d_axis[ijk], d_curve[sample]], axis=1))
        z, miss, points = _project(pr, np.concatenate([axis[ijk], ts[sample]], axis=1), coef,
                                   start=known)
        good = miss <= met_within
        return idx[good], z[good], _base_F(pr, points[good][:, :m], y[base])

    parts = list(over_chunks(n**m, cells, chunk=CELLS))
    idx = np.concatenate([p[0] for p in parts])
    if not len(idx):
        return [], None, n, h, base
    z = np.concatenate([p[1] for p in parts])
    F = np.concatenate([p[2] for p in parts])
    picks = _kept_minima(idx, z, F, n, m, h)
    picks = np.array(picks)[np.argsort(F[picks])][:DESCENDED]
    z, F = z[picks], F[picks]
    if 2 * m > k:  # a set of dimension size - k = 2m - k to walk down; of dimension 0, points
        z, F = _descend(pr, z, F, y, base, coef, h)
    picks = _best_distinct(z, F, pr.theta_range)
    full = np.empty_like(z)
    full[:, base], full[:, others] = z[:, :m], z[:, m:]
    return [full[i] for i in picks], F[picks], n, h, base


def _blocks(dr: Array, coef: list[list[Array]]) -> tuple[list[list[Array]], list[Array]]:
    """The Jacobian of the misses ``r(theta_j) - q_j`` in blocks, from the pattern's
    derivative ``dr`` (N, k, 2): ``a[j][i] = Lambda_ji r'(theta_i)`` (N, 2), so that the
    column of base theta i in way point j's rows is ``-a[j][i]``, and ``e[j] = r'(theta_j)``,
    the column of way point j's own theta (every other column of its rows is 0)."""
    m = len(coef[0])
    a = [[dr[:, i] @ row[i].T for i in range(m)] for row in coef]
    return a, [dr[:, m + j] for j in range(len(coef))]


def _apply(a: list[list[Array]], e: list[Array], v: Array) -> Array:
    """``J v`` (N, nj, 2) for directions ``v`` (N, k) (``J`` in blocks, :func:`_blocks`)."""
    m = len(a[0])
    return np.stack([e[j] * v[:, m + j, None] - sum(a[j][i] * v[:, i, None] for i in range(m))
                     for j in range(len(e))], axis=1)


def _least_norm(a: list[list[Array]], e: list[Array], g: Array) -> Array:
    """The least-norm ``s`` (N, k) with ``J s = g`` (``g``: (N, nj, 2)), through the
    normal equations ``J J^T w = g`` (regularised by ``1e-14`` of their trace, so that a
    singular row gives a finite step; 0 where even that fails); ``s = J^T w``."""
    m, nj = len(a[0]), len(e)
    N, n2 = len(g), 2 * len(e)
    At = np.zeros((m + nj, n2, N))  # J^T, the rows' index last
    for j in range(nj):
        for i in range(m):
            At[i, 2 * j:2 * j + 2] = -a[j][i].T
        At[m + j, 2 * j:2 * j + 2] = e[j].T
    S = np.einsum("ipn,iqn->pqn", At[:m], At[:m])  # J J^T: the base columns' part ...
    for j in range(nj):  # ... and each way point's own column, in its two rows
        c = At[m + j, 2 * j:2 * j + 2]
        S[2 * j, 2 * j] += c[0] * c[0]
        S[2 * j + 1, 2 * j] += c[1] * c[0]
        S[2 * j + 1, 2 * j + 1] += c[1] * c[1]
    reg = 1e-14 * sum(S[p, p] for p in range(n2))
    for p in range(n2):
        S[p, p] += reg
    w, _ = solve_spd_many(S, g.reshape(N, n2).T)
    steps = np.einsum("cpn,pn->nc", At, w)
    return np.where(np.isfinite(steps), steps, 0.0)


def _project(pr: Problem, z: Array, coef: list[list[Array]], steps: int = PROJECTION_STEPS,
             start: tuple[Array, Array] | None = None) -> tuple[Array, Array, Array]:
    """Gauss-Newton (minimum-norm steps) of every row of ``z = [base thetas, other thetas]``
    onto ``r(theta_j) = q_j(theta_base)``; the thetas, the remaining miss (max norm) and the
    pattern's points at the thetas returned. ``start``: the pattern's points and derivatives
    at ``z`` when known. A row stops once its miss is at ``SETTLED_MISS`` of the surface's
    size (its next steps would move it by rounding only)."""
    lo, hi = pr.theta_range
    z = z.copy()
    miss = np.full(len(z), np.inf)
    points = np.empty(z.shape + (2,))
    rows = np.arange(len(z))
    settled = (SETTLED_MISS * pr.scale) ** 2
    for done in range(steps + 1):
        zr = z[rows]
        if done == 0 and start is not None:
            r, dr = start
        elif done == steps:
            r, dr = pr.pattern(zr), None
        else:  # the derivative with the points: one evaluation of the pattern's trigonometry
            r, dr = pr.pattern.value_and_derivative(zr)
        points[rows] = r
        g = _misses(r, coef)  # (N, nj, 2)
        squared = np.max(g[..., 0] ** 2 + g[..., 1] ** 2, axis=-1)
        miss[rows] = np.sqrt(squared)
        going = squared > settled
        if dr is None or not np.any(going):
            break
        rows, zr, g = rows[going], zr[going], g[going]
        a, e = _blocks(dr[going], coef)
        z[rows] = np.clip(zr - _least_norm(a, e, g), lo, hi)
    return z, miss, points


def _misses(r: Array, coef: list[list[Array]]) -> Array:
    """(N, nj, 2) misses ``r(theta_j) - q_j(theta_base)`` of pattern points ``r`` (N, k, 2)."""
    m = len(coef[0])
    return np.stack([r[:, m + j] - sum(r[:, i] @ coef[j][i].T for i in range(m))
                     for j in range(len(coef))], axis=1)


def _base_F(pr: Problem, r: Array, yb: Array) -> Array:
    """``p^T Q p`` of K taking the base pattern points ``r`` (N, m, 2) to the base targets
    ``yb``; inf where they do not fix K. It depends on the base thetas only."""
    p, ok = _base_p(pr, r, yb)
    F = np.einsum("ni,ij,nj->n", p, pr.Q, p)
    return np.where(ok & np.isfinite(F), F, np.inf)


def _base_p(pr: Problem, r: Array, yb: Array) -> tuple[Array, Array]:
    """Parameters (N, size) of the K taking the base pattern points ``r`` (N, m, 2) to the
    base targets ``yb`` (m, 2), in closed form, and where they fix it."""
    d0 = r[:, 1:] - r[:, :1]  # (N, m - 1, 2)
    y0 = yb[1:] - yb[:1]
    tr = pr.transform
    if tr.size == 6:  # M [d1 d2] = [e1 e2]
        det = d0[:, 0, 0] * d0[:, 1, 1] - d0[:, 1, 0] * d0[:, 0, 1]
        ok = np.abs(det) > 1e-12 * np.max(np.abs(d0), axis=(1, 2)) ** 2
        det = np.where(ok, det, 1.0)
        inv = np.stack([np.stack([d0[:, 1, 1], -d0[:, 1, 0]], -1),
                        np.stack([-d0[:, 0, 1], d0[:, 0, 0]], -1)], -2) / det[:, None, None]
        M = y0.T @ inv  # (N, 2, 2): columns of D are d1, d2; inv is D^-1
    else:  # a = e1 / d1 in complex numbers
        dd = _complex(d0[:, 0])
        ok = np.abs(dd) > 1e-12 * np.max(np.abs(d0), axis=(1, 2))
        a = _complex(y0[0]) / np.where(ok, dd, 1.0)
        M = np.stack([np.stack([a.real, -a.imag], -1), np.stack([a.imag, a.real], -1)], -2)
    T = yb[0] - np.einsum("nij,nj->ni", M, r[:, 0])
    return tr.params_many(M, T), ok


def _descend(pr: Problem, z: Array, F: Array, y: Array, base: list[int],
             coef: list[list[Array]], h: float) -> tuple[Array, Array]:
    """Every row of ``z`` walked down ``F`` along the consistent set at once (:func:`_walk`):
    steps along the projected gradient (central differences), put back on the set by
    Gauss-Newton."""
    k = z.shape[1]
    lo, hi = pr.theta_range
    eps = 1e-6 * (hi - lo)
    m = len(base)
    # F depends on the base thetas only: its central differences along each of them
    shifts = np.concatenate([np.eye(m, k), -np.eye(m, k)]) * eps  # (2m, k)

    def value_and_gradient(z: Array, r: Array) -> tuple[Array, Array]:
        """F at thetas ``z`` (the pattern's points there: ``r``) and its central differences,
        in one evaluation."""
        shifted = np.clip(z[None] + shifts[:, None], lo, hi).reshape(-1, k)
        Fs = _base_F(pr, np.concatenate([r[:, :m], pr.pattern(shifted[:, :m])]), y[base])
        Fd = Fs[len(z):].reshape(2 * m, len(z))
        grad = np.zeros_like(z)
        with np.errstate(invalid="ignore"):  # inf - inf: a move the walk refuses, not kept
            grad[:, :m] = ((Fd[:m] - Fd[m:]) / (2 * eps)).T
        return Fs[:len(z)], grad

    def trial(z: Array, step: Array, at_z: tuple[Array, ...]):
        (grad,) = at_z  # F's gradient at z, from the trial that moved the row there
        with np.errstate(all="ignore"):  # the gradient less its part across the set
            a, e = _blocks(pr.pattern.derivative(z), coef)
            d = grad - _least_norm(a, e, _apply(a, e, grad))
            d = np.nan_to_num(-d / np.linalg.norm(d, axis=1, keepdims=True))
        moved, miss, points = _project(pr, np.clip(z + step[:, None] * d, lo, hi), coef, 3)
        Fm, grad = value_and_gradient(moved, points)
        return moved, Fm, miss <= PROJECTED_NEAR * 1e3 * pr.scale, (grad,)

    return _walk(z, F, h, pr.theta_range, trial, (value_and_gradient(z, pr.pattern(z))[1],))


def _best_distinct(z: Array, F: Array, theta_range: tuple[float, float]) -> list[int]:
    """Rows of distinct minima (thetas apart by ``SAME_MINIMUM`` of the range), best first,
    those within ``REFINED_SHARE`` of the best objective (at most ``REFINED_MOST``)."""
    tol = 1e3 * SAME_MINIMUM * (theta_range[1] - theta_range[0])
    order = np.argsort(F)
    kept: list[int] = []
    for i in order:
        if not np.isfinite(F[i]) or F[i] > (1 + REFINED_SHARE) * F[order[0]]:
            break
        if all(np.max(np.abs(z[i] - z[j])) > tol for j in kept):
            kept.append(int(i))
        if len(kept) == REFINED_MOST:
            break
    return kept


def _kept_minima(idx: Array, z: Array, F: Array, n: int, m: int, h: float) -> list[int]:
    """Rows of the kept cells with no better kept neighbour on the same branch (its projected
    thetas within a few cells)."""
    shape = (n,) * m
    cells = np.unravel_index(idx, shape)
    Fd = np.full(shape, np.inf)  # the grid of n^m cells: F and the thetas where kept
    Fd[cells] = F
    Zd = np.full((z.shape[1],) + shape, np.nan)  # one contiguous grid per theta
    for t in range(z.shape[1]):
        Zd[t][cells] = z[:, t]
    best = np.isfinite(Fd)
    # each pair of neighbours once: the offsets after the centre in this order are the
    # negatives of those before it
    offsets = list(np.ndindex(*(3,) * m))
    for offset in offsets[len(offsets) // 2 + 1:]:
        here = tuple(slice(max(0, 1 - o), n - max(0, o - 1)) for o in offset)
        there = tuple(slice(max(0, o - 1), n - max(0, 1 - o)) for o in offset)
        gap = np.abs(Zd[0][there] - Zd[0][here])
        for t in range(1, len(Zd)):
            np.maximum(gap, np.abs(Zd[t][there] - Zd[t][here]), out=gap)
        with np.errstate(invalid="ignore"):  # NaN: no kept cell there, not the same branch
            same = gap <= 3 * h
        Fa, Fb = Fd[here], Fd[there]
        best[here] &= ~(same & (Fb < Fa))
        best[there] &= ~(same & (Fa < Fb))
    return list(np.flatnonzero(best[cells]))
