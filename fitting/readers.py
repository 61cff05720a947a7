"""Reading scanned point clouds and meshes for ``meshmap fit``.

:func:`load_points` reads the points of one scan file into an ``(N, 3)`` float64 array, choosing
the reader by the file's extension (any case) and checking that the content matches it;
:func:`point_count` reads just the count from the header of the formats that have one.

==========================  ===================================================================
extension                   read as
==========================  ===================================================================
``.ply``                    PLY, ASCII or binary (either byte order): the ``x, y, z`` of the
                            ``vertex`` element (any numeric type, other properties ignored);
                            read here with NumPy, binary files in chunks straight into the
                            output
``.pcd``                    PCD (PCL): ``ascii`` and ``binary`` read here with NumPy,
                            ``binary_compressed`` with Open3D
``.xyz``, ``.pts``, ``.txt``  text rows whose first three cells are ``x y z`` (extra columns such
``.csv``                    as intensity, colour or normals are ignored), separated by commas or
                            whitespace; as with :func:`meshmap.tables.read_points` the first row
                            may be a header naming ``x``, ``y`` and ``z`` (any order and case); a
                            ``.pts`` first line holding one integer (the point count) is skipped
``.stl``, ``.obj``, ``.off``  meshes: their vertices (the STL's repeated corners merged); STL
                            and OFF read with trimesh, OBJ here (every ``v`` line, used by a
                            face or not)
==========================  ===================================================================

**Meshes.** A file with faces (STL, OBJ, OFF, or a PLY with a non-empty ``face`` element) whose
vertex count is below ``min_points`` gives its vertices *followed by* ``min_points`` points
sampled on its surface, area-weighted (:func:`trimesh.sample.sample_surface` with ``seed``), so
a coarse CAD mesh still covers its surface densely enough to fit. Meshes with at least
``min_points`` vertices, and all point clouds, give just their vertices, in file order.

**Text.** The text formats, and the vertex rows of ASCII PLY and PCD files, are read by
:func:`meshmap.tables.load_table`, the reader of way points and patterns too: the same cells,
header, comments, messages, and NumPy's C parser for files of millions of rows.

Every problem is an :class:`~meshmap.errors.InputError` with a one-line message naming the
file: missing, a directory, unreadable, empty, truncated (fewer bytes or lines than the header
promises), mislabelled (a CSV named ``.ply``, binary data named ``.xyz``), a header without
``x``, ``y`` and ``z``, a cell that is not a number (with its line), no points. Rows with a NaN
or infinite coordinate are dropped with one :class:`UserWarning` that counts them.
"""

from __future__ import annotations

import itertools
import operator
import os
import re
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from meshmap.errors import InputError, ParameterError
from meshmap.tables import (
    _existing_file,
    _file_label,
    _is_number,
    _kind,
    _read_text,
    _rows,
    _show,
    drop_nonfinite,
    load_table,
)

if TYPE_CHECKING:
    import trimesh

Array = NDArray[np.float64]
Progress = Callable[[int, int], object]
#: Describes where row ``i`` of a reader's result comes from, for the warning about NaN rows.
_Where = Callable[[int], str]

__all__ = ["SUPPORTED_EXTENSIONS", "load_points", "point_count"]

#: The extensions :func:`load_points` reads (compared case-insensitively).
SUPPORTED_EXTENSIONS = (".ply", ".pcd", ".xyz", ".pts", ".txt", ".csv", ".stl", ".obj", ".off")
_TEXT_EXTENSIONS = (".xyz", ".pts", ".txt", ".csv")
#: What messages call the file: ``scan 'a.xyz' ...``.
_WHAT = "scan"
#: Rows converted per step of a binary read (the raw records of one chunk are the only
#: memory used beyond the output array).
CHUNK_ROWS = 1 << 20
#: Longest header (PLY, PCD) searched for its end.
_MAX_HEADER = 1 << 20

