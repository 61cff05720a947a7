"""The geodesic log map of a mesh region, by the affine heat method (adaptive variant).

The log map from a source vertex gives each vertex geodesic polar coordinates as flat
``(u, v)``: ``|(u, v)|`` is the geodesic distance from the source and the angle is the
direction in which the geodesic leaves it. It is computed as the adaptive variant of the affine
heat method (Soliman and Sharp; geometry-central's ``AffineAdaptive``) does:

1. **a parallel section** ``X``: the source's unit tangent vector spread by short-time heat flow
   of the connection Laplacian (the vector heat method), normalised at every vertex;
2. **the affine heat flow** of the homogeneous origin ``(0, 0, 1)`` at the source, with the
   connection that moves a point by the edge vector. In the frames ``X`` trivialises, that
   connection turns nothing and only translates, so the flow splits into one real system
   solved three times: ``(M + tL) h = delta_source`` for the homogeneous coordinate and
   ``(M + tL) z = t sum_j w_ij tau_ij h_j`` for the flat position (``tau_ij`` the edge from
   ``j`` to ``i`` in ``X``'s frame at ``i``), and the log map is ``z / h``.

The discrete choices: ``L`` the cotangent Laplacian (weights ``w_ij``), ``M`` the
barycentric vertex areas, ``t`` the mean edge length squared; each vertex's tangent frame from
its area-weighted normal and the world axis most across it; an edge seen from a vertex is its
projection on the vertex's tangent plane, rescaled to the edge's length; and the transport
along an edge is the rotation that takes the edge's direction seen from one end to its
direction seen from the other.

Why here and not potpourri3d's ``compute_log_map(v, "AffineAdaptive")``: that builds and
factors a general ``3m x 3m`` system with Eigen's sparse LU on every call; the split above
needs one real and one complex ``m x m`` factorisation. Measured (``docs/dependencies.md``,
``tests/test_mesh_logmap.py``): 6.4 times faster on 25k faces (0.16 s against 1.0 s), and on a
half cylinder the map is the exact unrolling to 0.003 mean edge lengths where potpourri3d's
misplaces boundary vertices by 0.75.
"""

from __future__ import annotations

import numpy as np

from meshmap.mesh import topology
from meshmap.mesh.data import Array, Index


