"""Nozzle clearance (:mod:`meshmap.clearance`, :mod:`meshmap.cone_search`): each claim checked
against a computation that does not go through the check's own code: tilts from the normals
(or the points) in numpy, cones tested against every point of a dense sampling of the surface
made here from its equation, the search against all pairs."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy.spatial import cKDTree

from meshmap import make_pattern, make_surface, map_pattern
from meshmap.clearance import (
    DEFAULT_CLEARANCE_RESOLUTION,
    MAX_CLEARANCE_RESOLUTION,
    check_clearance,
    mesh_tolerance,
)
from meshmap.cone_search import any_inside, brute_force_inside
from meshmap.errors import ParameterError
from meshmap.patch import surface_patch
from meshmap.patterns import Polyline

RES = 80  # a coarse mesh keeps the tests fast; the intrusions below are deep


def cone(half_angle_deg: float, length: float, floor: float = 0.0):
    a = math.radians(half_angle_deg)
    return [(math.cos(a), -math.sin(a), 0.0), (0.0, 1.0, length), (0.0, -1.0, -floor)]


def direct_local(normals: np.ndarray, half_angle_deg: float) -> np.ndarray:
    """Local collisions straight from the normals: the normal line's angle from vertical."""
    return np.degrees(np.arccos(np.clip(np.abs(normals[:, 2]), 0, 1))) > 90 - half_angle_deg


def circle_path(surface, world_radius: float, height: float, n: int = 240):
    """A circle about the vertical axis, as a polyline in the surface's chart (charts of
    surfaces of revolution centred on the axis map such circles to circles)."""
    rho = float(np.hypot(*surface.inverse([world_radius, 0.0, height])))
    t = np.linspace(0, 2 * np.pi, n)
    return map_pattern(surface, Polyline(np.column_stack([rho * np.cos(t), rho * np.sin(t)])),
                       samples=n)


def sphere_points(R: float, step: float) -> np.ndarray:
    th = np.linspace(0, np.pi, int(np.pi * R / step))
    out = []
    for t in th:  # rings of even spacing
        m = max(1, int(2 * np.pi * R * np.sin(t) / step))
        ph = np.linspace(0, 2 * np.pi, m, endpoint=False)
        out.append(np.column_stack([R * np.sin(t) * np.cos(ph), R * np.sin(t) * np.sin(ph),
                                    np.full(m, -R * np.cos(t))]))
    return np.concatenate(out)


# --- the search ------------------------------------------------------------------------
@pytest.mark.parametrize("seed", range(12))
def test_search_equals_every_pair(seed):
    rng = np.random.default_rng(seed)
    rows, cols = rng.integers(1, 30, 2)
    u, v = np.meshgrid(np.linspace(-2, 2, cols), np.linspace(-2, 2, rows))
    z = 0.6 * np.sin(rng.uniform(0, 3) * u) * np.cos(rng.uniform(0, 3) * v) \
        + rng.normal(0, 0.05, u.shape)
    grid = np.stack([u, v, z], axis=-1)
    grid[rng.random(u.shape) < 0.15] = np.nan  # holes: points outside a chart's domain
    count = rng.integers(1, 200)
    tips = np.column_stack([rng.uniform(-2, 2, (count, 2)), rng.uniform(-1, 0.6, count)])
    solids = [cone(rng.uniform(5, 80), rng.uniform(0.1, 2), rng.uniform(0, 0.1)),
              [(1.0, 0.0, 0.5), (0.0, 1.0, 0.7), (0.0, -1.0, 0.7)]]  # a reach cylinder
    for solid in solids:
        np.testing.assert_array_equal(any_inside(tips, grid, solid),
                                      brute_force_inside(tips, grid, solid))


def test_search_refuses_a_half_space_that_is_not_of_revolution():
    with pytest.raises(ValueError, match="a >= 0"):
        any_inside([[0, 0, 0]], [[[0, 0, 1]]], [(-1.0, 0.0, 1.0)])


# --- local -----------------------------------------------------------------------------
def test_local_count_on_a_sphere_equals_the_tilt_of_its_normals():
    R = 38.1
    sphere = make_surface("sphere", {"R": R})
    path = map_pattern(sphere, make_pattern("spiral", {"alpha": 2.5}), (0, 6 * np.pi),
                       samples=400)
    found = check_clearance(path, 30, 10, resolution=RES)
    expected = direct_local(path.normals, 30)
    # on a sphere the normal's tilt is the polar angle of the point, too
    polar = np.degrees(np.arccos(np.abs(path.points[:, 2]) / R))
    assert 0 < expected.sum() < len(path)
    np.testing.assert_array_equal(found.local, expected)
    np.testing.assert_array_equal(expected, polar > 60)
    r = found.as_dict()
    assert r["local"] == int(expected.sum()) and r["global"] == 0  # a dome: nothing above
    assert r["violations"] == r["local"]
    assert r["worst_tilt_deg"] == pytest.approx(polar.max(), abs=1e-9)


