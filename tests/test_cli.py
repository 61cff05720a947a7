"""The ``meshmap`` command: outputs read back through numpy, errors, the installed script."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest

from meshmap import make_surface
from meshmap.cli.main import main


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def read_csv(path):
    with open(path) as fh:
        header = fh.readline().strip().split(",")
    return header, np.loadtxt(path, delimiter=",", skiprows=1)


def test_map_json_has_the_documented_fields(capsys):
    code, out, _ = run(capsys, "map", "--surface", "sphere", "--param", "R=38.1",
                       "--pattern", "spiral", "--theta", "0:6pi", "--json")
    assert code == 0
    r = json.loads(out)
    for key in ("surface", "map", "map_kind", "K", "distortion", "length_3d", "length_2d",
                "samples"):
        assert key in r
    assert r["surface"]["type"] == "sphere" and r["surface"]["params"] == {"R": 38.1}
    assert np.allclose(r["surface"]["rotation"], np.eye(3)) and r["surface"]["center"] == [0, 0, 0]
    assert r["K"] == np.eye(3).tolist() and r["samples"] == 130
    d = r["distortion"]
    for key in ("sigma_min", "sigma_max", "conformal_max", "area_min", "area_max", "E_i", "E_c"):
        assert isinstance(d[key], float)
    assert d["conformal_max"] - 1 < 1e-9  # stereographic is conformal
    # flat -> sphere scale is cos^2(g/2) = 1 / (1 + (rho / 2R)^2): 1 at the centre (theta = 0),
    # least at the spiral's end, rho = 6 pi
    assert abs(d["sigma_max"] - 1) < 1e-12
    assert abs(d["sigma_min"] - 1 / (1 + (6 * np.pi / 76.2) ** 2)) < 1e-12
    assert abs(r["theta"][1] - 6 * np.pi) < 1e-12


def test_isometric_map_keeps_lengths(capsys, tmp_path):
    csv = tmp_path / "p.csv"
    code, out, _ = run(capsys, "map", "--surface", "plane", "--pattern", "rose",
                       "--samples", "400", "--csv", str(csv), "--json")
    r = json.loads(out)
    assert r["map_kind"] == "isometric"
    assert abs(r["length_3d"] - r["length_2d"]) <= 1e-12 * r["length_2d"]
    _, table = read_csv(csv)
    seg3 = np.linalg.norm(np.diff(table[:, :3], axis=0), axis=1)
    seg2 = np.linalg.norm(np.diff(table[:, 6:8], axis=0), axis=1)
    np.testing.assert_allclose(seg3, seg2, rtol=1e-12)


def test_paper_map_reports_its_real_distortion(capsys):
    code, out, _ = run(capsys, "map", "--surface", "sphere", "--param", "R=38.1", "--map",
                       "paper", "--pattern", "spiral", "--json")
    r = json.loads(out)
    assert r["map"] == "paper" and r["map_kind"] == "conformal"
    # (17) as printed has scale 2 / (1 + (rho / R)^2): 2 at the south pole (theta = 0)
    assert abs(r["distortion"]["sigma_max"] - 2) < 1e-12
    assert abs(r["distortion"]["sigma_min"] - 2 / (1 + (6 * np.pi / 38.1) ** 2)) < 1e-12
    assert r["chart_center"] == pytest.approx([0, 0, -38.1])


def test_surfaces_lists_every_surface_and_map(capsys):
    code, out, _ = run(capsys, "surfaces", "--json")
    assert code == 0
    cat = {s["type"]: s for s in json.loads(out)["surfaces"]}
    from meshmap import SURFACES

    assert set(cat) == set(SURFACES)
    for name, cls in SURFACES.items():
        assert {m["name"] for m in cat[name]["maps"]} == set(cls.CHARTS)
        for m in cat[name]["maps"]:
            assert m["kind"] in ("isometric", "conformal", "equiareal", "none")
    code, text, _ = run(capsys, "surfaces")
    assert all(name in text for name in SURFACES)


BAD = [
    (["map", "--surface", "blob", "--pattern", "spiral"], "unknown surface 'blob'"),
    (["map", "--surface", "sphere", "--param", "R=1", "--map", "mercator", "--pattern", "spiral"],
     "unknown map 'mercator'"),
    (["map", "--surface", "sphere", "--param", "R=1", "--pattern", "zigzag"], "zigzag"),
    (["map", "--surface", "sphere", "--param", "R=-1", "--pattern", "spiral"], "R must be > 0"),
    (["map", "--surface", "sphere", "--param", "R=0", "--pattern", "spiral"], "R must be > 0"),
    (["map", "--surface", "sphere", "--pattern", "spiral"], "missing parameter R"),
    (["map", "--surface", "sphere", "--param", "R=abc", "--pattern", "spiral"], "not a number"),
    (["map", "--surface", "sphere", "--param", "Q=1", "--param", "R=1", "--pattern", "spiral"],
     "unknown parameter 'Q'"),
    (["map", "--surface", "sphere", "--param", "R=1", "--pattern", "spiral", "--theta", "0-6pi"],
     "theta"),
    (["map", "--surface", "sphere", "--param", "R=1", "--pattern", "spiral", "--theta", "6pi:0"],
     "theta"),
    (["map", "--surface", "sphere", "--param", "R=1", "--pattern", "spiral", "--samples", "1"],
     "samples"),
    (["map", "--surface", "sphere", "--param", "R=1", "--map", "equal-area", "--pattern",
      "spiral", "--pattern-param", "alpha=5"], "domain"),
    (["map", "--surface", "sphere", "--param", "R=1", "--map", "paper", "--center", "1,0,0",
      "--pattern", "spiral"], "chart centre does not apply"),
    (["map", "--surface", "sphere", "--param", "R=1", "--center", "1,0", "--pattern", "spiral"],
     "x,y,z"),
    (["map", "--surface", "plane", "--pattern", "spiral", "-o", "out.txt"], "unknown format"),
    (["map", "--surface", "plane", "--pattern", "/no/such/file.csv"], "file.csv"),
]


@pytest.mark.parametrize("argv,needle", BAD, ids=[b[1] for b in BAD])
def test_bad_input_gets_one_line_and_exit_2_and_no_file(argv, needle, tmp_path, capsys,
                                                        monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, out, err = run(capsys, *argv, "--csv", "out.csv", "--ply", "out.ply")
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("meshmap: error: "), err
    assert needle in lines[0]
    assert "Traceback" not in err
    assert os.listdir(tmp_path) == []  # nothing written, not even a temporary file


def test_argparse_errors_are_one_line_too(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["map", "--surface", "sphere"])  # --pattern missing
    _, err = capsys.readouterr()
    assert exc.value.code == 2
    assert err.count("\n") == 1 and err.startswith("meshmap: error: ")


def test_torus_with_tube_wider_than_ring_is_refused(capsys):
    code, _, err = run(capsys, "map", "--surface", "torus", "--param", "c=1", "--param", "a=2",
                       "--pattern", "spiral")
    assert code == 2 and err.startswith("meshmap: error: ") and "torus" in err


def test_failed_write_leaves_no_partial_file(tmp_path, capsys):
    good = tmp_path / "a.csv"
    code, _, err = run(capsys, "map", "--surface", "plane", "--pattern", "spiral",
                       "--csv", str(good), "--ply", str(tmp_path / "missing" / "b.ply"))
    assert code == 2 and "does not exist" in err
    assert not good.exists()


def test_installed_script_and_python_m(tmp_path):
    """The console script and ``python -m meshmap`` run the installed package (from a folder
    of the user's: in the source checkout, its ``meshmap/`` folder is not the package)."""
    exe = shutil.which("meshmap", path=os.path.dirname(sys.executable) + os.pathsep
                       + os.environ.get("PATH", ""))
    assert exe, "the meshmap console script is not installed"
    res = subprocess.run([exe, "--help"], capture_output=True, text=True, timeout=60,
                         cwd=tmp_path)
    assert res.returncode == 0 and "examples:" in res.stdout
    res = subprocess.run([sys.executable, "-m", "meshmap", "surfaces"], capture_output=True,
                         text=True, timeout=60, cwd=tmp_path)
    assert res.returncode == 0 and "sphere" in res.stdout, res.stderr
    res = subprocess.run([sys.executable, "-c", "import meshmap.meshmap"], capture_output=True,
                         text=True, timeout=60, cwd=tmp_path)
    assert res.returncode == 1 and "No module named 'meshmap.meshmap'" in res.stderr


def test_open3d_imports_headless():
    from meshmap._open3d import open3d

    o3d = open3d()
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.eye(3)))
    assert len(pcd.points) == 3


def test_help_does_not_import_numpy(tmp_path):
    """`meshmap --help` stays instant: the numerical stack is imported only to do work."""
    code = ("import sys; from meshmap.cli.main import build_parser;"
            " build_parser().format_help(); print('numpy' in sys.modules)")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=60, cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip() == "False"
