"""Hyperboloid of two sheets ``x^2/a^2 + y^2/b^2 - z^2/c^2 = -1`` and its maps.

The two sheets are ``z >= c`` and ``z <= -c``, mirror images in the plane ``z = 0``. Every
chart covers **one sheet**, the one of its chart centre: the upper sheet ``z > 0`` by default
(centre at the vertex ``(0, 0, c)``); a chart centre on the lower sheet gives the mirror image
``z -> -z`` of the same map (``inverse`` returns NaN for points on the other sheet).

The circular hyperboloid (``a == b``) is the surface of revolution ``z(r) = c sqrt(1 + r^2/a^2)``.
With ``rho = r / a``, ``beta = c / a`` and ``kappa = sqrt(1 + beta^2)`` its metric
``(1 + z'(r)^2) dr^2 + r^2 dphi^2`` becomes ``(r / R)^2 (dR^2 + R^2 dphi^2)`` with the
conformal radius ``R(r)``, ``d ln R / d ln r = S = sqrt(1 + beta^2 tau^2)``,
``tau^2 = rho^2 / (1 + rho^2)`` (``tau = tanh s`` for ``r = a sinh s``). In closed form
(see :func:`conformal_radius`)::

    ln(R / r) = ln(2 / (sqrt(1 + rho^2) (1 + S))) + kappa (atanh(S / kappa) - atanh(1 / kappa))

which is evaluated as a sum of ``log1p`` terms without cancellation (relative error of ``R`` a
few ulps times ``kappa ln(rho)``). ``R = r + O(r^3)`` at the vertex (unit scale there) and
``R ~ a e^G rho^kappa`` far from it (``G = kappa ln(2 kappa/(1 + kappa)) - ln((1 + kappa)/2)``),
so the conformal plane grows like the power ``kappa`` of the distance from the axis and flat
lengths shrink on the steep sides (the scale ``r / R`` falls like ``rho^(1 - kappa)``), as on
the paraboloid. For ``c >> a`` this is steep: keep chart centres and patterns within a few
``a`` of the axis, or ``R`` overflows.

* ``conformal`` (circular, ``a == b``): ``Z = R(r) (cos phi, sin phi)`` maps conformally onto
  the sheet with scale ``r / R``. Flat coordinates are ``lambda0 (Z - Z0)``, ``Z0`` the chart
  centre and ``lambda0 = r0 / R(r0)`` the scale there, so the scale is exactly 1 at the
  centre. The flat axes keep the global orientation (``u`` along ``+x``, ``v`` along ``+y`` at
  the vertex) wherever the centre is. The inverse ``r(R)`` is found by Newton's method on
  ``ln r`` (see :func:`conformal_radius_inverse`).
* ``stretched`` (any ``a, b``): no closed-form conformal map of an elliptic hyperboloid is
  known. This map composes the conformal map of the circular hyperboloid with ``m = sqrt(a b)``
  (and the same ``c``) with the stretch ``x *= a / m, y *= b / m``, which carries it onto this
  one. Its angle distortion (``sigma1 / sigma2`` up to ``max(a, b) / min(a, b)``, exactly
  that at the vertex, where it keeps areas) is reported by :func:`meshmap.distortion`, not
  hidden; for ``a == b`` it is the conformal map.

Each sheet is convex, with Gaussian curvature
``K = 1 / (a^2 b^2 c^2 (x^2/a^4 + y^2/b^4 + z^2/c^4)^2) > 0``, so no isometric map of any part
of it exists; for ``a == b`` the conformal map is the least-distortion one.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from meshmap.analytic import Chart, ParamSpec
from meshmap.surface import Array, Domain
from meshmap.surfaces.hyperboloid import Hyperboloid
from meshmap.surfaces.quadric import CircularConformalMap, StretchedMap, radial_jacobian
from meshmap.tolerances import SUPPORT

_EPS = float(np.finfo(np.float64).eps)


# --- the conformal radius of z = c sqrt(1 + r^2 / a^2) ---------------------------------------
def _log_ratio(rho: Array, beta: float) -> tuple[Array, Array]:
    """``L = ln(R / r)`` and ``S = d ln R / d ln r`` at ``rho = r / a`` (``beta = c / a``).

    ``L = (kappa - 1)/2 log1p(rho^2) - log1p(e/2) + kappa/2 (log1p(e/(1 + kappa))
    + log1p((kappa - 1) tau^2 / (2 + e)))`` with ``e = S - 1 = beta^2 tau^2 / (S + 1)``: the
    module's closed form with every logarithm of a ratio close to 1 written as ``log1p``.
    """
    kappa = math.hypot(1.0, beta)
    km1 = beta * beta / (kappa + 1.0)  # kappa - 1
    rho2 = rho * rho
    t2 = rho2 / (1.0 + rho2)
    S = np.sqrt(1.0 + (beta * beta) * t2)
    e = (beta * beta) * t2 / (S + 1.0)
    L = (0.5 * km1) * np.log1p(rho2) - np.log1p(0.5 * e) + (0.5 * kappa) * (
        np.log1p(e * (1.0 / (1.0 + kappa))) + np.log1p(km1 * t2 / (2.0 + e))
    )
    return L, S


def conformal_radius(r: ArrayLike, a: float, c: float) -> Array:
    """Conformal radius ``R(r)`` of the circular two-sheet hyperboloid ``z = c sqrt(1 + r^2/a^2)``.

    Parameters
    ----------
    r : array_like
        Distances from the axis, ``>= 0``.
    a, c : float
        The hyperboloid's parameters (``a = b``).

    Returns
    -------
    ndarray
        ``R(r)`` with ``d ln R / dr = sqrt(1 + z'(r)^2) / r`` (conformality), ``R = r + O(r^3)``
        and ``R >= r``; closed form (module docstring).
    """
    r = np.asarray(r, dtype=np.float64)
    L, _ = _log_ratio(r / a, c / a)
    return r * np.exp(L)


def _radial_scale(R: Array, m: float, beta: float) -> tuple[Array, Array, Array]:
    """``lambda = r / R``, ``r`` and ``S`` at the conformal radius ``R`` (Newton on ``ln r``).

    ``h(l) = l + L(e^l / m) - ln R`` is increasing (``h' = S`` in ``[1, kappa)``) and convex
    in ``l = ln r``, and it has two upper bounds on its root: ``r <= R`` (``L >= 0``) and the
    asymptote ``ln(R / m) >= kappa ln rho + G`` with
    ``G = kappa ln(2 kappa / (1 + kappa)) - ln((1 + kappa) / 2)`` (``ln R - kappa ln rho``
    decreases to ``G``). Newton's method started at the smaller one decreases monotonically to
    the root (a handful of iterations; up to 60 are allowed). ``lambda`` is updated
    multiplicatively so that it keeps full relative precision.
    """
    kappa = math.hypot(1.0, beta)
    G = kappa * math.log(2.0 * kappa / (1.0 + kappa)) - math.log(0.5 * (1.0 + kappa))
    Rs = np.maximum(np.asarray(R, dtype=np.float64), 1e-300 * m)
    with np.errstate(over="ignore", divide="ignore"):
        ell_R = np.log(Rs)
        ell_up = np.log(m) + (np.log(Rs * (1.0 / m)) - G) * (1.0 / kappa)
    ell = np.minimum(ell_R, ell_up)  # ln r
    lam = np.exp(ell - ell_R)
    for _ in range(60):
        L, S = _log_ratio(lam * Rs * (1.0 / m), beta)
        # h = ln r + L - ln R = ln(lambda) + L
        step = (np.log(lam) + L) / S
        lam = lam * np.exp(-step)
        # h is a difference of two terms of size ~|L|: its rounding is ~eps (1 + |L|)
        if not np.any(np.abs(step) > 1e-15 + 8 * _EPS * L):
            break
    r = lam * Rs
    _, S = _log_ratio(r * (1.0 / m), beta)
    return lam, r, S


def conformal_radius_inverse(R: ArrayLike, a: float, c: float) -> Array:
    """Inverse of :func:`conformal_radius`: the ``r`` with ``R(r) = R`` (about 1e-15 relative)."""
    _, r, _ = _radial_scale(np.asarray(R, dtype=np.float64), a, c / a)
    return r


# --- the shape -------------------------------------------------------------------------------
class HyperboloidTwoSheets(Hyperboloid):
    """Hyperboloid of two sheets ``x^2/a^2 + y^2/b^2 - z^2/c^2 = -1``, vertices ``(0, 0, +-c)``.

    Parameters
    ----------
    a, b : float
        Semi-axes of the cross-section ``x^2/a^2 + y^2/b^2 = 1`` at height ``z = c sqrt(2)``
        (``b`` defaults to ``a``, the circular hyperboloid).
    c : float
        Distance of the vertices from the origin.

    Notes
    -----
    Standard form ``d = (1/a^2, 1/b^2, -1/c^2)``, ``b = 0``, ``c = +1``. The implicit value is
    negative inside each sheet's bowl (around the axis beyond the vertex), so normals point
    away from the axis and towards the plane ``z = 0`` (down on the upper sheet), as on the
    paraboloid. The charts cover one sheet (module docstring).
    """

    name = "hyperboloid-two-sheets"
    equation = "x^2/a^2 + y^2/b^2 - z^2/c^2 = -1"
    TWO_PARTS = True
    PARAMS = (
        ParamSpec("a", "semi-axis along x of the cross-section at height z = c sqrt(2)"),
        ParamSpec("b", "semi-axis along y (defaults to a: circular)", default_from="a"),
        ParamSpec("c", "distance of the vertices (0, 0, +-c) from the origin"),
    )
    EXAMPLES = (
        {"a": 1.0, "c": 1.0},
        {"a": 2.0, "c": 0.5},
        {"a": 0.5, "c": 2.0},
        {"a": 1.0, "c": 0.1},
        {"a": 1.0, "b": 2.0, "c": 1.0},
        {"a": 2.0, "b": 0.5, "c": 1.5},
    )

    CONSTANT = 1.0

    def nearest(self, p: Array) -> Array:
        """Exact nearest points: :func:`~meshmap.numerics.quadric_nearest`, then
        :func:`~meshmap.surfaces.hyperboloid.polish_nearest` for points with several nearest
        points (on the plane ``z = 0``, equidistant from both sheets, the upper sheet's is
        returned; on the axis beyond a vertex's centre of curvature a circle ties)."""
        p = np.asarray(p, dtype=np.float64)
        out = super().nearest(p)
        # On the axis the vertex is always a stationary point; at (and near) the vertex's
        # centre of curvature the minimum is so flat that the root above may stop short of it.
        on_axis = (p[..., 0] == 0) & (p[..., 1] == 0)
        if np.any(on_axis):
            vertex = np.zeros(p.shape)
            vertex[..., 2] = np.where(p[..., 2] < 0, -self.params["c"], self.params["c"])
            closer = on_axis & (
                np.linalg.norm(vertex - p, axis=-1) <= np.linalg.norm(out - p, axis=-1)
            )
            out = np.where(closer[..., None], vertex, out)
        return out

    def default_center(self) -> Array:
        """The vertex of the upper sheet, ``(0, 0, c)``."""
        return np.array([0.0, 0.0, self.params["c"]])

    def support(self, d: Array) -> tuple[float, Array | None]:
        """Support function of the upper sheet ``z >= c`` (the one the charts cover by default).

        On ``(a sinh s cos t, b sinh s sin t, c cosh s)``, ``s >= 0``, the best ``t`` gives
        ``h sinh s + c d_z cosh s`` with ``h = sqrt(a^2 d_x^2 + b^2 d_y^2)``. It is bounded
        iff ``d_z < 0`` and ``h <= c |d_z|``: for ``h < c |d_z|`` (beyond ``SUPPORT``)
        ``sup = -sqrt(q)``, ``q = c^2 d_z^2 - h^2``, at ``(a^2 d_x, b^2 d_y, -c^2 d_z) /
        sqrt(q)``; for ``h = c |d_z|`` (``d`` normal to an asymptote) ``sup = 0`` is
        approached at infinity but not attained, and ``(0.0, None)`` is returned.
        """
        d, n = self._direction(d)
        if n == 0:
            return 0.0, self.default_center()
        a, b, c = self.params["a"], self.params["b"], self.params["c"]
        h = math.hypot(a * d[0], b * d[1])
        cz = -c * d[2]  # c |d_z| when pointing down
        if not cz > 0 or h > cz * (1 + SUPPORT):
            return math.inf, None
        if h >= cz * (1 - SUPPORT):
            return 0.0, None
        r = math.sqrt((cz - h) * (cz + h))
        return -r, np.array([a * a * d[0] / r, b * b * d[1] / r, c * cz / r])


# --- maps --------------------------------------------------------------------------------
class HyperboloidTwoConformal(CircularConformalMap, Chart):
    """Conformal map of one sheet of the circular hyperboloid (``a == b``), scale 1 at the centre.

    Flat ``(u, v) = lambda0 (Z - Z0)`` with ``Z = R(r) (cos phi, sin phi)`` (module
    docstring). Covers the sheet of the chart centre. Only for ``a == b``: no closed-form
    conformal map of an elliptic hyperboloid exists (use ``stretched``).
    """

    name = "conformal"
    kind = "conformal"
    source = "conformal radius of the hyperboloid of revolution (closed form)"
    description = (
        "conformal, on the sheet of the chart centre; scale 1 at the centre, r/R(r) relative"
        " to it elsewhere (R grows like r^sqrt(1 + c^2/a^2) away from the vertex)"
    )

    def __init__(self, shape: HyperboloidTwoSheets, center: Array) -> None:
        super().__init__(shape, center)
        a, b, c = shape.params["a"], shape.params["b"], shape.params["c"]
        m = math.sqrt(a * b)
        #: the circular hyperboloid the map is built on (``a = b = m``), ``beta = c / m``
        self.m, self.c, self.beta = m, c, c / m
        #: the stretch carrying it onto this hyperboloid
        self.sx, self.sy = a / m, b / m
        #: the sheet covered (+1 upper, -1 lower); the mirror flips the orientation
        self.sign = -1.0 if center[2] < 0 else 1.0
        self.orientation = -self.sign  # du x dv points up on the upper sheet, into the bowl
        self.Z0 = self._to_z(np.asarray(center, dtype=np.float64)[None, :])[0]
        r0 = math.hypot(center[0] / self.sx, center[1] / self.sy)
        L0, _ = _log_ratio(np.array(r0 / m), self.beta)
        self.lam0 = float(np.exp(-L0))

    surface_words = "an elliptic hyperboloid"

    def _to_z(self, p: Array) -> Array:
        """Local surface points -> isothermal coordinates ``Z = (x, y) R(r) / r`` (unstretched)."""
        xr, yr = p[..., 0] / self.sx, p[..., 1] / self.sy
        L, _ = _log_ratio(np.hypot(xr, yr) * (1.0 / self.m), self.beta)
        k = np.exp(L)
        out = np.empty(p.shape[:-1] + (2,))
        out[..., 0] = xr * k
        out[..., 1] = yr * k
        return out

    def evaluate(self, uv: Array, jacobian: bool = True) -> tuple[Array, Array | None]:
        """Points and Jacobians (closed form given ``lambda = r / R`` from the Newton solve)."""
        m, c, inv0 = self.m, self.c, 1.0 / self.lam0
        zx = self.Z0[0] + uv[..., 0] * inv0
        zy = self.Z0[1] + uv[..., 1] * inv0
        lam, r, S = _radial_scale(np.hypot(zx, zy), m, self.beta)
        lx, ly = lam * zx, lam * zy
        q = np.hypot(m, r)  # sqrt(m^2 + r^2)
        p = np.empty(uv.shape[:-1] + (3,))
        p[..., 0] = self.sx * lx
        p[..., 1] = self.sy * ly
        p[..., 2] = (self.sign * c / m) * q
        if not jacobian:
            return p, None
        # d(lambda Z)/dZ = lambda (I - mu Z Z^T), mu = beta^2 lambda^2 / (S (S + 1) (m^2 + r^2));
        # dz/dZ = (c / m) lambda^2 Z / (S sqrt(m^2 + r^2))
        g = lam * inv0
        mu = (self.beta * self.beta) * lam * lam / (S * (S + 1.0) * q * q)
        dz = (self.sign * c / m) * lam * g / (S * q)
        return p, radial_jacobian(uv.shape[:-1], self.sx, self.sy, g, mu, dz, zx, zy)

    def inverse(self, p: Array) -> Array:
        """Flat coordinates ``lambda0 (Z(p) - Z0)`` (closed form); NaN on the other sheet."""
        out = (self._to_z(p) - self.Z0) * self.lam0
        other = self.sign * p[..., 2] < 0
        if np.any(other):
            out[other] = np.nan
        return out

    def scale(self, uv: Array) -> Array:
        """(..., 2) -> (...,) the conformal scale ``lambda / lambda0`` (circular hyperboloid)."""
        zx = self.Z0[0] + uv[..., 0] / self.lam0
        zy = self.Z0[1] + uv[..., 1] / self.lam0
        lam, _, _ = _radial_scale(np.hypot(zx, zy), self.m, self.beta)
        return lam / self.lam0

    def domain(self) -> Domain:
        side = "upper" if self.sign > 0 else "lower"
        return Domain(
            description=(
                f"the whole plane, onto the {side} sheet; infinity is the open end of the sheet"
            )
        )

    def sample_box(self) -> tuple[tuple[float, float], tuple[float, float]]:
        h = self.m
        return (-h, h), (-h, h)


class HyperboloidTwoStretched(StretchedMap, HyperboloidTwoConformal):
    """Any two-sheet hyperboloid: the conformal map of the circular one with ``m = sqrt(a b)``,
    stretched by ``x *= a / m, y *= b / m``.

    No closed-form conformal map of an elliptic hyperboloid exists; this one's angle distortion
    (``sigma1 / sigma2`` up to ``max(a, b) / min(a, b)``, exactly that at the vertex, where it
    keeps areas) is reported by the distortion summary, not hidden. Kept available when
    ``a == b``, where it is the conformal map (and declares so), but ``auto`` then prefers
    ``conformal``.
    """

    source = "conformal map of the two-sheet hyperboloid with a = b = sqrt(ab), stretched"
    description = (
        "not conformal unless a = b: the circular hyperboloid's conformal map, stretched by"
        " (a, b)/sqrt(ab); angle distortion up to max(a, b)/min(a, b)"
    )


HyperboloidTwoSheets.CHARTS = {
    "conformal": HyperboloidTwoConformal,
    "stretched": HyperboloidTwoStretched,
}
SHAPE = HyperboloidTwoSheets
