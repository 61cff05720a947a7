"""Point location in a flat triangulation: which triangle holds each flat point.

:class:`FlatLocator` puts a uniform grid over the triangulation's bounding box (about four
cells a triangle) and lists, per cell, the triangles whose bounding box meets it (CSR arrays). A
query point is tested against its cell's triangles by barycentric coordinates, one candidate
slot at a time for all the points still unresolved, so the work is a few numpy passes over the
points whatever their number.

A point inside no triangle (within a rounding tolerance of the boundary) is outside: it gets
the triangle nearest to it in the plane (found among the triangles on the triangulation's
boundary, exactly: a k-d tree of the boundary's pieces with a distance certificate, the
uncertified points by brute force), flagged by ``inside`` False.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from meshmap.mesh.closest import closest_on_triangles

Array = NDArray[np.float64]
Index = NDArray[np.int64]

__all__ = ["FlatLocator", "Location"]

#: A point is inside a triangle when it lies at most this fraction of the triangulation's
#: diameter outside each of its sides (rounding of points on an edge or a vertex).
INSIDE = 1e-12
#: Grid cells per triangle, and along a side at most.
_CELLS_PER_FACE = 4.0
_MAX_CELLS_A_SIDE = 4096
#: The grid's lines are shifted by this fraction of a cell from the lowest vertex.
_SHIFT = 0.381966
#: The boundary's pieces a k-d tree query looks at before the certificate is checked.
_NEAREST_PIECES = 8
#: Pairs (point, boundary edge) per brute-force pass.
_PAIRS = 1 << 22


@dataclass(frozen=True)
class Location:
    """Where flat points are in a triangulation.

    Attributes
    ----------
    face : (...,) int
        The triangle holding each point; for a point outside, the nearest triangle; -1 for a
        point that is not finite.
    bary : (..., 3) float
        Barycentric coordinates in that triangle (its affine extension outside it).
    inside : (...,) bool
        Whether the point lies in a triangle (within the rounding tolerance).
    """

    face: Index
    bary: Array
    inside: NDArray[np.bool_]


class FlatLocator:
    """Locate flat points in a triangulation of the plane.

    Parameters
    ----------
    uv : (m, 2) float
        The vertices.
    faces : (k, 3) int
        The triangles (either orientation; overlapping triangles give one of them).

    Examples
    --------
    >>> square = FlatLocator([[0, 0], [1, 0], [1, 1], [0, 1]], [[0, 1, 2], [0, 2, 3]])
    >>> where = square.locate([[0.75, 0.25], [0.25, 0.75], [2.0, 0.5]])
    >>> where.face.tolist(), where.inside.tolist()
    ([0, 1, 0], [True, True, False])
    >>> where.bary[2].tolist()  # the affine extension of the nearest triangle
    [-1.0, 1.5, 0.5]
    """

    def __init__(self, uv: ArrayLike, faces: ArrayLike) -> None:
        self.uv = np.ascontiguousarray(uv, dtype=np.float64)
        self.faces = np.ascontiguousarray(faces, dtype=np.int64)
        a, b, c = (self.uv[self.faces[:, k]] for k in range(3))
        lo, hi = self.uv.min(axis=0), self.uv.max(axis=0)
        self.tolerance = INSIDE * float(np.linalg.norm(hi - lo))
        # per triangle: its first corner, inv([b - a, c - a]) (flat -> l1, l2) and the
        # barycentric slack of each side (a point `tolerance` outside side k has l_k = -slack_k)
        edges = np.stack([b - a, c - a], axis=-1)  # (k, 2, 2)
        det = edges[:, 0, 0] * edges[:, 1, 1] - edges[:, 0, 1] * edges[:, 1, 0]
        sides = np.stack([np.hypot(*(c - b).T), np.hypot(*(a - c).T), np.hypot(*(b - a).T)], 1)
        with np.errstate(divide="ignore", invalid="ignore"):
            inv = np.column_stack([edges[:, 1, 1], -edges[:, 0, 1],
                                   -edges[:, 1, 0], edges[:, 0, 0]]) / det[:, None]
            slack = np.where(det[:, None] != 0, self.tolerance * sides / np.abs(det)[:, None],
                             -np.inf)
        # as nine contiguous columns: np.take of each is ~6x faster than indexing (k, 9) rows
        self._table = [np.ascontiguousarray(col)
                       for col in np.column_stack([a, inv, -slack]).T]
        self._grid(a, b, c, lo, hi)
        self._boundary_tree = None

    # the grid ----------------------------------------------------------------------------
    def _grid(self, a: Array, b: Array, c: Array, lo: Array, hi: Array) -> None:
        extent = np.maximum(hi - lo, self.tolerance)
        cells = max(1.0, _CELLS_PER_FACE * len(self.faces))
        step = float(np.sqrt(extent[0] * extent[1] / cells))
        step = max(step, float(np.max(extent)) / _MAX_CELLS_A_SIDE, 1e-300)
        # cell lines off the vertices' lattice (a height field's grid would put every
        # triangle in the cells on both sides of its edges)
        self.lo = lo - _SHIFT * step
        shape = np.ceil((hi - self.lo) / step).astype(np.int64) + 1
        self.step, self.shape = step, shape
        fmin = np.minimum(np.minimum(a, b), c) - self.tolerance
        fmax = np.maximum(np.maximum(a, b), c) + self.tolerance
        i0, i1 = self._cell(fmin), self._cell(fmax)
        span = i1 - i0 + 1  # (k, 2)
        count = span[:, 0] * span[:, 1]
        face = np.repeat(np.arange(len(self.faces)), count)
        k = np.arange(len(face)) - np.repeat(np.cumsum(count) - count, count)
        w = span[face, 0]
        col = i0[face, 0] + k % w
        row = i0[face, 1] + k // w
        cell = row * shape[0] + col
        # in each cell, the triangle holding its middle first, then the nearest: most
        # points stop at the first
        centroid = (a + b + c) / 3.0
        middle = self.lo + (np.column_stack([col, row]) + 0.5) * step
        outside = -np.min(self.bary(middle, face), axis=1)
        near = np.sum((centroid[face] - middle) ** 2, axis=1) / (step * step)
        # one sort on cell + rank, the rank in [0, 0.5) so that the cells stay apart: the
        # triangles holding the middle by distance, then the others by how far outside, then
        # those with no flat area (NaN)
        with np.errstate(invalid="ignore"):
            rank = np.where(outside > 0, 0.25 + 0.25 * outside / (1.0 + outside),
                            0.25 * near / (1.0 + near))
        rank[np.isnan(outside) | np.isnan(rank)] = 0.49
        order = np.argsort(cell + rank, kind="stable")
        self._cell_faces = face[order]
        self._cell_start = np.concatenate(
            [[0], np.cumsum(np.bincount(cell, minlength=int(shape[0] * shape[1])))])

    def _cell(self, p: Array) -> Index:
        """(n, 2) -> (n, 2) column and row of each point's cell (clipped to the grid)."""
        with np.errstate(invalid="ignore", over="ignore"):
            ij = np.clip(np.floor((p - self.lo) / self.step), 0, self.shape - 1)
        return np.nan_to_num(ij, nan=0.0).astype(np.int64)

    # queries -----------------------------------------------------------------------------
    def bary(self, p: Array, face: Index) -> Array:
        """(n, 2) points, (n,) triangles -> (n, 3) barycentric coordinates (affine)."""
        u0, v0, i00, i01, i10, i11 = (np.take(col, face) for col in self._table[:6])
        du, dv = p[:, 0] - u0, p[:, 1] - v0
        l1 = i00 * du + i01 * dv
        l2 = i10 * du + i11 * dv
        return np.column_stack([1.0 - l1 - l2, l1, l2])

    def locate(self, uv: ArrayLike) -> Location:
        """The triangle and barycentric coordinates of each flat point ``uv`` (..., 2)."""
        p = np.asarray(uv, dtype=np.float64)
        shape = p.shape[:-1]
        flat = p.reshape(-1, 2)
        face, bary = self._inside(flat)
        inside = face >= 0
        out = np.flatnonzero(~inside & np.all(np.isfinite(flat), axis=1))
        if len(out):
            face[out] = self.nearest(flat[out])
            bary[out] = self.bary(flat[out], face[out])
        return Location(face.reshape(shape), bary.reshape(shape + (3,)), inside.reshape(shape))

    def contains(self, uv: ArrayLike) -> NDArray[np.bool_]:
        """(..., 2) -> (...,) whether each flat point lies in a triangle."""
        p = np.asarray(uv, dtype=np.float64)
        return (self._inside(p.reshape(-1, 2))[0] >= 0).reshape(p.shape[:-1])

    def _inside(self, flat: Array) -> tuple[Index, Array]:
        """(n, 2) -> the triangle holding each point (-1 where none) and its barycentric
        coordinates (NaN where none)."""
        n = len(flat)
        face = np.full(n, -1, dtype=np.int64)
        bary = np.full((n, 3), np.nan)
        ij = self._cell(flat)
        cell = ij[:, 1] * self.shape[0] + ij[:, 0]
        start = np.take(self._cell_start, cell)
        count = np.take(self._cell_start, cell + 1) - start
        active = np.flatnonzero(np.all(np.isfinite(flat), axis=1) & (count > 0))
        u, v = np.ascontiguousarray(flat[:, 0]), np.ascontiguousarray(flat[:, 1])
        slot = 0
        while len(active):  # a pass per candidate slot, over all points still unresolved
            f = np.take(self._cell_faces, np.take(start, active) + slot)
            u0, v0, i00, i01, i10, i11, s0, s1, s2 = (np.take(col, f) for col in self._table)
            du = np.take(u, active) - u0
            dv = np.take(v, active) - v0
            l1 = i00 * du
            l1 += i01 * dv
            l2 = i10 * du
            l2 += i11 * dv
            l0 = 1.0 - l1
            l0 -= l2
            hit = l0 >= s0
            hit &= l1 >= s1
            hit &= l2 >= s2
            rows = active[hit]
            face[rows] = f[hit]
            bary[rows, 0], bary[rows, 1], bary[rows, 2] = l0[hit], l1[hit], l2[hit]
            slot += 1
            active = active[~hit]
            active = active[np.take(count, active) > slot]
        return face, bary

    def clamped(self, uv: ArrayLike, face: ArrayLike) -> Array:
        """(n, 2) points, (n,) triangles -> (n, 3) barycentric coordinates of the closest
        point of each triangle (the point itself inside it)."""
        p = np.asarray(uv, dtype=np.float64).reshape(-1, 2)
        face = np.asarray(face, dtype=np.int64).reshape(-1)
        zero = np.zeros((len(p), 1))
        corners = [np.hstack([self.uv[self.faces[face, k]], zero]) for k in range(3)]
        return closest_on_triangles(np.hstack([p, zero]), *corners)[1]

    # outside -----------------------------------------------------------------------------
    def _boundary(self):
        """The boundary's edges (as triangle, corner pair), cut into pieces no longer than the
        median edge, in a k-d tree of the pieces' midpoints."""
        from scipy.spatial import cKDTree

        k = len(self.faces)
        pairs = np.concatenate([self.faces[:, [1, 2]], self.faces[:, [2, 0]],
                                self.faces[:, [0, 1]]])
        owner = np.tile(np.arange(k), 3)
        key = np.sort(pairs, axis=1)
        _, first, counts = np.unique(key, axis=0, return_index=True, return_counts=True)
        edge = first[counts == 1]  # rows of `pairs` used by one triangle only
        p0, p1 = self.uv[pairs[edge, 0]], self.uv[pairs[edge, 1]]
        length = np.hypot(*(p1 - p0).T)
        piece = float(np.median(length)) if len(length) else 1.0
        cuts = np.maximum(1, np.ceil(length / piece).astype(np.int64))
        which = np.repeat(np.arange(len(edge)), cuts)
        t = (np.arange(len(which)) - np.repeat(np.cumsum(cuts) - cuts, cuts) + 0.5) / cuts[which]
        mids = p0[which] + t[:, None] * (p1 - p0)[which]
        reach = float(np.max(0.5 * length / cuts)) if len(length) else 0.0
        self._boundary_tree = (cKDTree(mids), which, owner[edge], p0, p1, reach)
        return self._boundary_tree

    def nearest(self, uv: ArrayLike) -> Index:
        """(n, 2) flat points -> (n,) the triangle nearest to each (0 distance inside)."""
        p = np.asarray(uv, dtype=np.float64).reshape(-1, 2)
        tree, which, owner, p0, p1, reach = self._boundary_tree or self._boundary()
        if not len(p):
            return np.zeros(0, dtype=np.int64)
        k = min(_NEAREST_PIECES, tree.n)
        dist, idx = tree.query(p, k=k)
        dist, idx = dist.reshape(len(p), k), idx.reshape(len(p), k)
        edges = which[np.minimum(idx, tree.n - 1)]  # (n, k); tree.n: none found (overflow)
        d = _segment_distance(p[:, None, :], p0[edges], p1[edges])
        best = np.argmin(d, axis=1)
        rows = np.arange(len(p))
        found, best_d = edges[rows, best], d[rows, best]
        # a piece not looked at has its midpoint at least dist[:, -1] away, so the points of
        # its edge at least dist[:, -1] - reach: beyond that the answer is certain
        doubt = np.flatnonzero((best_d > dist[:, -1] - reach) & (tree.n > k))
        chunk = max(1, _PAIRS // max(1, len(p0)))
        for s in range(0, len(doubt), chunk):  # brute force over the boundary, by chunks
            rows = doubt[s:s + chunk]
            found[rows] = np.argmin(_segment_distance(p[rows, None, :], p0[None], p1[None]),
                                    axis=1)
        return owner[found]


def _segment_distance(p: Array, a: Array, b: Array) -> Array:
    """Distances from points ``p`` to segments ``ab`` (broadcast over leading axes)."""
    ab = b - a
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        t = np.einsum("...i,...i->...", p - a, ab) / np.einsum("...i,...i->...", ab, ab)
        t = np.clip(np.nan_to_num(t), 0.0, 1.0)
        return np.nan_to_num(np.linalg.norm(p - (a + t[..., None] * ab), axis=-1), nan=np.inf)
