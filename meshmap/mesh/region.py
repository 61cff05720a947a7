"""The disk-like region of a mesh to flatten: the whole mesh, or a geodesic disk.

:func:`select_region` takes the whole mesh when it is a topological disk (one part, one
boundary loop, Euler characteristic 1) and no radius is given; else the geodesic disk of a
radius around a centre. The disk is the faces whose three vertices are within the radius of
the centre (fast marching from the centre's point of its face), the part of them joined to the
centre's face across edges. Where its boundary touches itself at a vertex, the faces at that
vertex are trimmed (and the trim noted); a disk with holes or handles is refused with the
radius below which it is a disk.

Distances are computed over the faces within a ball a quarter larger than the radius (a
geodesic disk lies inside the Euclidean ball of its radius, so the rest of the mesh cannot
change them) and kept with the mesh per centre: calling again with a radius up to that reuses
them, and a larger one computes them over a ball half as large again.
"""

from __future__ import annotations

from collections import OrderedDict

import numpy as np
from numpy.typing import ArrayLike

from meshmap.errors import ParameterError
from meshmap.mesh import topology
from meshmap.mesh.data import Array, Index, Mesh, Region
from meshmap.mesh.geodesic import Distances, _as_point, cache, closest_point, edge_figures
from meshmap.mesh.parts import CLOSED, TUBE, default_centre, refuse_non_disk
from meshmap.mesh.parts import parts as mesh_parts
from meshmap.mesh.repair import plural, point_text
from meshmap.numerics import extent

__all__ = ["CLOSED", "TUBE", "select_region"]

#: Distance fields kept per mesh (one per centre).
KEEP_CENTRES = 4
#: Ball radius of the distance computation, over the region's radius: first, and when a
#: larger radius comes for a centre already seen (a growing region).
BALL = 1.25
BALL_GROWN = 1.5
#: Rounds of trimming the faces where the region's boundary touches itself.
TRIM_ROUNDS = 8
#: Radii tried, as fractions of the one asked for, for the message of a region that is no disk.
HINT_STEPS = 16


def select_region(mesh: Mesh, center: ArrayLike | None = None,
                  radius: float | None = None) -> Region:
    """The region of ``mesh`` to flatten.

    Parameters
    ----------
    mesh : Mesh
        A manifold mesh (as :func:`meshmap.mesh.io.read_mesh` gives).
    center : (3,) array_like, optional
        A world point, projected onto the mesh (its closest point). Default: the geodesic
        centre of the part chosen (:func:`meshmap.mesh.geodesic.geodesic_centre`).
    radius : float, optional
        Geodesic radius of the region around the centre. Default: the whole part, which must
        then be a topological disk.

    Returns
    -------
    Region
        ``notes`` say the choices made: the part kept when the mesh has several (the one
        holding ``center``, else the largest by area), where the centre was projected from,
        the default centre, faces trimmed.

    Raises
    ------
    ParameterError
        A bad ``center`` or ``radius``; no ``radius`` for a part that is not a disk (closed,
        a tube, holes, handles: the message says which); a radius smaller than the faces at
        the centre; a geodesic disk with holes or handles (the message gives the radius
        below which it is a disk).
    InputError
        A mesh with a non-manifold edge.
    """
    if radius is not None:
        if isinstance(radius, bool) or not isinstance(radius, (int, float, np.floating)) \
                or not (np.isfinite(radius) and radius > 0):
            raise ParameterError(f"radius must be a finite number > 0, got {radius!r}")
        radius = float(radius)
    point = None if center is None else _as_point(center, "center")
    notes: list[str] = []
    if point is not None:
        face, bary, foot, gap = closest_point(mesh.vertices, mesh.faces, point,
                                              edge_figures(mesh)[1])
        if gap > 1e-9 * _size(mesh):
            notes.append(f"centre {point_text(point)} projected onto the mesh at"
                         f" {point_text(foot)}, {gap:.4g} away")
        if radius is not None:
            return _geodesic_disk(mesh, face, bary, foot, radius, notes)
    parts = mesh_parts(mesh)
    if point is None:
        part = int(np.argmax(parts.area))
        if parts.count > 1:
            rest = parts.area.sum() - parts.area[part]
            notes.append(f"kept the largest of {parts.count:,} parts (area {parts.area[part]:.6g});"
                         f" left out {plural(parts.count - 1, 'other part')} (area {rest:.6g})")
    else:
        part = int(parts.labels[face])
        if parts.count > 1:
            notes.append(f"kept the part holding the centre; left out "
                         f"{plural(parts.count - 1, 'other part')}")
    if radius is None:
        refuse_non_disk(parts, part)
    if point is None:
        face, bary, far, exact = default_centre(mesh, parts, part)
        foot = bary @ mesh.vertices[mesh.faces[face]]
        how = "" if exact else ", approximate: its farthest point may not be the nearest"
        notes.append(f"centre: the mesh's geodesic centre, the vertex at {point_text(foot)} whose"
                     f" farthest point is nearest ({far:.4g} away{how})")
    if radius is not None:
        return _geodesic_disk(mesh, face, bary, foot, radius, notes)
    faces = np.flatnonzero(parts.labels == part)
    return _region(mesh, faces, face, bary, foot, None, notes)


