"""Cylinder and cone: the paper's maps (11), (22) as printed, and the isometric developments.

The expected values here are typed independently of the library: the paper's formulas, the
elliptic integrals of scipy for the ellipse's arc length, and scipy's quadrature for the cone's
development angle.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.special import ellipe, ellipeinc

from meshmap import ParameterError, make_surface, singular_values
from meshmap.surfaces.cone import Cone
from meshmap.surfaces.cylinder import Cylinder, PeriodicInverse
from meshmap.surfaces.quadric import QuadricShape


def polyline_length(points: np.ndarray) -> float:
    return float(np.sum(np.linalg.norm(np.diff(points, axis=0), axis=-1)))


def curve_length(point, uv0, uv1, n: int = 4000) -> float:
    """3D length of the image of the flat segment uv0 -> uv1, Richardson-extrapolated.

    A polyline with n chords has relative error ~ c / n^2, so (4 L_2n - L_n) / 3 is accurate
    to O(n^-4): far below 1e-12 here.
    """
    uv0, uv1 = np.asarray(uv0, float), np.asarray(uv1, float)

    def chords(m: int) -> float:
        t = np.linspace(0.0, 1.0, m + 1)[:, None]
        return polyline_length(point(uv0 + t * (uv1 - uv0)))

    return (4 * chords(2 * n) - chords(n)) / 3


# --- the paper's maps, verbatim -----------------------------------------------------------


@pytest.mark.parametrize("params", [{"a": 1.0}, {"a": 2.5}, {"a": 2.0, "b": 1.0}])
def test_cylinder_paper_map_is_eq_11(params, rng):
    shape = Cylinder(**params)
    a, b = shape.params["a"], shape.params["b"]
    chart = shape.chart("paper")
    uv = rng.uniform(-4, 4, (500, 2))
    u, v = uv[:, 0], uv[:, 1]
    p, jac = chart.evaluate(uv)
    np.testing.assert_array_equal(p, np.stack([a * np.cos(v), b * np.sin(v), u], -1))
    du = np.stack([np.zeros_like(u), np.zeros_like(u), np.ones_like(u)], -1)
    dv = np.stack([-a * np.sin(v), b * np.cos(v), np.zeros_like(u)], -1)
    np.testing.assert_allclose(jac, np.stack([du, dv], -1), rtol=0, atol=1e-15 * a)
    assert chart.source == "paper eq. (11)"
    # the paper keeps its own origin: (0, 0) -> (a, 0, 0), and no chart centre applies
    np.testing.assert_array_equal(chart.center, [a, 0.0, 0.0])
    with pytest.raises(ParameterError):
        shape.chart("paper", center=[0.0, a, 0.0])


def test_cylinder_paper_map_is_isometric_only_for_unit_radius(rng):
    uv = rng.uniform(-3, 3, (300, 2))
    assert Cylinder(a=1.0).chart("paper").map_kind == "isometric"
    for params in ({"a": 2.5}, {"a": 1.0, "b": 1.6}, {"a": 0.5}):
        shape = Cylinder(**params)
        chart = shape.chart("paper")
        assert chart.map_kind == "none"
        s1, s2 = singular_values(chart.evaluate(uv)[1])
        if shape.circular:  # v lengths scaled by a exactly
            np.testing.assert_allclose(np.sort([s1[0], s2[0]]), np.sort([1.0, shape.params["a"]]))
        assert np.max(s1 / s2) > 1.5


@pytest.mark.parametrize("params", [{"a": 1.0}, {"a": 0.5}, {"a": 1.0, "b": 0.6}])
def test_cone_paper_map_is_eq_22(params, rng):
    shape = Cone(**params)
    a, b = shape.params["a"], shape.params["b"]
    chart = shape.chart("paper")
    uv = np.stack([rng.uniform(0.1, 3, 500), rng.uniform(-4, 4, 500)], -1)
    u, v = uv[:, 0], uv[:, 1]
    p, jac = chart.evaluate(uv)
    np.testing.assert_array_equal(p, np.stack([a * u * np.cos(v), b * u * np.sin(v), u], -1))
    du = np.stack([a * np.cos(v), b * np.sin(v), np.ones_like(u)], -1)
    dv = np.stack([-a * u * np.sin(v), b * u * np.cos(v), np.zeros_like(u)], -1)
    np.testing.assert_allclose(jac, np.stack([du, dv], -1), rtol=0, atol=1e-15 * 3)
    assert chart.source == "paper eq. (22)" and chart.map_kind == "none"


def test_cone_paper_map_really_distorts_and_develop_does_not(rng):
    """The paper's (22) is not isometric in Cartesian (u, v); the development is."""
    s = make_surface("cone", {"a": 1.0}, map="paper")
    (u0, u1), (v0, v1) = s.chart.sample_box()
    uv = np.stack([rng.uniform(u0, u1, 5000), rng.uniform(v0, v1, 5000)], -1)
    s1, s2 = singular_values(s.jacobian(uv))
    # a = b = 1: |P_u| = sqrt(2), |P_v| = u, orthogonal: sigma = {sqrt 2, u}
    u = uv[:, 0]
    np.testing.assert_allclose(s1, np.maximum(math.sqrt(2), u), rtol=1e-13)
    np.testing.assert_allclose(s2, np.minimum(math.sqrt(2), u), rtol=1e-13)
    print(
        f"paper (22), a = 1, u in [{u0}, {u1}]: sigma in [{s2.min():.3f}, {s1.max():.3f}],"
        f" sigma1/sigma2 up to {np.max(s1 / s2):.2f}"
    )
    assert s1.max() / s2.min() > 5 and np.max(s1 / s2) > 5
    for params in ({"a": 1.0}, {"a": 0.5}, {"a": 1.0, "b": 0.6}):
        d = make_surface("cone", params, map="develop")
        (u0, u1), (v0, v1) = d.chart.sample_box()
        uv = np.stack([rng.uniform(u0, u1, 5000), rng.uniform(v0, v1, 5000)], -1)
        s1, s2 = singular_values(d.jacobian(uv))
        assert np.max(np.abs(s1 - 1)) < 1e-12 and np.max(np.abs(s2 - 1)) < 1e-12