_PLY_TYPES = {
    "char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1",
    "short": "i2", "int16": "i2", "ushort": "u2", "uint16": "u2",
    "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
    "float": "f4", "float32": "f4", "double": "f8", "float64": "f8",
}  # fmt: skip
_PLY_FORMATS = {"ascii": "", "binary_little_endian": "<", "binary_big_endian": ">"}
_PCD_KEYWORDS = ("VERSION", "FIELDS", "SIZE", "TYPE", "COUNT", "WIDTH", "HEIGHT", "VIEWPOINT",
                 "POINTS", "DATA")  # fmt: skip


# --------------------------------------------------------------------------------------------
# public API
# --------------------------------------------------------------------------------------------


def load_points(
    path: str | os.PathLike[str],
    *,
    min_points: int = 5000,
    seed: int = 0,
    progress: Progress | None = None,
) -> Array:
    """Read the 3D points of a scan (point cloud or mesh file).

    The format comes from the extension (case-insensitive; see :data:`SUPPORTED_EXTENSIONS`
    and the module documentation) and the content is checked against it.

    * ``.ply``: the ``x, y, z`` properties of the ``vertex`` element, ASCII or binary (little
      or big endian), any numeric type, other properties (normals, colours, ...) ignored.
    * ``.pcd``: the ``x y z`` fields (``ascii``, ``binary`` or ``binary_compressed``).
    * ``.xyz``, ``.pts``, ``.txt``, ``.csv``: text rows, cells separated by commas or
      whitespace, ``#`` comments and blank lines skipped; the first three cells of a row are
      ``x y z`` and further cells are ignored, unless the first row is a header naming the
      columns ``x``, ``y`` and ``z`` (any order or case; a leading ``//`` is allowed). A
      ``.pts`` file may start with a line holding only the point count.
    * ``.stl``, ``.obj``, ``.off``: the mesh's vertices (an STL's repeated triangle corners
      merged into one vertex each, in order of first appearance).

    **Mesh rule.** When the file has faces (STL, OBJ, OFF, a PLY with a non-empty ``face``
    element) and fewer than ``min_points`` vertices, the result is the vertices followed by
    ``min_points`` points sampled uniformly by area on the surface (seeded by ``seed``, so the
    result is reproducible). Otherwise the result is the vertices (points) in file order.

    Parameters
    ----------
    path : str or path-like
        The scan file.
    min_points : int, default 5000
        Meshes with fewer vertices than this get ``min_points`` surface samples added; 0 never
        samples.
    seed : int, default 0
        Seed of the surface sampling.
    progress : callable, optional
        ``progress(done, total)``, called as the rows of a large binary PLY or PCD file (over
        :data:`CHUNK_ROWS` points) are converted, e.g. to draw a progress bar. Not called for
        small files or the other formats.

    Returns
    -------
    points : (N, 3) float64, C-contiguous
        The finite points, ``N >= 1``.

    Raises
    ------
    InputError
        With a one-line message naming the file: unknown extension, missing file, a
        directory, unreadable, empty, truncated, content that is not of the format the
        extension names, a header without ``x``, ``y`` and ``z``, a cell that is not a number,
        or no points left after dropping non-finite rows.
    ParameterError
        When ``min_points`` is negative.

    Warns
    -----
    UserWarning
        When points with NaN or infinite coordinates were dropped (one warning with the count
        dropped and the count left).

    Notes
    -----
    A binary PLY or PCD file is converted in chunks of :data:`CHUNK_ROWS` records into the
    preallocated result, so the memory used stays close to the size of the result (24 bytes a
    point) even for clouds of tens of millions of points. A PLY whose ``vertex`` element comes
    after an element with list properties is read with trimesh instead (slower, more memory).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> f = pathlib.Path(tempfile.mkdtemp()) / "scan.xyz"
    >>> _ = f.write_text("1 0 1 0.5\\n0.5 0.5 0.7071 0.2\\n")
    >>> load_points(f).tolist()
    [[1.0, 0.0, 1.0], [0.5, 0.5, 0.7071]]
    """
    min_points = operator.index(min_points)
    if min_points < 0:
        raise ParameterError(f"min_points must be 0 or more, got {min_points}")
    label = _label(path)
    ext = _extension(path, label)
    _check_file(path, label)
    if ext == ".ply":
        points, where = _ply_points(path, label, min_points, seed, progress)
    elif ext == ".pcd":
        points, where = _pcd_points(path, label, progress)
    elif ext in _TEXT_EXTENSIONS:
        points, where = _text_points(path, ext)
    elif ext == ".stl":
        points, where = _mesh_points(*_stl_mesh(path, label), min_points, seed)
    elif ext == ".obj":
        points, where = _obj_points(path, label, min_points, seed)
    else:  # .off
        points, where = _mesh_points(*_off_mesh(path, label), min_points, seed)
    return drop_nonfinite(points, label, where, noun="point", stacklevel=2)


