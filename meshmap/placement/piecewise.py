"""Extremes along a path on a piecewise-linear chart, exactly: inside faces and at edges.

On a piecewise-linear chart (``Surface.smooth`` False: a mesh's flat map) each world
coordinate is affine in ``(u, v)`` on each triangle. Along the placed path ``uv(theta)``
(smooth between the pattern's corners) a coordinate is therefore, on the *stretch* of the path
inside one face, ``x(theta) = x_f + g_f . (uv(theta) - uv_f)`` with the face's constant
gradient ``g_f``. Its extremes are where the derivative ``g_f . uv'(theta)`` changes sign:
inside a stretch (a root of a continuous function, found by Illinois with ``g_f`` held fixed)
or at the boundary of two stretches, where the path crosses an edge and the derivative jumps
(a *kink*: a local maximum when it jumps from + to -).

Only the surface contract is used (points and Jacobians). Two consecutive samples are on one
plane when their Jacobians agree and one's affine map predicts the other's point; on two faces
that share an edge when their Jacobians differ by a rank-one matrix ``d n^T`` and the two
affine maps meet on the flat line ``n . uv = c``, the edge's line. Any other pair is split at
its midpoint until one of the two holds (a pair that shrinks to rounding without either is a
passage through a vertex: a kink there). The crossing of an edge's line is found by
root-finding on ``n . uv(theta) - c``, which is smooth, so neither the crossing nor the
extremes depend on which face the surface reports for a point on an edge.

What samples cannot see: a path that leaves a plane and comes back to it (to a face with the
same affine map) between two consecutive samples, across a feature narrower than their
spacing. The solver's samples (``place(solver_samples=...)``) set that spacing.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from meshmap.placement.extremes import Extremes, illinois
from meshmap.tolerances import FACET_MEET, FACET_RANK_ONE, FACET_SAME

Array = NDArray[np.float64]

#: ``theta -> (uv (n, 2), d uv / d theta (n, 2))``: the placed pattern in flat coordinates.
Flat = Callable[[Array], tuple[Array, Array]]
#: ``uv -> (values (n, c), flat gradients (n, c, 2))`` of the columns, the first three the
#: world coordinates (the surface's points and Jacobians).
At = Callable[[Array], tuple[Array, Array]]

#: Candidates: inside a stretch, at a kink, at the start or the end of a segment.
INSIDE, KINK, START, END = 0, 1, 2, 3
#: Splits of a pair of samples at most (enough to reach rounding from any spacing).
MAX_SPLITS = 64
#: Samples the splitting may make: this many per sample given, and at least ``MIN_BUDGET``
#: (a path that crosses more edges, one far outside a mesh's region, is cut at the middles of
#: the pairs left, and its extremes there are approximate: see ``Stretches.unresolved``).
SPLIT_BUDGET = 64
MIN_BUDGET = 4096


@dataclass
class Stretches:
    """The path cut where it crosses an edge; on each stretch every column is affine in uv.

    Attributes
    ----------
    lo, hi : (m,) float
        The stretch's thetas, increasing within a segment.
    segment : (m,) int
        Which independent piece of theta (a window) the stretch belongs to.
    uv, value, grad : (m, 2), (m, c), (m, c, 2) float
        A flat point of the stretch's face, the columns there, and their flat gradients.
    normal : (m, 2) float
        Unit flat normal of the edge crossed at ``hi``; NaN where ``hi`` is no edge crossing.
    """

    lo: Array
    hi: Array
    segment: NDArray[np.int64]
    uv: Array
    value: Array
    grad: Array
    normal: Array
    #: Pairs of samples left across more than one edge when the splitting's budget ran out
    #: (each cut at its middle, as a kink there).
    unresolved: int = 0

    def values(self, j: NDArray[np.int64], theta: Array, column: int, flat: Flat) -> Array:
        """Column ``column`` at ``theta`` on stretches ``j`` (their faces' affine maps)."""
        uv, _ = flat(theta)
        return self.value[j, column] + np.einsum("ij,ij->i", self.grad[j, column],
                                                 uv - self.uv[j])


def stretches(flat: Flat, at: At, theta: Array, segment: NDArray[np.int64] | None,
              scale: float) -> Stretches:
    """Cut the path between samples ``theta`` (increasing within each ``segment``) into
    stretches on single faces (see the module docstring).

    Parameters
    ----------
    flat, at : callable
        The path in flat coordinates, and the columns at flat points.
    theta : (n,) float
        Samples; consecutive ones of one segment bound the path between them.
    segment : (n,) int, optional
        Segment of each sample (one segment when None).
    scale : float
        The surface's size (for the tolerances).
    """
    theta = np.asarray(theta, dtype=np.float64)
    seg = np.zeros(len(theta), np.int64) if segment is None else np.asarray(segment, np.int64)
    uv, _ = flat(theta)
    vals, grads = at(uv)
    budget = max(SPLIT_BUDGET * len(theta), MIN_BUDGET)
    for _ in range(MAX_SPLITS):
        kind, normal, offset = _pairs(theta, seg, uv, vals, grads, scale)
        split = np.nonzero(kind == _UNRESOLVED)[0]
        if split.size == 0 or len(theta) + split.size > budget:
            break
        mid = 0.5 * (theta[split] + theta[split + 1])
        m_uv, _ = flat(mid)
        m_vals, m_grads = at(m_uv)
        at_idx = split + 1
        theta = np.insert(theta, at_idx, mid)
        seg = np.insert(seg, at_idx, seg[split])
        uv = np.insert(uv, at_idx, m_uv, axis=0)
        vals = np.insert(vals, at_idx, m_vals, axis=0)
        grads = np.insert(grads, at_idx, m_grads, axis=0)
    else:  # (splits used up: classify the last ones made)
        kind, normal, offset = _pairs(theta, seg, uv, vals, grads, scale)
    out = _cut(flat, theta, seg, uv, vals, grads, kind, normal, offset)
    out.unresolved = int(np.sum(kind == _UNRESOLVED))
    return out


_NONE, _SAME, _EDGE, _UNRESOLVED, _VERTEX = -1, 0, 1, 2, 3


def _pairs(theta: Array, seg: Array, uv: Array, vals: Array, grads: Array, scale: float
           ) -> tuple[NDArray[np.int64], Array, Array]:
    """Each consecutive pair of samples: on one plane, across one edge (its flat line
    ``normal . (w - uv_i) = offset``), through a vertex (too close to split) or unresolved;
    ``_NONE`` between segments."""
    n = len(theta) - 1
    kind = np.full(n, _NONE, np.int64)
    normal = np.full((n, 2), np.nan)
    offset = np.zeros(n)
    if n <= 0:
        return kind, normal, offset
    valid = seg[:-1] == seg[1:]
    J0, J1 = grads[:-1, :3], grads[1:, :3]
    p0, p1 = vals[:-1, :3], vals[1:, :3]
    # the second sample's affine map, evaluated at the first: the planes' gap there
    gap = p0 - p1 - np.einsum("nij,nj->ni", J1, uv[:-1] - uv[1:])
    D = J0 - J1
    big = np.maximum(np.max(np.abs(J0), axis=(1, 2)), np.max(np.abs(J1), axis=(1, 2)))
    # rounding grows with the coordinates (a path far outside a mesh's region: extrapolated)
    meet = FACET_MEET * (scale + np.maximum(np.max(np.abs(p0), axis=1),
                                            np.max(np.abs(p1), axis=1))
                         + big * np.max(np.abs(uv), axis=1)[:-1])
    same = (np.max(np.abs(D), axis=(1, 2)) <= FACET_SAME * big) & (
        np.max(np.abs(gap), axis=1) <= meet)
    # rank one: D = d n^T, n along its largest row
    rows = np.linalg.norm(D, axis=2)  # (n, 3)
    r = np.argmax(rows, axis=1)
    top = rows[np.arange(n), r]
    with np.errstate(invalid="ignore", divide="ignore"):
        nrm = D[np.arange(n), r] / top[:, None]
        d = np.einsum("nij,nj->ni", D, nrm)
        rest = np.max(np.abs(D - d[:, :, None] * nrm[:, None, :]), axis=(1, 2))
        dd = np.einsum("ni,ni->n", d, d)
        # on the edge's line the planes agree: gap + d (n . (w - uv_0)) = 0
        t0 = -np.einsum("ni,ni->n", d, gap) / dd
        meets = np.max(np.abs(gap + d * t0[:, None]), axis=1) <= meet
        f0 = -t0
        f1 = np.einsum("ni,ni->n", nrm, uv[1:] - uv[:-1]) - t0
    edge = (~same & (rest <= FACET_RANK_ONE * top) & meets & (f0 * f1 <= 0)
            & np.isfinite(f0) & np.isfinite(f1))
    tiny = (theta[1:] - theta[:-1]) <= 4 * np.finfo(float).eps * np.maximum(
        np.abs(theta[1:]), 1.0)
    kind[valid & same] = _SAME
    kind[valid & edge] = _EDGE
    kind[valid & ~same & ~edge] = np.where(tiny[valid & ~same & ~edge], _VERTEX, _UNRESOLVED)
    normal[kind == _EDGE] = nrm[kind == _EDGE]
    offset[kind == _EDGE] = t0[kind == _EDGE]
    return kind, normal, offset


def _cut(flat: Flat, theta: Array, seg: Array, uv: Array, vals: Array, grads: Array,
         kind: Array, normal: Array, offset: Array) -> Stretches:
    """The stretches: a pair on one plane is one; a pair across an edge two, cut where the
    path crosses the edge's line; a pair through a vertex two, cut at its middle."""
    pairs = np.nonzero(kind != _NONE)[0]
    k = kind[pairs]
    a, b = theta[pairs], theta[pairs + 1]
    cut = np.where((k == _VERTEX) | (k == _UNRESOLVED), 0.5 * (a + b), b)
    edge = k == _EDGE
    if np.any(edge):
        cut[edge] = _crossings(flat, a[edge], b[edge], uv[pairs[edge]], normal[pairs[edge]],
                               offset[pairs[edge]])
    two = k != _SAME
    # first parts (the first sample's face), then second parts (the second sample's)
    lo = np.concatenate([a, cut[two]])
    hi = np.concatenate([cut, b[two]])
    ref = np.concatenate([pairs, pairs[two] + 1])
    nrm = np.concatenate([np.where(edge[:, None], normal[pairs], np.nan),
                          np.full((int(two.sum()), 2), np.nan)])
    order = np.argsort(np.concatenate([2 * pairs, 2 * pairs[two] + 1]), kind="stable")
    lo, hi, ref, nrm = lo[order], hi[order], ref[order], nrm[order]
    s = seg[ref]
    empty = hi <= lo
    # an edge crossed at a sample: its normal goes to the stretch that ends there
    moved = np.nonzero(empty & np.isfinite(nrm[:, 0]))[0]
    moved = moved[(moved > 0)]
    moved = moved[s[moved - 1] == s[moved]]
    nrm[moved - 1] = nrm[moved]
    keep = ~empty
    return Stretches(lo=lo[keep], hi=hi[keep], segment=s[keep], uv=uv[ref[keep]],
                     value=vals[ref[keep]], grad=grads[ref[keep]], normal=nrm[keep])


def _crossings(flat: Flat, a: Array, b: Array, uv0: Array, normal: Array, offset: Array
               ) -> Array:
    """Where the path crosses the lines ``normal . (w - uv0) = offset`` in ``[a, b]``."""

    def f(x: Array, rows: NDArray[np.int64]) -> Array:
        w, _ = flat(x)
        return np.einsum("ij,ij->i", normal[rows], w - uv0[rows]) - offset[rows]

    rows = np.arange(len(a))
    fa, fb = f(a, rows), f(b, rows)
    out = np.where(fa == 0, a, b)
    go = (fa != 0) & (fb != 0)
    if np.any(go):
        sign = np.sign(fa[go])
        idx = rows[go]

        def g(x: Array, r: NDArray[np.int64]) -> Array:
            return sign[r] * f(x, idx[r])

        out[go] = illinois(g, a[go], b[go], sign * fa[go], sign * fb[go])
    return out


@dataclass
class Candidates:
    """Local maxima of ``side * column`` along the path, one row each.

    ``stretch`` is the stretch holding each (the one ending at a kink), ``where`` one of
    :data:`INSIDE`, :data:`KINK`, :data:`START`, :data:`END`, and ``gradient`` the flat
    gradient of the extreme's value as the path moves (see :func:`moving_gradient`).
    """

    theta: Array
    value: Array
    stretch: NDArray[np.int64]
    where: NDArray[np.int64]
    gradient: Array


def candidates(st: Stretches, flat: Flat, goals: list[tuple[int, float]],
               keep: list[NDArray[np.bool_]] | None = None) -> list[Candidates]:
    """Every local maximum of ``side * column`` on the stretches (and their segments' ends),
    for each goal ``(column, side)``; ``keep``: each goal's stretches (whole segments)."""
    m = len(st.lo)
    _, d_lo = flat(np.nextafter(st.lo, st.hi))
    _, d_hi = flat(np.nextafter(st.hi, st.lo))
    first = np.r_[True, st.segment[1:] != st.segment[:-1]] if m else np.zeros(0, bool)
    last = np.r_[st.segment[1:] != st.segment[:-1], True] if m else np.zeros(0, bool)
    joined = ~last[:-1] if m else np.zeros(0, bool)
    found = []
    for k, (column, side) in enumerate(goals):
        mask = np.ones(m, bool) if keep is None else keep[k]
        g = side * st.grad[:, column]  # (m, 2)
        s0 = np.einsum("ij,ij->i", g, d_lo)
        s1 = np.einsum("ij,ij->i", g, d_hi)
        found.append((
            np.nonzero(mask & (s0 > 0) & (s1 <= 0))[0],  # inside: the derivative's sign change
            np.nonzero(mask[:-1] & joined & (s1[:-1] > 0) & (s0[1:] <= 0))[0],  # at a kink
            np.nonzero(mask & first & (s0 <= 0))[0],
            np.nonzero(mask & last & (s1 >= 0))[0], g, s0, s1))
    # every goal's brackets inside stretches in one Illinois, each face's gradient fixed
    inside = [f[0] for f in found]
    grad = np.concatenate([f[4][i] for f, i in zip(found, inside)]) if found else np.zeros((0, 2))

    def slope(x: Array, rows: NDArray[np.int64]) -> Array:
        _, d = flat(x)
        return np.einsum("ij,ij->i", grad[rows], d)

    cat = (lambda parts: np.concatenate(parts) if parts else np.zeros(0))
    roots = illinois(slope, cat([st.lo[i] for i in inside]), cat([st.hi[i] for i in inside]),
                     cat([f[5][i] for f, i in zip(found, inside)]),
                     cat([f[6][i] for f, i in zip(found, inside)]))
    cuts = np.cumsum([0] + [len(i) for i in inside])
    out = []
    for k, ((column, side), (ins, kink, start, end, *_)) in enumerate(zip(goals, found)):
        stretch = np.concatenate([ins, kink, start, end]).astype(np.int64)
        theta = np.concatenate([roots[cuts[k]: cuts[k + 1]], st.hi[kink], st.lo[start],
                                st.hi[end]])
        where = np.repeat(np.array([INSIDE, KINK, START, END], np.int64),
                          [len(ins), len(kink), len(start), len(end)])
        value = st.values(stretch, theta, column, flat) if len(stretch) else np.zeros(0)
        out.append(Candidates(theta=theta, value=value, stretch=stretch, where=where,
                              gradient=moving_gradient(st, flat, column, stretch, theta, where)))
    return out


def moving_gradient(st: Stretches, flat: Flat, column: int, stretch: NDArray[np.int64],
                    theta: Array, where: NDArray[np.int64]) -> Array:
    """(k, 2) flat gradient ``G`` with ``d value / d p = G . d uv / d p`` for each extreme.

    Inside a face (and at the fixed ends) the path's own derivative is zero there, or the
    theta stays, so it is the face's gradient. At an edge crossing the extreme moves with the
    crossing along the edge: ``G = g - (g . uv') / (n . uv') n``, the gradient that agrees with
    the face's ``g`` along the edge and is zero along the path (the same from either face).
    """
    g = st.grad[stretch, column].copy()
    if not len(stretch):
        return g
    n = st.normal[stretch]
    on_edge = (where == KINK) & np.isfinite(n[:, 0])
    if np.any(on_edge):
        j = stretch[on_edge]
        _, d = flat(np.nextafter(theta[on_edge], st.lo[j]))
        across = np.einsum("ij,ij->i", n[on_edge], d)
        along = np.einsum("ij,ij->i", g[on_edge], d)
        ok = np.abs(across) > FACET_RANK_ONE * np.linalg.norm(d, axis=1)
        with np.errstate(invalid="ignore", divide="ignore"):
            fixed = g[on_edge] - (along / across)[:, None] * n[on_edge]
        g[on_edge] = np.where(ok[:, None], fixed, g[on_edge])
    return g


def locate_extremes(flat: Flat, at: At, theta: Array, sides: list[tuple[int, float]],
                    scale: float) -> list[Extremes]:
    """Every local maximum of ``side * column(theta)`` over ``[theta[0], theta[-1]]`` on a
    piecewise-linear chart: the counterpart of
    :func:`meshmap.placement.extremes.locate_extremes`."""
    st = stretches(flat, at, theta, None, scale)
    return [Extremes(c.theta, c.value, side, unresolved=st.unresolved)
            for c, (_, side) in zip(candidates(st, flat, sides), sides)]


def window_maxima(flat: Flat, at: At, windows: Array, columns: NDArray[np.int64],
                  sides: Array, scale: float) -> tuple[Array, Array]:
    """The largest ``side * column`` in each window of theta and its moving gradient.

    Parameters
    ----------
    windows : (w, k) float
        Increasing samples of each window.
    columns, sides : (w,)
        Each window's column and side.

    Returns
    -------
    theta : (w,) float
    gradient : (w, 2) float
        See :func:`moving_gradient`.
    """
    w, k = windows.shape
    st = stretches(flat, at, windows.ravel(), np.repeat(np.arange(w), k), scale)
    # (a window every candidate of which fell away, a single point: its middle)
    theta = windows[:, k // 2].copy()
    _, grads = at(flat(theta)[0])
    gradient = grads[np.arange(w), columns].copy()
    goals = sorted({(int(c), float(s)) for c, s in zip(columns, sides)})
    keep = [((columns == column) & (sides == side))[st.segment] for column, side in goals]
    for (_, side), c in zip(goals, candidates(st, flat, goals, keep)):
        seg, score = st.segment[c.stretch], side * c.value
        order = np.lexsort((-score, seg))
        segs, first = np.unique(seg[order], return_index=True)
        best = order[first]
        theta[segs] = c.theta[best]
        gradient[segs] = c.gradient[best]
    return theta, gradient
