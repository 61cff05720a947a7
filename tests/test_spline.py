"""Splines on surfaces through measured points (section IV): exactness, seams, Fig. 5, CLI."""

from __future__ import annotations

import json
import os

import numpy as np
import pytest

from meshmap import SURFACES, make_surface
from meshmap.cli.main import main
from meshmap.patterns import make_pattern
from meshmap.spline import fit_spline

CASES = [
    pytest.param(kind, params, id=f"{kind}[{','.join(f'{k}={v:g}' for k, v in params.items())}]")
    for kind, cls in SURFACES.items()
    for params in cls.EXAMPLES
]


def curve_points(surface, n=12, closed=False):
    """Points on a smooth curve: an ellipse-like flat loop or arc inside the sample box."""
    (u0, u1), (v0, v1) = surface.chart.sample_box()
    s = np.linspace(0, 2 * np.pi if closed else 1.5 * np.pi, n, endpoint=not closed)
    cu, cv = 0.5 * (u0 + u1), 0.5 * (v0 + v1)
    uv = np.stack([cu + 0.4 * (u1 - u0) * np.cos(s), cv + 0.3 * (v1 - v0) * np.sin(s)], -1)
    return surface.point(uv)


def c2_jumps(path):
    """Largest jump of the first and second derivatives of the flat spline at interior knots."""
    t = path.knot_t[1:-1]
    eps = 1e-7 * (path.knot_t[-1] - path.knot_t[0])
    out = []
    for order in (1, 2):
        left = path.curve.flat_derivative(t - eps, order)
        right = path.curve.flat_derivative(t + eps, order)
        scale = np.max(np.abs(path.curve.flat_derivative(path.knot_t, order))) + 1e-300
        out.append(np.max(np.abs(left - right)) / scale)
    return out


@pytest.mark.parametrize("kind,params", CASES)
@pytest.mark.parametrize("closed", [False, True])
def test_spline_through_points_on_surface_c2(kind, params, closed):
    surface = make_surface(kind, params)
    pts = curve_points(surface, closed=closed)
    path = fit_spline(surface, pts, closed=closed, samples=200)
    # passes through the points (they are samples) ...
    got = path.points[path.is_input]
    np.testing.assert_allclose(got, pts, atol=1e-9 * surface.size)
    # ... lies on the surface ...
    assert np.max(np.abs(surface.implicit(path.points))) <= 1e-12 * surface.size
    # ... and is C2 in (u, v): derivative jumps at knots only of order eps (1e-7 of the span)
    jump1, jump2 = c2_jumps(path)
    assert jump1 < 1e-5 and jump2 < 1e-5
    if closed:
        np.testing.assert_allclose(path.points[-1], path.points[0], atol=1e-9 * surface.size)
    assert len(path.t) == 200


def test_loop_around_a_cylinder_closes_and_never_jumps_the_seam():
    surface = make_surface("cylinder", {"a": 2.0})
    phi = np.linspace(0, 2 * np.pi, 9, endpoint=False) + 0.3
    pts = np.stack([2 * np.cos(phi), 2 * np.sin(phi), 0.5 * np.sin(2 * phi)], -1)
    path = fit_spline(surface, pts, closed=True, spacing=0.05)
    assert abs(path.drift[1]) == pytest.approx(2 * np.pi * 2.0, rel=1e-12)  # once round
    steps = np.linalg.norm(np.diff(path.points, axis=0), axis=1)
    assert np.max(steps) <= 0.05 + 1e-12  # no jump anywhere, the seam included
    assert path.max_turn_deg < 5
    np.testing.assert_allclose(path.points[-1], path.points[0], atol=1e-12)
    # C2 across the closing point too: periodic spline plus a whole period of drift
    d0, d1 = path.curve.flat_derivative([0.0, path.knot_t[-1]])
    np.testing.assert_allclose(d0, d1, atol=1e-12)


def test_loop_around_a_torus_tube_unwraps():
    surface = make_surface("torus", {"c": 3.0, "a": 1.0})
    v = np.linspace(0, 2 * np.pi, 10, endpoint=False)
    pts = np.stack([(3 + np.cos(v)) * np.cos(0.2 * np.sin(v)),
                    (3 + np.cos(v)) * np.sin(0.2 * np.sin(v)), np.sin(v)], -1)
    path = fit_spline(surface, pts, closed=True, samples=300)
    steps = np.linalg.norm(np.diff(path.points, axis=0), axis=1)
    assert np.max(steps) < 3 * np.median(steps)
    assert np.max(np.abs(surface.implicit(path.points))) <= 1e-12 * surface.size


