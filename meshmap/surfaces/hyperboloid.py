"""Hyperboloid of one sheet ``x^2/a^2 + y^2/b^2 - z^2/c^2 = 1`` and its maps.

The circular hyperboloid (``a == b``) is the surface of revolution ``r(z) = a sqrt(1 + z^2/c^2)``
about the z axis, with its waist (the circle ``r = a``) in the plane ``z = 0``. With the
hyperbolic parameter ``s`` (``z = c sinh s``, ``r = a cosh s``) its metric is
``(a^2 sinh^2 s + c^2 cosh^2 s) ds^2 + r^2 dphi^2 = r^2 (dw^2 + dphi^2)`` with the isothermal
height ``w``::

    dw = sqrt(1 + r'(z)^2) / r dz = sqrt(c^4 + (a^2 + c^2) z^2) / (a (c^2 + z^2)) dz
       = sqrt(1 + alpha^2 tanh^2 s) / alpha ds,          alpha = a / c.

It has the closed form (see :func:`isothermal_height`; ``zeta = z / c = sinh s``,
``kappa = sqrt(1 + alpha^2)``)::

    w = asinh(kappa zeta) / (alpha (kappa + alpha))
        + asinh(zeta sqrt(1 + alpha^2 tanh^2 s) / (kappa + alpha)),

a sum of two terms of the sign of ``z``, so it is accurate to a few ulps everywhere (the
textbook form ``(kappa/alpha) asinh(kappa zeta) - asinh(alpha tanh s)`` loses about
``2 log10(a/c)`` digits near the waist when ``a >> c``). ``w = z / a + O(z^3)`` at the waist
and ``w ~ (kappa/alpha) (s + ln kappa) - ln(kappa + alpha)`` far from it, where the surface
approaches its asymptotic cone. The inverse ``s(w)`` is found by Newton's method on ``s``
(see :func:`isothermal_height_inverse`).

* ``conformal`` (circular hyperboloid, ``a == b``): the conformal cylinder. Flat
  ``(u, v) = r0 (w - w0, phi - phi0)``, ``(w0, phi0)`` the chart centre and ``r0`` its distance
  from the axis, so the scale is exactly 1 at the centre and ``r / r0`` elsewhere: 1 along
  the centre's parallel, least (``a / r0``) on the waist and growing like ``(a/c) |z| / r0``
  far from it. Since ``u ~ r0 (kappa/alpha) ln|z|`` there, the scale grows exponentially with
  ``|u|`` and the two ends of the hyperboloid are at ``u = +-infinity``, so the flat strip
  ``|v| <= pi r0`` is the whole surface, cut once. ``u`` runs along the meridian towards
  ``+z``, ``v`` round the axis (increasing azimuth); ``v`` is periodic with ``2 pi r0`` and the
  seam is the meridian hyperbola opposite the chart centre, as for the cylinder's ``unroll``.
* ``stretched`` (any ``a, b``): no closed-form conformal map of an elliptic hyperboloid is
  known. This map composes the conformal map of the circular hyperboloid with waist radius
  ``m = sqrt(a b)`` (and the same ``c``) with the stretch ``x *= a / m, y *= b / m``, which
  carries that hyperboloid onto this one. Its angle distortion ``sigma1 / sigma2`` is
  ``sqrt(max(a, b) / min(a, b))`` where the waist crosses the x and y axes (the stretch acts
  on the horizontal direction only) and grows towards ``max(a, b) / min(a, b)`` far along
  the ends, where the tangent planes approach those of the asymptotic cone; it is reported
  by :func:`meshmap.distortion`, not hidden. For ``a == b`` it is the conformal map.

The hyperboloid has negative Gaussian curvature
``K = -1 / (a^2 b^2 c^2 (x^2/a^4 + y^2/b^4 + z^2/c^4)^2)`` everywhere, so no isometric map of
any part of it exists; for ``a == b`` the conformal map is the least-distortion one.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from meshmap.analytic import Chart, ParamSpec
from meshmap.numerics import wrap_centered
from meshmap.surface import Array, Domain
from meshmap.surfaces.quadric import CircularConformalMap, QuadricShape, StretchedMap


# --- the isothermal height of r(z) = a sqrt(1 + z^2 / c^2) ----------------------------------
def _w_of_zeta(zeta: Array, alpha: float) -> Array:
    """The isothermal height ``w`` at ``zeta = z / c`` (``alpha = a / c``); see the module doc."""
    kappa = math.hypot(1.0, alpha)
    t = zeta / np.hypot(1.0, zeta)  # tanh s
    first = np.arcsinh(kappa * zeta) * (1.0 / (alpha * (kappa + alpha)))
    second = np.arcsinh(zeta * np.sqrt(1.0 + (alpha * t) ** 2) * (1.0 / (kappa + alpha)))
    return first + second


def isothermal_height(z: ArrayLike, a: float, c: float) -> Array:
    """Isothermal height ``w(z) = integral_0^z sqrt(1 + r'^2) / r`` of the circular hyperboloid.

    Parameters
    ----------
    z : array_like
        Heights above the waist.
    a, c : float
        Waist radius and the hyperboloid's ``c`` (``r(z) = a sqrt(1 + z^2/c^2)``).

    Returns
    -------
    ndarray
        ``w`` (dimensionless, odd in ``z``, ``w = z / a + O(z^3)``), in closed form to a few
        ulps relative (module docstring).
    """
    return _w_of_zeta(np.asarray(z, dtype=np.float64) / c, a / c)


def isothermal_height_inverse(w: ArrayLike, a: float, c: float) -> Array:
    """Inverse of :func:`isothermal_height`: the height ``z`` with ``w(z) = w``."""
    s, _ = _s_of_w(np.asarray(w, dtype=np.float64), a / c)
    return c * np.sinh(s)


def _s_of_w(w: Array, alpha: float) -> tuple[Array, Array]:
    """``s`` with ``w(sinh s) = w`` and the slope ``dw/ds`` there (Newton's method on ``s``).

    ``F(s) = w(s)`` is odd, increasing and convex for ``s > 0`` with slope
    ``sqrt(1 + alpha^2 tanh^2 s) / alpha`` between ``1/alpha`` and ``kappa/alpha``, and it lies
    above its asymptote ``(kappa/alpha)(s + ln kappa) - ln(kappa + alpha)``. Both give upper
    bounds on the root (``s <= alpha |w|`` and the asymptote's), so Newton's method started at
    the smaller one decreases monotonically to the root, quadratically once close (about five
    iterations; up to 60 are allowed).
    """
    kappa = math.hypot(1.0, alpha)
    aw = np.abs(w)
    s = np.minimum(alpha * aw, (alpha / kappa) * (aw + math.log(kappa + alpha)) - math.log(kappa))
    s = np.maximum(s, 0.0)
    slope = np.ones_like(s)
    for _ in range(60):
        t = np.tanh(s)
        slope = np.sqrt(1.0 + (alpha * t) ** 2) * (1.0 / alpha)
        step = (_w_of_zeta(np.sinh(s), alpha) - aw) / slope
        s = s - step
        if not np.max(np.abs(step), initial=0.0) > 1e-15 * max(1.0, np.max(s, initial=0.0)):
            break
    t = np.tanh(s)
    slope = np.sqrt(1.0 + (alpha * t) ** 2) * (1.0 / alpha)
    return np.copysign(s, w), slope


# --- nearest points ------------------------------------------------------------------------
_EPS = np.finfo(np.float64).eps


def _lagrange_newton(
    q: Array, y: Array, d: Array, b: Array, c: float, iterations: int = 10
) -> Array:
    """Newton steps on ``y - q + mu (D y + b) = 0``, ``g(y) = 0`` in ``(y, mu)``, from ``y``.

    ``q, y`` are ``(n, k)`` (``k = 3``, or 2 for the meridian plane of a circular quadric).
    Points whose system is exactly singular are frozen (left as they are).
    """
    n, k = y.shape
    w = d * y + b
    mu = -np.sum((y - q) * w, axis=1) / np.maximum(np.sum(w * w, axis=1), 1e-300)
    eye = np.eye(k + 1)
    for _ in range(iterations):
        w = d * y + b
        res = np.empty((n, k + 1))
        res[:, :k] = y - q + mu[:, None] * w
        res[:, k] = np.sum(y * (d * y + 2 * b), axis=1) + c
        jac = np.zeros((n, k + 1, k + 1))
        idx = np.arange(k)
        jac[:, idx, idx] = 1.0 + mu[:, None] * d
        jac[:, :k, k] = w
        jac[:, k, :k] = 2 * w
        with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
            # an exactly singular system (a focal point, where nearest points merge) would
            # stop the whole batch: freeze those points instead
            det = np.linalg.det(jac)
            frozen = ~(np.abs(det) > 1e-300) | ~np.all(np.isfinite(res), axis=1)
            jac[frozen] = eye
            res[frozen] = 0.0
            step = np.linalg.solve(jac, res[..., None])[..., 0]
        y = y - step[:, :k]
        mu = mu - step[:, k]
    return y


def polish_nearest(
    p: Array, x: Array, d: Array, b: Array, c: float, size: float, circular: bool = False
) -> Array:
    """Make approximate nearest points ``x`` of ``p`` exact stationary points of the distance.

    :func:`~meshmap.numerics.quadric_nearest` finds the global minimiser, but two kinds of
    points leave its result short of exact:

    * points equidistant from several surface points (on a symmetry plane beyond a ridge,
      e.g. ``(x, 0, 0)`` far from a one-sheet hyperboloid, whose nearest points are a pair
      ``(x', 0, +-z')``; on the axis of a circular one, a whole circle): it solves for a
      nudged point and moves the result onto the surface along the gradient, which leaves it
      about 1e-6 of the size from the nearest point it stands for;
    * points whose Lagrange root ``mu`` lies close to a pole ``-1/d_i`` (near those planes),
      where ``x(mu)`` amplifies the rounding of ``mu``, so that ``g(x)`` may be above rounding.

    Here every ``x`` whose offset ``x - p`` is not along the normal (to 1e-12) or whose
    ``g(x)`` is above rounding gets Newton steps on the full Lagrange system
    ``x - p + mu (D x + b) = 0``, ``g(x) = 0`` in ``(x, mu)`` for the original ``p``, started
    from ``x``. Its matrix ``[[I + mu D, w], [2 w^T, 0]]`` (``w = D x + b``) is regular at a
    pole of ``x(mu)``, so the steps converge quadratically to the nearest point ``x`` stands
    for. For a quadric of revolution about z (``circular``: ``d_x = d_y``, ``b_x = b_y = 0``)
    the steps are taken in the meridian plane through ``p`` (through ``x`` for points on the
    axis), where a circle of tied points is one point. A result is kept only if it is finite,
    no farther from the surface and no farther from ``p`` (beyond rounding).
    """
    shape = p.shape
    p = p.reshape(-1, 3)
    x = np.array(x, dtype=np.float64).reshape(-1, 3)
    w = d * x + b
    off = x - p
    nw = np.linalg.norm(w, axis=1)
    g = np.sum(x * (d * x + 2 * b), axis=1) + c
    noise = 16 * _EPS * (np.sum(np.abs(d * x * x) + np.abs(2 * b * x), axis=1) + abs(c))
    with np.errstate(invalid="ignore", divide="ignore"):
        along = np.sum(off * w, axis=1) / (nw * nw)
        tangential = np.linalg.norm(off - along[:, None] * w, axis=1)
    dist0 = np.linalg.norm(off, axis=1)
    todo = np.flatnonzero(
        (~(tangential <= 1e-12 * (dist0 + size)) | (np.abs(g) > noise)) & (nw > 0)
    )
    if not todo.size:
        return x.reshape(shape)
    q, y0 = p[todo], x[todo]
    if circular:
        rho = np.hypot(q[:, 0], q[:, 1])
        ry = np.hypot(y0[:, 0], y0[:, 1])
        # the meridian plane: through p, or through x for points on the axis (+x if both are)
        ex = np.where(rho > 0, q[:, 0], np.where(ry > 0, y0[:, 0], 1.0))
        ey = np.where(rho > 0, q[:, 1], np.where(ry > 0, y0[:, 1], 0.0))
        ne = np.hypot(ex, ey)
        ex, ey = ex / ne, ey / ne
        q2 = np.stack([rho, q[:, 2]], axis=1)
        start = np.stack([np.abs(y0[:, 0] * ex + y0[:, 1] * ey), y0[:, 2]], axis=1)
        y2 = _lagrange_newton(q2, start, d[[0, 2]], b[[0, 2]], c)
        y = np.stack([y2[:, 0] * ex, y2[:, 0] * ey, y2[:, 1]], axis=1)
    else:
        y = _lagrange_newton(q, y0, d, b, c)
    dist = np.linalg.norm(y - q, axis=1)
    g_new = np.sum(y * (d * y + 2 * b), axis=1) + c
    ok = (
        np.all(np.isfinite(y), axis=1)
        & (np.abs(g_new) <= np.maximum(np.abs(g[todo]), noise[todo]))
        & (dist <= dist0[todo] + 1e-12 * (dist0[todo] + size))
    )
    x[todo[ok]] = y[ok]
    return x.reshape(shape)


# --- the shape -------------------------------------------------------------------------------
class Hyperboloid(QuadricShape):
    """What both hyperboloids ``x^2/a^2 + y^2/b^2 - z^2/c^2 = -k`` share (``k`` = -1 or 1)."""

    #: The right-hand side sign: ``c`` of the standard form ``x^T D x + c = 0``.
    CONSTANT: float = -1.0
    AXIS_PARAMS = ("a", "b", "c")
    NEGATIVE_PARAMS = ("c",)

    @classmethod
    def axis_form_rhs(cls, p: Array) -> Array:
        """``-CONSTANT``: 1 for one sheet, -1 for two."""
        return np.full(len(p), -cls.CONSTANT)

    @classmethod
    def random_params(cls, size: float, rng: np.random.Generator) -> dict[str, float]:
        """Parameters for property tests, a surface about ``size`` long; only
        ``rng.uniform(lo, hi)`` is called, so tests may pass their own draws."""
        return {"a": size, "b": cls.circular_or_not(size, rng),
                "c": size * rng.uniform(0.3, 3.0)}

    def validate(self) -> None:
        """a, b, c > 0."""
        self.require_positive("a", "b", "c")

    @property
    def circular(self) -> bool:
        """Whether the cross-sections are circles (a = b): a hyperboloid of revolution."""
        return self.params["a"] == self.params["b"]

    def coefficients_local(self) -> tuple[Array, Array, float]:
        """``d = (1/a^2, 1/b^2, -1/c^2)``, ``b = 0`` and :attr:`CONSTANT`."""
        a, b, c = self.params["a"], self.params["b"], self.params["c"]
        return np.array([1 / a**2, 1 / b**2, -1 / c**2]), np.zeros(3), self.CONSTANT

    def nearest(self, p: Array) -> Array:
        """Exact nearest points: :func:`~meshmap.numerics.quadric_nearest`, then
        :func:`polish_nearest` for points with several nearest points (one is returned)."""
        p = np.asarray(p, dtype=np.float64)
        d, b, c = self.coefficients_local()
        with np.errstate(invalid="ignore", divide="ignore"):
            rough = super().nearest(p)
        return polish_nearest(p, rough, d, b, c, self.size, circular=self.circular)

    @property
    def size(self) -> float:
        """``max(a, b, c)``."""
        return max(self.params["a"], self.params["b"], self.params["c"])


class HyperboloidOneSheet(Hyperboloid):
    """Hyperboloid of one sheet ``x^2/a^2 + y^2/b^2 - z^2/c^2 = 1`` around the z axis.

    Parameters
    ----------
    a, b : float
        Semi-axes of the waist ellipse in the plane ``z = 0`` (``b`` defaults to ``a``, the
        circular hyperboloid).
    c : float
        Scale along the axis: the asymptotic cone is ``x^2/a^2 + y^2/b^2 = z^2/c^2``.

    Notes
    -----
    Standard form ``d = (1/a^2, 1/b^2, -1/c^2)``, ``b = 0``, ``c = -1``. The implicit value is
    negative inside (around the axis), so normals point away from the axis.
    """

    name = "hyperboloid-one-sheet"
    equation = "x^2/a^2 + y^2/b^2 - z^2/c^2 = 1"
    PARAMS = (
        ParamSpec("a", "waist semi-axis along x"),
        ParamSpec("b", "waist semi-axis along y (defaults to a: circular)", default_from="a"),
        ParamSpec("c", "axial scale (asymptotic cone x^2/a^2 + y^2/b^2 = z^2/c^2)"),
    )
    EXAMPLES = (
        {"a": 1.0, "c": 1.0},
        {"a": 2.0, "c": 0.5},
        {"a": 0.5, "c": 3.0},
        {"a": 1.0, "c": 8.0},
        {"a": 1.0, "b": 2.0, "c": 1.0},
        {"a": 1.0, "b": 3.0, "c": 0.4},
    )

    CONSTANT = -1.0

    def default_center(self) -> Array:
        """The point ``(a, 0, 0)`` on the waist."""
        return np.array([self.params["a"], 0.0, 0.0])

    def support(self, d: Array) -> tuple[float, Array | None]:
        """Unbounded for every ``d != 0``.

        On ``(a cosh s cos t, b cosh s sin t, c sinh s)`` the best ``t`` gives
        ``d . x = h cosh s + c d_z sinh s`` with ``h = sqrt(a^2 d_x^2 + b^2 d_y^2)``, which
        grows without bound as ``s -> +inf`` (``d_z >= 0``) or ``s -> -inf`` (``d_z < 0``).
        """
        _, n = self._direction(d)
        if n == 0:
            return 0.0, self.default_center()
        return math.inf, None


# --- maps --------------------------------------------------------------------------------
class HyperboloidConformal(CircularConformalMap, Chart):
    """Conformal cylinder of the circular hyperboloid (``a == b``), scale 1 at the centre.

    Flat ``(u, v) = r0 (w - w0, phi - phi0)`` with ``w`` the isothermal height and ``phi`` the
    azimuth (module docstring); the scale is ``r / r0``. Only for ``a == b``: no closed-form
    conformal map of an elliptic hyperboloid exists (use ``stretched``, which reports its
    distortion).
    """

    name = "conformal"
    kind = "conformal"
    source = "isothermal coordinates of the hyperboloid of revolution (closed form)"
    description = (
        "conformal; u along the meridian, v round the axis (periodic), scale 1 at the chart"
        " centre and r/r0 elsewhere (1 along the centre's parallel)"
    )
    orientation = -1.0  # du x dv points towards the axis

    def __init__(self, shape: HyperboloidOneSheet, center: Array) -> None:
        super().__init__(shape, center)
        a, b, c = shape.params["a"], shape.params["b"], shape.params["c"]
        m = math.sqrt(a * b)
        #: waist radius of the circular hyperboloid the map is built on, and ``alpha = m / c``
        self.m, self.c, self.alpha = m, c, m / c
        #: the stretch carrying it onto this hyperboloid
        self.sx, self.sy = a / m, b / m
        x0, y0, z0 = (float(t) for t in center)
        self.phi0 = math.atan2(y0 / self.sy, x0 / self.sx)
        self.w0 = float(_w_of_zeta(np.float64(z0 / c), self.alpha))
        #: distance of the (unstretched) centre from the axis: the flat unit of the map
        self.r0 = m * math.hypot(1.0, z0 / c)
        self.period = 2 * math.pi * self.r0

    surface_words = "an elliptic hyperboloid"

    def evaluate(self, uv: Array, jacobian: bool = True) -> tuple[Array, Array | None]:
        """Points and Jacobians (closed form given ``s`` from the Newton solve)."""
        m, c, r0 = self.m, self.c, self.r0
        w = self.w0 + uv[..., 0] * (1.0 / r0)
        phi = self.phi0 + uv[..., 1] * (1.0 / r0)
        s, slope = _s_of_w(w, self.alpha)
        sh, ch = np.sinh(s), np.cosh(s)
        cp, sp = np.cos(phi), np.sin(phi)
        r = m * ch
        p = np.empty(uv.shape[:-1] + (3,))
        p[..., 0] = self.sx * r * cp
        p[..., 1] = self.sy * r * sp
        p[..., 2] = c * sh
        if not jacobian:
            return p, None
        # d/dw = (m sinh s (cos, sin), c cosh s) / (dw/ds); d/dphi = r (-sin, cos, 0)
        k = 1.0 / (r0 * slope)
        dr = m * sh * k
        jac = np.empty(uv.shape[:-1] + (3, 2))
        jac[..., 0, 0] = self.sx * dr * cp
        jac[..., 1, 0] = self.sy * dr * sp
        jac[..., 2, 0] = c * ch * k
        g = r * (1.0 / r0)
        jac[..., 0, 1] = -self.sx * g * sp
        jac[..., 1, 1] = self.sy * g * cp
        jac[..., 2, 1] = 0.0
        return p, jac

    def inverse(self, p: Array) -> Array:
        """``u = r0 (w(z) - w0)`` (closed form), ``v = r0 (phi - phi0)`` in ``(-pi r0, pi r0]``."""
        phi = np.arctan2(p[..., 1] / self.sy, p[..., 0] / self.sx)
        w = _w_of_zeta(p[..., 2] * (1.0 / self.c), self.alpha)
        out = np.empty(p.shape[:-1] + (2,))
        out[..., 0] = self.r0 * (w - self.w0)
        out[..., 1] = self.r0 * wrap_centered(phi - self.phi0, 2 * math.pi)
        return out

    def scale(self, uv: Array) -> Array:
        """(..., 2) -> (...,) the conformal scale ``r / r0`` (of the circular hyperboloid)."""
        s, _ = _s_of_w(self.w0 + uv[..., 0] * (1.0 / self.r0), self.alpha)
        return self.m * np.cosh(s) / self.r0

    def domain(self) -> Domain:
        h = 0.5 * self.period
        return Domain(
            v=(-h, h), periods=(None, self.period),
            description=(
                f"u along the meridian (any; the ends of the hyperboloid are at u = +-inf);"
                f" v round the axis in (-{h:g}, {h:g}], periodic with {self.period:g}"
            ),
        )

    def seams(self) -> list[str]:
        h = 0.5 * self.period
        phi = self.phi0 + math.pi
        x, y = self.sx * self.m * math.cos(phi), self.sy * self.m * math.sin(phi)
        return [
            f"v = +-{h:g}: the meridian hyperbola through the waist point (x, y) ="
            f" ({x:.6g}, {y:.6g}), opposite the chart centre"
        ]

    def sample_box(self) -> tuple[tuple[float, float], tuple[float, float]]:
        """``|u| <= r0 w(2c)`` (at the default centre on the waist: ``|z| <= 2c``, as the
        synthetic clouds use) and ``|v|`` up to 0.45 of the period."""
        h = self.r0 * float(_w_of_zeta(np.float64(2.0), self.alpha))
        w = 0.45 * self.period
        return (-h, h), (-w, w)


class HyperboloidStretched(StretchedMap, HyperboloidConformal):
    """Any hyperboloid of one sheet: the conformal map of the circular one with waist radius
    ``m = sqrt(a b)``, stretched by ``x *= a / m, y *= b / m``.

    No closed-form conformal map of an elliptic hyperboloid exists; this one's angle
    distortion (``sigma1 / sigma2`` is ``sqrt(max(a, b) / min(a, b))`` on the waist at the
    axes, approaching ``max(a, b) / min(a, b)`` far along the ends) is reported by the
    distortion summary, not hidden. The chart centre and its scale are those of the circular
    hyperboloid's chart at the unstretched centre. Kept available when ``a == b``, where it
    is the conformal map (and declares so), but ``auto`` then prefers ``conformal``.
    """

    source = "conformal map of the hyperboloid of waist sqrt(ab), stretched onto this one"
    description = (
        "not conformal unless a = b: the circular hyperboloid's conformal map, stretched by"
        " (a, b)/sqrt(ab); angle distortion up to max(a, b)/min(a, b)"
    )


HyperboloidOneSheet.CHARTS = {
    "conformal": HyperboloidConformal,
    "stretched": HyperboloidStretched,
}
SHAPE = HyperboloidOneSheet
