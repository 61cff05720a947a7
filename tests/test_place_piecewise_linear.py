"""Placement with bounds on piecewise-linear charts (triangulated surfaces, as a mesh's).

Every extreme the placement reports is checked against an independent brute force: the placed
flat path sampled at 100,000 thetas straight from the pattern and K, mapped by matplotlib's
linear interpolation over the same triangles (not the surface's own code), the best samples
refined by golden-section search (which needs no derivative, so it finds kinks too). The
written path is read back from its CSV, resampled densely first.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from matplotlib.tri import LinearTriInterpolator, Triangulation
from quiet_place import place_quietly
from triangulated import (
    TriangulatedSurface,
    grid_surface,
    triangulated_cylinder,
    triangulated_height_field,
    triangulated_plane,
    triangulated_roof,
    triangulated_sphere_cap,
)

from meshmap import Bound, make_pattern, make_surface
from meshmap.cli.main import main
from meshmap.drawing import Drawing
from meshmap.errors import ParameterError
from meshmap.export import WRITERS, write_toolpath
from meshmap.placement import place
from meshmap.placement.goals import bound_sides
from meshmap.resample import resample

SIX_PI = (0.0, 6 * math.pi)
AXES = "xyz"
#: Goals met, and extremes equal to the brute force, to this fraction of the size.
MET = 1e-9


def spiral():
    return make_pattern("spiral", {"alpha": 0.04})


def world_of(surface: TriangulatedSurface):
    """Flat points -> world points by matplotlib's interpolation over the surface's triangles."""
    tri = Triangulation(surface.uv[:, 0], surface.uv[:, 1], surface.faces)
    fns = [LinearTriInterpolator(tri, surface.xyz[:, k]) for k in range(3)]

    def world(uv: np.ndarray) -> np.ndarray:
        uv = np.atleast_2d(uv)
        return np.column_stack([np.ma.filled(f(uv[:, 0], uv[:, 1]), np.nan) for f in fns])

    return world


def flat_path(pattern, K):
    return lambda theta: pattern(np.atleast_1d(theta)) @ K[:2, :2].T + K[:2, 2]


def golden_max(f, lo: float, hi: float, steps: int = 90) -> tuple[float, float]:
    """Largest f on [lo, hi] (unimodal there) by golden-section search: (theta, f)."""
    r = (math.sqrt(5) - 1) / 2
    a, b = lo, hi
    c, d = b - r * (b - a), a + r * (b - a)
    fc, fd = f(c), f(d)
    for _ in range(steps):
        if fc >= fd:
            b, d, fd = d, c, fc
            c = b - r * (b - a)
            fc = f(c)
        else:
            a, c, fc = c, d, fd
            d = a + r * (b - a)
            fd = f(d)
    candidates = [(a, f(a)), (b, f(b)), (c, fc), (d, fd)]
    return max(candidates, key=lambda tv: tv[1])


def brute_extreme(world, pattern, K, theta_range, axis: int, side: float,
                  n: int = 100_000) -> tuple[float, float]:
    """The path's extreme of ``side * coordinate``: (theta, coordinate), brute force."""
    flat = flat_path(pattern, K)
    theta = np.linspace(*theta_range, n)
    x = side * world(flat(theta))[:, axis]
    assert np.all(np.isfinite(x))
    # the best few local maxima of the samples, each refined in its two intervals
    peaks = np.nonzero(np.r_[True, x[1:] >= x[:-1]] & np.r_[x[:-1] >= x[1:], True])[0]
    peaks = peaks[np.argsort(-x[peaks])][:5]
    best = (float(theta[peaks[0]]), float(x[peaks[0]]))
    for k in peaks:
        lo, hi = theta[max(k - 1, 0)], theta[min(k + 1, n - 1)]
        t, v = golden_max(lambda s: float(side * world(flat(s))[0, axis]), lo, hi)
        if v > best[1]:
            best = (t, v)
    return best[0], side * best[1]