def test_loop_around_a_cone_apex_uses_a_periodic_chart():
    surface = make_surface("cone", {"a": 1.0})
    phi = np.linspace(0, 2 * np.pi, 12, endpoint=False)
    z = 1 + 0.2 * np.sin(3 * phi)
    pts = np.stack([z * np.cos(phi), z * np.sin(phi), z], -1)
    path = fit_spline(surface, pts, closed=True, samples=240)
    assert "cross a seam" in path.chart_note
    assert path.max_turn_deg < 10
    np.testing.assert_allclose(path.points[path.is_input], pts, atol=1e-12)


def test_paper_fig5_rose_points_on_a_cone():
    """Fig. 5: rose points on the cone a = b = 1, splined in the plane and mapped back."""
    surface = make_surface("cone", {"a": 1.0})
    rose = make_pattern("rose", {"alpha": 0.5})
    theta = np.linspace(0, 2 * np.pi, 41)[:-1]
    pts = surface.point(rose(theta))
    path = fit_spline(surface, pts, closed=True, samples=400)
    np.testing.assert_allclose(path.points[path.is_input], pts, atol=1e-12)
    assert np.max(np.abs(surface.implicit(path.points))) <= 1e-12 * surface.size
    # the spline follows the true rose: the development is isometric, so compare in the plane
    dense = rose(np.linspace(0, 2 * np.pi, 20001))
    miss = np.min(np.linalg.norm(path.uv[:, None] - dense[None], axis=-1), axis=1)
    assert np.max(miss) < 2e-3 * 0.5  # cubic interpolation of 40 points: 0.2% of the rose size


def test_input_points_among_samples_with_spacing():
    surface = make_surface("sphere", {"R": 38.1})
    pts = curve_points(surface, n=7)
    path = fit_spline(surface, pts, spacing=1.0)
    assert np.sum(path.is_input) == 7
    steps = np.linalg.norm(np.diff(path.points, axis=0), axis=1)
    assert np.max(steps) <= 1.0 + 1e-12


def test_duplicates_dropped_with_warning():
    surface = make_surface("plane")
    pts = np.array([[0, 0, 0], [1, 0, 0], [1, 0, 0], [2, 1, 0.0]])
    with pytest.warns(UserWarning, match="dropped 1 duplicate"):
        path = fit_spline(surface, pts)
    assert np.sum(path.is_input) == 3


def test_points_off_the_surface_refused_unless_projected():
    surface = make_surface("sphere", {"R": 1.0})
    pts = np.array([[0, 0, 1.0], [0.6, 0, 0.8], [0, 0.6, 0.9]])  # last one 0.08 outside
    with pytest.raises(Exception, match="point 3 .* off the surface"):
        fit_spline(surface, pts)
    path = fit_spline(surface, pts, project=True)
    assert path.offsets[2] == pytest.approx(np.sqrt(0.36 + 0.81) - 1, rel=1e-12)


# --- the command -------------------------------------------------------------------------
def write_points(path, pts, header=True):
    with open(path, "w") as fh:
        if header:
            fh.write("x,y,z\n")
        for p in pts:
            fh.write(",".join(f"{x:.17g}" for x in p) + "\n")


def test_cli_estimates_cone_parameters_to_1e_9(tmp_path, capsys):
    truth = make_surface("cone", {"a": 0.7, "b": 1.3})
    pts = curve_points(truth, n=10)
    write_points(tmp_path / "p.csv", pts)
    code = main(["spline", str(tmp_path / "p.csv"), "--surface", "cone", "--json",
                 "--csv", str(tmp_path / "out.csv"), "--ply", str(tmp_path / "out.ply")])
    out, err = capsys.readouterr()
    assert code == 0, err
    r = json.loads(out)
    assert r["params_estimated"] is True
    assert r["surface"]["params"]["a"] == pytest.approx(0.7, rel=1e-9)
    assert r["surface"]["params"]["b"] == pytest.approx(1.3, rel=1e-9)
    assert len(r["points"]) == 10 and r["max_offset"] < 1e-9
    for key in ("length_3d", "max_turn_deg", "surface", "points"):
        assert key in r
    with open(tmp_path / "out.csv") as fh:
        assert fh.readline().strip() == "x,y,z,nx,ny,nz,u,v,t"
    table = np.loadtxt(tmp_path / "out.csv", delimiter=",", skiprows=1)
    assert table.shape == (r["samples"], 9)
    assert (tmp_path / "out.ply").read_text().startswith("ply\n")


