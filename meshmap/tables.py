"""Reading small tables of numbers typed or exported by people: measured ``x,y,z`` points.

:func:`read_points` reads the points a spline on a surface must pass through (``meshmap spline
points.csv``). The same careful reader, :func:`read_table`, also reads the ``u,v`` rows of a
user pattern (:func:`meshmap.patterns.read_polyline_csv`), so both accept the same files and
fail with the same kind of one-line message:

* cells separated by commas or whitespace (``1, 2, 3``, ``1 2 3``, tabs);
* an optional header on the first row naming the columns (any order, any case, quotes
  allowed, other columns ignored); without one every row holds exactly the needed numbers;
* blank lines and ``#`` comments (whole lines or the end of a line) skipped, a UTF-8 byte order
  mark and Windows line ends accepted;
* rows with NaN or infinite values dropped with one warning that counts them;
* every problem an :class:`~meshmap.errors.InputError` naming the file and, where it applies,
  the line.
"""

from __future__ import annotations

import os
import re
import warnings
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from meshmap.errors import InputError

Array = NDArray[np.float64]

__all__ = ["read_points", "read_table"]

#: A comma with optional spaces around it, or a run of whitespace.
_SPLIT = re.compile(r"\s*,\s*|\s+")
#: Two commas with only spaces between: an empty cell.
_EMPTY_CELL = re.compile(r",[^\S\n]*,")
#: Longest piece of a line quoted back in a message.
_SHOWN = 60
_COUNT_WORDS = {1: "one", 2: "two", 3: "three", 4: "four"}


def _show(text: str) -> str:
    """``repr`` of ``text``, shortened for a one-line message."""
    if len(text) > _SHOWN:
        text = text[: _SHOWN - 3] + "..."
    return repr(text)


def _has_empty_cell(text: str) -> bool:
    """Whether ``text`` (stripped lines joined by newlines) has an empty comma-separated cell."""
    return bool(
        text.startswith(",")
        or text.endswith(",")
        or "\n," in text
        or ",\n" in text
        or _EMPTY_CELL.search(text)
    )


def _is_number(cell: str) -> bool:
    try:
        float(cell)
    except ValueError:
        return False
    return True


_SEPARATORS = " (cells are separated by commas or whitespace, not semicolons)"


def _cell_error(label: str, lineno: int, cell: str, col: str | None, line: str) -> InputError:
    """The one-line error for a cell that is not a number."""
    where = f" (column {col})" if col else ""
    if not cell:
        return InputError(f"{label}: line {lineno}: empty cell{where} in {_show(line)}")
    hint = _SEPARATORS if ";" in cell else where
    return InputError(f"{label}: line {lineno}: {_show(cell)} is not a number{hint}")


def _names(columns: tuple[str, ...]) -> str:
    """``("x", "y", "z")`` -> ``"x, y and z"``."""
    return columns[0] if len(columns) == 1 else ", ".join(columns[:-1]) + " and " + columns[-1]


def _existing_file(path: str | os.PathLike[str], label: str) -> Path:
    """The path, or :class:`InputError` if it is missing or a directory."""
    p = Path(path)
    if p.is_dir():
        raise InputError(f"{label} is a directory, not a file")
    if not p.exists():
        raise InputError(f"{label} not found")
    return p


def _read_text(path: str | os.PathLike[str], label: str) -> str:
    """The file's text as UTF-8 (BOM removed, line ends normalised) or :class:`InputError`."""
    p = _existing_file(path, label)
    try:
        raw = p.read_bytes()
    except OSError as err:
        raise InputError(f"{label} cannot be read ({err.strerror or err})") from None
    if raw.startswith((b"\xff\xfe", b"\xfe\xff")):
        raise InputError(f"{label} is UTF-16 text; save it as UTF-8 (plain CSV) text")
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as err:
        raise InputError(
            f"{label} is not UTF-8 text (byte 0x{raw[err.start]:02x} at offset {err.start});"
            " is it a binary file?"
        ) from None
    if "\x00" in text:
        raise InputError(f"{label} looks like a binary file (it contains NUL bytes), not text")
    return text.replace("\r\n", "\n").replace("\r", "\n")


