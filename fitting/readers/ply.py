"""PLY files, ASCII and binary (either byte order).

The header, the layout of its elements checked against the file, and the ``x, y, z`` of the
``vertex`` element; a layout NumPy cannot read (lists in the vertex element) goes to trimesh.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from meshmap.errors import InputError
from meshmap.fitting.readers._common import (
    _MAX_HEADER,
    _TEXT_VALUE_BYTES,
    _WHAT,
    CHUNK_ROWS,
    Array,
    Progress,
    _read_header_bytes,
    _read_records,
    _starts_with,
    _text_lines,
    _trailing,
    _truncated,
    _Where,
)
from meshmap.fitting.readers.meshes import (
    _check_faces,
    _mesh_points,
    _quiet_trimesh,
    _trimesh_load,
)
from meshmap.tables import (
    _show,
    load_table,
)

_PLY_TYPES = {
    "char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1",
    "short": "i2", "int16": "i2", "ushort": "u2", "uint16": "u2",
    "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
    "float": "f4", "float32": "f4", "double": "f8", "float64": "f8",
}  # fmt: skip
_PLY_FORMATS = {"ascii": "", "binary_little_endian": "<", "binary_big_endian": ">"}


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
        record = _ply_record(vertex, _PLY_FORMATS[header.format])
        vertices = _read_records(
            path, label, offset=starts[index], dtype=record, count=n,
            fields=tuple(f"p{i}" for i in ix), unit="vertices", progress=progress,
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
