"""The one reader of text tables of numbers: scans, way points, spline points and patterns.

Every table of numbers meshmap reads from text goes through :func:`load_table`: the text scans
of :func:`meshmap.fitting.load_points` (``.xyz``, ``.pts``, ``.txt``, ``.csv``, and the ASCII
data of PLY and PCD files), the ``x,y,z`` points of way points and splines (:func:`read_points`)
and the ``u,v`` rows of a user pattern (:func:`meshmap.patterns.read_polyline_csv`). So they all
accept the same files and fail with the same one-line messages:

* cells separated by commas or whitespace (``1, 2, 3``, ``1 2 3``, tabs, even mixed in a row);
* an optional header on the first row naming the columns (any order, any case, quotes and a
  leading ``//`` allowed, other columns ignored and free to hold text);
* blank lines and ``#`` comments (whole lines or the end of a line) skipped, a UTF-8 byte order
  mark and Windows or old Mac line ends accepted;
* rows with NaN or infinite values dropped with one warning that counts them
  (:func:`drop_nonfinite`);
* every problem an :class:`~meshmap.errors.InputError` naming the file and, where it applies,
  the line.

What differs between the callers is an option of :func:`load_table`: whether rows hold exactly
the columns (a points file) or may carry more (a scan's colours and intensities), whether a
``.pts`` point count may come first, and where a table inside another format starts.

Large files (millions of rows) are parsed by NumPy's C reader, in a way that gives the same
cells as the careful pass of :func:`load_table`, which reads the text row by row in Python. That
pass runs only when NumPy refuses a file: it reads what is valid but not for NumPy (empty cells
in ignored columns, ``1_000``) and otherwise stops at the first bad row and names its line.
"""

from __future__ import annotations

import io
import itertools
import os
import re
import warnings
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from meshmap.errors import InputError
from meshmap.numerics import finite_rows

Array = NDArray[np.float64]

__all__ = ["Table", "drop_nonfinite", "load_table", "read_points", "read_table"]

#: A comma with optional spaces around it, or a run of whitespace: the cell separator.
_SPLIT = re.compile(r"\s*,\s*|\s+")
#: Empty cells: between two commas, before the first, after the last (of a line or before a
#: comment).
_EMPTY_CELL = re.compile(r",[^\S\n]*,")
_LEADING_COMMA = re.compile(r"[^\S\n]*,")
_LEADING_COMMA_LINE = re.compile(r"\n[^\S\n]*,")
_TRAILING_COMMA = re.compile(r",[^\S\n]*(?:\n|#|$)")
#: A blank line (first, or later).
_BLANK_FIRST_LINE = re.compile(r"[^\S\n]*\n")
_BLANK_LINE = re.compile(r"\n[^\S\n]*\n")
#: A ``.pts`` point count: a line holding one integer.
_COUNT = re.compile(r"\d+")
#: Longest piece of a line quoted back in a message.
_SHOWN = 60
#: Cells converted per step of the careful pass.
_CHUNK_CELLS = 1 << 18
_COUNT_WORDS = {1: "one", 2: "two", 3: "three", 4: "four"}
_SEPARATORS = " (cells are separated by commas or whitespace, not semicolons)"

#: How other formats start, to name one a table was mistaken for.
_KINDS = (
    (re.compile(rb"ply[ \t]*\r?\n"), "a PLY file"),
    (re.compile(rb"(# \.PCD|VERSION[ \t]|FIELDS[ \t])"), "a PCD file"),
    (re.compile(rb"solid\b"), "an ASCII STL file"),
    (re.compile(rb"[A-Z]*OFF\b"), "an OFF file"),
)


# ---------------------------------------------------------------------------------------------
# small pieces shared with the scan readers
# ---------------------------------------------------------------------------------------------


def _show(text: str) -> str:
    """``repr`` of ``text``, shortened for a one-line message."""
    if len(text) > _SHOWN:
        text = text[: _SHOWN - 3] + "..."
    return repr(text)