def test_a_lying_cylinder_has_local_collisions_on_its_sides_and_no_global_ones():
    # axis along x: the tilt grows from 0 on top to 90 at the sides
    rot = [[0, 0, 1], [0, 1, 0], [-1, 0, 0]]
    pipe = make_surface("cylinder", {"a": 10.0}, rotation=rot, chart_center=[0, 0, 10])
    path = map_pattern(pipe, make_pattern("spiral", {"alpha": 0.8}), (0, 6 * np.pi),
                       samples=300)
    found = check_clearance(path, 25, 8, resolution=RES)
    expected = direct_local(path.normals, 25)
    assert 0 < expected.sum() < len(path)
    np.testing.assert_array_equal(found.local, expected)
    assert not found.intruded.any()


def test_a_steep_cylinder_side_is_all_local():
    wall = make_surface("cylinder", {"a": 10.0})  # upright: vertical sides
    path = map_pattern(wall, make_pattern("spiral"), (0, 4 * np.pi), samples=200)
    r = check_clearance(path, 30, 5, resolution=RES).as_dict()
    assert r["violations"] == r["local"] == len(path) and r["global"] == 0
    assert r["worst_tilt_deg"] == pytest.approx(90, abs=1e-9)
    assert r["ranges"] == [{"start": float(path.parameter[0]), "end": float(path.parameter[-1]),
                            "kind": "local", "samples": len(path)}]


# --- surfaces that never collide -----------------------------------------------------
@pytest.mark.parametrize("tilt", [0.0, 40.0, 59.5])
def test_a_plane_below_the_threshold_never_collides(tilt):
    t = math.radians(tilt)
    rot = [[math.cos(t), 0, math.sin(t)], [0, 1, 0], [-math.sin(t), 0, math.cos(t)]]
    plane = make_surface("plane", {}, rotation=rot)
    path = map_pattern(plane, make_pattern("spiral"), (0, 6 * np.pi), samples=300)
    found = check_clearance(path, 30, 10, resolution=150)
    assert found.violations == 0 and found.covered
    assert found.as_dict()["worst_tilt_deg"] == pytest.approx(tilt, abs=1e-9)


def test_a_plane_above_the_threshold_is_all_local():
    t = math.radians(61)
    rot = [[math.cos(t), 0, math.sin(t)], [0, 1, 0], [-math.sin(t), 0, math.cos(t)]]
    path = map_pattern(make_surface("plane", {}, rotation=rot), make_pattern("spiral"),
                       (0, 6 * np.pi), samples=100)
    r = check_clearance(path, 30, 10, resolution=RES).as_dict()
    assert r["local"] == r["violations"] == len(path)


def test_a_gentle_dome_is_clear():
    dome = make_surface("sphere", {"R": 38.1})
    path = map_pattern(dome, make_pattern("spiral"), (0, 6 * np.pi), samples=300)
    found = check_clearance(path, 30, 20, resolution=150)
    assert found.violations == 0 and found.covered
    assert found.as_dict()["ranges"] == []


# --- global ----------------------------------------------------------------------------
@pytest.mark.parametrize("length, collides", [(10.0, True), (4.0, False)])
def test_a_sphere_bowl_rim_is_a_global_collision_the_local_test_misses(length, collides):
    # the inside of a sphere of radius 10, printed 45 degrees up from the bottom: the tilt
    # (45) is below 90 - 30, but the wall above it steepens into the cone, from 75 degrees
    # up, 4.48 above the tip
    R = 10.0
    bowl = make_surface("sphere", {"R": R}, chart_center=[0, 0, -R])
    path = circle_path(bowl, R * math.sin(math.pi / 4), -R * math.cos(math.pi / 4))
    found = check_clearance(path, 30, length, resolution=RES)
    assert not found.local.any()
    np.testing.assert_array_equal(found.local, direct_local(path.normals, 30))
    assert found.covered and found.tolerance < 0.5  # the intrusion is deeper
    # the same cones against a dense sampling of the sphere made here
    cloud = sphere_points(R, 0.1)
    picks = np.arange(0, len(path), 12)
    expected = brute_force_inside(path.points[picks], cloud, cone(30, length, 0.05))
    assert np.all(expected == collides)
    assert np.all(found.intruded == collides)
    r = found.as_dict()
    assert r["global"] == (len(path) if collides else 0) and r["local"] == 0
    if collides:
        assert r["ranges"] == [{"start": float(path.parameter[0]),
                                "end": float(path.parameter[-1]), "kind": "global",
                                "samples": len(path)}]


