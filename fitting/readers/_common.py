"""What the scan readers share.

Labels and file checks, the messages of truncated and over-long files, counting the lines
of a text body, binary records read in chunks, headers searched for their end.
"""

from __future__ import annotations

import os
import re
from collections.abc import Callable
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from meshmap.errors import InputError
from meshmap.tables import (
    _existing_file,
    _file_label,
    _kind,
    _show,
)

Array = NDArray[np.float64]
Progress = Callable[[int, int], object]
#: Describes where row ``i`` of a reader's result comes from, for the warning about NaN rows.
_Where = Callable[[int], str]


#: The extensions :func:`load_points` reads (compared case-insensitively).
SUPPORTED_EXTENSIONS = (".ply", ".pcd", ".xyz", ".pts", ".txt", ".csv", ".stl", ".obj", ".off")
_TEXT_EXTENSIONS = (".xyz", ".pts", ".txt", ".csv")
#: A count in a header: ASCII digits only (no sign, no spaces, no underscores).
_DIGITS = re.compile(r"[0-9]+")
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
