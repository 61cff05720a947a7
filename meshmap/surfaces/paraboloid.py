"""Paraboloid ``z = x^2/a^2 + y^2/b^2`` (eq. 14) and its maps.

* ``paper``: eq. (15) verbatim, ``[a sqrt(u) cos v, b sqrt(u) sin v, u]``: the height ``u``
  and the elliptic angle ``v``. Neither conformal nor isometric, and singular at the vertex.
* ``conformal`` (circular paraboloid, ``a == b``): isothermal coordinates of the surface of
  revolution ``z = r^2 / a^2``. Its metric ``q^2 dr^2 + r^2 dphi^2`` with
  ``q = sqrt(1 + 4 r^2 / a^4)`` becomes ``(r / R)^2 (dR^2 + R^2 dphi^2)`` with the conformal
  radius (see :func:`conformal_radius`)::

      R(r) = 2 r exp(q - 1) / (1 + q),      d ln R / dr = q / r,

  so ``Z = R (cos phi, sin phi)`` maps conformally onto the surface with scale ``r / R``:
  1 at the vertex, decreasing like ``exp(-2 r / a^2)`` far from it (the conformal plane is
  exponentially large: flat lengths shrink on the steep sides). Flat coordinates are
  ``lambda0 (Z - Z0)``, ``Z0`` the chart centre and ``lambda0 = r0 / R(r0)`` the scale there,
  so the scale is exactly 1 at the centre. The flat axes keep the global orientation (``u``
  along ``+x``, ``v`` along ``+y`` at the vertex) wherever the centre is.
* ``stretched`` (any ``a, b``): no closed-form conformal map of an elliptic paraboloid is
  known. This map composes the conformal map of the circular paraboloid of radius
  ``m = sqrt(a b)`` with the stretch ``x *= a / m, y *= b / m``, which carries that
  paraboloid onto this one. Its angle distortion (at most ``max(a, b) / min(a, b)``) is
  reported by :func:`meshmap.distortion`, not hidden; for ``a == b`` it is the conformal map.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from meshmap.analytic import Chart, ParamSpec
from meshmap.surface import Array, Domain
from meshmap.surfaces.quadric import (
    CircularConformalMap,
    QuadricShape,
    StretchedMap,
    radial_jacobian,
)
from meshmap.tolerances import SUPPORT


# --- the conformal radius of z = r^2 / A ---------------------------------------------------
def _p_of(r: Array, A: float) -> tuple[Array, Array, Array]:
    """``x = 4 r^2 / A^2``, ``q = sqrt(1 + x)`` and ``p = q - 1`` (without cancellation)."""
    x = (2.0 / A * r) ** 2
    q = np.sqrt(1.0 + x)
    return x, q, x / (q + 1.0)


def conformal_radius(r: ArrayLike, a: float) -> Array:
    """Conformal radius ``R(r) = 2 r exp(q - 1) / (1 + q)`` of the paraboloid ``z = r^2/a^2``.

    Parameters
    ----------
    r : array_like
        Distances from the axis, ``>= 0``.
    a : float
        The paraboloid's parameter (``z = r^2 / a^2``).

    Returns
    -------
    ndarray
        ``R(r)``, with ``q = sqrt(1 + 4 r^2 / a^4)``. ``R(r) = r + O(r^3)`` (unit scale at
        the vertex), ``d ln R / dr = q / r`` (conformality) and ``R(r) >= r``.
    """
    r = np.asarray(r, dtype=np.float64)
    _, _, p = _p_of(r, a * a)
    # R / r = 2 e^p / (2 + p) = exp(p - log1p(p / 2)), accurate for small and large p
    return r * np.exp(p - np.log1p(0.5 * p))


def _radial_scale(R: Array, A: float) -> tuple[Array, Array]:
    """``lambda = r / R`` and ``q`` at the conformal radius ``R`` (``z = r^2 / A``).

    Solves ``h(l) = ln R(e^l R) - ln R = l + p - log1p(p / 2) = 0`` for ``l = ln lambda``
    (the same as Newton on ``s = ln r``, shifted by ``ln R``): ``h' = q >= 1`` and
    ``h'' = (q^2 - 1) / q >= 0``, so ``h`` is increasing and convex. The start is an upper
    bound of the root, the smaller of ``r = R`` (``R(r) >= r``) and the ``r`` whose
    ``p = q - 1`` solves ``p - 1/p = T`` with ``T = ln(R / A)`` (``ln(1 - t) >= -t/(1 - t)``
    gives ``p - 1/p <= T`` at the root); the latter is tight to ``O(1 / T^2)`` for large
    ``R``. Halley's correction of the Newton step makes convergence cubic: at most 3
    iterations reach machine precision for every ``R`` from 0 to 1e300 (up to 8 are allowed
    as a safeguard). Vectorised; the loop is over iterations only.
    """
    shape = np.shape(R)
    Rs = np.maximum(np.reshape(R, -1), 1e-300 * A)  # 1-d, so that every `out=` is an array
    k2 = 4.0 / (A * A)
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        T = np.log(Rs * (1.0 / A))
        S = np.sqrt(T * T + 4.0)
        S -= T
        y = np.divide(2.0, S, out=S)  # the root of y - 1/y = T: an upper bound on p = q - 1
        r_up = y + 2.0
        r_up *= y
        np.sqrt(r_up, out=r_up)
        r_up *= 0.5 * A
        # lambda is updated multiplicatively, so it keeps full relative precision even where
        # |l| is large (ulp(l) alone would limit r to ~1e-14 relative for R ~ 1e200)
        lam = np.minimum(np.divide(r_up, Rs, out=r_up), 1.0)
        ell = np.log(lam)
    x = np.empty_like(lam)
    q = np.empty_like(lam)
    h = np.empty_like(lam)
    tmp = np.empty_like(lam)
    for _ in range(8):
        # x = 4 r^2 / A^2, q = sqrt(1 + x), p = x / (q + 1) (in tmp), all in place
        np.multiply(lam, Rs, out=x)
        x *= x
        x *= k2
        np.add(x, 1.0, out=q)
        np.sqrt(q, out=q)
        np.add(q, 1.0, out=tmp)
        np.divide(x, tmp, out=tmp)
        # h = l + p - log1p(p / 2); Newton step h / q
        np.multiply(tmp, 0.5, out=h)
        np.log1p(h, out=h)
        np.subtract(tmp, h, out=h)
        h += ell
        h /= q
        # Halley: divide by 1 - h h'' / (2 h'^2), with h'' / h' = x / q^2
        np.multiply(h, x, out=tmp)
        tmp /= q
        tmp /= q
        np.subtract(1.0, np.multiply(tmp, 0.5, out=tmp), out=tmp)
        np.maximum(tmp, 0.5, out=tmp)
        h /= tmp
        ell -= h
        np.negative(h, out=tmp)
        np.exp(tmp, out=tmp)
        lam *= tmp
        # the error after a step is about 0.05 step^3: 1e-7 leaves < 1e-22
        np.abs(h, out=h)
        if not np.any(h > 1e-7):
            break
    np.multiply(lam, Rs, out=x)
    x *= x
    x *= k2
    np.add(x, 1.0, out=q)
    np.sqrt(q, out=q)
    return lam.reshape(shape), q.reshape(shape)


def conformal_radius_inverse(R: ArrayLike, a: float) -> Array:
    """Inverse of :func:`conformal_radius`: the distance ``r`` from the axis with ``R(r) = R``.

    Parameters
    ----------
    R : array_like
        Conformal radii, ``>= 0``.
    a : float
        The paraboloid's parameter (``z = r^2 / a^2``).

    Returns
    -------
    ndarray
        ``r``, to about 1e-15 relative (Newton-Halley on ``ln r``, see :func:`_radial_scale`).
    """
    R = np.asarray(R, dtype=np.float64)
    lam, _ = _radial_scale(R, a * a)
    return lam * R


# --- the shape -------------------------------------------------------------------------------
class Paraboloid(QuadricShape):
    """Elliptic paraboloid ``z = x^2/a^2 + y^2/b^2`` (eq. 14), vertex at the origin.

    Parameters
    ----------
    a, b : float
        Semi-axes of the cross-section at height ``z = 1`` (``b`` defaults to ``a``, the
        circular paraboloid). Both must be > 0.

    Notes
    -----
    Standard form ``d = (1/a^2, 1/b^2, 0)``, ``b = (0, 0, -1/2)``, ``c = 0``. The implicit
    value is positive outside the bowl (below it), so normals point away from the axis and
    down.
    """

    name = "paraboloid"
    equation = "z = x^2/a^2 + y^2/b^2 (eq. 14)"
    PARAMS = (
        ParamSpec("a", "x semi-axis of the cross-section at height z = 1"),
        ParamSpec("b", "y semi-axis of the cross-section at height z = 1", default_from="a"),
    )
    EXAMPLES = ({"a": 1.0, "b": 1.0}, {"a": 2.0, "b": 2.0}, {"a": 1.0, "b": 2.0})
    AXIS_PARAMS = ("a", "b")

    @classmethod
    def axis_form_rhs(cls, p: Array) -> Array:
        """``z``: the paraboloid's equation ``x^2/a^2 + y^2/b^2 = z``."""
        return p[:, 2].copy()

    def validate(self) -> None:
        """a > 0 and b > 0."""
        self.require_positive("a", "b")

    def coefficients_local(self) -> tuple[Array, Array, float]:
        """Standard form ``x^2/a^2 + y^2/b^2 - z = 0``."""
        a, b = self.params["a"], self.params["b"]
        return np.array([1 / a**2, 1 / b**2, 0.0]), np.array([0.0, 0.0, -0.5]), 0.0

    @property
    def circular(self) -> bool:
        """Whether ``a == b`` (a paraboloid of revolution)."""
        return self.params["a"] == self.params["b"]

    def default_center(self) -> Array:
        """The vertex, ``(0, 0, 0)``."""
        return np.zeros(3)

    def support(self, d: Array) -> tuple[float, Array | None]:
        """Bounded only for ``d_z < -SUPPORT |d|``: ``sup = -(a^2 d_x^2 + b^2 d_y^2) / (4 d_z)``
        at ``x = -a^2 d_x / (2 d_z)``, ``y = -b^2 d_y / (2 d_z)``."""
        d, n = self._direction(d)
        if n == 0:
            return 0.0, self.default_center()
        if not d[2] < -SUPPORT * n:
            return math.inf, None
        a, b = self.params["a"], self.params["b"]
        x, y = -a * a * d[0] / (2 * d[2]), -b * b * d[1] / (2 * d[2])
        z = (x / a) ** 2 + (y / b) ** 2
        return float(d[0] * x + d[1] * y + d[2] * z), np.array([x, y, z])

    @property
    def size(self) -> float:
        """``max(a, b)``."""
        return max(self.params["a"], self.params["b"])


