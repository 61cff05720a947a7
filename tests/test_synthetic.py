"""Synthetic clouds (meshmap.fitting.synthetic): on the truth, in the patch, uniform by area."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from meshmap.fitting.rules import RULES
from meshmap.fitting.synthetic import Cloud, random_rotation, sample_cloud

#: One non-circular parameter set per family.
PARAMS = {
    "plane": {},
    "sphere": {"R": 2.5},
    "ellipsoid": {"a": 3.0, "b": 2.0, "c": 1.0},
    "cylinder": {"a": 1.0, "b": 2.0},
    "cone": {"a": 0.5, "b": 1.2},
    "paraboloid": {"a": 1.0, "b": 2.0},
    "hyperbolic-paraboloid": {"a": 1.0, "b": 2.0},
    "hyperboloid-one-sheet": {"a": 1.0, "b": 2.0, "c": 0.5},
    "hyperboloid-two-sheets": {"a": 1.0, "b": 2.0, "c": 0.5},
    "torus": {"c": 3.0, "a": 1.0},
}
#: Families meshmap may not know yet: checked against their closed-form equations.
NEW = ("hyperbolic-paraboloid", "hyperboloid-one-sheet", "hyperboloid-two-sheets")


def closed_form(kind: str, p: dict, q: np.ndarray) -> np.ndarray:
    """The standard-form equation, left side minus right side (zero on the surface)."""
    x, y, z = q[:, 0], q[:, 1], q[:, 2]
    if kind == "hyperbolic-paraboloid":
        return x**2 / p["a"] ** 2 - y**2 / p["b"] ** 2 - z
    e = x**2 / p["a"] ** 2 + y**2 / p["b"] ** 2 - z**2 / p["c"] ** 2
    return e - 1 if kind == "hyperboloid-one-sheet" else e + 1


def test_families_are_the_ones_asked_for():
    assert set(RULES) == set(PARAMS)


@pytest.mark.parametrize("kind", sorted(PARAMS))
def test_noise_free_points_lie_on_the_truth(kind):
    c = sample_cloud(kind, PARAMS[kind], 3000, rotation="random", center=[1.0, -2.0, 0.5], seed=3)
    assert c.points.shape == (3000, 3) and c.inlier.all()
    assert np.allclose(c.rotation @ c.rotation.T, np.eye(3)) and np.linalg.det(c.rotation) > 0
    if kind in NEW:
        assert np.abs(closed_form(kind, c.params, c.local())).max() < 1e-9
    else:
        dist = np.abs(c.surface().implicit(c.points))  # the implicit is a scaled distance
        assert dist.max() < 1e-9 * c.scale
    if kind == "hyperboloid-two-sheets":
        assert (c.local()[:, 2] > 0).all()  # the upper sheet by default


@pytest.mark.parametrize("kind", sorted(PARAMS))
def test_scale_is_the_shape_size(kind):
    c = sample_cloud(kind, PARAMS[kind], 10)
    if kind in NEW:
        assert c.scale > 0
    else:
        assert c.scale == pytest.approx(c.surface().size)


# --- uniform by area: sample means against a fine triangle mesh of the patch ---------------
def _param(kind, p, s, t):
    """The default patch of each family as a map of (s, t) in [0, 1]^2, for the mesh."""
    tt = 2 * math.pi * t
    if kind == "plane":
        return s * np.cos(tt), s * np.sin(tt), 0 * s
    if kind in ("sphere", "ellipsoid"):
        a, b, c = (p["R"],) * 3 if kind == "sphere" else (p["a"], p["b"], p["c"])
        th = math.pi * s
        return a * np.sin(th) * np.cos(tt), b * np.sin(th) * np.sin(tt), c * np.cos(th)
    if kind == "cylinder":
        z = 2 * max(p["a"], p["b"]) * (s - 0.5)
        return p["a"] * np.cos(tt), p["b"] * np.sin(tt), z
    if kind == "cone":
        z = 0.3 + s
        return p["a"] * z * np.cos(tt), p["b"] * z * np.sin(tt), z
    if kind in ("paraboloid", "hyperbolic-paraboloid"):
        x, y = p["a"] * s * np.cos(tt), p["b"] * s * np.sin(tt)
        sign = 1 if kind == "paraboloid" else -1
        return x, y, x**2 / p["a"] ** 2 + sign * y**2 / p["b"] ** 2
    if kind == "hyperboloid-one-sheet":
        z = 4 * p["c"] * (s - 0.5)
        q = np.sqrt(1 + z**2 / p["c"] ** 2)
        return p["a"] * q * np.cos(tt), p["b"] * q * np.sin(tt), z
    if kind == "hyperboloid-two-sheets":
        r = math.sqrt(8) * s  # z from c to 3c
        return p["a"] * r * np.cos(tt), p["b"] * r * np.sin(tt), p["c"] * np.sqrt(1 + r * r)
    if kind == "torus":
        v = 2 * math.pi * s
        rho = p["c"] + p["a"] * np.cos(v)
        return rho * np.cos(tt), rho * np.sin(tt), p["a"] * np.sin(v)
    raise AssertionError(kind)


def _mesh_means(kind, p, functions, m=200):
    """Area-weighted means over the patch, from the triangles of an m x m grid."""
    s, t = np.meshgrid(np.linspace(0, 1, m + 1), np.linspace(0, 1, m + 1), indexing="ij")
    P = np.stack(_param(kind, p, s, t), axis=-1)
    a, b, c, d = P[:-1, :-1], P[1:, :-1], P[1:, 1:], P[:-1, 1:]
    tris = [(a, b, c), (a, c, d)]
    area = [0.5 * np.linalg.norm(np.cross(q - o, r - o), axis=-1) for o, q, r in tris]
    cent = [(o + q + r) / 3 for o, q, r in tris]
    total = sum(x.sum() for x in area)
    return [sum((w * f(g)).sum() for w, g in zip(area, cent)) / total for f in functions]


FUNCS = [lambda q: q[..., 0] ** 2, lambda q: q[..., 1] ** 2, lambda q: q[..., 2],
         lambda q: q[..., 2] ** 2, lambda q: q[..., 0] * q[..., 2] ** 2]


@pytest.mark.parametrize("kind", sorted(PARAMS))
def test_uniform_by_area(kind):
    p = PARAMS[kind]
    c = sample_cloud(kind, p, 100_000, seed=11)
    q = c.points
    expected = _mesh_means(kind, p, FUNCS)
    for f, want in zip(FUNCS, expected):
        v = f(q)
        se = v.std() / math.sqrt(len(v))
        # 5 standard errors of the sample mean, plus the mesh's own (second order) error
        assert abs(v.mean() - want) < 5 * se + 1e-4 * c.scale**2, (kind, v.mean(), want)


def test_full_sphere_height_is_uniform():
    # Archimedes: on a whole sphere z is uniform in [-R, R]
    c = sample_cloud("sphere", {"R": 2.0}, 50_000, seed=5)
    assert stats.kstest(c.points[:, 2] / 2.0, stats.uniform(loc=-1, scale=2).cdf).pvalue > 1e-3
    # and on a cap of half-width 60 degrees, z is uniform in [R cos 60, R]
    c = sample_cloud("sphere", {"R": 2.0}, 50_000, coverage=60, seed=6)
    assert stats.kstest(c.points[:, 2] / 2.0, stats.uniform(loc=0.5, scale=0.5).cdf).pvalue > 1e-3


def test_torus_tube_angle_follows_the_area_element():
    c, a = 3.0, 1.0
    q = sample_cloud("torus", {"c": c, "a": a}, 50_000, seed=7).points
    v = np.arctan2(q[:, 2], np.hypot(q[:, 0], q[:, 1]) - c)

    def cdf(x):  # density (c + a cos v) / (2 pi c) on (-pi, pi]
        return (c * (x + math.pi) + a * np.sin(x)) / (2 * math.pi * c)

    assert stats.kstest(v, cdf).pvalue > 1e-3


# --- coverage ---------------------------------------------------------------------------
def test_sphere_and_ellipsoid_caps():
    d = np.array([1.0, 1.0, 0.0]) / math.sqrt(2)
    c = sample_cloud("sphere", {"R": 2.0}, 20_000, coverage=30, cap_direction=d, seed=1)
    ang = np.degrees(np.arccos(np.clip(c.points @ d / 2.0, -1, 1)))
    assert ang.max() <= 30 + 1e-9 and ang.max() > 29.5
    axes = np.array([3.0, 2.0, 1.0])
    e = sample_cloud("ellipsoid", dict(zip("abc", axes)), 20_000, coverage=45, seed=2)
    u = e.points / axes  # the parametric sphere
    ang = np.degrees(np.arccos(np.clip(u[:, 2], -1, 1)))
    assert ang.max() <= 45 + 1e-9 and ang.max() > 44.5


def test_cylinder_half_and_length():
    c = sample_cloud("cylinder", {"a": 1.0}, 20_000, coverage=180, length=5.0, seed=1)
    q = c.points
    assert q[:, 0].min() >= -1e-12 and np.abs(q[:, 1]).max() > 0.999  # the x >= 0 half
    assert np.abs(q[:, 2]).max() <= 2.5 and np.abs(q[:, 2]).max() > 2.49
    c = sample_cloud("cylinder", {"a": 1.0}, 20_000, coverage=90, azimuth=90, seed=1)
    ang = np.degrees(np.arctan2(c.points[:, 1], c.points[:, 0]))
    assert ang.min() >= 45 - 1e-9 and ang.max() <= 135 + 1e-9
    assert np.abs(c.points[:, 2]).max() <= 1.0  # default length 2 max(a, b)


def test_cone_paraboloid_hyperboloid_torus_windows():
    q = sample_cloud("cone", {"a": 0.5}, 5000, coverage=120, z_range=(0.5, 2.0), seed=1).points
    assert q[:, 2].min() >= 0.5 and q[:, 2].max() <= 2.0
    assert np.degrees(np.abs(np.arctan2(q[:, 1], q[:, 0]))).max() <= 60 + 1e-9
    q = sample_cloud("paraboloid", {"a": 1.0, "b": 2.0}, 5000, extent=0.7, seed=1).points
    assert (q[:, 0] ** 2 + q[:, 1] ** 2 / 4).max() <= 0.49 + 1e-12
    q = sample_cloud("hyperboloid-one-sheet", {"a": 1.0, "c": 2.0}, 5000, z_range=(0, 1),
                     seed=1).points
    assert q[:, 2].min() >= 0 and q[:, 2].max() <= 1
    two = sample_cloud("hyperboloid-two-sheets", {"a": 1.0, "c": 0.5}, 20_000, both_sheets=True,
                       z_range=(0.5, 1.0), seed=1)
    z = two.points[:, 2]
    assert np.abs(z).min() >= 0.5 - 1e-12 and np.abs(z).max() <= 1.0 + 1e-12
    assert abs(np.mean(z > 0) - 0.5) < 0.02
    assert np.abs(closed_form("hyperboloid-two-sheets", two.params, two.points)).max() < 1e-9
    q = sample_cloud("torus", {"c": 3.0, "a": 1.0}, 5000, coverage=90, seed=1).points
    assert np.degrees(np.abs(np.arctan2(q[:, 1], q[:, 0]))).max() <= 45 + 1e-9


# --- counts, noise, outliers, determinism -----------------------------------------------
@pytest.mark.parametrize("n, frac", [(1, 0.0), (7, 0.3), (1000, 0.02), (12345, 0.1)])
def test_counts_and_inlier_fraction_are_exact(n, frac):
    c = sample_cloud("cylinder", {"a": 2.0}, n, outliers=frac, noise=0.01, seed=4)
    assert c.points.shape == (n, 3) and c.inlier.shape == (n,)
    assert c.n_inliers == n - round(frac * n)


def test_outliers_fill_the_enlarged_box_and_are_shuffled():
    c = sample_cloud("sphere", {"R": 1.0}, 20_000, outliers=0.1, coverage=90, seed=8,
                     center=[10.0, 0.0, 0.0])
    inl, out = c.points[c.inlier], c.points[~c.inlier]
    lo, hi = inl.min(axis=0), inl.max(axis=0)
    pad = 0.2 * (hi - lo)
    assert (out >= lo - pad).all() and (out <= hi + pad).all()
    assert (out < lo).any() and (out > hi).any()  # the box really is enlarged
    assert not c.inlier[: c.n_inliers].all()  # outliers are mixed in, not appended


def test_noise_is_relative_to_the_scale():
    c = sample_cloud("sphere", {"R": 4.0}, 50_000, noise=0.005, seed=9)
    assert c.scale == 4.0 and c.sigma == pytest.approx(0.02)
    radial = np.linalg.norm(c.points, axis=1) - 4.0  # the normal component of the noise
    assert radial.std() == pytest.approx(0.02, rel=0.02)
    assert abs(radial.mean()) < 1e-3


def test_deterministic_for_a_seed():
    kw = {"noise": 0.01, "outliers": 0.05, "rotation": "random", "seed": 123}
    a = sample_cloud("torus", {"c": 2.0, "a": 0.5}, 2000, **kw)
    b = sample_cloud("torus", {"c": 2.0, "a": 0.5}, 2000, **kw)
    assert np.array_equal(a.points, b.points) and np.array_equal(a.inlier, b.inlier)
    assert np.array_equal(a.rotation, b.rotation)
    other = sample_cloud("torus", {"c": 2.0, "a": 0.5}, 2000, **{**kw, "seed": 124})
    assert not np.array_equal(a.points, other.points)


def test_pose_and_truth():
    r = random_rotation(np.random.default_rng(1))
    c = sample_cloud("cone", {"a": 0.7}, 100, rotation=r, center=[1, 2, 3])
    assert isinstance(c, Cloud) and c.params == {"a": 0.7, "b": 0.7}
    assert np.array_equal(c.rotation, r) and np.array_equal(c.center, [1.0, 2.0, 3.0])
    assert np.allclose(c.axis, r[:, 2])
    s = c.surface()
    assert np.allclose(s.rotation, r) and np.allclose(s.center, [1, 2, 3])
    assert c.region["coverage"] == 360 and c.region["z_range"] == (0.3, 1.3)


def test_random_rotation_is_proper_and_spread():
    rng = np.random.default_rng(0)
    rs = np.array([random_rotation(rng) for _ in range(2000)])
    assert np.allclose(np.einsum("kij,kil->kjl", rs, rs), np.eye(3), atol=1e-12)
    assert np.allclose(np.linalg.det(rs), 1.0)
    assert np.abs(rs.mean(axis=0)).max() < 0.05  # Haar measure: E[R] = 0


@pytest.mark.parametrize("call, err", [
    (lambda: sample_cloud("klein-bottle", {}, 10), ValueError),
    (lambda: sample_cloud("sphere", {}, 10), ValueError),
    (lambda: sample_cloud("sphere", {"R": -1}, 10), ValueError),
    (lambda: sample_cloud("sphere", {"R": 1, "a": 2}, 10), ValueError),
    (lambda: sample_cloud("sphere", {"R": 1}, 10, coverage=200), ValueError),
    (lambda: sample_cloud("sphere", {"R": 1}, 10, length=2), TypeError),
    (lambda: sample_cloud("torus", {"c": 1, "a": 2}, 10), ValueError),
    (lambda: sample_cloud("cylinder", {"a": 1}, 10, outliers=1.0), ValueError),
    (lambda: sample_cloud("cylinder", {"a": 1}, 10, rotation=np.diag([1, 1, -1])), ValueError),
    (lambda: sample_cloud("hyperboloid-two-sheets", {"a": 1, "c": 1}, 10, z_range=(0, 2)),
     ValueError),
])
def test_bad_requests_raise(call, err):
    with pytest.raises(err):
        call()
