"""The closest point on a triangle mesh: a BVH for the search, float64 for the answer.

:class:`ClosestPoints` finds, for each query point, the nearest point of a mesh's triangles, its
triangle and its barycentric coordinates. The search runs in Open3D's ``RaycastingScene``
(Embree's BVH, multi-threaded), which works in float32; the answer is then made exact in
float64: the closest point of the triangle found is recomputed (the foot on its plane where
that falls inside it, else :func:`closest_on_triangles`), and where that point lies within
float32's reach of the triangle's boundary, the triangles sharing a vertex with it are tried
too (the true nearest may be across the edge). A point on the mesh thus comes back to within
rounding (1e-15 of the size), not float32's 1e-7.

Many queries (16,384 or more) in no spatial order (a scan's points, random points) are
answered in one, a Morton order of cells of the mesh's bounding box: queries in one cell walk
the same part of the BVH and read the same triangles, which stay in the cache
(``benchmarks/bench_mesh_queries.py`` times it). The answers are the same, bit for bit.
Queries along a path are in such an order already and are answered as given.

libigl's ``AABB`` (float64 throughout, its search threaded too) is the other backend; the
benchmark ``benchmarks/bench_mesh_queries.py`` times both and Open3D is the default because it
measures faster at a path's few thousand queries (see ``docs/dependencies.md``).

What float32 search leaves open: when two parts of the mesh that share no vertex (two sheets
of a thin part) are within float32's resolution (about 1e-7 of the mesh's size) of being
equally near, the one found may be the farther by that much.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

Array = NDArray[np.float64]
Index = NDArray[np.int64]

__all__ = ["BACKENDS", "ClosestPoints", "Nearest", "closest_on_triangles"]

#: The BVHs a :class:`ClosestPoints` can search with.
BACKENDS = ("open3d", "igl")
#: How near (a fraction of the mesh's size) to its triangle's boundary a float64 closest point
#: must be before the neighbouring triangles are tried: float32's relative resolution (6e-8)
#: with a margin for the search's own rounding.
_EDGE_REACH = 1e-5
#: Queries per call to the BVH (bounds the memory of the float32 copies and the results).
_CHUNK = 1 << 21
#: Queries refined in float64 at a time: their temporaries stay in the cache (at 1M queries,
#: 0.06 s less than all at once, measured in benchmarks/bench_mesh_queries.py).
_BLOCK = 1 << 16
#: From this many queries on, they are searched and refined in a spatial order (module doc).
_SORT_FROM = 1 << 14
#: Cells per side of the mesh's bounding box for that order (5 bits a coordinate: a 15-bit
#: Morton key, which numpy sorts by radix).
_SORT_CELLS = 32


def _morton_table() -> NDArray[np.uint16]:
    """The Morton key of each cell ``(i, j, k)`` of the order's grid, at ``i * 1024 + j * 32 +
    k`` (the bits of i, j and k interleaved)."""
    cell = np.arange(_SORT_CELLS ** 3)
    ijk = (cell >> 10, (cell >> 5) & 31, cell & 31)
    key = np.zeros(len(cell), dtype=np.uint16)
    for bit in range(5):
        for axis, c in enumerate(ijk):
            key |= (((c >> bit) & 1) << (3 * bit + axis)).astype(np.uint16)
    return key


_MORTON = _morton_table()


def _dot(x: Array, y: Array) -> Array:
    return np.einsum("...i,...i->...", x, y)


def closest_on_triangles(p: ArrayLike, a: ArrayLike, b: ArrayLike, c: ArrayLike
                         ) -> tuple[Array, Array]:
    """Closest points on triangles ``abc`` to points ``p``, and their barycentric coordinates.

    Ericson, *Real-Time Collision Detection* (2005), 5.1.5: the Voronoi region of the point
    (a vertex, an edge or the face) decides, vectorised over the points.

    Parameters
    ----------
    p : (n, 3) float
        Query points.
    a, b, c : (3,) or (n, 3) float
        The triangles' corners: one triangle for every point, or one per point.

    Returns
    -------
    q : (n, 3) float
        The closest points.
    bary : (n, 3) float
        Their barycentric coordinates ``(l0, l1, l2)``, ``q = l0 a + l1 b + l2 c``.

    Examples
    --------
    >>> q, bary = closest_on_triangles([[0.25, 0.5, 1.0], [2.0, -1.0, 0.0]],
    ...                                [0, 0, 0], [1, 0, 0], [0, 1, 0])
    >>> q.tolist(), bary.tolist()
    ([[0.25, 0.5, 0.0], [1.0, 0.0, 0.0]], [[0.25, 0.25, 0.5], [0.0, 1.0, 0.0]])
    """
    p = np.asarray(p, dtype=np.float64)
    a, b, c = (np.asarray(x, dtype=np.float64) for x in (a, b, c))
    ab, ac = b - a, c - a
    ap, bp, cp = p - a, p - b, p - c
    d1, d2 = _dot(ap, ab), _dot(ap, ac)
    d3, d4 = _dot(bp, ab), _dot(bp, ac)
    d5, d6 = _dot(cp, ab), _dot(cp, ac)
    va = d3 * d6 - d5 * d4
    vb = d5 * d2 - d1 * d6
    vc = d1 * d4 - d3 * d2
    n = len(p)
    bary = np.empty((n, 3))
    with np.errstate(divide="ignore", invalid="ignore"):
        denom = 1.0 / (va + vb + vc)
        bary[:, 1], bary[:, 2] = vb * denom, vc * denom  # inside the face
        bary[:, 0] = 1.0 - bary[:, 1] - bary[:, 2]
        t_ab = d1 / (d1 - d3)
        t_ac = d2 / (d2 - d6)
        t_bc = (d4 - d3) / ((d4 - d3) + (d5 - d6))
    zero = np.zeros(n)
    one = np.ones(n)
    # the regions in Ericson's order: the first that holds decides
    regions = [
        ((d1 <= 0) & (d2 <= 0), (one, zero, zero)),
        ((d3 >= 0) & (d4 <= d3), (zero, one, zero)),
        ((vc <= 0) & (d1 >= 0) & (d3 <= 0), (1 - t_ab, t_ab, zero)),
        ((d6 >= 0) & (d5 <= d6), (zero, zero, one)),
        ((vb <= 0) & (d2 >= 0) & (d6 <= 0), (1 - t_ac, zero, t_ac)),
        ((va <= 0) & (d4 - d3 >= 0) & (d5 - d6 >= 0), (zero, 1 - t_bc, t_bc)),
    ]
    done = np.zeros(n, dtype=bool)
    for mask, (l0, l1, l2) in regions:
        take = mask & ~done
        if np.any(take):
            bary[take] = np.column_stack([l0[take], l1[take], l2[take]])
        done |= take
    q = (bary[:, :1] * a + bary[:, 1:2] * b) + bary[:, 2:] * c
    return q, bary


@dataclass(frozen=True)
class Nearest:
    """The closest points of a mesh to query points.

    Attributes
    ----------
    points : (..., 3) float
        The closest points (NaN for a query that is not finite).
    face : (...,) int
        The triangle holding each (-1 for a query that is not finite).
    bary : (..., 3) float
        Barycentric coordinates of each point in its triangle.
    distance : (...,) float
        Distance from each query to its closest point.
    """

    points: Array
    face: Index
    bary: Array
    distance: Array


class ClosestPoints:
    """Closest-point queries on a fixed triangle mesh.

    Parameters
    ----------
    vertices : (m, 3) float
        The mesh's vertices.
    faces : (k, 3) int
        Its triangles.
    backend : str
        ``open3d`` (default: Embree's BVH, float32, refined in float64) or ``igl`` (libigl's
        AABB, float64). The BVH is built on the first query.
    spatial_order : bool
        Answer many queries in no spatial order in one (module doc; the default), or each
        call's queries as given (False: the same answers, slower for random points).

    Examples
    --------
    >>> square = ClosestPoints([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]],
    ...                        [[0, 1, 2], [0, 2, 3]])
    >>> near = square.query([[0.25, 0.5, 2.0], [3.0, 0.5, 0.0]])
    >>> near.points.tolist(), near.distance.tolist()
    ([[0.25, 0.5, 0.0], [1.0, 0.5, 0.0]], [2.0, 2.0])
    """

    def __init__(self, vertices: ArrayLike, faces: ArrayLike, backend: str = "open3d", *,
                 spatial_order: bool = True) -> None:
        if backend not in BACKENDS:
            raise ValueError(f"unknown closest-point backend {backend!r} (backends:"
                             f" {', '.join(BACKENDS)})")
        self.vertices = np.ascontiguousarray(vertices, dtype=np.float64)
        self.faces = np.ascontiguousarray(faces, dtype=np.int64)
        self.backend = backend
        self.spatial_order = spatial_order
        lo, hi = self.vertices.min(axis=0), self.vertices.max(axis=0)
        # float32 is most precise near 0: the search runs about the mesh's middle
        self._shift = 0.5 * (lo + hi)
        self.size = float(np.linalg.norm(hi - lo))
        self._box = (lo, _SORT_CELLS / max(float(np.max(hi - lo)), 1e-300))
        self._corners = [self.vertices[self.faces[:, k]] for k in range(3)]
        a, b, c = self._corners
        # heights: distance of each corner from the opposite side (a point's distance from
        # side k is bary_k * height_k)
        twice_area = np.linalg.norm(np.cross(b - a, c - a), axis=1)
        sides = np.stack([np.linalg.norm(c - b, axis=1), np.linalg.norm(a - c, axis=1),
                          np.linalg.norm(b - a, axis=1)], axis=1)
        with np.errstate(divide="ignore", invalid="ignore"):
            self._heights = np.where(sides > 0, twice_area[:, None] / sides, 0.0)
        self._bvh = None
        self._planes: Array | None = None
        self._rings: tuple[Index, Index] | None = None
        self._across: Index | None = None

    # the search --------------------------------------------------------------------------
    def _build(self):
        if self.backend == "open3d":
            from meshmap._open3d import open3d

            o3d = open3d()
            scene = o3d.t.geometry.RaycastingScene()
            scene.add_triangles(
                o3d.core.Tensor((self.vertices - self._shift).astype(np.float32)),
                o3d.core.Tensor(self.faces.astype(np.uint32)))
            return scene
        import igl

        tree = igl.AABB()
        tree.init(self.vertices, self.faces)
        return tree

    def _search(self, p: Array) -> Index:
        """The triangle the BVH finds nearest to each (finite) point."""
        if self._bvh is None:
            self._bvh = self._build()
        if self.backend == "open3d":
            from meshmap._open3d import open3d

            shifted = np.subtract(p, self._shift, out=np.empty(p.shape, np.float32),
                                  casting="same_kind")  # in float64, stored as float32
            tensor = open3d().core.Tensor(shifted)
            found = self._bvh.compute_closest_points(tensor)["primitive_ids"].numpy()
            return found.astype(np.int64)
        _, face, _ = self._bvh.squared_distance(self.vertices, self.faces,
                                                np.ascontiguousarray(p))
        return np.asarray(face, dtype=np.int64)

    # the answer --------------------------------------------------------------------------
    def query(self, xyz: ArrayLike) -> Nearest:
        """The closest mesh points to ``xyz`` (..., 3), with their triangles."""
        p = np.asarray(xyz, dtype=np.float64)
        shape = p.shape[:-1]
        flat = p.reshape(-1, 3)
        if 0 < len(flat) <= _CHUNK and self._searchable(flat.min(), flat.max()).all():
            # the usual case, without copies (min and max are NaN if a coordinate is; over all
            # coordinates at once they are 40 times faster than by column, and a coordinate
            # beyond the reach of any sends the call to the row by row path)
            points, face, bary = self._answer(np.ascontiguousarray(flat))
        else:
            ok = self._searchable(flat, flat).all(axis=1)
            points = np.full(flat.shape, np.nan)
            face = np.full(len(flat), -1, dtype=np.int64)
            bary = np.full(flat.shape, np.nan)
            index = np.flatnonzero(ok)
            for start in range(0, len(index), _CHUNK):
                rows = index[start:start + _CHUNK]
                points[rows], face[rows], bary[rows] = self._answer(flat[rows])
        gap = points - flat
        distance = np.sqrt(np.einsum("ij,ij->i", gap, gap))
        return Nearest(points.reshape(p.shape), face.reshape(shape), bary.reshape(p.shape),
                       distance.reshape(shape))

    def _searchable(self, lo: Array, hi: Array) -> np.ndarray:
        """Whether coordinates between ``lo`` and ``hi`` are finite and, for Open3D, within
        float32's range of the search (NaN is neither)."""
        if self.backend == "open3d":
            return (hi - self._shift < 1e37) & (lo - self._shift > -1e37)
        return np.isfinite(lo) & np.isfinite(hi)

    def _answer(self, p: Array) -> tuple[Array, Index, Array]:
        order = (self._spatial_order(p) if self.spatial_order and len(p) >= _SORT_FROM
                 else None)
        if order is None:
            return self._answer_in_order(p)
        q, face, bary = self._answer_in_order(np.take(p, order, axis=0))
        back = np.empty_like(order)  # np.take is several times faster than fancy indexing
        back[order] = np.arange(len(order))
        return (np.take(q, back, axis=0), np.take(face, back),
                np.take(bary, back, axis=0))

    def _spatial_order(self, p: Array) -> Index | None:
        """An order of the points ``p`` (finite, (n, 3)) by the Morton keys of their cells
        in the mesh's bounding box (points beyond it in its outermost cells); None when they
        are in such an order already (one in eight or fewer leave the cell of the point
        before, as along a path)."""
        lo, per_length = self._box
        cell = np.empty(p.shape, dtype=np.uint16)
        scaled = (p - lo) * per_length
        np.clip(scaled, 0, _SORT_CELLS - 1, out=scaled)
        np.floor(scaled, out=scaled)
        cell[...] = scaled
        key = _MORTON[(cell[:, 0] << 10) | (cell[:, 1] << 5) | cell[:, 2]]
        if np.count_nonzero(key[1:] != key[:-1]) <= len(key) // 8:
            return None
        return np.argsort(key, kind="stable")

    def _answer_in_order(self, p: Array) -> tuple[Array, Index, Array]:
        face = self._search(p)
        if len(p) <= _BLOCK:
            return self._refine(p, face)
        q, bary = np.empty_like(p), np.empty_like(p)
        for start in range(0, len(p), _BLOCK):  # blocks that stay in the cache
            rows = slice(start, start + _BLOCK)
            q[rows], face[rows], bary[rows] = self._refine(p[rows], face[rows])
        return q, face, bary

    def _refine(self, p: Array, face: Index) -> tuple[Array, Index, Array]:
        """The float64 answer from the triangles the search found (``face`` is updated)."""
        q, bary, heights = self._on_found(p, face)
        if self.backend == "open3d":
            # within float32's reach of a side the nearest triangle may be across it, within
            # reach of two, around their corner
            near = heights * bary <= _EDGE_REACH * self.size
            sides = np.count_nonzero(near, axis=1)
            one = np.flatnonzero(sides == 1)
            if len(one):
                across = np.take(self._neighbours(), face[one], axis=0)[near[one]]
                there = across >= 0
                rows, other = one[there], across[there]
                a, b, c = (np.take(corner, other, axis=0) for corner in self._corners)
                q2, bary2 = closest_on_triangles(p[rows], a, b, c)
                d_here = np.sum((q[rows] - p[rows]) ** 2, axis=1)
                d_there = np.sum((q2 - p[rows]) ** 2, axis=1)
                better = (d_there < d_here) | ((d_there == d_here) & (other < face[rows]))
                rows = rows[better]
                q[rows], face[rows], bary[rows] = q2[better], other[better], bary2[better]
            corner = np.flatnonzero(sides > 1)
            if len(corner):
                q[corner], face[corner], bary[corner] = self._ring(p[corner], face[corner])
        return q, face, bary

    def _on_found(self, p: Array, face: Index) -> tuple[Array, Array, Array]:
        """Closest points on the triangles found, their barycentrics and the triangles'
        heights: the foot on each triangle's plane where it lies inside the triangle (the
        usual case, 2.4x faster than Ericson's regions at 1M points), Ericson's regions for
        the others."""
        plane = np.take(self._plane_table(), face, axis=0)  # (n, 5, 3), see _plane_table
        w = p - plane[:, 0]
        d = np.einsum("nkj,nj->nk", plane[:, 1:4], w)  # height, then l1 and l2
        q = p - d[:, :1] * plane[:, 1]
        bary = np.empty_like(q)
        bary[:, 1:] = d[:, 1:]
        bary[:, 0] = 1.0 - d[:, 1] - d[:, 2]
        outside = np.flatnonzero(~np.all(bary >= 0, axis=1))  # NaN (a degenerate face) too
        if len(outside):
            corners = (np.take(corner, face[outside], axis=0) for corner in self._corners)
            q[outside], bary[outside] = closest_on_triangles(p[outside], *corners)
        return q, bary, plane[:, 4]

    def _plane_table(self) -> Array:
        """(k, 5, 3) per triangle: its first corner, unit normal, the dual vectors of its two
        sides from that corner (a point's l1, l2 are their dot products with it), and its
        heights (one gather fetches all a query needs)."""
        if self._planes is None:
            a, b, c = self._corners
            ab, ac = b - a, c - a
            g00, g01, g11 = _dot(ab, ab), _dot(ab, ac), _dot(ac, ac)
            normal = np.cross(ab, ac)
            det = g00 * g11 - g01 * g01
            # slivers (sides within 1e-5 rad of parallel) go to Ericson's regions: NaN here
            det[det <= 1e-10 * g00 * g11] = np.nan
            with np.errstate(divide="ignore", invalid="ignore"):
                inv = 1.0 / det
                normal /= np.linalg.norm(normal, axis=1)[:, None]
                dual1 = (g11 * inv)[:, None] * ab - (g01 * inv)[:, None] * ac
                dual2 = (g00 * inv)[:, None] * ac - (g01 * inv)[:, None] * ab
            self._planes = np.stack([a, normal, dual1, dual2, self._heights], axis=1)
        return self._planes

    def _neighbours(self) -> Index:
        """(k, 3) the triangle across each side (side k faces corner k; -1 on the boundary)."""
        if self._across is None:
            k = len(self.faces)
            sides = np.concatenate([self.faces[:, [1, 2]], self.faces[:, [2, 0]],
                                    self.faces[:, [0, 1]]])
            key = np.sort(sides, axis=1)
            order = np.lexsort((key[:, 1], key[:, 0]))
            same = np.all(key[order[1:]] == key[order[:-1]], axis=1)
            first, second = order[:-1][same], order[1:][same]
            across = np.full(3 * k, -1, dtype=np.int64)
            across[first], across[second] = second % k, first % k
            self._across = across.reshape(3, k).T.copy()
        return self._across

    def _ring(self, p: Array, face: Index) -> tuple[Array, Index, Array]:
        """The closest points among the triangles sharing a vertex with ``face``."""
        if self._rings is None:
            corners = self.faces.ravel()
            order = np.argsort(corners, kind="stable")
            counts = np.bincount(corners, minlength=len(self.vertices))
            self._rings = (order // 3, np.concatenate([[0], np.cumsum(counts)]))
        ring, start = self._rings
        verts = self.faces[face]  # (n, 3)
        count = (start[verts + 1] - start[verts]).ravel()
        owner = np.repeat(np.arange(len(p)), 3)
        owner = np.repeat(owner, count)
        first = np.repeat(start[verts].ravel(), count)
        offset = np.arange(len(owner)) - np.repeat(np.cumsum(count) - count, count)
        cand = ring[first + offset]
        a, b, c = (np.take(corner, cand, axis=0) for corner in self._corners)
        q, bary = closest_on_triangles(np.take(p, owner, axis=0), a, b, c)
        d2 = np.sum((q - np.take(p, owner, axis=0)) ** 2, axis=1)
        order = np.lexsort((cand, d2, owner))  # nearest first; ties: the lowest triangle
        best = order[np.flatnonzero(np.r_[True, np.diff(owner[order]) != 0])]
        return q[best], cand[best], bary[best]
