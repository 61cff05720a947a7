"""meshmap.tables: the text-table reader behind read_points and what shares it."""

from __future__ import annotations

import doctest
import pathlib
import warnings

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


def test_docstring_examples():
    assert doctest.testmod(tables, raise_on_error=False).failed == 0