def read_table(
    path: str | os.PathLike[str],
    columns: tuple[str, ...],
    *,
    what: str,
    min_rows: int = 0,
    stacklevel: int = 2,
) -> Array:
    """Read the named numeric columns of a small text table (shared by the file readers).

    Parameters
    ----------
    path : str or path-like
        The file.
    columns : tuple of str
        The lower-case column names wanted, in the order of the result (``("u", "v")``).
        Without a header the file holds exactly these columns, in this order.
    what : str
        What the file is, for messages: ``"points file"`` gives ``points file 'p.csv' ...``.
    min_rows : int
        Fewest finite rows accepted; fewer raise :class:`InputError` (0: the caller checks).
    stacklevel : int
        ``stacklevel`` of the warning about dropped rows, counted from this function (3 points
        at the caller of the public reader that calls this).

    Returns
    -------
    values : (m, len(columns)) float
        The finite rows, in file order.

    Raises
    ------
    InputError
        Missing file, directory, unreadable or not UTF-8 text, empty, a first line that is
        neither a header naming ``columns`` nor numbers, a row with the wrong number of cells,
        a cell that is not a number, or fewer than ``min_rows`` finite rows.
    """
    name = os.fspath(path)
    label = f"{what} {str(name)!r}"
    text = _read_text(path, label)
    rows = []
    for lineno, line in enumerate(text.split("\n"), start=1):
        body = line.split("#", 1)[0].strip()
        if body:
            rows.append((lineno, body))
    if not rows:
        raise InputError(
            f"{label} is empty" + (" (only blank lines and comments)" if text.strip() else "")
        )

    k = len(columns)
    count = _COUNT_WORDS.get(k, str(k))
    first_line, first = rows[0]
    cells = _SPLIT.split(first)
    header: list[str] | None = None
    if all(_is_number(c) for c in cells):
        ncols, index = k, list(range(k))
    else:
        header = [c.strip().strip("\"'").strip().lower() for c in cells]
        missing = [c for c in columns if c not in header]
        if missing:
            if any(_is_number(c) for c in cells):  # a data row with a bad cell, not a header
                j = next(j for j, c in enumerate(cells) if not _is_number(c))
                col = columns[j] if j < k and len(cells) == k else None
                raise _cell_error(label, first_line, cells[j], col, first)
            partly = f" (no column {_names(tuple(missing))})" if len(missing) < k else ""
            hint = _SEPARATORS if ";" in first else ""
            raise InputError(
                f"{label}: line {first_line}: expected a header naming columns"
                f" {_names(columns)}, or {count} numbers, got {_show(first)}{partly}{hint}"
            )
        for c in columns:
            if header.count(c) > 1:
                raise InputError(f"{label}: line {first_line}: the header names column {c} twice")
        ncols, index = len(header), [header.index(c) for c in columns]
        rows = rows[1:]

    bodies = [body for _, body in rows]
    if _has_empty_cell("\n".join(bodies)):
        split = [_SPLIT.split(body) for body in bodies]
    else:  # no empty cells: the same cells as _SPLIT, several times faster
        split = [body.replace(",", " ").split() for body in bodies]
    for (lineno, body), row in zip(rows, split):
        if len(row) != ncols:
            per = " (one per header column)" if header is not None else ""
            if ";" in body:
                hint = _SEPARATORS
            elif header is None and len(row) > ncols:
                hint = f"; to use some of the columns, add a header naming {_names(columns)}"
            else:
                hint = ""
            raise InputError(
                f"{label}: line {lineno}: expected {ncols} values{per}, got {len(row)}"
                f" ({_show(body)}){hint}"
            )
    flat = [row[j] for row in split for j in index]
    try:
        values = np.fromiter(map(float, flat), dtype=np.float64, count=len(flat)).reshape(-1, k)
    except ValueError:
        for (lineno, body), row in zip(rows, split):
            for col, j in zip(columns, index):
                if not _is_number(row[j]):
                    raise _cell_error(label, lineno, row[j], col, body) from None
        raise  # pragma: no cover - float() accepted every cell after all

    finite = np.all(np.isfinite(values), axis=1)
    kept = int(np.count_nonzero(finite))
    dropped = len(values) - kept
    if kept < min_rows:
        if not rows:
            raise InputError(f"{label} has no data rows, only a header (line {first_line})")
        if kept == 0 and dropped:
            raise InputError(
                f"{label} has no usable rows: all {dropped} row(s) have NaN or infinite values"
            )
        raise InputError(
            f"{label} has {kept} usable row(s) ({dropped} dropped with NaN or infinite values);"
            f" at least {min_rows} needed"
        )
    if dropped:
        at = rows[int(np.argmin(finite))][0]
        warnings.warn(
            f"{label}: dropped {dropped} row(s) with NaN or infinite values (the first at line"
            f" {at})",
            UserWarning,
            stacklevel=stacklevel,
        )
    return np.ascontiguousarray(values[finite])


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
