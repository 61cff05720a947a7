"""Which tips have a point of a surface grid inside a solid hung from them: a dual-tree search.

The solid is a convex solid of revolution about the vertical line through each tip (a nozzle's
cone, a reach cylinder), written as half-spaces ``a r + b h <= c`` in the tip's meridian
coordinates: ``r`` the horizontal distance from the tip, ``h`` the height above it, ``(a, b)``
a unit vector with ``a >= 0``. Each ``g = a r + b h - c`` is then 1-Lipschitz in 3D (``r`` is
a norm), so a ball of radius ``rho`` about a point ``x`` lies outside the solid when some
``g(x) > rho`` and inside when every ``g(x) <= -rho``: the two tests the search needs.

The tips form a binary tree over their order along the path, the grid a quadtree over its
cells; both keep a bounding ball per node. Pairs (tip node, grid node) are tested breadth
first, all at once in numpy: a pair whose relative ball lies outside the solid is dropped, one
inside marks every tip of its node, the others split their larger node. A pair of a single tip
and a single point is always decided, by the exact test. The answer is exact for the grid's
points; the work grows with the number of nodes the solid's boundary crosses, not with the
product of tips and points.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["BoundingTree", "any_inside", "bounding_tree", "brute_force_inside"]

Array = NDArray[np.float64]
#: Pairs tested in one go: bounds the memory of a step (about 200 bytes a pair).
_CHUNK = 1 << 20


@dataclass(frozen=True, eq=False)
class BoundingTree:
    """Bounding balls of a grid's 2 x 2 blocks, level by level, all levels concatenated
    (level 0 the points themselves); :func:`bounding_tree` builds one."""

    centre: Array  # (N, 3)
    radius: Array  # (N,), NaN for an empty node
    offset: NDArray[np.int64]  # first node of each level
    shape: NDArray[np.int64]  # (levels, 2) nodes per level: rows, columns


def _balls(lo: Array, hi: Array) -> tuple[Array, Array]:
    empty = ~np.all(lo <= hi, axis=-1)
    with np.errstate(invalid="ignore"):  # inf - inf in empty nodes, set to NaN below
        centre = 0.5 * (lo + hi)
        radius = 0.5 * np.linalg.norm(hi - lo, axis=-1)
    centre[empty], radius[empty] = np.nan, np.nan
    return centre.reshape(-1, 3), radius.ravel()


def _halve(a: Array, fill: float, reduce) -> Array:
    """Reduce 2 x 2 blocks of a (rows, cols, 3) array (pairs along a side of length 1)."""
    rows, cols = a.shape[:2]
    a = np.pad(a, ((0, rows % 2 if rows > 1 else 0), (0, cols % 2 if cols > 1 else 0), (0, 0)),
               constant_values=fill)
    a = reduce(a[0::2], a[1::2]) if rows > 1 else a
    return reduce(a[:, 0::2], a[:, 1::2]) if cols > 1 else a


def _pyramid(lo: Array, hi: Array) -> BoundingTree:
    """Levels of 2 x 2 blocks over a (rows, cols, 3) grid of boxes (+inf/-inf where empty)."""
    centres, radii, shapes = [], [], []
    while True:
        c, r = _balls(lo, hi)
        centres.append(c)
        radii.append(r)
        shapes.append(lo.shape[:2])
        if lo.shape[0] == 1 and lo.shape[1] == 1:
            break
        lo, hi = _halve(lo, np.inf, np.minimum), _halve(hi, -np.inf, np.maximum)
    sizes = [len(r) for r in radii]
    return BoundingTree(np.concatenate(centres), np.concatenate(radii),
                 np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(np.int64),
                 np.asarray(shapes, dtype=np.int64))


def bounding_tree(points: ArrayLike) -> BoundingTree:
    """The hierarchy of bounding balls over a (rows, cols, 3) grid of points (NaN where a
    point is absent), or over (n, 3) points in order (a binary tree: neighbours in the order
    should be close in space)."""
    grid = np.asarray(points, dtype=np.float64)
    if grid.ndim == 2:
        grid = grid[:, None, :]
    if grid.ndim != 3 or grid.shape[-1] != 3:
        raise ValueError(f"expected (rows, cols, 3) or (n, 3) points, got {grid.shape}")
    if grid.size == 0:  # no point: one absent one
        grid = np.full((max(grid.shape[0], 1), 1, 3), np.nan) if grid.shape[1] <= 1 \
            else np.full((1, 1, 3), np.nan)
    present = np.isfinite(grid).all(axis=-1, keepdims=True)
    return _pyramid(np.where(present, grid, np.inf), np.where(present, grid, -np.inf))


def _children(tree: BoundingTree, level: NDArray[np.int64], index: NDArray[np.int64]
              ) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.int64]]:
    """The non-empty children of nodes (level >= 1): (parent position, child level, index)."""
    cols = tree.shape[level, 1]
    row, col = index // cols, index % cols
    below = level - 1
    rows2, cols2 = tree.shape[below, 0], tree.shape[below, 1]
    parent, child = [], []
    for dr in (0, 1):
        for dc in (0, 1):
            r2, c2 = 2 * row + dr, 2 * col + dc
            ok = (r2 < rows2) & (c2 < cols2)
            idx = np.where(ok, r2 * cols2 + c2, 0)
            ok &= ~np.isnan(tree.radius[tree.offset[below] + idx])
            parent.append(np.flatnonzero(ok))
            child.append(idx[ok])
    parent_ = np.concatenate(parent)
    return parent_, below[parent_], np.concatenate(child)


def any_inside(tips: ArrayLike | BoundingTree, points: ArrayLike | BoundingTree,
               halfspaces: Sequence[tuple[float, float, float]]) -> NDArray[np.bool_]:
    """For each tip, whether some point lies inside the solid of revolution hung from it.

    Parameters
    ----------
    tips : (n, 3) float or BoundingTree
        The tips, in an order that keeps neighbours close (a path's samples), or their
        :func:`bounding_tree`.
    points : (rows, cols, 3) float or BoundingTree
        A grid of points (a surface patch's vertices; NaN where absent), or its tree.
    halfspaces : sequence of (a, b, c)
        The solid: ``a r + b h <= c`` for each, with ``r`` the horizontal distance from the
        tip, ``h`` the height above it, ``a >= 0`` and ``a^2 + b^2 = 1``.

    Returns
    -------
    (n,) bool

    Examples
    --------
    A cone of half-angle 30 degrees and height 1 above the origin holds (0.1, 0, 0.5):

    >>> import math
    >>> cone = [(math.cos(math.pi / 6), -math.sin(math.pi / 6), 0.0), (0.0, 1.0, 1.0)]
    >>> any_inside([[0, 0, 0], [1, 0, 0]], [[[0.1, 0, 0.5]]], cone).tolist()
    [True, False]
    """
    h = np.asarray(halfspaces, dtype=np.float64).reshape(-1, 3)
    if not (np.all(h[:, 0] >= 0) and np.allclose(np.hypot(h[:, 0], h[:, 1]), 1.0)):
        raise ValueError("each half-space needs a >= 0 and a^2 + b^2 = 1")
    if not isinstance(tips, BoundingTree):
        tips = np.asarray(tips, dtype=np.float64).reshape(-1, 3)
        if not len(tips):
            return np.zeros(0, dtype=bool)
    ttree = tips if isinstance(tips, BoundingTree) else bounding_tree(tips)
    gtree = points if isinstance(points, BoundingTree) else bounding_tree(points)
    if ttree.shape[0, 1] != 1:
        raise ValueError("the tips' tree must be over (n, 3) points in order")
    n = int(ttree.shape[0, 0])
    hit = np.zeros(n, dtype=bool)
    if n == 0 or np.all(np.isnan(gtree.radius)):
        return hit
    t_top, g_top = len(ttree.offset) - 1, len(gtree.offset) - 1
    pairs = (np.array([t_top]), np.array([0]), np.array([g_top]), np.array([0]))
    starts = np.zeros(n + 1, dtype=np.int64)  # +1 where a hit range starts, -1 after it ends
    while len(pairs[0]):
        following = []
        for k in range(0, len(pairs[0]), _CHUNK):  # chunks keep a step's arrays small
            hit, more = _step(ttree, gtree, h, n, hit, starts,
                              *(a[k:k + _CHUNK] for a in pairs))
            following += more
        pairs = tuple(np.concatenate([f[j] for f in following]) if following
                      else np.zeros(0, np.int64) for j in range(4))
    return hit


def _step(ttree: BoundingTree, gtree: BoundingTree, h: Array, n: int, hit: NDArray[np.bool_],
          starts: NDArray[np.int64], tl: NDArray[np.int64], ti: NDArray[np.int64],
          gl: NDArray[np.int64], gi: NDArray[np.int64]) -> tuple[NDArray[np.bool_], list]:
    """Test one batch of pairs: the tips hit so far, and the pairs to test next."""
    # drop pairs whose tips are all hit already
    span = np.left_shift(1, tl)
    lo, hi = ti * span, np.minimum((ti + 1) * span, n)
    done = np.concatenate([[0], np.cumsum(hit)])
    keep = done[hi] - done[lo] < hi - lo
    tl, ti, gl, gi, lo, hi = tl[keep], ti[keep], gl[keep], gi[keep], lo[keep], hi[keep]
    if not len(tl):
        return hit, []
    tnode, gnode = ttree.offset[tl] + ti, gtree.offset[gl] + gi
    d = gtree.centre[gnode] - ttree.centre[tnode]
    rho = gtree.radius[gnode] + ttree.radius[tnode]
    r, z = np.hypot(d[:, 0], d[:, 1]), d[:, 2]
    g = np.max(h[:, 0, None] * r + h[:, 1, None] * z - h[:, 2, None], axis=0)
    inside = g + rho <= 0
    if np.any(inside):
        np.add.at(starts, lo[inside], 1)
        np.add.at(starts, hi[inside], -1)
        hit = np.cumsum(starts[:-1]) > 0
    split = ~inside & (g <= rho)
    if not np.any(split):
        return hit, []
    tl, ti, gl, gi = tl[split], ti[split], gl[split], gi[split]
    t_rad, g_rad = ttree.radius[tnode[split]], gtree.radius[gnode[split]]
    # split the larger ball (a leaf cannot split: the other one does)
    split_tip = (tl > 0) & ((t_rad >= g_rad) | (gl == 0))
    out = []
    if np.any(split_tip):
        p, lvl, idx = _children(ttree, tl[split_tip], ti[split_tip])
        out.append((lvl, idx, gl[split_tip][p], gi[split_tip][p]))
    split_grid = ~split_tip
    if np.any(split_grid):
        p, lvl, idx = _children(gtree, gl[split_grid], gi[split_grid])
        out.append((tl[split_grid][p], ti[split_grid][p], lvl, idx))
    return hit, out


def brute_force_inside(tips: ArrayLike, points: ArrayLike,
                       halfspaces: Sequence[tuple[float, float, float]]) -> NDArray[np.bool_]:
    """:func:`any_inside` by testing every pair (for small inputs and tests)."""
    tips = np.asarray(tips, dtype=np.float64).reshape(-1, 3)
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    pts = pts[np.isfinite(pts).all(axis=1)]
    h = np.asarray(halfspaces, dtype=np.float64).reshape(-1, 3)
    d = pts[None, :, :] - tips[:, None, :]
    r, z = np.hypot(d[..., 0], d[..., 1]), d[..., 2]
    g = np.max(h[:, 0, None, None] * r + h[:, 1, None, None] * z - h[:, 2, None, None], axis=0)
    return np.any(g <= 0, axis=1)