def _size(mesh: Mesh) -> float:
    """The diagonal of the mesh's bounding box."""
    store = cache(mesh)
    if "size" not in store:
        store["size"] = float(np.linalg.norm(extent(mesh.vertices)))
    return store["size"]


def _distances(mesh: Mesh, face: int, bary: Array, foot: Array, radius: float
               ) -> tuple[Index, Array]:
    """Candidate faces (global, sorted) and distances at every vertex (inf beyond them)."""
    store = cache(mesh).setdefault("disks", OrderedDict())
    key = (face, *np.round(bary, 12))
    longest = edge_figures(mesh)[1]
    old = store.get(key)
    if old is not None and radius + longest <= old[0]:
        store.move_to_end(key)
        return old[1], old[2]
    ball = (BALL_GROWN if old is not None else BALL) * radius + 2 * longest
    gap = mesh.vertices - foot
    inside = np.einsum("ij,ij->i", gap, gap) <= ball * ball
    faces = np.flatnonzero(inside[mesh.faces].any(axis=1))
    d = Distances(mesh.vertices, mesh.faces[faces])(int(np.searchsorted(faces, face)), bary)
    store[key] = (ball - longest, faces, d)
    while len(store) > KEEP_CENTRES:
        store.popitem(last=False)
    return faces, d


def _disk(mesh: Mesh, candidates: Index, d: Array, face: int,
          radius: float) -> tuple[Index, int, int, int, int]:
    """The faces of the disk of ``radius``: (faces, trimmed, loops, euler, pinches left)."""
    keep = candidates[(d[mesh.faces[candidates]] <= radius).all(axis=1)]
    trimmed = 0
    for round_ in range(TRIM_ROUNDS + 1):
        local = mesh.faces[keep]
        e = topology.edges(local, len(mesh.vertices))
        labels = topology.face_components(local, e)[1]
        joined = labels == labels[np.searchsorted(keep, face)]
        if not joined.all():
            keep, local = keep[joined], local[joined]
            e = topology.edges(local, len(mesh.vertices))
        ends = e.ends[e.boundary]
        pinch = np.flatnonzero(np.bincount(ends.ravel(), minlength=len(mesh.vertices)) > 2)
        if not len(pinch) or round_ == TRIM_ROUNDS:
            break
        at = np.isin(local, pinch).any(axis=1) & (keep != face)
        trimmed += int(np.count_nonzero(at))
        keep = keep[~at]
    loops = topology.boundary_loops(e, len(mesh.vertices))[0]
    return keep, trimmed, loops, topology.euler_characteristic(local, e), len(pinch)


def _geodesic_disk(mesh: Mesh, face: int, bary: Array, foot: Array, radius: float,
                   notes: list[str]) -> Region:
    candidates, d = _distances(mesh, face, bary, foot, radius)
    if not (d[mesh.faces[face]] <= radius).all():
        raise ParameterError(
            f"the radius {radius:g} is smaller than the mesh's faces at {point_text(foot)}"
            f" (the centre's face reaches {d[mesh.faces[face]].max():.4g} from it)")
    faces, trimmed, loops, euler, pinches = _disk(mesh, candidates, d, face, radius)
    if not (loops == 1 and euler == 1 and not pinches):
        raise ParameterError(_not_a_disk(mesh, candidates, d, face, radius, foot,
                                         loops, euler))
    if trimmed:
        notes.append(f"trimmed {plural(trimmed, 'face')} where the region's boundary touched"
                     " itself")
    return _region(mesh, faces, face, bary, foot, radius, notes)


def _not_a_disk(mesh: Mesh, candidates: Index, d: Array, face: int, radius: float,
                foot: Array, loops: int, euler: int) -> str:
    where = f"the region of radius {radius:g} around {point_text(foot)}"
    if loops == 0:
        what = "covers the whole closed surface"
    else:
        genus = max((2 - loops - euler) // 2, 0)
        parts = [plural(loops - 1, "hole")] if loops > 1 else []
        parts += [plural(genus, "handle")] if genus else []
        what = "has " + " and ".join(parts) if parts else "is not a disk"
    for k in range(HINT_STEPS - 1, 0, -1):
        r = radius * k / HINT_STEPS
        if not (d[mesh.faces[face]] <= r).all():
            break
        _, _, n_loops, chi, pinches = _disk(mesh, candidates, d, face, r)
        if n_loops == 1 and chi == 1 and not pinches:
            return f"{where} {what}; use a smaller --radius (it is a disk up to {r:.4g})"
    return f"{where} {what}; use a smaller --radius"


def _region(mesh: Mesh, faces: Index, face: int, bary: Array, foot: Array,
            radius: float | None, notes: list[str]) -> Region:
    used = topology.used_vertices(mesh.faces[faces], len(mesh.vertices))
    renumber = np.full(len(mesh.vertices), -1, dtype=np.int64)
    renumber[used] = np.arange(len(used))
    center = bary @ mesh.vertices[mesh.faces[face]]
    return Region(mesh, used, renumber[mesh.faces[faces]], center,
                  int(np.searchsorted(faces, face)), bary.copy(), radius, tuple(notes))
