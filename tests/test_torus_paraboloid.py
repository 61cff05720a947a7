"""Torus (eqs. 12-13) and paraboloid (eqs. 14-15): the paper's maps, the conformal maps, limits.

Every expected value is typed here independently of meshmap/surfaces/{torus,paraboloid}.py.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from meshmap import ParameterError, make_surface, singular_values
from meshmap.surfaces.paraboloid import conformal_radius, conformal_radius_inverse
from meshmap.surfaces.torus import Torus


def _gaussian_curvature(point, u, v, h=1e-4):
    """K from a parametrization by central differences (first and second fundamental forms)."""
    def at(du, dv):
        return point(np.stack([u + du, v + dv], -1))

    p0 = at(0, 0)
    ru = (at(h, 0) - at(-h, 0)) / (2 * h)
    rv = (at(0, h) - at(0, -h)) / (2 * h)
    ruu = (at(h, 0) - 2 * p0 + at(-h, 0)) / h**2
    rvv = (at(0, h) - 2 * p0 + at(0, -h)) / h**2
    ruv = (at(h, h) - at(h, -h) - at(-h, h) + at(-h, -h)) / (4 * h**2)
    n = np.cross(ru, rv)
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    E, F, G = (np.sum(x * y, -1) for x, y in [(ru, ru), (ru, rv), (rv, rv)])
    L, M, N = (np.sum(x * n, -1) for x in [ruu, ruv, rvv])
    return (L * N - M**2) / (E * G - F**2)


# --- the paper's formulas, verbatim --------------------------------------------------------
@pytest.mark.parametrize("c,a", [(3.0, 1.0), (2.0, 0.5), (5.0, 4.9)])
def test_torus_paper_map_is_eq13(rng, c, a):
    s = make_surface("torus", {"c": c, "a": a}, map="paper")
    u, v = rng.uniform(-4, 4, 500), rng.uniform(-4, 4, 500)
    expected = np.stack(
        [(c + a * np.cos(v)) * np.cos(u), (c + a * np.cos(v)) * np.sin(u), a * np.sin(v)], -1
    )
    np.testing.assert_allclose(s.point(np.stack([u, v], -1)), expected, rtol=0, atol=1e-14 * c)


@pytest.mark.parametrize("a,b", [(1.0, 1.0), (2.0, 2.0), (1.0, 2.0), (3.0, 0.5)])
def test_paraboloid_paper_map_is_eq15(rng, a, b):
    s = make_surface("paraboloid", {"a": a, "b": b}, map="paper")
    u, v = rng.uniform(0, 9, 500), rng.uniform(-4, 4, 500)
    expected = np.stack([a * np.sqrt(u) * np.cos(v), b * np.sqrt(u) * np.sin(v), u], -1)
    np.testing.assert_allclose(s.point(np.stack([u, v], -1)), expected, rtol=0, atol=1e-14 * 9)
    # eq. (14) holds on it
    p = s.point(np.stack([u, v], -1))
    np.testing.assert_allclose(p[:, 0] ** 2 / a**2 + p[:, 1] ** 2 / b**2, p[:, 2], atol=1e-13)


# --- the torus is not developable -----------------------------------------------------------
@pytest.mark.parametrize("c,a", [(3.0, 1.0), (2.0, 0.5)])
def test_torus_gaussian_curvature_is_not_zero(c, a):
    s = make_surface("torus", {"c": c, "a": a}, map="paper")
    v = np.array([0.0, 0.7, 1.5, 2.5, math.pi])
    u = np.full_like(v, 0.3)
    k = _gaussian_curvature(s.point, u, v)
    expected = np.cos(v) / (a * (c + a * np.cos(v)))
    np.testing.assert_allclose(k, expected, rtol=0, atol=1e-5 / a**2)
    assert k[0] == pytest.approx(1 / (a * (c + a)), rel=1e-6)  # v = 0: outer equator, K > 0
    assert k[-1] == pytest.approx(-1 / (a * (c - a)), rel=1e-6)  # inner equator, K < 0


def test_torus_paper_map_distorts_and_is_not_isometric():
    c, a = 3.0, 1.0
    s = make_surface("torus", {"c": c, "a": a}, map="paper")
    v = np.array([0.0, math.pi / 2, math.pi])
    s1, s2 = singular_values(s.jacobian(np.stack([np.zeros(3), v], -1)))
    np.testing.assert_allclose(s1, [c + a, c, max(c - a, a)], rtol=1e-14)
    np.testing.assert_allclose(s2, [a, a, min(c - a, a)], rtol=1e-14)
    assert np.all(s1 / s2 > 1.5)


# --- the conformal torus ---------------------------------------------------------------------
@pytest.mark.parametrize("c,a", [(3.0, 1.0), (2.0, 0.5), (1.0, 0.99)])
def test_torus_conformal_is_conformal_with_unit_scale_at_centre(rng, c, a):
    for centre in [None, [c - a, 0.0, 0.0], [0.0, -(c + a), 0.0], [-c, 0.2, -a]]:
        s = make_surface("torus", {"c": c, "a": a}, map="conformal", chart_center=centre,
                         rotation=np.eye(3), center=[1.0, 2.0, 3.0])
        assert s.map_kind == "conformal"
        (u0, u1), (v0, v1) = s.domain().u, s.domain().v
        uv = np.stack([rng.uniform(u0, u1, 2000), rng.uniform(v0, v1, 2000)], -1)
        s1, s2 = singular_values(s.jacobian(uv))
        assert np.max(s1 / s2 - 1) < 1e-12
        j0 = s.jacobian([0.0, 0.0])
        np.testing.assert_allclose(j0.T @ j0, np.eye(2), rtol=0, atol=1e-14)
        # the scale elsewhere is (c + a cos v) / (c + a cos v0): distance from the axis ratio
        local = s.point(uv) - [1.0, 2.0, 3.0]
        rho0 = np.hypot(*(s.chart_center - [1.0, 2.0, 3.0])[:2])
        np.testing.assert_allclose(s1, np.hypot(local[:, 0], local[:, 1]) / rho0, rtol=1e-13)


def test_torus_default_centre_is_top_of_tube_with_scale_c():
    c, a = 3.0, 1.0
    s = make_surface("torus", {"c": c, "a": a})
    assert s.map_name == "conformal"
    np.testing.assert_allclose(s.point([0.0, 0.0]), [c, 0.0, a], atol=1e-15)
    # flat u = c * longitude at the top of the tube
    np.testing.assert_allclose(s.inverse([c * math.cos(0.2), c * math.sin(0.2), a]),
                               [c * 0.2, 0.0], atol=1e-14)


@pytest.mark.parametrize("c,a", [(3.0, 1.0), (2.0, 0.5)])
def test_torus_conformal_tube_coordinate_and_periods(c, a):
    """Flat v is s0 (w(v) - w(v0)) with the half-angle closed form of the spec."""
    s = make_surface("torus", {"c": c, "a": a}, map="conformal")
    s0, v0 = c, math.pi / 2  # default centre: the top of the tube

    def w(t):
        return 2 * a / math.sqrt(c * c - a * a) * np.arctan(
            math.sqrt((c - a) / (c + a)) * np.tan(t / 2))

    t = np.linspace(-3.1, 3.1, 301)
    rho = c + a * np.cos(t)
    pts = np.stack([rho * math.cos(0.4), rho * math.sin(0.4), a * np.sin(t)], -1)
    flat = s.inverse(pts)
    period_v = s.domain().periods[1]
    dv = flat[:, 1] - s0 * (w(t) - w(v0))
    dv -= period_v * np.round(dv / period_v)
    assert np.max(np.abs(dv)) < 1e-12
    np.testing.assert_allclose(flat[:, 0], s0 * 0.4, atol=1e-13)
    # the periods: one turn round the axis and one round the tube (periodic trapezoid rule)
    tt = np.linspace(0, 2 * math.pi, 4001)[:-1]
    turn = np.mean(a / (c + a * np.cos(tt))) * 2 * math.pi
    assert s.domain().periods[0] == pytest.approx(2 * math.pi * s0, rel=1e-15)
    assert period_v == pytest.approx(s0 * turn, rel=1e-13)


@pytest.mark.parametrize("c,a", [(3.0, 1.0), (2.0, 0.5)])
def test_torus_loop_round_the_tube_round_trips_continuously(c, a):
    s = make_surface("torus", {"c": c, "a": a}, map="conformal",
                     rotation=[[0, -1, 0], [1, 0, 0], [0, 0, 1]], center=[0.5, 0.0, -1.0])
    t = np.linspace(0.0, 2 * math.pi, 2001)
    local = np.stack([(c + a * np.cos(t)) * math.cos(1.1), (c + a * np.cos(t)) * math.sin(1.1),
                      a * np.sin(t)], -1)
    world = local @ s.rotation.T + s.center
    flat = s.inverse(world)
    pu, pv = s.domain().periods
    # inside the domain, and back onto the same points
    assert np.all(np.abs(flat[:, 1]) <= pv / 2) and np.all(np.abs(flat[:, 0]) <= pu / 2)
    np.testing.assert_allclose(s.point(flat), world, rtol=0, atol=1e-12 * s.size)
    # continuous modulo the period, monotone, exactly one period in total
    steps = np.diff(flat[:, 1])
    steps -= pv * np.round(steps / pv)
    assert np.all(steps > 0) and np.max(steps) < 1e-2 * pv
    assert np.sum(steps) == pytest.approx(pv, rel=1e-12)
    assert np.max(np.abs(np.diff(flat[:, 0]))) < 1e-12


def test_torus_nearest_is_closed_form_distance(rng):
    shape = Torus(c=3.0, a=1.0)
    p = rng.normal(scale=3.0, size=(1000, 3))
    near = shape.nearest(p)
    assert np.max(np.abs(shape.implicit(near))) < 1e-14
    # distance to the nearest point is the implicit value, and p - near is normal there
    np.testing.assert_allclose(np.linalg.norm(p - near, axis=-1), np.abs(shape.implicit(p)),
                               atol=1e-13)
    tangent_err = np.cross(p - near, shape.gradient(near))
    assert np.max(np.abs(tangent_err)) < 1e-12
    # brute force over a dense grid of the torus is never nearer
    uu, vv = np.meshgrid(np.linspace(0, 2 * math.pi, 400), np.linspace(0, 2 * math.pi, 200))
    grid = np.stack([(3 + np.cos(vv)) * np.cos(uu), (3 + np.cos(vv)) * np.sin(uu),
                     np.sin(vv)], -1).reshape(-1, 3)
    best = np.min(np.linalg.norm(p[:50, None] - grid[None], axis=-1), axis=1)
    assert np.all(np.linalg.norm(p[:50] - near[:50], axis=-1) <= best + 1e-12)
    # the degenerate points still get a point of the torus
    special = shape.nearest(np.array([[0.0, 0.0, 0.5], [3.0, 0.0, 0.0], [0.0, 0.0, 0.0]]))
    assert np.all(np.abs(shape.implicit(special)) < 1e-15)


# --- the paraboloid's conformal radius ------------------------------------------------------
@pytest.mark.parametrize("a", [0.3, 1.0, 2.0, 7.0])
def test_conformal_radius_closed_form_and_inverse(a):
    r = np.concatenate([[0.0], np.geomspace(1e-9, 10.0, 4000) * a])
    if a < 1:
        r = r[r <= 3.0]  # R(r) grows like exp(2 r / a^2): keep it finite
    q = np.sqrt(1 + 4 * r**2 / a**4)
    big = r > 1e-3 * a
    R = conformal_radius(r, a)
    np.testing.assert_allclose(R[big], (2 * r * np.exp(q - 1) / (1 + q))[big], rtol=1e-13)
    # unit scale at the vertex, d ln R / d ln r = q (conformality), R >= r
    np.testing.assert_allclose(R[1:4] / r[1:4], 1.0, rtol=1e-15)
    lnr = np.log(r[1:])
    slope = np.gradient(np.log(R[1:]), lnr)
    np.testing.assert_allclose(slope[1:-1], q[2:-1], rtol=1e-4)
    assert np.all(R >= r)
    back = conformal_radius_inverse(R, a)
    assert back[0] == 0.0
    assert np.max(np.abs(back[1:] / r[1:] - 1)) < 1e-13


def test_conformal_radius_inverse_far_out():
    """Large conformal radii (steep sides far from the vertex) still invert to 1e-13."""
    R = np.geomspace(1e-12, 1e200, 3000)
    r = conformal_radius_inverse(R, 1.0)
    err = np.abs(conformal_radius(r, 1.0) / R - 1)
    assert np.all(err < 1e-15 * np.maximum(10, np.abs(np.log(R))))  # ln R carries the error
    assert np.all(np.diff(r) > 0)


# --- the conformal paraboloid ---------------------------------------------------------------
@pytest.mark.parametrize("a", [0.7, 1.0, 2.0])
def test_paraboloid_conformal_unit_scale_at_vertex_and_conformal_far_out(rng, a):
    s = make_surface("paraboloid", {"a": a})
    assert s.map_name == "conformal" and s.map_kind == "conformal"
    np.testing.assert_allclose(s.point([0.0, 0.0]), 0.0, atol=1e-300)
    np.testing.assert_allclose(s.jacobian([0.0, 0.0]), np.eye(3, 2), rtol=0, atol=1e-15)
    # random surface points out to r = 10 a
    r = a * np.concatenate([rng.uniform(0, 10, 3000), [10.0, 1e-8, 0.0]])
    phi = rng.uniform(-math.pi, math.pi, r.size)
    pts = np.stack([r * np.cos(phi), r * np.sin(phi), r**2 / a**2], -1)
    flat = s.inverse(pts)
    np.testing.assert_allclose(s.point(flat), pts, rtol=1e-13, atol=1e-15 * a)
    s1, s2 = singular_values(s.jacobian(flat))
    assert np.max(s1 / s2 - 1) < 1e-12
    # the scale is r / R(r): the metric of the isothermal coordinates
    R = np.hypot(flat[:, 0], flat[:, 1])
    q = np.sqrt(1 + 4 * r**2 / a**4)
    expected = np.where(r > 0, (1 + q) * np.exp(1 - q) / 2, 1.0)
    np.testing.assert_allclose(s1, expected, rtol=1e-12)
    np.testing.assert_allclose(R[r > 1e-3], (2 * r * np.exp(q - 1) / (1 + q))[r > 1e-3],
                               rtol=1e-13)


def test_paraboloid_conformal_moved_centre(rng):
    a = 1.0
    target = np.array([1.2, -0.5, 1.69])
    s = make_surface("paraboloid", {"a": a}, map="conformal", chart_center=target)
    near = s.point([0.0, 0.0])
    assert abs(near[0] ** 2 + near[1] ** 2 - near[2]) < 1e-13
    np.testing.assert_allclose(s.jacobian([0.0, 0.0]).T @ s.jacobian([0.0, 0.0]), np.eye(2),
                               atol=1e-14)
    uv = rng.uniform(-3, 3, size=(2000, 2))
    s1, s2 = singular_values(s.jacobian(uv))
    assert np.max(s1 / s2 - 1) < 1e-12
    # global orientation kept: flat u is the direction of +x seen from above (z of du x dv > 0
    # on the inside), same as the vertex chart
    j = s.jacobian([0.0, 0.0])
    vertex = make_surface("paraboloid", {"a": a}, map="conformal")
    jv = vertex.jacobian(vertex.inverse(near))
    cos_angle = np.sum(j[:, 0] * jv[:, 0]) / np.linalg.norm(j[:, 0]) / np.linalg.norm(jv[:, 0])
    assert cos_angle == pytest.approx(1.0, abs=1e-12)


# --- elliptic paraboloids ---------------------------------------------------------------
def test_elliptic_paraboloid_has_no_conformal_map_and_auto_takes_stretched():
    s = make_surface("paraboloid", {"a": 1.0, "b": 2.0})
    assert s.map_name == "stretched" and s.map_kind == "none"
    reason = s.shape.available_maps()["conformal"]
    assert reason is not None and "elliptic" in reason and "conformal" in reason
    with pytest.raises(ParameterError, match="elliptic"):
        make_surface("paraboloid", {"a": 1.0, "b": 2.0}, map="conformal")
    # the distortion is there and reported: at the vertex sigma1/sigma2 = b/a, areas kept
    s1, s2 = singular_values(s.jacobian([0.0, 0.0]))
    assert s1 / s2 == pytest.approx(2.0, rel=1e-14) and s1 * s2 == pytest.approx(1.0, rel=1e-14)
    # and it maps onto eq. (14)
    p = s.point(np.random.default_rng(0).uniform(-2, 2, (100, 2)))
    np.testing.assert_allclose(p[:, 0] ** 2 + p[:, 1] ** 2 / 4, p[:, 2], rtol=1e-13, atol=1e-15)


def test_circular_paraboloid_prefers_conformal_and_stretched_equals_it(rng):
    s = make_surface("paraboloid", {"a": 1.5, "b": 1.5})
    assert s.map_name == "conformal"
    st = make_surface("paraboloid", {"a": 1.5, "b": 1.5}, map="stretched")
    assert st.map_kind == "conformal"
    uv = rng.uniform(-2, 2, (50, 2))
    np.testing.assert_allclose(st.point(uv), s.point(uv), rtol=0, atol=1e-15)


def test_paraboloid_nearest(rng):
    s = make_surface("paraboloid", {"a": 1.0, "b": 2.0})
    p = rng.uniform(-2, 2, (60, 3)) + [0, 0, 1.5]
    near, dist = s.project(p)
    assert np.max(np.abs(near[:, 0] ** 2 + near[:, 1] ** 2 / 4 - near[:, 2])) < 1e-12
    xx, yy = np.meshgrid(np.linspace(-4, 4, 801), np.linspace(-6, 6, 1201))
    grid = np.stack([xx, yy, xx**2 + yy**2 / 4], -1).reshape(-1, 3)
    for k in range(0, 60, 6):
        best = np.min(np.linalg.norm(grid - p[k], axis=-1))
        assert dist[k] <= best + 1e-12


# --- impossible parameters ---------------------------------------------------------------
@pytest.mark.parametrize(
    "params,match",
    [({"c": 1.0, "a": 2.0}, "smaller"), ({"c": 1.0, "a": 1.0}, "smaller"),
     ({"c": 3.0, "a": 0.0}, "a must be > 0"), ({"c": 3.0, "a": -1.0}, "a must be > 0"),
     ({"c": -3.0, "a": 1.0}, "c must be > 0"), ({"c": 3.0}, "missing parameter a")],
)
def test_impossible_torus_is_refused(params, match):
    with pytest.raises(ParameterError, match=match) as err:
        make_surface("torus", params)
    assert "torus" in str(err.value)


@pytest.mark.parametrize(
    "params,match",
    [({"a": 0.0}, "a must be > 0"), ({"a": -1.0}, "a must be > 0"),
     ({"a": 1.0, "b": -2.0}, "b must be > 0"), ({"a": 1.0, "b": 0.0}, "b must be > 0")],
)
def test_impossible_paraboloid_is_refused(params, match):
    with pytest.raises(ParameterError, match=match):
        make_surface("paraboloid", params)
