"""Whether any quadric serves a scan: the best fit's residuals against the scan's own noise.

A free-form part (a car panel, a shoe last, a blade) has no quadric that fits it: the best
family's orthogonal residuals stay far above the scanner's noise. The noise is measured
locally, where every smooth surface is a quadratic height field over its tangent plane: the
RMS residual of such a fit over each point's nearest neighbours (curvature taken out, the six
fitted coefficients and the frame's tilt accounted for), the median over a subsample of points.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

__all__ = ["NOISE_RATIO", "local_noise", "quadric_serves"]

#: A fit serves when its RMS is at most this many times the local noise.
NOISE_RATIO = 3.0
#: ... or at most this fraction of the cloud's size (exact CAD vertices have no noise).
EXACT = 1e-9
#: Neighbours of each local fit, centres sampled, points the neighbours are drawn from.
NEIGHBOURS = 24
CENTRES = 2000
POOL = 200_000


def local_noise(points: ArrayLike, *, seed: int = 0, neighbours: int = NEIGHBOURS,
                centres: int = CENTRES, pool: int = POOL) -> float:
    """The scan's noise: RMS distance from local quadratic height fields, median over centres.

    Parameters
    ----------
    points : (n, 3) array_like
        The cloud (n >= ``neighbours``).
    seed : int
        Seed of the subsamples.
    neighbours, centres, pool : int
        Points per local fit, local fits, and the subsample their neighbours come from.

    Returns
    -------
    float
        Estimated standard deviation of the points' offsets from a smooth surface.

    Examples
    --------
    >>> rng = np.random.default_rng(1)
    >>> xy = rng.uniform(-1, 1, (20000, 2))
    >>> z = 0.05 * xy[:, 0] ** 2 + rng.normal(0, 0.01, 20000)
    >>> round(local_noise(np.column_stack([xy, z])), 3)
    0.01
    """
    from scipy.spatial import cKDTree

    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    rng = np.random.default_rng(seed)
    if len(p) > pool:
        p = p[rng.choice(len(p), pool, replace=False)]
    k = min(neighbours, len(p))
    if k < 12:
        return float("nan")
    at = p[rng.choice(len(p), min(centres, len(p)), replace=False)]
    _, idx = cKDTree(p).query(at, k=k)
    nb = p[idx] - p[idx].mean(axis=1, keepdims=True)  # (m, k, 3)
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
    dof = k - 8
    # the median of chi^2(dof), chdtri(dof, 1/2), which scipy.stats.chi2.median also returns:
    # scipy.special imports in a tenth of the time (scipy.stats takes half a second)
    from scipy.special import chdtri

    return float(np.sqrt(np.median(np.sum(resid ** 2, axis=1)) / chdtri(dof, 0.5)))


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
