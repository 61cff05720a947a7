"""meshmap.tables: the text-table reader behind read_points and what shares it."""

from __future__ import annotations

import contextlib
import doctest
import pathlib
import random
import warnings
from unittest import mock

import numpy as np
import pytest

from meshmap import tables
from meshmap.errors import InputError, MeshmapError
from meshmap.patterns import read_polyline_csv
from meshmap.tables import read_points

POINTS = [[0.0, 0.0, 1.0], [3.0, 0.0, -2.5], [3.0, 4.0, 1e-3], [-1.0, 1.0, 0.0]]


def write(tmp_path, content, name="points.csv"):
    path = tmp_path / name
    if isinstance(content, bytes):
        path.write_bytes(content)
    else:
        path.write_bytes(content.encode("utf-8"))
    return str(path)


def read_quietly(path):
    """read_points with every warning turned into an error."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        return read_points(path)


# ---------------------------------------------------------------------------------------------
# files that are read
# ---------------------------------------------------------------------------------------------

@pytest.mark.parametrize("text", [
    "x,y,z\n0,0,1\n3,0,-2.5\n3,4,1e-3\n-1,1,0\n",
    "0,0,1\n3,0,-2.5\n3,4,1e-3\n-1,1,0\n",  # no header
    "0 0 1\n3   0 -2.5\n3\t4\t1e-3\n-1 1 0\n",  # whitespace
    "0, 0 ,1\n3 ,0, -2.5\n3, 4 1e-3\n-1 ,1,0\n",  # commas with spaces, even mixed
    "X, Y, Z\n0, 0, 1\n\n3, 0, -2.5\n   \n3, 4, 0.001\n-1, 1, 0\n",  # case, blank lines
    "z,x,y\n1,0,0\n-2.5,3,0\n1e-3,3,4\n0,-1,1\n",  # columns ordered by name
    'label,"x",y,t,"z"\np0,0,0,0.0,1\np1,3,0,n/a,-2.5\np2,3,4,,1e-3\np3,-1,1,x,0\n',  # extra
    "\ufeffx,y,z\r\n0,0,1\r\n3,0,-2.5\r\n3,4,1e-3\r\n-1,1,0\r\n",  # BOM and CRLF
    "# measured 2026-12-14\nx,y,z  # mm\n# first\n0,0,1\n3,0,-2.5 # ok\n3,4,1e-3\n-1,1,0\n#\n",
    "+0,-0,1.\n3e0,.0,-2.5\n3,4,1E-3\n-1,1,0\n",  # number spellings
    "0,0,1\r3,0,-2.5\r3,4,1e-3\r-1,1,0",  # old Mac line ends, no final newline
])
def test_reads_with_and_without_header(tmp_path, text):
    pts = read_quietly(write(tmp_path, text))
    assert pts.dtype == np.float64 and pts.shape == (4, 3) and pts.flags["C_CONTIGUOUS"]
    np.testing.assert_array_equal(pts, POINTS)


def test_one_point_and_path_objects(tmp_path):
    path = write(tmp_path, "x y z\n1 2 3\n")
    np.testing.assert_array_equal(read_quietly(path), [[1.0, 2.0, 3.0]])
    np.testing.assert_array_equal(read_quietly(tmp_path / "points.csv"), [[1.0, 2.0, 3.0]])


def test_consecutive_duplicates_are_kept(tmp_path):
    pts = read_quietly(write(tmp_path, "1,2,3\n1,2,3\n1,2,3\n4,5,6\n1,2,3\n"))
    np.testing.assert_array_equal(pts, [[1, 2, 3]] * 3 + [[4, 5, 6], [1, 2, 3]])


def test_nan_and_inf_rows_dropped_with_one_counting_warning(tmp_path):
    path = write(tmp_path, "x,y,z\n0,0,1\nnan,1,1\n3,0,-2.5\n3,inf,0\n3,4,1e-3\n-1,1,0\n"
                           "1,-inf,NaN\n")
    with pytest.warns(UserWarning, match=r"dropped 3 row\(s\) with NaN") as record:
        pts = read_points(path)
    assert len(record) == 1
    message = str(record[0].message)
    assert "points.csv" in message and "line 3" in message and "\n" not in message
    assert record[0].filename == __file__  # the warning points at the caller
    np.testing.assert_array_equal(pts, POINTS)


def test_nan_in_an_ignored_column_is_not_a_dropped_row(tmp_path):
    pts = read_quietly(write(tmp_path, "x,y,z,w\n1,2,3,nan\n4,5,6,inf\n"))
    np.testing.assert_array_equal(pts, [[1, 2, 3], [4, 5, 6]])


def test_many_rows(tmp_path, rng):
    pts = rng.normal(size=(20000, 3)) * [1.0, 1e3, 1e-3]
    path = tmp_path / "many.csv"
    np.savetxt(path, pts, delimiter=", ", header="x, y, z", comments="", fmt="%.17g")
    np.testing.assert_array_equal(read_quietly(path), pts)
    np.savetxt(path, pts, delimiter=" ", fmt="%.17g")
    np.testing.assert_array_equal(read_quietly(path), pts)


# ---------------------------------------------------------------------------------------------
# files that are refused: one line, naming the file (and the line)
# ---------------------------------------------------------------------------------------------

@pytest.mark.parametrize("content,needle", [
    ("", "is empty"),
    ("\n  \n# only a comment\n\n", "is empty (only blank lines and comments)"),
    ("x,y,z\n", "no data rows, only a header (line 1)"),
    ("# c\nx,y,z\n\n# nothing\n", "no data rows, only a header (line 2)"),
    ("a,b,c\n0,0,0\n", "line 1: expected a header naming columns x, y and z, or three numbers"),
    ("x,y,w\n0,0,0\n", "(no column z)"),
    ("u,v\n0,0\n", "line 1: expected a header naming columns x, y and z"),
    ("x,y,z,X\n0,0,0,0\n", "line 1: the header names column x twice"),
    ("x,y,z\n0,0,0\n1,2\n", "line 3: expected 3 values (one per header column), got 2"),
    ("x,y,z,w\n0,0,0,0\n1,2,3\n", "line 3: expected 4 values (one per header column), got 3"),
    ("0,0,0\n1,2\n", "line 2: expected 3 values, got 2 ('1,2')"),
    ("0,0,0\n\n1,2,3,4\n", "line 3: expected 3 values, got 4"),
    ("0,0,0,0\n", "add a header naming x, y and z"),
    ("0,0,0\n1,2,3,\n", "line 2: expected 3 values, got 4"),  # a trailing comma is a cell
    ("x,y,z\n0,0,0\n1,2,abc\n", "line 3: 'abc' is not a number (column z)"),
    ("z,y,x\n0,0,0\n1,2mm,3\n", "line 3: '2mm' is not a number (column y)"),
    ("0,0,0\n# x\n1,x,3\n", "line 3: 'x' is not a number (column y)"),
    ("1,2,abc\n", "line 1: 'abc' is not a number (column z)"),  # a data row, not a header
    ("0,0,0\n1,,3\n", "line 2: empty cell (column y) in '1,,3'"),
    ("1;2;3\n", "not semicolons"),
    ("0,0,0\n1;2;3\n", "not semicolons"),
    ("x,y,z\nnan,1,1\n1,inf,1\n", "no usable rows: all 2 row(s) have NaN or infinite values"),
    (b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR", "is not UTF-8 text (byte 0x89 at offset 0)"),
    ("x,y,z\n0,0,1\n".encode("utf-8") + b"1,2,\xe93\n", "is not UTF-8 text"),  # latin-1 byte
    ("x,y,z\n0,0,1\n".encode("utf-16"), "is UTF-16 text; save it as UTF-8"),
    (b"x,y,z\n0,0,1\x00\n", "looks like a binary file"),
])
def test_errors_are_one_line_and_name_the_file(tmp_path, content, needle):
    path = write(tmp_path, content, name="my points.csv")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with pytest.raises(InputError) as err:
            read_points(path)
    message = str(err.value)
    assert needle in message
    assert message.startswith(f"points file {path!r}")
    assert "\n" not in message
    assert isinstance(err.value, MeshmapError) and isinstance(err.value, ValueError)


def test_long_lines_are_shortened_in_messages(tmp_path):
    path = write(tmp_path, "0,0,0\n" + ",".join(["1"] * 500) + "\n")
    with pytest.raises(InputError, match=r"line 2: expected 3 values, got 500") as err:
        read_points(path)
    assert len(str(err.value)) < 300 and "..." in str(err.value)


def test_missing_file_and_directory(tmp_path):
    with pytest.raises(InputError, match=r"^points file '.*nope\.csv' not found$"):
        read_points(tmp_path / "nope.csv")
    with pytest.raises(InputError, match="not found"):
        read_points("/no/such/dir/points.csv")
    with pytest.raises(InputError, match=r"^points file '.*' is a directory, not a file$"):
        read_points(str(tmp_path))


def test_unreadable_file(tmp_path, monkeypatch):
    path = write(tmp_path, "0,0,0\n")

    def refuse(self):
        raise PermissionError(13, "Permission denied", str(self))

    monkeypatch.setattr(pathlib.Path, "read_bytes", refuse)  # root could read a chmod 0 file
    with pytest.raises(InputError, match=r"points\.csv' cannot be read \(Permission denied\)$"):
        read_points(path)


def test_pattern_files_share_the_reader(tmp_path):
    # The same reader behind read_polyline_csv: same cells, same kind of messages.
    uv = read_polyline_csv(write(tmp_path, "v u # comment\n1 0\n2,  3\n", "q.csv"))
    np.testing.assert_array_equal(uv, [[0.0, 1.0], [3.0, 2.0]])
    with pytest.raises(InputError, match=r"^pattern file '.*b\.csv' is not UTF-8 text"):
        read_polyline_csv(write(tmp_path, b"\xff\xd8\xff\xe0", "b.csv"))
    with pytest.raises(InputError, match=r"line 2: 'abc' is not a number \(column v\)"):
        read_polyline_csv(write(tmp_path, "0,0\n1,abc\n", "c.csv"))


def test_scans_share_the_reader(tmp_path):
    # A scan's text rows go through the same reader: the same messages for the same rows.
    from meshmap.fitting import load_points

    for text, needle in [
        ("x,y,z\n0,0,0\n1,2,abc\n", "line 3: 'abc' is not a number (column z)"),
        ("0,0,0\n1,,3\n", "line 2: empty cell (column y) in '1,,3'"),
        ("x,y,w\n0,0,0\n", "(no column z)"),
        ("x,y,z,X\n0,0,0,0\n", "line 1: the header names column x twice"),
        ("# c\nx,y,z\n\n# nothing\n", "no data rows, only a header (line 2)"),
        ("0,0,0\n1;2;3\n", "not semicolons"),
    ]:
        for read, name in ((read_points, "p.csv"), (load_points, "s.csv")):
            with pytest.raises(InputError) as err:
                read(write(tmp_path, text, name))
            assert needle in str(err.value), (read, str(err.value))


# ---------------------------------------------------------------------------------------------
# NumPy's fast passes read a file as the careful row-by-row pass does
# ---------------------------------------------------------------------------------------------

_NUMBERS = ["1", "-2.5", "3e2", ".5", "7", "0", "nan", "-inf"]
_GAPS = [",", " ", ", ", "\t", " , "]
# Each turns a clean table into one that a fast pass could misread.
_ODD_CELLS = ["", "abc", "x", "1_0", "p 1", "1;2", "2,3", '"x"']
_ODD_GAPS = [" ,", ",,", ", ,", "  ", ";", "\xa0", ",\t", " ", ","]
_ODD_ENDS = [" # note", ",", ", ", " ", ",,", ";"]
_ODD_STARTS = [",", " ,", ", ", "\t"]
_ODD_LINES = ["", "  ", "# comment", "#,,", ",", "12", "//X,Y,Z", "// x y z", "x,y,z,x", "a b"]


def _odd_table(r: random.Random) -> tuple[str, dict]:
    """A clean table with up to two odd things in it, and how to read it."""
    columns = r.choice([("x", "y", "z"), ("u", "v")])
    header = r.random() < 0.8
    options = {"columns": columns, "header": header, "extra_columns": r.random() < 0.5,
               "count_line": r.random() < 0.3, "min_rows": r.choice([0, 1])}  # fmt: skip
    if not header:  # a table inside another format: columns at given positions, more allowed
        options.update(positions=(1, 3, 4)[: len(columns)], extra_columns=True)
    width = r.randint(len(columns), 5)
    gap = r.choice(_GAPS)
    rows = [[r.choice(_NUMBERS) for _ in range(width)] for _ in range(r.randint(1, 4))]
    if r.random() < 0.5:
        names = list(columns) + ["label", "w", ""][: width - len(columns)]
        rows.insert(0, r.sample(names, len(names)))
    gaps = [[gap] * (len(cells) - 1) for cells in rows]
    starts, ends = [""] * len(rows), [""] * len(rows)
    extra_lines = {}
    for _ in range(r.choice([0, 1, 1, 1, 2])):
        i = r.randrange(len(rows))
        what = r.choice(["cell", "gap", "start", "end", "more", "fewer", "line"])
        if what == "cell":
            rows[i][r.randrange(len(rows[i]))] = r.choice(_ODD_CELLS)
        elif what == "gap" and gaps[i]:
            gaps[i][r.randrange(len(gaps[i]))] = r.choice(_ODD_GAPS)
        elif what == "start":
            starts[i] = r.choice(_ODD_STARTS)
        elif what == "end":
            ends[i] = r.choice(_ODD_ENDS)
        elif what == "more":
            rows[i], gaps[i] = [*rows[i], "9"], [*gaps[i], gap]
        elif what == "fewer" and len(rows[i]) > 1:
            rows[i], gaps[i] = rows[i][:-1], gaps[i][:-1]
        else:
            extra_lines[i] = r.choice(_ODD_LINES)
    lines = []
    for i, (cells, between) in enumerate(zip(rows, gaps)):
        if i in extra_lines:
            lines.append(extra_lines[i])
        row = cells[0] + "".join(g + c for g, c in zip(between, cells[1:]))
        lines.append(starts[i] + row + ends[i])
    return "\n".join(lines) + r.choice(["", "\n"]), options


def _load(path, careful, **options):
    """load_table's rows (with their lines) or its message; ``careful``: no NumPy pass."""
    no_fast_pass = mock.patch.object(tables, "_fast_rows", return_value=None)
    with no_fast_pass if careful else contextlib.nullcontext():
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                t = tables.load_table(path, what="table", **options)
        except InputError as err:
            return str(err)
    return t.values.shape, t.values.tobytes(), [t.line(i) for i in range(len(t.values))]


