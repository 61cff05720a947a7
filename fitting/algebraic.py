"""Algebraic quadric fit of eq. (1) with Taubin's normalisation, accumulated in chunks.

Eq. (1) is ``A x^2 + B y^2 + C z^2 + 2D xy + 2E xz + 2F yz + 2G x + 2H y + 2I z + 2J = 0``,
linear in ``a = (A, ..., J)`` through the monomials ``m(p)`` of :func:`monomials`. Plain
algebraic least squares (minimise ``sum (a.m)^2`` with ``|a| = 1``) depends on the frame and is
biased towards small curvature; Taubin's fit minimises

    sum (a.m_i)^2 / sum |grad(a.m_i)|^2,

the ratio of the algebraic residual to the first-order geometric one, which makes it
invariant to rotations, translations and scale. Both sums are quadratic forms in ``a``
(``a^T M a`` and ``a^T N a``) whose 10x10 matrices are sums over the points, so any number
of points is accumulated chunk by chunk in bounded memory (:func:`scatter`).

The constant ``J`` has no gradient, so ``N`` is singular in it; minimising over ``J`` first
leaves a symmetric-definite 9x9 generalised eigenproblem whose smallest eigenvector is the fit.
Weights (for iteratively reweighted fits against outliers) enter both sums.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from meshmap.chunks import over_chunks
from meshmap.numerics import median

Array = np.ndarray


def monomials(p: Array) -> Array:
    """(n, 3) points -> (n, 10) monomials of eq. (1), ordered as A..J.

    ``[x^2, y^2, z^2, 2xy, 2xz, 2yz, 2x, 2y, 2z, 2]``, so that the quadric value is ``m @ a``.
    """
    x, y, z = p[:, 0], p[:, 1], p[:, 2]
    out = np.empty((10, len(p)))  # filled row by row (contiguous), returned transposed
    np.multiply(x, x, out=out[0])
    np.multiply(y, y, out=out[1])
    np.multiply(z, z, out=out[2])
    np.multiply(x, y, out=out[3])
    np.multiply(x, z, out=out[4])
    np.multiply(y, z, out=out[5])
    out[3:6] *= 2.0
    np.multiply(x, 2.0, out=out[6])
    np.multiply(y, 2.0, out=out[7])
    np.multiply(z, 2.0, out=out[8])
    out[9] = 2.0
    return out.T


# Each gradient of the monomials is 2 * A_k @ (x, y, z, 1): the rows of A_k that are not
# zero, as (monomial, coordinate) pairs, for d/dx, d/dy, d/dz.
_GRADIENT_ROWS = (
    ((0, 0), (3, 1), (4, 2), (6, 3)),
    ((1, 1), (3, 0), (5, 2), (7, 3)),
    ((2, 2), (4, 0), (5, 1), (8, 3)),
)


def _taubin_N(M: Array) -> Array:
    """``N = sum grad(m) grad(m)^T`` from the second moments, which ``M`` already holds.

    ``M[i, 9] = sum 2 m_i`` gives ``sum x^2, sum xy, ..., sum x, n``; each gradient is
    ``2 A_k (x, y, z, 1)``, so ``N = 4 sum_k A_k S A_k^T`` with ``S`` the 4x4 moments.
    """
    first, second, n = _sums(M)
    S = np.zeros((4, 4))
    S[:3, :3], S[:3, 3], S[3, :3], S[3, 3] = second, first, first, n
    N = np.zeros((10, 10))
    for rows in _GRADIENT_ROWS:
        A = np.zeros((10, 4))
        for i, j in rows:
            A[i, j] = 1.0
        N += A @ S @ A.T
    return 4.0 * N


def _sums(M: Array) -> tuple[Array, Array, float]:
    """``sum p``, ``sum p p^T`` and ``n`` from ``M[:, 9] = sum 2 m`` (see :func:`monomials`)."""
    c = M[:, 9]
    first = c[6:9] / 4
    second = np.array([[c[0] / 2, c[3] / 4, c[4] / 4],
                       [c[3] / 4, c[1] / 2, c[5] / 4],
                       [c[4] / 4, c[5] / 4, c[2] / 2]])
    return first, second, float(c[9] / 4)


def moments(M: Array) -> tuple[Array, Array]:
    """Mean and covariance of the points behind a scatter matrix (in its coordinates).

    The monomials hold ``x, ..., x^2, xy, ...`` and the constant, so ``M`` carries every first
    and second moment: no pass over the points is needed for them. Accurate when the
    coordinates are roughly centred (the covariance is ``sum p p^T / n - mean mean^T``).
    """
    first, second, n = _sums(M)
    mean = first / n
    return mean, second / n - np.outer(mean, mean)


def scatter(
    points: Array,
    weights: Array | None = None,
    *,
    center: Array | None = None,
    scale: float = 1.0,
    progress: Callable[[int, int], None] | None = None,
) -> tuple[Array, Array]:
    """Taubin's matrices ``M = sum w m m^T`` and ``N = sum w grad(m) grad(m)^T``, chunked.

    Parameters
    ----------
    points : (n, 3) float
        Points; each chunk is normalised as ``(p - center) / scale`` before its monomials are
        formed (the fit is then in those coordinates).
    weights : (n,) float, optional
        Non-negative weights (default 1).
    center, scale
        The normalisation (default: none).
    progress : callable, optional
        ``progress(done, total)`` after each chunk.

    Returns
    -------
    M, N : (10, 10) float
        ``N`` comes from the second moments inside ``M`` (see :func:`_taubin_N`), so one
        product per chunk is all the work.
    """
    def chunk(start: int, stop: int) -> Array:
        p = np.asarray(points[start:stop], dtype=np.float64)
        if center is not None:
            p = p - center
        if scale != 1.0:
            p = p / scale
        m = monomials(p)
        if weights is None:
            return m.T @ m
        w = np.asarray(weights[start:stop], dtype=np.float64)[:, None]
        return (m * w).T @ m

    M = np.zeros((10, 10))
    for part in over_chunks(len(points), chunk, progress=progress):
        M += part
    return M, _taubin_N(M)


def taubin(M: Array, N: Array) -> Array:
    """The coefficients ``a`` (A..J, unit length) minimising ``a^T M a / a^T N a``.

    ``J`` is eliminated first (its row of ``N`` is zero): ``J = -M[9, :9] a' / M[9, 9]``.
    """
    m22 = M[9, 9]
    m12 = M[:9, 9]
    reduced = M[:9, :9] - np.outer(m12, m12) / m22
    n11 = N[:9, :9]
    # a tiny ridge keeps N definite for exactly degenerate clouds (a plane has no x^2 info)
    ridge = 1e-14 * np.trace(n11) * np.eye(9)
    # the symmetric-definite problem reduced to a standard one with N's Cholesky factor
    L = np.linalg.cholesky(n11 + ridge)
    Li = np.linalg.inv(L)
    _, vecs = np.linalg.eigh(Li @ reduced @ Li.T)
    a9 = Li.T @ vecs[:, 0]
    a = np.append(a9, -m12 @ a9 / m22)
    return a / np.linalg.norm(a)


def quadric_value(a: Array, p: Array) -> tuple[Array, Array]:
    """Value ``f = m(p) @ a`` and gradient of the quadric ``a`` at (n, 3) points."""
    A, B, C, D, E, F, G, H, I, J = a
    x, y, z = p[:, 0], p[:, 1], p[:, 2]
    f = (A * x * x + B * y * y + C * z * z + 2 * (D * x * y + E * x * z + F * y * z)
         + 2 * (G * x + H * y + I * z + J))
    grad = np.empty_like(p)
    grad[:, 0] = 2 * (A * x + D * y + E * z + G)
    grad[:, 1] = 2 * (D * x + B * y + F * z + H)
    grad[:, 2] = 2 * (E * x + F * y + C * z + I)
    return f, grad


def sampson_distance(a: Array, p: Array) -> Array:
    """First-order geometric distance ``|f| / |grad f|`` of (n, 3) points to the quadric ``a``."""
    f, grad = quadric_value(a, p)
    g = np.linalg.norm(grad, axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(g > 0, np.abs(f) / g, np.inf)


def robust_scale(r: Array) -> float:
    """Standard deviation estimated from the median absolute residual (1.4826 MAD)."""
    return float(1.4826 * median(np.abs(r)))


def _median_distance(a: Array, p: Array) -> float:
    d = sampson_distance(a, p)
    return float(median(np.where(np.isfinite(d), d, np.inf)))


def least_median_start(p: Array, a: Array, seed: int = 0, samples: int = 60,
                       size: int = 12) -> Array:
    """The quadric with the least median distance among ``a`` and fits of random subsets.

    Least median of squares survives up to half the points being outliers, structured ones
    included (the table a part stands on), where a fit of all points is a compromise.
    """
    rng = np.random.default_rng(seed)
    best, best_med = a, _median_distance(a, p)
    if len(p) < 4 * size:
        return best
    picks = np.argsort(rng.random((samples, len(p))), axis=1)[:, :size]
    for idx in picks:
        with np.errstate(all="ignore"):
            try:
                cand = taubin(*scatter(p[idx]))
            except np.linalg.LinAlgError:
                continue
            med = _median_distance(cand, p)
        if med < best_med:
            best, best_med = cand, med
    return best


def robust_taubin(p: Array, start: Array | None = None, iterations: int = 8,
                  seed: int = 0) -> tuple[Array, Array]:
    """Taubin fit with Tukey-biweight reweighting on the Sampson distance.

    The reweighting starts from the better (by median distance) of ``start`` and the
    least-median fits of random subsets (:func:`least_median_start`).

    Parameters
    ----------
    p : (n, 3) float
        Normalised points (centred, unit RMS radius).
    start : (10,) float, optional
        The unweighted fit to start from (default: Taubin's fit of ``p``).
    seed : int
        Seed of the random subsets.

    Returns
    -------
    a : (10,) float
        The quadric.
    weights : (n,) float
        The final weights (0 for points judged outliers).
    """
    w = np.ones(len(p))
    a = taubin(*scatter(p)) if start is None else start
    a = least_median_start(p, a, seed)
    for _ in range(iterations):
        d = sampson_distance(a, p)
        s = robust_scale(d[np.isfinite(d)])
        if not s > 1e-12:  # an exact fit of most points: the rest are outliers
            on = d <= 1e-9
            if np.count_nonzero(on) >= 10:
                w = on.astype(np.float64)
            break
        t = d / (4.685 * s)
        w_new = np.where(t < 1, (1 - t * t) ** 2, 0.0)
        if np.count_nonzero(w_new) < 10:
            break
        w = w_new
        a = taubin(*scatter(p, w))
    return a, w


def principal_frames(a: Array) -> Array:
    """Eigenvectors (columns, right-handed) of the 3x3 part of the quadric ``a``."""
    A, B, C, D, E, F = a[:6]
    Q = np.array([[A, D, E], [D, B, F], [E, F, C]])
    _, vecs = np.linalg.eigh(Q)
    if np.linalg.det(vecs) < 0:
        vecs[:, 0] = -vecs[:, 0]
    return vecs