def point_count(path: str | os.PathLike[str]) -> int | None:
    """The number of points a scan file's header declares, without reading the points.

    Parameters
    ----------
    path : str or path-like
        The scan file.

    Returns
    -------
    count : int or None
        The ``vertex`` element count of a PLY file or the ``POINTS`` of a PCD file; ``None``
        for the formats without such a header (text, STL, OBJ, OFF). :func:`load_points` may
        return fewer points (non-finite ones dropped) or more (a small mesh's surface samples).

    Raises
    ------
    InputError
        For the same file problems as :func:`load_points` that show in the header: unknown
        extension, missing file, a directory, empty, not a PLY/PCD file, a malformed header.
    """
    label = _label(path)
    ext = _extension(path, label)
    if ext not in (".ply", ".pcd"):
        return None
    _check_file(path, label)
    if ext == ".ply":
        header = _ply_header(path, label)
        return header.vertex(label).count
    return _pcd_header(path, label).points


# --------------------------------------------------------------------------------------------
# shared helpers
# --------------------------------------------------------------------------------------------


def _label(path: str | os.PathLike[str]) -> str:
    return _file_label(_WHAT, path)


def _extension(path: str | os.PathLike[str], label: str) -> str:
    ext = Path(os.fspath(path)).suffix.lower()
    if ext not in SUPPORTED_EXTENSIONS:
        what = f"extension {ext!r}" if ext else "no extension"
        raise InputError(
            f"{label} has {what}; supported scan formats: {', '.join(SUPPORTED_EXTENSIONS)}"
        )
    return ext


def _check_file(path: str | os.PathLike[str], label: str) -> None:
    """Missing, directory, unreadable or empty file -> :class:`InputError`."""
    p = _existing_file(path, label)
    try:
        with open(p, "rb") as f:
            first = f.read(1)
    except OSError as err:
        raise InputError(f"{label} cannot be read ({err.strerror or err})") from None
    if not first:
        raise InputError(f"{label} is empty (0 bytes)")


def _truncated(label: str, expected: int, unit: str, found: int, detail: str = "") -> InputError:
    return InputError(
        f"{label} is truncated: its header says {expected} {unit}, the file holds {found}{detail}"
    )


def _read_records(
    path: str | os.PathLike[str],
    label: str,
    *,
    offset: int,
    dtype: np.dtype,
    count: int,
    fields: tuple[str, str, str],
    unit: str,
    progress: Progress | None,
) -> Array:
    """Read ``count`` fixed-size binary records at ``offset`` into an ``(count, 3)`` array.

    The records are read and converted :data:`CHUNK_ROWS` at a time, so only one chunk of raw
    records exists beside the output.
    """
    size = os.path.getsize(path)
    have = max(size - offset, 0) // dtype.itemsize
    if have < count:
        raise _truncated(label, count, unit, have, f" ({dtype.itemsize} bytes each)")
    out = np.empty((count, 3), dtype=np.float64)
    report = progress is not None and count > CHUNK_ROWS
    if report:
        progress(0, count)
    with open(path, "rb") as f:
        f.seek(offset)
        for start in range(0, count, CHUNK_ROWS):
            stop = min(count, start + CHUNK_ROWS)
            block = np.fromfile(f, dtype=dtype, count=stop - start)
            if len(block) < stop - start:  # pragma: no cover - the file shrank while read
                raise _truncated(label, count, unit, start + len(block))
            for j, name in enumerate(fields):
                out[start:stop, j] = block[name]
            if report:
                progress(stop, count)
    return out


