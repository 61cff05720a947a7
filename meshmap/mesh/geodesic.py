"""Geodesic distances on a mesh, the closest point on it, and its geodesic centre.

Distances are computed by fast marching (potpourri3d's ``MeshFastMarchingDistanceSolver``)
from a point of a face (its barycentric coordinates), not from the nearest vertex: first-order
accurate, within about an edge length of the exact geodesic distance, with no matrix to
factorise (``docs/dependencies.md`` compares it with the heat method and exact geodesics).

A solver is built per connected part of a mesh and kept with the mesh (weakly: it goes when
the mesh does), so repeated calls on one mesh pay for it once.
"""

from __future__ import annotations

import weakref
from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike

from meshmap.errors import ParameterError
from meshmap.mesh import topology
from meshmap.mesh.data import Array, Index, Mesh, Region

#: Candidates checked at most by :func:`geodesic_centre` (each costs two distance solves).
CENTRE_ROUNDS = 4
#: Solvers and topology kept per mesh (or region), dropped with it.
_CACHE: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def cache(owner: object) -> dict:
    """The dictionary of things computed once for ``owner`` (a Mesh or a Region)."""
    try:
        return _CACHE[owner]
    except KeyError:
        _CACHE[owner] = store = {}
        return store


def edge_figures(mesh: Mesh) -> tuple[float, float]:
    """The mean and the longest edge length of the mesh's triangles (each interior edge counted
    twice in the mean), computed once per mesh."""
    store = cache(mesh)
    if "edge figures" not in store:
        squares = _edge_squares(mesh.vertices, mesh.faces)
        mean = float(sum(np.sqrt(s).sum() for s in squares)) / (3 * max(len(mesh.faces), 1))
        store["edge figures"] = (mean, float(np.sqrt(max(s.max(initial=0.0) for s in squares))))
    return store["edge figures"]


def longest_edge(vertices: Array, faces: Index) -> float:
    """The longest edge of the faces."""
    return float(np.sqrt(max(s.max(initial=0.0) for s in _edge_squares(vertices, faces))))


def _edge_squares(vertices: Array, faces: Index) -> list[Array]:
    """The squared lengths of the faces' three sides, one (f,) array a side."""
    a, b, c = (vertices[faces[:, k]] for k in range(3))
    return [np.einsum("ij,ij->i", d, d) for d in (b - a, c - b, a - c)]


def closest_point(vertices: Array, faces: Index, point: Array,
                  longest: float | None = None) -> tuple[int, Array, Array, float]:
    """The point of the faces closest to ``point``: face, barycentrics, position, distance.

    Only the faces with a corner within (nearest vertex distance + longest edge) of the
    point can hold the closest point; those are tested exactly.
    """
    from meshmap.mesh.closest import closest_on_triangles

    if longest is None:
        longest = longest_edge(vertices, faces)
    d = vertices - point
    dv2 = np.einsum("ij,ij->i", d, d)
    near = dv2[faces].min(axis=1)
    cand = np.flatnonzero(near <= (np.sqrt(near.min()) + longest) ** 2)
    corners = [vertices[faces[cand, k]] for k in range(3)]
    feet, barys = closest_on_triangles(np.repeat(point[None], len(cand), axis=0), *corners)
    dist = np.linalg.norm(feet - point, axis=1)
    best = int(np.argmin(dist))
    bary = np.clip(barys[best], 0.0, 1.0)
    bary /= bary.sum()
    return int(cand[best]), bary, feet[best], float(dist[best])


class Distances:
    """Fast marching on one connected part of a mesh, from points of its faces.

    Parameters
    ----------
    vertices, faces : arrays
        A manifold, consistently wound triangle mesh; ``faces`` may be any subset of a
        larger mesh's faces.

    Notes
    -----
    Fast marching updates a vertex from a triangle only when the triangle is acute enough;
    across obtuse triangles it falls back to paths along edges, and on a regular grid cut
    along its long diagonals that overestimates distances by up to a fifth in some
    directions (measured: ``benchmarks/bench_mesh_region.py``). The solver therefore runs on
    a copy of the faces with edges flipped towards a Delaunay triangulation
    (:func:`meshmap.mesh.topology.delaunay_flips`: only between faces bending by at most 30
    degrees), on the same vertices. Non-manifold vertices are split and unreferenced ones
    left out first (potpourri3d refuses both).
    """

    def __init__(self, vertices: Array, faces: Index) -> None:
        import potpourri3d as pp3d

        self.n = len(vertices)
        used = topology.used_vertices(faces, self.n)
        renumber = np.full(self.n, -1, dtype=np.int64)
        renumber[used] = np.arange(len(used))
        local = renumber[faces]
        e = topology.edges(local, len(used))
        local, origin, _ = topology.split_fans(local, e, len(used))
        self.vertex = used[origin]  # the caller's vertex of each solver vertex
        self.points = vertices[self.vertex]
        self.given = local
        flipped, _ = topology.delaunay_flips(self.points, local)
        try:
            self.solver = pp3d.MeshFastMarchingDistanceSolver(self.points, flipped)
            self.faces = flipped
        except RuntimeError:  # pragma: no cover - flips that met: march on the faces given
            self.solver = pp3d.MeshFastMarchingDistanceSolver(self.points, local)
            self.faces = local

    def __call__(self, face: int, bary: Array) -> Array:
        """(n,) distances from the point of face ``face`` (a row of the faces given) with
        barycentrics ``bary``; inf for vertices not reached."""
        face, bary = self._source(int(face), np.asarray(bary, dtype=np.float64))
        d = np.asarray(self.solver.compute_distance([[(face, [float(b) for b in bary])]]))
        out = np.full(self.n, np.inf)
        np.minimum.at(out, self.vertex, d)
        return out

    def _source(self, face: int, bary: Array) -> tuple[int, Array]:
        """The source as a face of the flipped faces and its barycentrics."""
        corners = self.given[face]
        if np.array_equal(self.faces[face], corners):
            return face, bary
        if np.count_nonzero(bary) == 1:  # a vertex: any face of it
            v = corners[np.flatnonzero(bary)[0]]
            row, k = np.argwhere(self.faces == v)[0]
            one = np.zeros(3)
            one[k] = 1.0
            return int(row), one
        near = np.flatnonzero(np.isin(self.faces, corners).any(axis=1))
        f, b, _, _ = closest_point(self.points, self.faces[near], bary @ self.points[corners])
        return int(near[f]), b


