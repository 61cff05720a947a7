"""PCD (PCL) files.

The header checked field by field; ``ascii`` and ``binary`` data read with NumPy,
``binary_compressed`` checked, then read with Open3D.
"""

from __future__ import annotations

import os
import re
import struct
from dataclasses import dataclass

import numpy as np

from meshmap.errors import InputError
from meshmap.fitting.readers._common import (
    _DIGITS,
    _POINT_BYTES,
    _TEXT_VALUE_BYTES,
    _WHAT,
    Array,
    Progress,
    _bytes,
    _read_header_bytes,
    _read_records,
    _starts_with,
    _text_lines,
    _trailing,
    _truncated,
    _Where,
)
from meshmap.tables import (
    _is_number,
    _show,
    load_table,
)

#: Largest ratio of decompressed to compressed size in LZF (a 3-byte back reference copies up
#: to 264 bytes), what bounds the points a PCD ``binary_compressed`` block can hold.
_LZF_MAX_RATIO = 88

_PCD_KEYWORDS = ("VERSION", "FIELDS", "SIZE", "TYPE", "COUNT", "WIDTH", "HEIGHT", "VIEWPOINT",
                 "POINTS", "DATA")  # fmt: skip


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