@pytest.mark.parametrize("length, collides", [(5.0, True), (3.0, False)])
def test_a_paraboloid_rim_is_a_global_collision(length, collides):
    # z = r^2 / 4, printed at r = 2.5 (tilt 51.3 degrees): the rim enters a 30-degree cone
    # from 3.34 above the tip
    bowl = make_surface("paraboloid", {"a": 2.0})
    path = circle_path(bowl, 2.5, 2.5**2 / 4)
    found = check_clearance(path, 30, length, resolution=RES)
    assert not found.local.any() and found.covered
    r, ph = np.meshgrid(np.linspace(0, 8, 500), np.linspace(-np.pi, np.pi, 800))
    cloud = np.stack([r * np.cos(ph), r * np.sin(ph), r**2 / 4], axis=-1).reshape(-1, 3)
    picks = np.arange(0, len(path), 20)
    assert np.all(brute_force_inside(path.points[picks], cloud, cone(30, length, 0.05))
                  == collides)
    assert np.all(found.intruded == collides)
    # a wider nozzle (40 degrees): the tilt alone is too much there, local first
    wide = check_clearance(path, 40, length, resolution=RES)
    assert wide.local.all() and not wide.intruded.any()


@pytest.mark.parametrize("kind, params", [("sphere", {"R": 10.0}), ("paraboloid", {"a": 2.0}),
                                          ("torus", {"c": 3.0, "a": 1.0})])
def test_the_mesh_tolerance_bounds_the_distance_to_the_nearest_vertex(kind, params):
    # the guarantee: every surface point is within delta of a vertex (up to the sagitta)
    surface = make_surface(kind, params)
    box = 0.3 * surface.size
    patch = surface_patch(surface, [[-box, -box], [box, box]], margin=0, resolution=RES)
    rng = np.random.default_rng(3)
    surface_points = surface.point(rng.uniform(-box, box, (50000, 2)))
    distance, _ = cKDTree(patch.vertices).query(surface_points)
    delta = mesh_tolerance(patch)
    assert np.max(distance) <= 1.01 * delta
    assert np.max(distance) > 0.6 * delta  # and not a loose bound


def flat_path(surface, uv):
    """A toolpath through flat points, without arc-length sampling (slow on triangles)."""
    from meshmap.distortion import distortion
    from meshmap.toolpath import Toolpath, unit_tangents

    points, normals, jac = surface.evaluate(uv)
    return Toolpath(surface=surface, parameter_name="t", parameter=np.arange(len(uv)) * 1.0,
                    uv=uv, points=points, normals=normals,
                    tangents=unit_tangents(np.gradient(points, axis=0), points),
                    distortion=distortion(jac, points, uv))


def test_a_triangulated_bowl_and_wall():
    from triangulated import (
        TriangulatedSurface,
        grid,
        triangulated_cylinder,
        triangulated_plane,
    )

    # a piecewise-linear paraboloid z = r^2 / 4: the rim enters the cone as on the smooth one
    uv, faces = grid((-6, 6), (-6, 6), 13, 13)
    bowl = TriangulatedSurface(uv, np.column_stack([uv, (uv**2).sum(axis=1) / 4]), faces,
                               "none", "triangulated bowl")
    t = np.linspace(0, 2 * np.pi, 60)
    path = flat_path(bowl, np.column_stack([2.5 * np.cos(t), 2.5 * np.sin(t)]))
    found = check_clearance(path, 30, 6, resolution=24)
    np.testing.assert_array_equal(found.local, direct_local(path.normals, 30))
    assert found.intruded[~found.local].all() and (~found.local).any()
    clear = check_clearance(path, 30, 1.0, resolution=24)
    assert not clear.intruded.any()
    # the tests' triangulated plane is clear, its half cylinder (upright) all local
    ring = np.column_stack([0.8 * np.cos(t), 0.8 * np.sin(t)])
    flat = flat_path(triangulated_plane(), ring)
    assert check_clearance(flat, 30, 1.0, resolution=24).violations == 0
    wall = flat_path(triangulated_cylinder(), 0.5 * ring)
    assert check_clearance(wall, 30, 1.0, resolution=24).local.all()