# --- cylinder: unrolling ------------------------------------------------------------------


@pytest.mark.parametrize("a,b", [(1.0, 1.0), (2.5, 2.5), (2.0, 1.0), (1.6, 1.0), (3.0, 0.3)])
def test_unroll_perimeter_matches_elliptic_integral(a, b):
    chart = Cylinder(a=a, b=b).chart("unroll")
    expected = 4 * a * ellipe(1 - b * b / (a * a))  # a >= b
    assert abs(chart.perimeter / expected - 1) < 1e-12
    assert chart.domain().periods == (None, chart.perimeter)
    # the closed loop around the cylinder: flat length P, 3D length P, and it closes
    loop_3d = curve_length(lambda uv: chart.evaluate(uv, False)[0], [0.4, -0.5 * expected],
                           [0.4, 0.5 * expected], n=100_000)
    assert abs(loop_3d / expected - 1) < 1e-12
    ends = chart.evaluate(np.array([[0.4, -0.5 * expected], [0.4, 0.5 * expected]]), False)[0]
    np.testing.assert_allclose(ends[0], ends[1], rtol=0, atol=1e-12 * a)


@pytest.mark.parametrize("a,b", [(2.0, 1.0), (1.6, 1.0), (3.0, 0.3)])
def test_unroll_v_is_arc_length(a, b):
    """v of (a cos t, b sin t) from the centre (a, 0, 0) equals the incomplete integral."""
    chart = Cylinder(a=a, b=b).chart("unroll")
    t = np.linspace(0.0, math.pi / 2, 41)
    pts = np.stack([a * np.cos(t), b * np.sin(t), np.full_like(t, 0.7)], -1)
    uv = chart.inverse(pts)
    m = 1 - b * b / (a * a)
    expected = a * (ellipe(m) - ellipeinc(math.pi / 2 - t, m))
    np.testing.assert_allclose(uv[:, 1], expected, rtol=0, atol=1e-12 * a)
    np.testing.assert_allclose(uv[:, 0], 0.7, rtol=0, atol=1e-15)
    # and forward: flat arc lengths go to points at those angles
    np.testing.assert_allclose(chart.evaluate(uv, False)[0], pts, rtol=0, atol=1e-12 * a)


