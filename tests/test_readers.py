"""Point-cloud readers of ``meshmap fit`` (:mod:`meshmap.fitting.readers`)."""

from __future__ import annotations

import io
import itertools
import os
import re
import tempfile
import time
import warnings
from pathlib import Path
from unittest import mock

import numpy as np
import pytest
import trimesh
from hypothesis import given, settings
from hypothesis import strategies as st

from meshmap._open3d import open3d
from meshmap.errors import InputError, ParameterError
from meshmap.fitting.readers import SUPPORTED_EXTENSIONS, load_points, point_count
from meshmap.fitting.readers import _common as readers

SCANS = Path(__file__).resolve().parents[1] / "data" / "scans"


# --------------------------------------------------------------------------------------------
# writers
# --------------------------------------------------------------------------------------------

_PLY_NAMES = {"i1": "char", "u1": "uchar", "i2": "short", "u2": "ushort", "i4": "int",
              "u4": "uint", "f4": "float", "f8": "double"}  # fmt: skip


def write_ply_binary(path, rec: np.ndarray, *, endian="<", faces=None, before=None, crlf=False):
    """A binary PLY whose vertex element is the structured array ``rec``.

    ``before``: a structured array written as element ``extra`` before the vertices.
    ``faces``: (F, 3) triangles written as ``list uchar int vertex_indices``.
    """
    order = {"<": "binary_little_endian", ">": "binary_big_endian"}[endian]
    lines = ["ply", f"format {order} 1.0", "comment written by the meshmap tests"]
    parts = []
    for name, arr in (("extra", before), ("vertex", rec)):
        if arr is None:
            continue
        lines.append(f"element {name} {len(arr)}")
        for field in arr.dtype.names:
            lines.append(f"property {_PLY_NAMES[arr.dtype[field].str[1:]]} {field}")
        parts.append(arr.astype(arr.dtype.newbyteorder(endian)).tobytes())
    if faces is not None:
        lines += [f"element face {len(faces)}", "property list uchar int vertex_indices"]
        frec = np.empty(len(faces), dtype=[("n", "u1"), ("v", f"{endian}i4", (3,))])
        frec["n"], frec["v"] = 3, faces
        parts.append(frec.tobytes())
    lines.append("end_header")
    sep = "\r\n" if crlf else "\n"
    Path(path).write_bytes((sep.join(lines) + sep).encode() + b"".join(parts))


def write_ply_ascii(path, rec: np.ndarray, *, faces=None, header_extra=()):
    lines = ["ply", "format ascii 1.0", f"element vertex {len(rec)}"]
    lines += [f"property {_PLY_NAMES[rec.dtype[f].str[1:]]} {f}" for f in rec.dtype.names]
    if faces is not None:
        lines += [f"element face {len(faces)}", "property list uchar int vertex_indices"]
    lines += list(header_extra) + ["end_header"]
    body = [" ".join(repr(v.item()) for v in row) for row in rec]
    if faces is not None:
        body += ["3 " + " ".join(map(str, f)) for f in faces]
    Path(path).write_text("\n".join(lines + body) + "\n")


def cloud(n, rng, scale=10.0):
    return rng.normal(scale=scale, size=(n, 3))


def record(xyz, dtype="f4", extra=True):
    """Structured vertex records: intensity before x, y, z; normals and colours after."""
    fields = ([("intensity", "u2")] if extra else []) + [(c, dtype) for c in "xyz"]
    if extra:
        fields += [("nx", "f4"), ("ny", "f4"), ("nz", "f4"), ("red", "u1"), ("green", "u1"),
                   ("blue", "u1")]  # fmt: skip
    rec = np.zeros(len(xyz), dtype=fields)
    for j, c in enumerate("xyz"):
        rec[c] = xyz[:, j]
    if extra:
        rec["intensity"] = np.arange(len(xyz)) % 60000
        rec["nx"] = 1.0
        rec["red"] = 200
    return rec


def as_stored(xyz, dtype):
    return xyz.astype(dtype).astype(np.float64)


def single_line_error(path, **kw) -> str:
    with pytest.raises(InputError) as info:
        load_points(path, **kw)
    msg = str(info.value)
    assert "\n" not in msg
    assert repr(str(path)) in msg, msg
    return msg


# --------------------------------------------------------------------------------------------
# PLY
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("endian", ["<", ">"])
@pytest.mark.parametrize("dtype", ["f4", "f8"])
@pytest.mark.parametrize("extra", [False, True])
def test_binary_ply_round_trip(tmp_path, rng, endian, dtype, extra):
    xyz = cloud(3000, rng)
    f = tmp_path / "scan.ply"
    write_ply_binary(f, record(xyz, dtype, extra), endian=endian)
    calls = []
    got = load_points(f, progress=lambda *a: calls.append(a))
    assert not calls  # small files: no progress reports
    assert got.dtype == np.float64 and got.flags.c_contiguous and got.shape == (3000, 3)
    np.testing.assert_array_equal(got, as_stored(xyz, dtype))
    assert point_count(f) == 3000


@pytest.mark.parametrize("dtype", ["i1", "u1", "i2", "u2", "i4", "u4"])
def test_binary_ply_integer_coordinates(tmp_path, rng, dtype):
    xyz = rng.integers(0, 100, size=(50, 3))
    f = tmp_path / "ints.ply"
    write_ply_binary(f, record(xyz, dtype, extra=False), endian=">")
    np.testing.assert_array_equal(load_points(f), xyz.astype(np.float64))


def test_binary_ply_element_before_vertex_crlf_and_upper_case(tmp_path, rng):
    xyz = cloud(100, rng)
    before = np.zeros(7, dtype=[("a", "f8"), ("b", "u1")])
    before["a"] = 1e300
    f = tmp_path / "SCAN.PLY"
    write_ply_binary(f, record(xyz, "f8"), before=before, crlf=True)
    np.testing.assert_array_equal(load_points(f), xyz)


def test_binary_ply_list_element_before_vertex_falls_back(tmp_path, rng):
    xyz = as_stored(cloud(20, rng), "f4")
    rec = record(xyz, extra=False)
    header = (
        b"ply\nformat binary_little_endian 1.0\nelement camera 1\n"
        b"property list uchar float intrinsics\nelement vertex 20\nproperty float x\n"
        b"property float y\nproperty float z\nend_header\n"
    )
    cam = np.array([2], "u1").tobytes() + np.array([1.5, 2.5], "<f4").tobytes()
    f = tmp_path / "camera_first.ply"
    f.write_bytes(header + cam + rec.tobytes())
    np.testing.assert_array_equal(load_points(f), xyz)


def test_ascii_ply_with_extra_properties_and_faces(tmp_path, rng):
    xyz = np.round(cloud(40, rng), 6)
    rec = record(xyz, "f8")
    faces = np.array([[0, 1, 2], [2, 3, 4]])
    f = tmp_path / "ascii.ply"
    write_ply_ascii(f, rec, faces=faces, header_extra=["comment made by hand"])
    # many vertices compared with min_points: the vertices only
    np.testing.assert_array_equal(load_points(f, min_points=10), xyz)
    assert point_count(f) == 40