@pytest.mark.parametrize("seed", range(6))
def test_fast_passes_agree_with_the_careful_pass(tmp_path, seed):
    r = random.Random(seed)
    path = tmp_path / "t.csv"
    for _ in range(250):
        text, options = _odd_table(r)
        path.write_bytes(text.encode("utf-8"))
        assert _load(path, False, **options) == _load(path, True, **options), (text, options)


def test_fast_passes_read_odd_but_valid_tables(tmp_path):
    # Text in an ignored column and separators mixed in a row: read by NumPy, not row by row.
    path = write(tmp_path, "# exported\nlabel,x,y,z\np1,1,2,3\n\np2, 4 5 ,6 # mixed\n")
    with mock.patch.object(tables, "_careful_rows", side_effect=AssertionError("careful pass")):
        t = tables.load_table(path, ("x", "y", "z"), what="scan", extra_columns=True)
    np.testing.assert_array_equal(t.values, [[1, 2, 3], [4, 5, 6]])
    assert [t.where(0), t.where(1)] == ["line 3", "line 5"]
    # ... and a cell with a space is two cells, wherever it is
    with pytest.raises(InputError, match=r"line 3: 'A' is not a number \(column x\)"):
        tables.load_table(write(tmp_path, "label,x,y,z\np1,1,2,3\npoint A,1,2,3\n"),
                          ("x", "y", "z"), what="scan", extra_columns=True)  # fmt: skip


def test_docstring_examples():
    assert doctest.testmod(tables, raise_on_error=False).failed == 0
