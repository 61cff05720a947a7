"""The vertices and faces of STL, OFF and OBJ meshes.

A mesh with fewer vertices than a fit needs is sampled on its faces too
(:func:`_mesh_points`).
"""

from __future__ import annotations

import contextlib
import itertools
import logging
import os
import re
import warnings
from collections.abc import Iterator
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from meshmap.errors import InputError
from meshmap.fitting.readers._common import (
    _DIGITS,
    _POINT_BYTES,
    _TEXT_VALUE_BYTES,
    Array,
    _bytes,
    _starts_with,
    _trailing,
    _truncated,
    _Where,
)
from meshmap.tables import (
    _is_number,
    _read_text,
    _rows,
    _show,
)

if TYPE_CHECKING:
    import trimesh


# --------------------------------------------------------------------------------------------
# meshes
# --------------------------------------------------------------------------------------------


def _mesh_points(
    vertices: Array, faces: NDArray[np.int64] | None, min_points: int, seed: int
) -> tuple[Array, _Where]:
    """The vertices, plus ``min_points`` area-weighted surface samples for a small mesh."""
    n = len(vertices)

    def where(i: int) -> str:
        return f"vertex {i}" if i < n else "a surface sample"

    if faces is None or len(faces) == 0 or n >= min_points or min_points == 0:
        return vertices, where
    faces = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    ok = np.isfinite(vertices).all(axis=1)
    faces = faces[ok[faces].all(axis=1)]
    if len(faces) == 0:
        return vertices, where
    import trimesh

    with _quiet_trimesh():
        mesh = trimesh.Trimesh(vertices=vertices, faces=faces, process=False, validate=False)
        if not 0 < mesh.area < np.inf:  # no area, or too large for float64
            return vertices, where
        samples, _ = trimesh.sample.sample_surface(mesh, min_points, seed=seed)
    return np.vstack([vertices, np.asarray(samples, dtype=np.float64)]), where


def _check_faces(label: str, faces: NDArray[np.int64], n: int, base: int = 0) -> NDArray[np.int64]:
    """``faces`` as ``(F, 3)`` int64, or :class:`InputError` for an index outside the vertices.

    ``base``: the number of the first vertex in the file's own numbering (1 for OBJ).
    """
    faces = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    if len(faces) and (faces.min() < 0 or faces.max() >= n):
        bad = faces.max() if faces.max() >= n else faces.min()
        raise InputError(
            f"{label} has a face using vertex {bad + base}, but the vertices are numbered"
            f" {base} to {n - 1 + base}"
        )
    return faces


@contextlib.contextmanager
def _quiet_trimesh() -> Iterator[None]:
    """trimesh at work on a user's file, its log records and NumPy's warnings kept quiet.

    trimesh logs a traceback when one way of reading a file fails before another works, and
    NumPy warns of the infinities and NaN of a bad file's numbers; what trimesh returns is
    checked here, and non-finite points are dropped with one warning of meshmap's own.
    """
    log = logging.getLogger("trimesh")
    level = log.level
    log.setLevel(logging.CRITICAL + 1)
    try:
        with np.errstate(all="ignore"), warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            yield
    finally:
        log.setLevel(level)


def _trimesh_load(
    path: str | os.PathLike[str], label: str, file_type: str, hint: str = ""
) -> trimesh.Trimesh:
    """``trimesh.load`` of a mesh, its errors as :class:`InputError`."""
    import trimesh

    try:
        with _quiet_trimesh():
            return trimesh.load(os.fspath(path), file_type=file_type, force="mesh", process=False)
    except Exception as err:  # noqa: BLE001 - trimesh raises many kinds on bad files
        msg = " ".join(str(err).split()) or type(err).__name__
        article = "a" if file_type == "ply" else "an"
        raise InputError(
            f"{label} cannot be read as {article} {file_type.upper()} mesh ({hint}{msg[:120]})"
        ) from None


def _stl_mesh(path: str | os.PathLike[str], label: str) -> tuple[Array, NDArray[np.int64]]:
    """The merged vertices and the triangles of an STL file."""
    _stl_check(path, label)
    mesh = _trimesh_load(path, label, "stl")
    corners = np.asarray(mesh.vertices, dtype=np.float64)
    faces = np.asarray(mesh.faces, dtype=np.int64)
    if len(faces) == 0:
        raise InputError(f"{label} has no triangles")
    uniq, first, inverse = np.unique(corners, axis=0, return_index=True, return_inverse=True)
    order = np.argsort(first, kind="stable")  # unique vertices in order of first appearance
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    return np.ascontiguousarray(uniq[order]), rank[inverse.reshape(-1)][faces]


