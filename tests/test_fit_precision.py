"""``meshmap.fitting.fit`` on noise-free CAD vertices stored as float32.

The only "noise" of such points is the rounding of their coordinates (half a unit in the last
place of float32, about 6e-8 of the largest coordinate), so a robust inlier threshold of three
standard deviations of the residuals would trim the points whose coordinates happen to be
rounded most. The threshold's floor, a few units in the last place of the largest coordinate
in the precision the points carry, keeps every exact point, and residuals below the rounding
do not make an elliptic cylinder beat a circular one.
"""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from meshmap.fitting import fit
from meshmap.fitting.pipeline import PRECISION_ULPS, carried_epsilon, coordinate_precision
from meshmap.fitting.synthetic import random_rotation

EPS32 = float(np.finfo(np.float32).eps)
EPS64 = float(np.finfo(np.float64).eps)


def _bore(seed: int, offset: float, radius: float = 0.098, per_ring: int = 64,
          heights: tuple[float, ...] = (0.0, 0.1, 0.25),
          dtype: type = np.float32) -> tuple[np.ndarray, np.ndarray]:
    """The vertices of a drilled hole: three exact rings on a cylinder, in a random pose,
    stored as ``dtype`` (float32, as in an STL); also the axis."""
    rng = np.random.default_rng(seed)
    t = 2 * np.pi * np.arange(per_ring) / per_ring
    ring = np.column_stack([radius * np.cos(t), radius * np.sin(t)])
    local = np.vstack([np.column_stack([ring, np.full(per_ring, h)]) for h in heights])
    rotation = random_rotation(rng)
    points = local @ rotation.T + rng.uniform(-offset, offset, 3)
    return points.astype(dtype), rotation[:, 2]


@pytest.mark.parametrize("offset", [0.0, 1.0, 5.0])
@pytest.mark.parametrize("seed", range(8))
def test_bore_of_exact_rings_is_a_cylinder_keeping_every_point(seed, offset):
    points, axis = _bore(seed, offset)
    f = fit(points.astype(np.float64))  # float64 holding float32 values, as a reader gives
    assert f.family == "circular cylinder"
    assert f.params["a"] == pytest.approx(0.098, rel=1e-6)
    assert abs(f.surface.rotation[:, 2] @ axis) == pytest.approx(1.0, abs=1e-10)
    assert f.inlier_count == len(points)
    largest = float(np.max(np.abs(points)))
    assert f.threshold <= 2 * PRECISION_ULPS * EPS32 * largest


def test_float32_array_is_taken_at_its_precision():
    points, _ = _bore(3, 5.0)
    f = fit(points)
    assert f.family == "circular cylinder" and f.inlier_count == len(points)


@pytest.mark.parametrize("pose", [False, True])
def test_torus_mesh_keeps_every_vertex(pose):
    mesh = trimesh.creation.torus(major_radius=1.0, minor_radius=0.4, major_sections=58,
                                  minor_sections=75)
    points = np.asarray(mesh.vertices, dtype=np.float64)
    if pose:
        rng = np.random.default_rng(5)
        points = points @ random_rotation(rng).T + rng.uniform(-3, 3, 3)
    points = points.astype(np.float32).astype(np.float64)
    f = fit(points)
    assert f.family == "torus"
    assert f.params["c"] == pytest.approx(1.0, rel=1e-6)
    assert f.params["a"] == pytest.approx(0.4, rel=1e-6)
    assert f.inlier_count == len(points) == 4350


def test_points_just_off_the_bore_are_still_outliers():
    """The floor is the precision of the coordinates, no more: points 1e-5 off the surface
    (some twenty times the float32 rounding here) are outliers, and a point far away does not
    raise the floor (it is set by the points near the surface: a floor from the point at 1000
    would be 5e-4 and keep the points 1e-5 off)."""
    points, axis = _bore(1, 1.0)
    p = points.astype(np.float64)
    rng = np.random.default_rng(0)
    off = rng.choice(len(p), 12, replace=False)
    centre = p.mean(axis=0)
    radial = p[off] - centre
    radial -= np.outer(radial @ axis, axis)
    radial /= np.linalg.norm(radial, axis=1)[:, None]
    shifted = (p[off] + 1e-5 * radial).astype(np.float32).astype(np.float64)
    cloud = np.vstack([p, shifted, [[1000.0, -500.0, 250.0]]])
    f = fit(cloud)
    assert f.family == "circular cylinder"
    assert f.inliers[:len(p)].all()
    assert not f.inliers[len(p):].any()


def test_carried_epsilon_and_coordinate_precision():
    single = np.array([[0.1, -2.0, 0.3], [1.5, 0.25, -0.75]], dtype=np.float32)
    double = single.astype(np.float64)
    assert carried_epsilon(double) == EPS32
    assert carried_epsilon(double + 1e-12) == EPS64
    assert carried_epsilon(np.array([[1e39, 0.0, 0.0]])) == EPS64  # beyond float32's range
    assert coordinate_precision(double) == 2.0 * EPS32
    assert coordinate_precision(double, EPS64) == 2.0 * EPS64
    assert coordinate_precision(np.empty((0, 3))) == 0.0


def test_float64_noise_free_data_keep_their_tight_threshold():
    """Coordinates that are not all float32 values are taken at float64's precision: the
    floor is then the fixed 1e-9 of the data's size (its RMS radius, about 0.14 here)."""
    points, _ = _bore(2, 1.0, dtype=np.float64)
    assert carried_epsilon(points) == EPS64
    f = fit(points)
    assert f.family == "circular cylinder" and f.inlier_count == len(points)
    assert f.threshold < 1e-9
