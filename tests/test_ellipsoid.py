"""The ellipsoid (eq. 19): the paper's map (20), the conformal spheroid map, the stretched map.

The generic contract (implicit, Jacobian, inverse, normals, declared kind) runs over every
example in tests/test_surface_contract.py; these tests check what is particular to the
ellipsoid, each against a formula or number computed independently of meshmap's code.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad

from meshmap import ParameterError, make_surface, singular_values
from meshmap.surfaces.ellipsoid import Ellipsoid, conformal_sine, isometric_latitude

OBLATE = {"a": 2.0, "b": 2.0, "c": 1.0}
PROLATE = {"a": 1.0, "b": 1.0, "c": 1.8}
TRIAXIAL = {"a": 3.0, "b": 2.0, "c": 1.0}
SPHERE = {"a": 1.5, "b": 1.5, "c": 1.5}
SPHEROIDS = [pytest.param(OBLATE, id="oblate"), pytest.param(PROLATE, id="prolate"),
             pytest.param(SPHERE, id="sphere")]


def spheroid_point(phi, lam, a, c):
    """Point at geodetic latitude phi (normal's angle with the equator), via the parametric
    latitude beta with tan(beta) = (c/a) tan(phi): (a cos b cos l, a cos b sin l, c sin b)."""
    phi, lam = np.broadcast_arrays(np.asarray(phi, dtype=float), np.asarray(lam, dtype=float))
    beta = np.arctan2(c * np.sin(phi), a * np.cos(phi))
    return np.stack([a * np.cos(beta) * np.cos(lam), a * np.cos(beta) * np.sin(lam),
                     c * np.sin(beta)], axis=-1)


def ratio(surface, uv):
    s1, s2 = singular_values(surface.jacobian(uv))
    return s1 / s2 - 1


# paper eq. (20) ---------------------------------------------------------------------------
@pytest.mark.parametrize("params", [OBLATE, PROLATE, TRIAXIAL, SPHERE])
def test_paper_map_is_eq20_verbatim(params, rng):
    s = make_surface("ellipsoid", params, map="paper")
    uv = np.stack([rng.uniform(-6, 6, 300), rng.uniform(-4, 4, 300)], axis=-1)
    a, b, c = params["a"], params["b"], params["c"]
    u, v = uv[:, 0], uv[:, 1]
    expected = np.stack([a / np.cosh(v) * np.cos(u), b / np.cosh(v) * np.sin(u),
                         c * np.tanh(v)], axis=-1)
    np.testing.assert_allclose(s.point(uv), expected, rtol=0, atol=1e-14 * s.size)
    np.testing.assert_allclose(s.chart_center, [a, 0.0, 0.0], atol=1e-15)


@pytest.mark.parametrize("params", [OBLATE, PROLATE, TRIAXIAL])
def test_paper_map_is_not_conformal_unless_sphere(params, rng):
    """The paper's (20) is conformal only when a = b = c, even for a spheroid."""
    s = make_surface("ellipsoid", params, map="paper")
    assert s.map_kind == "none"
    uv = np.stack([rng.uniform(-3, 3, 500), rng.uniform(-2, 2, 500)], axis=-1)
    assert np.max(ratio(s, uv)) > 0.1


def test_paper_map_is_conformal_for_a_sphere(rng):
    s = make_surface("ellipsoid", SPHERE, map="paper")
    assert s.map_kind == "conformal"
    uv = np.stack([rng.uniform(-3, 3, 500), rng.uniform(-3, 3, 500)], axis=-1)
    assert np.max(ratio(s, uv)) < 1e-12


# the isometric latitude ---------------------------------------------------------------------
@pytest.mark.parametrize("params", [OBLATE, PROLATE], ids=["oblate", "prolate"])
def test_isometric_latitude_is_the_integral_of_the_metric(params):
    """psi(phi) = integral of (meridian arc length) / (parallel radius), by quadrature.

    The meridian is (a cos t, c sin t) in the parametric latitude t, so
    dpsi = sqrt(a^2 sin^2 t + c^2 cos^2 t) / (a cos t) dt up to t = beta(phi).
    """
    a, c = params["a"], params["c"]
    e2 = 1 - (c / a) ** 2
    for phi in [-1.5, -0.9, -0.2, 0.1, 0.5, 1.0, 1.4, 1.55]:
        beta = math.atan2(c * math.sin(phi), a * math.cos(phi))
        numeric, _ = quad(lambda t: math.hypot(a * math.sin(t), c * math.cos(t))
                          / (a * math.cos(t)), 0.0, beta, epsabs=1e-13, epsrel=1e-13)
        assert isometric_latitude(phi, e2) == pytest.approx(numeric, rel=1e-11, abs=1e-12)
        # and the conformal latitude sin(chi) = tanh(psi) that the chart uses
        assert conformal_sine(math.sin(phi), e2) == pytest.approx(math.tanh(numeric), abs=1e-12)


@pytest.mark.parametrize("params", [OBLATE, PROLATE], ids=["oblate", "prolate"])
def test_conformal_chart_uses_the_conformal_latitude(params):
    """Meridians and parallels of the spheroid go to those of the conformal sphere, whose
    stereographic image about the pole is a circle of radius 2 m0 tan((pi/2 - chi) / 2)."""
    s = make_surface("ellipsoid", params, map="conformal")
    a, c = params["a"], params["c"]
    e2 = 1 - (c / a) ** 2
    phi = np.linspace(-1.2, 1.5, 12)
    lam = np.linspace(-3.0, 3.0, 12)
    uv = s.inverse(spheroid_point(phi, lam, a, c))
    chi = np.arcsin(np.tanh(isometric_latitude(phi, e2)))
    radius = np.hypot(uv[:, 0], uv[:, 1])
    k = radius / np.tan((np.pi / 2 - chi) / 2)
    np.testing.assert_allclose(k, k[0], rtol=1e-12)
    # k = 2 m0, m0 = N cos(phi) / cos(chi) at the pole = a exp(-e atanh e) / sqrt(1 - e^2)
    e = math.sqrt(abs(e2))
    e_atanh_e = e * math.atanh(e) if e2 > 0 else -e * math.atan(e)
    assert k[0] == pytest.approx(2 * a * math.exp(-e_atanh_e) / math.sqrt(1 - e2), rel=1e-13)
    np.testing.assert_allclose(np.arctan2(uv[:, 1], uv[:, 0]), lam, atol=1e-12)


# the conformal spheroid map -------------------------------------------------------------------
def _pole_region(surface, params, rng):
    """Flat points at the north pole, 1e-8 rad from it in 16 directions, and random ones."""
    a, c = params["a"], params["c"]
    lam = np.linspace(-np.pi, np.pi, 16, endpoint=False)
    near = spheroid_point(np.pi / 2 - 1e-8, lam, a, c)
    pole = np.array([[0.0, 0.0, c]])
    uv_pole = surface.inverse(np.concatenate([pole, near]))
    (u0, u1), (v0, v1) = surface.chart.sample_box()
    scatter = np.stack([rng.uniform(3 * u0, 3 * u1, 500), rng.uniform(3 * v0, 3 * v1, 500)], -1)
    return np.concatenate([uv_pole, scatter]), uv_pole


@pytest.mark.parametrize("params", SPHEROIDS)
@pytest.mark.parametrize("where", ["top", "equator", "slope"])
def test_conformal_map_is_conformal_everywhere_including_the_pole(params, where, rng):
    a, c = params["a"], params["c"]
    centre = {"top": None, "equator": [a, 0.0, 0.0], "slope": [0.4 * a, -0.5 * a, 0.7 * c]}
    s = make_surface("ellipsoid", params, map="conformal", chart_center=centre[where])
    assert s.map_kind == "conformal"
    uv, uv_pole = _pole_region(s, params, rng)
    assert np.all(np.isfinite(uv_pole))
    np.testing.assert_allclose(s.point(uv_pole[0]), [0.0, 0.0, c], atol=1e-14 * s.size)
    assert np.max(ratio(s, uv)) < 1e-12


@pytest.mark.parametrize("params", SPHEROIDS)
def test_conformal_map_has_scale_one_at_the_chart_centre(params):
    a, c = params["a"], params["c"]
    for centre in [None, [a, 0.0, 0.0], [0.3 * a, 0.6 * a, -0.6 * c], [0.0, 0.0, -c]]:
        s = make_surface("ellipsoid", params, map="conformal", chart_center=centre)
        s1, s2 = singular_values(s.jacobian([0.0, 0.0]))
        assert abs(s1 - 1) < 1e-12 and abs(s2 - 1) < 1e-12
        if centre is not None:
            np.testing.assert_allclose(s.point([0.0, 0.0]), s.project(centre)[0], atol=1e-12)


@pytest.mark.parametrize("params", SPHEROIDS)
@pytest.mark.parametrize("centred_on_pole", [True, False])
def test_conformal_map_is_continuous_across_the_pole(params, centred_on_pole):
    """Along a flat line through the pole's image, points and Jacobians vary smoothly."""
    a, c = params["a"], params["c"]
    s = make_surface("ellipsoid", params, map="conformal",
                     chart_center=None if centred_on_pole else [a, 0.0, 0.0])
    uv_pole = s.inverse([0.0, 0.0, c])
    for direction in [(1.0, 0.0), (0.6, -0.8)]:
        t = np.linspace(-1e-6, 1e-6, 201) * s.size
        uv = uv_pole + t[:, None] * np.array(direction)
        p, _, jac = s.evaluate(uv)
        j0 = jac[100]
        scale = np.linalg.norm(j0[:, 0])
        steps = np.linalg.norm(np.diff(p, axis=0), axis=1)
        assert np.max(steps) <= 1.0001 * scale * (t[1] - t[0])
        assert np.max(np.abs(jac - j0)) <= 1e-5 * scale
        # the analytic Jacobian agrees with central differences right at the pole
        h = 1e-6 * s.size
        fd = np.stack([(s.point(uv_pole + h * e) - s.point(uv_pole - h * e)) / (2 * h)
                       for e in np.eye(2)], axis=-1)
        np.testing.assert_allclose(j0, fd, atol=1e-9 * scale)


@pytest.mark.parametrize("c", [0.05, 20.0], ids=["very-oblate", "very-prolate"])
def test_conformal_map_extreme_spheroids(c, rng):
    """Newton's fixed iteration count, chosen per shape, converges for extreme flattening."""
    params = {"a": 1.0, "b": 1.0, "c": c}
    for centre in [None, [1.0, 0.0, 0.0]]:
        s = make_surface("ellipsoid", params, map="conformal", chart_center=centre)
        uv = np.concatenate([_pole_region(s, params, rng)[0],
                             rng.normal(size=(500, 2)) * 2.0])
        pts = s.point(uv)
        assert np.max(np.abs(s.implicit(pts))) <= 1e-12 * s.size
        assert np.max(ratio(s, uv)) < 1e-10
        np.testing.assert_allclose(s.inverse(pts), uv, atol=1e-9 * max(1.0, np.max(np.abs(uv))))
    assert s.chart.iterations <= 12


def test_newton_iterations_are_few_for_the_examples():
    for params in (OBLATE, PROLATE):
        assert 1 <= Ellipsoid(**params).chart("conformal").iterations <= 6


@pytest.mark.parametrize("params", [SPHERE])
@pytest.mark.parametrize("map_name", ["conformal", "stretched"])
def test_sphere_case_is_the_sphere_stereographic_map(params, map_name, rng):
    """For a = b = c both maps reduce to the sphere module's stereographic map."""
    centre = [0.2, -0.9, 1.1]
    s = make_surface("ellipsoid", params, map=map_name, chart_center=centre)
    ref = make_surface("sphere", {"R": params["a"]}, map="stereographic", chart_center=centre)
    uv = rng.normal(size=(300, 2)) * 2.0
    np.testing.assert_allclose(s.point(uv), ref.point(uv), atol=1e-13 * s.size)
    np.testing.assert_allclose(s.jacobian(uv), ref.jacobian(uv), atol=1e-12)
    assert s.map_kind == "conformal"


# the stretched map and auto ---------------------------------------------------------------------
def test_stretched_triaxial_distorts_with_unit_area_at_the_centre(rng):
    s = make_surface("ellipsoid", TRIAXIAL)
    assert (s.map_name, s.map_kind) == ("stretched", "none")
    (u0, u1), (v0, v1) = s.chart.sample_box()
    uv = np.stack([rng.uniform(u0, u1, 2000), rng.uniform(v0, v1, 2000)], axis=-1)
    worst = float(np.max(ratio(s, uv)))
    print(f"stretched map on a=3, b=2, c=1: max sigma1/sigma2 = {1 + worst:.4f} in its sample box")
    assert worst > 0.05  # it distorts, and says so (kind "none")
    for centre in [None, [3.0, 0.0, 0.0], [1.0, 1.0, 0.5]]:
        t = make_surface("ellipsoid", TRIAXIAL, map="stretched", chart_center=centre)
        s1, s2 = singular_values(t.jacobian([0.0, 0.0]))
        assert abs(s1 * s2 - 1) < 1e-12


@pytest.mark.parametrize("params,expected", [
    (OBLATE, "conformal"), (PROLATE, "conformal"), (SPHERE, "conformal"), (TRIAXIAL, "stretched"),
])
def test_auto_picks_least_distortion(params, expected):
    assert make_surface("ellipsoid", params).map_name == expected


def test_conformal_map_is_unavailable_for_a_triaxial_ellipsoid():
    reason = Ellipsoid(**TRIAXIAL).available_maps()["conformal"]
    assert reason is not None and "no closed-form conformal map" in reason
    with pytest.raises(ParameterError, match="no closed-form conformal map"):
        make_surface("ellipsoid", TRIAXIAL, map="conformal")


def test_evaluate_without_jacobian_gives_the_same_points(rng):
    uv = rng.normal(size=(50, 2))
    for params in (OBLATE, TRIAXIAL):
        for name in ("paper", "stretched", "conformal"):
            if Ellipsoid(**params).available_maps()[name] is not None:
                continue
            chart = Ellipsoid(**params).chart(name)
            p0, jac = chart.evaluate(uv, jacobian=False)
            p1, _ = chart.evaluate(uv, jacobian=True)
            assert jac is None
            np.testing.assert_array_equal(p0, p1)


# parameters ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("params", [
    {"a": 0.0, "b": 1.0, "c": 1.0},
    {"a": 1.0, "b": -2.0, "c": 1.0},
    {"a": 1.0, "b": 1.0, "c": float("nan")},
    {"a": 1.0, "b": 1.0, "c": float("inf")},
    {"a": 1.0, "b": 1.0},
    {"a": 1.0, "b": 1.0, "c": 1.0, "R": 2.0},
    {"a": "wide", "b": 1.0, "c": 1.0},
])
def test_impossible_parameters_raise(params):
    with pytest.raises(ParameterError):
        make_surface("ellipsoid", params)