def test_ascii_ply_nan_rows_warn_with_line(tmp_path, rng):
    xyz = np.round(cloud(10, rng), 6)
    xyz[[3, 7]] = [np.nan, 0, 0], [0, np.inf, 0]
    f = tmp_path / "nan.ply"
    write_ply_ascii(f, record(xyz, "f8", extra=False))
    with pytest.warns(UserWarning) as rec:
        got = load_points(f)
    assert len(rec) == 1
    msg = str(rec[0].message)
    assert "dropped 2 point(s)" in msg and "8 left" in msg and "line 11" in msg, msg
    np.testing.assert_array_equal(got, np.delete(xyz, [3, 7], axis=0))


def test_binary_ply_nan_rows_warn(tmp_path, rng):
    xyz = cloud(1000, rng)
    xyz[5:10, 2] = np.nan
    f = tmp_path / "nan.ply"
    write_ply_binary(f, record(xyz, "f8"))
    with pytest.warns(UserWarning, match=r"dropped 5 point\(s\).*995 left.*vertex 5"):
        got = load_points(f)
    assert got.shape == (995, 3)


def _on_mesh(points, mesh, tol=1e-9):
    """Whether every point lies on one of the mesh's triangles (to ``tol``)."""
    a, b, c = (mesh.vertices[mesh.faces[:, k]] for k in range(3))
    n = np.cross(b - a, c - a)
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    d = points[:, None, :] - a[None]  # (points, faces, 3)
    near = np.abs(np.einsum("pfk,fk->pf", d, n)) < tol
    e1, e2 = b - a, c - a
    g11, g12, g22 = (e1 * e1).sum(1), (e1 * e2).sum(1), (e2 * e2).sum(1)
    r1, r2 = np.einsum("pfk,fk->pf", d, e1), np.einsum("pfk,fk->pf", d, e2)
    det = g11 * g22 - g12**2
    s, t = (g22 * r1 - g12 * r2) / det, (g11 * r2 - g12 * r1) / det
    inside = (s >= -tol) & (t >= -tol) & (s + t <= 1 + tol)
    return bool(np.all((near & inside).any(axis=1)))


@pytest.mark.parametrize("binary", [True, False])
def test_small_mesh_ply_gets_surface_samples(tmp_path, binary):
    mesh = trimesh.creation.icosphere(subdivisions=1, radius=2.0)
    v = mesh.vertices.astype(np.float32).astype(np.float64)
    mesh = trimesh.Trimesh(v, mesh.faces, process=False)
    f = tmp_path / "ico.ply"
    rec = record(v, "f4", extra=False)
    if binary:
        write_ply_binary(f, rec, endian=">", faces=mesh.faces)
    else:
        write_ply_ascii(f, rec, faces=mesh.faces)
    got = load_points(f, min_points=500, seed=3)
    assert got.shape == (len(v) + 500, 3)
    np.testing.assert_array_equal(got[: len(v)], v)
    assert _on_mesh(got[len(v) :], mesh, tol=1e-6)
    np.testing.assert_array_equal(got, load_points(f, min_points=500, seed=3))
    assert not np.array_equal(got, load_points(f, min_points=500, seed=4))
    # enough vertices, or min_points 0: no samples
    assert load_points(f, min_points=len(v)).shape == (len(v), 3)
    assert load_points(f, min_points=0).shape == (len(v), 3)


