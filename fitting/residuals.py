"""The last pass of a fit over every point: which are inliers, and the RMS over them.

For the shapes with a closed-form distance (plane, sphere, circular cylinder and cone, torus)
every point's exact distance is cheap, and the pass takes them all. For the other quadrics
the exact distance is an iterative root (:mod:`~meshmap.fitting.distances`), and two bounds
of it, from one evaluation of the implicit function, decide most points without it. In the
shape's frame ``g(p + h) = g(p) + 2 w.h + h^T D h`` (``w = D p + b``); with ``gamma = g(p)``,
``G = 2 |w|``, ``lam = max |d_i|`` and ``mu = w^T D w / |w|^2``, the distance ``r`` to the
surface satisfies

* ``r >= L = 2 |gamma| / (G + sqrt(G^2 + 4 lam |gamma|))``, since the nearest point ``x`` has
  ``g(x) = 0`` and so ``|gamma| <= G r + lam r^2``;
* ``r <= U = 2 |gamma| / (G + sqrt(G^2 - 4 s mu |gamma|))`` (``s`` the sign of ``gamma``) when
  the root is real: ``g`` along the normal from ``p`` towards the surface is ``gamma - s G t +
  mu t^2``, which vanishes at ``t = U``.

A point with ``U`` below the threshold is an inlier, one with ``L`` above it an outlier (each
with a margin of :data:`MARGIN` of the size for rounding); only the points whose bounds
straddle the threshold, or have no ``U``, get their exact distance. The inliers are then
exactly those of an all-exact pass.

The RMS over the inliers uses the distance along the normal line, ``U`` (within about
``(kappa r)^2 r / 2`` of ``r``), as a control variate: ``RMS^2 = mean(U^2) + mean(r^2 -
U^2)``, the first mean over every inlier and the second over at most :data:`RMS_SAMPLE` of
them, evenly through the scan's order, whose exact distances are computed (all of them when
there are no more: the RMS is then exact). ``r^2 - U^2`` being small beside ``r^2``, the
sampled correction is known far better than a sampled RMS would be. Measured on the
5M-point clouds of ``benchmarks/bench_fit.py`` (0.5 % noise): the inliers those of the
all-exact pass, the RMS within 3.4e-7 of its, relative, and the pass 2 to 3 times faster
(0.13-0.24 s against 0.35-0.50 s). ``tests/test_fit_residuals.py`` draws 4,096 of 40,000
points at 2 % noise: within 1.0e-5, where ``U`` alone is off by up to 6e-4.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from meshmap.analytic import AnalyticSurface
from meshmap.chunks import over_chunks
from meshmap.fitting import distances

Array = np.ndarray

#: Inliers whose exact distance is computed for the RMS's correction, at most.
RMS_SAMPLE = 1 << 16
#: The bounds decide a point only when the threshold is farther than this times the size.
MARGIN = 1e-9


def inliers_and_rms(surface: AnalyticSurface, points: Array, threshold: float,
                    progress: Callable[[int, int], None] | None = None
                    ) -> tuple[np.ndarray, float]:
    """Which of the (n, 3) world points lie within ``threshold`` of ``surface`` (by the exact
    orthogonal distance), and the RMS of their distances (module doc: exact, or to within the
    sampled correction's precision).

    Parameters
    ----------
    surface : AnalyticSurface
        The fitted surface.
    points : (n, 3) float
        The scan.
    threshold : float
        The inlier threshold, in the points' units.
    progress : callable, optional
        ``progress(done, n)`` over the pass.

    Returns
    -------
    inliers : (n,) bool
    rms : float
        NaN when there is no inlier.
    """
    shape, rotation, center = surface.shape, surface.rotation, surface.center
    if len(points) == 0:
        return np.zeros(0, dtype=bool), float("nan")
    if not distances.iterative(shape):
        r = surface_distances(surface, points, progress=progress)
        inliers = np.abs(r) <= threshold
        return inliers, float(np.sqrt(np.mean(r[inliers] ** 2))) if inliers.any() else np.nan
    d, b, c = shape.coefficients_local()
    lam = float(np.max(np.abs(d)))
    slack = MARGIN * float(shape.size)
    inliers = np.empty(len(points), dtype=bool)

    def chunk(start: int, stop: int) -> tuple[float, Array]:
        high, gamma, ww = _upper(_local(points[start:stop], rotation, center), d, b, c)
        inside = high < threshold - slack  # NaN (no upper bound) is not
        inliers[start:stop] = inside
        rest = np.flatnonzero(~inside)
        # the lower bound only where the upper one did not decide
        open_ = rest[~(_lower(gamma[rest], ww[rest], lam) > threshold + slack)]
        kept = np.where(inside, high, 0.0)
        return float(np.sum(kept * kept)), open_ + start

    sums, undecided = zip(*over_chunks(len(points), chunk, progress=progress))
    total = float(np.sum(sums))
    undecided = np.concatenate(undecided)
    if len(undecided):
        r = np.abs(surface_distances(surface, points[undecided]))
        near = r <= threshold
        inliers[undecided] = near
        total += float(np.sum(r[near] ** 2))
    count = int(np.count_nonzero(inliers))
    if count == 0:
        return inliers, float("nan")
    decided = inliers.copy()
    decided[undecided] = False
    pool = np.flatnonzero(decided)
    if len(pool):
        pool = pool[::-(-len(pool) // RMS_SAMPLE)]  # evenly through the scan's order
        high = _upper(_local(points[pool], rotation, center), d, b, c)[0]  # finite: inliers
        exact = surface_distances(surface, points[pool])
        excess = exact ** 2 - high ** 2
        total += float(np.mean(excess)) * int(np.count_nonzero(decided))
    return inliers, float(np.sqrt(max(total, 0.0) / count))


def _local(points: Array, rotation: Array, center: Array) -> tuple[Array, Array, Array]:
    """x, y, z columns of world points in the shape's frame."""
    x, y, z = (points[:, k] - center[k] for k in range(3))
    return tuple(x * rotation[0, j] + y * rotation[1, j] + z * rotation[2, j]
                 for j in range(3))


def _upper(cols: tuple[Array, Array, Array], d: Array, b: Array, c: float
           ) -> tuple[Array, Array, Array]:
    """``U`` of the module doc (NaN where the normal line gives none), with ``gamma`` and
    ``|w|^2`` for :func:`_lower`.

    With ``G = 2 |w|``, ``G^2 - 4 s mu |gamma| = 4 (|w|^2 - gamma w^T D w / |w|^2)``, so
    ``U = |gamma| / (|w| + sqrt(|w|^2 - gamma w^T D w / |w|^2))``: terms of ``b`` and ``D``
    that are zero (a centred quadric, a paraboloid's axis) are left out.
    """
    gamma = ww = wdw = None
    for i in range(3):
        x = cols[i]
        w = d[i] * x if d[i] != 0 else None
        if b[i] != 0:
            w = w + b[i] if w is not None else np.full(len(x), b[i])
        if w is None:
            continue
        term = (w + b[i]) * x if b[i] != 0 else w * x
        q = w * w
        gamma = term if gamma is None else gamma + term
        ww = q if ww is None else ww + q
        if d[i] != 0:
            wdw = d[i] * q if wdw is None else wdw + d[i] * q
    n = len(cols[0])
    gamma = np.full(n, float(c)) if gamma is None else gamma + c
    ww = np.zeros(n) if ww is None else ww
    wdw = np.zeros(n) if wdw is None else wdw
    with np.errstate(divide="ignore", invalid="ignore"):
        high = np.abs(gamma) / (np.sqrt(ww) + np.sqrt(ww - gamma * wdw / ww))
    return high, gamma, ww


def _lower(gamma: Array, ww: Array, lam: float) -> Array:
    """``L`` of the module doc, ``|gamma| / (|w| + sqrt(|w|^2 + lam |gamma|))`` (0 where
    ``w = 0``, a centre: nothing known)."""
    a = np.abs(gamma)
    with np.errstate(divide="ignore", invalid="ignore"):
        low = a / (np.sqrt(ww) + np.sqrt(ww + lam * a))
    return np.where(np.isfinite(low), low, 0.0)


def surface_distances(surface: AnalyticSurface, points: Array,
                      progress: Callable[[int, int], None] | None = None) -> Array:
    """Signed orthogonal distances of (n, 3) world points, chunk by chunk on every core."""
    out = np.empty(len(points))
    shape, rotation, center = surface.shape, surface.rotation, surface.center

    def chunk(start: int, stop: int) -> Array:
        # local coordinates by columns, for the closed forms and the fast roots; the points
        # these do not take (near axes and ridges) are solved all together below
        cols = _local(points[start:stop], rotation, center)
        out[start:stop], rejected = distances.column_distances(shape, cols, defer=True)
        return rejected + start

    left = [rows for rows in over_chunks(len(points), chunk, progress=progress) if len(rows)]
    if left:
        rows = np.concatenate(left)
        out[rows] = shape.signed_distance((points[rows] - center) @ rotation)[0]
    return out