def test_cli_accepts_a_surface_json(tmp_path, capsys):
    (tmp_path / "s.json").write_text(json.dumps({
        "type": "cylinder", "params": {"a": 2.0},
        "rotation": np.eye(3)[[1, 2, 0]].T.tolist(), "center": [1.0, 2.0, 3.0]}))
    from meshmap.surface_io import load_surface

    s = load_surface(str(tmp_path / "s.json"))
    pts = curve_points(s, n=6)
    write_points(tmp_path / "p.csv", pts, header=False)
    code = main(["spline", str(tmp_path / "p.csv"), "--surface", str(tmp_path / "s.json"),
                 "--json"])
    out, err = capsys.readouterr()
    assert code == 0, err
    r = json.loads(out)
    assert r["surface"]["center"] == [1.0, 2.0, 3.0] and r["max_offset"] < 1e-9


BAD = [
    ("0,0,1\n", ["--surface", "sphere", "--param", "R=1"], "at least 2"),
    ("x,y,z\n0,0,1\n0,abc,1\n", ["--surface", "sphere", "--param", "R=1"], "abc"),
    ("0,0,1\n0.6,0,0.8\n0,0.6,0.9\n", ["--surface", "sphere", "--param", "R=1"],
     "off the surface"),
    ("0,0,1\n0.6,0,0.8\n", ["--surface", "sphere", "--param", "R=1", "--closed", "--bc",
                            "natural"], "--bc does not apply"),
    ("0,0,1\n0.6,0,0.8\n", ["--surface", "sphere", "--param", "R=1", "--knots", "uniform"],
     "invalid choice"),
]


def test_surface_file_errors_are_one_line(tmp_path, capsys):
    (tmp_path / "p.csv").write_text("0,0,1\n0.6,0,0.8\n")
    (tmp_path / "bad.json").write_text("{not json")
    (tmp_path / "none.json").write_text('{"params": {}}')
    for surface, needle in ((str(tmp_path / "missing.json"), "not found"),
                            (str(tmp_path / "bad.json"), "not readable JSON"),
                            (str(tmp_path / "none.json"), "no surface 'type'")):
        code = exit_code(["spline", str(tmp_path / "p.csv"), "--surface", surface])
        _, err = capsys.readouterr()
        assert code == 2 and err.count("\n") == 1 and needle in err, err


def exit_code(argv):
    try:
        return main(argv)
    except SystemExit as exc:  # argparse's own refusals
        return exc.code


@pytest.mark.parametrize("text,argv,needle", BAD, ids=[b[2] for b in BAD])
def test_cli_bad_input_one_line_exit_2_no_output(text, argv, needle, tmp_path, capsys,
                                                 monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "p.csv").write_text(text)
    code = exit_code(["spline", "p.csv", *argv, "--csv", "out.csv"])
    _, err = capsys.readouterr()
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("meshmap: error: ") and needle in lines[0]
    assert sorted(os.listdir(tmp_path)) == ["p.csv"]


def test_cli_estimates_only_the_parameters_not_given(tmp_path, capsys):
    truth = make_surface("torus", {"c": 3.0, "a": 0.8})
    write_points(tmp_path / "p.csv", curve_points(truth, n=8))
    code = main(["spline", str(tmp_path / "p.csv"), "--surface", "torus", "--param", "c=3",
                 "--json"])
    out, err = capsys.readouterr()
    assert code == 0, err
    r = json.loads(out)
    assert r["params_estimated"] and r["surface"]["params"]["c"] == 3.0
    assert r["surface"]["params"]["a"] == pytest.approx(0.8, rel=1e-9)


def test_a_given_chart_centre_is_kept(tmp_path, capsys):
    truth = make_surface("sphere", {"R": 10.0})
    pts = curve_points(truth, n=6)
    write_points(tmp_path / "p.csv", pts)
    code = main(["spline", str(tmp_path / "p.csv"), "--surface", "sphere", "--param", "R=10",
                 "--center", "10,0,0", "--json"])
    out, err = capsys.readouterr()
    assert code == 0, err
    r = json.loads(out)
    assert r["chart_center"] == pytest.approx([10, 0, 0]) and "as centred" in r["chart"]


@pytest.mark.parametrize("scale", [1.0, 1e3, 1e9, 1e12])
def test_a_cone_spline_works_at_any_scale(scale):
    """A cone's size is 1 whatever the points' scale: the chart check follows the points."""
    cone = make_surface("cone", {"a": 1.0})
    uv = np.array([[1.0, 0.2], [1.3, 0.6], [1.5, 1.0], [1.2, 1.4]])
    pts = cone.point(uv) * scale
    path = fit_spline(cone, pts, project=True)
    np.testing.assert_allclose(path.points[path.is_input], pts, rtol=1e-12)