def test_large_binary_ply_is_fast_and_reports_progress(tmp_path, rng):
    n = 2_000_000
    xyz = rng.normal(size=(n, 3)).astype(np.float32)
    rec = np.empty(n, dtype=[("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("c", "u1")])
    rec["x"], rec["y"], rec["z"] = xyz.T
    f = tmp_path / "big.ply"
    write_ply_binary(f, rec)
    assert point_count(f) == n
    calls = []
    t0 = time.perf_counter()
    got = load_points(f, progress=lambda done, total: calls.append((done, total)))
    elapsed = time.perf_counter() - t0
    assert elapsed < 1.5, elapsed
    np.testing.assert_array_equal(got, xyz.astype(np.float64))
    assert calls[0] == (0, n) and calls[-1] == (n, n) and len(calls) >= 3
    assert all(a[0] < b[0] for a, b in itertools.pairwise(calls))


# --------------------------------------------------------------------------------------------
# PCD
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("mode", ["ascii", "binary", "binary_compressed"])
def test_pcd_written_by_open3d(tmp_path, rng, mode):
    o3d = open3d()
    xyz = as_stored(cloud(500, rng, scale=1.0), "f4")
    pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(xyz))
    pc.normals = o3d.utility.Vector3dVector(np.tile([0.0, 0.0, 1.0], (500, 1)))
    f = tmp_path / "scan.pcd"
    assert o3d.io.write_point_cloud(
        str(f), pc, write_ascii=mode == "ascii", compressed=mode == "binary_compressed"
    )
    assert f"DATA {mode}" in f.read_bytes()[:400].decode("ascii", "replace")
    got = load_points(f)
    if mode == "ascii":  # Open3D prints 10 significant digits
        np.testing.assert_allclose(got, xyz, rtol=1e-9, atol=1e-12)
    else:
        np.testing.assert_array_equal(got, xyz)
    assert point_count(f) == 500


def test_pcd_binary_mixed_fields(tmp_path, rng):
    xyz = cloud(300, rng)
    rec = np.zeros(300, dtype=[("i", "<u2"), ("x", "<f8"), ("y", "<f8"), ("pad", "u1", (3,)),
                               ("z", "<f8"), ("rgb", "<f4")])  # fmt: skip
    rec["x"], rec["y"], rec["z"] = xyz.T
    header = (
        "# .PCD v0.7\nVERSION 0.7\nFIELDS intensity x y _ z rgb\nSIZE 2 8 8 1 8 4\n"
        "TYPE U F F U F F\nCOUNT 1 1 1 3 1 1\nWIDTH 300\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\n"
        "POINTS 300\nDATA binary\n"
    )
    f = tmp_path / "mixed.pcd"
    f.write_bytes(header.encode() + rec.tobytes())
    np.testing.assert_array_equal(load_points(f), xyz)
    # the same as ASCII, the padding field taking three columns
    rows = [f"{r['i']} {r['x']:.17g} {r['y']:.17g} 0 0 0 {r['z']:.17g} 0" for r in rec]
    f2 = tmp_path / "mixed_ascii.pcd"
    f2.write_text(header.replace("DATA binary", "DATA ascii") + "\n".join(rows) + "\n")
    np.testing.assert_array_equal(load_points(f2), xyz)


# --------------------------------------------------------------------------------------------
# text
# --------------------------------------------------------------------------------------------


def _rows(xyz, extra, sep=" "):
    return "\n".join(
        sep.join([repr(float(a)), repr(float(b)), repr(float(c))] + extra) for a, b, c in xyz
    )


@pytest.mark.parametrize(
    "name, text",
    [
        ("a.xyz", lambda p: _rows(p, ["17", "200", "10", "0"]) + "\n"),
        ("a.txt", lambda p: "# exported\n\n" + _rows(p, ["0.5"], sep="\t") + "\n"),
        ("a.txt", lambda p: _rows(p, ["1", "2"], sep=", ") + "\r\n"),
        ("a.pts", lambda p: f"{len(p)}\n" + _rows(p, ["-1200", "20", "30", "40"]) + "\n"),
        ("a.pts", lambda p: _rows(p, ["-1200", "20", "30", "40"])),
        ("a.csv", lambda p: _rows(p, [], sep=",") + "\n"),
        ("a.csv", lambda p: _rows(p, ["9"], sep=",") + "\n"),
        ("a.csv", lambda p: "x,y,z\n" + _rows(p, [], sep=",") + "\n"),
        (
            "a.csv",
            lambda p: (
                '"label", "Z", X ,y\n'
                + "\n".join(f"p{i},{c:.17g},{a:.17g},{b:.17g}" for i, (a, b, c) in enumerate(p))
                + "\n"
            ),
        ),
        ("a.txt", lambda p: "//X,Y,Z,R,G,B\n" + _rows(p, ["1", "2", "3"], sep=",") + "\n"),
        ("A.XYZ", lambda p: "X Y Z\n" + _rows(p, []) + "\n"),
        (  # pandas' to_csv: an unnamed index column
            "pandas.csv",
            lambda p: (
                ",x,y,z\n" + "\n".join(f"{i}," + _rows([r], [], sep=",") for i, r in enumerate(p))
            ),
        ),
    ],
)
def test_text_formats(tmp_path, rng, name, text):
    xyz = cloud(200, rng)
    f = tmp_path / name
    f.write_text(text(xyz), encoding="utf-8")
    got = load_points(f)
    np.testing.assert_array_equal(got, xyz)
    assert got.flags.c_contiguous
    assert point_count(f) is None


def test_text_nan_rows_warn_once_with_count(tmp_path):
    f = tmp_path / "nan.xyz"
    f.write_text("# c\n1 2 3\nnan 0 0\n4 5 6\n0 inf 0 9\n7 8 9\n")
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        got = load_points(f)
    assert len(rec) == 1 and rec[0].category is UserWarning
    msg = str(rec[0].message)
    assert "dropped 2 point(s)" in msg and "3 left" in msg and "line 3" in msg, msg
    assert repr(str(f)) in msg
    np.testing.assert_array_equal(got, [[1, 2, 3], [4, 5, 6], [7, 8, 9]])


def test_text_million_lines_is_fast(tmp_path, rng):
    block = np.round(rng.normal(size=(1000, 3)), 4)
    f = tmp_path / "big.xyz"
    buf = io.StringIO()
    np.savetxt(buf, np.column_stack([block, np.ones(len(block))]), fmt="%.4f")
    f.write_text(buf.getvalue() * 1000)  # 1M lines
    t0 = time.perf_counter()
    got = load_points(f)
    assert time.perf_counter() - t0 < 4.0
    np.testing.assert_array_equal(got, np.tile(block, (1000, 1)))


def _million_csv_rows(rng) -> tuple[np.ndarray, list[str]]:
    """1M ``x,y,z,intensity`` rows (a 1000-row block repeated) and the block's values."""
    block = np.round(rng.normal(size=(1000, 3)), 4)
    buf = io.StringIO()
    np.savetxt(buf, np.column_stack([block, np.arange(1000)]), fmt="%.4f", delimiter=",")
    return block, (buf.getvalue() * 1000).splitlines()


def test_text_million_rows_with_header_and_comments_are_read_by_numpy(tmp_path, rng, monkeypatch):
    from meshmap import tables

    block, rows = _million_csv_rows(rng)
    rows[500_000] += "  # a comment after a row"
    rows[700_000] = "nan,0,0,0"
    f = tmp_path / "big.csv"
    f.write_text("# exported by a scanner\n\nX, Y, Z, intensity\n" + "\n".join(rows) + "\n")
    # the careful row-by-row pass is for files NumPy refuses, not for this one
    monkeypatch.setattr(tables, "_careful_rows", lambda *a, **k: pytest.fail("careful pass"))
    with pytest.warns(UserWarning, match=r"dropped 1 point\(s\).*999999 left.*line 700004"):
        got = load_points(f)
    want = np.delete(np.tile(block, (1000, 1)), 700_000, axis=0)
    np.testing.assert_array_equal(got, want)


def test_text_million_rows_bad_cell_is_a_one_line_error_naming_its_line(tmp_path, rng):
    _, rows = _million_csv_rows(rng)
    rows[987_654] = "1.0,2.0,3.O,7"  # a letter O for a zero
    f = tmp_path / "big.csv"
    f.write_text("x,y,z,i\n" + "\n".join(rows) + "\n")
    msg = single_line_error(f)
    assert msg.endswith("line 987656: '3.O' is not a number (column z)"), msg


@pytest.mark.parametrize(
    "text",
    [
        "name,x,y,z\np1,1,2,3\np2,4,5,6\n",  # text in an ignored column
        "1,2,3,\n4,5,6,\n",  # a trailing comma: an empty extra cell
        "1, 2 3\n4 5, 6 255\n",  # separators mixed in a row
        "// X Y Z\n1 2 3\n4 5 6\n",  # a CloudCompare header with a space
        "2\n# the count, then comments\n1 2 3\n\n4 5 6 # last\n",  # .pts, read as a table too
    ],
)
def test_text_tables_as_the_shared_reader_reads_them(tmp_path, text):
    f = tmp_path / "odd.pts"
    f.write_text(text)
    np.testing.assert_array_equal(load_points(f), [[1, 2, 3], [4, 5, 6]])


# --------------------------------------------------------------------------------------------
# meshes
# --------------------------------------------------------------------------------------------

BOX = (2.0, 1.0, 0.5)


def _on_box(points, extents=BOX):
    half = np.asarray(extents) / 2
    ratio = np.abs(points) / half
    return np.allclose(ratio.max(axis=1), 1.0, atol=1e-9) and np.all(ratio <= 1 + 1e-9)


@pytest.mark.parametrize("ext", ["stl", "obj", "off", "ply"])
def test_mesh_files_vertices_and_samples(tmp_path, ext):
    box = trimesh.creation.box(extents=BOX)
    f = tmp_path / f"box.{ext}"
    box.export(f)
    got = load_points(f, min_points=1000, seed=1)
    assert got.shape == (8 + 1000, 3)  # the STL's 36 corners merged into 8 vertices
    assert _on_box(got)
    assert sorted(map(tuple, got[:8])) == sorted(map(tuple, box.vertices))
    # the samples cover every side of the box, in proportion to its area
    side = np.argmax(np.abs(got[8:]) / (np.asarray(BOX) / 2), axis=1)
    share = np.bincount(side, minlength=3) / 1000
    area = np.array([BOX[1] * BOX[2], BOX[0] * BOX[2], BOX[0] * BOX[1]])
    np.testing.assert_allclose(share, area / area.sum(), atol=0.06)
    # a mesh with at least min_points vertices gives its vertices
    np.testing.assert_array_equal(load_points(f, min_points=8), got[:8])


def test_obj_with_texture_coordinates_polygons_and_unused_vertices(tmp_path):
    f = tmp_path / "quad.obj"
    f.write_text(
        "# a unit square as one quad, and a stray vertex\no sq\nv 0 0 0\nv 1 0 0\nv 1 1 0\n"
        "v 0 1 0\nv 5 5 5 1.0\nvt 0 0\nvn 0 0 1\nf 1/1/1 2/1/1 3/1/1 -2/1/1\n"
    )
    got = load_points(f, min_points=200)
    assert got.shape == (205, 3)
    np.testing.assert_array_equal(got[:5], [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0],
                                            [5, 5, 5]])  # fmt: skip
    s = got[5:]
    assert np.all(s[:, 2] == 0) and np.all((s[:, :2] >= 0) & (s[:, :2] <= 1))


def test_obj_point_cloud(tmp_path):
    f = tmp_path / "cloud.obj"
    f.write_text("v 1 2 3\nv 4 5 6 0.5 0.5 0.5\n")
    np.testing.assert_array_equal(load_points(f), [[1, 2, 3], [4, 5, 6]])


# --------------------------------------------------------------------------------------------
# errors
# --------------------------------------------------------------------------------------------


def _ply_bytes(n=10, body=None, props=("x", "y", "z"), fmt="binary_little_endian"):
    header = f"ply\nformat {fmt} 1.0\nelement vertex {n}\n"
    header += "".join(f"property float {p}\n" for p in props) + "end_header\n"
    if body is None:
        body = np.arange(n * len(props), dtype="<f4").tobytes()
    return header.encode() + body


def _pcd_bytes(mode="binary", n=10, rows=None, fields="x y z"):
    k = len(fields.split())
    header = (
        f"VERSION 0.7\nFIELDS {fields}\nSIZE {' '.join(['4'] * k)}\nTYPE {' '.join(['F'] * k)}\n"
        f"COUNT {' '.join(['1'] * k)}\nWIDTH {n}\nHEIGHT 1\nPOINTS {n}\nDATA {mode}\n"
    ).encode()
    if rows is None:
        rows = np.zeros((n, k), "<f4").tobytes() if mode == "binary" else b"0 0 0\n" * n
    return header + rows


_BAD = [
    ("empty.ply", b"", "is empty"),
    ("empty.xyz", b"", "is empty"),
    ("empty.pcd", b"", "is empty"),
    ("empty.stl", b"", "is empty"),
    ("blank.xyz", b"\n  \n# only a comment\n", "only blank lines and comments"),
    ("csv.ply", b"x,y,z\n1,2,3\n", "not a PLY file (no 'ply' magic line"),
    ("binary.xyz", bytes(range(256)) * 4, "binary"),
    ("latin1.xyz", "1 2 3\n4 5 \xe96\n".encode("latin-1"), "not UTF-8 text"),
    ("noz.ply", _ply_bytes(props=("x", "y", "w")), "no property z"),
    ("novertex.ply", b"ply\nformat ascii 1.0\nelement face 0\nend_header\n", "no 'vertex' element"),
    ("noformat.ply", b"ply\nelement vertex 1\nproperty float x\nend_header\n", "no 'format' line"),
    (
        "badtype.ply",
        b"ply\nformat ascii 1.0\nelement vertex 1\nproperty quad x\nend_header\n",
        "unknown property type",
    ),
    ("noend.ply", b"ply\nformat ascii 1.0\nelement vertex 1\n", "no 'end_header' line"),
    (
        "trunc.ply",
        _ply_bytes(n=10)[:-7],
        "truncated: its header says 10 vertices, the file holds 9",
    ),
    (
        "trunc_ascii.ply",
        _ply_bytes(n=4, fmt="ascii", body=b"1 2 3\n4 5 6\n"),
        "truncated: its header says 4 vertices, the file holds 2",
    ),
    ("zero.ply", _ply_bytes(n=0), "has no points"),
    (
        "word.ply",
        _ply_bytes(n=2, fmt="ascii", body=b"1 2 3\n4 five 6\n"),
        "line 9: 'five' is not a number (column y)",
    ),
    (
        "short.ply",
        _ply_bytes(n=2, fmt="ascii", body=b"1 2 3\n4 5\n"),
        "line 9: expected at least 3 values, got 2",
    ),
    ("csv.pcd", b"x,y,z\n1,2,3\n", "not a PCD file"),
    ("trunc.pcd", _pcd_bytes()[:-5], "truncated: its header says 10 points, the file holds 9"),
    (
        "trunc_ascii.pcd",
        _pcd_bytes("ascii", rows=b"1 2 3\n" * 7),
        "truncated: its header says 10 points, the file holds 7",
    ),
    (
        "word.pcd",
        _pcd_bytes("ascii", n=2, rows=b"1 2 3\n4 5 six\n"),
        "line 11: 'six' is not a number (column z)",
    ),
    ("noz.pcd", _pcd_bytes(fields="x y intensity"), "no field z"),
    ("compressed_trunc.pcd", _pcd_bytes("binary_compressed", rows=b"\x05\x00"), "POINTS 10"),
    ("word.xyz", b"1 2 3\n4 5 6\n7 eight 9 1\n", "line 3: 'eight' is not a number (column y)"),
    ("short.xyz", b"1 2 3\n4 5\n", "line 2: expected at least 3 values, got 2"),
    ("two.xyz", b"1 2\n", "line 1: expected at least 3 values (x y z), got 2"),
    ("semicolon.csv", b"1;2;3\n4;5;6\n", "not semicolons"),
    ("empty_cell.csv", b"1,2,3\n4,,6\n", "line 2: empty cell (column y)"),
    ("header.csv", b"a,b,c\n1,2,3\n", "expected a header naming columns x, y and z"),
    ("twice.csv", b"x,y,z,x\n1,2,3,4\n", "names column x twice"),
    ("only_header.csv", b"x,y,z\n", "no data rows, only a header"),
    ("only_count.pts", b"12\n", "only the point count"),
    ("allnan.xyz", b"nan 1 2\n1 inf 2\n", "all 2 have NaN or infinite"),
    ("utf16.csv", "1,2,3\n".encode("utf-16"), "UTF-16"),
    ("text.stl", b"x,y,z\n1,2,3\n", "not an STL file"),
    ("garbage.stl", bytes(range(256)) * 3, "not an STL file"),
    (
        "trunc.stl",
        b"\0" * 80 + np.array([10], "<u4").tobytes() + b"\0" * 300,
        "or is truncated: as binary STL its header says 10 triangles (584 bytes), the file has 384",
    ),
    (
        "trunc_ascii.stl",
        b"solid s\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\n",
        "no 'endsolid' line",
    ),
    ("text.off", b"x,y,z\n1,2,3\n", "not an OFF file (no 'OFF' magic line"),
    (
        "trunc.off",
        b"OFF\n4 1 0\n0 0 0\n1 0 0\n",
        "is it truncated? its header says 4 vertices and 1 faces",
    ),
    ("text.obj", b"x,y,z\n1,2,3\n", "no vertices ('v x y z' lines)"),
    ("binary.obj", bytes(range(256)) * 2, "binary"),
    ("short.obj", b"v 1 2 3\nv 4 5\n", "line 2: a vertex needs x, y and z"),
    ("word.obj", b"v 1 2 3\nv 4 5 six\n", "line 2: 'six' is not a number (column z)"),
    (
        "badface.obj",
        b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n",
        "face using vertex 9, but the vertices are numbered 1 to 3",
    ),
    ("ply.xyz", b"ply\nformat ascii 1.0\n", "got 'ply' (a PLY file?)"),
    ("stl.ply", b"solid cube\nfacet normal 0 0 1\n", "it starts with 'solid cube' (an ASCII STL"),
    ("scan.las", b"LASF", "has extension '.las'; supported scan formats: .ply, .pcd"),
    ("noext", b"1 2 3\n", "has no extension"),
]


@pytest.mark.parametrize("name, data, expected", _BAD, ids=[b[0] for b in _BAD])
def test_bad_files_raise_one_line_input_error(tmp_path, name, data, expected):
    f = tmp_path / name
    f.write_bytes(data)
    msg = single_line_error(f)
    assert expected in msg, msg


def test_missing_file_and_directory(tmp_path):
    assert "not found" in single_line_error(tmp_path / "nothing.ply")
    assert "not found" in single_line_error(tmp_path / "nothing.xyz")
    (tmp_path / "folder.pcd").mkdir()
    assert "is a directory" in single_line_error(tmp_path / "folder.pcd")
    with pytest.raises(InputError, match="not found"):
        point_count(tmp_path / "nothing.ply")
    with pytest.raises(InputError, match="not a PLY file"):
        (tmp_path / "x.ply").write_text("1 2 3\n")
        point_count(tmp_path / "x.ply")


@pytest.mark.skipif(not hasattr(os, "geteuid") or os.geteuid() == 0, reason="root reads all")
def test_unreadable_file(tmp_path):
    f = tmp_path / "locked.xyz"
    f.write_text("1 2 3\n")
    f.chmod(0)
    try:
        assert "cannot be read" in single_line_error(f)
    finally:
        f.chmod(0o644)


def test_negative_min_points(tmp_path):
    f = tmp_path / "a.xyz"
    f.write_text("1 2 3\n")
    with pytest.raises(ParameterError):
        load_points(f, min_points=-1)


def test_open3d_stays_quiet_on_bad_compressed_pcd(tmp_path, capfd):
    f = tmp_path / "bad.pcd"
    f.write_bytes(_pcd_bytes("binary_compressed", rows=b"\x05\x00"))
    with pytest.raises(InputError):
        load_points(f)
    out, err = capfd.readouterr()
    assert "Open3D" not in out + err


# --------------------------------------------------------------------------------------------
# the sample scans
# --------------------------------------------------------------------------------------------


def test_sample_scans():
    assert set(SUPPORTED_EXTENSIONS) >= {".ply", ".xyz", ".stl"}
    assert sum(p.stat().st_size for p in SCANS.iterdir()) < 1_000_000
    cyl = load_points(SCANS / "cylinder-partial.ply")
    assert cyl.shape == (20000, 3) and point_count(SCANS / "cylinder-partial.ply") == 20000
    axis, centre = np.array([0.1441, -0.5630, 0.8138]), np.array([100.0, -50.0, 25.0])
    d = cyl - centre
    radial = np.linalg.norm(d - np.outer(d @ axis, axis) / (axis @ axis), axis=1)
    assert abs(radial.mean() - 40.0) < 0.05
    cap = load_points(SCANS / "sphere-cap.xyz")
    assert cap.shape == (4000, 3)
    assert abs(np.linalg.norm(cap - [10, -5, 20], axis=1).mean() - 38.1) < 0.01
    pin = load_points(SCANS / "pin-coarse.stl", min_points=2000)
    assert pin.shape == (50 + 2000, 3)
    rho = np.hypot(pin[:, 0], pin[:, 2] - 30)
    assert np.all(rho <= 20 + 1e-5) and np.all(np.abs(pin[:, 1]) <= 30 + 1e-5)  # float32 STL


# --------------------------------------------------------------------------------------------
# headers the file cannot hold, headers that lie, trailing data
# --------------------------------------------------------------------------------------------

_XYZ_PROPS = b"property float x\nproperty float y\nproperty float z\n"


def _header(fmt: str, *elements: bytes) -> bytes:
    return b"ply\nformat " + fmt.encode() + b" 1.0\n" + b"".join(elements) + b"end_header\n"


_HUGE_POINTS = b"POINTS " + b"9" * 20


def test_ascii_ply_count_the_file_cannot_hold_is_refused_before_allocating(tmp_path):
    f = tmp_path / "huge.ply"
    f.write_bytes(_header("ascii", b"element vertex 99999999999\n" + _XYZ_PROPS) + b"1 2 3\n")
    msg = single_line_error(f)
    assert "truncated: its header says 99999999999 vertices, the file holds 1 vertex lines" in msg
    # what it would take: at least 6 bytes a vertex on disk, 24 in memory
    assert "at least 6 bytes each as text" in msg and "558.7 GiB" in msg, msg
    assert "the file has 6 bytes for them" in msg and "2.1 TiB of memory" in msg, msg


def test_binary_ply_count_the_file_cannot_hold(tmp_path):
    f = tmp_path / "huge.ply"
    head = _header("binary_little_endian", b"element vertex 99999999999\n" + _XYZ_PROPS)
    f.write_bytes(head + np.zeros(3, "<f4").tobytes())
    msg = single_line_error(f)
    assert "truncated: its header says 99999999999 vertices, the file holds 1" in msg
    assert "12 bytes each" in msg and "1.0 TiB" in msg and "2.1 TiB of memory" in msg, msg


def test_huge_counts_are_refused_under_a_memory_limit(tmp_path):
    """No header count makes a reader set aside memory the file cannot fill."""
    import subprocess
    import sys

    files = {
        "a.ply": _header("ascii", b"element vertex 99999999999\n" + _XYZ_PROPS) + b"1 2 3\n",
        "b.ply": _header("binary_big_endian", b"element vertex 4000000000\n" + _XYZ_PROPS),
        "c.pcd": _pcd_bytes("ascii", n=1).replace(b"WIDTH 1\nHEIGHT 1\nPOINTS 1", _HUGE_POINTS),
        "d.off": b"OFF\n99999999999 1 0\n0 0 0\n",
        "e.obj": b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 " + b"9" * 20 + b"\n",
    }
    for name, data in files.items():
        (tmp_path / name).write_bytes(data)
    script = (
        "import resource, sys\n"
        "from meshmap.errors import InputError\n"
        "from meshmap.fitting import load_points\n"
        "resource.setrlimit(resource.RLIMIT_AS, (3 << 30, 3 << 30))\n"
        "for name in sys.argv[1:]:\n"
        "    try:\n"
        "        load_points(name)\n"
        "    except InputError as err:\n"
        "        print('InputError', err)\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", script, *sorted(files)], cwd=tmp_path, capture_output=True,
        text=True, timeout=120, check=False,
    )  # fmt: skip
    assert out.returncode == 0, out.stderr
    lines = out.stdout.splitlines()
    assert len(lines) == len(files) and all(ln.startswith("InputError") for ln in lines), lines


