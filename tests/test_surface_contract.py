"""One contract over every surface implementation: each analytic family, parameter example and
map from the registry, and piecewise-linear surfaces (triangulated grids built in the tests).

The contract (every implementation, :data:`CONTRACT`): Jacobians against central differences
1e-7 (within a triangle for a piecewise-linear chart), inverse round trip 1e-10 (modulo
periods), unit normals orthogonal to the Jacobian columns, each declared kind confirmed
numerically, batched shapes, the support function against dense samples, projection, the
surface document's round trip, re-charting. Analytic surfaces also: implicit equation 1e-12
relative to the size, normals along its gradient, world coefficients of eq. (1), closed-form
signed distances; isometric maps keep dense polyline lengths to 1e-9 relative.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pytest
from triangulated import triangulated_cylinder, triangulated_plane

from meshmap import SURFACES, Surface, make_surface, singular_values, surface_from_dict
from meshmap.numerics import tangent_frame


def _random_rotation(seed: int) -> np.ndarray:
    q, _ = np.linalg.qr(np.random.default_rng(seed).normal(size=(3, 3)))
    return q * np.sign(np.linalg.det(q))


CASES = []
for kind, shape_cls in SURFACES.items():
    for i, params in enumerate(shape_cls.EXAMPLES):
        shape = shape_cls(**params)
        for map_name, reason in shape.available_maps().items():
            if reason is None:
                label = f"{kind}[{','.join(f'{k}={v:g}' for k, v in params.items())}]-{map_name}"
                CASES.append(pytest.param(kind, params, map_name, id=label))


def build(kind, params, map_name, posed=True, seed=0):
    rotation = _random_rotation(seed + 7) if posed else None
    center = np.array([0.3, -1.2, 2.5]) if posed else None
    return make_surface(kind, params, map=map_name, rotation=rotation, center=center)


def samples(surface, n=400, seed=1):
    rng = np.random.default_rng(seed)
    (u0, u1), (v0, v1) = surface.chart.sample_box()
    return np.stack([rng.uniform(u0, u1, n), rng.uniform(v0, v1, n)], axis=-1)


# --- the contract, over every implementation ---------------------------------------------
@dataclass
class Implementation:
    """A surface under test and how to draw flat samples where the contract applies: inside
    the domain, clear of singular points, and (piecewise linear) clear of the triangles'
    edges by ``edge_clearance`` so that finite differences stay inside one triangle."""

    make: Callable[[], Surface]
    draw: Callable[[Surface, int, int], np.ndarray]
    edge_clearance: float = 0.0


def _analytic(kind, params, map_name):
    return Implementation(lambda: build(kind, params, map_name),
                          lambda s, n, seed: samples(s, n, seed))


def _inside_triangles(surface, n, seed):
    """Flat points inside random triangles, barycentric coordinates at least 0.1."""
    rng = np.random.default_rng(seed)
    face = rng.integers(len(surface.faces), size=n)
    w = rng.dirichlet([4.0, 4.0, 4.0], size=n)
    w = 0.1 + 0.7 * w  # every weight in [0.1, 0.8], sum 1
    return np.einsum("nk,nkj->nj", w, surface.uv[surface.faces[face]])


CONTRACT = [pytest.param(_analytic(*c.values), id=c.id) for c in CASES] + [
    pytest.param(Implementation(triangulated_plane, _inside_triangles, 1e-3), id="plane-grid"),
    pytest.param(Implementation(triangulated_cylinder, _inside_triangles, 1e-3),
                 id="cylinder-grid"),
]


@pytest.mark.parametrize("impl", CONTRACT)
def test_contract_jacobian_matches_central_differences(impl):
    s = impl.make()
    uv = impl.draw(s, 200, 1)
    jac = s.jacobian(uv)
    h = 1e-5 * max(1.0, np.max(np.abs(uv)))
    if impl.edge_clearance:
        h = 1e-6  # well inside the triangle
    fd = np.stack(
        [(s.point(uv + h * e) - s.point(uv - h * e)) / (2 * h) for e in np.eye(2)], axis=-1
    )
    scale = np.maximum(1.0, np.linalg.norm(jac, axis=(-2, -1)))[:, None, None]
    assert np.max(np.abs(jac - fd) / scale) <= 1e-7


@pytest.mark.parametrize("impl", CONTRACT)
def test_contract_inverse_round_trip(impl):
    s = impl.make()
    uv = impl.draw(s, 400, 1)
    back = s.inverse(s.point(uv))
    diff = s.domain().reduce(back - uv)
    assert np.max(np.abs(diff)) <= 1e-10 * max(1.0, np.max(np.abs(uv)))
    assert np.all(s.contains(uv))


@pytest.mark.parametrize("impl", CONTRACT)
def test_contract_normals_unit_and_orthogonal(impl):
    s = impl.make()
    p, n, jac = s.evaluate(impl.draw(s, 400, 1))
    assert np.all(np.isfinite(p))
    assert np.max(np.abs(np.linalg.norm(n, axis=-1) - 1)) <= 1e-12
    for k in range(2):
        col = jac[..., k]
        assert np.max(np.abs(np.sum(n * col, -1)) / np.linalg.norm(col, axis=-1)) <= 1e-12


@pytest.mark.parametrize("impl", CONTRACT)
def test_contract_declared_kind_holds(impl):
    s = impl.make()
    s1, s2 = singular_values(s.jacobian(impl.draw(s, 2000, 2)))
    if s.map_kind == "isometric":
        assert np.max(np.abs(s1 - 1)) < 1e-9 and np.max(np.abs(s2 - 1)) < 1e-9
    elif s.map_kind == "conformal":
        assert np.max(s1 / s2 - 1) < 1e-9
    elif s.map_kind == "equiareal":
        assert np.max(np.abs(s1 * s2 - 1)) < 1e-9
    else:
        assert s.map_kind == "none"
        # a map declared "none" must really distort: otherwise it should declare more
        assert np.max(s1 / s2 - 1) > 1e-6 or np.max(np.abs(s1 * s2 - 1)) > 1e-6


@pytest.mark.parametrize("impl", CONTRACT)
def test_contract_batched_shapes_and_one_pass_agree(impl):
    s = impl.make()
    uv = impl.draw(s, 12, 3).reshape(3, 4, 2)
    p, n, jac = s.evaluate(uv)
    assert p.shape == (3, 4, 3) and n.shape == (3, 4, 3) and jac.shape == (3, 4, 3, 2)
    single = np.array([s.point(x) for x in uv.reshape(-1, 2)]).reshape(3, 4, 3)
    np.testing.assert_allclose(p, single, rtol=0, atol=1e-13 * s.size)
    assert s.point(uv[0, 0]).shape == (3,)
    assert s.inverse(p).shape == (3, 4, 2)
    q, qjac = s.point_and_jacobian(uv)
    assert np.array_equal(p, q) and np.array_equal(jac, qjac)
    assert np.array_equal(s.point(uv), p) and np.array_equal(s.jacobian(uv), jac)


@pytest.mark.parametrize("impl", CONTRACT)
def test_contract_support_bounds_the_surface(impl):
    """No sample lies beyond the support value, and the support point is on the surface and
    attains it."""
    s = impl.make()
    pts = s.point(impl.draw(s, 4000, 4))
    rng = np.random.default_rng(6)
    for d in rng.normal(size=(8, 3)):
        sup, at = s.support(d)
        assert np.max(pts @ d) <= sup + 1e-9 * s.size * np.linalg.norm(d)
        if at is not None:
            assert abs(at @ d - sup) <= 1e-9 * s.size * np.linalg.norm(d)
            assert s.project(at)[1] <= 1e-9 * s.size
    lo, hi = s.coordinate_range(2)
    assert lo <= np.min(pts[:, 2]) + 1e-9 * s.size and np.max(pts[:, 2]) <= hi + 1e-9 * s.size


@pytest.mark.parametrize("impl", CONTRACT)
def test_contract_project_is_a_nearest_point(impl):
    s = impl.make()
    uv = impl.draw(s, 200, 5)
    p, n, _ = s.evaluate(uv)
    foot, dist = s.project(p)
    np.testing.assert_allclose(foot, p, rtol=0, atol=1e-9 * s.size)
    assert np.max(dist) <= 1e-9 * s.size
    off = p + 1e-3 * s.size * n  # a little off the surface, along the normal
    foot, dist = s.project(off)
    assert np.max(np.abs(dist - 1e-3 * s.size)) <= 1e-6 * s.size
    np.testing.assert_allclose(foot, p, rtol=0, atol=1e-6 * s.size)


@pytest.mark.parametrize("impl", CONTRACT)
def test_contract_document_round_trip(impl):
    """to_dict, JSON and from_dict give the same surface: the same points, bit for bit."""
    import json

    s = impl.make()
    doc = json.loads(json.dumps(s.to_dict()))
    again = surface_from_dict(doc)
    assert type(again) is type(s) and again.to_dict() == doc
    assert (again.map_name, again.map_kind, again.smooth) == (s.map_name, s.map_kind, s.smooth)
    uv = impl.draw(s, 100, 7)
    assert np.array_equal(again.point(uv), s.point(uv))
    assert np.array_equal(again.chart_center, s.chart_center)


@pytest.mark.parametrize("impl", CONTRACT)
def test_contract_maps_and_rechart(impl):
    s = impl.make()
    options = {m.name: m for m in s.maps()}
    assert s.map_name in options and options[s.map_name].kind == s.map_kind
    for name, option in options.items():
        other = s.with_chart(name)
        assert other.map_name == name and other.map_kind == option.kind
        assert other.size == s.size
    assert isinstance(s.label, str) and s.label
    assert s.singular_points().shape[1:] == (3,)


def test_a_triangulated_surface_says_it_is_not_smooth():
    assert triangulated_cylinder().smooth is False
    assert make_surface("cylinder", {"a": 1.0}).smooth is True


# --- analytic surfaces -------------------------------------------------------------------
@pytest.mark.parametrize(
    "kind,params,map_name", [c for c in CASES if build(*c.values).map_kind == "isometric"])
def test_isometric_maps_keep_polyline_lengths(kind, params, map_name):
    s = build(kind, params, map_name)
    (u0, u1), (v0, v1) = s.chart.sample_box()
    t = np.linspace(0, 1, 200_001)
    uv = np.stack([u0 + (u1 - u0) * t, v0 + (v1 - v0) * (0.5 + 0.5 * np.sin(7 * t))], -1)
    l2 = np.sum(np.linalg.norm(np.diff(uv, axis=0), axis=1))
    l3 = np.sum(np.linalg.norm(np.diff(s.point(uv), axis=0), axis=1))
    assert abs(l3 / l2 - 1) < 1e-9


@pytest.mark.parametrize("kind,params,map_name", CASES)
def test_points_satisfy_implicit(kind, params, map_name):
    s = build(kind, params, map_name)
    pts = s.point(samples(s))
    assert np.all(np.isfinite(pts))
    assert np.max(np.abs(s.implicit(pts))) <= 1e-12 * s.size


@pytest.mark.parametrize("kind,params,map_name", CASES)
def test_normals_unit_orthogonal_outward(kind, params, map_name):
    s = build(kind, params, map_name)
    uv = samples(s)
    p, n, jac = s.evaluate(uv)
    assert np.max(np.abs(np.linalg.norm(n, axis=-1) - 1)) <= 1e-12
    for k in range(2):
        col = jac[..., k]
        assert np.max(np.abs(np.sum(n * col, -1)) / np.linalg.norm(col, axis=-1)) <= 1e-12
    # oriented along the implicit gradient, the same way for every map of a surface
    assert np.all(np.sum(n * s.implicit_gradient(p), -1) > 0)


def test_surfaces_are_immutable():
    """A surface cannot be moved or re-charted in place: another pose is another surface."""
    import dataclasses

    s = make_surface("sphere", {"R": 1.0})
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.center = np.array([0.0, 0.0, 5.0])
    with pytest.raises(ValueError, match="read-only"):
        s.center[2] = 5.0
    moved = make_surface("sphere", {"R": 1.0}, center=[0.0, 0.0, 5.0])
    uv = np.array([[0.1, 0.2]])
    assert np.allclose(moved.point(uv), s.point(uv) + [0.0, 0.0, 5.0], rtol=0, atol=1e-15)


@pytest.mark.parametrize("kind,params,map_name", [c for c in CASES if "paper" not in c.values[2]])
def test_chart_centre_moves(kind, params, map_name):
    """--center puts flat (0, 0) at the projection of the given point."""
    base = build(kind, params, map_name, posed=False)
    uv = samples(base, 5, seed=3)[2]
    target = base.point(uv) + 1e-3 * base.size * base.normal(uv)  # a little off the surface
    moved = make_surface(kind, params, map=map_name, chart_center=target)
    near, _ = moved.project(target)
    np.testing.assert_allclose(moved.point([0.0, 0.0]), near, atol=1e-9 * base.size)


def test_tangent_frame_is_right_handed():
    rng = np.random.default_rng(4)
    for n in [np.array([0, 0, 1.0]), np.array([0, 0, -1.0]), *rng.normal(size=(20, 3))]:
        f = tangent_frame(n)
        np.testing.assert_allclose(f.T @ f, np.eye(3), atol=1e-14)
        assert np.linalg.det(f) > 0
        np.testing.assert_allclose(f[:, 2], n / np.linalg.norm(n), atol=1e-14)


@pytest.mark.parametrize("kind,params,map_name", [c for c in CASES if "paper" not in c.values[2]])
def test_inverse_round_trip_from_a_moved_centre(kind, params, map_name):
    """Seams and wrapping follow the chart centre (not only the default one)."""
    base = build(kind, params, map_name, posed=True)
    centre = base.point(samples(base, 3, seed=9)[1])
    s = make_surface(kind, params, map=map_name, chart_center=centre,
                     rotation=base.rotation, center=base.center)
    uv = samples(s)
    back = s.inverse(s.point(uv))
    diff = s.domain().reduce(back - uv)
    assert np.max(np.abs(diff)) <= 1e-10 * max(1.0, np.max(np.abs(uv)))
    assert np.all(s.contains(uv))  # the sample box lies in the domain


@pytest.mark.parametrize("kind,params,map_name", CASES)
def test_sample_box_inside_domain(kind, params, map_name):
    s = build(kind, params, map_name, posed=False)
    assert np.all(s.contains(samples(s, 2000)))


QUADRIC_CASES = [c for c in CASES if c.values[0] != "torus"]


@pytest.mark.parametrize("kind,params,map_name", QUADRIC_CASES)
def test_world_coefficients_of_eq1_vanish_on_the_surface(kind, params, map_name):
    """A..J of Ax^2+By^2+Cz^2+2Dxy+2Exz+2Fyz+2Gx+2Hy+2Iz+2J = 0 in world coordinates."""
    s = build(kind, params, map_name)
    A, B, C, D, E, F, G, H, I, J = s.coefficients()
    x, y, z = s.point(samples(s)).T
    f = A*x*x + B*y*y + C*z*z + 2*D*x*y + 2*E*x*z + 2*F*y*z + 2*G*x + 2*H*y + 2*I*z + 2*J
    scale = 1 + np.abs(x) + np.abs(y) + np.abs(z)
    assert np.max(np.abs(f) / scale**2) < 1e-12


def test_torus_has_no_quadric_coefficients():
    assert make_surface("torus", {"c": 3, "a": 1}).coefficients() is None


SHAPE_CASES = [
    pytest.param(kind, params, id=f"{kind}[{','.join(f'{k}={v:g}' for k, v in params.items())}]")
    for kind, cls in SURFACES.items() for params in cls.EXAMPLES
]


@pytest.mark.parametrize("kind,params", SHAPE_CASES)
def test_signed_distance_agrees_with_nearest_and_gradient(kind, params):
    """Closed-form overrides of Shape.signed_distance match the general definition."""
    from meshmap.analytic import Shape

    shape = SURFACES[kind](**params)
    rng = np.random.default_rng(5)
    p = rng.normal(size=(300, 3)) * shape.size
    r, foot, n = shape.signed_distance(p)
    r0, foot0, n0 = Shape.signed_distance(shape, p)
    assert np.max(np.abs(r - r0)) <= 1e-9 * shape.size
    assert np.max(np.abs(foot - foot0)) <= 1e-9 * shape.size
    assert np.max(np.abs(n - n0)) <= 1e-9
    assert np.all(np.sign(r) == np.sign(shape.implicit(p)))
