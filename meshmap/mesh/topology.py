"""Edges, components, boundary loops and vertex fans of a triangle mesh, vectorised.

Half-edge ``3 f + k`` of face ``f`` runs from corner ``k`` to corner ``(k + 1) % 3``; corner
``3 f + k`` is vertex ``faces[f, k]`` seen from face ``f``. Everything here is a few sorts and
one :func:`scipy.sparse.csgraph.connected_components` call, so a mesh of a million faces takes
well under a second.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

Index = NDArray[np.int64]


@dataclass(frozen=True, eq=False)
class Edges:
    """The edges of a triangle mesh and the half-edges along them.

    Attributes
    ----------
    ends : (e, 2) int
        The two vertices of each edge, smaller index first.
    of_half : (3 f,) int
        The edge of each half-edge.
    count : (e,) int
        Faces along each edge: 1 on the boundary, 2 inside, 3 or more non-manifold.
    pairs : (p, 2) int
        The two half-edges of each edge with exactly two faces.
    """

    ends: Index
    of_half: Index
    count: Index
    pairs: Index

    @property
    def boundary(self) -> NDArray[np.bool_]:
        """(e,) True for the edges of one face."""
        return self.count == 1

    @property
    def non_manifold(self) -> Index:
        """Indices of the edges shared by three or more faces."""
        return np.flatnonzero(self.count > 2)


def used_vertices(faces: Index, n_vertices: int) -> Index:
    """The vertices the faces use, sorted."""
    return np.flatnonzero(np.bincount(faces.ravel(), minlength=n_vertices))


def half_edges(faces: Index) -> tuple[Index, Index]:
    """(3 f,) tail and head vertex of every half-edge."""
    return faces.ravel(), faces[:, [1, 2, 0]].ravel()


def edges(faces: Index, n_vertices: int) -> Edges:
    """The edges of ``faces`` (vertices numbered below ``n_vertices``)."""
    tail, head = half_edges(faces)
    key = np.minimum(tail, head) * np.int64(n_vertices) + np.maximum(tail, head)
    # one stable sort gives the distinct edges, each half-edge's edge and, in order, the
    # half-edges of each edge (a mesh's faces come mostly in order, which timsort exploits)
    order = np.argsort(key, kind="stable")
    ordered = key[order]
    starts = np.flatnonzero(np.concatenate([[True], ordered[1:] != ordered[:-1]]))
    keys = ordered[starts]
    count = np.diff(np.append(starts, len(key)))
    of_half = np.empty(len(key), dtype=np.int64)
    of_half[order] = np.repeat(np.arange(len(keys)), count)
    ends = np.stack([keys // n_vertices, keys % n_vertices], axis=1)
    two = np.flatnonzero(count == 2)
    pairs = np.stack([order[starts[two]], order[starts[two] + 1]], axis=1)
    return Edges(ends, of_half, count, pairs)


def _components(n: int, a: Index, b: Index) -> tuple[int, Index]:
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    graph = coo_matrix((np.ones(len(a), dtype=np.int8), (a, b)), shape=(n, n))
    count, labels = connected_components(graph, directed=False)
    return int(count), labels.astype(np.int64)


def face_components(faces: Index, e: Edges) -> tuple[int, Index]:
    """Components of faces joined across edges of two faces: their count and a label a face.

    Faces meeting only at a vertex, or along a non-manifold edge, are not joined.
    """
    return _components(len(faces), e.pairs[:, 0] // 3, e.pairs[:, 1] // 3)


def boundary_loops(e: Edges, n_vertices: int) -> tuple[int, Index, Index]:
    """Loops of boundary edges: their count, the loop of each boundary edge, and those edges.

    On a manifold mesh every boundary vertex has two boundary edges and the loops are the
    components of the boundary edges; a vertex with more (where fans meet) joins loops.
    """
    which = np.flatnonzero(e.boundary)
    if not len(which):
        return 0, np.empty(0, np.int64), which
    ends = e.ends[which]
    used, local = np.unique(ends, return_inverse=True)
    local = local.reshape(-1, 2)
    count, labels = _components(len(used), local[:, 0], local[:, 1])
    return count, labels[local[:, 0]], which


def corner_fans(faces: Index, e: Edges) -> tuple[int, Index]:
    """Fans of faces around each vertex: their count, and the fan of each corner.

    Two corners of one vertex are in one fan when their faces are joined, around that
    vertex, across edges of two faces. A vertex of a manifold mesh has one fan; a vertex
    where separate fans meet (two cones touching at their tips) has several.
    """
    f1, k1 = np.divmod(e.pairs[:, 0], 3)
    f2, k2 = np.divmod(e.pairs[:, 1], 3)
    tail1, head1 = 3 * f1 + k1, 3 * f1 + (k1 + 1) % 3
    tail2, head2 = 3 * f2 + k2, 3 * f2 + (k2 + 1) % 3
    same = faces.ravel()[tail1] == faces.ravel()[tail2]  # the faces run along it the same way
    a = np.concatenate([tail1, head1])
    b = np.concatenate([np.where(same, tail2, head2), np.where(same, head2, tail2)])
    return _components(3 * len(faces), a, b)


def split_fans(faces: Index, e: Edges, n_vertices: int) -> tuple[Index, Index, int]:
    """One vertex per fan: new faces, the original vertex of each new vertex, vertices split.

    A vertex keeps its index for its first fan (in corner order); each further fan gets a
    new vertex numbered from ``n_vertices`` on. Unreferenced vertices keep their index.
    """
    count, fan = corner_fans(faces, e)
    corner_vertex = faces.ravel()
    if count == np.count_nonzero(np.bincount(corner_vertex, minlength=n_vertices)):
        return faces.reshape(-1, 3).copy(), np.arange(n_vertices), 0  # one fan a vertex
    first = np.unique(fan, return_index=True)[1]  # the first corner of each fan
    vertex_of_fan = corner_vertex[first]
    order = np.argsort(first, kind="stable")  # fans in order of their first corner
    seen = np.zeros(n_vertices, dtype=bool)
    new_index = np.empty(count, dtype=np.int64)
    # the first fan of each vertex (in corner order) keeps the vertex's index
    firsts = np.unique(vertex_of_fan[order], return_index=True)[1]
    keep = np.zeros(count, dtype=bool)
    keep[order[firsts]] = True
    new_index[keep] = vertex_of_fan[keep]
    extra = np.flatnonzero(~keep)
    extra = extra[np.argsort(first[extra], kind="stable")]
    new_index[extra] = n_vertices + np.arange(len(extra))
    seen[vertex_of_fan[extra]] = True
    origin = np.concatenate([np.arange(n_vertices), vertex_of_fan[extra]])
    return new_index[fan].reshape(-1, 3), origin, int(np.count_nonzero(seen))


def euler_characteristic(faces: Index, e: Edges) -> int:
    """``V - E + F`` over the vertices the faces use."""
    return len(used_vertices(faces, int(faces.max()) + 1)) - len(e.count) + len(faces)


def orientation(faces: Index, e: Edges) -> tuple[Index, NDArray[np.bool_], NDArray[np.bool_]]:
    """How to wind every face consistently with its neighbours.

    Returns
    -------
    labels : (f,) int
        The face component of each face (:func:`face_components`).
    flip : (f,) bool
        Faces to reverse so that, in each component, every edge of two faces is run through
        in opposite directions by them; of the two consistent windings of a component the
        one that reverses fewer faces.
    orientable : (components,) bool
        False for a component with no consistent winding (a Moebius strip): ``flip`` is
        meaningless there.

    Notes
    -----
    The faces and their two windings are the nodes of a double cover: a face and a neighbour
    wound consistently are joined as (kept, kept) and (reversed, reversed), inconsistently as
    (kept, reversed). A component is orientable when a face's two windings fall in separate
    components of the cover; a face is then reversed when its kept winding is not in the
    cover component of its component's first face.
    """
    n = len(faces)
    f1, f2 = e.pairs[:, 0] // 3, e.pairs[:, 1] // 3
    tail = faces.ravel()
    same = tail[e.pairs[:, 0]] == tail[e.pairs[:, 1]]
    a = np.concatenate([f1, f1 + n])
    b = np.concatenate([np.where(same, f2 + n, f2), np.where(same, f2, f2 + n)])
    _, cover = _components(2 * n, a, b)
    # a face component is the pair of cover components of its faces' two windings (one
    # component when it is not orientable): named by the smaller
    _, labels = np.unique(np.minimum(cover[:n], cover[n:]), return_inverse=True)
    labels = labels.reshape(-1).astype(np.int64)
    count = int(labels.max()) + 1 if n else 0
    orientable = np.ones(count, dtype=bool)
    orientable[labels[cover[:n] == cover[n:]]] = False
    root = np.full(count, n, dtype=np.int64)
    np.minimum.at(root, labels, np.arange(n))
    flip = cover[:n] != cover[root[labels]]
    flipped = np.bincount(labels, weights=flip, minlength=count)
    size = np.bincount(labels, minlength=count)
    flip ^= (2 * flipped > size)[labels]
    return labels, flip, orientable


def _cross(x: NDArray[np.float64], y: NDArray[np.float64]) -> NDArray[np.float64]:
    return np.stack([x[:, 1] * y[:, 2] - x[:, 2] * y[:, 1], x[:, 2] * y[:, 0] - x[:, 0] * y[:, 2],
                     x[:, 0] * y[:, 1] - x[:, 1] * y[:, 0]], axis=1)


def corner_angles(vertices: NDArray[np.float64], faces: Index
                  ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(f, 3) angle at each corner, and (f, 3) face normals (twice the area long)."""
    p = [vertices[faces[:, k]] for k in range(3)]
    normal = _cross(p[1] - p[0], p[2] - p[0])
    twice = np.sqrt(np.einsum("ij,ij->i", normal, normal))
    angles = np.empty((len(faces), 3))
    for k in range(3):
        x, y = p[(k + 1) % 3] - p[k], p[(k + 2) % 3] - p[k]
        angles[:, k] = np.arctan2(twice, np.einsum("ij,ij->i", x, y))
    return angles, normal


