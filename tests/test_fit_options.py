"""``meshmap.fitting.fit``'s options: a type or one family, the seed, the subsample sizes, and
what it says when a forced type does not fit."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from meshmap.errors import ParameterError, UnknownNameError
from meshmap.fitting import fit, sample_cloud
from meshmap.fitting.pipeline import MAX_SUBSAMPLE, MIN_SUBSAMPLE, check_options
from meshmap.fitting.rules import (
    FAMILIES,
    RULES,
    families_for,
    fittable_families,
    fittable_types,
    resolve,
)
from meshmap.fitting.synthetic import random_rotation

SCANS = Path(__file__).resolve().parent.parent / "data" / "scans"


def _cloud(kind, params, region, n=3000, noise=0.002, seed=3):
    rng = np.random.default_rng(seed + 11)
    return sample_cloud(kind, params, n, noise=noise, rotation=random_rotation(rng),
                        center=rng.normal(size=3) * 5, seed=seed, **region)


# --- a type or one family ----------------------------------------------------------------
def test_every_family_has_a_name_or_is_its_types_only_one():
    names = fittable_families()
    assert len(set(names)) == len(names)
    assert not set(names) & set(fittable_types())
    for fam in FAMILIES:
        named = [n for n in names if families_for(n) == (fam,)]
        assert named or RULES[fam.kind].variants == (fam,), fam.label
    assert {"spheroid", "triaxial-ellipsoid", "circular-cylinder", "elliptic-cylinder",
            "circular-cone", "elliptic-cone"} <= set(names)


@pytest.mark.parametrize("name,labels", [
    ("cylinder", ["circular cylinder", "elliptic cylinder"]),
    ("ellipsoid", ["spheroid", "ellipsoid"]),
    ("spheroid", ["spheroid"]),
    ("triaxial-ellipsoid", ["ellipsoid"]),
    ("elliptic-cylinder", ["elliptic cylinder"]),
    ("elliptic cylinder", ["elliptic cylinder"]),
    ("circular  cone", ["circular cone"]),
    ("hyperboloid-of-one-sheet", ["hyperboloid of one sheet"]),
    ("hyperbolic paraboloid", ["hyperbolic paraboloid"]),
    ("hyperboloid one sheet", ["circular hyperboloid of one sheet",
                               "hyperboloid of one sheet"]),
])
def test_resolve_takes_types_and_family_names(name, labels):
    shown, families = resolve(name)
    assert [f.label for f in families] == labels
    kind = "-".join(name.split())
    assert shown == (kind if kind in RULES else labels[0])


def test_unknown_name_lists_types_and_families():
    with pytest.raises(UnknownNameError) as err:
        resolve("elliptical-cylinder")
    message = str(err.value)
    assert "unknown surface type or family 'elliptical-cylinder'" in message
    assert "\n" not in message
    for name in (*fittable_types(), *fittable_families()):
        assert name in message
    with pytest.raises(UnknownNameError):
        fit(np.random.default_rng(0).normal(size=(100, 3)), type="elliptical-cylinder")


def test_forced_family_fits_that_family_alone():
    circular = _cloud("cylinder", {"a": 2.0}, {"coverage": 180})
    f = fit(circular.points, type="elliptic-cylinder")
    assert f.family == "elliptic cylinder"
    assert {c.family.label for c in f.candidates} == {"elliptic cylinder"}
    assert f.params["a"] == pytest.approx(2.0, rel=1e-2)
    assert f.params["b"] == pytest.approx(2.0, rel=1e-2)
    f = fit(circular.points, type="circular cylinder")
    assert f.family == "circular cylinder"
    assert [c.family.label for c in f.candidates] == ["circular cylinder"]


def test_forced_spheroid_and_triaxial_ellipsoid():
    cloud = _cloud("ellipsoid", {"a": 3.0, "b": 3.0, "c": 1.5}, {"coverage": 60,
                                                                  "cap_direction": (1, 0, 1)})
    f = fit(cloud.points, type="spheroid")
    assert f.family == "spheroid" and f.type == "ellipsoid"
    assert f.params["a"] == pytest.approx(3.0, rel=1e-2)
    assert f.params["c"] == pytest.approx(1.5, rel=1e-2)
    assert fit(cloud.points, type="triaxial-ellipsoid").family == "ellipsoid"


# --- what a forced type that does not fit says -----------------------------------------
def test_torus_on_a_sphere_cap_is_not_called_flat():
    """A plane scores better than any torus on a sphere cap, but the cap is not flat: a
    general quadric is a hundred times closer to it than the plane."""
    points = np.loadtxt(SCANS / "sphere-cap.xyz")[:, :3]
    with pytest.raises(ParameterError) as err:
        fit(points, type="torus")
    message = str(err.value)
    assert message.startswith("the points do not determine a torus: no torus fits them better"
                              " than a plane, yet they are not flat")
    assert "flat within" not in message and "--type plane" not in message
    assert "for the best torus, c = " in message
    assert "\n" not in message


@pytest.mark.parametrize("kind", ["sphere", "torus", "cylinder", "ellipsoid", "paraboloid"])
def test_noisy_plane_is_flat_for_every_curved_type(kind):
    cloud = _cloud("plane", {}, {}, noise=0.01)
    with pytest.raises(ParameterError, match=f"do not determine an? {kind}: they are flat"
                                             " within their noise"):
        fit(cloud.points, type=kind)


def test_forced_family_on_a_sphere_cap_names_the_family():
    points = np.loadtxt(SCANS / "sphere-cap.xyz")[:, :3]
    with pytest.raises(ParameterError, match="do not determine an elliptic cylinder: no"
                                             " elliptic cylinder fits them better than a"):
        fit(points, type="elliptic-cylinder")


# --- seed and subsample sizes ------------------------------------------------------------
@pytest.mark.parametrize("options,message", [
    ({"seed": -1}, "seed must be at least 0, got -1"),
    ({"seed": 1.5}, "seed must be a whole number, got 1.5"),
    ({"seed": "2"}, "seed must be a whole number, got '2'"),
    ({"seed": True}, "seed must be a whole number"),
    ({"seed": 2**64}, "seed 18,446,744,073,709,551,616 is over the limit"),
    ({"screen_points": 10}, f"screen_points must be at least {MIN_SUBSAMPLE}, got 10"),
    ({"screen_points": 0.5}, "screen_points must be a whole number"),
    ({"refine_points": float("nan")}, "refine_points must be a whole number"),
    ({"final_points": MAX_SUBSAMPLE + 1},
     "final_points 2,000,001 is over the limit of 2,000,000 (it would take about 2 GB of memory)"),
    ({"refine_points": 500}, "refine_points must be at least screen_points (1,000), got 500"),
    ({"screen_points": 2000, "refine_points": 3000, "final_points": 2500},
     "final_points must be at least refine_points (3,000), got 2,500"),
])
def test_bad_seed_or_subsample_size_refused(options, message):
    points = np.random.default_rng(0).normal(size=(200, 3))
    with pytest.raises(ParameterError) as err:
        fit(points, **options)
    assert message in str(err.value) and "\n" not in str(err.value)


def test_good_options_as_ints():
    assert check_options() == (0, 1000, 10000, 30000)
    assert check_options(np.int64(7), 50.0, 50, MAX_SUBSAMPLE) == (7, 50, 50, MAX_SUBSAMPLE)
    cloud = _cloud("sphere", {"R": 2.0}, {"coverage": 90}, n=600)
    f = fit(cloud.points, seed=np.uint32(4), screen_points=MIN_SUBSAMPLE, refine_points=200,
            final_points=400)
    assert f.family == "sphere"
    assert f.params["R"] == pytest.approx(2.0, rel=1e-2)