@pytest.mark.parametrize("params", [{"a": 2.5}, {"a": 2.0, "b": 1.0}])
def test_unroll_loop_across_the_seam_is_continuous(params):
    s = make_surface("cylinder", params, map="unroll", rotation=None)
    chart = s.chart
    per = chart.perimeter
    # a wavy loop once around, from v = 0.3 P across the seam (v = P/2) to v = 1.3 P
    t = np.linspace(0.0, 1.0, 20_001)
    uv = np.stack([0.3 + 0.5 * np.sin(2 * math.pi * t), 0.3 * per + per * t], -1)
    pts = s.point(uv)
    steps = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    flat_steps = np.linalg.norm(np.diff(uv, axis=0), axis=1)
    # isometric: each chord no longer than its flat segment, and no jump anywhere
    assert np.all(steps <= flat_steps * (1 + 1e-9))
    assert np.all(steps >= 0.99 * flat_steps)
    # the seam is crossed (inverse wraps by exactly one perimeter there) and unwraps back
    back = s.inverse(pts)
    assert np.all(np.abs(back[:, 1]) <= 0.5 * per + 1e-12)
    jumps = np.diff(back[:, 1])
    assert np.sum(np.abs(jumps) > 0.5 * per) == 1  # once, at v = P/2
    unwrapped = back[:, 1] + per * np.round((uv[:, 1] - back[:, 1]) / per)
    np.testing.assert_allclose(unwrapped, uv[:, 1], rtol=0, atol=1e-11 * per)
    np.testing.assert_allclose(back[:, 0], uv[:, 0], rtol=0, atol=1e-12)


def test_unroll_is_isometric_with_unit_singular_values(rng):
    for params in ({"a": 1.0}, {"a": 2.5}, {"a": 2.0, "b": 1.0}, {"a": 1.0, "b": 1.6}):
        s = make_surface("cylinder", params)
        assert s.map_name == "unroll" and s.map_kind == "isometric"
        (u0, u1), (v0, v1) = s.chart.sample_box()
        uv = np.stack([rng.uniform(u0, u1, 3000), rng.uniform(v0, v1, 3000)], -1)
        s1, s2 = singular_values(s.jacobian(uv))
        assert np.max(np.abs(s1 - 1)) < 1e-12 and np.max(np.abs(s2 - 1)) < 1e-12
        # a straight flat segment (a helix on the cylinder) keeps its length
        length = curve_length(s.point, [u0, 0.8 * v0], [u1, 0.9 * v1])
        flat = math.hypot(u1 - u0, 0.9 * v1 - 0.8 * v0)
        assert abs(length / flat - 1) < 1e-12


def test_unroll_chart_centre_and_seam():
    shape = Cylinder(a=2.0, b=1.0)
    centre = np.array([0.0, 1.0, 3.0])  # the end of the minor axis, z = 3
    chart = shape.chart("unroll", centre)
    p0, jac = chart.evaluate(np.zeros(2))
    np.testing.assert_allclose(p0, centre, atol=1e-14)
    np.testing.assert_allclose(jac[:, 0], [0, 0, 1])  # u along the axis
    np.testing.assert_allclose(jac[:, 1], [-1, 0, 0], atol=1e-14)  # v towards +t (ccw)
    seam = chart.evaluate(np.array([0.0, 0.5 * chart.perimeter]), False)[0]
    np.testing.assert_allclose(seam, [0.0, -1.0, 3.0], atol=1e-12)  # opposite, by symmetry


# --- cone: development --------------------------------------------------------------------


