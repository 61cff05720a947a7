"""``meshmap fit`` says when the data cannot tell the fitted family from a rival, and why.

The figures of each "why" are checked against computations that share no code with
:mod:`meshmap.fitting.ambiguity`: the distance between a sphere and a cylinder through two
circles in closed form, the vertical gap between a sphere and a paraboloid over a cap, the
normals of a sphere from its centre.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from meshmap.cli.main import main
from meshmap.fitting import fit, sample_cloud
from meshmap.fitting.ambiguity import (
    CAP_DEGREES,
    MATERIAL_SIGMAS,
    generalises,
    levels,
    normal_span,
    separation,
    surface_gap,
)
from meshmap.fitting.families import Model
from meshmap.fitting.rules import FAMILY_NAMES, RULES
from meshmap.fitting.synthetic import random_rotation

#: Two rings of a hole: radius A, at heights +-H (the vertices of a CAD cylinder's side).
A, H, SECTIONS = 5.0, 10.0, 48


def rings(heights, sections=SECTIONS, radius=A, arc=2 * np.pi, seed=3):
    """Vertices of a tessellated cylinder (or an arc of it): ``sections`` points on a circle
    of ``radius`` at each height, in a random pose."""
    t = np.linspace(0.0, arc, sections, endpoint=arc < 2 * np.pi)
    local = np.array([[radius * np.cos(s), radius * np.sin(s), z] for z in heights for s in t])
    rot = random_rotation(seed)
    return local @ rot.T + np.array([12.0, -7.0, 30.0])


def small_cap(seed):
    """A sphere cap 10 degrees across (half-width 5), R = 50, noise 0.02 per coordinate."""
    return sample_cloud("sphere", {"R": 50.0}, 5000, coverage=5, noise=0.0004, seed=seed,
                        rotation="random", center=(3.0, 1.0, -2.0))


def test_the_vertices_of_a_hole_lie_on_two_circles():
    pts = rings([-H, H])
    result = fit(pts)
    amb = result.ambiguity
    assert amb is not None
    assert amb.reason == "circles" and amb.figures["levels"] == 2
    assert "2 circles" in amb.why
    assert {"sphere", "circular cylinder"} <= set(amb.between)
    assert amb.between[0] == result.family
    # the sphere through both circles has R = sqrt(A^2 + H^2) and passes through every vertex
    assert result.family == "sphere"
    assert result.params["R"] == pytest.approx(np.hypot(A, H), rel=1e-9)
    # the rival named first is the cylinder of the hole, through every vertex as well
    rival = amb.rival
    assert amb.between[1] == rival.family.label == "circular cylinder"
    assert rival.params["a"] == pytest.approx(A, rel=1e-9)
    axis = rival.rotation[:, 2]
    d = pts - rival.center
    radial = np.linalg.norm(d - np.outer(d @ axis, axis), axis=1)
    assert np.max(np.abs(radial - A)) < 1e-9
    assert amb.figures["gap"] < 1e-9
    # between the circles the two are farthest apart at the sphere's equator: R - A
    assert amb.figures["gap_between"] == pytest.approx(np.hypot(A, H) - A, rel=1e-6)
    assert f"{np.hypot(A, H) - A:.2g}" in amb.why
    assert amb.figures["separates_at"] == 1.0


def test_a_coarse_cad_cylinder_read_from_its_vertices():
    trimesh = pytest.importorskip("trimesh")
    mesh = trimesh.creation.cylinder(radius=A, height=2 * H, sections=32)
    result = fit(mesh.vertices.astype(np.float32))  # as an STL stores them
    amb = result.ambiguity
    assert amb is not None and amb.reason == "circles"
    assert amb.figures["levels"] == 2 and "2 circles" in amb.why
    assert "circular cylinder" in amb.between


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_a_small_cap_does_not_tell_a_sphere_from_a_paraboloid(seed):
    cloud = small_cap(seed)
    result = fit(cloud.points)
    amb = result.ambiguity
    assert amb is not None and amb.reason == "cap"
    assert amb.between[:2] == ["sphere", "circular paraboloid"]
    assert "10-degree cap" in amb.why and "less than the noise" in amb.why
    f = amb.figures
    # the span of the normals: the fitted sphere's, from its centre through each point
    c, R = result.surface.center, result.params["R"]
    inl = cloud.points[result.inliers]
    n = (inl - c) / np.linalg.norm(inl - c, axis=1)[:, None]
    m = n[np.random.default_rng(0).choice(len(n), 2000, replace=False)]
    span = np.degrees(np.arccos(np.clip(m @ m.T, -1, 1)).max())  # the widest pair
    assert abs(f["span_degrees"] - span) < 0.5  # the figure's subsample is 1000 points
    assert abs(span - 10.0) < 0.5  # and the cap is 10 degrees across
    # the noise: 0.02 per coordinate, so 0.02 along the normal
    assert f["noise"] == pytest.approx(0.02, rel=0.1)
    # the gap: the sphere's points (each point's foot on it) measured to the paraboloid
    # z = x^2/a^2 + y^2/b^2 in its own frame, vertically, then along its normal
    p = amb.rival
    foot = c + R * n
    local = (foot - p.center) @ p.rotation
    x, y, z = local.T
    a2, b2 = p.params["a"] ** 2, p.params["b"] ** 2
    vertical = z - (x * x / a2 + y * y / b2)
    slope = 2 * np.hypot(x / a2, y / b2)
    gap = np.max(np.abs(vertical) / np.sqrt(1 + slope ** 2))
    assert gap < f["noise"]
    # the figure is over a subsample of 2000 points, both ways round: within 10% of this
    assert f["gap"] == pytest.approx(gap, rel=0.1)
    assert f"{f['gap']:.2g}" in amb.why


def band(seed, radius=20.0, half_height=0.3, n=1000, noise=0.05):
    """A band round a sphere's equator, ``|z| <= half_height``, uniform by area, noisy."""
    rng = np.random.default_rng(seed)
    z = rng.uniform(-half_height, half_height, n)
    phi = rng.uniform(0.0, 2 * np.pi, n)
    rho = np.sqrt(radius * radius - z * z)
    p = np.column_stack([rho * np.cos(phi), rho * np.sin(phi), z]) @ random_rotation(seed).T
    return p + rng.normal(0.0, noise, p.shape)


