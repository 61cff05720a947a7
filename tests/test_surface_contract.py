"""One contract over every surface family, every parameter example and every map.

Tolerances (from the foundation issue): implicit equation 1e-12 relative to the size;
Jacobian against central differences 1e-7; inverse round trip 1e-10 (modulo periods); unit
normals orthogonal to the Jacobian columns; isometric maps keep dense polyline lengths to
1e-9 relative; conformal maps have sigma1/sigma2 - 1 < 1e-9; equiareal sigma1*sigma2 = 1.
"""

from __future__ import annotations

import numpy as np
import pytest

from meshmap import SURFACES, make_surface, singular_values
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


@pytest.mark.parametrize("kind,params,map_name", CASES)
def test_points_satisfy_implicit(kind, params, map_name):
    s = build(kind, params, map_name)
    pts = s.point(samples(s))
    assert np.all(np.isfinite(pts))
    assert np.max(np.abs(s.implicit(pts))) <= 1e-12 * s.size


@pytest.mark.parametrize("kind,params,map_name", CASES)
def test_jacobian_matches_central_differences(kind, params, map_name):
    s = build(kind, params, map_name)
    uv = samples(s, 200)
    jac = s.jacobian(uv)
    h = 1e-5 * max(1.0, np.max(np.abs(uv)))
    fd = np.stack(
        [(s.point(uv + h * e) - s.point(uv - h * e)) / (2 * h) for e in np.eye(2)], axis=-1
    )
    scale = np.maximum(1.0, np.linalg.norm(jac, axis=(-2, -1)))[:, None, None]
    assert np.max(np.abs(jac - fd) / scale) <= 1e-7


@pytest.mark.parametrize("kind,params,map_name", CASES)
def test_inverse_round_trip(kind, params, map_name):
    s = build(kind, params, map_name)
    uv = samples(s)
    back = s.inverse(s.point(uv))
    diff = s.domain().reduce(back - uv)
    assert np.max(np.abs(diff)) <= 1e-10 * max(1.0, np.max(np.abs(uv)))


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


@pytest.mark.parametrize("kind,params,map_name", CASES)
def test_declared_kind_holds(kind, params, map_name):
    s = build(kind, params, map_name)
    s1, s2 = singular_values(s.jacobian(samples(s, 2000)))
    if s.map_kind == "isometric":
        assert np.max(np.abs(s1 - 1)) < 1e-9 and np.max(np.abs(s2 - 1)) < 1e-9
        # a dense smooth polyline keeps its length
        (u0, u1), (v0, v1) = s.chart.sample_box()
        t = np.linspace(0, 1, 200_001)
        uv = np.stack([u0 + (u1 - u0) * t, v0 + (v1 - v0) * (0.5 + 0.5 * np.sin(7 * t))], -1)
        l2 = np.sum(np.linalg.norm(np.diff(uv, axis=0), axis=1))
        l3 = np.sum(np.linalg.norm(np.diff(s.point(uv), axis=0), axis=1))
        assert abs(l3 / l2 - 1) < 1e-9
    elif s.map_kind == "conformal":
        assert np.max(s1 / s2 - 1) < 1e-9
    elif s.map_kind == "equiareal":
        assert np.max(np.abs(s1 * s2 - 1)) < 1e-9
    else:
        assert s.map_kind == "none"
        # a map declared "none" must really distort: otherwise it should declare more
        assert np.max(s1 / s2 - 1) > 1e-6 or np.max(np.abs(s1 * s2 - 1)) > 1e-6


@pytest.mark.parametrize("kind,params,map_name", CASES)
def test_batched_shapes(kind, params, map_name):
    s = build(kind, params, map_name, posed=False)
    uv = samples(s, 12).reshape(3, 4, 2)
    p, n, jac = s.evaluate(uv)
    assert p.shape == (3, 4, 3) and n.shape == (3, 4, 3) and jac.shape == (3, 4, 3, 2)
    single = np.array([s.point(x) for x in uv.reshape(-1, 2)]).reshape(3, 4, 3)
    np.testing.assert_allclose(p, single, rtol=0, atol=1e-13 * s.size)
    assert s.point(uv[0, 0]).shape == (3,)
    assert s.inverse(p).shape == (3, 4, 2)


@pytest.mark.parametrize("posed", [True, False])
@pytest.mark.parametrize("kind,params,map_name", CASES)
def test_point_and_jacobian_agree_with_evaluate(kind, params, map_name, posed):
    s = build(kind, params, map_name, posed=posed)
    uv = samples(s, 50)
    p, _, jac = s.evaluate(uv)
    q, qjac = s.point_and_jacobian(uv)
    assert np.array_equal(p, q) and np.array_equal(jac, qjac)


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


@pytest.mark.parametrize("kind,params,map_name", [c for c in CASES if c.values[2] != "paper" and "paper" not in c.values[2]])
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
