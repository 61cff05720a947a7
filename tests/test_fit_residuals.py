"""The last pass of a fit (meshmap.fitting.residuals): the distance bounds that decide most
points, and the inliers and RMS they give against an all-exact pass."""

from __future__ import annotations

import numpy as np
import pytest

from meshmap.fitting import distances as fd
from meshmap.fitting import fit, sample_cloud
from meshmap.fitting import residuals as fr
from meshmap.surfaces import SURFACES

ITERATIVE = [(name, params) for name, cls in SURFACES.items() for params in cls.EXAMPLES
             if fd.iterative(cls(**params))]


@pytest.mark.parametrize("name, params", ITERATIVE,
                         ids=[f"{n}-{i}" for i, (n, _) in enumerate(ITERATIVE)])
def test_the_bounds_hold_near_far_and_on_axes(name, params):
    """L <= |r| <= U for points near the surface, far from it, on its axes and planes and at
    its centre, |r| by the shape's own solver (to 1e-12 of the size for rounding)."""
    from test_fit_distances import _hard_points

    shape = SURFACES[name](**params)
    pts = _hard_points(shape, np.random.default_rng(11))
    r = np.abs(shape.signed_distance(pts)[0])
    d, b, c = shape.coefficients_local()
    high, gamma, ww = fr._upper(tuple(np.ascontiguousarray(pts.T)), d, b, c)
    low = fr._lower(gamma, ww, float(np.max(np.abs(d))))
    high = np.where(np.isnan(high), np.inf, high)  # no upper bound: none to break
    slack = 1e-12 * shape.size
    assert np.all(low <= r + slack)
    assert np.all(r <= high + slack)
    near = r < 0.02 * shape.size
    assert np.mean(np.isfinite(high[near])) > 0.99  # the normal line decides nearly all


CLOUDS = {
    "ellipsoid": ("ellipsoid", {"a": 1.0, "b": 0.7, "c": 0.5}, {}),
    "saddle": ("hyperbolic-paraboloid", {"a": 1.2, "b": 0.8}, {}),
    "hyperboloid-2": ("hyperboloid-two-sheets", {"a": 0.6, "c": 0.5}, {}),
    "elliptic-cyl": ("cylinder", {"a": 0.5, "b": 0.3}, {"coverage": 240, "length": 1.0}),
}


@pytest.mark.parametrize("case", CLOUDS)
def test_sampled_rms_and_inliers_against_the_all_exact_pass(case, monkeypatch):
    """With the RMS's correction drawn from 4,096 of 40,000 points, noise 2 % of the size:
    the inliers are exactly the all-exact pass's and the RMS is within 2e-5 of its value,
    relative (measured: 1.0e-5 at most; the distances along the normal alone are off by
    3.8e-5 to 6.0e-4, so the correction is what makes it)."""
    kind, params, region = CLOUDS[case]
    cloud = sample_cloud(kind, params, 40000, noise=0.02, outliers=0.05, rotation="random",
                         center=(0.3, -0.2, 1.1), seed=4, **region)
    result = fit(cloud.points)
    surface = result.surface
    r = fr.surface_distances(surface, cloud.points)
    for threshold in (result.threshold, 0.5 * result.threshold):  # the second cuts the bulk
        exact = np.abs(r) <= threshold
        rms = float(np.sqrt(np.mean(r[exact] ** 2)))
        monkeypatch.setattr(fr, "RMS_SAMPLE", 4096)
        inliers, sampled = fr.inliers_and_rms(surface, cloud.points, threshold)
        assert np.array_equal(inliers, exact)
        assert sampled == pytest.approx(rms, rel=2e-5)
        monkeypatch.setattr(fr, "RMS_SAMPLE", 1 << 20)
        inliers, every = fr.inliers_and_rms(surface, cloud.points, threshold)
        assert np.array_equal(inliers, exact)
        assert every == pytest.approx(rms, rel=1e-12)


def test_no_inlier_and_closed_forms():
    """A threshold below every distance gives no inlier and a NaN RMS; a sphere (closed form)
    takes every exact distance."""
    cloud = sample_cloud("sphere", {"R": 1.5}, 5000, noise=0.01, coverage=60, seed=1)
    result = fit(cloud.points)
    inliers, rms = fr.inliers_and_rms(result.surface, cloud.points, 0.0)
    assert not inliers.any() and np.isnan(rms)
    inliers, rms = fr.inliers_and_rms(result.surface, cloud.points, result.threshold)
    assert np.array_equal(inliers, result.inliers) and rms == result.rms