# --- the report ------------------------------------------------------------------------
def test_ranges_are_runs_of_one_kind_within_one_piece():
    R = 38.1
    sphere = make_surface("sphere", {"R": R})
    path = map_pattern(sphere, make_pattern("spiral", {"alpha": 2.5}), (0, 6 * np.pi),
                       samples=400)
    local = direct_local(path.normals, 30)
    first = int(np.argmax(local))
    cut = first + 2  # a break inside a run splits it
    pieces = dataclasses.replace(path, breaks=(cut,))
    found = check_clearance(pieces, 30, 10, resolution=RES)
    ranges = found.as_dict()["ranges"]
    assert set(ranges[0]) == {"start", "end", "kind", "samples"}
    assert ranges[0]["start"] == path.parameter[first]
    assert ranges[0]["end"] == path.parameter[cut - 1] and ranges[0]["samples"] == 2
    assert ranges[1]["start"] == path.parameter[cut]
    assert sum(r["samples"] for r in ranges) == found.violations == local.sum()
    # each range is a run of samples in collision, bounded by clear samples or breaks
    for r in ranges:
        a = int(np.searchsorted(path.parameter, r["start"]))
        b = int(np.searchsorted(path.parameter, r["end"]))
        assert local[a:b + 1].all() and b - a + 1 == r["samples"]
        assert a == 0 or a == cut or not local[a - 1]
        assert b == len(path) - 1 or b + 1 == cut or not local[b + 1]


def test_the_report_keeps_exactly_its_keys():
    path = map_pattern(make_surface("plane", {}), make_pattern("spiral"), samples=30)
    r = check_clearance(path, 30, 5, resolution=RES).as_dict()
    assert set(r) == {"nozzle_half_angle_deg", "nozzle_length", "violations", "worst_tilt_deg",
                      "ranges", "local", "global"}


@pytest.mark.parametrize("angle, length", [(-1, 5), (0, 5), (90, 5), (120, 5), (math.nan, 5),
                                           (30, 0), (30, -2), (30, math.inf), (30, math.nan)])
def test_bad_nozzles_are_refused(angle, length):
    path = map_pattern(make_surface("plane", {}), make_pattern("spiral"), samples=30)
    with pytest.raises(ParameterError, match="nozzle"):
        check_clearance(path, angle, length)


@pytest.mark.parametrize("resolution", [7, MAX_CLEARANCE_RESOLUTION + 1, 2.5])
def test_the_resolution_has_limits(resolution):
    path = map_pattern(make_surface("plane", {}), make_pattern("spiral"), samples=30)
    with pytest.raises(ParameterError, match="clearance resolution"):
        check_clearance(path, 30, 5, resolution=resolution)


def test_the_command_line_states_the_library_defaults():
    from meshmap.cli import clearance_stage

    assert clearance_stage.DEFAULT_RESOLUTION == DEFAULT_CLEARANCE_RESOLUTION
    assert clearance_stage.MAX_RESOLUTION == MAX_CLEARANCE_RESOLUTION


def test_a_spiral_in_a_bowl_collides_from_where_the_rim_reaches_the_cone():
    # inside a sphere of radius R, the tip phi up from the bottom: the wall enters a cone of
    # half angle 30 from phi2 = 120 - phi up, sqrt(3) R sin(60 - phi) above the tip; with
    # L = R = 10 that is within the nozzle's length from phi = 60 - asin(1 / sqrt 3) up
    R = 10.0
    bowl = make_surface("sphere", {"R": R}, chart_center=[0, 0, -R])
    path = map_pattern(bowl, make_pattern("spiral", {"alpha": 0.5}), (0, 6 * np.pi),
                       samples=400)
    found = check_clearance(path, 30, R, resolution=150)
    phi = np.degrees(np.arccos(np.clip(-path.points[:, 2] / R, -1, 1)))
    onset = 60 - np.degrees(np.arcsin(1 / np.sqrt(3)))  # 24.74 degrees
    assert not found.local.any() and phi.max() > onset + 20
    assert not found.intruded[phi < onset - 0.5].any()
    assert found.intruded[phi > onset + 0.5].all()
    (run,) = found.as_dict()["ranges"]
    assert run["kind"] == "global" and run["end"] == path.parameter[-1]