@pytest.mark.parametrize(
    "name, data, expected",
    [
        (  # the count alone: the size guard
            "points.pcd",
            _pcd_bytes("ascii", n=1).replace(b"WIDTH 1\nHEIGHT 1\nPOINTS 1", b"POINTS " + b"9" * 20),
            "truncated: its header says 99999999999999999999 points, the file holds 1 lines",
        ),
        (  # with a WIDTH that disagrees
            "points_width.pcd",
            _pcd_bytes("ascii", n=1).replace(b"POINTS 1", b"POINTS " + b"9" * 20),
            "PCD header line 8: POINTS 99999999999999999999 is not WIDTH x HEIGHT (1 x 1)",
        ),
        (
            "binary_points.pcd",
            _pcd_bytes("binary", n=1).replace(b"WIDTH 1\nHEIGHT 1\nPOINTS 1", b"POINTS " + b"9" * 20),
            "truncated: its header says 99999999999999999999 points, the file holds 1 (12 bytes",
        ),
        (
            "index.obj",
            b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 " + b"9" * 20 + b"\n",
            ("line 4: a face using vertex 99999999999999999999, but the vertices are numbered 1"
            " to 3"),
        ),
        (
            "negative.obj",
            b"v 0 0 0\nv 1 0 0\nf -1 -2 -" + b"9" * 20 + b"\nv 0 1 0\n",
            ("line 3: a face using vertex -99999999999999999999, but the vertices are numbered 1"
            " to 3 and -1 to -2 back from the face"),
        ),
        ("zero.obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n", "line 4: a face using vertex 0"),
    ],
    ids=lambda v: v if isinstance(v, str) and "." in v and len(v) < 20 else "",
)
def test_huge_numbers_are_input_errors_not_overflow_errors(tmp_path, name, data, expected):
    f = tmp_path / name
    f.write_bytes(data)
    msg = single_line_error(f, min_points=10)
    assert expected in msg, msg