@pytest.mark.parametrize("a", [1.0, 0.5, 2.0])
def test_circular_cone_sector_angle(a):
    alpha = math.atan(a)
    shape = Cone(a=a)
    chart = shape.chart("develop")
    assert abs(shape.sector_angle - 2 * math.pi * math.sin(alpha)) < 1e-15
    assert abs(chart.sector - 2 * math.pi * math.sin(alpha)) < 1e-15
    _check_edges_glue(chart)


def test_elliptic_cone_sector_angle_matches_quadrature():
    a, b = 1.0, 0.6

    def integrand(t: float) -> float:
        d = np.array([a * math.cos(t), b * math.sin(t), 1.0])
        dp = np.array([-a * math.sin(t), b * math.cos(t), 0.0])
        return float(np.linalg.norm(np.cross(d, dp)) / (d @ d))

    expected = quad(integrand, 0.0, 2 * math.pi, epsabs=0, epsrel=1e-13, limit=200)[0]
    shape = Cone(a=a, b=b)
    assert abs(shape.sector_angle / expected - 1) < 1e-12
    # between the circular cones through its wide and narrow sides
    assert 2 * math.pi * math.sin(math.atan(b)) < expected < 2 * math.pi * math.sin(math.atan(a))
    for centre in ([a, 0.0, 1.0], [0.3, 0.5, 1.0]):
        _check_edges_glue(shape.chart("develop", np.array(centre)))


def _check_edges_glue(chart) -> None:
    """The sector's two edges map onto the same generator (the seam)."""
    half = 0.5 * chart.sector
    rho = np.linspace(0.2, 3.0, 15) * chart.rho0
    for eps in (0.0, 1e-7):
        plus = np.stack([rho * np.cos(half - eps) - chart.rho0, rho * np.sin(half - eps)], -1)
        minus = np.stack([rho * np.cos(half + eps) - chart.rho0, -rho * np.sin(half + eps)], -1)
        p_plus = chart.evaluate(plus, False)[0]
        p_minus = chart.evaluate(minus, False)[0]
        tol = 1e-12 + 2.1 * eps * np.max(rho)
        np.testing.assert_allclose(p_plus, p_minus, rtol=0, atol=tol * chart.shape.size)


@pytest.mark.parametrize("params", [{"a": 1.0}, {"a": 0.5}, {"a": 1.0, "b": 0.6}])
def test_develop_straight_segments_are_geodesics(params):
    s = make_surface("cone", params, map="develop")
    (u0, u1), (v0, v1) = s.chart.sample_box()
    for a_end, b_end in [((u0, v0), (u1, v1)), ((u0, v1), (u1, 0.2 * v0)), ((0.0, v0), (0.0, v1))]:
        flat = math.dist(a_end, b_end)
        length = curve_length(s.point, a_end, b_end)
        assert abs(length / flat - 1) < 1e-12
        # geodesic: the curve's acceleration is normal to the surface (no tangential part)
        t = np.linspace(0.0, 1.0, 2001)[:, None]
        uv = np.asarray(a_end) + t * (np.asarray(b_end) - np.asarray(a_end))
        p, n, jac = s.evaluate(uv)
        h = flat / 2000
        acc = (p[2:] - 2 * p[1:-1] + p[:-2]) / h**2
        tangential = np.einsum("ij,ijk->ik", acc, jac[1:-1])
        assert np.max(np.abs(tangential)) < 1e-5 * max(1.0, np.max(np.abs(acc)))


def test_develop_frame_at_the_centre():
    shape = Cone(a=1.0, b=0.6)
    chart = shape.chart("develop")
    p, jac = chart.evaluate(np.zeros(2))
    np.testing.assert_allclose(p, [1.0, 0.0, 1.0], atol=1e-15)
    np.testing.assert_allclose(jac[:, 0], np.array([1.0, 0.0, 1.0]) / math.sqrt(2), atol=1e-15)
    np.testing.assert_allclose(jac[:, 1], [0.0, 1.0, 0.0], atol=1e-15)  # increasing azimuth
    assert chart.rho0 == pytest.approx(math.sqrt(2))
    # the apex is the flat point (-rho0, 0) and is its own inverse image
    np.testing.assert_allclose(chart.inverse(np.zeros(3)), [-math.sqrt(2), 0.0], atol=1e-15)
    np.testing.assert_allclose(chart.evaluate(np.array([-math.sqrt(2), 0.0]), False)[0],
                               np.zeros(3), atol=1e-15)