def _is_number(cell: str) -> bool:
    try:
        float(cell)
    except ValueError:
        return False
    return True


def _names(columns: tuple[str, ...]) -> str:
    """``("x", "y", "z")`` -> ``"x, y and z"``."""
    return columns[0] if len(columns) == 1 else ", ".join(columns[:-1]) + " and " + columns[-1]


def _kind(data: bytes) -> str:
    """``" (a PLY file?)"`` when ``data`` starts like another scan format, else ``""``."""
    head = data[:256].lstrip()
    for pattern, kind in _KINDS:
        if pattern.match(head):
            return f" ({kind}?)"
    return ""


def _file_label(what: str, path: str | os.PathLike[str]) -> str:
    """How messages name a file: ``points file 'p.csv'``."""
    return f"{what} {str(os.fspath(path))!r}"


def _existing_file(path: str | os.PathLike[str], label: str) -> Path:
    """The path, or :class:`InputError` if it is missing or a directory."""
    p = Path(path)
    if p.is_dir():
        raise InputError(f"{label} is a directory, not a file")
    if not p.exists():
        raise InputError(f"{label} not found")
    return p


def _read_text(path: str | os.PathLike[str], label: str, offset: int = 0,
               max_bytes: int | None = None) -> str:
    """The file's text from byte ``offset`` on, or :class:`InputError`.

    Decoded as UTF-8 (a byte order mark at the start removed), line ends normalised to ``\\n``;
    UTF-16, undecodable bytes and NUL characters are refused, and so is a file of more than
    ``max_bytes`` bytes when a limit is given (before it is read).
    """
    p = _existing_file(path, label)
    try:
        if max_bytes is not None and p.stat().st_size > max_bytes:
            raise InputError(f"{label} is larger than {max_bytes:,} bytes")
        raw = p.read_bytes()
    except OSError as err:
        raise InputError(f"{label} cannot be read ({err.strerror or err})") from None
    if offset:
        raw = raw[offset:]
    elif raw.startswith((b"\xff\xfe", b"\xfe\xff")):
        raise InputError(f"{label} is UTF-16 text; save it as UTF-8 (plain CSV) text")
    try:
        text = raw.decode("utf-8" if offset else "utf-8-sig")
    except UnicodeDecodeError as err:
        raise InputError(
            f"{label} is not UTF-8 text (byte 0x{raw[err.start]:02x} at offset"
            f" {offset + err.start}); is it a binary file?"
        ) from None
    if "\x00" in text:
        raise InputError(f"{label} looks like a binary file (it contains NUL bytes), not text")
    if "\r" in text:
        text = text.replace("\r\n", "\n").replace("\r", "\n")
    return text


def _rows(
    text: str, *, first_lineno: int = 1, skip: int = 0, comments: str | None = "#"
) -> Iterator[tuple[int, str]]:
    """``(lineno, body)`` of the non-blank lines of ``text`` after its first ``skip`` lines.

    ``body`` is the line without its comment and surrounding whitespace; the first line of
    ``text`` is line ``first_lineno``. Lazy, so finding the first rows of a large file is cheap.
    """
    start, lineno, size = 0, first_lineno, len(text)
    for _ in range(skip):
        end = text.find("\n", start)
        if end < 0:
            return
        start, lineno = end + 1, lineno + 1
    while start <= size:
        end = text.find("\n", start)
        if end < 0:
            end = size
        line = text[start:end]
        body = (line.split(comments, 1)[0] if comments else line).strip()
        if body:
            yield lineno, body
        start, lineno = end + 1, lineno + 1


def _cell_error(label: str, lineno: int, cell: str, col: str, line: str) -> InputError:
    """The one-line error for a cell that is not a number."""
    if not cell:
        return InputError(f"{label}: line {lineno}: empty cell (column {col}) in {_show(line)}")
    hint = _SEPARATORS if ";" in cell else f" (column {col})"
    return InputError(f"{label}: line {lineno}: {_show(cell)} is not a number{hint}")