def written_samples(placed, tmp_path) -> np.ndarray:
    """x, y, z of the CSV written from the placed path, resampled to chords of at most 1/2000
    of its length."""
    target = tmp_path / "path.csv"
    dense = resample(placed.toolpath, max_segment=placed.path.length_3d / 2000)
    write_toolpath(dense, [(WRITERS["csv"], target)])
    table = np.genfromtxt(target, delimiter=",", names=True)
    assert len(table) >= 2000
    return np.column_stack([table["x"], table["y"], table["z"]])


def check_bounds(placed, surface, pattern, theta_range, tmp_path) -> list[tuple[float, float]]:
    """Each bound's reported extreme equals the brute force's, and is met on the continuous
    path and on the written samples; returns the brute force's (theta, value) per row."""
    world = world_of(surface)
    tol = MET * surface.size
    xyz = written_samples(placed, tmp_path) if placed.verdict == "feasible" else None
    out = []
    for row in placed.bounds:
        axis, side = AXES.index(row["axis"]), 1.0 if row["side"] == "max" else -1.0
        theta, value = brute_extreme(world, pattern, placed.K, theta_range, axis, side)
        out.append((theta, value))
        assert abs(row["achieved"] - value) <= tol, (row, value)
        if placed.verdict != "feasible":
            continue
        assert side * (value - row["target"]) <= tol
        # the exact mode's extremes equal the bounds, and a written sample sits on each
        written = xyz[:, axis]
        assert np.max(side * (written - row["target"])) <= tol
        if row["mode"] == "exact":
            assert abs(value - row["target"]) <= tol
            assert np.max(side * (written - row["target"])) >= -tol  # a sample is on it
    return out


CASES = {
    "cylinder, z": (triangulated_cylinder, {}, [Bound("z", -0.5, 0.8)]),
    "cylinder, z and y": (triangulated_cylinder, {}, [Bound("z", -1, 1), Bound("y", 0.2, 0.7)]),
    "cylinder, x at its ridge": (triangulated_cylinder, {"n_around": 25},
                                 [Bound("z", -1, 1), Bound("x", None, 1.0)]),
    "roof, z across the ridge": (triangulated_roof, {},
                                 [Bound("z", -1.0, -0.3), Bound("y", -0.6, 0.6)]),
    "height field, z": (triangulated_height_field, {}, [Bound("z", 0.0, 0.4)]),
    "plane, x and y": (triangulated_plane, {}, [Bound("x", -1, 1), Bound("y", -0.5, 1.2)]),
}


@pytest.mark.parametrize("name", list(CASES))
def test_bounds_met_and_extremes_exact(name, tmp_path):
    make, kwargs, bounds = CASES[name]
    surface = make(**kwargs)
    placed = place_quietly(spiral(), surface, bounds=bounds, theta_range=SIX_PI)
    assert placed.verdict == "feasible"
    assert placed.max_error <= MET * surface.size
    check_bounds(placed, surface, spiral(), SIX_PI, tmp_path)


def test_an_extreme_at_an_edge_crossing(tmp_path):
    """On the roof z = 0.3 x - |y| a path crossing the ridge steeply has its highest point
    on the ridge, where z has a kink: found there exactly, not near it."""
    roof = triangulated_roof()
    placed = place_quietly(spiral(), roof, bounds=CASES["roof, z across the ridge"][2],
                           theta_range=SIX_PI)
    brute = check_bounds(placed, roof, spiral(), SIX_PI, tmp_path)
    row = next(r for r in placed.bounds if r["axis"] == "z" and r["side"] == "max")
    flat = flat_path(spiral(), placed.K)
    uv = flat(row["theta"])[0]
    assert abs(uv[1]) <= 1e-12 * roof.size  # on the ridge's edges, y = 0
    # a kink: z rises up to it and falls after it (one-sided slopes of both signs)
    world = world_of(roof)
    h = 1e-6
    z = world(flat(np.array([row["theta"] - h, row["theta"], row["theta"] + h])))[:, 2]
    assert z[1] > z[0] and z[1] > z[2]
    assert (z[1] - z[0]) / h > 0.1 and (z[2] - z[1]) / h < -0.1
    assert row["theta"] == pytest.approx(brute[1][0], abs=1e-9)