def _stl_check(path: str | os.PathLike[str], label: str) -> int | None:
    """Refuse a file that is neither a complete binary STL nor an ASCII STL with its end.

    Returns the triangle count of a binary STL, None for an ASCII one.
    """
    size = os.path.getsize(path)
    with open(path, "rb") as f:
        head = f.read(84)
    tris = int(np.frombuffer(head[80:84], dtype="<u4")[0]) if size >= 84 else -1
    if size != 84 + 50 * tris:  # not a complete binary STL
        if not head.lstrip().lower().startswith(b"solid"):
            if size < 84:
                raise InputError(
                    f"{label} is not an STL file (too short for binary STL, and ASCII STL"
                    f" starts with 'solid'; it starts with {_starts_with(head)})"
                )
            raise InputError(
                f"{label} is not an STL file, or is truncated: as binary STL its header says"
                f" {tris} triangles ({84 + 50 * tris} bytes), the file has {size} bytes; and it"
                f" does not start with 'solid' as ASCII STL does"
            )
        with open(path, "rb") as f:
            f.seek(max(size - 4096, 0))
            tail = f.read()
        if b"endsolid" not in tail.lower():
            raise InputError(f"{label} is truncated: the ASCII STL has no 'endsolid' line")
        return None
    return tris


def _off_mesh(path: str | os.PathLike[str], label: str) -> tuple[Array, NDArray[np.int64]]:
    """The vertices and triangles of an OFF file.

    The header is read here (:func:`_off_counts`) before trimesh reads the file (trimesh
    ignores what follows the counted lines).
    """
    nv, _ = _off_counts(path, label)
    mesh = _trimesh_load(path, label, "off")
    vertices = np.asarray(mesh.vertices, dtype=np.float64)
    if len(vertices) != nv:  # pragma: no cover - the lines were counted
        raise _truncated(label, nv, "vertices", len(vertices))
    return vertices, np.asarray(mesh.faces, dtype=np.int64)


def _off_counts(path: str | os.PathLike[str], label: str) -> tuple[int, int]:
    """The vertex and face counts of an OFF file, checked against it.

    The magic line, then the counts, which the file must hold exactly: one non-blank line
    (``#`` comments removed) a vertex or a face.
    """
    with open(path, "rb") as f:
        head = f.read(4096)
    first = next((ln for ln in head.replace(b"\r", b"\n").split(b"\n")
                  if ln.split(b"#", 1)[0].strip()), b"")  # fmt: skip
    if not re.match(rb"^[ \t]*[A-Z]*OFF\b", first):
        raise InputError(f"{label} is not an OFF file (no 'OFF' magic line; it starts with"
                         f" {_starts_with(head)})")  # fmt: skip
    text = _read_text(path, label)
    rows = _rows(text)
    lineno, magic = next(rows)
    counts = magic[magic.index("OFF") + 3 :].split()
    if counts[:1] == ["BINARY"]:
        raise InputError(f"{label} is a binary OFF file; meshmap reads ASCII OFF")
    if not counts:
        lineno, line = next(rows, (lineno, ""))
        counts = line.split()
    if len(counts) < 2 or not all(_DIGITS.fullmatch(c) for c in counts[:2]):
        raise InputError(
            f"{label}: line {lineno}: expected the OFF vertex and face counts (two whole"
            f" numbers), got {_show(' '.join(counts))}"
        )
    nv, nf = int(counts[0]), int(counts[1])
    if nv == 0:
        raise InputError(f"{label} has no vertices")
    lines = sum(1 for _ in rows)
    says = f"its header says {nv} vertices and {nf} faces"
    if lines < nv + nf:
        # a vertex takes at least "0 0 0\n", a face "0\n"
        need, size = _TEXT_VALUE_BYTES * (3 * nv + nf), os.path.getsize(path)
        note = (
            f"; they take at least {_bytes(need)} as text, the file has {_bytes(size)}, and"
            f" reading them would take {_bytes(nv * _POINT_BYTES)} of memory"
        ) if need > size else ""  # fmt: skip
        raise InputError(
            f"{label}: is it truncated? {says}, one line each, and the file holds {lines}"
            f" lines after the counts{note}"
        )
    if lines > nv + nf:
        raise _trailing(label, f"{nv} vertices and {nf} faces", nv + nf, lines,
                        "non-blank lines")  # fmt: skip
    return nv, nf


