"""``meshmap.fitting.fit`` on synthetic clouds with known truth.

Tolerances (from the fitting issue): the type is right for every family from noise-free to 1%
noise, partial coverage and up to 5% outliers; noise-free parameters to 1e-9 relative (and the
pose to 1e-9); at 0.5% noise on a 60-degree cap (half a cylinder, ...), radii or semi-axes
within 0.5% and axes within 0.5 degrees.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from meshmap import SURFACES
from meshmap.errors import InputError, ParameterError, UnknownNameError
from meshmap.fitting import fit, sample_cloud
from meshmap.fitting.rules import (
    FAMILIES,
    RULES,
    families_for,
    fittable_families,
    fittable_types,
)
from meshmap.fitting.synthetic import random_rotation

# (kind, params, family label, region): every family, on partial patches
CASES = [
    ("plane", {}, "plane", {}),
    ("sphere", {"R": 38.1}, "sphere", {"coverage": 60}),
    ("ellipsoid", {"a": 3.0, "b": 3.0, "c": 1.5}, "spheroid",
     {"coverage": 60, "cap_direction": (1, 0, 1)}),
    ("ellipsoid", {"a": 3.0, "b": 2.0, "c": 1.0}, "ellipsoid",
     {"coverage": 60, "cap_direction": (1, 1, 1)}),
    ("cylinder", {"a": 20.0}, "circular cylinder", {"coverage": 180}),
    ("cylinder", {"a": 2.0, "b": 1.0}, "elliptic cylinder", {"coverage": 180}),
    ("cone", {"a": 0.6}, "circular cone", {"coverage": 180}),
    ("cone", {"a": 0.8, "b": 0.5}, "elliptic cone", {"coverage": 180}),
    ("paraboloid", {"a": 1.2}, "circular paraboloid", {}),
    ("paraboloid", {"a": 1.5, "b": 1.0}, "elliptic paraboloid", {}),
    ("hyperbolic-paraboloid", {"a": 1.5, "b": 1.0}, "hyperbolic paraboloid", {}),
    ("hyperboloid-one-sheet", {"a": 1.0, "c": 1.5}, "circular hyperboloid of one sheet",
     {"coverage": 180}),
    ("hyperboloid-one-sheet", {"a": 1.5, "b": 1.0, "c": 1.2}, "hyperboloid of one sheet",
     {"coverage": 180}),
    ("hyperboloid-two-sheets", {"a": 1.0, "c": 1.0}, "circular hyperboloid of two sheets", {}),
    ("hyperboloid-two-sheets", {"a": 1.5, "b": 1.0, "c": 1.0}, "hyperboloid of two sheets",
     {}),
    ("torus", {"c": 3.0, "a": 1.0}, "torus", {"coverage": 180}),
]
CASES = [c for c in CASES if c[0] in SURFACES]
IDS = [c[2].replace(" ", "-") for c in CASES]

#: Families whose local z axis is defined (all but the plane's normal-only pose and the sphere).
AXIAL = {"cylinder", "cone", "paraboloid", "hyperbolic-paraboloid", "hyperboloid-one-sheet",
         "hyperboloid-two-sheets", "torus", "ellipsoid", "plane"}


def _cloud(kind, params, region, n=3000, noise=0.0, outliers=0.0, seed=3):
    rng = np.random.default_rng(seed + 11)
    return sample_cloud(kind, params, n, noise=noise, outliers=outliers,
                        rotation=random_rotation(rng), center=rng.normal(size=3) * 5,
                        seed=seed, **region)


def _full(kind, params):
    """The truth's parameters as the fitted shape reports them (b filled in)."""
    return dict(SURFACES[kind](**params).params)


def _angle(u, v):
    """Angle between two lines (unsigned), accurate for tiny angles."""
    return math.atan2(np.linalg.norm(np.cross(u, v)), abs(float(np.dot(u, v))))