# ---------------------------------------------------------------------------------------------
# the table reader
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Table:
    """The rows of a text table, in file order, and the line each came from.

    Attributes
    ----------
    values : (n, k) float64, C-contiguous
        The wanted columns of every data row, NaN and infinite values included.
    label : str
        The file as messages name it (``"scan 'a.xyz'"``).
    line : callable
        ``line(i)``: the line number of row ``i`` (found again in the text when first asked
        for after a fast read, so keep it to error and warning paths).
    """

    values: Array
    label: str
    line: Callable[[int], int]

    def where(self, row: int) -> str:
        """``"line 12"``: where row ``row`` is, for a message."""
        return f"line {self.line(row)}"


@dataclass(frozen=True)
class _Layout:
    """Where the data rows of a table start and which of their cells are wanted."""

    index: tuple[int, ...]  # position in a row of each wanted column
    ncols: int | None  # the cells every row holds; None: at least ``need``
    need: int
    header: bool  # whether the first row named the columns
    skip: int  # lines of the text before the data rows (header and count line included)
    lead: tuple[str, int] | None  # what precedes the data and its line: ("a header", 1)
    first: tuple[int, str] | None  # the first data row, None when there is none


def _layout(
    text: str,
    rows: Iterator[tuple[int, str]],
    columns: tuple[str, ...],
    label: str,
    *,
    header: bool,
    extra_columns: bool,
    count_line: bool,
    positions: tuple[int, ...],
    first_lineno: int,
    skip_lines: int,
    whole_file: bool,
) -> _Layout:
    """Read the leading rows: point count, header (or none), first data row.

    ``rows`` is left positioned after the first data row.
    """
    k = len(columns)
    plain = _Layout(positions, None if extra_columns else k, max(positions) + 1, False,
                    skip_lines, None, None)  # fmt: skip
    first = next(rows, None)
    if first is None:
        if whole_file:
            raise InputError(
                f"{label} is empty" + (" (only blank lines and comments)" if text.strip() else "")
            )
        return plain
    lead, skip = None, skip_lines
    if count_line and _COUNT.fullmatch(first[1]):
        lead, skip = ("the point count", first[0]), first[0] - first_lineno + 1
        first = next(rows, None)
        if first is None:
            return _Layout(plain.index, plain.ncols, plain.need, False, skip, lead, None)
    lineno, body = first
    cells = _SPLIT.split(body)
    if header and any(c and not _is_number(c) for c in cells):
        names = [c.strip().strip("\"'").strip().lower() for c in cells]
        if names[0] == "//":  # CloudCompare writes //X,Y,Z,R,G,B (or // X Y Z)
            names = names[1:]
        elif names[0].startswith("//"):
            names[0] = names[0][2:].strip()
        missing = [c for c in columns if c not in names]
        if not missing:
            for c in columns:
                if names.count(c) > 1:
                    raise InputError(f"{label}: line {lineno}: the header names column {c} twice")
            index = tuple(names.index(c) for c in columns)
            return _Layout(
                index, None if extra_columns else len(names), max(index) + 1, True,
                lineno - first_lineno + 1, ("a header", lineno), next(rows, None),
            )  # fmt: skip
        if not any(_is_number(c) for c in cells):
            partly = f" (no column {_names(tuple(missing))})" if len(missing) < k else ""
            hint = _SEPARATORS if ";" in body else _kind(text[:256].encode())
            at_least = "at least " if extra_columns else ""
            raise InputError(
                f"{label}: line {lineno}: expected a header naming columns {_names(columns)},"
                f" or {at_least}{_COUNT_WORDS.get(k, str(k))} numbers, got {_show(body)}"
                f"{partly}{hint}"
            )
        # else a data row with a bad cell: the row checks name it
    return _Layout(plain.index, plain.ncols, plain.need, False, skip, lead, first)


