"""The fast exact distances of the fit (meshmap.fitting.distances) against the shapes' own
solvers, and the fit's final pass against an all-exact one.

Independent reference: each shape's :meth:`signed_distance` (the bracketed Lagrange root of
meshmap.numerics.quadric_nearest, polished where nearest points tie, or the closed forms),
which the fast paths must reproduce. Tolerances: distances to 1e-12 of the shape's size,
nearest points and normals to 1e-9 (measured: about 1e-15 for both).
"""

from __future__ import annotations

import numpy as np
import pytest

from meshmap.fitting import distances as fd
from meshmap.fitting import fit, sample_cloud
from meshmap.fitting.pipeline import surface_distances
from meshmap.surfaces import SURFACES

SHAPES = [(name, params) for name, cls in SURFACES.items() for params in cls.EXAMPLES]


def _hard_points(shape, rng: np.random.Generator, n: int = 4000) -> np.ndarray:
    """Near the surface (noise of 1% of the size), far from it, on the axis and the
    coordinate planes (ridges, focal curves, ties), near the origin, and within 1e-9 of the
    planes (roots next to a pole)."""
    s = shape.size
    far = rng.uniform(-3 * s, 3 * s, size=(n, 3))
    near = shape.nearest(rng.uniform(-2 * s, 2 * s, size=(n, 3)))
    near += rng.normal(0.0, 0.01 * s, size=near.shape)
    special = rng.uniform(-2 * s, 2 * s, size=(8 * 200, 3))
    special[:200, :2] = 0.0  # on the axis
    special[200:400, 0] = 0.0
    special[400:600, 1] = 0.0
    special[600:800, 2] = 0.0
    special[800:1000, 1] = rng.normal(0.0, 1e-9 * s, 200)
    special[1000:1200, 0] = rng.normal(0.0, 1e-9 * s, 200)
    special[1200:1400] *= 1e-3  # about the centre (of an ellipsoid: the poles of mu)
    special[1400:1600, :2] = rng.normal(0.0, 1e-9 * s, (200, 2))  # near the axis
    return np.concatenate([near, far, special])


@pytest.mark.parametrize("name, params", SHAPES, ids=[f"{n}-{i}" for i, (n, _) in enumerate(SHAPES)])
def test_fast_distances_match_the_shapes_solver(name, params):
    shape = SURFACES[name](**params)
    rng = np.random.default_rng(hash(name) % 2**32)
    pts = _hard_points(shape, rng)
    r0, foot0, n0 = shape.signed_distance(pts)
    r1, foot1, n1 = fd.shape_distance(shape, pts)
    r2 = fd.column_distances(shape, tuple(np.ascontiguousarray(pts.T)))
    s = shape.size
    assert np.all(np.isfinite(r1)) and np.all(np.isfinite(r2))
    assert np.max(np.abs(r1 - r0)) <= 1e-12 * s
    assert np.max(np.abs(r2 - r0)) <= 1e-12 * s
    assert np.max(np.abs(foot1 - foot0)) <= 1e-9 * s
    assert np.max(np.abs(n1 - n0)) <= 1e-9


@pytest.mark.parametrize("name, params", [sp for sp in SHAPES
                                          if fd.iterative(SURFACES[sp[0]](**sp[1]))])
def test_fast_roots_take_the_points_near_the_surface(name, params):
    """Points within a few per cent of the size are the fast path's (the shape's own solver
    is for the few others): at most 1% of them go to it."""
    shape = SURFACES[name](**params)
    rng = np.random.default_rng(7)
    s = shape.size
    near = shape.nearest(rng.uniform(-2 * s, 2 * s, size=(5000, 3)))
    near += rng.normal(0.0, 0.01 * s, size=near.shape)
    d, b, c = shape.coefficients_local()
    _, _, ok = fd._solve(tuple(np.ascontiguousarray(near.T)), d, b, c, s)
    assert np.count_nonzero(~ok) <= 0.01 * len(near)


def test_iterative_is_the_quadrics_without_closed_forms():
    kinds = {name: fd.iterative(SURFACES[name](**params)) for name, params in SHAPES}
    assert not kinds["plane"] and not kinds["sphere"] and not kinds["torus"]
    assert fd.iterative(SURFACES["cylinder"](a=2.0, b=1.0))
    assert not fd.iterative(SURFACES["cylinder"](a=1.0))
    assert fd.iterative(SURFACES["cone"](a=1.0, b=0.6))
    assert not fd.iterative(SURFACES["cone"](a=1.0))
    for name in ("ellipsoid", "paraboloid", "hyperbolic-paraboloid", "hyperboloid-one-sheet",
                 "hyperboloid-two-sheets"):
        assert kinds[name]