@pytest.mark.parametrize("seed", [2, 3])
def test_a_narrow_band_round_a_sphere_is_also_a_cylinder(seed):
    pts = band(seed)
    result = fit(pts)
    amb = result.ambiguity
    assert result.family == "sphere" and amb is not None
    assert amb.reason == "general"  # a band: its normals go all round, and no few circles
    assert amb.figures["span_degrees"] > CAP_DEGREES and amb.figures["levels"] is None
    assert amb.between[:2] == ["sphere", "circular cylinder"]
    f = amb.figures
    assert "their scores differ by" in amb.why and f"{f['delta_score']:.1f}" in amb.why
    # the sphere's feet of the points, measured radially to the cylinder: the bulge of the
    # band, at most R - sqrt(R^2 - h^2) = 0.00225 plus what the noise moves the two fits
    c, R = result.surface.center, result.params["R"]
    inl = pts[result.inliers]
    foot = c + R * (inl - c) / np.linalg.norm(inl - c, axis=1)[:, None]
    cyl = amb.rival
    axis = cyl.rotation[:, 2]
    d = foot - cyl.center
    gap = np.max(np.abs(np.linalg.norm(d - np.outer(d @ axis, axis), axis=1) - cyl.params["a"]))
    assert f["gap"] == pytest.approx(gap, rel=0.1)  # a 2000-point subsample, both ways round
    assert f["gap"] < f["noise"]
    # they part by more than 3 noise somewhere within 5 times the band, not over the band
    assert 1 < f["separates_at"] <= 5 and MATERIAL_SIGMAS * f["noise"] > f["gap"]


def test_a_larger_patch_of_the_same_sphere_is_clear():
    result = fit(sample_cloud("sphere", {"R": 50.0}, 5000, coverage=60, noise=0.0004, seed=1,
                              rotation="random").points)
    assert result.family == "sphere" and result.ambiguity is None


def test_a_hemisphere_is_clear():
    result = fit(sample_cloud("sphere", {"R": 10.0}, 5000, coverage=90, noise=0.002,
                              seed=2).points)
    assert result.family == "sphere" and result.ambiguity is None


def test_a_half_cylinder_of_many_rings_is_clear():
    result = fit(rings(np.linspace(-H, H, 21), sections=25, arc=np.pi))
    assert result.family == "circular cylinder"
    assert result.params["a"] == pytest.approx(A, rel=1e-9)
    assert result.ambiguity is None


#: Benchmark-like scans (``benchmarks/bench_fit.py``): a random pose, 0.5% noise, 2% outliers.
SCANS = {
    "sphere cap": ("sphere", {"R": 1.5}, {"coverage": 60}),
    "half cylinder": ("cylinder", {"a": 0.4}, {"coverage": 180, "length": 0.8}),
    "ellipsoid": ("ellipsoid", {"a": 1.5, "b": 1.0, "c": 0.6}, {}),
    "torus sector": ("torus", {"c": 1.0, "a": 0.3}, {"coverage": 120}),
    "cone": ("cone", {"a": 0.5}, {"coverage": 180}),
}


@pytest.mark.parametrize("name", list(SCANS))
def test_benchmark_scans_are_clear(name):
    kind, params, region = SCANS[name]
    cloud = sample_cloud(kind, params, 20000, noise=0.005, outliers=0.02, rotation="random",
                         center=(0.3, -0.2, 1.1), seed=1, **region)
    result = fit(cloud.points)
    assert result.type == kind
    assert result.ambiguity is None
    assert result.as_dict()["ambiguity"] is None