def _fast_rows(
    path: str | os.PathLike[str],
    text: str,
    layout: _Layout,
    *,
    offset: int,
    max_rows: int | None,
    comments: str | None,
) -> Array | None:
    """The wanted columns as NumPy's C reader parses them, or None when it refuses them.

    Two tries, each giving the careful pass's cells whenever NumPy accepts the file:

    1. Split at the separator of the first data row, converting every cell up to the last
       wanted one (all of them without ``extra_columns``): a cell holding the other separator,
       or an empty one, is not a number, so a file that mixes them is refused. Only the wanted
       cells are converted when the text holds no other separator at all. Read from disk
       (faster than from the text) for a whole file.
    2. Commas read as whitespace, which is the careful pass's split when no cell is empty, and
       only the wanted cells converted: rows that mix separators, text in ignored columns.
    """
    assert layout.first is not None
    exact = layout.ncols is not None
    source: str | io.StringIO = os.fspath(path) if offset == 0 else io.StringIO(text)
    delimiter = "," if "," in layout.first[1] else None
    upto = tuple(range(layout.need))
    # A cell holding the other separator must be refused by NumPy, not split differently from
    # the careful pass: unless the text has no such cell, every cell up to the last wanted one
    # is converted.
    other: bool | None = None  # whether the text may hold one; not looked at yet
    if exact or sorted(layout.index) == list(upto):
        usecols = None if exact else upto
    else:
        other = _other_separator(text, layout.skip, delimiter)
        usecols = upto if other else layout.index
    values = _loadtxt(source, layout, delimiter, usecols, max_rows, comments)
    if values is not None:
        if usecols == layout.index or layout.index == tuple(range(values.shape[1])):
            return values
        return values[:, layout.index]
    if other is None:
        other = _other_separator(text, layout.skip, delimiter)
    if not other:
        return None  # the second try would split and convert the same cells
    if _has_empty_cell(text, _line_start(text, layout.skip), trailing=exact):
        return None
    source = io.StringIO(text.replace(",", " "))  # the text has commas: the other separator
    values = _loadtxt(source, layout, None, None if exact else layout.index, max_rows, comments)
    if values is None or not exact:
        return values
    return values[:, layout.index]


def _other_separator(text: str, skip: int, delimiter: str | None) -> bool:
    """Whether the text after ``skip`` lines may hold a cell with the other separator in it.

    Commas in a file split at whitespace; whitespace other than line ends in one split at
    commas (only ASCII text is looked at; any other counts as may).
    """
    start = _line_start(text, skip)
    if delimiter is None:
        return text.find(",", start) >= 0
    return not text.isascii() or any(text.find(c, start) >= 0 for c in " \t\v\f\x1c\x1d\x1e\x1f")


def _loadtxt(
    source: str | io.StringIO,
    layout: _Layout,
    delimiter: str | None,
    usecols: tuple[int, ...] | None,
    max_rows: int | None,
    comments: str | None,
) -> Array | None:
    """``np.loadtxt`` of the data rows, None when it refuses them (or the row length is off)."""
    try:
        with warnings.catch_warnings():  # max_rows with blank lines: a NumPy behaviour note
            warnings.simplefilter("ignore", UserWarning)
            values = np.loadtxt(
                source,
                dtype=np.float64,
                comments=comments,
                delimiter=delimiter,
                skiprows=layout.skip,
                usecols=usecols,
                max_rows=max_rows,
                ndmin=2,
                encoding="utf-8-sig",
            )
    except (ValueError, OSError):  # UnicodeDecodeError is a ValueError
        return None
    if layout.ncols is not None and values.shape[1] != layout.ncols:
        return None
    return values


def _line_start(text: str, lines: int) -> int:
    """Index in ``text`` of the start of line ``lines`` (0-based)."""
    start = 0
    for _ in range(lines):
        start = text.find("\n", start) + 1
        if start == 0:
            return len(text)
    return start