def _read_header_bytes(path: str | os.PathLike[str], end: re.Pattern[bytes]) -> tuple[bytes, int]:
    """The first bytes of the file up to the end of its header, and the header's length.

    Returns ``(data, -1)`` when no match of ``end`` is found within :data:`_MAX_HEADER` bytes
    (``data`` then holds what was read).
    """
    data = b""
    with open(path, "rb") as f:
        while len(data) < _MAX_HEADER:
            chunk = f.read(1 << 16)
            data += chunk
            m = end.search(data)
            if m and (m.end() < len(data) or not chunk or data.endswith(b"\n")):
                return data, m.end()
            if not chunk:
                break
    return data, -1


def _starts_with(data: bytes) -> str:
    """How a file starts, for a message about a file of the wrong kind."""
    head = data[:200]
    if b"\x00" in head:
        return "binary data"
    line = head.split(b"\n", 1)[0].rstrip(b"\r").decode("utf-8", errors="replace")
    return _show(line) + _kind(data)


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

    mesh = trimesh.Trimesh(vertices=vertices, faces=faces, process=False, validate=False)
    if not mesh.area > 0:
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


def _trimesh_load(
    path: str | os.PathLike[str], label: str, file_type: str, hint: str = ""
) -> trimesh.Trimesh:
    """``trimesh.load`` of a mesh, its errors as :class:`InputError`."""
    import trimesh

    try:
        return trimesh.load(os.fspath(path), file_type=file_type, force="mesh", process=False)
    except Exception as err:  # noqa: BLE001 - trimesh raises many kinds on bad files
        msg = " ".join(str(err).split()) or type(err).__name__
        article = "a" if file_type == "ply" else "an"
        raise InputError(
            f"{label} cannot be read as {article} {file_type.upper()} mesh ({hint}{msg[:120]})"
        ) from None


def _stl_mesh(path: str | os.PathLike[str], label: str) -> tuple[Array, NDArray[np.int64]]:
    """The merged vertices and the triangles of an STL file."""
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


def _off_mesh(path: str | os.PathLike[str], label: str) -> tuple[Array, NDArray[np.int64]]:
    """The vertices and triangles of an OFF file."""
    with open(path, "rb") as f:
        head = f.read(4096)
    lines = [ln.split(b"#", 1)[0].strip() for ln in head.replace(b"\r", b"\n").split(b"\n")]
    lines = [ln for ln in lines if ln]
    if not lines or not re.match(rb"^[A-Z]*OFF\b", lines[0]):
        raise InputError(f"{label} is not an OFF file (no 'OFF' magic line; it starts with"
                         f" {_starts_with(head)})")  # fmt: skip
    counts = lines[0][lines[0].index(b"OFF") + 3 :].split() or (
        lines[1].split() if len(lines) > 1 else []
    )
    try:
        nv = int(counts[0])
    except (IndexError, ValueError):
        raise InputError(f"{label}: the OFF header has no vertex and face counts") from None
    nf = counts[1].decode(errors="replace") if len(counts) > 1 else "?"
    hint = f"is it truncated? its header says {nv} vertices and {nf} faces; trimesh: "
    mesh = _trimesh_load(path, label, "off", hint)
    vertices = np.asarray(mesh.vertices, dtype=np.float64)
    if len(vertices) != nv:  # pragma: no cover - trimesh raises first
        raise _truncated(label, nv, "vertices", len(vertices))
    if nv == 0:
        raise InputError(f"{label} has no vertices")
    return vertices, np.asarray(mesh.faces, dtype=np.int64)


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
    rows = _OBJ_V.findall(text)
    if not rows:
        first = next(_rows(text), (0, ""))[1]
        raise InputError(
            f"{label} has no vertices ('v x y z' lines); it starts with {_show(first)}"
        )

    def line_of(k: int) -> int:  # the line of the k-th vertex (error paths)
        m = next(itertools.islice(_OBJ_V.finditer(text), k, None))
        return text.count("\n", 0, m.start()) + 1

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
    n = len(vertices)
    faces = _obj_faces(text, label, n) if n < min_points else None

    def where(k: int) -> str:
        return f"line {line_of(k)}" if k < n else "a surface sample"

    points, _ = _mesh_points(vertices, faces, min_points, seed)
    return points, where


