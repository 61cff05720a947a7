"""Whether any quadric serves a scan: the best fit's residuals against the scan's own noise.

A free-form part (a car panel, a shoe last, a blade) has no quadric that fits it: the best
family's orthogonal residuals stay far above the scanner's noise. The noise is measured
locally, where every smooth surface is a quadratic height field over its tangent plane: the
RMS residual of such a fit over a small patch of points (curvature taken out, the six fitted
coefficients and the frame's tilt accounted for), the median over many patches.

A patch is a point's nearest neighbours among the points of its cell of a uniform grid
(points binned by one sort; a cell holds about :data:`CELL_FILL` times the patch), drawn from a
random subsample of :data:`POOL` points. The subsample sets the patches' size: on a dense scan
24 neighbours span only a few noise widths, and the local fit (its frame and six
coefficients) then takes up part of the noise itself. On the benchmark's thirteen families at
1M points with 2 % outliers, the estimate over the true sigma was 0.28-0.70 at a noise of 2 %
of the size from 200,000 points, 0.58-1.02 from 20,000; at 0.1 % noise 1.04-1.08 and
1.05-1.09. A k-d tree would find the neighbours across cells too, but importing
``scipy.spatial`` alone costs 0.3-0.5 s, more than a whole fit of a 5M-point scan spends here
(``docs/dependencies.md``, section 7).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from meshmap.numerics import median

__all__ = ["NOISE_RATIO", "chi2_median", "local_noise", "quadric_serves"]

#: A fit serves when its RMS is at most this many times the local noise.
NOISE_RATIO = 3.0
#: ... or at most this fraction of the cloud's size (exact CAD vertices have no noise).
EXACT = 1e-9
#: Points of each local fit, local fits, and points the cells are filled from.
NEIGHBOURS = 24
CENTRES = 2000
POOL = 20_000
#: Cells hold about this many times NEIGHBOURS points (their median); at most this many
#: times that are searched in one (a random subset of a fuller cell); attempts at the size.
CELL_FILL = 8
CELL_MOST = 4
CELL_TRIES = 6


def local_noise(points: ArrayLike, *, seed: int = 0, neighbours: int = NEIGHBOURS,
                centres: int = CENTRES, pool: int = POOL) -> float:
    """The scan's noise: RMS distance from local quadratic height fields, median over patches.

    Parameters
    ----------
    points : (n, 3) array_like
        The cloud (n >= 12).
    seed : int
        Seed of the subsamples.
    neighbours, centres, pool : int
        Points per local fit, local fits (at most), and the subsample the patches come from.

    Returns
    -------
    float
        Estimated standard deviation of the points' offsets from a smooth surface (NaN for
        fewer than 12 points).

    Examples
    --------
    >>> rng = np.random.default_rng(1)
    >>> xy = rng.uniform(-1, 1, (20000, 2))
    >>> z = 0.05 * xy[:, 0] ** 2 + rng.normal(0, 0.01, 20000)
    >>> round(local_noise(np.column_stack([xy, z])), 3)
    0.01
    """
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    rng = np.random.default_rng(seed)
    # a random order: the patches are centred on the first points, a file's first points
    # are one end of the scan
    p = p[rng.choice(len(p), pool, replace=False)] if len(p) > pool else p[rng.permutation(len(p))]
    k = min(neighbours, len(p))
    if k < 12:
        return float("nan")
    patches = _cell_patches(p, k, centres, rng)
    nb = p[patches] - p[patches].mean(axis=1, keepdims=True)  # (m, k, 3)
    _, vectors = np.linalg.eigh(np.einsum("mki,mkj->mij", nb, nb))
    local = np.einsum("mki,mij->mkj", nb, vectors)  # columns: normal first (least variance)
    x, y, h = local[..., 1], local[..., 2], local[..., 0]
    design = np.stack([np.ones_like(x), x, y, x * x, x * y, y * y], axis=-1)  # (m, k, 6)
    gram = np.einsum("mki,mkj->mij", design, design)
    rhs = np.einsum("mki,mk->mi", design, h)
    scale = np.maximum(np.trace(gram, axis1=1, axis2=2), 1e-300)[:, None, None]
    coef = np.linalg.solve(gram + 1e-12 * scale * np.eye(6), rhs[..., None])[..., 0]
    resid = h - np.einsum("mkj,mj->mk", design, coef)
    # six coefficients, and two more for the tilt of the frame, fitted to the same points;
    # with Gaussian noise each sum of squares is sigma^2 chi^2(dof): divide its median out
    return float(np.sqrt(median(np.sum(resid ** 2, axis=1)) / chi2_median(k - 8)))


def chi2_median(dof: int) -> float:
    """The median of the chi-square distribution with ``dof`` degrees of freedom.

    What ``scipy.stats.chi2.median`` and ``scipy.special.chdtri(dof, 0.5)`` return (to 1e-13,
    tested), without importing scipy (``scipy.special`` alone takes 0.2-0.4 s, more than the
    local fits): bisection on the regularised lower incomplete gamma function
    ``P(dof / 2, x / 2)``, summed as its power series.

    Examples
    --------
    >>> round(chi2_median(2), 12) == round(2 * math.log(2), 12)
    True
    """
    if not dof >= 1:
        raise ValueError(f"degrees of freedom must be >= 1, got {dof!r}")
    a = 0.5 * dof

    def below(y: float) -> float:  # P(a, y) - 1/2
        term = total = 1.0 / a
        n = 0
        while term > 1e-17 * total:
            n += 1
            term *= y / (a + n)
            total += term
        return math.exp(a * math.log(y) - y - math.lgamma(a)) * total - 0.5

    lo, hi = 0.0, a + 10.0 * math.sqrt(a) + 10.0
    for _ in range(200):  # to the float's resolution
        mid = 0.5 * (lo + hi)
        if mid in (lo, hi):
            break
        if below(mid) < 0:
            lo = mid
        else:
            hi = mid
    return 2.0 * lo


def _cell_patches(p: np.ndarray, k: int, most: int, rng: np.random.Generator) -> np.ndarray:
    """(m, k) indices into ``p`` (in random order): for up to ``most`` of its first points,
    the ``k`` nearest of the points in the same grid cell, in cells holding ``k`` or more;
    the cells sized so that a point's cell holds about :data:`CELL_FILL` times ``k`` (the
    median over points: cells of outliers alone do not count)."""
    lo = np.array([p[:, i].min() for i in range(3)])  # column by column: faster on (n, 3)
    extent = max(float(p[:, i].max() - lo[i]) for i in range(3)) or 1.0
    fill = CELL_FILL * k
    m = max(1, int(math.sqrt(len(p) / fill)))  # a guess: the points cover about extent^2
    for _ in range(CELL_TRIES):
        cell = np.minimum(((p - lo) * (m / extent)).astype(np.int64), m - 1)
        key = (cell[:, 0] * m + cell[:, 1]) * m + cell[:, 2]
        order = np.argsort(key, kind="stable")
        sorted_key = key[order]
        first = np.r_[True, sorted_key[1:] != sorted_key[:-1]]
        starts = np.flatnonzero(first)
        counts = np.diff(np.r_[starts, len(p)])
        rank = np.empty(len(p), dtype=np.int64)  # each point's cell among the occupied ones
        rank[order] = np.cumsum(first) - 1
        typical = float(median(counts[rank]))
        # a surface's points per cell go as 1 / m^2
        if typical > 2 * fill and m < 1 << 20:  # cells too large: finer
            m = max(m + 1, int(m * math.sqrt(typical / fill)))
        elif typical < fill / 2 and m > 1:  # too small: coarser
            m = max(1, min(m - 1, int(m * math.sqrt(typical / fill))))
        else:
            break
    centre = np.flatnonzero(counts[rank] >= k)[:most]
    if len(centre) == 0:  # no cell holds k points: the whole pool as one patch
        return np.arange(k)[None, :]
    # the centres' cells' points, padded (a cell's first CELL_MOST, in random order)
    cells, which = np.unique(rank[centre], return_inverse=True)
    width = int(min(counts[cells].max(), CELL_MOST * fill))
    slot = np.arange(width)
    members = starts[cells][:, None] + slot
    valid = slot < counts[cells][:, None]
    members = order[np.where(valid, members, starts[cells][:, None])]
    gap = p[members[which]] - p[centre][:, None, :]  # (m, width, 3)
    d2 = np.where(valid[which], np.einsum("mwi,mwi->mw", gap, gap), np.inf)
    nearest = np.argpartition(d2, k - 1, axis=1)[:, :k]
    return np.take_along_axis(members[which], nearest, axis=1)


def quadric_serves(rms: float, noise: float, size: float) -> dict:
    """Whether a fit of RMS ``rms`` serves a scan of local noise ``noise`` and size ``size``.

    Returns
    -------
    dict
        ``serves`` (bool), ``rms``, ``local_noise``, ``ratio`` (rms / noise, None when the
        noise is zero) and ``rule`` (the test applied, in words).
    """
    ratio = rms / noise if noise > 0 else None
    serves = bool(rms <= NOISE_RATIO * noise or rms <= EXACT * size)
    return {"serves": serves, "rms": rms, "local_noise": noise, "ratio": ratio,
            "rule": f"a quadric serves when its RMS is at most {NOISE_RATIO:g} times the"
                    f" scan's local noise, or at most {EXACT:g} of its size"}
