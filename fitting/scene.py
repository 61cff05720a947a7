"""Scene clean-up before a fit: the table, fixtures and stray clusters out of a scan.

A scan of a part usually holds more than the part: the table or bed it stands on, the clamp
that holds it, stray clusters (dust, a cable, the scanner's reflections). Each step below
takes an ``(n, 3)`` cloud and returns a :class:`Step`: a mask of the points kept and a
JSON-ready report of what it found and removed. :func:`clean` runs the steps asked for in the
order crop, ball, planes, clusters (cheap geometric cuts first, so the searches see fewer
points).

* :func:`crop`: the points inside an axis-aligned box.
* :func:`near`: the points within a radius of a point.
* :func:`remove_planes`: dominant planes removed, one after the other (Open3D's RANSAC
  ``segment_plane``). A plane is **dominant** when it holds at least :data:`MIN_SHARE` of
  the points still there, within ``threshold`` (:data:`PLANE_SIGMAS` times the scan's local
  noise, :func:`~meshmap.fitting.noise.local_noise`, never below the precision of the
  coordinates), and is **flat within its own noise**: a quadratic height field over the plane
  does not fit its points better than the plane by more than :data:`CURVED` (RMS ratio). A
  band of a curved part within the threshold of a plane is not flat by this test (the
  quadratic takes out the curvature across the band: ratio about 1.5 to 2), nor is a whole
  shallow part whose sag over its extent is above about 2.3 noise standard deviations, so the
  part itself is never taken for a table; a noisy plane's ratio is 1 to within a percent.
  The search stops at the first plane that is not dominant, or after :data:`MAX_PLANES`.
* :func:`clusters`: Open3D's DBSCAN (``cluster_dbscan``) with ``eps`` :data:`EPS_SPACINGS`
  times the point spacing (the median nearest-neighbour distance) and
  :data:`CLUSTER_MIN_POINTS`; the cluster nearest a point is kept, else the largest.

Large clouds: the searches run on a random subsample (:data:`PLANE_SAMPLE`,
:data:`CLUSTER_SAMPLE` points, seeded) and their result is applied to every point: a plane
removes every point within its threshold; a cluster label goes from the subsample's points to
the others through a voxel grid of side ``eps / sqrt(3)`` (a point takes the label of the
subsample points in its voxel, or, in a voxel holding none, the one label of the neighbouring
voxels; it is noise when they hold none or several). So a 5M-point scan costs a few passes of
numpy over its points, not a search over all of them.

:func:`suggest` says which step a scan needs, from a fit that keeps too few of its points
(:data:`SUGGEST_BELOW`).

Open3D is imported on first use only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from meshmap.errors import InputError, ParameterError
from meshmap.numerics import extent

Array = np.ndarray

__all__ = ["Step", "clean", "clusters", "crop", "near", "remove_planes", "suggest"]

#: A dominant plane holds at least this fraction of the points still there.
MIN_SHARE = 0.2
#: Planes removed at most (a bed and the walls of a corner).
MAX_PLANES = 4
#: The plane threshold in standard deviations of the local noise: a Gaussian offset leaves
#: it with probability 4.7e-4.
PLANE_SIGMAS = 3.5
#: A candidate plane is curved when its points' RMS distance to the plane is over this many
#: times their RMS distance to a quadratic height field over it.
CURVED = 1.2
#: RANSAC iterations of ``segment_plane`` (it stops earlier when its probability is met),
#: run on at most RANSAC_SAMPLE of the points left (a plane holding 20% of them is missed
#: with probability 3e-4); the plane found is refitted to all the subsample's points.
RANSAC_ITERATIONS = 1000
RANSAC_SAMPLE = 5_000
#: DBSCAN radius in point spacings and core size: about 30 to 50 neighbours on a noisy
#: surface (at 4 spacings a part of the synthetic scene already falls apart in places).
EPS_SPACINGS = 6.0
CLUSTER_MIN_POINTS = 10
#: Subsample sizes of the plane and cluster searches, and of :func:`suggest`.
PLANE_SAMPLE = 100_000
CLUSTER_SAMPLE = 50_000
SUGGEST_SAMPLE = 50_000
#: A step leaving fewer points than this is an error (the least a fit takes).
MIN_KEPT = 10
#: :func:`suggest` looks at a fit keeping less than this fraction of the points; a cluster
#: counts there when it holds at least SUGGEST_CLUSTER of the points off the planes.
SUGGEST_BELOW = 0.85
SUGGEST_CLUSTER = 0.02
#: Clusters listed in a report (the largest).
LISTED = 10


@dataclass(frozen=True)
class Step:
    """One clean-up step's result.

    Attributes
    ----------
    keep : (n,) bool
        Which of the points given are kept.
    report : dict
        JSON-ready: ``name``, ``points`` (given), ``removed``, ``kept`` and what was found.
    """

    keep: Array
    report: dict


def _points(points: ArrayLike) -> Array:
    p = np.asarray(points, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 3:
        raise InputError(f"points must be an (n, 3) array, got shape {p.shape}")
    return p


def _vector(v: ArrayLike, what: str) -> Array:
    a = np.asarray(v, dtype=np.float64).reshape(-1)
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        raise ParameterError(f"{what} must be three finite numbers, got {v!r}")
    return a


def _step(name: str, keep: Array, **found) -> Step:
    n, kept = len(keep), int(np.count_nonzero(keep))
    return Step(keep, {"name": name, "points": n, "removed": n - kept, "kept": kept, **found})


def _sample(n: int, size: int, seed: int) -> Array:
    """Sorted indices of a seeded subsample of at most ``size`` of ``n`` points."""
    if n <= size:
        return np.arange(n)
    return np.sort(np.random.default_rng(seed).choice(n, size=size, replace=False))


# --- crop and ball -----------------------------------------------------------------------
def crop(points: ArrayLike, lo: ArrayLike, hi: ArrayLike) -> Step:
    """The points inside the axis-aligned box ``lo <= p <= hi`` (each coordinate).

    Parameters
    ----------
    points : (n, 3) array_like
    lo, hi : (3,) array_like
        Opposite corners, ``lo < hi`` in every coordinate.

    Returns
    -------
    Step
        Its report holds the box (``lo``, ``hi``).

    Examples
    --------
    >>> crop([[0, 0, 0], [2, 0, 0]], [-1, -1, -1], [1, 1, 1]).report["removed"]
    1
    """
    p = _points(points)
    lo, hi = _vector(lo, "crop corner"), _vector(hi, "crop corner")
    if not np.all(lo < hi):
        raise ParameterError(f"the crop box is empty: {lo.tolist()} to {hi.tolist()} (each"
                             " coordinate of the first corner must be below the second's)")
    keep = np.ones(len(p), bool)
    for i in range(3):
        keep &= (p[:, i] >= lo[i]) & (p[:, i] <= hi[i])
    return _step("crop", keep, lo=lo.tolist(), hi=hi.tolist())


def near(points: ArrayLike, center: ArrayLike, radius: float) -> Step:
    """The points within ``radius`` of ``center`` (a ball).

    Parameters
    ----------
    points : (n, 3) array_like
    center : (3,) array_like
    radius : float
        A length > 0.

    Returns
    -------
    Step
        Its report holds the ball (``center``, ``radius``).

    Examples
    --------
    >>> near([[0, 0, 0], [2, 0, 0]], [0, 0, 0], 1.0).report["kept"]
    1
    """
    p = _points(points)
    c = _vector(center, "the ball's centre")
    if not (math.isfinite(radius) and radius > 0):
        raise ParameterError(f"the ball's radius must be a length > 0, got {radius!r}")
    d2 = np.zeros(len(p))
    for i in range(3):
        d2 += (p[:, i] - c[i]) ** 2
    return _step("near", d2 <= radius * radius, center=c.tolist(), radius=float(radius))


# --- planes ------------------------------------------------------------------------------
def _o3d_cloud(p: Array):
    from meshmap._open3d import open3d

    o3d = open3d()
    return o3d, o3d.geometry.PointCloud(o3d.utility.Vector3dVector(p))


def plane_threshold(points: Array, seed: int = 0) -> tuple[float, float]:
    """The plane threshold of :func:`remove_planes` and the noise it comes from.

    Parameters
    ----------
    points : (n, 3) float
    seed : int
        Seed of :func:`~meshmap.fitting.noise.local_noise`'s subsamples.

    Returns
    -------
    threshold : float
        :data:`PLANE_SIGMAS` times the local noise, at least four units in the last place of
        the largest coordinate and 1e-9 of the cloud's size (noise-free data).
    noise : float
        The local noise (NaN for fewer than 24 points).
    """
    from meshmap.fitting.noise import local_noise
    from meshmap.fitting.pipeline import PRECISION_ULPS, coordinate_precision

    noise = local_noise(points, seed=seed) if len(points) >= 24 else math.nan
    size = float(np.linalg.norm(extent(points))) if len(points) else 0.0
    floor = max(PRECISION_ULPS * coordinate_precision(points), 1e-9 * size)
    return max(PLANE_SIGMAS * noise if math.isfinite(noise) else 0.0, floor), noise


def _refit_plane(q: Array, normal: Array, offset: float, t: float) -> tuple[Array, float, Array]:
    """Least-squares (total) plane of the points of ``q`` within ``t`` of a plane, twice."""
    for _ in range(2):
        inl = np.abs(q @ normal - offset) <= t
        if np.count_nonzero(inl) < 3:
            break
        s = q[inl]
        c = s.mean(axis=0)
        _, v = np.linalg.eigh((s - c).T @ (s - c))
        normal = v[:, 0]
        offset = float(normal @ c)
    return normal, offset, np.abs(q @ normal - offset) <= t


def _curvature_ratio(s: Array, normal: Array, offset: float, floor: float) -> float:
    """RMS distance of ``s`` to the plane over its RMS distance to a quadratic height field
    over the plane (1 when both are below ``floor``: exact points)."""
    h = s @ normal - offset
    helper = np.eye(3)[int(np.argmin(np.abs(normal)))]
    e1 = np.cross(normal, helper)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(normal, e1)
    x, y = s @ e1, s @ e2
    x = (x - x.mean()) / max(float(x.std()), 1e-300)
    y = (y - y.mean()) / max(float(y.std()), 1e-300)
    design = np.column_stack([np.ones_like(x), x, y, x * x, x * y, y * y])
    coef = np.linalg.lstsq(design, h, rcond=None)[0]
    plane = float(np.sqrt(np.mean(h * h)))
    quad = float(np.sqrt(np.mean((h - design @ coef) ** 2)))
    if plane <= floor:
        return 1.0
    return plane / quad if quad > 0 else math.inf


def _find_planes(q: Array, t: float, seed: int, min_share: float, max_planes: int,
                 floor: float) -> tuple[list[dict], dict | None, Array]:
    """Dominant planes of the sample ``q``: their reports (normal, offset, share), the first
    candidate rejected (or None), and which sample points are left."""
    left = np.ones(len(q), bool)
    planes, rejected = [], None
    while len(planes) < max_planes:
        rest = q[left]
        if len(rest) < 3:
            break
        pick = _sample(len(rest), RANSAC_SAMPLE, seed + len(planes))
        o3d, cloud = _o3d_cloud(rest[pick])
        o3d.utility.random.seed(int(seed) % 2**31)
        model, _ = cloud.segment_plane(distance_threshold=t, ransac_n=3,
                                       num_iterations=RANSAC_ITERATIONS)
        normal = np.asarray(model[:3], dtype=np.float64)
        norm = float(np.linalg.norm(normal))
        if not norm > 0:
            break
        normal, offset, inl = _refit_plane(rest, normal / norm, -float(model[3]) / norm, t)
        count = int(np.count_nonzero(inl))
        share = count / len(rest)
        ratio = _curvature_ratio(rest[inl], normal, offset, floor) if count >= 6 else math.inf
        # the normal points to the side the other points are on (towards the part)
        others = rest[~inl]
        if len(others) and float(np.mean(others @ normal) - offset) < 0:
            normal, offset = -normal, -offset
        found = {"normal": normal.tolist(), "offset": offset, "share": share,
                 "sample_inliers": count, "curvature_ratio": ratio}
        if share < min_share or not ratio <= CURVED:
            why = (f"holds {100 * share:.1f}% of the points left, under {100 * min_share:g}%"
                   if share < min_share else
                   f"curved: its points are {ratio:.3g} times closer to a quadratic height"
                   f" field than to the plane (over {CURVED:g})")
            rejected = {**found, "why": why}
            break
        planes.append(found)
        idx = np.flatnonzero(left)
        left[idx[inl]] = False
    return planes, rejected, left


def remove_planes(points: ArrayLike, *, threshold: float | None = None,
                  min_share: float = MIN_SHARE, max_planes: int = MAX_PLANES,
                  sample: int = PLANE_SAMPLE, seed: int = 0) -> Step:
    """Remove the dominant planes (a table, a bed, walls), one after the other.

    Each plane is found by Open3D's RANSAC (``segment_plane``, seeded through
    ``open3d.utility.random.seed``) on a subsample of ``sample`` points, refitted by total
    least squares to its points within ``threshold``, and kept when it is dominant (the
    module doc: at least ``min_share`` of the points left, flat within its noise). Every
    point within ``threshold`` of a dominant plane is removed.

    Parameters
    ----------
    points : (n, 3) array_like
    threshold : float, optional
        Distance from a plane within which a point is on it; default :func:`plane_threshold`
        (:data:`PLANE_SIGMAS` times the local noise).
    min_share : float
        Least fraction of the points left a plane must hold, in (0, 1].
    max_planes : int
        Planes removed at most.
    sample : int
        Subsample size of the searches.
    seed : int
        Seed of the subsample and of RANSAC.

    Returns
    -------
    Step
        Its report holds ``threshold``, ``noise`` (the local noise it comes from, None when
        given), ``planes`` (each: unit ``normal`` pointing to the side the rest of the points
        are on, ``offset`` with ``normal . p = offset`` on the plane, ``removed`` points,
        ``share`` of the subsample left, ``curvature_ratio``) and ``rejected`` (the candidate
        that stopped the search, with ``why``; None when ``max_planes`` stopped it).
    """
    p = _points(points)
    if not 0 < min_share <= 1:
        raise ParameterError(f"min_share must be in (0, 1], got {min_share!r}")
    idx = _sample(len(p), sample, seed)
    q = p[idx]
    noise = None
    if threshold is None:
        threshold, noise = plane_threshold(q, seed=seed)
    elif not (math.isfinite(threshold) and threshold > 0):
        raise ParameterError(f"the plane threshold must be a length > 0, got {threshold!r}")
    from meshmap.fitting.pipeline import PRECISION_ULPS, coordinate_precision

    floor = PRECISION_ULPS * coordinate_precision(q) if len(q) else 0.0
    planes, rejected, _ = _find_planes(q, threshold, seed, min_share, max_planes, floor)
    keep = np.ones(len(p), bool)
    for plane in planes:
        n, d = np.asarray(plane["normal"]), plane["offset"]
        dist = p[:, 0] * n[0] + p[:, 1] * n[1] + p[:, 2] * n[2] - d
        on = keep & (np.abs(dist) <= threshold)
        plane["removed"] = int(np.count_nonzero(on))
        keep &= ~on
    return _step("remove_planes", keep, threshold=float(threshold),
                 noise=None if noise is None or not math.isfinite(noise) else float(noise),
                 sample=len(q), min_share=min_share, planes=planes, rejected=rejected)


# --- clusters ----------------------------------------------------------------------------
def point_spacing(points: Array, seed: int = 0, at: int = 5000) -> float:
    """The median distance from a point to its nearest neighbour.

    Parameters
    ----------
    points : (n, 3) float
    seed : int
        Seed of the points the median is taken over.
    at : int
        How many points it is taken over (all when fewer).

    Returns
    -------
    float
        0 for fewer than two points.
    """
    from scipy.spatial import cKDTree

    if len(points) < 2:
        return 0.0
    d, _ = cKDTree(points).query(points[_sample(len(points), at, seed)], k=2)
    return float(np.median(d[:, 1]))


def _voxel_keys(p: Array, origin: Array, h: float, dims: Array) -> Array:
    ijk = np.floor((p - origin) / h).astype(np.int64) + 1  # a margin of one voxel each side
    return (ijk[:, 0] * dims[1] + ijk[:, 1]) * dims[2] + ijk[:, 2]


def _spread_labels(p: Array, q: Array, labels: Array, h: float) -> Array:
    """Labels of all points ``p`` from those of the subsample ``q`` (see the module doc)."""
    origin = np.minimum(p.min(axis=0), q.min(axis=0))
    span = np.maximum(p.max(axis=0), q.max(axis=0)) - origin
    dims = np.floor(span / h).astype(np.int64) + 3
    if float(np.prod(dims.astype(float))) > 2.0**62:
        raise ParameterError("the cloud is too spread out for its point spacing to cluster"
                             " (crop it first: --crop or --near with --radius)")
    kq = _voxel_keys(q, origin, h, dims)
    order = np.argsort(kq, kind="stable")
    kq, lq = kq[order], labels[order]
    # one label per sample voxel: a cluster's wins over noise (the largest label: rare ties)
    starts = np.flatnonzero(np.r_[True, kq[1:] != kq[:-1]])
    vox_keys = kq[starts]
    vox_label = np.maximum.reduceat(lq, starts)

    def lookup(keys: Array) -> Array:
        at = np.clip(np.searchsorted(vox_keys, keys), 0, len(vox_keys) - 1)
        return np.where(vox_keys[at] == keys, vox_label[at], -2)  # -2: no sample point

    kp = _voxel_keys(p, origin, h, dims)
    uk, inv = np.unique(kp, return_inverse=True)
    lab = lookup(uk)
    empty = np.flatnonzero(lab == -2)
    if len(empty):
        offsets = np.array([(i * dims[1] + j) * dims[2] + k for i in (-1, 0, 1)
                            for j in (-1, 0, 1) for k in (-1, 0, 1) if (i, j, k) != (0, 0, 0)])
        around = lookup(uk[empty][:, None] + offsets[None, :])  # (m, 26)
        around = np.where(around >= 0, around, -1)
        hi = around.max(axis=1)
        lo = np.where(around >= 0, around, np.iinfo(np.int64).max).min(axis=1)
        lab[empty] = np.where((hi >= 0) & (hi == lo), hi, -1)
    return lab[inv]


def cluster_labels(points: Array, *, sample: int = CLUSTER_SAMPLE, seed: int = 0,
                   eps: float | None = None) -> tuple[Array, float, int]:
    """DBSCAN labels of every point, found on a subsample (see :func:`clusters`).

    Parameters
    ----------
    points : (n, 3) float
    sample : int
        Subsample size of Open3D's ``cluster_dbscan``.
    seed : int
        Seed of the subsample.
    eps : float, optional
        DBSCAN's radius; default :data:`EPS_SPACINGS` times the subsample's
        :func:`point_spacing`.

    Returns
    -------
    labels : (n,) int
        0, 1, ... per cluster; -1 for noise.
    eps : float
    sample : int
        The subsample's size.
    """
    idx = _sample(len(points), sample, seed)
    q = points[idx]
    if eps is None:
        eps = EPS_SPACINGS * point_spacing(q, seed)
    if not eps > 0:
        return np.full(len(points), -1, np.int64), float(eps), len(q)
    _, cloud = _o3d_cloud(q)
    lq = np.asarray(cloud.cluster_dbscan(eps=float(eps), min_points=CLUSTER_MIN_POINTS),
                    dtype=np.int64)
    if len(q) == len(points):
        return lq, float(eps), len(q)
    return _spread_labels(points, q, lq, eps / math.sqrt(3.0)), float(eps), len(q)


def clusters(points: ArrayLike, near: ArrayLike | None = None, *,
             sample: int = CLUSTER_SAMPLE, seed: int = 0) -> Step:
    """Keep one cluster: the one nearest ``near``, else the largest.

    Clusters are Open3D's DBSCAN (``cluster_dbscan``) on a subsample of ``sample`` points,
    ``eps`` :data:`EPS_SPACINGS` times its point spacing (:func:`point_spacing`) and
    :data:`CLUSTER_MIN_POINTS`, spread to every point (module doc). Points DBSCAN calls noise
    go with the clusters not kept.

    Parameters
    ----------
    points : (n, 3) array_like
    near : (3,) array_like, optional
        A point on the part: the cluster with the point nearest it is kept.
    sample : int
        Subsample size of the search.
    seed : int
        Seed of the subsample.

    Returns
    -------
    Step
        Its report holds ``eps``, ``min_points``, ``sample``, ``count`` (clusters found),
        ``clusters`` (the :data:`LISTED` largest, largest first: ``points``, ``centroid``,
        ``distance`` to ``near`` when given, ``kept``), ``noise`` (points in no cluster) and
        ``kept_by`` (``nearest`` or ``largest``).
    """
    p = _points(points)
    c = None if near is None else _vector(near, "the point near the part")
    labels, eps, m = cluster_labels(p, sample=sample, seed=seed)
    count = int(labels.max()) + 1 if len(labels) else 0
    if count == 0:
        raise ParameterError(f"clustering found no cluster (DBSCAN, eps {eps:.3g},"
                             f" {CLUSTER_MIN_POINTS} points): the points are too sparse")
    sizes = np.bincount(labels[labels >= 0], minlength=count)
    sums = np.stack([np.bincount(labels[labels >= 0], weights=p[labels >= 0, i],
                                 minlength=count) for i in range(3)], axis=1)
    centroids = sums / sizes[:, None]
    if c is None:
        kept = int(np.argmax(sizes))
        distance = None
    else:
        # the distance from near to each cluster's nearest point, chunked over the points
        distance = np.full(count, np.inf)
        for s in range(0, len(p), 1_000_000):
            lab = labels[s:s + 1_000_000]
            on = lab >= 0
            d = np.sqrt(np.sum((p[s:s + 1_000_000][on] - c) ** 2, axis=1))
            np.minimum.at(distance, lab[on], d)
        kept = int(np.argmin(distance))
    listed = sorted(range(count), key=lambda k: -sizes[k])[:LISTED]
    if kept not in listed:
        listed.append(kept)
    found = [{"points": int(sizes[k]), "centroid": centroids[k].tolist(),
              **({} if distance is None else {"distance": float(distance[k])}),
              "kept": k == kept} for k in listed]
    return _step("cluster", labels == kept, eps=eps, min_points=CLUSTER_MIN_POINTS,
                 sample=m, count=count, clusters=found,
                 noise=int(np.count_nonzero(labels < 0)),
                 kept_by="largest" if c is None else "nearest",
                 **({} if c is None else {"near": c.tolist()}))


# --- all steps ---------------------------------------------------------------------------
def clean(points: ArrayLike, *, crop_box: tuple[ArrayLike, ArrayLike] | None = None,
          center: ArrayLike | None = None, radius: float | None = None,
          planes: bool = False, cluster: bool = False,
          seed: int = 0) -> tuple[Array, list[dict]]:
    """The steps asked for, in the order crop, ball, planes, cluster.

    Parameters
    ----------
    points : (n, 3) array_like
    crop_box : (lo, hi), optional
        :func:`crop`'s box.
    center, radius : optional
        :func:`near`'s ball when both are given; ``center`` alone with ``cluster``: keep the
        cluster nearest it.
    planes : bool
        :func:`remove_planes`.
    cluster : bool
        :func:`clusters`.
    seed : int
        Seed of the subsamples and of RANSAC.

    Returns
    -------
    points : (m, 3) float
        The points kept.
    reports : list of dict
        Each step's report, in order.

    Raises
    ------
    ParameterError
        A step leaves fewer than :data:`MIN_KEPT` points (the message names it).
    """
    p = _points(points)
    steps = []
    if crop_box is not None:
        steps.append(("--crop", lambda q: crop(q, *crop_box)))
    if center is not None and radius is not None:
        steps.append(("--near with --radius", lambda q: near(q, center, radius)))
    if planes:
        steps.append(("--remove-planes", lambda q: remove_planes(q, seed=seed)))
    if cluster:
        steps.append(("--cluster", lambda q: clusters(q, near=center, seed=seed)))
    reports = []
    for option, run in steps:
        step = run(p)
        kept = step.report["kept"]
        if kept < MIN_KEPT:
            raise ParameterError(f"{option} leaves {kept} of {len(p):,} points (at least"
                                 f" {MIN_KEPT} are needed to fit)")
        p = p[step.keep]
        reports.append(step.report)
    return p, reports


# --- suggestions -------------------------------------------------------------------------
def _fmt(v: Array) -> str:
    return ",".join(f"{x:.4g}" for x in v)


def suggest(points: ArrayLike, inliers: ArrayLike, family: str | None = None, *,
            seed: int = 0, sample: int = SUGGEST_SAMPLE) -> list[dict]:
    """The clean-up steps a scan needs, from a fit's inliers.

    The rule: nothing when the fit keeps at least :data:`SUGGEST_BELOW` of the points (no
    work is done). Otherwise, on a subsample of ``sample`` points:

    * a dominant plane (:func:`remove_planes`' test: at least :data:`MIN_SHARE` of the
      points, flat within its noise) -> ``--remove-planes``;
    * the points off that plane (all of them when there is none) in two or more DBSCAN
      clusters of at least :data:`SUGGEST_CLUSTER` of them each -> ``--cluster`` (with
      ``--near`` at the fit's cluster when that is not the largest) and ``--near X,Y,Z
      --radius R``, the ball about the cluster holding most of the fit's inliers (or the
      largest).

    Parameters
    ----------
    points : (n, 3) array_like
        The points fitted.
    inliers : (n,) bool array_like
        The fit's inliers.
    family : str, optional
        The family fitted (said when the fit is the plane itself).
    seed : int
        Seed of the subsample.
    sample : int
        Subsample size.

    Returns
    -------
    list of dict
        ``{"option": ..., "why": ...}``, the most useful first.
    """
    p = _points(points)
    inl = np.asarray(inliers, dtype=bool)
    n = len(p)
    share = float(np.count_nonzero(inl)) / n if n else 1.0
    if share >= SUGGEST_BELOW or n < 100:
        return []
    idx = _sample(n, sample, seed)
    q, qi = p[idx], inl[idx]
    t, _ = plane_threshold(q, seed=seed)
    from meshmap.fitting.pipeline import PRECISION_ULPS, coordinate_precision

    floor = PRECISION_ULPS * coordinate_precision(q)
    planes, _, left = _find_planes(q, t, seed, MIN_SHARE, 1, floor)
    out = []
    kept = f"the fit keeps {100 * share:.1f}% of the points"
    if planes:
        pl = planes[0]
        on_plane = ~left
        fit_is_plane = (family == "plane"
                        and np.count_nonzero(qi & on_plane) > 0.5 * np.count_nonzero(qi))
        why = (f"a plane holds {100 * pl['share']:.1f}% of the points (normal"
               f" ({_fmt(pl['normal'])}), offset {pl['offset']:.4g}), flat within their noise;"
               f" {kept}")
        if fit_is_plane:
            why += "; the fit is that plane: if the part is what stands on it, remove it"
        out.append({"option": "--remove-planes", "why": why})
    rest, rest_in = q[left], qi[left]
    if len(rest) >= 2 * CLUSTER_MIN_POINTS:
        labels, _, _ = cluster_labels(rest, sample=len(rest), seed=seed)
        sizes = np.bincount(labels[labels >= 0]) if np.any(labels >= 0) else np.zeros(0, int)
        big = np.flatnonzero(sizes >= SUGGEST_CLUSTER * len(rest))
        if len(big) >= 2:
            fit_counts = np.bincount(labels[(labels >= 0) & rest_in], minlength=len(sizes))
            pick = int(big[np.argmax(fit_counts[big])]) if fit_counts[big].any() \
                else int(big[np.argmax(sizes[big])])
            members = rest[labels == pick]
            c = members.mean(axis=0)
            r = float(np.max(np.sqrt(np.sum((members - c) ** 2, axis=1)))) * 1.05
            largest = int(big[np.argmax(sizes[big])])
            shares = ", ".join(f"{100 * sizes[k] / len(rest):.1f}%"
                               for k in big[np.argsort(-sizes[big])][:5])
            where = "" if not planes else " off the plane"
            option = "--cluster" if pick == largest else f"--cluster --near {_fmt(c)}"
            out.append({"option": option,
                        "why": f"the points{where} fall into {len(big)} clusters ({shares});"
                               f" {kept}"})
            out.append({"option": f"--near {_fmt(c)} --radius {r:.4g}",
                        "why": f"the ball about the cluster the fit is on"
                               f" ({100 * sizes[pick] / len(rest):.1f}% of the points{where});"
                               " or --crop a box about it"})
    return out
