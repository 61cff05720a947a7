"""``meshmap place``: way points met and written, bounds met, refusals on one line, help."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys

import numpy as np
import pytest

from meshmap.build import make_surface
from meshmap.cli.main import main
from meshmap.patterns import make_pattern

R = 38.1
#: A similarity K (rotation by atan2(0.6, 0.8), scale 1, a shift) and the thetas it is met at.
K_TRUE = np.array([[0.8, -0.6, 2.0], [0.6, 0.8, -1.0], [0.0, 0.0, 1.0]])
THETAS = [3.0, 8.0, 12.0]
FAST = ("--solver-samples", "400")


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def read_csv(path):
    with open(path) as fh:
        header = fh.readline().strip().split(",")
    return header, np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)


def waypoints_from_K(kind, params, K, thetas):
    """World points that the spiral placed by ``K`` passes at ``thetas`` (the CLI's chart)."""
    surface = make_surface(kind, params)
    r = make_pattern("spiral", {})(np.array(thetas))
    return surface.point(r @ K[:2, :2].T + K[:2, 2])


def write_points(path, pts, header=True):
    rows = [",".join(f"{c:.17g}" for c in p) for p in pts]
    path.write_text(("x,y,z\n" if header else "") + "\n".join(rows) + "\n")
    return path


def assert_one_error_line(code, err, needle):
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("meshmap: error: "), err
    assert needle in lines[0], err
    assert "Traceback" not in err


@pytest.fixture
def sphere_waypoints(tmp_path):
    pts = waypoints_from_K("sphere", {"R": R}, K_TRUE, THETAS)
    np.testing.assert_allclose(np.linalg.norm(pts, axis=1), R, rtol=1e-12)  # on the sphere
    return pts, write_points(tmp_path / "wp.csv", pts)


def test_sphere_waypoints_from_a_similarity_are_met_and_written(sphere_waypoints, tmp_path,
                                                                  capsys):
    pts, wp = sphere_waypoints
    csv = tmp_path / "path.csv"
    code, out, err = run(capsys, "place", "--surface", "sphere", "--param", f"R={R}",
                         "--pattern", "spiral", "--waypoints", wp, "--transform", "similarity",
                         *FAST, "--samples", "50", "--csv", csv, "--json")
    assert code == 0, err
    r = json.loads(out)
    assert 50 <= r["samples"] <= 53  # evenly spaced samples plus the way points' thetas
    pl = r["placement"]
    assert pl["verdict"] == "feasible"
    assert pl["transform"] == "similarity" and pl["objective"] == "paper"
    assert pl["equations"] == 3 and pl["dof"] == 4
    assert len(pl["waypoints"]) == 3
    for w, p in zip(pl["waypoints"], pts):
        np.testing.assert_allclose(w["point"], p, rtol=0, atol=1e-12)
        assert w["offset"] < 1e-9 * R
        assert w["distance"] < 1e-9 * R
    assert pl["max_error"] < 1e-9 * R
    K = np.array(pl["K"])
    assert r["K"] == pl["K"]  # the path's K is the placement's
    assert abs(K[0, 0] - K[1, 1]) < 1e-12 and abs(K[0, 1] + K[1, 0]) < 1e-12  # a similarity
    assert r["outputs"] == [str(csv)]

    header, table = read_csv(csv)
    assert header == ["x", "y", "z", "nx", "ny", "nz", "u", "v", "theta"]
    assert len(table) == r["samples"]
    xyz, uv, theta = table[:, :3], table[:, 6:8], table[:, 8]
    np.testing.assert_allclose(np.linalg.norm(xyz, axis=1), R, rtol=1e-12)
    for w, p in zip(pl["waypoints"], pts):  # each way point is a sample of the written path
        nearest = np.min(np.linalg.norm(xyz - p, axis=1))
        assert nearest < 1e-9 * R, nearest
        assert np.min(np.abs(theta - w["theta"])) < 1e-12
    # the written (u, v) is the reported K applied to the spiral at the written thetas
    r_cp = make_pattern("spiral", {})(theta)
    np.testing.assert_allclose(uv, r_cp @ K[:2, :2].T + K[:2, 2], atol=1e-9)


def test_waypoint_off_the_surface_is_refused_unless_projected(sphere_waypoints, tmp_path,
                                                              capsys, monkeypatch):
    pts, _ = sphere_waypoints
    off = pts.copy()
    off[1] *= (R + 1) / R  # 1 unit outward, along the normal
    wp = write_points(tmp_path / "off.csv", off, header=False)
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    argv = ("place", "--surface", "sphere", "--param", f"R={R}", "--pattern", "spiral",
            "--waypoints", wp, *FAST, "--csv", "out.csv", "-o", "out.json")
    code, out, err = run(capsys, *argv)
    assert_one_error_line(code, err, "way point 2")
    assert "off the surface (tolerance 0.0381)" in err and "--project-waypoints" in err
    assert out == ""
    assert os.listdir(work) == []  # nothing written, not even a temporary file

    code, out, err = run(capsys, *argv, "--project-waypoints")
    assert code == 0, err
    assert sorted(os.listdir(work)) == ["out.csv", "out.json"]
    doc = json.loads((work / "out.json").read_text())
    rows = doc["placement"]["waypoints"]
    assert rows[1]["offset"] == pytest.approx(1.0, abs=1e-9)
    np.testing.assert_allclose(rows[1]["projected"], pts[1], atol=1e-9)
    assert all(w["offset"] < 1e-9 for i, w in enumerate(rows) if i != 1)
    assert doc["placement"]["verdict"] == "feasible"
    assert max(w["distance"] for w in rows) < 1e-9 * R
    # the tolerance is the option's, not the default 1e-3 R
    code, _, err = run(capsys, *argv, "--waypoint-tolerance", "0.5")
    assert_one_error_line(code, err, "(tolerance 0.5)")
    assert sorted(os.listdir(work)) == ["out.csv", "out.json"]


def test_bounds_on_the_plane_are_met_and_the_flattening_warned(tmp_path, capsys):
    csv = tmp_path / "p.csv"
    code, out, err = run(capsys, "place", "--surface", "plane", "--pattern", "spiral",
                         "--bounds", "x=-10:12", "--theta", "0:4pi", *FAST, "--csv", csv,
                         "--json")
    assert code == 0, err
    # only x is bounded: the least ||K||^2 zeroes the second row and warns, in one line
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("meshmap: warning: ") and "flattens" in err
    r = json.loads(out)
    assert r["theta"] == pytest.approx([0, 4 * np.pi], abs=1e-12)
    pl = r["placement"]
    assert pl["verdict"] == "feasible" and pl["equations"] == 2
    sides = {b["side"]: b for b in pl["bounds"]}
    assert sides["min"]["target"] == -10 and sides["max"]["target"] == 12
    for b in pl["bounds"]:
        assert b["axis"] == "x" and b["kind"] == "level" and b["mode"] == "exact"
        assert abs(b["achieved"] - b["target"]) < 1e-9 and b["error"] < 1e-9
    _, table = read_csv(csv)  # the extremes are samples of the written path
    assert table[:, 0].min() == pytest.approx(-10, abs=1e-9)
    assert table[:, 0].max() == pytest.approx(12, abs=1e-9)


def test_ordered_inside_bounds_and_shape_objective(tmp_path, capsys):
    pts = waypoints_from_K("plane", {}, K_TRUE, THETAS)[::-1]  # against the spiral's way
    wp = write_points(tmp_path / "wp.csv", pts)
    doc = tmp_path / "r.json"
    code, out, err = run(capsys, "place", "--surface", "plane", "--pattern", "spiral",
                         "--waypoints", wp, "--ordered", "--bounds", "x=-30:30",
                         "--bounds-mode", "inside", "--objective", "shape", "--seed", "3",
                         *FAST, "-o", doc)
    assert code == 0, err
    pl = json.loads(doc.read_text())["placement"]
    assert pl["verdict"] == "feasible" and pl["objective"] == "shape"
    assert pl["equations"] == 3  # inside bounds add no equation
    thetas = [w["theta"] for w in pl["waypoints"]]
    assert thetas[0] < thetas[1] < thetas[2]  # visited in the file's order
    assert max(w["distance"] for w in pl["waypoints"]) < 1e-9
    M = np.array(pl["K"])[:2, :2]  # the shape is kept: M is (nearly) a scaled rotation
    assert abs(M[0, 0] - M[1, 1]) + abs(M[0, 1] + M[1, 0]) < 1e-3 * np.linalg.norm(M)
    assert len(pl["bounds"]) == 2
    for b in pl["bounds"]:
        assert b["mode"] == "inside" and b["kind"] == "level" and b["error"] == 0
        assert -30 < b["achieved"] < 30
        side = "min" if b["side"] == "min" else "max"
        line = next(line for line in out.splitlines() if line.startswith(f"  bound x {side}"))
        assert f"target {b['target']:.6g}, achieved {b['achieved']:.9g}, error 0" in line
        assert line.endswith("(level, inside)")
    assert f"wrote       {doc}" in out


def test_bound_outside_the_cylinder_is_refused(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, out, err = run(capsys, "place", "--surface", "cylinder", "--param", "a=1",
                         "--pattern", "spiral", "--bounds", "y=2:3", *FAST, "--csv", "out.csv")
    assert_one_error_line(code, err, "y min 2 lies outside the surface")
    assert "[-1, 1]" in err
    assert out == "" and os.listdir(tmp_path) == []


@pytest.mark.parametrize("bound,needle", [
    ("z=abc", "expected AXIS=MIN:MAX"),
    ("z=abc:1", "'abc' is not a number"),
    ("q=0:1", "expected AXIS=MIN:MAX"),
    ("z=0", "expected AXIS=MIN:MAX"),
    ("z=:", "neither a minimum nor a maximum"),
    ("z=2:1", "must be below the maximum"),
])
def test_malformed_bounds_are_refused(bound, needle, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, out, err = run(capsys, "place", "--surface", "cylinder", "--param", "a=1",
                         "--pattern", "spiral", "--bounds", bound, "--csv", "out.csv")
    assert_one_error_line(code, err, needle)
    assert out == ""
    assert bound in err or needle.startswith(("neither", "must"))
    assert os.listdir(tmp_path) == []


def test_same_axis_bounded_twice_is_refused(capsys):
    code, _, err = run(capsys, "place", "--surface", "cylinder", "--param", "a=1",
                       "--pattern", "spiral", "--bounds", "z=0:1", "--bounds", "z=-1:")
    assert_one_error_line(code, err, "gives z twice")


@pytest.mark.parametrize("content,needle", [
    (None, "not found"),
    ("", "is empty"),
    ("x,y,z\n", "no data rows"),
    ("# only a comment\n\n", "is empty"),
    ("x,y,z\n1,2\n", "line 2"),
])
def test_missing_or_empty_waypoint_file_is_refused(content, needle, tmp_path, capsys,
                                                   monkeypatch):
    monkeypatch.chdir(tmp_path)
    wp = tmp_path / "wp.csv"
    if content is not None:
        wp.write_text(content)
    code, out, err = run(capsys, "place", "--surface", "sphere", "--param", f"R={R}",
                         "--pattern", "spiral", "--waypoints", wp, "--csv", "out.csv")
    assert_one_error_line(code, err, needle)
    assert out == ""
    assert "wp.csv" in err
    assert not (tmp_path / "out.csv").exists()


def test_no_goals_and_bad_numbers_are_refused(capsys):
    base = ("place", "--surface", "plane", "--pattern", "spiral")
    code, _, err = run(capsys, *base)
    assert_one_error_line(code, err, "nothing to place")
    code, _, err = run(capsys, *base, "--bounds", "x=0:1", "--seed", "-1")
    assert_one_error_line(code, err, "seed must be at least 0")
    code, _, err = run(capsys, *base, "--bounds", "x=0:1", "--starts", "0")
    assert_one_error_line(code, err, "starts must be at least 1")
    code, _, err = run(capsys, *base, "--bounds", "x=0:1", "--solver-samples", "1")
    assert_one_error_line(code, err, "solver samples must be at least 2")
    code, _, err = run(capsys, *base, "--bounds", "x=0:1", "--theta", "6pi:0")
    assert_one_error_line(code, err, "theta")


@pytest.mark.parametrize("argv", [
    ["--transform", "projective"],
    ["--objective", "pretty"],
    ["--bounds-mode", "loose"],
    ["--seed", "one"],
    ["--waypoint-tolerance", "tight"],
])
def test_unknown_choices_are_refused_by_argparse(argv, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["place", "--surface", "plane", "--pattern", "spiral", "--bounds", "x=0:1", *argv])
    _, err = capsys.readouterr()
    assert exc.value.code == 2
    assert err.count("\n") == 1 and err.startswith("meshmap: error: ")
    assert argv[0] in err and argv[1] in err


def test_human_summary_shows_the_verdict_and_K(tmp_path, capsys):
    pts = waypoints_from_K("plane", {}, K_TRUE, THETAS)
    wp = write_points(tmp_path / "wp.csv", pts)
    csv = tmp_path / "p.csv"
    code, out, err = run(capsys, "place", "--surface", "plane", "--pattern", "spiral",
                         "--waypoints", wp, *FAST, "--csv", csv)
    assert code == 0, err
    lines = out.splitlines()
    assert lines[0].startswith("spiral on the plane") and "affine K, objective paper" in lines[0]
    assert re.match(r"^  verdict +feasible: 3 equations, 6 degrees of freedom$", lines[1])
    # K: three rows of three numbers, the first row labelled
    assert lines[2].startswith("  K ")
    rows = [re.findall(r"-?\d[\d.e+-]*", line.split("[", 1)[1]) for line in lines[2:5]]
    K = np.array(rows, dtype=float)
    assert K.shape == (3, 3) and K[2].tolist() == [0, 0, 1]
    # the printed K (6 significant digits) is the K of the written path
    _, table = read_csv(csv)
    r_cp = make_pattern("spiral", {})(table[:, 8])
    uv = r_cp @ K[:2, :2].T + K[:2, 2]
    assert np.max(np.abs(uv - table[:, 6:8])) < 1e-4 * np.max(np.abs(table[:, 6:8]))
    norm2 = float(re.search(r"\|\|K\|\|\^2 +(\S+)", out).group(1))
    assert norm2 == pytest.approx(np.sum(K**2), rel=1e-4)
    assert re.search(r"E_cd +\S+, worst error \S+", out)
    assert re.search(r"solve +\d+ ms, \d+ starts", out)
    wp_lines = [line for line in lines if line.startswith("  way point")]
    assert len(wp_lines) == 3
    for line in wp_lines:
        distance = float(line.rsplit("distance ", 1)[1])
        assert distance < 1e-9
        assert float(re.search(r"offset (\S+),", line).group(1)) < 1e-9
    assert "lengths     scale 1 .. 1" in out  # the plane's map is isometric
    assert "angles      worst sigma1/sigma2 1" in out
    assert out.rstrip().endswith(f"wrote       {csv}")


def test_help_lists_place_and_its_options(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["place", "--help"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    for option in ("--waypoints", "--bounds", "--bounds-mode", "--ordered",
                   "--waypoint-tolerance", "--project-waypoints", "--transform",
                   "--objective", "--seed", "--starts", "--solver-samples", "--csv",
                   "--json"):
        assert option in out
    assert "data/waypoints/paper-sphere-spiral.csv" in out
    with pytest.raises(SystemExit) as exc:
        main(["--help"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    assert re.search(r"^    place +place a pattern", out, re.MULTILINE)
    assert "meshmap place --surface" in out


def test_help_examples_use_files_that_exist():
    from meshmap.cli import main as cli_main
    from meshmap.cli import place_cmd

    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    text = place_cmd.EPILOG + cli_main.EPILOG
    files = re.findall(r"data/\S+\.csv", text)
    assert len(files) >= 3
    for name in files:
        assert os.path.isfile(os.path.join(root, name)), name


def test_the_choices_of_the_command_line_are_the_library_s():
    """--transform and --objective are written out for a fast --help; they must not drift."""
    from meshmap.cli.main import build_parser
    from meshmap.placement import OBJECTIVES, TRANSFORMS

    place = build_parser()._subparsers._group_actions[0].choices["place"]
    choices = {a.dest: tuple(a.choices) for a in place._actions if a.choices}
    assert choices["transform"] == tuple(TRANSFORMS)
    assert choices["objective"] == tuple(OBJECTIVES)


def test_fig2_does_not_import_the_optimiser(tmp_path):
    """Fig. 2 (separable bounds) is solved by Newton steps on its KKT conditions: the whole
    command runs without importing scipy.optimize (about half a second of a run), nor the
    cone solver's cvxpy and scipy.sparse (0.25 s), which only ``--waypoint-radius`` needs."""
    code = ("import sys; from meshmap.cli.main import main;"
            " argv = 'place --surface cylinder --param a=1 --pattern spiral --pattern-param"
            " omega=2 --theta 0:6pi --bounds z=-1:2 --bounds y=0.5:1 --json'.split();"
            " assert main(argv) == 0;"
            " print(sorted(m for m in ('scipy.optimize', 'scipy.sparse', 'cvxpy')"
            " if m in sys.modules), file=sys.stderr)")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120, cwd=tmp_path, check=False)
    assert res.returncode == 0, res.stderr
    assert json.loads(res.stdout)["placement"]["norm2"] == pytest.approx(2.2396276, abs=1e-6)
    assert res.stderr.strip().splitlines()[-1] == "[]"


def test_summary_says_the_certificate_and_that_inside_bounds_are_inactive(tmp_path, capsys):
    pts = waypoints_from_K("plane", {}, K_TRUE, THETAS)
    wp = write_points(tmp_path / "wp.csv", pts)
    code, out, err = run(capsys, "place", "--surface", "plane", "--pattern", "spiral",
                         "--waypoints", wp, "--bounds", "x=-1000:1000", "--bounds-mode",
                         "inside", *FAST, "--json")
    assert code == 0, err
    pl = json.loads(out)["placement"]
    assert pl["optimality"]["status"] == "certified"
    assert pl["optimality"]["bounds"].startswith("inactive")
    code, out, err = run(capsys, "place", "--surface", "plane", "--pattern", "spiral",
                         "--waypoints", wp, "--bounds", "x=-1000:1000", "--bounds-mode",
                         "inside", *FAST)
    line = next(line for line in out.splitlines() if line.startswith("  optimality"))
    assert "certified global optimum at resolution" in line
    assert line.endswith("; the bounds are inactive at it")


def test_a_way_point_beyond_an_inside_bound_is_infeasible_and_says_why(tmp_path, capsys):
    """The path passes through its way points: one above the z max that it must keep makes
    the placement infeasible before any search; the summary says which and by how much."""
    wp = write_points(tmp_path / "wp.csv", [[0.0, 1.0, 0.5]])  # on the unit cylinder
    args = ("place", "--surface", "cylinder", "--param", "a=1", "--pattern", "spiral",
            "--theta", "0:2pi",
            "--waypoints", wp, "--bounds", "z=-1:0.4", "--bounds-mode", "inside", *FAST)
    code, out, err = run(capsys, *args, "--json")
    assert code == 0, err
    pl = json.loads(out)["placement"]
    assert pl["verdict"] == "infeasible"
    assert pl["optimality"]["infeasible"] == ("way point 1 is 0.1 above the z max 0.4 that the"
                                              " path must keep")
    code, out, err = run(capsys, *args)
    assert "  why         way point 1 is 0.1 above the z max 0.4" in out