def part_distances(owner: Mesh | Region, vertices: Array, faces: Index,
                   labels: Index, part: int) -> Distances:
    """The solver of one part (faces with ``labels == part``), kept with ``owner``."""
    store = cache(owner).setdefault("distances", {})
    if part not in store:
        store[part] = (Distances(vertices, faces[labels == part]),
                       np.flatnonzero(labels == part))
    return store[part][0]


def _as_point(point: ArrayLike, name: str = "point") -> Array:
    try:
        p = np.asarray(point, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        p = np.empty(0)
    if p.shape != (3,) or not np.isfinite(p).all():
        raise ParameterError(f"{name} must be three finite numbers x, y, z, got {point!r}")
    return p


def geodesic_distance(mesh_or_region: Mesh | Region, point: ArrayLike) -> Array:
    """Geodesic distances from a point (projected onto the surface) to every vertex.

    Parameters
    ----------
    mesh_or_region : Mesh or Region
        The surface; a region's distances stay inside it.
    point : (3,) array_like
        A world point; its closest point on the surface is the source.

    Returns
    -------
    (n,) float
        Distances at ``mesh.vertices`` (or at ``region.vertices``, in their order), by fast
        marching (within about an edge length of the exact ones); inf on the parts of the
        mesh the point's part does not reach.
    """
    p = _as_point(point)
    if isinstance(mesh_or_region, Region):
        vertices, faces = mesh_or_region.points, mesh_or_region.faces
    else:
        vertices, faces = mesh_or_region.vertices, mesh_or_region.faces
    store = cache(mesh_or_region)
    if "labels" not in store:
        store["labels"] = topology.face_components(faces, topology.edges(faces, len(vertices)))[1]
    labels = store["labels"]
    face, bary, _, _ = closest_point(vertices, faces, p)
    solve = part_distances(mesh_or_region, vertices, faces, labels, int(labels[face]))
    members = store["distances"][int(labels[face])][1]
    return solve(int(np.searchsorted(members, face)), bary)


def geodesic_centre(solve: Callable[[int], Array], start: int, tolerance: float,
                    rounds: int = CENTRE_ROUNDS) -> tuple[int, float, bool]:
    """An approximate geodesic centre of a connected mesh: the vertex whose largest geodesic
    distance to the rest (its eccentricity) is least.

    Parameters
    ----------
    solve : callable
        ``solve(vertex)`` -> (n,) distances from a vertex (inf where not reached).
    start : int
        A vertex to start from (one near the middle saves a round).
    tolerance : float
        Eccentricities this close count as equal (the distances' accuracy, an edge length).
    rounds : int
        Most checks of a candidate.

    Returns
    -------
    centre : int
    eccentricity : float
        Measured from the centre.
    exact : bool
        Whether the centre is, to ``tolerance``, the least eccentric vertex.

    Notes
    -----
    Distances from a few far vertices ``s_i`` bound every vertex's eccentricity from below,
    ``e(v) >= max_i d(s_i, v)``. The sources start as the vertex ``a`` farthest from
    ``start`` and the vertex ``b`` farthest from ``a``; the candidate is the vertex of least
    bound, and its own distances give its eccentricity. When that is within ``tolerance`` of
    its bound, no vertex can be less eccentric (each one's bound is at least the
    candidate's) and the search stops; else the vertex farthest from the candidate joins the
    sources. A disk or a rectangle stops at the first candidate (four solves), a hemisphere
    at the second (six); the search gives up after ``rounds`` candidates, keeping the least
    eccentric seen.
    """
    def far(d: Array) -> int:
        return int(np.argmax(np.where(np.isfinite(d), d, -1.0)))

    d_a = solve(far(solve(start)))
    bound = np.maximum(d_a, solve(far(d_a)))
    best, best_e = -1, np.inf
    for _ in range(rounds):
        centre = int(np.argmin(bound))
        d_c = solve(centre)
        far_c = far(d_c)
        e = float(d_c[far_c])
        if e < best_e:
            best, best_e = centre, e
        if e <= bound[centre] + tolerance:
            return centre, e, True
        bound = np.maximum(bound, solve(far_c))
    return best, best_e, False