def _obj_faces(text: str, label: str, n: int) -> NDArray[np.int64]:
    """The ``f`` lines of an OBJ file as triangles (polygons fanned), 0-based."""
    v_starts = np.array([m.start() for m in _OBJ_V.finditer(text)])
    tris: list[list[int]] = []
    for m in _OBJ_F.finditer(text):
        try:
            idx = [int(tok.split("/", 1)[0]) for tok in m.group(1).split()]
        except ValueError:
            lineno = text.count("\n", 0, m.start()) + 1
            raise InputError(
                f"{label}: line {lineno}: bad face {_show(m.group(0).strip())}"
            ) from None
        before = int(np.searchsorted(v_starts, m.start()))
        idx = [i - 1 if i > 0 else before + i for i in idx]
        tris.extend([idx[0], idx[k], idx[k + 1]] for k in range(1, len(idx) - 1))
    return _check_faces(label, np.array(tris, dtype=np.int64).reshape(-1, 3), n, base=1)


# --------------------------------------------------------------------------------------------
# PLY
# --------------------------------------------------------------------------------------------


@dataclass
class _PlyProperty:
    name: str
    dtype: str  # NumPy type code without byte order, e.g. "f4"; for a list, its item type
    count_dtype: str | None = None  # list properties: the type of the length


@dataclass
class _PlyElement:
    name: str
    count: int
    properties: list[_PlyProperty] = field(default_factory=list)

    @property
    def has_list(self) -> bool:
        return any(p.count_dtype is not None for p in self.properties)


@dataclass
class _PlyHeader:
    format: str  # a key of _PLY_FORMATS
    elements: list[_PlyElement]
    offset: int  # bytes before the data
    lines: int  # header lines (the data starts on line lines + 1)

    def vertex(self, label: str) -> _PlyElement:
        for el in self.elements:
            if el.name == "vertex":
                return el
        names = ", ".join(el.name for el in self.elements) or "none"
        raise InputError(f"{label} has no 'vertex' element in its PLY header (elements: {names})")


_PLY_END = re.compile(rb"(?m)^end_header[ \t]*(\r\n|\n|\r|\Z)")


def _ply_header(path: str | os.PathLike[str], label: str) -> _PlyHeader:
    """Parse the header of a PLY file."""
    data, end = _read_header_bytes(path, _PLY_END)
    first = data.split(b"\n", 1)[0].rstrip(b"\r").strip()
    if first != b"ply":
        raise InputError(
            f"{label} is not a PLY file (no 'ply' magic line; it starts with {_starts_with(data)})"
        )
    if end < 0:
        where = "the first 1 MiB" if len(data) >= _MAX_HEADER else "the file"
        raise InputError(f"{label}: no 'end_header' line in {where} (truncated PLY header?)")
    text = data[:end].decode("ascii", errors="replace")
    lines = text.replace("\r\n", "\n").replace("\r", "\n").split("\n")
    fmt: str | None = None
    elements: list[_PlyElement] = []
    nlines = 0
    for lineno, line in enumerate(lines, start=1):
        words = line.split()
        if not words:
            continue
        nlines = lineno
        key = words[0]
        if key in ("ply", "comment", "obj_info"):
            continue
        if key == "end_header":
            break

        def bad(why: str, _lineno: int = lineno, _line: str = line) -> InputError:
            return InputError(f"{label}: PLY header line {_lineno}: {why} ({_show(_line.strip())})")

        if key == "format":
            if len(words) < 2 or words[1] not in _PLY_FORMATS:
                raise bad("unknown format, expected ascii, binary_little_endian or"
                          " binary_big_endian")  # fmt: skip
            fmt = words[1]
        elif key == "element":
            if len(words) != 3 or not words[2].isdigit():
                raise bad("expected 'element <name> <count>'")
            elements.append(_PlyElement(words[1], int(words[2])))
        elif key == "property":
            if not elements:
                raise bad("a property before any element")
            if len(words) == 5 and words[1] == "list":
                if words[2] not in _PLY_TYPES or words[3] not in _PLY_TYPES:
                    raise bad("unknown property type")
                prop = _PlyProperty(words[4], _PLY_TYPES[words[3]], _PLY_TYPES[words[2]])
            elif len(words) == 3:
                if words[1] not in _PLY_TYPES:
                    raise bad(f"unknown property type {words[1]!r}")
                prop = _PlyProperty(words[2], _PLY_TYPES[words[1]])
            else:
                raise bad("expected 'property <type> <name>' or 'property list ...'")
            elements[-1].properties.append(prop)
        else:
            raise bad(f"unknown keyword {key!r}")
    if fmt is None:
        raise InputError(f"{label}: the PLY header has no 'format' line")
    return _PlyHeader(fmt, elements, end, nlines)