def test_generalisation_is_one_way():
    sphere, cylinder = RULES["sphere"].variants[0], FAMILY_NAMES["circular-cylinder"]
    assert generalises(FAMILY_NAMES["spheroid"], sphere)
    assert generalises(FAMILY_NAMES["elliptic-cylinder"], cylinder)
    assert generalises(FAMILY_NAMES["spheroid"], cylinder)  # c to infinity
    assert generalises(FAMILY_NAMES["circular-hyperboloid-of-two-sheets"],
                       FAMILY_NAMES["circular-cone"])  # c to 0
    assert not generalises(sphere, FAMILY_NAMES["spheroid"])
    assert not generalises(cylinder, sphere) and not generalises(sphere, cylinder)
    assert not generalises(FAMILY_NAMES["circular-paraboloid"], sphere)


def test_cli_json_and_summary_name_the_ambiguity(tmp_path, capsys):
    path = tmp_path / "hole.xyz"
    np.savetxt(path, rings([-H, H]))
    assert main(["fit", str(path), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    amb = doc["ambiguity"]
    assert amb["reason"] == "circles" and amb["levels"] == 2
    assert amb["between"][:2] == ["sphere", "circular cylinder"]
    assert amb["gap_between"] == pytest.approx(np.hypot(A, H) - A, rel=1e-6)
    assert main(["fit", str(path)]) == 0
    out = capsys.readouterr().out
    line = [s for s in out.splitlines() if s.startswith("  ambiguous   ")]
    assert len(line) == 1
    assert "2 circles" in line[0] and "--type circular-cylinder" in line[0]


def test_cli_json_is_null_when_clear(tmp_path, capsys):
    path = tmp_path / "cap.xyz"
    np.savetxt(path, sample_cloud("sphere", {"R": 10.0}, 3000, coverage=60, noise=0.002,
                                  seed=4).points)
    assert main(["fit", str(path), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["ambiguity"] is None
    assert main(["fit", str(path)]) == 0
    assert "ambiguous" not in capsys.readouterr().out


def _sphere_and_paraboloid():
    """The unit sphere about the origin and the paraboloid of its curvature at its bottom,
    ``z = -1 + (x^2 + y^2) / 2``, with points on the sphere's cap of half-width 10 degrees
    about the bottom."""
    sphere = Model(RULES["sphere"].variants[0], {"R": 1.0}, np.eye(3), np.zeros(3))
    par = Model(FAMILY_NAMES["circular-paraboloid"], {"a": np.sqrt(2.0), "b": np.sqrt(2.0)},
                np.eye(3), np.array([0.0, 0.0, -1.0]))
    rng = np.random.default_rng(0)
    theta = np.radians(10.0) * np.sqrt(rng.random(3000))
    phi = rng.uniform(0, 2 * np.pi, 3000)
    q = np.column_stack([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi),
                         -np.cos(theta)])
    return sphere, par, q


def test_the_gap_between_a_sphere_and_a_paraboloid_over_a_cap():
    sphere, par, q = _sphere_and_paraboloid()
    # closed form: at radius r from the axis the sphere is r^4/8 + r^6/16 + ... above the
    # paraboloid (1 - sqrt(1 - r^2) against r^2/2), along a normal within 10 degrees of z
    r = np.hypot(q[:, 0], q[:, 1])
    vertical = (1 - np.sqrt(1 - r * r)) - r * r / 2
    assert surface_gap(sphere, par, q) == pytest.approx(vertical.max(), rel=0.02)
    assert vertical.max() == pytest.approx(np.sin(np.radians(10)) ** 4 / 8, rel=0.05)


def test_separation_grows_the_region_until_the_surfaces_part():
    sphere, par, q = _sphere_and_paraboloid()
    gap = surface_gap(sphere, par, q)  # 1.1e-4
    assert separation(sphere, par, q, limit=0.5 * gap) == 1.0
    # grown 3 times the cap reaches 30 degrees: r^4/8 = 0.0078; twice, 20 degrees: 0.0017
    assert separation(sphere, par, q, limit=0.004) == 3.0
    assert separation(sphere, par, q, limit=1.0) is None
    # a sphere 1% larger is 0.01 away everywhere
    bigger = Model(sphere.family, {"R": 1.01}, np.eye(3), np.zeros(3))
    assert surface_gap(sphere, bigger, q) == pytest.approx(0.01, rel=1e-9)
    assert separation(sphere, bigger, q, limit=0.009) == 1.0
    assert separation(sphere, bigger, q, limit=0.011) is None


def test_levels_and_span():
    sizes, thick = levels(np.array([0.0, 1e-9, 2e-9, 5.0, 5.0, 5.0 + 1e-9, 9.0]), gap=0.1)
    assert sizes.tolist() == [3, 3, 1] and thick.max() <= 2e-9
    sizes, thick = levels(np.linspace(0, 1, 101), gap=0.1)  # spread out: one thick level
    assert sizes.tolist() == [101] and thick[0] == 1.0
    t = np.radians([0.0, 5.0, -5.0, 1.0])  # normals up to 5 degrees either side of z
    normals = np.column_stack([np.zeros(4), np.sin(t), np.cos(t)])
    assert normal_span(normals) == pytest.approx(10.0, rel=1e-9)
    t = np.linspace(0, 2 * np.pi, 7)  # all round an axis
    assert normal_span(np.column_stack([np.cos(t), np.sin(t), np.zeros(7)])) == 180.0