def _has_empty_cell(text: str, start: int, *, trailing: bool) -> bool:
    """Whether a line of ``text[start:]`` has an empty comma-separated cell.

    An empty cell after the last comma of a row (``1,2,3,``) only counts with ``trailing``:
    with extra columns allowed it is an ignored cell, and a wanted one that went missing
    leaves its row short, which NumPy refuses.
    """
    return bool(
        _EMPTY_CELL.search(text, start)
        or _LEADING_COMMA.match(text, start)
        or _LEADING_COMMA_LINE.search(text, start)
        or (trailing and _TRAILING_COMMA.search(text, start))
    )


def _careful_rows(
    text: str,
    layout: _Layout,
    columns: tuple[str, ...],
    label: str,
    *,
    first_lineno: int,
    max_rows: int | None,
    comments: str | None,
) -> tuple[Array, list[int]]:
    """Every data row split and checked in Python: the values and their lines.

    Raises the :class:`InputError` of the first row, in file order, with the wrong number of
    cells or a wanted cell that is not a number.
    """
    assert layout.first is not None
    index, ncols, need = layout.index, layout.ncols, layout.need
    lines = text.split("\n")
    start = layout.first[0] - first_lineno
    # Without empty cells, commas read as spaces split a row as _SPLIT does, several times faster.
    plain = not _has_empty_cell(text, _line_start(text, start), trailing=True)
    parts: list[Array] = []
    cells_of: list[str] = []  # the wanted cells of the rows not converted yet
    linenos: list[int] = []
    for lineno, line in enumerate(itertools.islice(lines, start, None), start + first_lineno):
        if comments and comments in line:
            line = line.split(comments, 1)[0]
        body = line.strip()
        if not body:
            continue
        if max_rows is not None and len(linenos) >= max_rows:
            break
        if "," not in body:
            cells = body.split()
        else:
            cells = body.replace(",", " ").split() if plain else _SPLIT.split(body)
        n = len(cells)
        if n != ncols if ncols is not None else n < need:
            _convert(cells_of, linenos, lines, columns, label, first_lineno, comments)
            raise _count_error(label, lineno, body, n, layout, columns, not linenos)
        cells_of.extend([cells[j] for j in index])
        linenos.append(lineno)
        if len(cells_of) >= _CHUNK_CELLS:  # convert as we go: a bad cell is found near where it is
            parts.append(_convert(cells_of, linenos, lines, columns, label, first_lineno, comments))
            cells_of.clear()
    parts.append(_convert(cells_of, linenos, lines, columns, label, first_lineno, comments))
    return np.concatenate(parts).reshape(-1, len(columns)), linenos