def log_map(points: Array, faces: Index, source: int) -> Array:
    """(m, 2) geodesic polar coordinates of every vertex from vertex ``source``.

    Parameters
    ----------
    points : (m, 3) float
        Vertex positions.
    faces : (k, 3) int
        Triangles of a manifold, consistently wound mesh without degenerate faces, every
        vertex used.
    source : int
        The vertex at the origin.

    Returns
    -------
    (m, 2) float
        The log map, its angle measured from the source's tangent frame. Where an edge lies
        along its vertex's normal (no direction in the tangent plane) it is not finite, or
        SuperLU raises RuntimeError; :func:`meshmap.mesh.parametrize.parametrize` refuses the
        map either way.

    Examples
    --------
    On a plane the log map is the plane itself, up to a rotation about the source:

    >>> xy = np.array([[0, 0], [1, 0], [0, 1], [-1, 0], [0, -1], [1, 1]], dtype=float)
    >>> f = np.array([[0, 1, 5], [0, 5, 2], [0, 2, 3], [0, 3, 4], [0, 4, 1]])
    >>> uv = log_map(np.column_stack([xy, np.zeros(6)]), f, 0)
    >>> np.round(np.hypot(*uv.T), 12).tolist()
    [0.0, 1.0, 1.0, 1.0, 1.0, 1.414213562373]
    """
    from scipy.sparse import csc_matrix
    from scipy.sparse.linalg import splu

    p = np.ascontiguousarray(points, dtype=np.float64)
    f = np.ascontiguousarray(faces, dtype=np.int64)
    m = len(p)
    tail, head, weight = _cotan_edges(p, f)
    normal = np.cross(p[f[:, 1]] - p[f[:, 0]], p[f[:, 2]] - p[f[:, 0]])  # twice the area
    mass = np.bincount(f.ravel(), weights=np.repeat(np.linalg.norm(normal, axis=1) / 6, 3),
                       minlength=m)
    b1, b2 = _frames(p, f, normal)

    edge = p[head] - p[tail]
    length = np.linalg.norm(edge, axis=1)
    step = float(np.mean(length)) ** 2
    with np.errstate(divide="ignore", invalid="ignore"):
        seen_tail = _seen(edge, b1[tail], b2[tail], length)  # tail -> head, in tail's frame
        seen_head = _seen(edge, b1[head], b2[head], length)  # tail -> head, in head's frame
        turn = seen_tail / seen_head  # the rotation from head's frame to tail's

    rows = np.concatenate([tail, head, np.arange(m)])
    cols = np.concatenate([head, tail, np.arange(m)])
    diagonal = mass + step * np.bincount(np.concatenate([tail, head]),
                                         weights=np.concatenate([weight, weight]), minlength=m)
    off = -step * weight
    solver = splu(csc_matrix((np.concatenate([off, off, diagonal]), (rows, cols)), shape=(m, m)),
                  permc_spec="MMD_AT_PLUS_A", options={"SymmetricMode": True})
    connection = csc_matrix((np.concatenate([off * turn, off * np.conj(turn),
                                             diagonal.astype(complex)]), (rows, cols)),
                            shape=(m, m))
    delta = np.zeros(m)
    delta[source] = 1.0
    with np.errstate(divide="ignore", invalid="ignore"):
        spread = splu(connection, permc_spec="MMD_AT_PLUS_A",
                      options={"SymmetricMode": True}).solve(delta.astype(complex))
        section = spread / np.abs(spread)
        hom = solver.solve(delta)
        # tau: the edge from head to tail seen in X's frame at tail, and the reverse at head
        at = np.concatenate([tail, head])
        push = np.concatenate([weight * (-seen_tail / section[tail]) * hom[head],
                               weight * (seen_head / section[head]) * hom[tail]])
        shift_re = step * np.bincount(at, weights=push.real, minlength=m)
        shift_im = step * np.bincount(at, weights=push.imag, minlength=m)
        log = (solver.solve(shift_re) + 1j * solver.solve(shift_im)) / hom
    log[source] = 0.0
    return np.column_stack([log.real, log.imag])


def _cotan_edges(p: Array, f: Index) -> tuple[Index, Index, Array]:
    """Each undirected edge once (tail < head) and its cotangent weight,
    ``(cot alpha + cot beta) / 2`` over the angles opposite it (one on the boundary)."""
    corner = [p[f[:, k]] for k in range(3)]
    cot = np.empty((len(f), 3))  # at each corner
    for k in range(3):
        u, v = corner[(k + 1) % 3] - corner[k], corner[(k + 2) % 3] - corner[k]
        cot[:, k] = np.einsum("ij,ij->i", u, v) / np.linalg.norm(np.cross(u, v), axis=1)
    e = topology.edges(f, len(p))
    # half-edge 3 f + k runs from corner k to corner k + 1: the corner opposite is k + 2
    weight = 0.5 * np.bincount(e.of_half, weights=cot[:, [2, 0, 1]].ravel(),
                               minlength=len(e.ends))
    return e.ends[:, 0], e.ends[:, 1], weight


def _frames(p: Array, f: Index, normal: Array) -> tuple[Array, Array]:
    """Each vertex's tangent frame ``(b1, b2)``: its area-weighted normal ``n``, ``b1`` the
    world axis most across ``n`` projected on the tangent plane, ``b2 = n x b1``."""
    m = len(p)
    n = np.column_stack([np.bincount(f.ravel(), weights=np.repeat(normal[:, k], 3),
                                     minlength=m) for k in range(3)])
    n /= np.linalg.norm(n, axis=1)[:, None]
    axis = np.eye(3)[np.argmin(np.abs(n), axis=1)]
    b1 = axis - np.einsum("ij,ij->i", axis, n)[:, None] * n
    b1 /= np.linalg.norm(b1, axis=1)[:, None]
    return b1, np.cross(n, b1)


def _seen(edge: Array, b1: Array, b2: Array, length: Array) -> np.ndarray:
    """(e,) complex: ``edge`` projected on the frames' planes, as ``x + iy`` in ``(b1, b2)``,
    rescaled to ``length``."""
    z = np.einsum("ij,ij->i", edge, b1) + 1j * np.einsum("ij,ij->i", edge, b2)
    return z * (length / np.abs(z))