def _xyz_indices(label: str, vertex: _PlyElement) -> tuple[int, int, int]:
    names = [p.name for p in vertex.properties]
    missing = [c for c in "xyz" if c not in names]
    if missing:
        have = ", ".join(names) or "none"
        raise InputError(
            f"{label}: the PLY vertex element has no property {' '.join(missing)}"
            f" (properties: {have})"
        )
    idx = tuple(names.index(c) for c in "xyz")
    for i in idx:
        if vertex.properties[i].count_dtype is not None:
            raise InputError(f"{label}: the PLY vertex property {names[i]} is a list, not a number")
    return idx  # type: ignore[return-value]


def _ply_points(
    path: str | os.PathLike[str], label: str, min_points: int, seed: int, progress: Progress | None
) -> tuple[Array, _Where]:
    header = _ply_header(path, label)
    vertex = header.vertex(label)
    ix = _xyz_indices(label, vertex)
    n = vertex.count
    if n == 0:
        raise InputError(f"{label} has no points (its PLY header says 0 vertices)")
    before = header.elements[: header.elements.index(vertex)]
    faces_el = next((el for el in header.elements if el.name == "face"), None)
    has_faces = faces_el is not None and faces_el.count > 0

    if header.format == "ascii":
        if any(p.count_dtype is not None for p in vertex.properties[: max(ix) + 1]):
            return _ply_fallback(path, label, n, min_points, seed)
        table = load_table(
            path, ("x", "y", "z"), what=_WHAT, header=False, extra_columns=True, positions=ix,
            offset=header.offset, first_lineno=header.lines + 1,
            skip_lines=sum(el.count for el in before), max_rows=n, comments=None,
        )  # fmt: skip
        vertices, where = table.values, table.where
        if len(vertices) < n:
            raise _truncated(label, n, "vertices", len(vertices), " vertex lines")
    else:
        if vertex.has_list or any(el.has_list for el in before):
            return _ply_fallback(path, label, n, min_points, seed)
        order = _PLY_FORMATS[header.format]

        def record(el: _PlyElement) -> np.dtype:
            return np.dtype([(f"p{i}", order + p.dtype) for i, p in enumerate(el.properties)])

        offset = header.offset + sum(el.count * record(el).itemsize for el in before)
        vertices = _read_records(
            path, label, offset=offset, dtype=record(vertex), count=n,
            fields=tuple(f"p{i}" for i in ix), unit="vertices", progress=progress,
        )  # fmt: skip

        def where(i: int) -> str:
            return f"vertex {i}"

    if has_faces and n < min_points:
        mesh = _trimesh_load(path, label, "ply")
        faces = _check_faces(label, np.asarray(getattr(mesh, "faces", ()), dtype=np.int64), n)
        points, _ = _mesh_points(vertices, faces, min_points, seed)
        return points, lambda i: where(i) if i < n else "a surface sample"
    return vertices, where