def _convert(
    cells: list[str],
    linenos: list[int],
    lines: list[str],
    columns: tuple[str, ...],
    label: str,
    first_lineno: int,
    comments: str | None,
) -> Array:
    """``cells`` (the wanted cells of the last rows of ``linenos``) as floats, or the error.

    Raises the :class:`InputError` naming the first of them that is not a number.
    """
    try:
        return np.fromiter(map(float, cells), dtype=np.float64, count=len(cells))
    except ValueError:
        pass
    bad = next(i for i, cell in enumerate(cells) if not _is_number(cell))
    row, col = divmod(bad, len(columns))
    lineno = linenos[len(linenos) - len(cells) // len(columns) + row]
    line = lines[lineno - first_lineno]
    body = (line.split(comments, 1)[0] if comments else line).strip()
    raise _cell_error(label, lineno, cells[bad], columns[col], body)


def _count_error(
    label: str,
    lineno: int,
    body: str,
    n: int,
    layout: _Layout,
    columns: tuple[str, ...],
    first: bool,
) -> InputError:
    """The one-line error for a row with the wrong number of cells."""
    k = len(columns)
    wanted = layout.ncols if layout.ncols is not None else layout.need
    # On a first row that was not a header, say what the numbers are.
    named = f" ({' '.join(columns)})" if first and not layout.header and wanted == k else ""
    hint = _SEPARATORS if ";" in body else ""
    if layout.ncols is None:
        expected = f"at least {wanted} values{named}"
    else:
        per = " (one per header column)" if layout.header else ""
        expected = f"{wanted} values{per}{named}"
        if not hint and not layout.header and n > wanted:
            hint = f"; to use some of the columns, add a header naming {_names(columns)}"
    return InputError(f"{label}: line {lineno}: expected {expected}, got {n} ({_show(body)}){hint}")


def load_table(
    path: str | os.PathLike[str],
    columns: tuple[str, ...],
    *,
    what: str,
    header: bool = True,
    extra_columns: bool = False,
    count_line: bool = False,
    positions: tuple[int, ...] | None = None,
    offset: int = 0,
    first_lineno: int = 1,
    skip_lines: int = 0,
    max_rows: int | None = None,
    comments: str | None = "#",
    min_rows: int = 0,
) -> Table:
    """Read the named numeric columns of a text table, every row (NaN rows included).

    Cells are separated by commas (spaces around them ignored) or whitespace, in any mix;
    ``comments`` starts a comment that runs to the end of its line; blank lines are skipped.
    A first row holding a cell that is neither empty nor a number is a header, which must name
    every one of ``columns`` (once; any order or case; quotes and a leading ``//`` removed);
    other header columns are ignored and their cells need not be numbers.

    Parameters
    ----------
    path : str or path-like
        The file.
    columns : tuple of str
        The lower-case names of the wanted columns, in the order of the result
        (``("x", "y", "z")``).
    what : str
        What the file is, for messages: ``"points file"`` gives ``points file 'p.csv' ...``.
    header : bool, default True
        Whether the first row may be a header. Without one, the columns are at ``positions``.
    extra_columns : bool, default False
        False: every row holds exactly one cell per header column, or without a header exactly
        ``len(columns)`` cells. True: rows may hold more cells (a scan's colours, intensities,
        normals), which are ignored, and are only required to reach the last wanted column.
    count_line : bool, default False
        Skip a first row holding only an integer (the point count of a ``.pts`` file).
    positions : tuple of int, optional
        Where the wanted columns are in a row without a header (0-based); default
        ``0 .. len(columns) - 1``. Positions past ``len(columns)`` need ``extra_columns``.
    offset : int, default 0
        Byte at which the table starts, for the text data after a format's own header (an
        ASCII PLY's vertices). From 0 the whole file is the table and being empty is an error.
    first_lineno : int, default 1
        The line number of the line at ``offset``, for messages.
    skip_lines : int, default 0
        Lines after ``offset`` that are not part of the table (another element's records).
    max_rows : int, optional
        Read at most this many data rows; later lines are not looked at. Any count is safe:
        no more memory is set aside than the text's lines need.
    comments : str or None, default "#"
        The comment character; None for formats without comments.
    min_rows : int, default 0
        With 1 or more, a file whose header or point count is followed by no data rows raises
        :class:`InputError`; with 0 it gives an empty table.

    Returns
    -------
    table : Table
        ``table.values`` is ``(n, len(columns))`` float64 in file order; ``table.line(i)`` and
        ``table.where(i)`` say where row ``i`` is.

    Raises
    ------
    InputError
        With a one-line message naming the file (and the line, where one is to blame): missing
        file, a directory, unreadable, UTF-16, not UTF-8 text, NUL bytes (binary), empty, a first
        row that is neither a header naming ``columns`` nor numbers, a column named twice, only
        a header or point count (with ``min_rows``), a row with the wrong number of cells, or a
        wanted cell that is not a number (empty, a word, numbers joined by semicolons).

    Notes
    -----
    NumPy's C reader parses the rows: split at the separator of the first data row, and if
    that fails with commas read as whitespace (rows mixing separators, text in ignored
    columns). A file it refuses both ways is read again row by row in Python, which reads it
    the same way where NumPy was only stricter (empty cells in ignored columns, ``1_000``) or
    stops at the first bad row. So the error in a large file is found after up to three
    passes, a few seconds for a million rows.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> f = pathlib.Path(tempfile.mkdtemp()) / "scan.csv"
    >>> _ = f.write_text("//X,Y,Z,R,G,B\\n1,0,1,255,0,0\\n0.5,0.5,0.7071,0,255,0\\n")
    >>> t = load_table(f, ("x", "y", "z"), what="scan", extra_columns=True)
    >>> t.values.tolist(), t.where(1)
    ([[1.0, 0.0, 1.0], [0.5, 0.5, 0.7071]], 'line 3')
    """
    label = _file_label(what, path)
    text = _read_text(path, label, offset)
    rows = _rows(text, first_lineno=first_lineno, skip=skip_lines, comments=comments)
    layout = _layout(
        text, rows, columns, label, header=header, extra_columns=extra_columns,
        count_line=count_line, positions=positions or tuple(range(len(columns))),
        first_lineno=first_lineno, skip_lines=skip_lines, whole_file=offset == 0,
    )  # fmt: skip
    if layout.first is None:
        if min_rows > 0 and layout.lead is not None:
            what_, at = layout.lead
            raise InputError(f"{label} has no data rows, only {what_} (line {at})")
        return Table(np.empty((0, len(columns))), label, lambda i: first_lineno + i)
    if max_rows is not None:
        # NumPy sets memory aside for max_rows rows at once: no more rows than the text has
        # lines, whatever count a format's header gave
        max_rows = min(max_rows, text.count("\n") + 1)
    values = _fast_rows(path, text, layout, offset=offset, max_rows=max_rows, comments=comments)
    if values is None:
        values, lines = _careful_rows(
            text, layout, columns, label, first_lineno=first_lineno, max_rows=max_rows,
            comments=comments,
        )  # fmt: skip
        return Table(values, label, lines.__getitem__)

    def line(i: int) -> int:
        start = _line_start(text, layout.skip)
        if not (
            (comments and text.find(comments, start) >= 0)
            or _BLANK_FIRST_LINE.match(text, start)
            or _BLANK_LINE.search(text, start)
        ):  # every line a data row
            return first_lineno + layout.skip + i
        again = _rows(text, first_lineno=first_lineno, skip=layout.skip, comments=comments)
        return next(itertools.islice(again, i, None))[0]

    return Table(values, label, line)


def drop_nonfinite(
    values: Array,
    label: str,
    where: Callable[[int], str],
    *,
    noun: str = "row",
    min_rows: int = 1,
    stacklevel: int = 1,
) -> Array:
    """Drop the rows holding NaN or infinite values, with one warning that counts them.

    Parameters
    ----------
    values : (n, k) float
        The rows.
    label : str
        The file as messages name it (``"scan 'a.xyz'"``).
    where : callable
        ``where(i)`` says where row ``i`` comes from (``"line 12"``, ``"vertex 7"``); asked
        only for the first dropped row.
    noun : str, default "row"
        What a row is, for the messages: ``"row"`` (tables) or ``"point"`` (scans).
    min_rows : int, default 1
        Fewest finite rows accepted; fewer raise :class:`InputError` (0: the caller checks).
    stacklevel : int, default 1
        Which caller the warning is attributed to: 1 the function calling this one, 2 its
        caller, and so on.

    Returns
    -------
    finite : (m, k) float64, C-contiguous
        The finite rows, in order.

    Raises
    ------
    InputError
        When fewer than ``min_rows`` rows are left: none at all, all non-finite, or too few.

    Warns
    -----
    UserWarning
        When rows were dropped: how many, how many are left, and where the first was.
    """
    n = len(values)
    finite = finite_rows(values) if n else None
    kept = n if finite is None else int(np.count_nonzero(finite))
    if kept < min_rows:
        if n == 0:
            raise InputError(f"{label} has no {noun}s")
        if kept == 0:
            # A table counts its rows in the message; a scan has said "points" already.
            counted = f"{n} {noun}(s)" if noun == "row" else str(n)
            raise InputError(
                f"{label} has no usable {noun}s: all {counted} have NaN or infinite values"
            )
        raise InputError(
            f"{label} has {kept} usable {noun}(s) ({n - kept} dropped with NaN or infinite"
            f" values); at least {min_rows} needed"
        )
    if finite is None or kept == n:
        return np.ascontiguousarray(values, dtype=np.float64)
    warnings.warn(
        f"{label}: dropped {n - kept} {noun}(s) with NaN or infinite values, {kept} left (the"
        f" first at {where(int(np.argmin(finite)))})",
        UserWarning,
        stacklevel=stacklevel + 1,
    )
    return np.ascontiguousarray(values[finite], dtype=np.float64)


def read_table(
    path: str | os.PathLike[str],
    columns: tuple[str, ...],
    *,
    what: str,
    min_rows: int = 0,
    stacklevel: int = 2,
) -> Array:
    """Read the finite rows of the named columns of a text table (:func:`load_table`).

    Parameters
    ----------
    path : str or path-like
        The file.
    columns : tuple of str
        The lower-case column names wanted, in the order of the result (``("u", "v")``).
        Without a header the file holds exactly these columns, in this order.
    what : str
        What the file is, for messages: ``"points file"`` gives ``points file 'p.csv' ...``.
    min_rows : int, default 0
        Fewest finite rows accepted; fewer raise :class:`InputError` (0: the caller checks).
    stacklevel : int, default 2
        ``stacklevel`` of the warning about dropped rows, counted from this function (3 points
        at the caller of the public reader that calls this).

    Returns
    -------
    values : (m, len(columns)) float64
        The finite rows, in file order.

    Raises
    ------
    InputError
        As :func:`load_table`, and when fewer than ``min_rows`` finite rows are left.

    Warns
    -----
    UserWarning
        When rows with NaN or infinite values were dropped (one warning, with the count).
    """
    table = load_table(path, columns, what=what, min_rows=min_rows)
    return drop_nonfinite(
        table.values, table.label, table.where, min_rows=min_rows, stacklevel=stacklevel
    )


def read_points(path: str | os.PathLike[str]) -> Array:
    """Read measured 3D points from a text file of ``x,y,z`` rows.

    Cells are separated by commas or whitespace. The first non-blank line may be a header; if
    it is, it must name the columns ``x``, ``y`` and ``z`` (any order, any case; other columns,
    e.g. a label, are ignored and need not be numbers). Without a header every row holds
    exactly three numbers, ``x`` then ``y`` then ``z``. Blank lines and ``#`` comments are
    skipped and a UTF-8 byte order mark is accepted. Rows with a NaN or infinite value are
    dropped with one warning saying how many. Consecutive duplicate points are kept (the spline
    deals with them).

    Parameters
    ----------
    path : str or path-like
        The file.

    Returns
    -------
    points : (n, 3) float
        The finite rows, in file order, ``n >= 1``.

    Raises
    ------
    InputError
        With a one-line message naming the file (and the line, where one is to blame): missing
        file, a directory, unreadable or not UTF-8 text (binary), empty, a header that does not
        name x, y and z, a row with the wrong number of cells, a cell that is not a number, or
        no points left after dropping the non-finite rows.

    Warns
    -----
    UserWarning
        When rows with NaN or infinite values were dropped (one warning, with the count).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> f = pathlib.Path(tempfile.mkdtemp()) / "p.csv"
    >>> _ = f.write_text("x,y,z\\n1,0,1\\n0.5 0.5 0.7071\\n")
    >>> read_points(f).tolist()
    [[1.0, 0.0, 1.0], [0.5, 0.5, 0.7071]]
    """
    return read_table(path, ("x", "y", "z"), what="points file", min_rows=1, stacklevel=3)