# --- maps --------------------------------------------------------------------------------
class ParaboloidPaper(Chart):
    """The paper's eq. (15), verbatim: ``[a sqrt(u) cos v, b sqrt(u) sin v, u]``.

    ``u`` is the height (``u >= 0``) and ``v`` the elliptic angle. Neither conformal nor
    isometric; singular at the vertex ``u = 0`` (the Jacobian blows up like ``1/sqrt(u)``).
    """

    name = "paper"
    kind = "none"
    source = "paper eq. (15)"
    description = (
        "height and elliptic angle; neither conformal nor isometric, singular at the vertex"
    )
    centred = False
    orientation = -1.0

    def evaluate(self, uv: Array, jacobian: bool = True) -> tuple[Array, Array | None]:
        """Points and Jacobians of eq. (15)."""
        a, b = self.shape.params["a"], self.shape.params["b"]
        u = uv[..., 0]
        cv, sv = np.cos(uv[..., 1]), np.sin(uv[..., 1])
        su = np.sqrt(u)
        p = np.empty(uv.shape[:-1] + (3,))
        p[..., 0] = a * su * cv
        p[..., 1] = b * su * sv
        p[..., 2] = u
        if not jacobian:
            return p, None
        with np.errstate(divide="ignore", invalid="ignore"):
            half = 0.5 / su
        jac = np.empty(uv.shape[:-1] + (3, 2))
        jac[..., 0, 0] = a * half * cv
        jac[..., 1, 0] = b * half * sv
        jac[..., 2, 0] = 1.0
        jac[..., 0, 1] = -a * su * sv
        jac[..., 1, 1] = b * su * cv
        jac[..., 2, 1] = 0.0
        return p, jac

    def inverse(self, p: Array) -> Array:
        """``u = z`` (clipped at 0), ``v = atan2(y / b, x / a)`` in ``(-pi, pi]``."""
        a, b = self.shape.params["a"], self.shape.params["b"]
        out = np.empty(p.shape[:-1] + (2,))
        out[..., 0] = np.maximum(p[..., 2], 0.0)
        out[..., 1] = np.arctan2(p[..., 1] / b, p[..., 0] / a)
        return out

    def domain(self) -> Domain:
        return Domain(
            u=(0.0, math.inf), v=(-math.pi, math.pi), periods=(None, 2 * math.pi),
            description="u >= 0 (the height), v in (-pi, pi] (periodic); singular at u = 0",
        )

    def seams(self) -> list[str]:
        return ["v = +-pi: the half parabola y = 0, x < 0"]

    def sample_box(self) -> tuple[tuple[float, float], tuple[float, float]]:
        return (0.25, 4.0), (-3.0, 3.0)

    def singular_points(self) -> Array:
        return np.zeros((1, 3))