def _check_pose(f, cloud, kind, tol_angle, tol_dist):
    R, c = cloud.rotation, cloud.center
    got = f.surface
    if kind in AXIAL:
        assert _angle(got.rotation[:, 2], R[:, 2]) <= tol_angle
    if kind in ("cylinder", "plane"):
        # the centre may slide along the axis (in the plane): compare the axis line / plane
        d = got.center - c
        if kind == "cylinder":
            d = d - (d @ R[:, 2]) * R[:, 2]
        else:
            d = (d @ R[:, 2]) * R[:, 2]
        assert np.linalg.norm(d) <= tol_dist
    else:
        assert np.linalg.norm(got.center - c) <= tol_dist


@pytest.mark.parametrize("kind,params,label,region", CASES, ids=IDS)
def test_noise_free_parameters_to_1e9(kind, params, label, region):
    cloud = _cloud(kind, params, region, outliers=0.03)
    f = fit(cloud.points)
    assert f.family == label
    assert f.type == kind
    truth = _full(kind, params)
    got = dict(f.surface.shape.params)
    for name, value in truth.items():
        assert got[name] == pytest.approx(value, rel=1e-9), name
    _check_pose(f, cloud, kind, 1e-9, 1e-9 * cloud.scale)
    # the outliers are found, the inliers kept
    assert np.array_equal(f.inliers[cloud.inlier], np.ones(cloud.n_inliers, bool))
    assert f.rms <= 1e-9 * cloud.scale


@pytest.mark.parametrize("kind,params,label,region", CASES, ids=IDS)
def test_half_percent_noise_on_a_partial_patch(kind, params, label, region):
    cloud = _cloud(kind, params, region, n=20000, noise=0.005, seed=4)
    f = fit(cloud.points)
    assert f.family == label
    truth = _full(kind, params)
    got = dict(f.surface.shape.params)
    for name, value in truth.items():
        assert got[name] == pytest.approx(value, rel=5e-3), name
    _check_pose(f, cloud, kind, math.radians(0.5), 0.02 * cloud.scale)
    sigma = 0.005 * cloud.scale
    assert f.rms == pytest.approx(sigma, rel=0.1)


@pytest.mark.parametrize("kind,params,label,region", CASES, ids=IDS)
def test_one_percent_noise_and_five_percent_outliers(kind, params, label, region):
    cloud = _cloud(kind, params, region, n=5000, noise=0.01, outliers=0.05, seed=5)
    f = fit(cloud.points)
    assert f.family == label
    # the true inliers are kept and explained as well as by the truth itself (a 60-degree cap
    # at 1% noise does not pin a triaxial ellipsoid's axes down: only the fit quality is
    # asked of it); most outliers are rejected (those in the band near the surface cannot be)
    found = f.inliers
    assert np.mean(found[cloud.inlier]) >= 0.97
    _, truth = cloud.surface().project(cloud.points[cloud.inlier])
    got = f.residuals(cloud.points[cloud.inlier])
    assert np.sqrt(np.mean(got**2)) <= 1.05 * np.sqrt(np.mean(truth**2))
    assert np.count_nonzero(found[~cloud.inlier]) <= 0.4 * np.count_nonzero(~cloud.inlier)


def test_paper_hemisphere():
    """The paper's 38.1 mm hemisphere, 0.2% noise: radius to 0.1%, centre to 0.05 mm."""
    cloud = sample_cloud("sphere", {"R": 38.1}, 20000, coverage=90, noise=0.002,
                         center=(0.0, 0.0, 0.0), seed=1)
    f = fit(cloud.points)
    assert f.family == "sphere"
    assert f.params["R"] == pytest.approx(38.1, rel=1e-3)
    assert np.linalg.norm(f.surface.center) <= 0.05
    # the chart centre faces the data: the stereographic map sits on the pole
    assert f.surface.map_name == "stereographic"
    assert f.surface.chart_center[2] == pytest.approx(38.1, rel=1e-2)


FAMILY_STRATEGY = st.sampled_from(range(len(CASES)))


@settings(max_examples=40, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])
@given(case=FAMILY_STRATEGY, noise=st.floats(0.0, 0.01), outliers=st.floats(0.0, 0.05),
       cover=st.floats(0.0, 1.0), seed=st.integers(0, 2**16))