def test_a_line_rim_is_reached_on_its_edge():
    """x = 1 on a triangulated cylinder is reached along the edges of the ridge v = 0: a line
    rim, met where the path crosses it (a kink of x)."""
    cyl = triangulated_cylinder(n_around=25)
    side = bound_sides(cyl, [Bound("x", None, 1.0)], "exact")[0]
    assert side.kind == "rim-line"
    assert abs(side.across[0]) <= 1e-12 and abs(abs(side.across[1]) - 1) <= 1e-12
    placed = place_quietly(spiral(), cyl, bounds=[Bound("z", -1, 1), Bound("x", None, 1.0)],
                           theta_range=SIX_PI)
    row = next(r for r in placed.bounds if r["axis"] == "x")
    assert row["kind"] == "rim-line" and row["achieved"] == pytest.approx(1.0, abs=1e-15)
    assert abs(flat_path(spiral(), placed.K)(row["theta"])[0, 1]) <= 1e-12


def test_rims_from_the_vertices_at_the_extreme():
    field = triangulated_height_field()
    top = int(np.argmax(field.xyz[:, 2]))
    side = bound_sides(field, [Bound("z", 0.0, float(field.xyz[top, 2]))], "exact")[1]
    assert side.kind == "rim-point"
    np.testing.assert_allclose(side.ridge_uv, field.uv[top], atol=1e-12)
    assert bound_sides(triangulated_plane(), [Bound("z", None, 0.5)], "exact")[0].kind == "always"
    # a rim point is a point the path must pass through: it does, and the extreme is there
    placed = place_quietly(spiral(), field, bounds=[Bound("z", 0.0, float(field.xyz[top, 2]))],
                           theta_range=SIX_PI)
    assert placed.verdict == "feasible"
    assert placed.bounds[1]["achieved"] == pytest.approx(field.xyz[top, 2], abs=1e-12)


def test_rims_that_are_neither_a_point_nor_a_line_are_refused():
    # an even number of rows round the cylinder: x's maximum is the strip between two rows
    strip = triangulated_cylinder(n_around=24)
    top = strip.coordinate_range(0)[1]
    with pytest.raises(ParameterError, match="level part of the surface") as err:
        place(spiral(), strip, bounds=[Bound("x", 0.2, top)])
    assert "\n" not in str(err.value)

    def two_peaks(uv):
        z = np.exp(-((uv[:, 0] - 1) ** 2 + uv[:, 1] ** 2)) + np.exp(-((uv[:, 0] + 1) ** 2
                                                                      + uv[:, 1] ** 2))
        return np.column_stack([uv, z])

    peaks = grid_surface((-2, 2), (-2, 2), 9, 9, two_peaks, "none", "two peaks")
    with pytest.raises(ParameterError, match="separate places"):
        place(spiral(), peaks, bounds=[Bound("z", 0.2, peaks.coordinate_range(2)[1])])


def test_a_bound_that_cannot_be_met_is_reported_missed(tmp_path):
    """A rigid spiral 1.5 across cannot span z in [-1.5, 0] on the roof: the misses are
    reported, and they are the brute force's."""
    roof = triangulated_roof()
    placed = place_quietly(spiral(), roof, bounds=[Bound("z", -1.5, 0.0)], transform="rigid",
                           theta_range=SIX_PI)
    assert placed.verdict == "infeasible"
    assert placed.max_error > 1e-3
    brute = check_bounds(placed, roof, spiral(), SIX_PI, tmp_path)
    span = brute[1][1] - brute[0][1]
    assert sum(r["error"] for r in placed.bounds) == pytest.approx(1.5 - span, abs=1e-9)