def _ply_fallback(
    path: str | os.PathLike[str], label: str, n: int, min_points: int, seed: int
) -> tuple[Array, _Where]:
    """A PLY layout the NumPy reader does not handle (lists before the vertex data): trimesh."""
    import trimesh

    try:
        loaded = trimesh.load(os.fspath(path), file_type="ply", process=False)
    except Exception as err:  # noqa: BLE001 - trimesh raises many kinds on bad files
        msg = " ".join(str(err).split()) or type(err).__name__
        raise InputError(f"{label} cannot be read as a PLY file ({msg[:120]})") from None
    vertices = np.asarray(getattr(loaded, "vertices", np.empty((0, 3))), dtype=np.float64)
    if len(vertices) != n:
        raise _truncated(label, n, "vertices", len(vertices))
    faces = getattr(loaded, "faces", None)
    if faces is not None:
        faces = _check_faces(label, np.asarray(faces, dtype=np.int64), n)
    return _mesh_points(vertices, faces, min_points, seed)


# --------------------------------------------------------------------------------------------
# PCD
# --------------------------------------------------------------------------------------------


@dataclass
class _PcdHeader:
    fields: list[str]
    sizes: list[int]
    types: list[str]
    counts: list[int]
    points: int
    data: str
    offset: int
    lines: int


_PCD_END = re.compile(rb"(?m)^[ \t]*DATA[ \t]+\S+[ \t]*(\r\n|\n|\r|\Z)")


def _pcd_header(path: str | os.PathLike[str], label: str) -> _PcdHeader:
    """Parse the header of a PCD file."""
    data, end = _read_header_bytes(path, _PCD_END)
    text = data[: end if end >= 0 else 4096].decode("ascii", errors="replace")
    lines = text.replace("\r\n", "\n").replace("\r", "\n").split("\n")
    entries: dict[str, list[str]] = {}
    nlines = 0
    for lineno, line in enumerate(lines, start=1):
        words = line.split()
        if not words or words[0].startswith("#"):
            continue
        if words[0] not in _PCD_KEYWORDS:
            if not entries:
                raise InputError(
                    f"{label} is not a PCD file (no VERSION/FIELDS header; it starts with"
                    f" {_starts_with(data)})"
                )
            raise InputError(
                f"{label}: PCD header line {lineno}: unknown keyword {_show(words[0])}"
            )
        entries[words[0]] = words[1:]
        nlines = lineno
        if words[0] == "DATA":
            break
    if not entries:
        raise InputError(f"{label} is not a PCD file (no VERSION/FIELDS header; it starts with"
                         f" {_starts_with(data)})")  # fmt: skip
    if end < 0 or "DATA" not in entries:
        raise InputError(f"{label}: the PCD header has no DATA line (truncated header?)")

    def ints(key: str, default: list[int] | None = None) -> list[int]:
        if key not in entries:
            if default is not None:
                return default
            raise InputError(f"{label}: the PCD header has no {key} line")
        try:
            return [int(w) for w in entries[key]]
        except ValueError:
            raise InputError(
                f"{label}: the PCD header's {key} line is not integers"
                f" ({_show(' '.join(entries[key]))})"
            ) from None

    fields = entries.get("FIELDS", [])
    if not fields:
        raise InputError(f"{label}: the PCD header has no FIELDS")
    k = len(fields)
    sizes = ints("SIZE")
    types = [t.upper() for t in entries.get("TYPE", [])]
    counts = ints("COUNT", [1] * k)
    if not (len(sizes) == len(types) == len(counts) == k):
        raise InputError(
            f"{label}: the PCD header's FIELDS, SIZE, TYPE and COUNT lines have different"
            f" lengths ({k}, {len(sizes)}, {len(types)}, {len(counts)})"
        )
    for t, s in zip(types, sizes):
        if t not in ("F", "I", "U") or s not in ((4, 8) if t == "F" else (1, 2, 4, 8)):
            raise InputError(f"{label}: the PCD header has an unknown field type {t}{s}")
    if "POINTS" in entries:
        points = ints("POINTS")[0] if entries["POINTS"] else -1
    else:
        wh = ints("WIDTH") + ints("HEIGHT", [1])
        points = wh[0] * wh[1]
    if points < 0:
        raise InputError(f"{label}: the PCD header's POINTS is not a count")
    mode = (entries["DATA"] or [""])[0].lower()
    if mode not in ("ascii", "binary", "binary_compressed"):
        raise InputError(
            f"{label}: unknown PCD DATA {mode!r} (expected ascii, binary or binary_compressed)"
        )
    return _PcdHeader(fields, sizes, types, counts, points, mode, end, nlines)