def test_random_poses_noise_and_outliers_keep_the_type(case, noise, outliers, cover, seed):
    kind, params, label, region = CASES[case]
    region = dict(region)
    if "coverage" in region:  # from the partial patch of CASES up to the whole surface
        full = 180.0 if kind in ("sphere", "ellipsoid") else 360.0
        region["coverage"] += cover * (full - region["coverage"])
    cloud = _cloud(kind, params, region, n=4000, noise=noise, outliers=outliers, seed=seed)
    assert fit(cloud.points).family == label


def test_every_surface_type_has_one_fitting_entry():
    assert set(RULES) == set(SURFACES)
    assert fittable_types() == tuple(RULES)
    for kind, rules in RULES.items():
        assert rules.kind == kind and rules.variants
        assert families_for(kind) == rules.variants
    assert families_for(None) == FAMILIES
    assert [f for rules in RULES.values() for f in rules.variants] == list(FAMILIES)
    assert {c[2] for c in CASES} == {f.label for f in FAMILIES}  # CASES covers every family


def test_type_help_lists_every_type():
    import argparse

    from meshmap.cli import fit_cmd

    parser = argparse.ArgumentParser()
    fit_cmd.add_args(parser)
    (option,) = [a for a in parser._actions if "--type" in a.option_strings]
    assert option.help == (f"force a surface type ({', '.join(fittable_types())}; its families"
                           f" compete) or one family ({', '.join(fittable_families())})")
    assert all(kind in option.help for kind in SURFACES)
    assert parser.parse_args(["scan.ply", "--type", "cone"]).type == "cone"


def test_forced_type_and_candidates():
    cloud = _cloud("cylinder", {"a": 2.0}, {"coverage": 180}, noise=0.002)
    f = fit(cloud.points, type="cylinder")
    assert f.type == "cylinder"
    assert {c.family.kind for c in f.candidates} == {"cylinder"}
    assert f.candidates[0].family.label == "circular cylinder"
    r = f.residuals(cloud.points[:10])
    assert r.shape == (10,) and np.all(np.abs(r) < 0.1)
    d = f.as_dict()
    for key in ("surface", "family", "coefficients", "rms", "points", "inliers", "candidates"):
        assert key in d
    for key in ("version", "type", "params", "rotation", "center", "map", "map_kind",
                "chart_origin"):
        assert key in d["surface"]
    rotation = np.asarray(d["surface"]["rotation"])
    assert np.allclose(rotation @ rotation.T, np.eye(3))
    assert np.linalg.det(rotation) == pytest.approx(1.0)


def test_coefficients_are_eq1_in_world_coordinates():
    cloud = _cloud("ellipsoid", {"a": 3.0, "b": 2.0, "c": 1.0}, {})
    f = fit(cloud.points)
    A, B, C, D, E, F, G, H, I, J = f.surface.coefficients()
    x, y, z = cloud.points[cloud.inlier].T
    value = (A * x * x + B * y * y + C * z * z + 2 * (D * x * y + E * x * z + F * y * z)
             + 2 * (G * x + H * y + I * z + J))
    assert np.max(np.abs(value)) <= 1e-9


def test_torus_has_no_coefficients():
    f = fit(_cloud("torus", {"c": 3.0, "a": 1.0}, {}).points)
    assert f.as_dict()["coefficients"] is None


def test_noisy_sphere_stays_a_sphere_and_shallow_paraboloid_is_not_an_ellipsoid():
    sphere = _cloud("sphere", {"R": 5.0}, {"coverage": 60}, noise=0.01, seed=8)
    assert fit(sphere.points).family == "sphere"
    # a shallow cap of a paraboloid: a sphere is as good (the simpler answer), an
    # ellipsoid never wins by its extra freedom; a deep one is a paraboloid
    shallow = _cloud("paraboloid", {"a": 3.0}, {"extent": 0.3}, noise=0.002, seed=9)
    assert fit(shallow.points).family in ("sphere", "circular paraboloid")
    deep = _cloud("paraboloid", {"a": 1.0}, {"extent": 1.5}, noise=0.002, seed=9)
    assert fit(deep.points).family == "circular paraboloid"


