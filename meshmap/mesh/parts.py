"""The connected parts of a mesh, their topology, and the geodesic centre of one.

A part is a set of faces joined across edges of two faces. For each: its area, its boundary
loops and its Euler characteristic, so that :func:`meshmap.mesh.region.select_region` can say
whether it is a disk (one loop, Euler characteristic 1), closed (no loop), a tube (two loops,
Euler characteristic 0), or has holes and handles. Computed once a mesh and kept with it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from meshmap.errors import InputError, ParameterError
from meshmap.mesh import topology
from meshmap.mesh.data import Array, Index, Mesh
from meshmap.mesh.geodesic import cache, edge_figures, geodesic_centre, part_distances
from meshmap.mesh.repair import plural, point_text

CLOSED = "a closed surface (no boundary) needs a region: give --radius (and --center)"
TUBE = ("a tube (two boundary loops) needs a cut or a region: give --radius (and --center)"
        " for a disk on it")


@dataclass(frozen=True)
class Parts:
    """The connected parts of a mesh: a label a face, and per part area, loops, Euler."""

    count: int
    labels: Index
    area: Array
    loops: Index
    euler: Index


def parts(mesh: Mesh) -> Parts:
    store = cache(mesh)
    if "parts" in store:
        return store["parts"]
    faces, n = mesh.faces, len(mesh.vertices)
    e = topology.edges(faces, n)
    bad = e.non_manifold
    if len(bad):
        a, b = e.ends[bad[0]]
        raise InputError(f"{mesh.source} has a non-manifold edge between vertices at"
                         f" {point_text(mesh.vertices[a])} and {point_text(mesh.vertices[b])}")
    count, labels = topology.face_components(faces, e)
    a, b, c = (mesh.vertices[faces[:, k]] for k in range(3))
    area = np.bincount(labels, weights=0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1),
                       minlength=count)
    edge_face = np.empty(len(e.count), dtype=np.int64)
    edge_face[e.of_half] = np.arange(3 * len(faces)) // 3
    edge_part = labels[edge_face]
    n_loops, loop, which = topology.boundary_loops(e, n)
    loops = np.zeros(count, dtype=np.int64)
    if n_loops:
        first = np.unique(loop, return_index=True)[1]
        np.add.at(loops, edge_part[which[first]], 1)
    vertex_part = np.unique(faces.ravel() * np.int64(count) + np.repeat(labels, 3))
    euler = (np.bincount(vertex_part % count, minlength=count)
             - np.bincount(edge_part, minlength=count) + np.bincount(labels, minlength=count))
    store["parts"] = Parts(count, labels, area, loops, euler)
    return store["parts"]


def refuse_non_disk(parts: Parts, part: int) -> None:
    loops, euler = int(parts.loops[part]), int(parts.euler[part])
    if loops == 1 and euler == 1:
        return
    if loops == 0:
        raise ParameterError(CLOSED)
    if loops == 2 and euler == 0:
        raise ParameterError(TUBE)
    genus = (2 - loops - euler) // 2
    shape = f"{plural(loops, 'boundary loop')}" + (f" and {plural(genus, 'handle')}"
                                                    if genus else "")
    raise ParameterError(f"the mesh is not a disk ({shape}): give --radius (and --center) for"
                         " a disk on it")


def default_centre(mesh: Mesh, parts: Parts, part: int) -> tuple[int, Array, float, bool]:
    """The part's geodesic centre: face, barycentrics, eccentricity, whether exact."""
    faces = mesh.faces
    solve = part_distances(mesh, mesh.vertices, faces, parts.labels, part)
    members = cache(mesh)["distances"][part][1]
    corner_face = np.empty(len(mesh.vertices), dtype=np.int64)
    corner_k = np.empty(len(mesh.vertices), dtype=np.int64)
    local = faces[members]
    corner_face[local.ravel()[::-1]] = np.repeat(np.arange(len(members)), 3)[::-1]
    corner_k[local.ravel()[::-1]] = np.tile(np.arange(3), len(members))[::-1]

    def from_vertex(v: int) -> Array:
        bary = np.zeros(3)
        bary[corner_k[v]] = 1.0
        return solve(int(corner_face[v]), bary)

    used = np.unique(local)
    a, b, c = (mesh.vertices[local[:, k]] for k in range(3))
    w = np.linalg.norm(np.cross(b - a, c - a), axis=1)
    centroid = ((a + b + c) * w[:, None]).sum(axis=0) / (3 * w.sum())
    start = int(used[np.argmin(np.linalg.norm(mesh.vertices[used] - centroid, axis=1))])
    centre, e, exact = geodesic_centre(from_vertex, start, edge_figures(mesh)[1])
    bary = np.zeros(3)
    bary[corner_k[centre]] = 1.0
    return int(members[corner_face[centre]]), bary, e, exact