@pytest.mark.parametrize("params", [{"a": 1.0}, {"a": 1.0, "b": 0.6}])
def test_develop_on_the_lower_nappe(params, rng):
    a = params["a"]
    s = make_surface("cone", params, map="develop", chart_center=[a, 0.0, -1.0])
    np.testing.assert_allclose(s.point([0.0, 0.0]), [a, 0.0, -1.0], atol=1e-14)
    (u0, u1), (v0, v1) = s.chart.sample_box()
    uv = np.stack([rng.uniform(u0, u1, 400), rng.uniform(v0, v1, 400)], -1)
    p, n, jac = s.evaluate(uv)
    assert np.all(p[:, 2] < 0)
    assert np.max(np.abs(s.implicit(p))) < 1e-12 * s.size
    assert np.all(np.sum(n * s.implicit_gradient(p), -1) > 0)  # outward, like the upper nappe
    np.testing.assert_allclose(s.inverse(p), uv, rtol=0, atol=1e-12)
    # points of the other (upper) nappe are not covered
    assert np.all(np.isnan(s.chart.inverse(np.array([[a, 0.0, 1.0]]))))


def test_cone_centre_cannot_be_the_apex():
    with pytest.raises(ParameterError):
        Cone(a=1.0).chart("develop", np.zeros(3))


# --- nearest points and implicit -------------------------------------------------------------


def _label(shape) -> str:
    return shape.name + ",".join(f"{k}={v:g}" for k, v in shape.params.items())


@pytest.mark.parametrize("shape", [Cylinder(a=2.5), Cone(a=1.0), Cone(a=0.5)], ids=_label)
def test_circular_closed_forms_match_the_lagrange_root(shape, rng):
    p = rng.normal(size=(2000, 3)) * 2
    closed = shape.nearest(p)
    lagrange = QuadricShape.nearest(shape, p)
    np.testing.assert_allclose(closed, lagrange, rtol=0, atol=1e-9 * shape.size)
    # the implicit is the exact signed distance, negative inside
    dist = np.linalg.norm(closed - p, axis=-1)
    np.testing.assert_allclose(np.abs(shape.implicit(p)), dist, rtol=0, atol=1e-14)
    np.testing.assert_allclose(np.linalg.norm(shape.gradient(p), axis=-1), 1.0, atol=1e-15)


@pytest.mark.parametrize("shape", [Cylinder(a=2.0, b=1.0), Cylinder(a=1.0, b=1.6),
                                   Cone(a=1.0, b=0.6)], ids=_label)
