"""Support functions ``sup d . x`` of every surface family (local and world).

Tolerances: the returned point is on the surface to 1e-9 of the size and attains the returned
supremum to 1e-9 relative (to ``|d| max(size, |x|)``); no point sampled through any chart
exceeds a finite supremum by more than 1e-9 of ``|d| max(size, |x|)``; an infinite supremum
is backed by samples beyond ``10 |d| size``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from meshmap import SURFACES, make_surface

TOL = 1e-9


def _random_rotation(seed: int) -> np.ndarray:
    q, _ = np.linalg.qr(np.random.default_rng(seed).normal(size=(3, 3)))
    return q * np.sign(np.linalg.det(q))


def _directions(seed: int = 5) -> np.ndarray:
    """Axes both ways, a steep downward direction and random ones of random length."""
    rng = np.random.default_rng(seed)
    fixed = np.concatenate([np.eye(3), -np.eye(3), [[0.1, -0.05, -1.0], [-0.3, 0.2, -2.0]]])
    rand = rng.normal(size=(10, 3)) * rng.uniform(0.2, 5.0, size=(10, 1))
    return np.concatenate([fixed, rand])


DIRECTIONS = _directions()

CASES = [
    pytest.param(kind, params, id=f"{kind}[{','.join(f'{k}={v:g}' for k, v in params.items())}]")
    for kind, cls in SURFACES.items()
    for params in cls.EXAMPLES
]


def _charts(shape):
    return [shape.chart(name) for name, why in shape.available_maps().items() if why is None]


def _grid(box, scale: float = 1.0, n: int = 160) -> np.ndarray:
    """An n x n grid over ``box`` widened ``scale`` times about its centre."""
    (u0, u1), (v0, v1) = box
    cu, cv, hu, hv = (u0 + u1) / 2, (v0 + v1) / 2, scale * (u1 - u0) / 2, scale * (v1 - v0) / 2
    u, v = np.meshgrid(np.linspace(cu - hu, cu + hu, n), np.linspace(cv - hv, cv + hv, n))
    return np.stack([u.ravel(), v.ravel()], axis=-1)


def _samples(shape, scale: float) -> np.ndarray:
    """Surface points from every available chart over its sample box widened ``scale`` times
    (finite, in-domain points only)."""
    out = []
    for chart in _charts(shape):
        uv = _grid(chart.sample_box(), scale)
        uv = uv[chart.contains(uv)]
        with np.errstate(all="ignore"):
            p = chart.evaluate(uv, jacobian=False)[0]
        out.append(p[np.all(np.isfinite(p), axis=-1)])
    return np.concatenate(out)


def _check_point(shape, d, sup, x):
    """(a): ``x`` is on the (covered part of the) surface and attains ``sup``."""
    assert x is not None and x.shape == (3,) and np.all(np.isfinite(x))
    scale = max(shape.size, float(np.linalg.norm(x)))
    assert abs(float(shape.implicit(x))) < TOL * scale
    assert abs(float(d @ x) - sup) <= TOL * max(np.linalg.norm(d), 1e-300) * scale
    if shape.name in ("cone", "hyperboloid-two-sheets"):  # the upper nappe / sheet
        assert x[2] >= -1e-12 * scale


@pytest.mark.parametrize("kind,params", CASES)
def test_local_support_point_and_bound(kind, params):
    shape = SURFACES[kind](**params)
    pts = np.concatenate([_samples(shape, 1.0), _samples(shape, 4.0)])
    assert len(pts) > 10_000
    for d in DIRECTIONS:
        sup, x = shape.support(d)
        if not math.isfinite(sup):
            assert sup == math.inf and x is None
            continue
        _check_point(shape, d, sup, x)
        scale = np.linalg.norm(d) * max(shape.size, float(np.linalg.norm(x)))
        top = float(np.max(pts @ d))
        assert top <= sup + TOL * scale, (d, sup, top)


@pytest.mark.parametrize("kind,params", CASES)
def test_unbounded_directions_escape(kind, params):
    """(c): an infinite supremum is backed by samples growing beyond ``10 |d| size``."""
    shape = SURFACES[kind](**params)
    far = None
    for d in DIRECTIONS:
        if shape.support(d)[0] != math.inf:
            continue
        if far is None:
            # conformal charts reach far points only at huge flat radii (the two-sheet
            # hyperboloid's conformal radius grows like r^kappa): widen the box up to 1e15
            # times; points that overflow are dropped, so some scales may be empty
            far = [p for p in (_samples(shape, 10.0**k) for k in range(0, 16, 3)) if len(p)]
        with np.errstate(over="ignore"):
            tops = [float(np.max(p @ d)) for p in far]
        assert max(tops) > 10 * np.linalg.norm(d) * shape.size, (d, tops)
        assert max(tops) > tops[0]


# Directions whose boundedness is known from the geometry (d, bounded?).
KNOWN = {
    "plane": [([0, 0, 1], True), ([0, 0, -3], True), ([1, 0, 0], False), ([0, 1, 1], False)],
    "cylinder": [([1, 0, 0], True), ([0.3, -2, 0], True), ([0, 0, 1], False),
                 ([1, 0, 1e-6], False)],
    "cone": [([0, 0, -1], True), ([0.1, 0.1, -1], True), ([0, 0, 1], False),
             ([1, 0, 0], False), ([3, 0, -1], False)],
    "sphere": [([1, 2, 3], True), ([0, 0, -1], True)],
    "ellipsoid": [([1, 2, 3], True), ([0, 0, -1], True)],
    "paraboloid": [([0, 0, -1], True), ([5, -3, -0.1], True), ([0, 0, 1], False),
                   ([1, 0, 0], False)],
    "torus": [([0, 0, 1], True), ([1, 1, 0], True)],
    "hyperboloid-one-sheet": [([0, 0, 1], False), ([1, 0, 0], False), ([0, 0, -1], False)],
    "hyperboloid-two-sheets": [([0, 0, -1], True), ([0, 0, 1], False), ([1, 0, 0], False),
                               ([1e3, 0, -1], False)],
    "hyperbolic-paraboloid": [([0, 0, 1], False), ([0, 0, -1], False), ([1, 0, 0], False)],
}


@pytest.mark.parametrize("kind,params", CASES)
def test_known_boundedness(kind, params):
    shape = SURFACES[kind](**params)
    for d, bounded in KNOWN[kind]:
        sup, x = shape.support(np.array(d, dtype=float))
        assert math.isfinite(sup) == bounded, (d, sup)
        if bounded:
            _check_point(shape, np.array(d, dtype=float), sup, x)


@pytest.mark.parametrize("kind,params", CASES)
def test_zero_direction(kind, params):
    shape = SURFACES[kind](**params)
    sup, x = shape.support(np.zeros(3))
    assert sup == 0.0
    np.testing.assert_array_equal(x, shape.default_center())


@pytest.mark.parametrize("kind,params", CASES)
def test_world_support_matches_local(kind, params):
    """(d): posed surface, ``sup = w . center + local sup`` and the point mapped to the world."""
    rot = _random_rotation(11)
    center = np.array([0.7, -2.1, 3.4])
    surf = make_surface(kind, params, rotation=rot, center=center)
    for w in DIRECTIONS:
        sup_w, xw = surf.support(w)
        sup_l, xl = surf.shape.support(rot.T @ w)
        if not math.isfinite(sup_l):
            assert sup_w == math.inf and xw is None
            continue
        scale = np.linalg.norm(w) * max(surf.size, float(np.linalg.norm(xl)), 4.0)
        assert abs(sup_w - (w @ center + sup_l)) <= TOL * scale
        assert abs(float(w @ xw) - sup_w) <= TOL * scale
        np.testing.assert_allclose(xw, rot @ xl + center, rtol=0, atol=TOL * scale)
        assert abs(float(surf.implicit(xw))) < TOL * max(surf.size, float(np.linalg.norm(xl)))


def test_coordinate_range_unit_cylinder():
    surf = make_surface("cylinder", {"a": 1.0})
    assert surf.coordinate_range(0) == (-1.0, 1.0)
    assert surf.coordinate_range(1) == (-1.0, 1.0)
    assert surf.coordinate_range(2) == (-math.inf, math.inf)


def test_coordinate_range_sphere():
    surf = make_surface("sphere", {"R": 38.1})
    for axis in range(3):
        lo, hi = surf.coordinate_range(axis)
        assert abs(lo + 38.1) <= 1e-12 and abs(hi - 38.1) <= 1e-12


def test_coordinate_range_posed():
    rot = _random_rotation(3)
    center = np.array([1.0, 2.0, -3.0])
    sphere = make_surface("sphere", {"R": 2.0}, rotation=rot, center=center)
    for axis in range(3):
        lo, hi = sphere.coordinate_range(axis)
        assert abs(lo - (center[axis] - 2.0)) <= 1e-12 and abs(hi - (center[axis] + 2.0)) <= 1e-12
    # a torus lying on its side: x spans the tube only, z the full outer diameter
    side = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])
    torus = make_surface("torus", {"c": 3.0, "a": 1.0}, rotation=side)
    np.testing.assert_allclose(torus.coordinate_range(0), (-1.0, 1.0), atol=1e-12)
    np.testing.assert_allclose(torus.coordinate_range(2), (-4.0, 4.0), atol=1e-12)
    # an upright cone: from its apex upwards only
    cone = make_surface("cone", {"a": 1.0}, center=[0.0, 0.0, 5.0])
    assert cone.coordinate_range(2) == (5.0, math.inf)
    with pytest.raises(ValueError):
        cone.coordinate_range(3)


def test_ties_nearest_default_center():
    # a line of maxima on the cylinder: the point at z = 0, nearest (1, 0, 0)
    cyl = SURFACES["cylinder"](a=1.0)
    sup, x = cyl.support(np.array([0.0, 1.0, 0.0]))
    assert sup == 1.0
    np.testing.assert_allclose(x, [0.0, 1.0, 0.0], atol=1e-15)
    # d_z within the relative tolerance counts as zero
    assert cyl.support(np.array([0.0, 1.0, 1e-14]))[0] == pytest.approx(1.0, abs=1e-12)
    # a circle of maxima on the torus: the point above +x
    torus = SURFACES["torus"](c=3.0, a=1.0)
    for sign in (1.0, -1.0):
        sup, x = torus.support(np.array([0.0, 0.0, 2.0 * sign]))
        assert sup == 2.0
        np.testing.assert_allclose(x, [3.0, 0.0, sign], atol=1e-15)
    # a whole generator ties on the cone: (a, 0, 1) itself lies on it
    cone = SURFACES["cone"](a=1.0)
    sup, x = cone.support(np.array([1.0, 0.0, -1.0]))
    assert sup == 0.0
    np.testing.assert_allclose(x, [1.0, 0.0, 1.0], atol=1e-15)
    # below it, the apex: sup of -z is 0 there
    sup, x = cone.support(np.array([0.0, 0.0, -1.0]))
    assert sup == 0.0
    np.testing.assert_array_equal(x, np.zeros(3))
    # the plane along z: the default centre
    sup, x = SURFACES["plane"]().support(np.array([0.0, 0.0, 1.0]))
    assert sup == 0.0
    np.testing.assert_array_equal(x, np.zeros(3))


def test_hyperboloid_two_sheets_closed_form_and_asymptote():
    hyp = SURFACES["hyperboloid-two-sheets"](a=1.0, b=2.0, c=1.5)
    # -z: the vertex, sup -c
    sup, x = hyp.support(np.array([0.0, 0.0, -1.0]))
    assert sup == pytest.approx(-1.5, abs=1e-15)
    np.testing.assert_allclose(x, [0.0, 0.0, 1.5], atol=1e-15)
    # normal to an asymptote (a d_x = c |d_z|): sup 0 approached, not attained
    sup, x = hyp.support(np.array([1.5, 0.0, -1.0]))
    assert sup == 0.0 and x is None
    # just inside: finite, slightly below 0, far out
    sup, x = hyp.support(np.array([1.49, 0.0, -1.0]))
    assert -0.2 < sup < 0.0
    _check_point(hyp, np.array([1.49, 0.0, -1.0]), sup, x)
    assert hyp.support(np.array([1.51, 0.0, -1.0]))[0] == math.inf


def test_paraboloid_closed_form():
    par = SURFACES["paraboloid"](a=1.0, b=2.0)
    d = np.array([2.0, -1.0, -0.5])
    sup, x = par.support(d)
    assert sup == pytest.approx((1.0 * 4.0 + 4.0 * 1.0) / (4 * 0.5), rel=1e-14)
    np.testing.assert_allclose(x, [2.0, -4.0, 8.0], rtol=1e-14)