def _pcd_header_lines(**replace: str | None) -> bytes:
    """A valid ASCII PCD of 6 points with header lines replaced (None: removed)."""
    lines = {"VERSION": "0.7", "FIELDS": "x y z", "SIZE": "4 4 4", "TYPE": "F F F",
             "COUNT": "1 1 1", "WIDTH": "6", "HEIGHT": "1", "VIEWPOINT": "0 0 0 1 0 0 0",
             "POINTS": "6", "DATA": "ascii"}  # fmt: skip
    lines.update(replace)
    head = "".join(
        f"{k} {v}\n" if v else f"{k}\n" for k, v in lines.items() if v is not None
    ).encode()
    return head + b"1 2 3\n" * 6


@pytest.mark.parametrize(
    "replace, expected",
    [
        ({"HEIGHT": ""}, ("PCD header line 7: HEIGHT must be one whole number of 1 or more, got"
                         " nothing")),
        ({"WIDTH": "-2", "HEIGHT": "-3", "POINTS": None},
         "PCD header line 6: WIDTH must be a whole number of 1 or more, got '-2'"),
        ({"WIDTH": "0"}, "WIDTH must be a whole number of 1 or more, got '0'"),
        ({"HEIGHT": "0", "POINTS": None}, "HEIGHT must be a whole number of 1 or more, got '0'"),
        ({"POINTS": "-6"}, "POINTS must be a whole number of 0 or more, got '-6'"),
        ({"POINTS": "+6"}, "POINTS must be a whole number of 0 or more, got '+6'"),
        ({"POINTS": "6 6"}, "POINTS must be one whole number of 0 or more, got '6 6'"),
        ({"POINTS": "1_0"}, "got '1_0'"),
        ({"POINTS": "5"}, "PCD header line 9: POINTS 5 is not WIDTH x HEIGHT (6 x 1)"),
        ({"WIDTH": "3", "HEIGHT": "3"}, "POINTS 6 is not WIDTH x HEIGHT (3 x 3)"),
        ({"WIDTH": None, "POINTS": None}, "has neither POINTS nor WIDTH"),
        ({"SIZE": "4 4 x"}, "SIZE must be whole numbers of 1 or more, got 'x'"),
        ({"COUNT": "1 0 1"}, "COUNT must be whole numbers of 1 or more, got '0'"),
        ({"SIZE": "4 4"}, "different lengths (3, 2, 3, 3)"),
        ({"TYPE": "F F Q"}, "unknown field type Q4 (field z"),
        ({"SIZE": "4 4 2"}, "unknown field type F2"),
        ({"FIELDS": "x y x"}, "FIELDS names 'x' twice"),
        ({"FIELDS": ""}, "FIELDS names no field"),
        ({"TYPE": None}, "the PCD header has no TYPE line"),
        ({"VIEWPOINT": "0 0 0 1 0 0"}, "VIEWPOINT must be 7 numbers"),
        ({"VIEWPOINT": "0 0 nan 1 0 0 0"}, "VIEWPOINT must be 7 numbers"),
        ({"DATA": "zipped"}, "unknown PCD DATA 'zipped'"),
        ({"POINTS": "0", "WIDTH": None}, "has no points (its PCD header says POINTS 0)"),
    ],
)
def test_pcd_header_fields_are_checked(tmp_path, replace, expected):
    f = tmp_path / "scan.pcd"
    f.write_bytes(_pcd_header_lines(**replace))
    msg = single_line_error(f)
    assert expected in msg, msg


