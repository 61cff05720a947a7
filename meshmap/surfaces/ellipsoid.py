"""Ellipsoid ``x^2/a^2 + y^2/b^2 + z^2/c^2 = 1`` (eq. 19) and its maps.

* ``paper``: the paper's eq. (20), ``[a sech v cos u, b sech v sin u, c tanh v]``, verbatim.
  It is conformal only for a sphere (a = b = c); the paper calls it conformal in general.
* ``conformal`` (spheroids, a = b): the spheroid is mapped conformally onto the unit sphere
  (the *conformal sphere*: longitude kept, geodetic latitude ``phi`` replaced by the conformal
  latitude ``chi``), which is then projected stereographically about the image of the chart
  centre, scaled so that the whole map has scale exactly 1 at the chart centre.
* ``stretched`` (any a, b, c): stereographic projection of the unit sphere composed with the
  linear map ``diag(a, b, c)``. Not conformal unless a = b = c; its distortion is reported.

The conformal sphere
--------------------
With ``e^2 = 1 - c^2/a^2`` (negative for a prolate spheroid), ``sigma = sin(phi)`` and
``eta(sigma) = e atanh(e sigma)`` (``= -|e| atan(|e| sigma)`` when ``e^2 < 0``), the isometric
latitude is ``psi = atanh(sigma) - eta(sigma)`` and the conformal latitude has
``sin(chi) = tanh(psi)``. The spheroid point over the conformal-sphere point
``Q = (cos chi cos lambda, cos chi sin lambda, sin chi)`` is::

    P = (m(sigma) Q_x, m(sigma) Q_y, Z(sigma)),
    m = a ((1 + sigma) K + (1 - sigma) / K) / (2 W),   K = exp(-eta),  W^2 = 1 - e^2 sigma^2,
    Z = c^2 sigma / (a W),

where ``m = N cos(phi) / cos(chi)`` is the scale of the sphere-to-spheroid map. ``m`` and
``Z`` are smooth functions of ``s = Q_z = sin(chi)`` right through the poles (``ds/dsigma =
c^2 / (W^4 m^2) > 0``), so the point and its Jacobian are computed from 3D vectors only:
``dP = diag(m, m, Z') dQ + (m' Q_x, m' Q_y, 0) dQ_z`` with ``m' = dm/ds`` and ``Z' = dZ/ds =
W m^2 / a``. Longitude and latitude, which are singular at the poles, never appear.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
from numpy.typing import ArrayLike

from meshmap.analytic import Chart, ParamSpec, Shape
from meshmap.numerics import rotate, tangent_frame
from meshmap.surface import Array, Domain
from meshmap.surfaces.quadric import QuadricShape

#: Beyond this |eta(1)| the conformal sphere's scale factor spans more than e^(2*300).
_ETA_LIMIT = 300.0


def _eatanhe(x: ArrayLike, e2: float) -> Array:
    """``e atanh(e x)`` for ``e^2 = e2``, continued to ``-|e| atan(|e| x)`` for ``e2 < 0``."""
    x = np.asarray(x, dtype=np.float64)
    if e2 > 0:
        e = math.sqrt(e2)
        return e * np.arctanh(e * x)
    if e2 < 0:
        e = math.sqrt(-e2)
        return -e * np.arctan(e * x)
    return np.zeros_like(x)


def isometric_latitude(phi: ArrayLike, e2: float) -> Array:
    """Isometric latitude ``psi = atanh(sin phi) - e atanh(e sin phi)`` of a spheroid.

    Parameters
    ----------
    phi : (...,) float
        Geodetic latitude (angle between the surface normal and the equatorial plane), radians.
    e2 : float
        Squared eccentricity ``1 - c^2/a^2``; negative for a prolate spheroid, where the formula
        becomes ``psi = atanh(sin phi) + |e| atan(|e| sin phi)``.

    Returns
    -------
    (...,) float
        ``psi`` with ``dpsi = M dphi / (N cos phi)`` (meridian over parallel radius of
        curvature), so that ``(psi, lambda)`` are isothermal coordinates.
    """
    sigma = np.sin(np.asarray(phi, dtype=np.float64))
    return np.arctanh(sigma) - _eatanhe(sigma, e2)


def conformal_sine(sin_phi: ArrayLike, e2: float) -> Array:
    """``sin(chi) = tanh(psi)`` from ``sin(phi)``, without forming the (infinite at a pole) psi.

    ``tanh(atanh(sigma) - eta) = (sigma - T) / (1 - sigma T)`` with ``T = tanh(eta)``.
    """
    sigma = np.asarray(sin_phi, dtype=np.float64)
    t = np.tanh(_eatanhe(sigma, e2))
    return (sigma - t) / (1.0 - sigma * t)


def _psi_max(e2: float) -> float:
    """Isometric latitude beyond which ``sin(phi) = 1`` in double precision (``y >= 40``)."""
    return 40.0 + max(0.0, -float(_eatanhe(1.0, e2)))


def _geodetic_atanh(
    psi_abs: Array, e2: float, iterations: int, history: list[Array] | None = None
) -> Array:
    """``y = atanh(sin phi) >= 0`` from the isometric latitude ``psi_abs >= 0``, by Newton.

    Solves ``f(y) = y - eta(tanh y) - psi = 0``, ``f' = (1 - e^2) / W^2``. On ``y >= 0``, ``f``
    is increasing and convex for an oblate spheroid (concave for a prolate one), and the start
    is the better of two analytic upper (lower) bounds of the root, ``psi / (1 - e^2)`` and
    ``psi + eta(1)``, so the iterates approach the root monotonically from one side.
    ``history``, if given, receives ``sin(phi) = tanh(y)`` after each iteration.
    """
    one_m = 1.0 - e2
    eta1 = float(_eatanhe(1.0, e2))
    if e2 > 0:
        y = np.minimum(psi_abs / one_m, psi_abs + eta1)
    elif e2 < 0:
        y = np.maximum(psi_abs / one_m, psi_abs + eta1)
    else:
        return psi_abs
    for _ in range(iterations):
        sigma = np.tanh(y)
        y = y - (y - _eatanhe(sigma, e2) - psi_abs) * (1.0 - e2 * sigma * sigma) / one_m
        if history is not None:
            history.append(np.tanh(y))
    return y


@lru_cache(maxsize=64)
def newton_iterations(e2: float) -> int:
    """Fewest Newton iterations after which ``sin(phi)`` has converged for every psi.

    Found once per eccentricity on a dense grid of psi: the iterates are compared with the
    limit after 60 iterations, allowing the rounding jitter seen over the last ten. Used as
    the fixed iteration count of :class:`ConformalSpheroid` (4 or 5 for the examples).
    """
    if e2 == 0:
        return 0
    top = _psi_max(e2)
    grid = np.concatenate([np.linspace(0.0, top, 4001), np.logspace(-8, math.log10(top), 400)])
    history: list[Array] = []
    _geodetic_atanh(grid, e2, 60, history)
    err = [float(np.max(np.abs(h - history[-1]))) for h in history]
    tol = 2.0 * max(err[-10:-1]) + 2.3e-16
    return next(k + 1 for k, e in enumerate(err) if e <= tol)


class Ellipsoid(QuadricShape):
    """Ellipsoid with semi-axes ``a``, ``b``, ``c`` along x, y, z, centred at the origin."""

    name = "ellipsoid"
    equation = "x^2/a^2 + y^2/b^2 + z^2/c^2 = 1 (eq. 19)"
    PARAMS = (
        ParamSpec("a", "semi-axis along x"),
        ParamSpec("b", "semi-axis along y"),
        ParamSpec("c", "semi-axis along z"),
    )
    EXAMPLES = (
        {"a": 2.0, "b": 2.0, "c": 1.0},  # oblate spheroid
        {"a": 1.0, "b": 1.0, "c": 1.8},  # prolate spheroid
        {"a": 3.0, "b": 2.0, "c": 1.0},  # triaxial
        {"a": 1.5, "b": 1.5, "c": 1.5},  # sphere (special case)
    )
    AXIS_PARAMS = ("a", "b", "c")

    @classmethod
    def random_params(cls, size: float, rng: np.random.Generator) -> dict[str, float]:
        """Parameters for property tests (a spheroid half the time), a surface about ``size``
        long; only ``rng.uniform(lo, hi)`` is called, so tests may pass their own draws."""
        return {"a": size, "b": cls.circular_or_not(size, rng),
                "c": size * rng.uniform(0.3, 3.0)}

    def validate(self) -> None:
        """a, b, c > 0."""
        self.require_positive("a", "b", "c")

    @property
    def axes(self) -> Array:
        """The semi-axes ``(a, b, c)``."""
        p = self.params
        return np.array([p["a"], p["b"], p["c"]])

    def coefficients_local(self) -> tuple[Array, Array, float]:
        """Standard form ``x^T diag(1/a^2, 1/b^2, 1/c^2) x - 1 = 0``."""
        return 1.0 / self.axes**2, np.zeros(3), -1.0

    def default_center(self) -> Array:
        """The top, (0, 0, c)."""
        return np.array([0.0, 0.0, self.params["c"]])

    def support(self, d: Array) -> tuple[float, Array | None]:
        """``sup d . x = |D d|`` at ``D^2 d / |D d|``, ``D = diag(a, b, c)``."""
        d, n = self._direction(d)
        if n == 0:
            return 0.0, self.default_center()
        dd = self.axes * d
        h = float(np.linalg.norm(dd))
        return h, self.axes * dd / h

    @property
    def size(self) -> float:
        """The largest semi-axis."""
        return float(np.max(self.axes))

    @property
    def is_spheroid(self) -> bool:
        """Whether a = b (a surface of revolution about z)."""
        return self.params["a"] == self.params["b"]

    @property
    def is_sphere(self) -> bool:
        """Whether a = b = c."""
        p = self.params
        return p["a"] == p["b"] == p["c"]


def _sphere_kind(shape: Shape) -> str:
    """``conformal`` on a sphere (a = b = c), where the ellipsoid maps become conformal."""
    return "conformal" if shape.is_sphere else "none"  # type: ignore[attr-defined]


class PaperMercator(Chart):
    """The paper's eq. (20), verbatim: ``[a sech v cos u, b sech v sin u, c tanh v]``.

    The paper calls it a conformal (Mercator) map; it is conformal only when a = b = c. For a
    spheroid the conformal map needs the isometric latitude (see ``conformal``).
    """

    name = "paper"
    kind = "none"
    source = "paper eq. (20)"
    description = (
        "the paper's 'Mercator' map; conformal only for a sphere (a = b = c), otherwise it"
        " distorts angles"
    )
    centred = False

    @classmethod
    def kind_for(cls, shape: Shape) -> str:
        """Conformal for a sphere, none otherwise."""
        return _sphere_kind(shape)

    def evaluate(self, uv: Array, jacobian: bool = True) -> tuple[Array, Array | None]:
        """Points and Jacobians of eq. (20)."""
        a, b, c = self.shape.axes  # type: ignore[attr-defined]
        cu, su = np.cos(uv[..., 0]), np.sin(uv[..., 0])
        th = np.tanh(uv[..., 1])
        sech = 1.0 / np.cosh(uv[..., 1])
        p = np.empty(uv.shape[:-1] + (3,))
        p[..., 0] = a * sech * cu
        p[..., 1] = b * sech * su
        p[..., 2] = c * th
        if not jacobian:
            return p, None
        jac = np.empty(uv.shape[:-1] + (3, 2))
        jac[..., 0, 0] = -a * sech * su
        jac[..., 1, 0] = b * sech * cu
        jac[..., 2, 0] = 0.0
        st = sech * th
        jac[..., 0, 1] = -a * st * cu
        jac[..., 1, 1] = -b * st * su
        jac[..., 2, 1] = c * sech * sech
        return p, jac

    def inverse(self, p: Array) -> Array:
        """``u = atan2(y/b, x/a)``, ``v = asinh((z/c) / hypot(x/a, y/b))`` (well conditioned)."""
        a, b, c = self.shape.axes  # type: ignore[attr-defined]
        x, y = p[..., 0] / a, p[..., 1] / b
        with np.errstate(divide="ignore", invalid="ignore"):
            v = np.arcsinh(p[..., 2] / c / np.hypot(x, y))
        return np.stack([np.arctan2(y, x), v], axis=-1)

    def domain(self) -> Domain:
        return Domain(
            u=(-math.pi, math.pi), periods=(2 * math.pi, None),
            description="u in (-pi, pi] (periodic), v real; the poles (0, 0, +-c) are v = +-inf",
        )

    def seams(self) -> list[str]:
        return ["u = +-pi: the half ellipse y = 0, x < 0"]

    def sample_box(self) -> tuple[tuple[float, float], tuple[float, float]]:
        return (-3.0, 3.0), (-2.0, 2.0)

    def singular_points(self) -> Array:
        c = self.shape.params["c"]
        return np.array([[0.0, 0.0, c], [0.0, 0.0, -c]])


class _UnitStereographic(Chart):
    """Shared part of the maps built on a stereographic projection of the unit sphere.

    Subclasses set :attr:`frame` (columns ``e1, e2, q0``: ``q0`` the unit-sphere image of the
    chart centre) and :attr:`scale` (``lambda``): flat ``uv`` goes to ``w = lambda uv / 2`` and
    ``Q = ((1 - |w|^2) q0 + 2 (w1 e1 + w2 e2)) / (1 + |w|^2)``, so ``dQ/duv = lambda [e1, e2]``
    at the centre. Infinity is the antipode ``-q0``.
    """

    frame: Array
    scale: float

    def _set_frame(self, q0: Array, scale: float) -> None:
        self.frame = tangent_frame(q0)
        self.scale = float(scale)
        self._identity_frame = bool(np.array_equal(self.frame, np.eye(3)))

    def _sphere(self, uv: Array, jacobian: bool) -> tuple[Array, Array | None, Array | None]:
        """Unit-sphere points ``Q`` (..., 3) and, if asked, ``dQ/du``, ``dQ/dv`` (..., 3) each."""
        w1 = (0.5 * self.scale) * uv[..., 0]
        w2 = (0.5 * self.scale) * uv[..., 1]
        w11, w22 = w1 * w1, w2 * w2
        f = 1.0 / (1.0 + w11 + w22)
        q = np.empty(uv.shape[:-1] + (3,))
        q[..., 0] = 2 * w1 * f
        q[..., 1] = 2 * w2 * f
        q[..., 2] = (1.0 - w11 - w22) * f
        if not self._identity_frame:
            q = rotate(self.frame, q)
        if not jacobian:
            return q, None, None
        # dQ/dw1 = 2 f^2 (1 - w1^2 + w2^2, -2 w1 w2, -2 w1), dQ/dw2 likewise; dw/duv = lambda/2
        g = self.scale * f * f
        gw12 = -2 * g * w1 * w2
        du = np.empty_like(q)
        dv = np.empty_like(q)
        du[..., 0] = g * (1.0 - w11 + w22)
        du[..., 1] = gw12
        du[..., 2] = -2 * g * w1
        dv[..., 0] = gw12
        dv[..., 1] = g * (1.0 + w11 - w22)
        dv[..., 2] = -2 * g * w2
        if not self._identity_frame:
            du = rotate(self.frame, du)
            dv = rotate(self.frame, dv)
        return q, du, dv

    def _flat(self, q: Array) -> Array:
        """Flat coordinates of directions ``q`` (..., 3) (any length): the inverse projection."""
        qf = q if self._identity_frame else rotate(self.frame.T, q)
        t1, t2, along = qf[..., 0], qf[..., 1], qf[..., 2]
        tt = t1 * t1 + t2 * t2
        norm = np.sqrt(tt + along * along)
        with np.errstate(divide="ignore", invalid="ignore"):
            # tan(g/2) / |t| with g the angle from q0, in its well-conditioned form
            k = np.where(along >= 0, 1.0 / (norm + along), (norm - along) / tt)
        k *= 2.0 / self.scale
        return np.stack([t1 * k, t2 * k], axis=-1)

    def domain(self) -> Domain:
        return Domain(description="the whole plane; infinity is the antipode of the chart centre")

    def singular_points(self) -> Array:
        """The point opposite the chart centre, -centre (infinity in the flat plane)."""
        return -np.asarray(self.center, dtype=np.float64).reshape(1, 3)


class ConformalSpheroid(_UnitStereographic):
    """Conformal map of a spheroid (a = b): conformal sphere, then stereographic projection.

    Longitude is kept and the geodetic latitude is replaced by the conformal latitude (see the
    module docstring); the conformal sphere is projected stereographically about the image of
    the chart centre, scaled so the map has scale exactly 1 there. Regular at the poles: the
    point and Jacobian are computed from 3D vectors, never from latitude and longitude. The
    geodetic latitude is recovered from the conformal one by Newton's method with a fixed
    number of vectorised iterations, chosen once per eccentricity (:func:`newton_iterations`).
    """

    name = "conformal"
    kind = "conformal"
    source = "conformal sphere (isometric latitude) + stereographic projection (docs/maths.md)"
    description = "conformal; scale 1 at the chart centre, growing away from it"

    def __init__(self, shape: Ellipsoid, center: Array) -> None:
        super().__init__(shape, center)
        a, c = shape.params["a"], shape.params["c"]
        self.a, self.c = a, c
        self.e2 = 1.0 - (c / a) ** 2
        self._psi_max = _psi_max(self.e2)
        self.iterations = newton_iterations(self.e2)
        sigma0 = self._normal_sine(np.asarray(center, dtype=np.float64))
        m0 = self._m(sigma0)[0]
        q0 = np.array([center[0] / m0, center[1] / m0, conformal_sine(sigma0, self.e2)])
        self._set_frame(q0 / np.linalg.norm(q0), 1.0 / m0)

    @classmethod
    def unavailable_reason(cls, shape: Shape) -> str | None:
        """Only spheroids (a = b) of representable aspect ratio."""
        p = shape.params
        if not shape.is_spheroid:  # type: ignore[attr-defined]
            return (
                "no closed-form conformal map exists for a triaxial ellipsoid (a != b); the"
                " 'stretched' map reports its distortion instead (a spheroid with another axis"
                " of symmetry can be given as a = b with a rotation)"
            )
        if abs(float(_eatanhe(1.0, 1.0 - (p["c"] / p["a"]) ** 2))) > _ETA_LIMIT:
            return "the spheroid is too elongated for its conformal sphere in double precision"
        return None

    # the spheroid in terms of sigma = sin(geodetic latitude) ----------------------------
    def _normal_sine(self, p: Array) -> Array:
        """``sin(phi)``: the z component of the unit normal at spheroid points ``p``."""
        ia2, ic2 = 1.0 / self.a**2, 1.0 / self.c**2
        nz = p[..., 2] * ic2
        return nz / np.sqrt((p[..., 0] ** 2 + p[..., 1] ** 2) * ia2**2 + nz * nz)

    def _m(self, sigma: Array) -> tuple[Array, Array, Array, Array, Array, Array]:
        """Horizontal scale ``m = N cos(phi) / cos(chi)`` (finite at the poles).

        Returns ``m`` and the parts the Jacobian reuses: ``K``, ``W^2``, ``W``,
        ``(1 + sigma) K`` and ``(1 - sigma) / K``.
        """
        k = np.exp(-_eatanhe(sigma, self.e2))
        w2 = 1.0 - self.e2 * sigma * sigma
        w = np.sqrt(w2)
        hi, lo = (1.0 + sigma) * k, (1.0 - sigma) / k
        return (0.5 * self.a) * (hi + lo) / w, k, w2, w, hi, lo

    def _sigma(self, q: Array) -> Array:
        """``sin(phi)`` under conformal-sphere points ``q`` (..., 3)."""
        qz = q[..., 2]
        with np.errstate(divide="ignore"):
            psi = np.arcsinh(np.abs(qz) / np.hypot(q[..., 0], q[..., 1]))
        y = _geodetic_atanh(np.minimum(psi, self._psi_max), self.e2, self.iterations)
        return np.copysign(np.tanh(y), qz)

    # Chart interface ---------------------------------------------------------------------
    def evaluate(self, uv: Array, jacobian: bool = True) -> tuple[Array, Array | None]:
        """Points and Jacobians (formula in the module docstring)."""
        q, qu, qv = self._sphere(uv, jacobian)
        sigma = self._sigma(q)
        e2, a = self.e2, self.a
        m, k, w2, w, hi, lo = self._m(sigma)
        p = np.empty_like(q)
        p[..., 0] = m * q[..., 0]
        p[..., 1] = m * q[..., 1]
        p[..., 2] = (self.c**2 / a) * sigma / w
        if not jacobian:
            return p, None
        # d/dsigma of A = (1 + s) K + (1 - s) / K (K' = -K e^2 / W^2) and of m = a A / (2 W);
        # then d/ds with ds/dsigma = c^2 / (W^4 m^2)
        da = k - 1.0 / k - (e2 / w2) * (hi - lo)
        dm_dsigma = (0.5 * a / w) * (da + (hi + lo) * e2 * sigma / w2)
        dsigma_ds = w2 * w2 * m * m / self.c**2
        dm = dm_dsigma * dsigma_ds
        dz = w * m * m / a
        jac = np.empty(uv.shape[:-1] + (3, 2))
        for col, dq in enumerate((qu, qv)):
            dqz = dq[..., 2]
            jac[..., 0, col] = m * dq[..., 0] + dm * q[..., 0] * dqz
            jac[..., 1, col] = m * dq[..., 1] + dm * q[..., 1] * dqz
            jac[..., 2, col] = dz * dqz
        return p, jac

    def inverse(self, p: Array) -> Array:
        """Flat coordinates of spheroid points (no iteration needed this way)."""
        sigma = self._normal_sine(p)
        m = self._m(sigma)[0]
        q = np.empty_like(p)
        q[..., 0] = p[..., 0] / m
        q[..., 1] = p[..., 1] / m
        q[..., 2] = conformal_sine(sigma, self.e2)
        return self._flat(q)


class Stretched(_UnitStereographic):
    """Stereographic projection of the unit sphere, stretched by ``diag(a, b, c)``.

    No closed-form conformal map exists for a triaxial ellipsoid, so this map is offered with
    its distortion reported, not hidden: it is the unit sphere's stereographic projection about
    ``q0 = diag(1/a, 1/b, 1/c) centre`` composed with the linear map ``diag(a, b, c)``, with
    flat coordinates scaled so that ``sigma1 * sigma2 = 1`` at the chart centre. Conformal only
    for a sphere (a = b = c).
    """

    name = "stretched"
    kind = "none"
    auto_rank = 1
    source = "stereographic projection of the unit sphere, stretched by diag(a, b, c)"
    description = (
        "not conformal unless a = b = c (no closed-form conformal map exists for a triaxial"
        " ellipsoid); area scale 1 at the chart centre; the distortion is reported"
    )

    def __init__(self, shape: Ellipsoid, center: Array) -> None:
        super().__init__(shape, center)
        self.axes = shape.axes
        q0 = np.asarray(center, dtype=np.float64) / self.axes
        q0 = q0 / np.linalg.norm(q0)
        # sigma1 sigma2 at the centre = lambda^2 |diag(a,b,c) e1 x diag(a,b,c) e2|
        #                              = lambda^2 abc |q0 / (a, b, c)|
        area = float(np.prod(self.axes) * np.linalg.norm(q0 / self.axes))
        self._set_frame(q0, 1.0 / math.sqrt(area))

    @classmethod
    def kind_for(cls, shape: Shape) -> str:
        """Conformal for a sphere, none otherwise."""
        return _sphere_kind(shape)

    def evaluate(self, uv: Array, jacobian: bool = True) -> tuple[Array, Array | None]:
        """``P = diag(a, b, c) Q`` and its Jacobian."""
        q, qu, qv = self._sphere(uv, jacobian)
        p = q * self.axes
        if not jacobian:
            return p, None
        jac = np.empty(uv.shape[:-1] + (3, 2))
        jac[..., 0] = qu * self.axes
        jac[..., 1] = qv * self.axes
        return p, jac

    def inverse(self, p: Array) -> Array:
        """Flat coordinates of ellipsoid points."""
        return self._flat(p / self.axes)


Ellipsoid.CHARTS = {
    "conformal": ConformalSpheroid,
    "stretched": Stretched,
    "paper": PaperMercator,
}
SHAPE = Ellipsoid
