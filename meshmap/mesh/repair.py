"""The safe repairs of a triangle mesh, each reported in one line, and what cannot be repaired.

In order (each step sees the result of the ones before):

1. **merge duplicate vertices**: vertices at exactly the same position become one (an STL
   file repeats every corner of every triangle, so its faces share no vertex until merged);
2. **drop degenerate faces**: a face using one vertex twice, or of zero area (twice its area
   at most ``1e-12`` times its longest edge squared: three vertices on a line);
3. **drop duplicate faces**: faces on the same three vertices, in either winding (the first
   kept);
4. **non-manifold edges** (an edge of three or more faces) cannot be repaired safely:
   :class:`~meshmap.errors.InputError` naming the first one's vertices, and how many more;
5. **split non-manifold vertices**: a vertex where separate fans of faces meet (two cones
   touching at their tips) becomes one vertex per fan, at the same place;
6. **drop unreferenced vertices**;
7. **fix the winding**: in each connected part, faces are reversed so that neighbours run
   through their shared edge in opposite directions, reversing the fewer faces of the two
   ways; a part with no consistent winding (a Moebius strip) is an error;
8. **orient closed parts outward**: a part without boundary whose enclosed volume comes out
   negative has all its faces reversed, so that its normals point out of it.

Positions are never moved; vertices referenced by faces must be finite.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from meshmap.errors import InputError, ParameterError
from meshmap.mesh import topology
from meshmap.mesh.data import Array, Index, Mesh

#: A face is degenerate when twice its area is at most this times its longest edge squared.
DEGENERATE = 1e-12


def plural(n: int, noun: str, many: str | None = None) -> str:
    """``1 face``, ``1,204 faces``."""
    return f"{n:,} {noun if n == 1 else many or noun + 's'}"


def point_text(p: ArrayLike) -> str:
    """``(1.5, -2, 3.25e+04)``: a position in a message."""
    return "(" + ", ".join(f"{float(x):.6g}" for x in np.asarray(p).reshape(3)) + ")"


def check_unit(unit: object) -> float:
    """``unit`` as a finite float > 0, or :class:`ParameterError`."""
    try:
        value = float(unit)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise ParameterError(f"unit must be a number > 0, got {unit!r}") from None
    if isinstance(unit, bool) or not (np.isfinite(value) and value > 0):
        raise ParameterError(f"unit must be a finite number > 0, got {unit!r}")
    return value


def make_mesh(vertices: ArrayLike, faces: ArrayLike, *, source: str = "a mesh made in memory",
              sha256: str | None = None, unit: float = 1.0, label: str | None = None,
              repairs: tuple[str, ...] = (), merge: bool = True) -> Mesh:
    """A :class:`Mesh` from vertices and triangles, safely repaired (module doc), scaled.

    Parameters
    ----------
    vertices : (n, 3) array_like
        Positions, in the units of the source.
    faces : (f, 3) array_like of int
        Triangles indexing ``vertices``.
    source, sha256 : str
        Stored in the mesh.
    unit : float
        Factor applied to the positions after the repairs (finite, > 0).
    label : str, optional
        How messages name the mesh (default: ``source``).
    repairs : tuple of str
        Lines to put before those of the repairs made here (a reconstruction's choices).
    merge : bool
        Merge vertices at one position (step 1); False for faces whose vertices were split
        on purpose (a repaired mesh's non-manifold vertices, kept apart).

    Returns
    -------
    Mesh

    Raises
    ------
    InputError
        No faces, a face index outside the vertices, a non-finite vertex used by a face, no
        face left after dropping degenerate ones, a non-manifold edge, a non-orientable part.
    ParameterError
        A bad ``unit``.

    Examples
    --------
    >>> m = make_mesh([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 1, 0]], [[0, 1, 2], [0, 1, 3]])
    >>> m.faces.tolist(), m.repairs
    ([[0, 1, 2]], ('merged 1 duplicate vertex', 'dropped 1 duplicate face'))
    """
    unit = check_unit(unit)
    label = label or source
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces)
    if v.ndim != 2 or v.shape[1] != 3:
        raise InputError(f"{label}: vertices must be (n, 3), got shape {v.shape}")
    if f.size == 0:
        raise InputError(f"{label} has no faces")
    if f.ndim != 2 or f.shape[1] != 3 or f.dtype.kind not in "iu":
        raise InputError(f"{label}: faces must be (f, 3) integers, got {f.dtype} {f.shape}")
    f = f.astype(np.int64)
    if f.min() < 0 or f.max() >= len(v):
        bad = int(f.max() if f.max() >= len(v) else f.min())
        raise InputError(f"{label} has a face using vertex {bad}, but the vertices are"
                         f" numbered 0 to {len(v) - 1}")
    v, f, done = repair(v, f, label, merge=merge)
    if unit != 1.0:
        v = v * unit
    return Mesh(np.ascontiguousarray(v), np.ascontiguousarray(f), source, sha256, unit,
                tuple(repairs) + done)


def repair(vertices: Array, faces: Index, label: str,
           merge: bool = True) -> tuple[Array, Index, tuple[str, ...]]:
    """The steps of the module doc on valid arrays: repaired vertices, faces, report lines
    (step 1 only with ``merge``)."""
    done: list[str] = []
    used = topology.used_vertices(faces, len(vertices))
    bad = used[~np.isfinite(vertices[used]).all(axis=1)]
    if len(bad):
        raise InputError(f"{label} has {plural(len(bad), 'vertex', 'vertices')} with NaN or"
                         f" infinite coordinates used by faces (the first is vertex {bad[0]})")
    vertices, faces, merged = _merge_vertices(vertices, faces) if merge else (vertices, faces, 0)
    if merged:
        done.append(f"merged {plural(merged, 'duplicate vertex', 'duplicate vertices')}")
    keep = ~_degenerate(vertices, faces)
    if not keep.all():
        gone = int(np.count_nonzero(~keep))
        if not keep.any():
            raise InputError(f"{label} has no faces left: all {gone:,} are degenerate"
                             " (zero area)")
        faces = faces[keep]
        done.append(f"dropped {plural(gone, 'degenerate face')} (zero area)")
    first = _first_of_duplicates(faces)
    if len(first) < len(faces):
        done.append(f"dropped {plural(len(faces) - len(first), 'duplicate face')}")
        faces = faces[first]
    e = topology.edges(faces, len(vertices))
    _refuse_non_manifold(vertices, e, label)
    faces, origin, split = topology.split_fans(faces, e, len(vertices))
    if split:
        vertices = vertices[origin]
        done.append(f"split {plural(split, 'non-manifold vertex', 'non-manifold vertices')}"
                    " (separate fans of faces meeting at one point) into one vertex a fan")
        e = topology.edges(faces, len(vertices))
    used = topology.used_vertices(faces, len(vertices))
    if len(used) < len(vertices):
        gone = plural(len(vertices) - len(used), "unreferenced vertex", "unreferenced vertices")
        done.append(f"dropped {gone}")
        renumber = np.full(len(vertices), -1, dtype=np.int64)
        renumber[used] = np.arange(len(used))
        vertices, faces = vertices[used], renumber[faces]
        e = topology.edges(faces, len(vertices))
    faces, lines = _orient(vertices, faces, e, label)
    return vertices, faces, tuple(done + lines)


#: Odd multipliers of the coordinates' bits in the hash that tells distinct positions apart.
_HASH = (np.uint64(0x9E3779B97F4A7C15), np.uint64(0xC2B2AE3D27D4EB4F),
         np.uint64(0x165667B19E3779F9))


def _maybe_duplicates(v: Array) -> bool:
    """False when no two rows of ``v`` (its -0.0 made 0.0) are one position, by one sort of a
    hash of their bits: only rows of equal hashes (few, where any) are compared as a whole,
    and rows with NaN among those answer True (the full sort decides). A mesh with shared
    vertices, the usual case, is answered several times faster than by sorting on the three
    coordinates."""
    bits = np.ascontiguousarray(v).view(np.uint64)
    with np.errstate(over="ignore"):
        h = (bits[:, 0] * _HASH[0]) ^ (bits[:, 1] * _HASH[1]) ^ (bits[:, 2] * _HASH[2])
    order = np.argsort(h)
    hs = h[order]
    equal = hs[1:] == hs[:-1]
    if not equal.any():
        return False
    run = np.zeros(len(v), dtype=bool)  # rows whose hash another row shares
    run[:-1] |= equal
    run[1:] |= equal
    rows = v[order[run]]
    return not np.all(np.isfinite(rows)) or len(np.unique(rows, axis=0)) < len(rows)


def _merge_vertices(vertices: Array, faces: Index) -> tuple[Array, Index, int]:
    """Vertices at one position made one, in order of first appearance; the count merged."""
    v = vertices + 0.0  # -0.0 and 0.0 are one position
    if not _maybe_duplicates(v):
        return vertices, faces, 0
    order = np.lexsort((v[:, 2], v[:, 1], v[:, 0]))
    s = v[order]
    new = np.ones(len(s), dtype=bool)
    new[1:] = (s[1:] != s[:-1]).any(axis=1)
    if new.all():
        return vertices, faces, 0
    group = np.cumsum(new) - 1
    first = np.full(int(group[-1]) + 1, len(v), dtype=np.int64)
    np.minimum.at(first, group, order)  # each position's first vertex in the file
    keep = np.sort(first)
    rank = np.empty(len(v), dtype=np.int64)
    rank[keep] = np.arange(len(keep))
    target = np.empty(len(v), dtype=np.int64)
    target[order] = rank[first[group]]
    return vertices[keep], target[faces], len(v) - len(keep)


def _degenerate(vertices: Array, faces: Index) -> np.ndarray:
    a, b, c = (vertices[faces[:, k]] for k in range(3))
    repeated = (faces[:, 0] == faces[:, 1]) | (faces[:, 1] == faces[:, 2]) | \
        (faces[:, 0] == faces[:, 2])
    ab, bc, ca = b - a, c - b, a - c
    twice_area = np.sqrt(sum((ab[:, i] * ca[:, j] - ab[:, j] * ca[:, i]) ** 2
                             for i, j in ((1, 2), (2, 0), (0, 1))))
    longest = np.maximum(np.maximum(np.einsum("ij,ij->i", ab, ab), np.einsum("ij,ij->i", bc, bc)),
                         np.einsum("ij,ij->i", ca, ca))
    return repeated | (twice_area <= DEGENERATE * longest)


def _first_of_duplicates(faces: Index) -> Index:
    """Indices (sorted) of the faces kept: the first of each set of three vertices."""
    a, b, c = faces[:, 0], faces[:, 1], faces[:, 2]
    lo = np.minimum(np.minimum(a, b), c)
    hi = np.maximum(np.maximum(a, b), c)
    mid = a + b + c - lo - hi
    n = int(hi.max()) + 1
    # faces in order of their sorted triple, stably (a set's first face in the file first):
    # one int64 key where it fits, else three
    if n < 1 << 21:
        key = (lo * n + mid) * n + hi
        order = np.argsort(key, kind="stable")
        k = key[order]
        first = np.r_[True, k[1:] != k[:-1]]
    else:
        order = np.lexsort((hi, mid, lo))
        t = np.stack([lo[order], mid[order], hi[order]], axis=1)
        first = np.r_[True, (t[1:] != t[:-1]).any(axis=1)]
    keep = np.zeros(len(faces), dtype=bool)
    keep[order[first]] = True
    return np.flatnonzero(keep)


def _refuse_non_manifold(vertices: Array, e: topology.Edges, label: str) -> None:
    bad = e.non_manifold
    if not len(bad):
        return
    a, b = e.ends[bad[0]]
    more = f" (and {len(bad) - 1:,} more)" if len(bad) > 1 else ""
    raise InputError(
        f"{label} has a non-manifold edge ({e.count[bad[0]]} faces on it) between vertices at"
        f" {point_text(vertices[a])} and {point_text(vertices[b])}{more}; meshmap flattens"
        " manifold meshes only: remove the extra faces")


def _orient(vertices: Array, faces: Index, e: topology.Edges,
            label: str) -> tuple[Index, list[str]]:
    """Consistent winding, and closed parts outward (module doc, steps 7 and 8)."""
    lines = []
    labels, flip, orientable = topology.orientation(faces, e)
    if not orientable.all():
        where = faces[np.flatnonzero(~orientable[labels])[0]]
        raise InputError(f"{label} is not orientable (a Moebius strip: no winding of its faces"
                         f" is consistent) near {point_text(vertices[where[0]])}")
    if flip.any():
        faces = np.where(flip[:, None], faces[:, ::-1], faces)
        lines.append(f"fixed the winding of {plural(int(np.count_nonzero(flip)), 'face')}")
    count = len(orientable)
    open_part = np.zeros(count, dtype=bool)
    open_part[labels[np.flatnonzero(e.boundary[e.of_half]) // 3]] = True
    if open_part.all():
        return faces, lines
    # six times the signed volume of each closed part, about a point of the part
    ref = np.zeros((count, 3))
    ref[labels] = vertices[faces[:, 0]]
    a, b, c = (vertices[faces[:, k]] - ref[labels] for k in range(3))
    volume = np.bincount(labels, weights=np.einsum("ij,ij->i", a, np.cross(b, c)),
                         minlength=count)
    inside_out = ~open_part & (volume < 0)
    if inside_out.any():
        turn = inside_out[labels]
        faces = np.where(turn[:, None], faces[:, ::-1], faces)
        n, parts = int(np.count_nonzero(turn)), int(np.count_nonzero(inside_out))
        what = "a closed part so that its" if parts == 1 else f"{parts} closed parts so that their"
        lines.append(f"reversed the {plural(n, 'face')} of {what} normals point outward")
    return faces, lines