class ParaboloidConformal(CircularConformalMap, Chart):
    """Conformal map of the circular paraboloid (``a == b``), scale 1 at the chart centre.

    Flat ``(u, v) = lambda0 (Z - Z0)`` with ``Z = R(r) (cos phi, sin phi)`` the isothermal
    coordinates (module docstring). Only for ``a == b``: no closed-form conformal map of an
    elliptic paraboloid exists (use ``stretched``, which reports its distortion).
    """

    name = "conformal"
    kind = "conformal"
    source = "isothermal coordinates of the paraboloid of revolution (docs/maths.md)"
    description = (
        "conformal; scale 1 at the chart centre, r/R(r) relative to it elsewhere"
        " (decreasing like exp(-2r/a^2) away from the vertex)"
    )
    orientation = -1.0

    def __init__(self, shape: Paraboloid, center: Array) -> None:
        super().__init__(shape, center)
        a, b = shape.params["a"], shape.params["b"]
        m = math.sqrt(a * b)
        #: ``A = m^2``: the circular paraboloid ``z = r^2 / A`` the map is built on
        self.A = m * m
        #: the stretch carrying it onto this paraboloid
        self.sx, self.sy = a / m, b / m
        #: the chart centre in the global isothermal coordinates Z
        self.Z0 = self._to_z(np.asarray(center, dtype=np.float64)[None, :])[0]
        # lambda0 = r0 / R(r0): the scale of Z -> surface at the centre
        r0 = math.hypot(center[0] / self.sx, center[1] / self.sy)
        _, _, p0 = _p_of(np.array(r0), self.A)
        self.lam0 = float(np.exp(-(p0 - np.log1p(0.5 * p0))))

    surface_words = "an elliptic paraboloid"

    def _to_z(self, p: Array) -> Array:
        """Local surface points -> global isothermal coordinates ``Z = (x, y) R(r) / r``."""
        xr, yr = p[..., 0] / self.sx, p[..., 1] / self.sy
        _, _, pp = _p_of(np.hypot(xr, yr), self.A)
        k = np.exp(pp - np.log1p(0.5 * pp))
        out = np.empty(p.shape[:-1] + (2,))
        out[..., 0] = xr * k
        out[..., 1] = yr * k
        return out

    def evaluate(self, uv: Array, jacobian: bool = True) -> tuple[Array, Array | None]:
        """Points and Jacobians (closed form given ``lambda = r / R`` from the Newton solve)."""
        A, inv0 = self.A, 1.0 / self.lam0
        zx = self.Z0[0] + uv[..., 0] * inv0
        zy = self.Z0[1] + uv[..., 1] * inv0
        R = np.hypot(zx, zy)
        lam, q = _radial_scale(R, A)
        lx, ly = lam * zx, lam * zy
        p = np.empty(uv.shape[:-1] + (3,))
        p[..., 0] = self.sx * lx
        p[..., 1] = self.sy * ly
        p[..., 2] = (lx * lx + ly * ly) / A
        if not jacobian:
            return p, None
        # d(lambda Z)/dZ = lambda (I - mu Z Z^T), mu = 4 lambda^2 / (A^2 q (q + 1));
        # dz/dZ = 2 lambda^2 Z / (A q)
        g = lam * inv0
        mu = (4.0 / (A * A)) * lam * lam / (q * (q + 1.0))
        dz = (2.0 / A) * lam * g / q
        return p, radial_jacobian(uv.shape[:-1], self.sx, self.sy, g, mu, dz, zx, zy)

    def inverse(self, p: Array) -> Array:
        """Flat coordinates ``lambda0 (Z(p) - Z0)`` (closed form, no iteration)."""
        return (self._to_z(p) - self.Z0) * self.lam0

    def domain(self) -> Domain:
        return Domain(description="the whole plane; infinity is the open end of the paraboloid")

    def sample_box(self) -> tuple[tuple[float, float], tuple[float, float]]:
        h = math.sqrt(self.A)
        return (-h, h), (-h, h)


class ParaboloidStretched(StretchedMap, ParaboloidConformal):
    """Any paraboloid: the conformal map of the circular one of radius ``m = sqrt(a b)``,
    stretched by ``x *= a / m, y *= b / m``.

    No closed-form conformal map of an elliptic paraboloid exists; this one's angle distortion
    (``sigma1 / sigma2`` up to ``max(a, b) / min(a, b)``, exactly that at the vertex, where
    it keeps areas) is reported by the distortion summary, not hidden. The chart centre and
    its scale are those of the circular paraboloid's chart at the unstretched centre. Kept
    available when ``a == b``, where it is the conformal map (and declares so), but ``auto``
    then prefers ``conformal``.
    """

    source = "conformal map of z = r^2/(ab), stretched onto the elliptic paraboloid"
    description = (
        "not conformal unless a = b: the circular paraboloid's conformal map, stretched by"
        " (a, b)/sqrt(ab); angle distortion up to max(a, b)/min(a, b)"
    )


Paraboloid.CHARTS = {
    "conformal": ParaboloidConformal,
    "stretched": ParaboloidStretched,
    "paper": ParaboloidPaper,
}
SHAPE = Paraboloid