def test_pcd_header_keyword_twice_or_out_of_order(tmp_path):
    f = tmp_path / "scan.pcd"
    f.write_bytes(_pcd_header_lines().replace(b"HEIGHT 1\n", b"HEIGHT 1\nWIDTH 6\n"))
    assert "PCD header line 8: a second WIDTH line (the first is line 6)" in single_line_error(f)
    f.write_bytes(_pcd_header_lines().replace(b"SIZE 4 4 4\nTYPE F F F\n", b"TYPE F F F\n"
                                              b"SIZE 4 4 4\n"))  # fmt: skip
    msg = single_line_error(f)
    assert "PCD header line 4: SIZE after TYPE (line 3); the keywords go in the order" in msg


def _compressed_pcd(xyz: np.ndarray, sizes: tuple[int, int] | None = None, fields="x y z",
                    extra: bytes = b"") -> bytes:  # fmt: skip
    """A binary_compressed PCD of float32 columns, its LZF data literal runs only."""
    n, k = xyz.shape
    raw = np.ascontiguousarray(xyz.T, dtype="<f4").tobytes()
    packed = b"".join(bytes([len(raw[i : i + 32]) - 1]) + raw[i : i + 32]
                      for i in range(0, len(raw), 32))  # fmt: skip
    head = (
        f"VERSION 0.7\nFIELDS {fields}\nSIZE {' '.join(['4'] * k)}\nTYPE {' '.join(['F'] * k)}\n"
        f"COUNT {' '.join(['1'] * k)}\nWIDTH {n}\nHEIGHT 1\nPOINTS {n}\nDATA binary_compressed\n"
    ).encode()
    sizes = sizes or (len(packed), len(raw))
    return head + np.array(sizes, "<u4").tobytes() + packed + extra


