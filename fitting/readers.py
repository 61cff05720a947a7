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
                            output, their ``face`` lists walked here too
``.pcd``                    PCD (PCL): ``ascii`` and ``binary`` read here with NumPy,
                            ``binary_compressed`` with Open3D
``.xyz``, ``.pts``, ``.txt``  text rows whose first three cells are ``x y z`` (extra columns such
``.csv``                    as intensity, colour or normals are ignored), separated by commas or
                            whitespace; as with :func:`meshmap.tables.read_points` the first row
                            may be a header naming ``x``, ``y`` and ``z`` (any order and case); a
                            ``.pts`` first line holding one integer (the point count) is skipped
``.stl``, ``.obj``, ``.off``  meshes: their vertices (the STL's repeated corners merged); STL
                            and OFF read with trimesh (the OFF counts checked here first), OBJ
                            here (every ``v`` line, used by a face or not)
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

**Headers are not trusted.** Every count a header gives (PLY elements, PCD ``POINTS``,
``WIDTH`` and ``HEIGHT``, the sizes of a ``binary_compressed`` block, OFF counts) is checked
against the file before any memory is set aside for it: a binary record takes its size, a text
one at least 2 bytes a value (``"0 0 0\\n"``), LZF data expands at most 88 times. A count the
file cannot hold is refused with what it would take, on disk and in memory; a file holding more
than its header describes (bytes after the last binary element, non-blank lines after the last
text record) is refused too, as its header's counts are wrong. A PCD header's fields are checked
for presence, type and range (``WIDTH -2`` names ``WIDTH``), and a ``binary_compressed`` file
for what Open3D, which decompresses it, would misread or crash on.
"""

from __future__ import annotations

import contextlib
import itertools
import logging
import operator
import os
import re
import struct
import warnings
from collections.abc import Callable, Iterator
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
#: Fewest bytes a value of a text record takes: a digit and a separator ("0 0 0\n": 6 bytes
#: for a point), what bounds the records a text file can hold.
_TEXT_VALUE_BYTES = 2
#: Memory a point of the result takes (three float64).
_POINT_BYTES = 24
#: Bytes of data read per step when counting the lines of a text body.
_LINE_CHUNK = 1 << 22
#: Largest ratio of decompressed to compressed size in LZF (a 3-byte back reference copies up
#: to 264 bytes), what bounds the points a PCD ``binary_compressed`` block can hold.
_LZF_MAX_RATIO = 88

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
        directory, unreadable, empty, truncated, data beyond what the header describes, a
        header count the file cannot hold (what it would take is said), a malformed header
        field, content that is not of the format the extension names, a header without ``x``,
        ``y`` and ``z``, a cell that is not a number, or no points left after dropping
        non-finite rows.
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
    point) even for clouds of tens of millions of points. A PLY whose ``vertex`` element has
    list properties is read with trimesh instead (slower, more memory).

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
    _check_file(path, label)
    ext = _extension(path, label)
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
    if os.path.isdir(path):
        _existing_file(path, label)  # the message for a directory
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


def _bytes(n: int) -> str:
    """A size for a message: ``"1,234 bytes"``, or in binary units from 1 MiB: ``"2.2 TiB"``."""
    if n < 1 << 20:
        return f"{n:,} bytes"
    for k, unit in enumerate(("MiB", "GiB", "TiB", "PiB", "EiB", "ZiB", "YiB"), start=2):
        tenths = n * 10 // (1 << (10 * k))
        if tenths < 10240 or unit == "YiB":
            return f"{tenths // 10:,}.{tenths % 10} {unit}"
    raise AssertionError  # pragma: no cover


def _truncated(
    label: str,
    expected: int,
    unit: str,
    found: int,
    detail: str = "",
    *,
    each: int = 0,
    data: int = 0,
    text: bool = False,
    least: bool = False,
) -> InputError:
    """The file holds fewer records than its header says.

    ``each``: the bytes a record takes (at the least, for ``text`` or ``least``), and ``data``
    the bytes the file has for the records: when ``expected`` of them cannot fit, the message
    says what they would take, on disk and in memory as points.
    """
    need = expected * each
    if need > data:
        least_ = "at least " if text or least else ""
        size = (
            f" ({least_}{each} bytes each{' as text' if text else ''}: {expected} take"
            f" {least_}{_bytes(need)}, the file has {_bytes(data)} for them; reading them would"
            f" take {_bytes(expected * _POINT_BYTES)} of memory)"
        )
    else:
        size = f" ({each} bytes each)" if each and not text else ""
    return InputError(
        f"{label} is truncated: its header says {expected} {unit}, the file holds"
        f" {found}{detail}{size}"
    )


def _trailing(label: str, declared: str, expected: int, found: int, unit: str) -> InputError:
    """The file holds more data than its header describes (a count in it too small?).

    ``declared``: what the header says (``"'element vertex 10'"``), which takes ``expected``
    ``unit`` (``"bytes"``, ``"lines"``); the file has ``found``.
    """
    return InputError(
        f"{label} holds more data than its header describes ({declared}: {expected:,} {unit});"
        f" the file has {found:,} after the header, {found - expected:,} more: is a count in the"
        f" header too small?"
    )


#: Bytes that are blank in a text line (ASCII whitespace but the line ends).
_BLANKS = b" \t\v\f\x1c\x1d\x1e\x1f"
_BLANK_BYTE = np.zeros(256, dtype=bool)
_BLANK_BYTE[list(_BLANKS)] = True
#: Line ends (``\r\n`` counts as two, with a blank line between).
_LINE_END = np.zeros(256, dtype=bool)
_LINE_END[list(b"\n\r")] = True
#: A blank line between two ``\n``.
_BLANK_LINE = re.compile(rb"\n[" + re.escape(_BLANKS) + rb"]*\n")


def _text_lines(path: str | os.PathLike[str], offset: int) -> int:
    """The non-blank lines of the file from byte ``offset`` on, counted in bounded memory.

    A line ends at ``\\n`` or ``\\r`` and is blank when it holds only spaces, tabs or other
    ASCII whitespace: the rows the table reader reads.
    """
    lines, inside = 0, False  # inside: the current line has a non-blank byte
    with open(path, "rb") as f:
        f.seek(offset)
        while chunk := f.read(_LINE_CHUNK):
            if b"\r" not in chunk and not _BLANK_LINE.search(chunk):
                # the usual text: every \n ends a non-blank line but perhaps the first
                first, last = chunk.find(b"\n"), chunk.rfind(b"\n")
                if first < 0:
                    inside = inside or bool(chunk.strip(_BLANKS))
                    continue
                lines += chunk.count(b"\n") - (not inside and not chunk[:first].strip(_BLANKS))
                inside = bool(chunk[last + 1 :].strip(_BLANKS))
                continue
            raw = np.frombuffer(chunk, dtype=np.uint8)
            ends = _LINE_END[raw]
            marks = ends[ends | ~_BLANK_BYTE[raw]]  # True: a line end, False: a non-blank byte
            if not len(marks):
                continue
            # a non-blank line ends where a non-blank byte is followed by a line end
            lines += int(np.count_nonzero(marks[1:] & ~marks[:-1])) + (inside and bool(marks[0]))
            inside = not marks[-1]
    return lines + inside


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
    """The vertices and triangles of an OFF file.

    The header is read here: the magic line, then the vertex and face counts, which the file
    must hold exactly, one non-blank line (``#`` comments removed) a vertex or a face, before
    trimesh reads the file (trimesh ignores what follows the counted lines).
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
    mesh = _trimesh_load(path, label, "off")
    vertices = np.asarray(mesh.vertices, dtype=np.float64)
    if len(vertices) != nv:  # pragma: no cover - the lines were counted
        raise _truncated(label, nv, "vertices", len(vertices))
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
    for el in elements:
        if el.count and not el.properties:
            raise InputError(
                f"{label}: the PLY header's 'element {el.name} {el.count}' has no properties"
            )
    return _PlyHeader(fmt, elements, end, nlines)


def _ply_noun(name: str) -> str:
    """What the records of a PLY element are called in messages."""
    return {"vertex": "vertices", "face": "faces"}.get(name, f"{name!r} records")


def _ply_declared(elements: list[_PlyElement]) -> str:
    return ", ".join(f"'element {el.name} {el.count}'" for el in elements)


def _ply_text_layout(path: str | os.PathLike[str], label: str, header: _PlyHeader) -> None:
    """Check that an ASCII PLY holds one non-blank line per record its header declares.

    The lines are counted before any is parsed, so a count that the file cannot hold is
    refused before memory is set aside for it.
    """
    size = os.path.getsize(path)
    lines = _text_lines(path, header.offset)
    before = 0
    for el in header.elements:
        if lines < before + el.count:
            raise _truncated(
                label, el.count, _ply_noun(el.name), max(lines - before, 0),
                f" {el.name} lines", each=_TEXT_VALUE_BYTES * len(el.properties),
                data=size - header.offset, text=True,
            )  # fmt: skip
        before += el.count
    if lines > before:
        raise _trailing(label, _ply_declared(header.elements), before, lines, "non-blank lines")


#: The names of the list property of a PLY face element holding its vertices.
_PLY_FACE_LISTS = ("vertex_indices", "vertex_index")


def _ply_binary_layout(
    path: str | os.PathLike[str], label: str, header: _PlyHeader, *, faces: bool = False
) -> tuple[list[int], NDArray[np.int64] | None]:
    """Where the data of each element of a binary PLY starts, checked against the file size.

    Elements of fixed-size records are counted; one with list properties is walked, reading
    the lengths (a run of records of the same lengths at a time). The file must end where the
    last element does: fewer bytes are a truncated file, more a header whose counts are wrong.
    With ``faces``, the polygons of the ``face`` element are returned too, as triangles
    (fanned), else None.
    """
    size = os.path.getsize(path)
    order = _PLY_FORMATS[header.format]
    starts, pos = [], header.offset
    triangles = None
    for el in header.elements:
        starts.append(pos)
        if el.has_list:
            names = [p.name for p in el.properties]
            collect = next((names.index(c) for c in _PLY_FACE_LISTS if c in names), None)
            want = faces and el.name == "face" and collect is not None
            done, end, polygons = _ply_walk_lists(
                path, label, el, order, pos, size, collect if want else None
            )
            if want:
                triangles = _fan(polygons)
        else:
            each = _ply_record(el, order).itemsize
            done = min(el.count, (size - pos) // each) if each else el.count
            end = pos + done * each
        if done < el.count:
            least = sum(np.dtype(p.count_dtype or p.dtype).itemsize for p in el.properties)
            raise _truncated(label, el.count, _ply_noun(el.name), done, each=least,
                             data=size - pos, least=el.has_list)  # fmt: skip
        pos = end
    if pos < size:
        declared = _ply_declared(header.elements)
        raise _trailing(label, declared, pos - header.offset, size - header.offset, "bytes")
    return starts, triangles


def _fan(polygons: list[NDArray]) -> NDArray[np.int64]:
    """Polygons (blocks of ``(m, k)`` vertex numbers) as ``(F, 3)`` triangles, each fanned.

    Polygons of fewer than 3 vertices give none; a number that is not a whole number in the
    int64 range (a float list) becomes -1, which :func:`_check_faces` refuses.
    """
    tris = []
    for block in polygons:
        k = block.shape[1]
        if k < 3:
            continue
        if block.dtype.kind == "f":
            ok = np.isfinite(block) & (np.abs(block) < 2.0**62)
            block = np.where(ok, block, -1)
        block = block.astype(np.int64)
        fans = np.stack([np.repeat(block[:, :1], k - 2, axis=1), block[:, 1:-1], block[:, 2:]],
                        axis=2)  # fmt: skip
        tris.append(fans.reshape(-1, 3))
    return np.concatenate(tris) if tris else np.empty((0, 3), dtype=np.int64)


def _ply_record(el: _PlyElement, order: str, lengths: tuple[int, ...] = ()) -> np.dtype:
    """The NumPy type of a record of ``el``; list properties with the given ``lengths``.

    Fields ``p{i}`` (the scalars), ``n{i}`` and ``v{i}`` (a list's length and values).
    """
    fields: list[tuple] = []
    lists = iter(lengths)
    for i, p in enumerate(el.properties):
        if p.count_dtype is None:
            fields.append((f"p{i}", order + p.dtype))
            continue
        k = next(lists)
        fields.append((f"n{i}", order + p.count_dtype))
        if k:
            fields.append((f"v{i}", order + p.dtype, (k,)))
    return np.dtype(fields)


def _ply_walk_lists(
    path: str | os.PathLike[str],
    label: str,
    el: _PlyElement,
    order: str,
    pos: int,
    size: int,
    collect: int | None = None,
) -> tuple[int, int, list[NDArray]]:
    """The records of an element with list properties from byte ``pos``: count, end, lists.

    A record's lengths are read, then as many following records as share them are checked at
    once (a block that doubles while they do): a mesh of triangles only takes a few NumPy
    passes. Returns the number of complete records (up to the element's count), the byte
    where they end and, for ``collect`` (the index of a list property), its values: one
    ``(m, k)`` array for each run of ``m`` records whose lists have ``k`` items.
    """
    data = np.memmap(path, dtype=np.uint8, mode="r")
    kinds = [
        (None if p.count_dtype is None else np.dtype(order + p.count_dtype),
         np.dtype(order + p.dtype))
        for p in el.properties
    ]  # fmt: skip
    lists: list[NDArray] = []
    done, block = 0, 1
    while done < el.count:
        at, lengths = pos, []
        for count_type, item in kinds:
            if count_type is None:
                at += item.itemsize
                continue
            if at + count_type.itemsize > size:
                return done, pos, lists
            k = int(np.frombuffer(data, count_type, 1, at)[0])
            if k < 0:
                raise InputError(
                    f"{label}: record {done} of PLY element {el.name!r} has a list of length {k}"
                )
            lengths.append(k)
            at += count_type.itemsize + k * item.itemsize
        if at > size:
            return done, pos, lists
        each = at - pos
        m = min(el.count - done, block, (size - pos) // each)
        rec = np.frombuffer(data, _ply_record(el, order, tuple(lengths)), m, pos)
        run = m
        if m > 1:
            same = np.ones(m, dtype=bool)
            for i, (count_type, _) in enumerate(kinds):
                if count_type is not None:
                    same &= rec[f"n{i}"] == lengths[sum(c is not None for c, _ in kinds[:i])]
            run = m if same.all() else int(np.argmin(same))
        if collect is not None:
            k = lengths[sum(c is not None for c, _ in kinds[:collect])]
            values = rec[f"v{collect}"][:run] if k else np.empty((run, 0))
            lists.append(np.array(values, dtype=kinds[collect][1].newbyteorder("=")))
        pos, done = pos + run * each, done + run
        block = min(2 * block, CHUNK_ROWS) if run == m else 1
    return done, pos, lists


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
    index = header.elements.index(vertex)
    before = header.elements[:index]
    faces_el = next((el for el in header.elements if el.name == "face"), None)
    has_faces = faces_el is not None and faces_el.count > 0
    tris: NDArray[np.int64] | None = None  # the faces of a binary file, when wanted

    if header.format == "ascii":
        _ply_text_layout(path, label, header)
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
        starts, tris = _ply_binary_layout(path, label, header, faces=has_faces and n < min_points)
        if vertex.has_list:
            return _ply_fallback(path, label, n, min_points, seed)
        vertices = _read_records(
            path, label, offset=starts[index], dtype=_ply_record(vertex, _PLY_FORMATS[header.format]),
            count=n, fields=tuple(f"p{i}" for i in ix), unit="vertices", progress=progress,
        )  # fmt: skip

        def where(i: int) -> str:
            return f"vertex {i}"

    if has_faces and n < min_points:
        if header.format == "ascii":
            mesh = _trimesh_load(path, label, "ply")
            tris = np.asarray(getattr(mesh, "faces", ()), dtype=np.int64)
        faces = _check_faces(label, tris if tris is not None else np.empty((0, 3)), n)
        points, _ = _mesh_points(vertices, faces, min_points, seed)
        return points, lambda i: where(i) if i < n else "a surface sample"
    return vertices, where


def _ply_fallback(
    path: str | os.PathLike[str], label: str, n: int, min_points: int, seed: int
) -> tuple[Array, _Where]:
    """A PLY layout the NumPy reader does not handle (lists in the vertex element): trimesh.

    The file's layout has been checked against its header (:func:`_ply_binary_layout`,
    :func:`_ply_text_layout`), so trimesh reads what the header describes.
    """
    import trimesh

    try:
        with _quiet_trimesh():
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

    @property
    def point_size(self) -> int:
        """The bytes of one point in the binary layouts."""
        return sum(s * c for s, c in zip(self.sizes, self.counts))


_PCD_END = re.compile(rb"(?m)^[ \t]*DATA[ \t]+\S+[ \t]*(\r\n|\n|\r|\Z)")
#: A count in a header: ASCII digits only (no sign, no spaces, no underscores).
_DIGITS = re.compile(r"[0-9]+")
#: Open3D's buffer for a PCD header line (longer lines are read as two).
_OPEN3D_LINE = 1024
#: The sizes (bytes) each PCD field type comes in.
_PCD_SIZES = {"F": (4, 8), "I": (1, 2, 4, 8), "U": (1, 2, 4, 8)}


def _pcd_header(path: str | os.PathLike[str], label: str) -> _PcdHeader:
    """Parse and check the header of a PCD file.

    Every line's presence, value type and range is checked: ``FIELDS``, ``SIZE``, ``TYPE``,
    ``DATA`` and a size (``POINTS``, or ``WIDTH`` with ``HEIGHT``) are required; ``COUNT``
    defaults to 1 and ``HEIGHT`` to 1; sizes and counts are whole numbers of 1 or more (a
    ``POINTS 0`` file is one without points), ``POINTS`` is ``WIDTH x HEIGHT`` when both are
    given, a keyword appears once.
    """
    data, end = _read_header_bytes(path, _PCD_END)
    text = data[: end if end >= 0 else 4096].decode("ascii", errors="replace")
    lines = text.replace("\r\n", "\n").replace("\r", "\n").split("\n")
    entries: dict[str, list[str]] = {}
    where: dict[str, int] = {}
    nlines = 0
    for lineno, line in enumerate(lines, start=1):
        words = line.split()
        if not words or words[0].startswith("#"):
            continue
        key = words[0]
        if key not in _PCD_KEYWORDS:
            if not entries:
                raise InputError(
                    f"{label} is not a PCD file (no VERSION/FIELDS header; it starts with"
                    f" {_starts_with(data)})"
                )
            raise InputError(f"{label}: PCD header line {lineno}: unknown keyword {_show(key)}")
        if key in entries:
            raise InputError(
                f"{label}: PCD header line {lineno}: a second {key} line (the first is line"
                f" {where[key]})"
            )
        later = [k for k in entries if _PCD_KEYWORDS.index(k) > _PCD_KEYWORDS.index(key)]
        if later:
            raise InputError(
                f"{label}: PCD header line {lineno}: {key} after {later[0]} (line"
                f" {where[later[0]]}); the keywords go in the order {' '.join(_PCD_KEYWORDS)}"
            )
        entries[key], where[key] = words[1:], lineno
        nlines = lineno
        if key == "DATA":
            break
    if not entries:
        raise InputError(f"{label} is not a PCD file (no VERSION/FIELDS header; it starts with"
                         f" {_starts_with(data)})")  # fmt: skip
    if end < 0 or "DATA" not in entries:
        raise InputError(f"{label}: the PCD header has no DATA line (truncated header?)")

    def bad(key: str, why: str) -> InputError:
        return InputError(f"{label}: PCD header line {where[key]}: {why}")

    def counts(key: str, *, lowest: int = 1, single: bool = False) -> list[int]:
        """The whole numbers of a line, each at least ``lowest``."""
        what = "a whole number" if single else "whole numbers"
        if single and len(entries[key]) != 1:
            got = _show(" ".join(entries[key])) if entries[key] else "nothing"
            raise bad(key, f"{key} must be one whole number of {lowest} or more, got {got}")
        for w in entries[key]:
            if not _DIGITS.fullmatch(w) or int(w) < lowest:
                raise bad(key, f"{key} must be {what} of {lowest} or more, got {_show(w)}")
        return [int(w) for w in entries[key]]

    def one(key: str, *, lowest: int = 1) -> int | None:
        """The single whole number of a line, None when the line is absent."""
        return counts(key, lowest=lowest, single=True)[0] if key in entries else None

    for key in ("FIELDS", "SIZE", "TYPE"):
        if key not in entries:
            raise InputError(f"{label}: the PCD header has no {key} line")
    fields = entries["FIELDS"]
    if not fields:
        raise bad("FIELDS", "FIELDS names no field")
    for name in set(fields) - {"_"}:
        if fields.count(name) > 1:
            raise bad("FIELDS", f"FIELDS names {name!r} twice")
    k = len(fields)
    sizes = counts("SIZE")
    types = [t.upper() for t in entries["TYPE"]]
    counts_ = counts("COUNT") if "COUNT" in entries else [1] * k
    if not (len(sizes) == len(types) == len(counts_) == k):
        raise InputError(
            f"{label}: the PCD header's FIELDS, SIZE, TYPE and COUNT lines have different"
            f" lengths ({k}, {len(sizes)}, {len(types)}, {len(counts_)})"
        )
    for name, t, size in zip(fields, types, sizes):
        if size not in _PCD_SIZES.get(t, ()):
            raise InputError(
                f"{label}: the PCD header has an unknown field type {t}{size} (field {name};"
                " types are F4, F8, I1, I2, I4, I8, U1, U2, U4 and U8)"
            )
    if "VIEWPOINT" in entries:
        view = entries["VIEWPOINT"]
        if len(view) != 7 or not all(_is_number(w) and np.isfinite(float(w)) for w in view):
            raise bad("VIEWPOINT", f"VIEWPOINT must be 7 numbers (tx ty tz qw qx qy qz), got"
                                   f" {_show(' '.join(view))}")  # fmt: skip
    width, height = one("WIDTH"), one("HEIGHT")
    points = one("POINTS", lowest=0)
    if points is None:
        if width is None:
            raise InputError(f"{label}: the PCD header has neither POINTS nor WIDTH")
        points = width * (height or 1)
    elif width is not None and points != width * (height or 1):
        raise bad("POINTS", f"POINTS {points} is not WIDTH x HEIGHT ({width} x {height or 1})")
    mode = (entries["DATA"] or [""])[0].lower()
    if mode not in ("ascii", "binary", "binary_compressed"):
        raise InputError(
            f"{label}: unknown PCD DATA {mode!r} (expected ascii, binary or binary_compressed)"
        )
    return _PcdHeader(fields, sizes, types, counts_, points, mode, end, nlines)


def _pcd_points(
    path: str | os.PathLike[str], label: str, progress: Progress | None
) -> tuple[Array, _Where]:
    """The x, y, z fields of a PCD file.

    ``ascii`` and ``binary`` are read here: Open3D 0.20 returns uninitialised memory for the
    missing rows of a truncated ASCII PCD, and 0 for a cell that is not a number. Only
    ``binary_compressed`` goes through Open3D, after its block is checked against the header
    (:func:`_pcd_check_compressed`), and its result against ``POINTS``.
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
    size = os.path.getsize(path)

    if h.data == "ascii":
        lines = _text_lines(path, h.offset)
        if lines < n:
            raise _truncated(
                label,
                n,
                "points",
                lines,
                " lines",
                text=True,
                each=_TEXT_VALUE_BYTES * sum(h.counts),
                data=size - h.offset,
            )
        if lines > n:
            raise _trailing(label, f"POINTS {n}", n, lines, "non-blank lines")
        table = load_table(
            path, ("x", "y", "z"), what=_WHAT, header=False, extra_columns=True,
            positions=tuple(sum(h.counts[:i]) for i in ix), offset=h.offset,
            first_lineno=h.lines + 1, max_rows=n, comments=None,
        )  # fmt: skip
        if len(table.values) < n:  # pragma: no cover - the lines were counted
            raise _truncated(label, n, "points", len(table.values), " lines")
        return table.values, table.where

    if h.data == "binary":
        kinds = {"F": "f", "I": "i", "U": "u"}
        if size - h.offset > n * h.point_size:
            raise _trailing(label, f"POINTS {n} of {h.point_size} bytes", n * h.point_size,
                            size - h.offset, "bytes")  # fmt: skip
        if size - h.offset < n * h.point_size:
            raise _truncated(label, n, "points", (size - h.offset) // h.point_size,
                             each=h.point_size, data=size - h.offset)  # fmt: skip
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

    _pcd_check_compressed(path, label, h, size)
    from meshmap._open3d import open3d

    o3d = open3d()
    try:
        with o3d.utility.VerbosityContextManager(o3d.utility.VerbosityLevel.Error):
            cloud = o3d.io.read_point_cloud(os.fspath(path), format="pcd")
        points = np.asarray(cloud.points, dtype=np.float64)
    except (MemoryError, RuntimeError) as err:
        msg = " ".join(str(err).split()) or type(err).__name__
        raise InputError(
            f"{label} cannot be read: Open3D failed on its binary_compressed data ({msg[:120]})"
        ) from None
    if len(points) != n:
        raise InputError(
            f"{label} cannot be read: its header says POINTS {n}, Open3D read {len(points)}"
            " (truncated or corrupt binary_compressed data?)"
        )
    return points, lambda i: f"point {i}"


def _pcd_check_compressed(path: str | os.PathLike[str], label: str, h: _PcdHeader,
                          size: int) -> None:  # fmt: skip
    """Check a ``binary_compressed`` file for what Open3D 0.20 would misread, or crash on.

    The block is the compressed and the uncompressed size (two little-endian 32-bit counts)
    and the LZF data: the data must end the file, and the uncompressed size be ``POINTS``
    times the point size and within what LZF can expand the data to. Open3D sets memory
    aside from these sizes, and trusts the header to address the data, so they are checked
    before it reads the file, as is what Open3D reads differently from the PCD format:
    header lines of 1024 bytes or more (split into two lines), line ends other than ``\n``,
    8-byte coordinates (read as 0), some of ``normal_x normal_y normal_z`` without the others
    (a crash), 2 GiB or more of data (its offsets overflow).
    """
    with open(path, "rb") as f:
        head = f.read(h.offset)
    for lineno, line in enumerate(head.split(b"\n"), start=1):
        if len(line) >= _OPEN3D_LINE - 1:
            raise InputError(
                f"{label}: PCD header line {lineno} is {len(line):,} bytes long; a"
                f" binary_compressed file's header lines are read by Open3D, which takes"
                f" fewer than {_OPEN3D_LINE - 1:,}"
            )
    if b"\r" in head.replace(b"\r\n", b""):
        raise InputError(
            f"{label}: its PCD header has lines ending in a lone carriage return; a"
            " binary_compressed file's header is read by Open3D, which needs '\\n' line ends"
        )
    wide = [c for c in "xyz" if h.sizes[h.fields.index(c)] > 4]
    if wide:
        raise InputError(
            f"{label}: the PCD field {' '.join(wide)} has SIZE 8, which Open3D reads as 0 in"
            " binary_compressed data; save the scan as binary or ascii PCD"
        )
    normals = [c for c in ("normal_x", "normal_y", "normal_z") if c in h.fields]
    if normals and len(normals) < 3:
        raise InputError(
            f"{label}: the PCD header has the field {' '.join(normals)} without the other"
            " normal_x, normal_y, normal_z fields, which Open3D cannot read in binary_compressed"
            " data"
        )
    data = size - h.offset - 8
    says = f"its header says POINTS {h.points} of {h.point_size} bytes"
    if data < 0:
        raise InputError(
            f"{label} is truncated: {says}, and its binary_compressed block has no sizes (8"
            f" bytes after the header; the file has {size - h.offset})"
        )
    with open(path, "rb") as f:
        f.seek(h.offset)
        packed, unpacked = struct.unpack("<II", f.read(8))
    if packed > data:
        raise InputError(
            f"{label} is truncated: {says}, and its binary_compressed block says"
            f" {_bytes(packed)} of compressed data; the file has {_bytes(data)} after the sizes"
        )
    if packed < data:
        raise _trailing(label, f"POINTS {h.points} in a binary_compressed block of"
                        f" {packed:,} bytes", packed + 8, size - h.offset, "bytes")  # fmt: skip
    need = h.points * h.point_size
    if unpacked != need:
        raise InputError(
            f"{label} is corrupt: {says} ({_bytes(need)}), but its binary_compressed block"
            f" says {_bytes(unpacked)} uncompressed"
        )
    if need > _LZF_MAX_RATIO * packed:
        raise InputError(
            f"{label} is truncated or corrupt: {says}, {_bytes(need)} (and"
            f" {_bytes(h.points * _POINT_BYTES)} of memory to read), more than its"
            f" {_bytes(packed)} of LZF data can hold ({_LZF_MAX_RATIO} times as much at most)"
        )
    if need >= 1 << 31:
        raise InputError(
            f"{label}: {says} ({_bytes(need)}), too much binary_compressed data for Open3D"
            " (under 2 GiB); save the scan as binary PCD"
        )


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
