"""Sphere maps: the paper's eqs. (17) and (18) verbatim, and what each azimuthal map keeps."""

from __future__ import annotations

import numpy as np
import pytest

from meshmap import make_surface, singular_values

R = 38.1


def eq17(u, v):
    d = R**2 + u**2 + v**2
    return np.stack([2 * u * R**2 / d, 2 * v * R**2 / d, (u**2 + v**2 - R**2) / d * R], -1)


def eq18(u, v):
    return np.stack([R * np.sin(u) * np.sin(v), R * np.cos(u) * np.sin(v), R * np.cos(v)], -1)


@pytest.fixture
def uv():
    return np.random.default_rng(5).uniform(-30, 30, (500, 2))


def test_paper_eq17_verbatim(uv):
    s = make_surface("sphere", {"R": R}, map="paper")
    np.testing.assert_allclose(s.point(uv), eq17(uv[:, 0], uv[:, 1]), atol=1e-12 * R)
    # scale 2 at its centre, the south pole; the north pole (the experiment's way point
    # (0, 0, 38.1)) is at infinity
    s1, s2 = singular_values(s.jacobian(np.zeros(2)))
    assert abs(s1 - 2) < 1e-14 and abs(s2 - 2) < 1e-14
    far = s.point(np.array([1e12, 0.0]))  # x = 2 R^2 / u -> 0
    assert np.linalg.norm(far - [0, 0, R]) < 1e-6


def test_paper_eq18_verbatim_and_not_conformal():
    s = make_surface("sphere", {"R": R}, map="paper-spherical")
    uv = np.random.default_rng(6).uniform([-3, 0.2], [3, 2.9], (500, 2))
    np.testing.assert_allclose(s.point(uv), eq18(uv[:, 0], uv[:, 1]), atol=1e-12 * R)
    s1, s2 = singular_values(s.jacobian(uv))
    assert np.max(s1 / s2) > 2  # neither conformal (the paper says so) ...
    assert np.max(s1) > 10  # ... nor isometric: lengths scaled by R in v


@pytest.mark.parametrize("name", ["stereographic", "equidistant", "equal-area"])
def test_unit_scale_at_the_chart_centre(name):
    for centre in ([0, 0, R], [R, 0, 0], [10.0, -20.0, -25.0]):
        s = make_surface("sphere", {"R": R}, map=name, chart_center=centre)
        s1, s2 = singular_values(s.jacobian(np.zeros(2)))
        assert abs(s1 - 1) < 1e-14 and abs(s2 - 1) < 1e-14


def test_equidistant_keeps_geodesic_distance_from_the_centre(uv):
    s = make_surface("sphere", {"R": R}, map="equidistant")
    p = s.point(uv)
    geodesic = R * np.arccos(np.clip(p[:, 2] / R, -1, 1))
    np.testing.assert_allclose(geodesic, np.linalg.norm(uv, axis=1), rtol=1e-12)


def test_stereographic_scale_law(uv):
    s = make_surface("sphere", {"R": R})
    s1, s2 = singular_values(s.jacobian(uv))
    expected = 1 / (1 + np.sum(uv**2, axis=1) / (4 * R**2))
    np.testing.assert_allclose(s1, expected, rtol=1e-12)
    np.testing.assert_allclose(s2, expected, rtol=1e-12)


def test_centre_of_sphere_projects_to_the_top():
    s = make_surface("sphere", {"R": R})
    near, dist = s.project(np.zeros(3))
    np.testing.assert_allclose(near, [0, 0, R])
    assert dist == pytest.approx(R)