def test_compressed_pcd_is_read(tmp_path):
    xyz = np.arange(30, dtype=np.float64).reshape(10, 3)
    f = tmp_path / "c.pcd"
    f.write_bytes(_compressed_pcd(xyz))
    np.testing.assert_array_equal(load_points(f), xyz)


@pytest.mark.parametrize(
    "sizes, extra, expected",
    [
        # sizes that made Open3D throw std::bad_alloc
        ((0, 0x5E000000), b"", ("is corrupt: its header says POINTS 10 of 12 bytes (120 bytes),"
                                " but its binary_compressed block says 1.4 GiB uncompressed")),
        ((0x80000000, 12), b"", ("truncated: its header says POINTS 10 of 12 bytes, and its"
                                " binary_compressed block says 2.0 GiB of compressed data")),
        ((124, 0), b"", "but its binary_compressed block says 0 bytes uncompressed"),
        ((124, 120), b"\0", ("holds more data than its header describes (POINTS 10 in a"
                            " binary_compressed block of 124 bytes: 132 bytes)")),
    ],
)
def test_compressed_pcd_block_sizes_are_checked_before_open3d(tmp_path, sizes, extra, expected):
    f = tmp_path / "c.pcd"
    data = _compressed_pcd(np.zeros((10, 3)), sizes, extra=extra)
    if sizes[0] == 0:  # the sizes alone
        data = data[: data.index(b"binary_compressed\n") + 26]
    f.write_bytes(data)
    msg = single_line_error(f)
    assert expected in msg, msg


def test_compressed_pcd_that_lzf_cannot_hold(tmp_path):
    # 1,000,000 points of 12 bytes in 8 bytes of LZF data: more than LZF can expand to
    head = _compressed_pcd(np.zeros((1, 3))).split(b"DATA binary_compressed\n")[0]
    head = head.replace(b"WIDTH 1", b"WIDTH 1000000").replace(b"POINTS 1", b"POINTS 1000000")
    f = tmp_path / "c.pcd"
    f.write_bytes(head + b"DATA binary_compressed\n" + np.array([8, 12_000_000], "<u4").tobytes()
                  + b"\xe0\xff\x00" * 2 + b"\x00\x00")  # fmt: skip
    msg = single_line_error(f)
    assert "POINTS 1000000 of 12 bytes, 11.4 MiB (and 22.8 MiB of memory to read), more than" in msg
    assert "8 bytes of LZF data can hold (88 times as much at most)" in msg, msg


@pytest.mark.parametrize(
    "fields, expected",
    [
        ("normal_x x y z", "the field normal_x without the other normal_x, normal_y, normal_z"),
        ("x y z normal_y normal_z", "the field normal_y normal_z without the other"),
    ],
)
def test_compressed_pcd_fields_open3d_would_crash_on(tmp_path, fields, expected):
    f = tmp_path / "c.pcd"
    k = len(fields.split())
    f.write_bytes(_compressed_pcd(np.ones((2, k)), fields=fields))
    msg = single_line_error(f)
    assert expected in msg, msg


def test_compressed_pcd_with_normals_and_colour(tmp_path):
    xyz = np.arange(12.0).reshape(4, 3)
    data = np.column_stack([xyz, np.ones((4, 3)), np.zeros(4)])
    f = tmp_path / "c.pcd"
    f.write_bytes(_compressed_pcd(data, fields="x y z normal_x normal_y normal_z rgb"))
    np.testing.assert_array_equal(load_points(f), xyz)


def test_compressed_pcd_what_open3d_misreads(tmp_path):
    f = tmp_path / "c.pcd"
    good = _compressed_pcd(np.ones((2, 3)))
    f.write_bytes(good.replace(b"SIZE 4 4 4\nTYPE F F F", b"SIZE 4 8 4\nTYPE F F F"))
    assert "the PCD field y has SIZE 8, which Open3D reads as 0" in single_line_error(f)
    f.write_bytes(b"# " + b"c" * 1100 + b"\n" + good)
    assert "PCD header line 1 is 1,102 bytes long" in single_line_error(f)
    f.write_bytes(good.replace(b"VERSION 0.7\n", b"VERSION 0.7\r"))
    assert "lines ending in a lone carriage return" in single_line_error(f)


@pytest.mark.parametrize("error", [MemoryError("std::bad_alloc"), RuntimeError("[Open3D] boom")])
def test_open3d_failures_are_input_errors(tmp_path, monkeypatch, error):
    o3d = open3d()

    def fail(*args, **kwargs):
        raise error

    monkeypatch.setattr(o3d.io, "read_point_cloud", fail)
    f = tmp_path / "c.pcd"
    f.write_bytes(_compressed_pcd(np.ones((2, 3))))
    msg = single_line_error(f)
    assert f"Open3D failed on its binary_compressed data ({error})" in msg, msg


@pytest.mark.parametrize(
    "name, data, expected",
    [
        (
            "extra.ply",
            _ply_bytes(n=1, body=np.zeros(6, "<f4").tobytes()),
            ("holds more data than its header describes ('element vertex 1': 12 bytes); the file"
            " has 24 after the header, 12 more"),
        ),
        (
            "extra_byte.ply",
            _ply_bytes(n=2) + b"\n",
            "('element vertex 2': 24 bytes); the file has 25 after the header, 1 more",
        ),
        (
            "extra_ascii.ply",
            _ply_bytes(n=1, fmt="ascii", body=b"1 2 3\n4 5 6\n"),
            "('element vertex 1': 1 non-blank lines); the file has 2 after the header, 1 more",
        ),
        (
            "extra_faces.ply",
            _header("ascii", b"element vertex 3\n" + _XYZ_PROPS, b"element face 1\n"
                    b"property list uchar int vertex_indices\n")
            + b"0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n3 0 2 1\n",
            "('element vertex 3', 'element face 1': 4 non-blank lines); the file has 5",
        ),
        (
            "short_faces.ply",
            _header("ascii", b"element vertex 3\n" + _XYZ_PROPS, b"element face 2\n"
                    b"property list uchar int vertex_indices\n")
            + b"0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n",
            "truncated: its header says 2 faces, the file holds 1 face lines",
        ),
        (
            "extra.pcd",
            _pcd_bytes(n=2) + b"\0",
            "(POINTS 2 of 12 bytes: 24 bytes); the file has 25 after the header, 1 more",
        ),
        (
            "extra_ascii.pcd",
            _pcd_bytes("ascii", n=2, rows=b"1 2 3\n4 5 6\n7 8 9\n"),
            "(POINTS 2: 2 non-blank lines); the file has 3 after the header, 1 more",
        ),
        (
            "extra.off",
            b"OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n0 0 1\n",
            "(3 vertices and 1 faces: 4 non-blank lines); the file has 5",
        ),
        (
            "short.off",
            b"OFF\n99999999999 1 0\n0 0 0\n",
            ("is it truncated? its header says 99999999999 vertices and 1 faces, one line each,"
            " and the file holds 1 lines after the counts; they take at least 558.7 GiB as text"),
        ),
        ("binary.off", b"OFF BINARY\n3 1 0\n", "is a binary OFF file"),
        ("counts.off", b"OFF\n3 -1 0\n", "line 2: expected the OFF vertex and face counts"),
    ],
)
def test_data_beyond_or_short_of_the_header(tmp_path, name, data, expected):
    f = tmp_path / name
    f.write_bytes(data)
    msg = single_line_error(f, min_points=10)
    assert expected in msg, msg


