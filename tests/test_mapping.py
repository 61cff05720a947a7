"""The mapping pipeline: K, sampling along the surface, corners kept, domain checks."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from meshmap import ParameterError, make_surface
from meshmap.mapping import map_pattern
from meshmap.patterns import make_pattern

DATA = Path(__file__).resolve().parents[1] / "data"


def test_K_places_the_pattern_in_flat_coordinates():
    s = make_surface("sphere", {"R": 38.1})
    K = np.array([[0.5, -0.2, 3.0], [0.1, 0.7, -2.0], [0, 0, 1]])
    path = map_pattern(s, make_pattern("rose", {"alpha": 10}), samples=50, K=K)
    np.testing.assert_allclose(path.uv, path.uv_pattern @ K[:2, :2].T + K[:2, 2], atol=1e-12)
    np.testing.assert_allclose(path.points, s.point(path.uv), atol=1e-12)


def test_samples_are_evenly_spaced_on_the_surface():
    s = make_surface("sphere", {"R": 10.0})
    path = map_pattern(s, make_pattern("spiral"), (0, 4 * math.pi), samples=200)
    # arc length between samples on the surface: dense resampling of each interval
    t = np.linspace(0, 1, 401)[:, None]
    theta = path.theta[:-1] + t * np.diff(path.theta)
    uv = make_pattern("spiral")(theta)
    seg = np.sum(np.linalg.norm(np.diff(s.point(uv), axis=0), axis=-1), axis=0)
    assert np.max(seg) / np.min(seg) - 1 < 1e-5


def test_raster_corners_are_kept():
    s = make_surface("cylinder", {"a": 5.0})
    pattern = make_pattern("raster", {"length": 8, "spacing": 1, "passes": 4})
    path = map_pattern(s, pattern, samples=20)
    corners = pattern(pattern.corners(*pattern.default_theta))
    assert len(corners) == 6
    for c in corners:
        assert np.min(np.linalg.norm(path.uv - c, axis=1)) < 1e-12
    assert len(path.theta) == 20 + 6


def test_user_polyline_from_data():
    s = make_surface("sphere", {"R": 38.1})
    pattern = make_pattern(str(DATA / "patterns" / "star.csv"))
    path = map_pattern(s, pattern, samples=100)
    for vertex in pattern.vertices:
        assert np.min(np.linalg.norm(path.uv - vertex, axis=1)) < 1e-12
    assert np.max(np.abs(np.linalg.norm(path.points, axis=1) - 38.1)) < 1e-12


def test_leaving_the_domain_is_refused():
    s = make_surface("sphere", {"R": 1.0}, map="equal-area")  # the disc |uv| < 2
    with pytest.raises(ParameterError, match="leaves the domain of the equal-area map"):
        map_pattern(s, make_pattern("spiral"), (0, 2 * math.pi))


def test_singular_K_is_refused():
    s = make_surface("plane")
    with pytest.raises(ParameterError, match="singular"):
        map_pattern(s, make_pattern("spiral"), K=np.diag([1.0, 0.0, 1.0]))