def test_nan_rows_dropped_with_a_warning():
    cloud = _cloud("sphere", {"R": 1.0}, {})
    p = cloud.points.copy()
    p[[3, 7]] = np.nan
    with pytest.warns(UserWarning, match="dropped 2 point"):
        f = fit(p)
    assert len(f.inliers) == len(p) - 2


@pytest.mark.parametrize("points,kind,match", [
    (np.zeros((5, 3)), None, "too few points"),
    (np.zeros((50, 3)), None, "same point"),
    (np.outer(np.linspace(0, 1, 50), [1.0, 2.0, 3.0]), None, "on a line"),
    (np.column_stack([np.random.default_rng(0).normal(size=(200, 2)), np.zeros(200)]),
     "sphere", "lie on a plane"),
])
def test_degenerate_input_refused(points, kind, match):
    with pytest.raises(InputError, match=match):
        fit(points, type=kind)


def _large_degenerate(which: str) -> np.ndarray:
    """Clouds larger than the subsamples, so the spreads come from the scatter matrix."""
    rng = np.random.default_rng(1)
    n = 60_000
    if which == "one point in a sample":
        p = np.tile([1.0, 2.0, 3.0], (n, 1))
        p[-1] = [1.0, 2.0, 4.0]  # a line of two points; half the seeds sample only the first
        return p
    rot = random_rotation(rng)
    if which == "line":
        return np.outer(rng.uniform(-1, 1, n), rot[:, 0]) + [5.0, -3.0, 100.0]
    flat = np.column_stack([rng.uniform(-1, 1, (n, 2)), np.zeros(n)])
    return flat @ rot.T + [5.0, -3.0, 100.0]


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("which,kind,match", [
    ("one point in a sample", None, "on a line"),
    ("line", None, "on a line"),
    ("plane", "sphere", "lie on a plane"),
])
def test_large_degenerate_input_refused(which, kind, match, seed):
    """The exact two-pass moments take over where the scatter matrix's rounding would hide a
    degenerate cloud, and where the subsample is a single point."""
    with pytest.raises(InputError, match=match):
        fit(_large_degenerate(which), type=kind, seed=seed)


def test_large_exact_plane_is_a_plane():
    f = fit(_large_degenerate("plane"))
    assert f.family == "plane"
    assert f.rms < 1e-9


def test_noisy_plane_is_not_a_sphere():
    cloud = _cloud("plane", {}, {}, noise=0.01)
    with pytest.raises(ParameterError, match="do not determine a sphere.*flat"):
        fit(cloud.points, type="sphere")


def test_unknown_type():
    with pytest.raises(UnknownNameError):
        fit(np.random.default_rng(0).normal(size=(100, 3)), type="blob")


def test_deterministic_for_a_seed():
    cloud = _cloud("cone", {"a": 0.6}, {"coverage": 180}, n=30000, noise=0.005)
    a, b = fit(cloud.points, seed=2), fit(cloud.points, seed=2)
    assert a.params == b.params
    assert np.array_equal(a.surface.rotation, b.surface.rotation)


@pytest.mark.parametrize("seed", range(6))
def test_part_on_its_table(seed):
    """20% of the scan on a plane beside the part (structured outliers): least median start.

    Every subsample seed: a plane through part and table keeps nearly every point at a
    hundred times the noise, and must not decide which points the families are scored on
    (seeds 0 and 3 once gave a paraboloid).
    """
    rng = np.random.default_rng(0)
    cyl = sample_cloud("cylinder", {"a": 20.0}, 8000, coverage=180, noise=0.002, seed=1)
    table = np.column_stack([rng.uniform(-40, 40, 2000), rng.uniform(-20, 20, 2000),
                             -25.0 + 0.05 * rng.normal(size=2000)])
    f = fit(np.vstack([cyl.points, table]), seed=seed)
    assert f.family == "circular cylinder"
    assert f.params["a"] == pytest.approx(20.0, rel=1e-3)
    assert f.rms == pytest.approx(0.002 * 20.0, rel=0.1)
    assert np.count_nonzero(f.inliers[8000:]) <= 50  # the table is not part of the cylinder