def delaunay_flips(vertices: NDArray[np.float64], faces: Index, *, max_bend: float = 30.0,
                   rounds: int = 3) -> tuple[Index, int]:
    """Faces with edges flipped towards a Delaunay triangulation, and the flips made.

    An edge of two faces is flipped when the angles facing it sum to more than 180 degrees,
    the two faces bend by at most ``max_bend`` degrees across it (the flip cuts a corner of
    at most that angle), their quadrilateral is convex there, and the new edge is not
    already an edge. Each round flips, of the candidates, each one that is the worst of both
    its faces' (no face in two flips); a regular grid cut along its long diagonals is done in
    one round, and ``rounds`` rounds are made at most. The vertices stay; the surface moves
    by the quadrilaterals' bend, for a smooth fine mesh a fraction of its chordal error.
    Faces must be consistently wound.
    """
    faces = faces.copy()
    n = len(vertices)
    cos_bend = np.cos(np.radians(max_bend))
    flips = 0
    for _ in range(rounds):
        e = edges(faces, n)
        angles, normal = corner_angles(vertices, faces)
        f1, k1 = np.divmod(e.pairs[:, 0], 3)
        f2, k2 = np.divmod(e.pairs[:, 1], 3)
        u, w = faces[f1, k1], faces[f1, (k1 + 1) % 3]
        a, b = faces[f1, (k1 + 2) % 3], faces[f2, (k2 + 2) % 3]
        ok = (faces[f2, k2] == w) & (a != b)  # wound consistently: f2 runs w -> u
        excess = angles[f1, (k1 + 2) % 3] + angles[f2, (k2 + 2) % 3] - np.pi
        n1, n2 = normal[f1], normal[f2]
        bend = np.einsum("ij,ij->i", n1, n2) >= cos_bend * np.sqrt(
            np.einsum("ij,ij->i", n1, n1) * np.einsum("ij,ij->i", n2, n2))
        # the angles of the quadrilateral at u and at w, each the sum of two faces' corners
        convex = (angles[f1, k1] + angles[f2, (k2 + 1) % 3] < np.pi) & \
            (angles[f1, (k1 + 1) % 3] + angles[f2, k2] < np.pi)
        cand = np.flatnonzero(ok & (excess > 1e-9) & bend & convex)
        if len(cand):
            key = np.minimum(a[cand], b[cand]) * np.int64(n) + np.maximum(a[cand], b[cand])
            have = e.ends[:, 0] * np.int64(n) + e.ends[:, 1]
            at = np.minimum(np.searchsorted(have, key), len(have) - 1)
            cand = cand[have[at] != key]
        if not len(cand):
            break
        # a candidate flips when it is the worst (ties: the later) of both its faces' ones
        order = cand[np.lexsort((cand, excess[cand]))]
        rank = np.empty(len(e.pairs), dtype=np.int64)
        rank[order] = np.arange(len(order))
        score = np.full(len(faces), -1, dtype=np.int64)
        np.maximum.at(score, f1[order], rank[order])
        np.maximum.at(score, f2[order], rank[order])
        go = order[(score[f1[order]] == rank[order]) & (score[f2[order]] == rank[order])]
        faces[f1[go]] = np.stack([a[go], u[go], b[go]], axis=1)
        faces[f2[go]] = np.stack([b[go], w[go], a[go]], axis=1)
        flips += len(go)
        if len(go) == len(cand):  # no candidate waited for a neighbour
            break
    return faces, flips