def _pcd_points(
    path: str | os.PathLike[str], label: str, progress: Progress | None
) -> tuple[Array, _Where]:
    """The x, y, z fields of a PCD file.

    ``ascii`` and ``binary`` are read here: Open3D 0.20 returns uninitialised memory for the
    missing rows of a truncated ASCII PCD, and 0 for a cell that is not a number. Only
    ``binary_compressed`` goes through Open3D, whose result is checked against ``POINTS``.
    """
    h = _pcd_header(path, label)
    missing = [c for c in "xyz" if c not in h.fields]
    if missing:
        raise InputError(
            f"{label}: the PCD header has no field {' '.join(missing)}"
            f" (FIELDS {' '.join(h.fields)})"
        )
    ix = [h.fields.index(c) for c in "xyz"]
    for i in ix:
        if h.counts[i] != 1:
            raise InputError(f"{label}: the PCD field {h.fields[i]} has COUNT {h.counts[i]}, not 1")
    n = h.points
    if n == 0:
        raise InputError(f"{label} has no points (its PCD header says POINTS 0)")

    if h.data == "ascii":
        table = load_table(
            path, ("x", "y", "z"), what=_WHAT, header=False, extra_columns=True,
            positions=tuple(sum(h.counts[:i]) for i in ix), offset=h.offset,
            first_lineno=h.lines + 1, max_rows=n, comments=None,
        )  # fmt: skip
        if len(table.values) < n:
            raise _truncated(label, n, "points", len(table.values), " lines")
        return table.values, table.where

    if h.data == "binary":
        kinds = {"F": "f", "I": "i", "U": "u"}
        dtype = np.dtype(
            [
                (f"p{i}", f"<{kinds[t]}{s}", (c,)) if c != 1 else (f"p{i}", f"<{kinds[t]}{s}")
                for i, (t, s, c) in enumerate(zip(h.types, h.sizes, h.counts))
            ]
        )
        points = _read_records(
            path, label, offset=h.offset, dtype=dtype, count=n,
            fields=tuple(f"p{i}" for i in ix), unit="points", progress=progress,
        )  # fmt: skip
        return points, lambda i: f"point {i}"

    from meshmap._open3d import open3d

    o3d = open3d()
    with o3d.utility.VerbosityContextManager(o3d.utility.VerbosityLevel.Error):
        cloud = o3d.io.read_point_cloud(os.fspath(path), format="pcd")
    points = np.asarray(cloud.points, dtype=np.float64)
    if len(points) != n:
        raise InputError(
            f"{label} cannot be read: its header says POINTS {n}, Open3D read {len(points)}"
            " (truncated or corrupt binary_compressed data?)"
        )
    return points, lambda i: f"point {i}"


# --------------------------------------------------------------------------------------------
# text: .xyz .pts .txt .csv
# --------------------------------------------------------------------------------------------


def _text_points(path: str | os.PathLike[str], ext: str) -> tuple[Array, _Where]:
    """Rows of numbers whose first three cells (or the header's x, y, z columns) are read."""
    table = load_table(
        path, ("x", "y", "z"), what=_WHAT, extra_columns=True, count_line=ext == ".pts",
        min_rows=1,
    )  # fmt: skip
    return table.values, table.where
