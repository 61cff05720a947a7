"""Hyperboloids of one and two sheets and the hyperbolic paraboloid: the maps' claims, the
isothermal coordinates against quadrature, nearest points against brute force, the listing.

The contract suite (tests/test_surface_contract.py) runs over these families' EXAMPLES too;
this file checks what is particular to them, over wider ranges of parameters.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from recentred import recentred_surface
from scipy.integrate import quad

from meshmap import SURFACES, make_surface, singular_values
from meshmap.cli.main import main
from meshmap.errors import ParameterError
from meshmap.surfaces.hyperboloid import isothermal_height, isothermal_height_inverse
from meshmap.surfaces.hyperboloid_two import conformal_radius, conformal_radius_inverse

ONE, TWO, SADDLE = "hyperboloid-one-sheet", "hyperboloid-two-sheets", "hyperbolic-paraboloid"
# (a, c) from nearly a cylinder / a steep bowl (c >> a) to nearly a cone / a flat bowl (c << a)
RATIOS = [(1.0, 1.0), (2.0, 0.5), (0.5, 3.0), (1.0, 20.0), (1.0, 0.05), (30.0, 1.0), (1e-3, 1.0)]


def _rotation(seed):
    q, _ = np.linalg.qr(np.random.default_rng(seed).normal(size=(3, 3)))
    return q * np.sign(np.linalg.det(q))


def _grid(surface, n=41, widen=1.0):
    (u0, u1), (v0, v1) = surface.chart.sample_box()
    u = 0.5 * (u0 + u1) + widen * 0.5 * (u1 - u0) * np.linspace(-1, 1, n)
    v = 0.5 * (v0 + v1) + widen * 0.5 * (v1 - v0) * np.linspace(-1, 1, n)
    return np.stack(np.meshgrid(u, v, indexing="ij"), axis=-1).reshape(-1, 2)


# ---------------------------------------------------------------------------------------------
# registration and parameters
# ---------------------------------------------------------------------------------------------

def test_meshmap_surfaces_lists_the_new_families(capsys):
    assert main(["surfaces"]) == 0
    text, _ = capsys.readouterr()
    for name in (ONE, TWO, SADDLE):
        assert name in SURFACES
        assert name in text
    assert main(["surfaces", "--json"]) == 0
    cat = {s["type"]: s for s in json.loads(capsys.readouterr()[0])["surfaces"]}
    assert {m["name"]: m["kind"] for m in cat[ONE]["maps"]} == {
        "conformal": "conformal", "stretched": "none"}
    assert {m["name"]: m["kind"] for m in cat[TWO]["maps"]} == {
        "conformal": "conformal", "stretched": "none"}
    assert {m["name"]: m["kind"] for m in cat[SADDLE]["maps"]} == {"graph": "none"}
    assert [p["name"] for p in cat[ONE]["params"]] == ["a", "b", "c"]
    assert cat[ONE]["params"][1]["default_from"] == "a"
    assert cat[SADDLE]["params"][1]["default_from"] == "a"


@pytest.mark.parametrize("kind,params,needle", [
    (ONE, {"a": 1.0, "c": -1.0}, "c must be > 0"),
    (ONE, {"a": 0.0, "c": 1.0}, "a must be > 0"),
    (TWO, {"a": 1.0, "b": -2.0, "c": 1.0}, "b must be > 0"),
    (TWO, {"a": 1.0}, "missing parameter c"),
    (SADDLE, {"a": 1.0, "b": 0.0}, "b must be > 0"),
    (SADDLE, {"a": 1.0, "c": 1.0}, "unknown parameter 'c'"),
])
def test_bad_parameters(kind, params, needle):
    with pytest.raises(ParameterError, match=needle):
        make_surface(kind, params)


def test_defaults_and_auto_maps():
    s = make_surface(ONE, {"a": 2.0, "c": 1.0})
    assert s.shape.params == {"a": 2.0, "b": 2.0, "c": 1.0}
    assert (s.map_name, s.map_kind) == ("conformal", "conformal")
    np.testing.assert_allclose(s.point([0.0, 0.0]), [2.0, 0.0, 0.0], atol=1e-15)
    e = make_surface(ONE, {"a": 2.0, "b": 1.0, "c": 1.0})
    assert (e.map_name, e.map_kind) == ("stretched", "none")
    with pytest.raises(ParameterError, match="no closed-form conformal map"):
        make_surface(ONE, {"a": 2.0, "b": 1.0, "c": 1.0}, map="conformal")
    t = make_surface(TWO, {"a": 1.0, "c": 3.0})
    assert (t.map_name, t.map_kind) == ("conformal", "conformal")
    np.testing.assert_allclose(t.point([0.0, 0.0]), [0.0, 0.0, 3.0], atol=1e-15)
    assert make_surface(TWO, {"a": 1.0, "b": 3.0, "c": 3.0}).map_name == "stretched"
    h = make_surface(SADDLE, {"a": 1.5})
    assert (h.map_name, h.map_kind) == ("graph", "none")
    np.testing.assert_allclose(h.point([0.0, 0.0]), [0.0, 0.0, 0.0], atol=0)


# ---------------------------------------------------------------------------------------------
# the isothermal coordinates, against quadrature
# ---------------------------------------------------------------------------------------------

@pytest.mark.parametrize("a,c", RATIOS)
def test_isothermal_height_matches_quadrature(a, c):
    def rate(z):  # sqrt(1 + r'(z)^2) / r(z) for r = a sqrt(1 + z^2/c^2)
        return math.sqrt(c**4 + (a * a + c * c) * z * z) / (a * (c * c + z * z))

    for z in c * np.array([1e-9, 1e-3, 0.1, 0.7, 1.0, 3.0, 25.0, 400.0]):
        want = sum(quad(rate, lo, hi, epsabs=0, epsrel=2e-14, limit=200)[0]
                   for lo, hi in _pieces(z, c))
        got = float(isothermal_height(z, a, c))
        assert abs(got - want) <= 1e-12 * want, (z, got, want)
        assert float(isothermal_height(-z, a, c)) == -got  # odd
        back = float(isothermal_height_inverse(got, a, c))
        assert abs(back - z) <= 1e-13 * z


def _pieces(x, scale):
    """Split [0, x] at multiples of ``scale`` (geometrically) so quad sees smooth pieces."""
    edges = [0.0]
    e = min(x, scale * 1e-3)
    while e < x:
        edges.append(e)
        e *= 4
    edges.append(x)
    return list(zip(edges[:-1], edges[1:]))


@pytest.mark.parametrize("a,c", RATIOS)
def test_conformal_radius_matches_quadrature(a, c):
    beta2 = (c / a) ** 2

    def rate(r):  # d ln(R / r) / dr = (S - 1) / r, S - 1 = beta^2 tau^2 / (S + 1)
        t2 = r * r / (a * a + r * r)
        S = math.sqrt(1 + beta2 * t2)
        return beta2 * t2 / (S + 1) / r

    for r in a * np.array([1e-9, 1e-3, 0.1, 0.7, 1.0, 3.0, 25.0]):
        log_ratio = sum(quad(rate, lo, hi, epsabs=0, epsrel=2e-14, limit=200)[0]
                        for lo, hi in _pieces(r, a))
        if log_ratio > 600:
            continue  # R would overflow
        want = r * math.exp(log_ratio)
        got = float(conformal_radius(r, a, c))
        assert abs(got - want) <= 1e-12 * want, (r, got, want)
        back = float(conformal_radius_inverse(got, a, c))
        assert abs(back - r) <= 1e-13 * r


def test_conformal_radius_derivative_is_the_conformality_condition():
    # d ln R / dr = sqrt(1 + z'(r)^2) / r for z = c sqrt(1 + r^2/a^2): central differences
    a, c = 1.3, 0.8
    r = np.linspace(0.05, 5.0, 50)
    h = 1e-4 * r
    fd = (np.log(conformal_radius(r + h, a, c)) - np.log(conformal_radius(r - h, a, c))) / (2 * h)
    dz = c * r / (a * np.sqrt(a * a + r * r))
    np.testing.assert_allclose(fd, np.sqrt(1 + dz * dz) / r, rtol=1e-8)


def test_inverses_are_vectorised_and_accurate_over_a_wide_range():
    w = np.linspace(-40.0, 40.0, 20001)
    for a, c in RATIOS:
        z = isothermal_height_inverse(w, a, c)
        np.testing.assert_allclose(isothermal_height(z, a, c), w, rtol=2e-15, atol=1e-300)
    R = np.geomspace(1e-10, 1e10, 20001)
    for a, c in [(1.0, 1.0), (2.0, 0.5), (0.5, 3.0), (1.0, 0.05)]:
        r = conformal_radius_inverse(R, a, c)
        np.testing.assert_allclose(conformal_radius(r, a, c), R, rtol=2e-14)


# ---------------------------------------------------------------------------------------------
# the maps' claims
# ---------------------------------------------------------------------------------------------

CONFORMAL_CASES = [(ONE, {"a": a, "c": c}) for a, c in RATIOS[:5]] + [
    (TWO, {"a": a, "c": c}) for a, c in [(1.0, 1.0), (2.0, 0.5), (0.5, 3.0), (1.0, 0.05),
                                         (1.0, 6.0)]
]


@pytest.mark.parametrize("kind,params", CONFORMAL_CASES)
@pytest.mark.parametrize("centre_uv", [(0.0, 0.0), (0.6, -0.4), (-0.9, 0.3)])
def test_conformal_maps_are_conformal_with_unit_scale_at_the_centre(kind, params, centre_uv):
    base = make_surface(kind, params)
    (u0, u1), (v0, v1) = base.chart.sample_box()
    rotation, shift = _rotation(3), np.array([1.0, 2.0, 3.0])
    centre = rotation @ base.point([centre_uv[0] * u1, centre_uv[1] * v1]) + shift  # world
    s = make_surface(kind, params, chart_center=centre, rotation=rotation, center=shift)
    assert s.map_kind == "conformal"
    uv = _grid(s, widen=1.5 if kind == ONE else 2.0)
    s1, s2 = singular_values(s.jacobian(uv))
    assert np.max(s1 / s2 - 1) < 1e-9
    np.testing.assert_allclose(s1, s.chart.scale(uv), rtol=1e-12)  # the stated scale
    c1, c2 = singular_values(s.jacobian(np.zeros(2)))
    assert abs(c1 - 1) < 1e-12 and abs(c2 - 1) < 1e-12
    np.testing.assert_allclose(s.point([0.0, 0.0]), centre, atol=1e-12 * (s.size + 3))


@pytest.mark.parametrize("kind,params", CONFORMAL_CASES)
def test_jacobian_against_richardson_differences_at_extreme_ratios(kind, params):
    # Fourth-order differences: the contract's central differences cannot follow the
    # sharp waist / vertex of the extreme examples.
    s = make_surface(kind, params)
    uv = _grid(s, n=15)
    jac = s.jacobian(uv)
    h = 2e-4 * min(params.values())  # well below the smallest radius of curvature
    cols = []
    for e in np.eye(2):
        d1 = (s.point(uv + h * e) - s.point(uv - h * e)) / (2 * h)
        d2 = (s.point(uv + 2 * h * e) - s.point(uv - 2 * h * e)) / (4 * h)
        cols.append((4 * d1 - d2) / 3)
    fd = np.stack(cols, axis=-1)
    scale = np.linalg.norm(jac, axis=(-2, -1))[:, None, None]
    assert np.max(np.abs(jac - fd) / scale) < 1e-8


def test_one_sheet_scale_is_r_over_r0_and_strip_is_periodic():
    s = make_surface(ONE, {"a": 1.5, "c": 0.7}, chart_center=[0.0, 2.0, 1.0])
    r0 = s.chart.r0
    uv = _grid(s)
    p = s.point(uv)
    np.testing.assert_allclose(s.chart.scale(uv), np.hypot(p[:, 0], p[:, 1]) / r0, rtol=1e-13)
    np.testing.assert_allclose(s.point(uv + [0.0, 2 * math.pi * r0]), p, atol=1e-12 * s.size)
    assert s.domain().periods == (None, 2 * math.pi * r0)
    assert "opposite the chart centre" in s.seams()[0]
    # at the centre (azimuth 90 degrees, above the waist): u along the meridian towards +z
    # (and away from the axis), v towards increasing azimuth (-x there)
    jac = s.jacobian(np.zeros(2))
    assert jac[2, 0] > 0 and jac[1, 0] > 0 and abs(jac[0, 0]) < 1e-15
    np.testing.assert_allclose(jac[:, 1], [-1.0, 0.0, 0.0], atol=1e-15)


def test_two_sheets_lower_sheet_is_the_mirror_image():
    params = {"a": 1.2, "c": 0.8}
    up = make_surface(TWO, params)
    # (on the axis inside the lower bowl, short of the vertex's centre of curvature)
    down = make_surface(TWO, params, chart_center=[0.0, 0.0, -1.5])
    np.testing.assert_allclose(down.point([0.0, 0.0]), [0.0, 0.0, -0.8], atol=1e-15)
    uv = _grid(up)
    pu, nu, _ = up.evaluate(uv)
    pd, nd, _ = down.evaluate(uv)
    np.testing.assert_allclose(pd, pu * [1, 1, -1], atol=1e-14 * up.size)
    np.testing.assert_allclose(nd, nu * [1, 1, -1], atol=1e-14)
    assert np.all(np.sum(nd * down.implicit_gradient(pd), axis=-1) > 0)
    np.testing.assert_allclose(down.inverse(pd), uv, atol=1e-12 * up.size)
    assert np.all(np.isnan(down.inverse(pu)))  # the other sheet is not covered
    assert np.all(np.isnan(up.inverse(pd)))
    assert "lower sheet" in down.domain().description


@pytest.mark.parametrize("kind,a,b", [(ONE, 1.0, 4.0), (ONE, 3.0, 1.0), (TWO, 1.0, 4.0),
                                      (TWO, 2.0, 0.5)])
def test_stretched_distortion_is_reported_as_documented(kind, a, b):
    s = make_surface(kind, {"a": a, "b": b, "c": 1.0})
    assert (s.map_name, s.map_kind) == ("stretched", "none")
    k = max(a, b) / min(a, b)
    s1, s2 = singular_values(s.jacobian(np.zeros((1, 2))))
    if kind == TWO:
        # at the vertex: ratio max/min, areas kept
        assert abs(s1[0] / s2[0] - k) < 1e-12 and abs(s1[0] * s2[0] - 1) < 1e-12
    else:
        # on the waist at (a, 0, 0): the horizontal direction alone is stretched, by sqrt
        assert abs(s1[0] / s2[0] - math.sqrt(k)) < 1e-12
    uv = _grid(s, widen=3.0)
    s1, s2 = singular_values(s.jacobian(uv))
    assert np.max(s1 / s2) <= k * (1 + 1e-12)
    # the circular case of the same map is conformal and declares so
    c = make_surface(kind, {"a": a, "c": 1.0}, map="stretched")
    assert c.map_kind == "conformal"


def test_saddle_graph_singular_values_in_closed_form():
    a, b = 1.3, 0.6
    s = make_surface(SADDLE, {"a": a, "b": b}, chart_center=[0.4, -0.2, 5.0])
    x0, y0 = s.chart.x0, s.chart.y0
    assert s.implicit(s.point([0.0, 0.0])) == pytest.approx(0, abs=1e-15)
    uv = _grid(s)
    x, y = uv[:, 0] + x0, uv[:, 1] + y0
    s1, s2 = singular_values(s.jacobian(uv))
    np.testing.assert_allclose(s1, np.sqrt(1 + 4 * (x * x / a**4 + y * y / b**4)), rtol=1e-13)
    np.testing.assert_allclose(s2, 1.0, rtol=1e-13)
    np.testing.assert_allclose(s.inverse(s.point(uv)), uv, atol=1e-14)
    # normals point down at the saddle point, along the implicit gradient
    _, n, _ = make_surface(SADDLE, {"a": a, "b": b}).evaluate(np.zeros(2))
    np.testing.assert_allclose(n, [0.0, 0.0, -1.0], atol=1e-15)


# ---------------------------------------------------------------------------------------------
# nearest points, against brute force
# ---------------------------------------------------------------------------------------------

def _param(kind, p, st_, sheet=1.0, derivatives=False):
    """The plain parametrisations, for brute force: hyperbolic ``(s, t)``, or the graph ``(x, y)``.

    With ``derivatives``, also ``X_s, X_t, X_ss, X_st, X_tt``.
    """
    s, t = st_[..., 0], st_[..., 1]
    a, b = p["a"], p["b"]
    ct, sn = np.cos(t), np.sin(t)
    zero = np.zeros_like(s)
    if kind == SADDLE:
        X = np.stack([s, t, s * s / a**2 - t * t / b**2], axis=-1)
        if not derivatives:
            return X
        one = np.ones_like(s)
        return X, [
            np.stack([one, zero, 2 * s / a**2], -1), np.stack([zero, one, -2 * t / b**2], -1),
            np.stack([zero, zero, 2 / a**2 * one], -1), np.stack([zero, zero, zero], -1),
            np.stack([zero, zero, -2 / b**2 * one], -1),
        ]
    c = p["c"]
    if kind == ONE:  # (a cosh s cos t, b cosh s sin t, c sinh s)
        f, g, h, k = np.cosh(s), np.sinh(s), c * np.sinh(s), c * np.cosh(s)
    else:  # (a sinh s cos t, b sinh s sin t, +-c cosh s)
        f, g, h, k = np.sinh(s), np.cosh(s), sheet * c * np.cosh(s), sheet * c * np.sinh(s)
    X = np.stack([a * f * ct, b * f * sn, h], axis=-1)
    if not derivatives:
        return X
    return X, [
        np.stack([a * g * ct, b * g * sn, k], -1), np.stack([-a * f * sn, b * f * ct, zero], -1),
        X, np.stack([-a * g * sn, b * g * ct, zero], -1),
        np.stack([-a * f * ct, -b * f * sn, zero], -1),
    ]


def _brute_nearest(kind, params, q, keep=8):
    """Distances from the points ``q`` (n, 3) to the surface, by brute force: a dense grid of
    the plain parametrisation (both sheets), its ``keep`` best points refined by Newton's
    method on the squared distance in parameter space (a step is taken only if it helps)."""
    out = np.full(len(q), np.inf)
    for sheet in ((1.0, -1.0) if kind == TWO else (1.0,)):
        for i, point in enumerate(q):
            if kind == SADDLE:
                span = 4 * np.linalg.norm(point) + 4 * max(params["a"], params["b"])
                g = np.linspace(-span, span, 401)
                grid = np.stack(np.meshgrid(g, g, indexing="ij"), axis=-1).reshape(-1, 2)
            else:
                smax = math.asinh(4 * np.linalg.norm(point) / min(params.values()) + 4)
                s = np.linspace(-smax if kind == ONE else 0.0, smax, 241)
                t = np.linspace(-math.pi, math.pi, 361)
                grid = np.stack(np.meshgrid(s, t, indexing="ij"), axis=-1).reshape(-1, 2)
            d2 = np.sum((_param(kind, params, grid, sheet) - point) ** 2, axis=-1)
            x = grid[np.argsort(d2)[:keep]]
            f = np.sort(d2)[:keep]
            damp = np.full(keep, 1e-12)  # Levenberg-Marquardt: Newton where it helps
            for _ in range(40):
                X, (xs, xt, xss, xst, xtt) = _param(kind, params, x, sheet, derivatives=True)
                r = X - point
                g1, g2 = np.sum(r * xs, -1), np.sum(r * xt, -1)
                hss = np.sum(xs * xs + r * xss, -1)
                hst = np.sum(xs * xt + r * xst, -1)
                htt = np.sum(xt * xt + r * xtt, -1)
                lam = damp * (np.abs(hss) + np.abs(htt) + 1e-300)
                hss, htt = hss + lam, htt + lam
                det = hss * htt - hst * hst
                good = (det > 0) & (hss > 0)
                det = np.where(good, det, 1.0)
                step = np.stack([(htt * g1 - hst * g2) / det, (hss * g2 - hst * g1) / det], -1)
                trial = x - np.where(good[:, None], step, 0.0)
                ft = np.sum((_param(kind, params, trial, sheet) - point) ** 2, axis=-1)
                better = good & (ft <= f)
                x = np.where(better[:, None], trial, x)
                f = np.where(better, ft, f)
                damp = np.where(better, np.maximum(damp / 10, 1e-15), np.minimum(damp * 10, 1e8))
            out[i] = min(out[i], math.sqrt(np.min(f)))
    return out


NEAREST_CASES = [
    (ONE, {"a": 1.0, "b": 1.0, "c": 1.0}),
    (ONE, {"a": 1.0, "b": 2.0, "c": 0.5}),
    (ONE, {"a": 3.0, "b": 1.0, "c": 2.0}),
    (TWO, {"a": 1.0, "b": 1.0, "c": 1.0}),
    (TWO, {"a": 2.0, "b": 0.5, "c": 1.5}),
    (TWO, {"a": 0.7, "b": 0.7, "c": 2.0}),
    (SADDLE, {"a": 1.0, "b": 1.0}),
    (SADDLE, {"a": 3.0, "b": 0.5}),
]


@pytest.mark.parametrize("kind,params", NEAREST_CASES)
def test_nearest_points_match_brute_force(kind, params):
    shape = SURFACES[kind](**params)
    S = shape.size
    rng = np.random.default_rng(11)
    on = make_surface(kind, params).point(
        rng.uniform(-0.8, 0.8, (6, 2)) * [b[1] for b in
                                          make_surface(kind, params).chart.sample_box()])
    pts = np.concatenate([
        rng.normal(size=(10, 3)) * 0.5 * S,  # near
        rng.normal(size=(6, 3)) * 4 * S,  # far
        on + 0.05 * S * rng.normal(size=on.shape),  # just off the surface
        # the axes and the symmetry planes, where nearest points tie
        [[0, 0, 0], [0, 0, 0.5 * S], [0, 0, 3 * S], [0, 0, -2 * S], [2 * S, 0, 0],
         [0, 3 * S, 0], [5 * S, 0, 0], [-4 * S, 0, 1e-13], [0, 0.4 * S, 0], [1e-12, 0, 0],
         [0, 1e-9, 2 * S], [3 * S, 2 * S, 0], [0, 2 * S, 3 * S], [2 * S, 0, -3 * S]],
    ])
    near = shape.nearest(pts)
    assert near.shape == pts.shape
    assert np.max(np.abs(shape.implicit(near))) <= 2e-14 * S
    dist = np.linalg.norm(near - pts, axis=-1)
    want = _brute_nearest(kind, params, pts)
    worse = dist - want
    assert np.max(worse) <= 1e-12 * S, pts[np.argmax(worse)]
    assert np.min(worse) >= -1e-12 * S  # (and the brute force finds them too)
    # exact stationary points: the offset is along the normal (away from ties, and at them)
    grad = shape.gradient(near)
    off = near - pts
    tangential = off - np.sum(off * grad, -1)[:, None] * grad / np.sum(grad * grad, -1)[:, None]
    bad = np.linalg.norm(tangential, axis=-1) > 1e-9 * dist + 1e-14 * S
    assert not np.any(bad), (pts[bad], near[bad], np.linalg.norm(tangential[bad], axis=-1))
    # batched shapes and points already on the surface
    assert shape.nearest(pts.reshape(2, -1, 3)).shape == (2, len(pts) // 2, 3)
    np.testing.assert_allclose(shape.nearest(near), near, atol=1e-13 * S)


@pytest.mark.parametrize("kind,params,point,nearest", [
    # tie pairs, returned exactly (one of the pair)
    (ONE, {"a": 1.0, "c": 1.0}, [3.0, 0, 0], [1.5, 0, math.sqrt(1.25)]),
    (ONE, {"a": 1.0, "c": 1.0}, [0, 0, -2.0], None),  # a circle at z = -1, r = sqrt(2)
    (SADDLE, {"a": 1.0}, [5.0, 0, 0], [2.5, math.sqrt(5.75), 0.5]),
    (TWO, {"a": 1.0, "c": 1.0}, [3.0, 0, 0], [1.5, 0, math.sqrt(3.25)]),
    (TWO, {"a": 1.0, "c": 1.0}, [0, 0, 0], [0, 0, 1.0]),  # between the sheets: the upper one
    (TWO, {"a": 1.0, "c": 1.0}, [0, 0, -2.0], [0, 0, -1.0]),  # focal point of the vertex
    (TWO, {"a": 1.0, "c": 1.0}, [0, 0, 0.5], [0, 0, 1.0]),
])
def test_nearest_points_exact_at_ties(kind, params, point, nearest):
    shape = SURFACES[kind](**params)
    got = shape.nearest(np.array(point, dtype=float))
    if nearest is None:
        assert abs(got[2] + 1) < 1e-14 and abs(np.hypot(got[0], got[1]) - math.sqrt(2)) < 1e-14
        return
    # one of the tied points: equal up to the sign of the tied coordinate, and as near
    np.testing.assert_allclose(np.abs(got), np.abs(nearest), atol=1e-14)
    p = np.array(point, dtype=float)
    assert abs(np.linalg.norm(got - p) - np.linalg.norm(np.array(nearest) - p)) < 1e-14


# ---------------------------------------------------------------------------------------------
# random parameters, poses and chart centres (the property suite does not draw these families)
# ---------------------------------------------------------------------------------------------

@st.composite
def _cases(draw):
    kind = draw(st.sampled_from([ONE, TWO, SADDLE]))
    s = draw(st.floats(0.01, 1000.0))
    ratio = st.floats(0.3, 3.0)
    params = {"a": s}
    if draw(st.booleans()):
        params["b"] = s * draw(ratio)
    if kind != SADDLE:
        params["c"] = s * draw(ratio)
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    return kind, params, _rotation(seed), rng.normal(size=3) * s, rng


def _least_radius(surface, uv, normals):
    """Smallest principal radius of curvature at flat points: the shape operator from the
    analytic Jacobian and its central differences (second fundamental form)."""
    h = 1e-5 * max(1.0, np.max(np.abs(uv)))
    jac = surface.jacobian(uv)
    first = np.einsum("nki,nkj->nij", jac, jac)
    second = np.empty_like(first)
    for j, e in enumerate(np.eye(2)):
        djac = (surface.jacobian(uv + h * e) - surface.jacobian(uv - h * e)) / (2 * h)
        second[:, :, j] = np.einsum("nk,nki->ni", normals, djac)
    second = 0.5 * (second + np.swapaxes(second, 1, 2))
    kappa = np.linalg.eigvals(np.linalg.solve(first, second)).real
    return 1.0 / np.max(np.abs(kappa), axis=1)


@settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(_cases())
def test_random_hyperboloids_keep_the_contract(case):
    kind, params, rotation, centre, rng = case
    surface, uv = recentred_surface(kind, params, rotation, centre, rng)
    pts, normals, jac = surface.evaluate(uv)
    tol = 1e-12 * surface.size + 1e-12 * np.max(np.abs(centre))
    assert np.max(np.abs(surface.implicit(pts))) <= tol
    back = surface.inverse(pts)
    diff = surface.domain().reduce(back - uv)
    assert np.max(np.abs(diff)) <= 1e-10 * max(1.0, np.max(np.abs(uv)), np.max(np.abs(centre)))
    assert np.all(np.sum(normals * surface.implicit_gradient(pts), -1) > 0)
    s1, s2 = singular_values(jac)
    if surface.map_kind == "conformal":
        assert np.max(s1 / s2 - 1) < 1e-9
    # points pushed off along the normal, by 1% of the size or of the local radius of
    # curvature if smaller (beyond it, on the concave side, another point is nearer: a
    # saddle of a = 0.125 curves with radius b^2 / 2 = 8e-4 against a size of 0.125)
    step = 0.01 * np.minimum(surface.size, _least_radius(surface, uv, normals))
    off = pts + step[:, None] * normals
    near, _ = surface.project(off)
    np.testing.assert_allclose(near, pts, atol=1e-9 * (surface.size + np.max(np.abs(centre))))