def test_elliptic_nearest_is_on_the_surface_and_nearest(shape, rng):
    p = rng.normal(size=(200, 3)) * 1.5
    # include points on the ridge, where two nearest points tie (hard for the Lagrange root)
    ridge = [[0.0, 0.0, 1.0], [1.0, 0.0, 1.0], [0.0, 0.0, -0.5], [1e-7, 0.0, 2.0],
             [0.003, 0.0, 1.0], [1.4, 0.0, 0.0], [0.0, 1e-7, 0.5]]
    p[: len(ridge)] = ridge
    near = shape.nearest(p)
    single = np.array([shape.nearest(q) for q in p[: len(ridge)]])
    for pts, res in ((p, near), (p[: len(ridge)], single)):
        assert np.max(np.abs(shape.implicit(res))) < 1e-14 * shape.size
        # stationary: p - nearest is along the surface normal
        off = pts - res
        g = shape.gradient(res)
        g /= np.linalg.norm(g, axis=-1, keepdims=True)
        tangential = off - np.sum(off * g, -1, keepdims=True) * g
        assert np.max(np.linalg.norm(tangential, axis=-1)) < 1e-13 * shape.size
    dist = np.linalg.norm(near - p, axis=-1)
    a, b = shape.params["a"], shape.params["b"]
    t = np.linspace(0, 2 * math.pi, 4001)
    if isinstance(shape, Cylinder):
        ring = np.stack([a * np.cos(t), b * np.sin(t)], -1)
        brute = np.sqrt(np.min(np.sum((p[:, None, :2] - ring) ** 2, -1), axis=1))
    else:
        t = np.linspace(0, 2 * math.pi, 1201)
        z = np.linspace(-5, 5, 401)[:, None]
        grid = np.stack([a * z * np.cos(t), b * z * np.sin(t), z + 0 * t], -1).reshape(-1, 3)
        brute = np.array([np.sqrt(np.min(np.sum((grid - q) ** 2, -1))) for q in p])
    assert np.all(dist <= brute + 1e-12)  # never worse than a dense search
    assert np.max(brute - dist) < 0.01  # and the search's own resolution


def test_nearest_is_deterministic_on_the_axis():
    np.testing.assert_array_equal(Cylinder(a=2.0).nearest(np.array([0.0, 0.0, 1.5])),
                                  [2.0, 0.0, 1.5])
    cone = Cone(a=0.5)
    np.testing.assert_allclose(cone.nearest(np.array([0.0, 0.0, 2.0])),
                               np.array([0.5, 0.0, 1.0]) * 2 / 1.25, atol=1e-15)
    np.testing.assert_array_equal(cone.nearest(np.zeros(3)), np.zeros(3))  # the apex
    np.testing.assert_array_equal(Cone(a=1.0, b=0.6).nearest(np.zeros(3)), np.zeros(3))
    # below the apex: the lower nappe, never the apex
    below = cone.nearest(np.array([0.1, 0.0, -1.0]))
    assert below[2] < 0 and abs(cone.implicit(below)) < 1e-15


# --- parameters and helpers -------------------------------------------------------------------


def test_parameters():
    assert Cylinder(a=2.0).params == {"a": 2.0, "b": 2.0}
    assert Cone(a=0.5).params == {"a": 0.5, "b": 0.5}
    for cls in (Cylinder, Cone):
        with pytest.raises(ParameterError):
            cls(a=-1.0)
        with pytest.raises(ParameterError):
            cls(a=1.0, b=0.0)
    assert make_surface("cone", {"a": 1.0}).map_name == "develop"
    assert make_surface("cylinder", {"a": 1.0}).map_name == "unroll"


def test_periodic_inverse_eccentric_falls_back_to_newton(rng):
    shape = Cylinder(a=1.0, b=0.02)
    inv = PeriodicInverse(shape.arc_length)
    assert inv.polish  # the table alone cannot reach 2e-14 here
    s = rng.uniform(-3 * inv.total, 3 * inv.total, 5000)
    t = inv(s)
    np.testing.assert_allclose(shape.arc_length(t), s, rtol=0, atol=1e-13)
    mild = PeriodicInverse(Cylinder(a=2.0, b=1.0).arc_length)
    assert not mild.polish and mild.error <= 2e-14


def test_cone_development_domain_is_the_sector():
    from meshmap import make_surface

    s = make_surface("cone", {"a": 1.0})  # sector angle 2 pi sin(45 deg)
    rho0 = np.sqrt(2.0)
    half = np.pi * np.sin(np.pi / 4)
    inside = np.array([[0.0, 0.0], [-rho0 + 1e-3, 0.0]])
    angles = np.array([half - 1e-6, half + 1e-6])
    edge = np.stack([np.cos(angles), np.sin(angles)], -1) - [rho0, 0]
    assert s.contains(inside).all()
    assert s.contains(edge).tolist() == [True, False]
    assert not s.contains(np.array([[-rho0, 0.0]]))[0]  # the apex