_OBJ_V = re.compile(r"^[ \t]*v[ \t]+(.*)", re.MULTILINE)
_OBJ_F = re.compile(r"^[ \t]*f[ \t]+([^\n#]*)", re.MULTILINE)


def _obj_points(
    path: str | os.PathLike[str], label: str, min_points: int, seed: int
) -> tuple[Array, _Where]:
    """Vertices (``v`` lines) of an OBJ file, with surface samples for a small mesh.

    Read here rather than with trimesh, which drops vertices no face uses and needs Pillow for
    files with texture coordinates.
    """
    text = _read_text(path, label)
    vertices = _obj_vertices(text, label)
    n = len(vertices)
    faces = _obj_faces(text, label, n) if n < min_points else None

    def where(k: int) -> str:
        return f"line {_obj_vertex_line(text, k)}" if k < n else "a surface sample"

    points, _ = _mesh_points(vertices, faces, min_points, seed)
    return points, where


def _obj_vertex_line(text: str, k: int) -> int:
    """The line of the ``k``-th vertex of an OBJ text (error paths)."""
    m = next(itertools.islice(_OBJ_V.finditer(text), k, None))
    return text.count("\n", 0, m.start()) + 1


def _obj_vertices(text: str, label: str) -> Array:
    """The ``v`` lines of an OBJ text, as ``(n, 3)`` floats (further numbers ignored)."""
    rows = _OBJ_V.findall(text)
    if not rows:
        first = next(_rows(text), (0, ""))[1]
        raise InputError(
            f"{label} has no vertices ('v x y z' lines); it starts with {_show(first)}"
        )

    def line_of(k: int) -> int:
        return _obj_vertex_line(text, k)

    try:
        vertices = np.loadtxt(rows, dtype=np.float64, comments="#", usecols=(0, 1, 2), ndmin=2)
    except ValueError:
        vertices = None
    if vertices is None or len(vertices) != len(rows):
        for k, row in enumerate(rows):
            cells = row.split("#", 1)[0].split()
            if len(cells) < 3:
                raise InputError(
                    f"{label}: line {line_of(k)}: a vertex needs x, y and z, got"
                    f" {_show(('v ' + row).strip())}"
                )
            for name, cell in zip("xyz", cells):
                if not _is_number(cell):
                    raise InputError(
                        f"{label}: line {line_of(k)}: {_show(cell)} is not a number (column {name})"
                    )
        raise InputError(f"{label}: its vertices cannot be parsed")  # pragma: no cover
    return vertices


def _obj_faces(text: str, label: str, n: int) -> NDArray[np.int64]:
    """The ``f`` lines of an OBJ file as triangles (polygons fanned), 0-based.

    OBJ numbers the vertices from 1; a negative number counts back from the last vertex
    above the face (-1 is that vertex). Any other number is refused, with its line, before it
    becomes a NumPy integer.
    """
    v_starts = np.array([m.start() for m in _OBJ_V.finditer(text)])
    tris: list[list[int]] = []
    for m in _OBJ_F.finditer(text):

        def lineno(_m: re.Match[str] = m) -> int:
            return text.count("\n", 0, _m.start()) + 1

        try:
            idx = [int(tok.split("/", 1)[0]) for tok in m.group(1).split()]
        except ValueError:
            raise InputError(
                f"{label}: line {lineno()}: bad face {_show(m.group(0).strip())}"
            ) from None
        before = int(np.searchsorted(v_starts, m.start()))
        for i in idx:
            if not (0 < i <= n or -before <= i < 0):
                counted = f" and -1 to -{before} back from the face" if before else ""
                raise InputError(
                    f"{label}: line {lineno()}: a face using vertex {i}, but the vertices are"
                    f" numbered 1 to {n}{counted}"
                )
        idx = [i - 1 if i > 0 else before + i for i in idx]
        tris.extend([idx[0], idx[k], idx[k + 1]] for k in range(1, len(idx) - 1))
    return np.array(tris, dtype=np.int64).reshape(-1, 3)
