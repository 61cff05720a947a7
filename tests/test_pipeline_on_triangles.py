"""The whole pipeline on a piecewise-linear surface (a triangulated grid built in the tests):
map, place with way points and with bounds, spline and every writer run on the Surface contract
alone (tests/test_place_piecewise_linear.py checks bounds on such surfaces in depth)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from quiet_place import place_quietly
from triangulated import TriangulatedSurface, triangulated_cylinder, triangulated_plane

from meshmap import Bound, fit_spline, make_pattern, map_pattern, surface_from_dict
from meshmap.cli.main import main
from meshmap.export import WRITERS, write_toolpath
from meshmap.printing.settings import gcode_settings


@pytest.fixture(scope="module")
def cylinder():
    return triangulated_cylinder()


def test_map_lies_on_the_triangles(cylinder):
    path = map_pattern(cylinder, make_pattern("spiral", {"alpha": 0.05}), (0, 6 * math.pi))
    _, dist = cylinder.project(path.points)
    assert np.max(dist) <= 1e-12 * cylinder.size
    np.testing.assert_allclose(cylinder.inverse(path.points), path.uv, rtol=0, atol=1e-12)
    assert np.allclose(np.linalg.norm(path.tangents, axis=1), 1.0)
    # the chart's distortion is reported, not assumed: chords are shorter than arcs
    assert path.distortion.sigma_min < 1.0


def test_map_on_a_flat_grid_keeps_lengths():
    plane = triangulated_plane()
    path = map_pattern(plane, make_pattern("rose", {"alpha": 1.5}), None, samples=400)
    assert path.surface.map_kind == "isometric"
    assert path.length_3d == pytest.approx(path.length_2d, rel=1e-12)


def test_place_through_way_points(cylinder):
    spiral = make_pattern("spiral", {"alpha": 0.04})
    K = np.array([[0.9, -0.2, 0.1], [0.3, 0.8, -0.2], [0.0, 0.0, 1.0]])
    thetas = np.array([3.0, 9.0, 15.0])
    waypoints = cylinder.point(spiral(thetas) @ K[:2, :2].T + K[:2, 2])
    placed = place_quietly(spiral, cylinder, waypoints=waypoints, theta_range=(0, 6 * math.pi))
    assert placed.verdict == "feasible"
    assert max(w["distance"] for w in placed.waypoints) <= 1e-9 * cylinder.size
    # three way points leave freedom: the least ||K||^2 is at most the K they came from
    assert placed.norm2 <= float(np.sum(K**2)) + 1e-9
    assert placed.toolpath.as_dict()["placement"]["verdict"] == "feasible"


def test_place_with_bounds(cylinder):
    spiral = make_pattern("spiral", {"alpha": 0.04})
    placed = place_quietly(spiral, cylinder, bounds=[Bound("z", -0.5, 0.5)],
                           theta_range=(0, 6 * math.pi))
    assert placed.verdict == "feasible"
    z = placed.path.points[:, 2]
    assert np.max(z) <= 0.5 + 1e-9 * cylinder.size and np.min(z) >= -0.5 - 1e-9 * cylinder.size
    assert [b["achieved"] for b in placed.bounds] == pytest.approx([-0.5, 0.5], abs=1e-12)


def test_spline_through_points_on_the_triangles(cylinder):
    uv = np.array([[-1.0, -1.2], [-0.4, -0.3], [0.2, 0.1], [0.9, 1.0]])
    points = cylinder.point(uv)
    path = fit_spline(cylinder, points, samples=61)
    np.testing.assert_allclose(path.points[path.is_input], points, rtol=0,
                               atol=1e-9 * cylinder.size)
    _, dist = cylinder.project(path.points)
    assert np.max(dist) <= 1e-9 * cylinder.size
    assert path.parameter_name == "t" and len(path) == 61


@pytest.mark.parametrize("name", list(WRITERS))
def test_every_writer_writes_a_path_on_the_triangles(cylinder, name, tmp_path):
    path = map_pattern(cylinder, make_pattern("rose", {"alpha": 0.8}), None, samples=50)
    writer = WRITERS[name]
    target = tmp_path / f"path{writer.suffixes[0]}"
    # the half cylinder reaches z = -1.5: lift it onto the printer's bed
    options = {"gcode": gcode_settings(origin=(110, 110, 5))}
    assert write_toolpath(path, [(writer, target)], options=options) == [str(target)]
    assert target.stat().st_size > 0
    if name == "json":
        again = surface_from_dict(json.loads(target.read_text()))
        assert isinstance(again, TriangulatedSurface)
        assert np.array_equal(again.point(path.uv), path.points)


def test_the_command_line_maps_onto_a_saved_triangulated_surface(cylinder, tmp_path, capsys):
    """A surface file of another kind (registered by its implementation) feeds --surface."""
    doc = tmp_path / "grid.json"
    doc.write_text(json.dumps(cylinder.to_dict()))
    out = tmp_path / "p.csv"
    assert main(["map", "--surface", str(doc), "--pattern", "spiral", "--pattern-param",
                 "alpha=0.03", "--samples", "40", "-o", str(out), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["surface"]["kind"] == "test-triangulated" and report["samples"] >= 40
    assert main(["place", "--surface", str(doc), "--pattern", "spiral", "--theta", "0:6pi",
                 "--pattern-param", "alpha=0.04", "--bounds", "z=-0.5:0.5", "--json"]) == 0
    placed = json.loads(capsys.readouterr().out)["placement"]
    assert placed["verdict"] == "feasible" and placed["max_error"] <= 1e-9 * cylinder.size
