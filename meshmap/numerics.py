"""Small numerical tools shared by the surfaces and solvers: tangent frames, periodic integrals,
roots, many small linear systems at once."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike, NDArray

Array = NDArray[np.float64]


def finite_rows(a: Array) -> Array | None:
    """Which rows of a 2-D array hold only finite values; None when every row does.

    One sum answers for a clean array (NaN and inf propagate through it), so the usual case
    costs a fraction of the elementwise test, which runs only when the sum is not finite (a
    bad row, or finite values so large that their sum overflows).
    """
    with np.errstate(over="ignore", invalid="ignore"):
        if np.isfinite(np.sum(a)):
            return None
    return np.isfinite(a).all(axis=1)


def extent(points: Array, chunk: int = 1 << 15) -> Array:
    """The sides ``max - min`` (3,) of the bounding box of (n, 3) ``points`` (n >= 1).

    Column by column over chunks that stay in the cache: half the time of
    ``np.ptp(points[:, k])`` for each column (20 ms against 40 ms at 5M points), and a
    tenth of ``np.ptp(points, axis=0)``.

    Examples
    --------
    >>> extent(np.array([[0.0, 1.0, 2.0], [3.0, -1.0, 2.0]])).tolist()
    [3.0, 2.0, 0.0]
    """
    lo = np.full(points.shape[1], np.inf)
    hi = np.full(points.shape[1], -np.inf)
    for start in range(0, len(points), chunk):
        block = points[start:start + chunk]
        for k in range(points.shape[1]):
            lo[k] = min(lo[k], block[:, k].min())
            hi[k] = max(hi[k], block[:, k].max())
    return hi - lo


def median(values: ArrayLike) -> float:
    """The median of ``values`` (flattened), as :func:`numpy.median` gives it (the mean of the
    two middle values for an even count; NaN when any value is NaN or there is none), by the
    same partition, without the import of ``numpy.ma`` (10-17 ms) that the first
    :func:`numpy.median` of a process pays; nothing else a fit runs needs it.

    Examples
    --------
    >>> median([3.0, 1.0, 2.0]), median([4.0, 1.0, 3.0, 2.0])
    (2.0, 2.5)
    """
    a = np.asarray(values, dtype=np.float64).ravel()
    n = len(a)
    if n == 0:
        return math.nan
    k = n // 2
    # the largest last too: NaN sorts after every number, so it is there when there is one
    part = np.partition(a, [k - 1, k, n - 1] if n % 2 == 0 else [k, n - 1])
    if np.isnan(part[-1]):
        return math.nan
    return float(part[k]) if n % 2 else float((part[k - 1] + part[k]) / 2)


def solve_spd_many(S: Array, b: Array) -> tuple[Array, Array]:
    """Solve many small symmetric positive definite systems ``S[:, :, r] x[:, r] = b[:, r]``
    by Cholesky, vectorised across the systems.

    numpy's batched ``linalg.solve`` makes one LAPACK call per system, whose overhead
    dominates for systems of a few unknowns; here each step of the factorisation and of the
    two triangular solves is one array operation over all the systems, so the cost is a few
    dozen passes over the batch: several times faster than LAPACK's for tens of thousands of
    systems of 2 to 6 unknowns, about as fast for a few hundred.

    Parameters
    ----------
    S : (n, n, N) array
        The matrices, the systems' index last (only the lower triangle is read).
    b : (n, N) or (n, r, N) array
        The right-hand sides (``r`` of them per system).

    Returns
    -------
    x : array shaped as ``b``
        The solutions; 0 where a system is not numerically positive definite.
    pivots : (n, N) array
        The factorisation's pivots ``L_jj^2``: a system is positive definite when all of its
        are > 0, and their product is its determinant (a pivot that is not > 0 is kept as it
        came, the later ones of that system are meaningless).

    Examples
    --------
    >>> S = np.array([[4.0, 2.0], [2.0, 3.0]])[:, :, None]
    >>> x, pivots = solve_spd_many(S, np.array([[2.0], [1.0]]))
    >>> x.ravel().round(12).tolist(), pivots.ravel().tolist(), float(np.prod(pivots))
    ([0.5, 0.0], [4.0, 2.0], 8.0)
    """
    n = len(S)
    L: list[list[Array]] = [[] for _ in range(n)]  # L[i][j], j <= i
    pivots = np.empty((n, S.shape[-1]))
    with np.errstate(invalid="ignore", divide="ignore"):
        for i in range(n):
            for j in range(i + 1):
                acc = S[i, j].copy()
                for k in range(j):
                    acc -= L[i][k] * L[j][k]
                if j < i:
                    L[i].append(acc / L[j][j])
                else:  # the pivot
                    pivots[i] = acc
                    L[i].append(np.sqrt(np.where(acc > 0, acc, 1.0)))
        y: list[Array] = []  # L y = b
        for i in range(n):
            acc = b[i].copy()
            for k in range(i):
                acc -= L[i][k] * y[k]
            y.append(acc / L[i][i])
        x: list[Array] = [np.empty(0)] * n  # L^T x = y
        for i in reversed(range(n)):
            acc = y[i].copy()
            for k in range(i + 1, n):
                acc -= L[k][i] * x[k]
            x[i] = acc / L[i][i]
    out = np.array(x)
    out[..., ~np.all(pivots > 0, axis=0)] = 0.0
    return out, pivots


def tangent_frame(n: Array) -> Array:
    """Right-handed orthonormal frame ``[e1, e2, n]`` (columns) for a unit vector ``n``.

    The frame is the minimal rotation taking ``z`` to ``n``, so for ``n = +z`` the tangent
    directions are ``x`` and ``y``; for ``n = -z`` they are ``x`` and ``-y``.
    """
    n = np.asarray(n, dtype=np.float64)
    n = n / np.linalg.norm(n)
    z = np.array([0.0, 0.0, 1.0])
    c = float(n @ z)
    if c < -1.0 + 1e-12:
        return np.array([[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]])
    k = np.cross(z, n)
    kx = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    rot = np.eye(3) + kx + kx @ kx / (1.0 + c)
    return rot


def rotate(matrix: Array, vectors: Array) -> Array:
    """``matrix @ v`` for each vector ``v`` along the last axis of ``(..., 3)``.

    Written out by components: a large ``(N, 3) @ (3, 3)`` product goes to multithreaded BLAS,
    which stalls badly on a loaded two-core machine, while nine fused multiply-adds over
    ``(N,)`` arrays take a steady few milliseconds per million vectors.
    """
    x, y, z = vectors[..., 0], vectors[..., 1], vectors[..., 2]
    out = np.empty(np.broadcast_shapes(vectors.shape, (3,)))
    for i in range(3):
        m0, m1, m2 = matrix[i]
        out[..., i] = m0 * x + m1 * y + m2 * z
    return out


def rotate_jacobian(matrix: Array, jac: Array) -> Array:
    """``matrix @ J`` for ``(..., 3, 2)`` Jacobians (each column rotated by :func:`rotate`)."""
    out = np.empty(jac.shape)
    for k in range(jac.shape[-1]):
        out[..., k] = rotate(matrix, jac[..., k])
    return out


class PeriodicIntegral:
    """``F(t) = integral_0^t f`` of a smooth positive function with period ``2 pi``.

    Evaluated to near machine precision by composite Gauss-Legendre quadrature on a table of
    panels; :meth:`inverse` solves ``F(t) = s`` by Newton's method from the tabulated values.
    A constant ``f`` (the circular cases) takes an exact fast path.

    Parameters
    ----------
    f : callable
        Vectorised ``f(t) > 0``.
    constant : float, optional
        When given, ``f`` is this constant and no quadrature is done.
    panels, nodes : int
        Quadrature table size.
    """

    def __init__(
        self,
        f: Callable[[Array], Array],
        constant: float | None = None,
        panels: int = 128,
        nodes: int = 10,
    ) -> None:
        self.f = f
        self.constant = constant
        if constant is not None:
            self.total = 2 * math.pi * constant
            return
        x, w = np.polynomial.legendre.leggauss(nodes)
        self._x = (x + 1.0) / 2.0
        self._w = w / 2.0
        self.h = 2 * math.pi / panels
        starts = np.arange(panels) * self.h
        vals = f(starts[:, None] + self.h * self._x[None, :]) @ self._w * self.h
        self._table = np.concatenate([[0.0], np.cumsum(vals)])
        self.total = float(self._table[-1])
        self._starts = np.concatenate([starts, [2 * math.pi]])

    def __call__(self, t: Array) -> Array:
        """``F(t)`` for any real ``t`` (extended by periodicity: F(t + 2 pi) = F(t) + total)."""
        t = np.asarray(t, dtype=np.float64)
        if self.constant is not None:
            return self.constant * t
        turns = np.floor(t / (2 * math.pi))
        tr = t - turns * 2 * math.pi
        k = np.minimum((tr / self.h).astype(np.intp), len(self._starts) - 2)
        tau = tr - self._starts[k]
        nodes = self._starts[k][..., None] + tau[..., None] * self._x
        partial = (self.f(nodes) @ self._w) * tau
        return turns * self.total + self._table[k] + partial

    def inverse(self, s: Array, iterations: int = 6) -> Array:
        """Solve ``F(t) = s`` for ``t``."""
        s = np.asarray(s, dtype=np.float64)
        if self.constant is not None:
            return s / self.constant
        turns = np.floor(s / self.total)
        sr = s - turns * self.total
        t = np.interp(sr, self._table, self._starts)
        for _ in range(iterations):
            step = (self(t) - sr) / self.f(t)
            t = t - step
            if np.all(np.abs(step) < 1e-15 * (1 + np.abs(t))):
                break
        return t + turns * 2 * math.pi


def wrap_centered(x: Array, period: float) -> Array:
    """``x`` reduced modulo ``period`` into ``(-period/2, period/2]``."""
    half = 0.5 * period
    return half - np.mod(half - x, period)


class PeriodicInverse:
    """Fast inverse ``t(s)`` of a :class:`~meshmap.numerics.PeriodicIntegral` ``s = F(t)``.

    :meth:`PeriodicIntegral.inverse` runs several Newton steps, each a full Gauss-Legendre
    evaluation; that is accurate but slow for millions of points. This class tabulates
    ``t(s)`` on a uniform grid in ``s`` with its exact slopes ``dt/ds = 1 / f(t)`` and
    interpolates by cubic Hermite polynomials. The table is refined (up to ``max_panels``)
    until the interpolation error measured at every panel midpoint is below ``tol``; if that
    is not reached (a very eccentric integrand) each evaluation is polished by Newton steps
    on ``F`` itself. A constant integrand (the circular cases) is inverted exactly.

    Parameters
    ----------
    integral : PeriodicIntegral
        The integral ``F`` to invert.
    tol : float
        Target absolute error in ``t`` (radians).
    max_panels : int
        Largest table size tried.

    Attributes
    ----------
    total : float
        The period of ``s`` (``F(2 pi)``).
    n, step : int, float
        Number of table panels and their width in ``s`` (not set for a constant integrand).
    coef : (n, 4) float
        Cubic coefficients of ``t`` in the panel's local variable ``tau`` in [0, 1].
    error : float
        Largest interpolation error measured at the panel midpoints.
    polish : bool
        Whether evaluations finish with Newton steps (the table alone missed ``tol``).
    """

    def __init__(
        self, integral: PeriodicIntegral, tol: float = 2e-14, max_panels: int = 1 << 16
    ) -> None:
        self.integral = integral
        self.total = integral.total
        self.polish = False
        if integral.constant is not None:
            return
        n = 1024
        while True:
            coef, err = self._table(n)
            if err <= tol or n >= max_panels:
                break
            # the Hermite error falls like n^-4: jump to the predicted size (at least double)
            want = n * (err / tol) ** 0.25 * 1.2
            if want > max_panels and err < 1e-8:
                break  # out of reach: one Newton step per evaluation will finish the job
            n = min(max_panels, max(2 * n, 1 << math.ceil(math.log2(want))))
        self.n = n
        self.step = self.total / n
        self.coef = coef
        self.error = err
        self.polish = err > tol

    def _table(self, n: int) -> tuple[Array, float]:
        """Hermite coefficients ``(n, 4)`` on ``n`` panels and the midpoint error."""
        integral = self.integral
        step = self.total / n
        s = np.arange(n + 1) * step
        t = integral.inverse(s)
        m = step / integral.f(t)  # slopes dt/ds scaled to the unit panel
        dt = np.diff(t)
        coef = np.stack(
            [t[:-1], m[:-1], 3 * dt - 2 * m[:-1] - m[1:], m[:-1] + m[1:] - 2 * dt], axis=-1
        )
        mid = coef[:, 0] + 0.5 * (coef[:, 1] + 0.5 * (coef[:, 2] + 0.5 * coef[:, 3]))
        err = float(np.max(np.abs(mid - integral.inverse(s[:-1] + 0.5 * step))))
        return coef, err

    def __call__(self, s: Array) -> Array:
        """``t`` with ``F(t) = s`` for any real ``s`` (periodic extension)."""
        s = np.asarray(s, dtype=np.float64)
        integral = self.integral
        if integral.constant is not None:
            return s / integral.constant
        turns = np.floor(s / self.total)
        x = (s - turns * self.total) / self.step
        k = np.minimum(x.astype(np.intp), self.n - 1)
        tau = x - k
        c = self.coef[k]
        t = c[..., 0] + tau * (c[..., 1] + tau * (c[..., 2] + tau * c[..., 3]))
        t += turns * (2 * math.pi)
        if self.polish:
            for _ in range(4):
                step = (integral(t) - s) / integral.f(t)
                t -= step
                if not np.max(np.abs(step), initial=0.0) > 1e-8:
                    break  # Newton is quadratic: the next step would be ~1e-16
        return t


def quadric_nearest(
    p: Array, d: Array, b: Array, c: float, iterations: int = 200, nudge: bool = True
) -> Array:
    """Nearest points on the standard-form quadric ``x^T diag(d) x + 2 b.x + c = 0``.

    The Lagrange condition gives ``x(mu) = (p - mu b) / (1 + mu d)``; on the interval where
    ``I + mu diag(d)`` is positive definite the stationary point is the global minimiser of
    distance among surface points and ``g(x(mu))`` is strictly decreasing, so the root is
    unique. It is found by Newton's method safeguarded with bisection, vectorised.
    Points equidistant from several surface points (on an axis) are nudged by 1e-9 of the
    shape's size and one of the nearest points is returned.
    """
    p = np.asarray(p, dtype=np.float64)
    shape = p.shape
    p = p.reshape(-1, 3)
    d = np.asarray(d, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    lo_lim = max([-1.0 / di for di in d if di > 0], default=-math.inf)
    hi_lim = min([-1.0 / di for di in d if di < 0], default=math.inf)

    def dot_b(x: Array) -> Array:  # x @ b by components (a BLAS call stalls here)
        return x[:, 0] * b[0] + x[:, 1] * b[1] + x[:, 2] * b[2]

    def g_of(pa: Array, mu: Array) -> tuple[Array, Array]:
        den = 1.0 + mu[:, None] * d
        x = (pa - mu[:, None] * b) / den
        w = d * x + b
        g = np.sum(d * x * x, axis=1) + 2 * dot_b(x) + c
        dg = -2.0 * np.sum(w * w / den, axis=1)
        return g, dg

    g0 = np.sum(d * p * p, axis=1) + 2 * dot_b(p) + c
    lo = np.where(g0 > 0, 0.0, lo_lim)
    hi = np.where(g0 > 0, hi_lim, 0.0)
    mu = np.zeros(len(p))
    act = np.arange(len(p))  # the points whose root is not converged yet
    for _ in range(iterations):
        m, la, ha = mu[act], lo[act], hi[act]
        g, dg = g_of(p[act], m)
        la = np.where(g > 0, m, la)
        ha = np.where(g <= 0, m, ha)
        with np.errstate(divide="ignore", invalid="ignore"):
            step = g / dg
        new = m - step
        # a converged step is kept even when rounding puts it on the bracket's edge
        done = np.abs(step) <= 1e-15 * np.maximum(1.0, np.abs(m))
        finite_lo = np.isfinite(la)
        finite_hi = np.isfinite(ha)
        with np.errstate(invalid="ignore"):
            mid = np.where(
                finite_lo & finite_hi,
                0.5 * (la + ha),
                np.where(finite_lo, np.maximum(2 * np.abs(la), 1.0) + la,
                         ha - np.maximum(2 * np.abs(ha), 1.0)),
            )
        bad = ~done & (~np.isfinite(new) | (new <= la) | (new >= ha))
        new = np.where(bad, mid, new)
        # or the bracket has closed on the root (Newton's step is then rounding noise)
        done |= (ha - la) <= 1e-15 * np.maximum(1.0, np.abs(m))
        mu[act], lo[act], hi[act] = new, la, ha
        act = act[~done]
        if len(act) == 0:
            break
    x = (p - mu[:, None] * b) / (1.0 + mu[:, None] * d)
    # Points on a symmetry axis have no unique nearest point: the root sits at a pole.
    scale = 1.0 / math.sqrt(max(np.max(np.abs(d)), 1e-300))
    gx = np.sum(d * x * x, axis=1) + 2 * dot_b(x) + c
    grad = np.linalg.norm(d * x + b, axis=1) * 2
    off = ~np.isfinite(gx) | (np.abs(gx) > 1e-9 * np.maximum(grad, 1e-300) * scale)
    if nudge and np.any(off):
        nudged = p[off] + 1e-9 * scale * np.array([1.0, 0.7, 0.3])
        near = quadric_nearest(nudged, d, b, c, iterations, nudge=False)
        # The root there sits next to a pole of 1 / (1 + mu d), where it is ill-conditioned;
        # a few Newton steps along the gradient put the (nearly nearest) point on the surface.
        for _ in range(4):
            w = d * near + b
            g = np.sum(d * near * near, axis=1) + 2 * near @ b + c
            near = near - (g / (4 * np.sum(w * w, axis=1)))[:, None] * 2 * w
        x[off] = near
    return x.reshape(shape)