def test_way_points_and_bounds_together(tmp_path):
    field = triangulated_height_field()
    wps = field.point(np.array([[0.3, -0.2], [-0.4, 0.5]]))
    for mode, bounds in (("exact", [Bound("z", None, 0.45)]),
                         ("inside", [Bound("z", -0.2, 0.5), Bound("x", -0.9, 0.8)])):
        placed = place_quietly(spiral(), field, waypoints=wps, bounds=bounds, bounds_mode=mode,
                               theta_range=SIX_PI)
        assert placed.verdict == "feasible", (mode, placed.bounds)
        assert max(w["distance"] for w in placed.waypoints) <= MET * field.size
        check_bounds(placed, field, spiral(), SIX_PI, tmp_path)


def test_a_sphere_cap_mesh_converges_to_the_sphere(tmp_path):
    """The stereographic chart of the 38.1 mm sphere, and the same chart sampled on grids and
    triangulated (chords: the mesh's points lie inside the sphere): the same rigid placement
    through a way point with z >= 34 on each. Its optimum slides along a family of placements
    (the way point's theta is free), so a mesh's chordal error moves it by about a hundred
    times that error; the distance between the paths falls as the chordal error does."""
    sphere = make_surface("sphere", {"R": 38.1})
    pattern = make_pattern("spiral", {"alpha": 1.0})
    kw = {"waypoints": sphere.point(np.array([3.0, 2.0])), "bounds": [Bound("z", 34.0, None)],
          "transform": "rigid", "theta_range": SIX_PI}
    smooth = place_quietly(pattern, sphere, **kw)
    assert smooth.verdict == "feasible"
    theta = np.linspace(*SIX_PI, 20_000)
    on_sphere = sphere.point(flat_path(pattern, smooth.K)(theta))
    rng = np.random.default_rng(0)
    distances, chords = [], []
    for n in (41, 161):
        cap = triangulated_sphere_cap(sphere, 30.0, n)
        chords.append(float(np.max(np.abs(
            np.linalg.norm(cap.point(rng.uniform(-30, 30, (20_000, 2))), axis=1) - 38.1))))
        faceted = place_quietly(pattern, cap, **kw)
        assert faceted.verdict == "feasible"
        check_bounds(faceted, cap, pattern, SIX_PI, tmp_path)
        on_cap = cap.point(flat_path(pattern, faceted.K)(theta))
        distances.append(float(np.max(np.linalg.norm(on_cap - on_sphere, axis=1))))
        assert distances[-1] <= 150 * chords[-1]
    assert chords[1] < chords[0] / 15
    assert distances[1] < distances[0] / 10


def test_a_pattern_in_pieces_with_bounds_is_still_refused():
    cyl = triangulated_cylinder()
    strokes = [np.array([[0.0, 0.0], [0.3, 0.0]]), np.array([[0.0, 0.3], [0.3, 0.3]])]
    with pytest.raises(ParameterError, match="pieces"):
        place(Drawing(strokes), cyl, bounds=[Bound("z", -0.5, 0.5)])


def test_the_command_line_places_with_bounds_on_a_saved_mesh_like_surface(tmp_path, capsys):
    roof = triangulated_roof()
    doc = tmp_path / "roof.json"
    doc.write_text(json.dumps(roof.to_dict()))
    out = tmp_path / "p.csv"
    assert main(["place", "--surface", str(doc), "--pattern", "spiral", "--pattern-param",
                 "alpha=0.04", "--theta", "0:6pi", "--bounds", "z=-1:-0.3", "--bounds",
                 "y=-0.6:0.6", "--max-segment", "0.01", "-o", str(out), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)["placement"]
    assert report["verdict"] == "feasible"
    table = np.genfromtxt(out, delimiter=",", names=True)
    tol = MET * roof.size
    assert np.max(table["z"]) <= -0.3 + tol and np.min(table["z"]) >= -1.0 - tol
    assert np.max(table["z"]) == pytest.approx(-0.3, abs=tol)