#: One partial scan of every family (as benchmarks/bench_fit.py times them), and hard ones:
#: outliers far off, a thin ellipsoid (high curvature at its rim), a cap seen from its axis.
CASES = {
    "sphere-cap": ("sphere", {"R": 1.5}, {"coverage": 60}),
    "cylinder": ("cylinder", {"a": 0.4}, {"coverage": 180, "length": 0.8}),
    "elliptic-cyl": ("cylinder", {"a": 0.5, "b": 0.3}, {"coverage": 240, "length": 1.0}),
    "ellipsoid": ("ellipsoid", {"a": 1.0, "b": 0.7, "c": 0.5}, {}),
    "ellipsoid-cap": ("ellipsoid", {"a": 1.0, "b": 0.8, "c": 0.6}, {"coverage": 90}),
    "paraboloid": ("paraboloid", {"a": 0.8}, {"coverage": 360}),
    "ell-paraboloid": ("paraboloid", {"a": 1.0, "b": 0.6}, {"coverage": 270}),
    "saddle": ("hyperbolic-paraboloid", {"a": 1.2, "b": 0.8}, {}),
    "cone": ("cone", {"a": 0.5}, {"coverage": 240}),
    "hyperboloid-1": ("hyperboloid-one-sheet", {"a": 0.5, "c": 0.8}, {"coverage": 270}),
    "hyperboloid-2": ("hyperboloid-two-sheets", {"a": 0.6, "c": 0.5}, {}),
    "torus": ("torus", {"c": 1.0, "a": 0.3}, {"coverage": 180}),
    "plane": ("plane", {}, {"coverage": 300}),
    "thin-ellipsoid": ("ellipsoid", {"a": 1.0, "b": 0.6, "c": 0.12}, {}),
}


def _exact_final_pass(surface, points, threshold):
    """Inliers and RMS from the shape's own solver on every point (no fast path)."""
    local = (points - surface.center) @ surface.rotation
    r = surface.shape.signed_distance(local)[0]
    inliers = np.abs(r) <= threshold
    return r, inliers, float(np.sqrt(np.mean(r[inliers] ** 2)))


@pytest.mark.parametrize("case", CASES)
def test_final_pass_matches_the_all_exact_one(case):
    kind, params, region = CASES[case]
    cloud = sample_cloud(kind, params, 3000, noise=0.005, outliers=0.05, rotation="random",
                         center=(0.3, -0.2, 1.1), seed=5, **region)
    result = fit(cloud.points)
    assert result.type == kind
    r, inliers, rms = _exact_final_pass(result.surface, cloud.points, result.threshold)
    assert np.array_equal(result.inliers, inliers)
    assert result.rms == pytest.approx(rms, rel=1e-12)
    assert np.max(np.abs(result.residuals(cloud.points) - r)) <= 1e-12 * result.surface.size


def test_final_pass_on_hard_points_matches_the_exact_one():
    """The fitted surface's distances of points far off, on its axis, at its centre and on
    its symmetry planes (where the fast roots hand over to the shape's solver)."""
    cloud = sample_cloud("ellipsoid", {"a": 1.0, "b": 0.7, "c": 0.5}, 3000, noise=0.005,
                         rotation="random", center=(0.3, -0.2, 1.1), seed=2)
    result = fit(cloud.points)
    surface = result.surface
    rng = np.random.default_rng(3)
    local = _hard_points(surface.shape, rng, 2000)
    world = local @ surface.rotation.T + surface.center
    r0, inliers, rms = _exact_final_pass(surface, world, 0.1)
    r = surface_distances(surface, world)
    assert np.max(np.abs(r - r0)) <= 1e-12 * surface.shape.size
    assert np.array_equal(np.abs(r) <= 0.1, inliers)
    assert float(np.sqrt(np.mean(r[inliers] ** 2))) == pytest.approx(rms, rel=1e-12)


def test_fit_stays_deterministic():
    cloud = sample_cloud("paraboloid", {"a": 1.0, "b": 0.6}, 150_000, coverage=270,
                         noise=0.005, outliers=0.02, rotation="random", seed=4)
    one, two = fit(cloud.points), fit(cloud.points)
    assert one.params == two.params and one.rms == two.rms
    assert np.array_equal(one.inliers, two.inliers)
