"""Tidying the faces of a reconstruction: what a mesh read from a file would keep or refuse,
a reconstruction may simply drop or fill.

* :func:`large_parts`: the parts of at least a fraction of the area (Poisson leaves specks
  where it is trimmed);
* :func:`unfolded`: of two faces that run through their shared edge the same way although
  both agree with the point normals (they overlap: ball pivoting folds a few), the smaller
  dropped;
* :func:`without_non_manifold`: faces on edges of three or more faces dropped;
* :func:`fill_small_holes`: holes of a few edges (where ball pivoting found no ball) closed
  by a fan of faces.
"""

from __future__ import annotations

import numpy as np

from meshmap.mesh import topology
from meshmap.mesh.data import Array, Index


def large_parts(vertices: Array, faces: Index, min_part: float) -> tuple[Index, int]:
    """The faces of the parts of at least ``min_part`` of the area; parts dropped."""
    if not len(faces):
        return faces, 0
    e = topology.edges(faces, len(vertices))
    count, labels = topology.face_components(faces, e)
    a, b, c = (vertices[faces[:, k]] for k in range(3))
    area = np.bincount(labels, np.linalg.norm(np.cross(b - a, c - a), axis=1), count)
    big = area >= min_part * area.sum()
    return faces[big[labels]], int(np.count_nonzero(~big))


def unfolded(vertices: Array, faces: Index, rounds: int = 4) -> tuple[Index, int]:
    """Faces wound along the point normals, less the smaller face of each pair that runs
    through its shared edge the same way (the two overlap)."""
    dropped = 0
    a, b, c = (vertices[faces[:, k]] for k in range(3))
    area = np.linalg.norm(np.cross(b - a, c - a), axis=1)
    for _ in range(rounds):
        e = topology.edges(faces, len(vertices))
        tail = faces.ravel()
        same = tail[e.pairs[:, 0]] == tail[e.pairs[:, 1]]
        if not same.any():
            break
        f1, f2 = e.pairs[same, 0] // 3, e.pairs[same, 1] // 3
        drop = np.unique(np.where(area[f1] < area[f2], f1, f2))
        keep = np.ones(len(faces), dtype=bool)
        keep[drop] = False
        faces, area, dropped = faces[keep], area[keep], dropped + len(drop)
    return faces, dropped


def without_non_manifold(faces: Index, n: int) -> tuple[Index, int]:
    """The faces, less those with an edge of three or more faces."""
    if not len(faces):
        return faces, 0
    e = topology.edges(faces, n)
    if not len(e.non_manifold):
        return faces, 0
    bad = (e.count[e.of_half] > 2).reshape(-1, 3).any(axis=1)
    return faces[~bad], int(np.count_nonzero(bad))


def fill_small_holes(vertices: Array, faces: Index,
                     max_edges: int) -> tuple[Array, Index, int]:
    """Close every hole of 3 to ``max_edges`` edges by a fan of faces about a new vertex at the
    mean of its vertices; returns the vertices, the faces and the holes filled.

    The mesh must be repaired (:func:`meshmap.mesh.repair.repair`: consistently wound, one
    fan a vertex), so that each boundary vertex starts one boundary edge. A loop is a hole
    when its part has a longer loop (a small part's own outline is not filled). A hole is
    left open when one of its new faces would face against the faces around it (a hole not
    star-shaped about its mean).
    """
    n = len(vertices)
    e = topology.edges(faces, n)
    half = np.flatnonzero(e.boundary[e.of_half])
    if not len(half):
        return vertices, faces, 0
    following = np.full(n, -1, dtype=np.int64)
    following[faces.ravel()[half]] = faces[:, [1, 2, 0]].ravel()[half]
    face_of = np.full(n, -1, dtype=np.int64)  # the face of each vertex's boundary edge
    face_of[faces.ravel()[half]] = half // 3
    count, loop, which = topology.boundary_loops(e, n)
    size = np.bincount(loop, minlength=count)
    first = np.full(count, n, dtype=np.int64)
    np.minimum.at(first, loop, e.ends[which].min(axis=1))
    edge_face = np.empty(len(e.count), dtype=np.int64)
    edge_face[e.of_half] = np.arange(3 * len(faces)) // 3
    part = topology.face_components(faces, e)[1][edge_face[which]]
    loop_part = np.empty(count, dtype=np.int64)
    loop_part[loop] = part
    longest = np.zeros(int(part.max()) + 1, dtype=np.int64)
    np.maximum.at(longest, loop_part, size)
    holes = np.flatnonzero((size >= 3) & (size <= max_edges) & (size < longest[loop_part]))
    if not len(holes):
        return vertices, faces, 0
    a, b, c = (vertices[faces[:, k]] for k in range(3))
    normal = np.cross(b - a, c - a)
    new_v, new_f, filled = [], [], 0
    for k in np.unique(size[holes]):
        rows = np.empty((np.count_nonzero(size[holes] == k), k), dtype=np.int64)
        rows[:, 0] = first[holes[size[holes] == k]]
        for j in range(1, k):  # along the boundary, the way its faces run
            rows[:, j] = following[rows[:, j - 1]]
        centre = vertices[rows].mean(axis=1)
        around = normal[face_of[rows]].sum(axis=1)
        nxt = np.roll(rows, -1, axis=1)
        # the fan (centre, next, this) runs each boundary edge backwards
        fan_n = np.cross(vertices[nxt] - centre[:, None], vertices[rows] - centre[:, None])
        good = (np.einsum("hkj,hj->hk", fan_n, around) > 0).all(axis=1)
        ids = n + sum(len(x) for x in new_v) + np.arange(np.count_nonzero(good))
        new_v.append(centre[good])
        new_f.append(np.stack([np.repeat(ids[:, None], k, axis=1), nxt[good], rows[good]],
                              axis=2).reshape(-1, 3))
        filled += int(np.count_nonzero(good))
    if not filled:
        return vertices, faces, 0
    return np.vstack([vertices, *new_v]), np.vstack([faces, *new_f]), filled