def test_trailing_blank_lines_are_not_data(tmp_path):
    f = tmp_path / "a.ply"
    f.write_bytes(_ply_bytes(n=2, fmt="ascii", body=b"1 2 3\r\n4 5 6\r\n\r\n  \n"))
    np.testing.assert_array_equal(load_points(f), [[1, 2, 3], [4, 5, 6]])
    g = tmp_path / "a.pcd"
    g.write_bytes(_pcd_bytes("ascii", n=2, rows=b"1 2 3\n4 5 6"))  # no last line end
    np.testing.assert_array_equal(load_points(g), [[1, 2, 3], [4, 5, 6]])


def _binary_mesh_ply(faces: list[list[int]], endian: str = "<", extra: bytes = b"",
                     count: int | None = None) -> bytes:  # fmt: skip
    verts = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 0, 1]], f"{endian}f4")
    order = {"<": "binary_little_endian", ">": "binary_big_endian"}[endian]
    head = _header(order, b"element vertex 5\n" + _XYZ_PROPS,
                   f"element face {len(faces) if count is None else count}\n".encode()
                   + b"property list uchar int vertex_indices\n")  # fmt: skip
    body = b"".join(bytes([len(face)]) + np.array(face, f"{endian}i4").tobytes() for face in faces)
    return head + verts.tobytes() + body + extra


@pytest.mark.parametrize("endian", ["<", ">"])
def test_binary_ply_faces_are_walked_to_the_end_of_the_file(tmp_path, endian):
    f = tmp_path / "mesh.ply"
    faces = [[0, 1, 2], [0, 2, 3], [0, 1, 2, 3], [1, 2, 4]] * 50 + [[0, 4, 1]]
    f.write_bytes(_binary_mesh_ply(faces, endian))
    got = load_points(f, min_points=20)
    assert got.shape == (25, 3)
    assert load_points(f, min_points=0).shape == (5, 3)
    f.write_bytes(_binary_mesh_ply(faces, endian, extra=b"\0" * 13))
    msg = single_line_error(f, min_points=0)
    assert "('element vertex 5', 'element face 201': 2,873 bytes); the file has 2,886" in msg, msg
    f.write_bytes(_binary_mesh_ply(faces, endian, count=203))
    msg = single_line_error(f, min_points=0)
    assert "truncated: its header says 203 faces, the file holds 201" in msg, msg
    f.write_bytes(_binary_mesh_ply(faces, endian)[:-3])
    msg = single_line_error(f, min_points=0)
    assert "truncated: its header says 201 faces, the file holds 200" in msg, msg


def test_binary_ply_fewer_vertices_declared_than_the_mesh_holds(tmp_path):
    """The extra vertices would be read as faces: the walk finds the file does not end."""
    f = tmp_path / "mesh.ply"
    data = _binary_mesh_ply([[0, 1, 2]]).replace(b"element vertex 5", b"element vertex 4")
    f.write_bytes(data)
    msg = single_line_error(f, min_points=0)
    assert "is a count in the header too small?" in msg or "truncated" in msg, msg


def test_binary_ply_negative_list_length(tmp_path):
    f = tmp_path / "mesh.ply"
    data = _binary_mesh_ply([[0, 1, 2]]).replace(b"list uchar int", b"list char int")
    f.write_bytes(data[:-13] + bytes([0xFF]) + data[-12:])
    msg = single_line_error(f, min_points=0)
    assert "record 0 of PLY element 'face' has a list of length -1" in msg, msg


def test_ply_element_without_properties(tmp_path):
    f = tmp_path / "a.ply"
    f.write_bytes(_header("ascii", b"element vertex 1\n" + _XYZ_PROPS, b"element extra 3\n")
                  + b"1 2 3\n")  # fmt: skip
    assert "the PLY header's 'element extra 3' has no properties" in single_line_error(f)


def test_text_lines_are_counted_across_chunks(tmp_path, monkeypatch):

    text = b"1 2 3\r\n\r\n  \t\n4 5 6\r7 8 9\n\n\x0b\n10 11 12"
    f = tmp_path / "t.txt"
    f.write_bytes(text)
    for chunk in (1, 2, 3, 5, 7, 1 << 22):
        monkeypatch.setattr(readers, "_LINE_CHUNK", chunk)
        assert readers._text_lines(f, 0) == 4
        assert readers._text_lines(f, 7) == 3
    f.write_bytes(b"")
    assert readers._text_lines(f, 0) == 0


def test_a_directory_is_named_as_one(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    for path in (".", tmp_path, "sub"):
        (tmp_path / "sub").mkdir(exist_ok=True)
        assert "is a directory, not a file" in single_line_error(path)
        with pytest.raises(InputError, match="is a directory"):
            point_count(path)


def test_meshes_with_non_finite_or_huge_coordinates_stay_quiet(tmp_path, capfd):
    stl = tmp_path / "inf.stl"
    stl.write_text("solid s\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\n"
                   "vertex 0 0 inf\nendloop\nendfacet\nendsolid s\n")  # fmt: skip
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        with pytest.warns(UserWarning, match="dropped 1 point"):
            assert load_points(stl).shape == (2, 3)
    # a normal trimesh cannot parse: its log records stay off the terminal
    stl.write_text(stl.read_text().replace("inf", "1").replace("normal 0 0 1", "normal 0x1 0 0"))
    assert load_points(stl, min_points=0).shape == (3, 3)
    huge = tmp_path / "huge.obj"
    huge.write_text("v 0 0 0\nv 3e200 0 0\nv 0 3e200 0\nf 1 2 3\n")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert load_points(huge, min_points=10).shape == (3, 3)  # its area overflows: no samples
    out, err = capfd.readouterr()
    assert out + err == ""


@settings(max_examples=300, deadline=None, derandomize=True)
@given(data=st.binary(max_size=40) | st.lists(st.sampled_from(
    [b"1", b"x", b" ", b"\t", b"\n", b"\r", b"\r\n", b"\n\n"]), max_size=30).map(b"".join),
    chunk=st.sampled_from([1, 2, 3, 7, 64]))  # fmt: skip
def test_text_lines_counts_the_non_blank_lines_whatever_the_chunks(data, chunk):
    """The fast count (no carriage return, no blank line in a chunk) and the byte-by-byte one
    agree with splitting the text into lines, wherever the chunks end."""
    with tempfile.NamedTemporaryFile(suffix=".txt") as f, \
            mock.patch.object(readers, "_LINE_CHUNK", chunk):
        f.write(data)
        f.flush()
        expected = sum(1 for ln in re.split(rb"\r|\n", data) if ln.strip(readers._BLANKS))
        assert readers._text_lines(f.name, 0) == expected
