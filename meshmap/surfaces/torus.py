"""Torus ``(c - sqrt(x^2 + y^2))^2 + z^2 = a^2`` (eq. 12) and its maps.

The torus of revolution about the z axis has tube radius ``a`` and distance ``c`` from the
axis to the centre of the tube (the paper's inner and outer radii are ``c - a`` and ``c + a``).
With longitude ``u`` and tube angle ``v`` (``v = 0`` on the outer equator, ``v = pi/2`` on
the top) its metric is ``(c + a cos v)^2 du^2 + a^2 dv^2``.

* ``paper``: eq. (13) verbatim. The paper calls the torus developable and this map
  isometric; neither is true. Its Gaussian curvature is ``K = cos v / (a (c + a cos v))``
  (positive outside, negative inside), so **no isometric map of any part of the torus to the
  plane exists**, and eq. (13) scales the two directions by ``c + a cos v`` and ``a``.
* ``conformal``: keep ``u`` and replace ``v`` by ``w`` with ``dw = a dv / (c + a cos v)``,
  so the metric becomes ``(c + a cos v)^2 (du^2 + dw^2)``: angles are kept exactly, lengths
  are scaled by ``(c + a cos v) / s0`` where ``s0`` is the value at the chart centre.

Closed forms used by the conformal map, with ``e = sqrt(c^2 - a^2)`` and the angle
``psi = e w / a`` (``psi`` goes once round as ``v`` does, ``psi = v`` on both equators)::

    cos v = (c cos psi - a) / (c - a cos psi),   sin v = e sin psi / (c - a cos psi),
    c + a cos v = e^2 / (c - a cos psi),
    psi = atan2(e z, c (rho - c) + a^2)          (rho = sqrt(x^2 + y^2)).

``w = 2a/e atan(sqrt((c - a)/(c + a)) tan(v/2))`` is the same relation written with the half
angle; using ``psi`` needs no unwrapping across ``v = +-pi`` and no inverse trigonometry in the
forward map.
"""

from __future__ import annotations

import math

import numpy as np

from meshmap.analytic import Chart, ParamSpec, Shape
from meshmap.errors import ParameterError
from meshmap.numerics import wrap_centered
from meshmap.surface import Array, Domain


class Torus(Shape):
    """Torus of revolution about the z axis (eq. 12).

    Parameters
    ----------
    c : float
        Distance from the z axis to the centre of the tube.
    a : float
        Tube radius, ``0 < a < c`` (``a >= c`` would make the tube cross the axis and the
        surface intersect itself).

    Notes
    -----
    Not a quadric: :meth:`implicit` is the exact signed distance
    ``sqrt((rho - c)^2 + z^2) - a`` (negative inside the tube) and :meth:`nearest` is closed
    form. No isometric map of the torus to the plane exists (its Gaussian curvature
    ``cos v / (a (c + a cos v))`` is not zero); the least-distortion map is ``conformal``.
    """

    name = "torus"
    equation = "(c - sqrt(x^2 + y^2))^2 + z^2 = a^2 (eq. 12)"
    PARAMS = (
        ParamSpec("c", "distance from the axis to the centre of the tube"),
        ParamSpec("a", "tube radius (0 < a < c)"),
    )
    EXAMPLES = ({"c": 3.0, "a": 1.0}, {"c": 2.0, "a": 0.5})

    @classmethod
    def random_params(cls, size: float, rng: np.random.Generator) -> dict[str, float]:
        """Parameters for property tests, ``c = size`` and a tube from thin to fat; only
        ``rng.uniform(lo, hi)`` is called, so tests may pass their own draws."""
        return {"c": size, "a": size * rng.uniform(0.05, 0.9)}

    def validate(self) -> None:
        """Require ``0 < a < c``."""
        self.require_positive("a", "c")
        c, a = self.params["c"], self.params["a"]
        if not a < c:
            raise ParameterError(
                f"torus: the tube radius a = {a:g} must be smaller than the distance c = {c:g}"
                " from the axis to the tube centre (otherwise the tube crosses the axis and the"
                " surface intersects itself)"
            )

    # geometry ---------------------------------------------------------------------------
    def _polar(self, p: Array) -> tuple[Array, Array, Array, Array]:
        """``rho``, the unit radial direction ``(cx, cy)`` (``x`` on the axis) and ``rho - c``."""
        rho = np.hypot(p[..., 0], p[..., 1])
        safe = rho > 0
        rs = np.where(safe, rho, 1.0)
        cx = np.where(safe, p[..., 0] / rs, 1.0)
        cy = np.where(safe, p[..., 1] / rs, 0.0)
        return rho, cx, cy, rho - self.params["c"]

    def implicit(self, p: Array) -> Array:
        """Exact signed distance ``sqrt((rho - c)^2 + z^2) - a`` (negative inside the tube)."""
        rho = np.hypot(p[..., 0], p[..., 1])
        return np.hypot(rho - self.params["c"], p[..., 2]) - self.params["a"]

    def gradient(self, p: Array) -> Array:
        """Unit vector from the tube's centre circle to ``p`` (the gradient of the distance).

        On the z axis the radial direction is taken as ``+x``; on the centre circle itself,
        where the distance is not differentiable, ``+z``.
        """
        _, cx, cy, dr = self._polar(p)
        z = p[..., 2]
        d = np.hypot(dr, z)
        on = d > 0
        ds = np.where(on, d, 1.0)
        t = np.where(on, dr / ds, 0.0)
        out = np.empty(p.shape)
        out[..., 0] = t * cx
        out[..., 1] = t * cy
        out[..., 2] = np.where(on, z / ds, 1.0)
        return out

    def signed_distance(self, p: Array) -> tuple[Array, Array, Array]:
        """The implicit value is the exact signed distance; the foot is ``p - r n``."""
        r = self.implicit(p)
        n = self.gradient(p)
        return r, p - r[..., None] * n, n

    def nearest(self, p: Array) -> Array:
        """Closed-form nearest points: from the nearest point of the centre circle, go ``a``
        towards ``p``.

        Points on the z axis (equidistant from a whole circle of the torus) get the one with
        ``y = 0, x > 0``; points on the centre circle get the top of the tube above them.
        """
        c, a = self.params["c"], self.params["a"]
        _, cx, cy, dr = self._polar(p)
        z = p[..., 2]
        d = np.hypot(dr, z)
        on = d > 0
        ds = np.where(on, d, 1.0)
        t = np.where(on, dr / ds, 0.0)
        s = np.where(on, z / ds, 1.0)
        rho = c + a * t
        out = np.empty(np.shape(p))
        out[..., 0] = rho * cx
        out[..., 1] = rho * cy
        out[..., 2] = a * s
        return out

    def default_center(self) -> Array:
        """The top of the tube above the positive x axis, ``(c, 0, a)``."""
        return np.array([self.params["c"], 0.0, self.params["a"]])

    def support(self, d: Array) -> tuple[float, Array | None]:
        """``sup d . x = c |d_xy| + a |d|`` at ``c e + a d / |d|``, ``e = d_xy / |d_xy|``.

        (``d . x = (c + a cos v) |d_xy| cos(u - u_d) + a d_z sin v``: the best longitude is
        ``u_d``, then the best tube angle gives ``a sqrt(|d_xy|^2 + d_z^2)``.) For ``d`` along
        the axis the circle ``rho = c, z = a sign(d_z)`` ties; its point with ``y = 0, x > 0``
        (nearest the default centre) is returned.
        """
        d, n = self._direction(d)
        if n == 0:
            return 0.0, self.default_center()
        c, a = self.params["c"], self.params["a"]
        h = math.hypot(d[0], d[1])
        e = np.array([d[0] / h, d[1] / h, 0.0]) if h > 0 else np.array([1.0, 0.0, 0.0])
        return c * h + a * n, c * e + (a / n) * d

    @property
    def size(self) -> float:
        """The outer radius ``c + a``."""
        return self.params["c"] + self.params["a"]


class TorusPaper(Chart):
    """The paper's eq. (13), verbatim: ``[(c + a cos v) cos u, (c + a cos v) sin u, a sin v]``.

    ``u`` is the longitude and ``v`` the angle round the tube (``v = 0`` outside). The paper
    calls this map isometric; it is not (no map of the torus is): lengths along ``u`` are
    scaled by ``c + a cos v`` and along ``v`` by ``a``.
    """

    name = "paper"
    kind = "none"
    source = "paper eq. (13)"
    description = (
        "longitude and tube angle; scales u by c + a cos v and v by a (the paper's claim that"
        " it is isometric is wrong: the torus is not developable)"
    )
    centred = False

    def evaluate(self, uv: Array, jacobian: bool = True) -> tuple[Array, Array | None]:
        """Points and Jacobians of eq. (13)."""
        c, a = self.shape.params["c"], self.shape.params["a"]
        cu, su = np.cos(uv[..., 0]), np.sin(uv[..., 0])
        cv, sv = np.cos(uv[..., 1]), np.sin(uv[..., 1])
        rho = c + a * cv
        p = np.empty(uv.shape[:-1] + (3,))
        p[..., 0] = rho * cu
        p[..., 1] = rho * su
        p[..., 2] = a * sv
        if not jacobian:
            return p, None
        jac = np.empty(uv.shape[:-1] + (3, 2))
        jac[..., 0, 0] = -rho * su
        jac[..., 1, 0] = rho * cu
        jac[..., 2, 0] = 0.0
        asv = a * sv
        jac[..., 0, 1] = -asv * cu
        jac[..., 1, 1] = -asv * su
        jac[..., 2, 1] = a * cv
        return p, jac

    def inverse(self, p: Array) -> Array:
        """``u = atan2(y, x)``, ``v = atan2(z, rho - c)``, both in ``(-pi, pi]``."""
        c = self.shape.params["c"]
        rho = np.hypot(p[..., 0], p[..., 1])
        out = np.empty(p.shape[:-1] + (2,))
        out[..., 0] = np.arctan2(p[..., 1], p[..., 0])
        out[..., 1] = np.arctan2(p[..., 2], rho - c)
        return out

    def domain(self) -> Domain:
        return Domain(
            u=(-math.pi, math.pi), v=(-math.pi, math.pi), periods=(2 * math.pi, 2 * math.pi),
            description="u (longitude) and v (tube angle) in (-pi, pi], both periodic",
        )

    def seams(self) -> list[str]:
        return [
            "u = +-pi: the meridian circle in the half plane y = 0, x < 0",
            "v = +-pi: the inner equator rho = c - a, z = 0",
        ]

    def sample_box(self) -> tuple[tuple[float, float], tuple[float, float]]:
        return (-3.0, 3.0), (-3.0, 3.0)


class TorusConformal(Chart):
    """Conformal map: longitude ``u`` and the isothermal tube coordinate ``w``.

    With ``dw = a dv / (c + a cos v)`` the metric is ``(c + a cos v)^2 (du^2 + dw^2)``.
    Flat coordinates are ``s0 (u - u0, w - w0)``, where ``(u0, w0)`` is the chart centre and
    ``s0 = c + a cos v0`` its distance from the axis, so the scale is exactly 1 at the centre
    and ``(c + a cos v) / s0`` elsewhere (between ``(c - a)/s0`` and ``(c + a)/s0``); angles
    are kept everywhere. ``u`` runs along the parallels (increasing longitude), ``v`` round
    the tube (from the outer equator over the top).

    Both flat coordinates are periodic: ``2 pi s0`` along ``u`` and ``s0 W`` along ``v``,
    with ``W = 2 pi a / sqrt(c^2 - a^2)`` the ``w``-length of one turn round the tube. The
    torus has no isometric map to the plane; this is the least-distortion closed-form map.
    """

    name = "conformal"
    kind = "conformal"
    source = "isothermal coordinates of the torus of revolution (docs/maths.md)"
    description = (
        "conformal; scale 1 at the chart centre, (c + a cos v) / (c + a cos v0) elsewhere;"
        " periodic in both directions"
    )

    def __init__(self, shape: Torus, center: Array) -> None:
        super().__init__(shape, center)
        c, a = shape.params["c"], shape.params["a"]
        self.c, self.a = c, a
        self.e = math.sqrt((c - a) * (c + a))
        x0, y0, z0 = (float(t) for t in center)
        rho0 = math.hypot(x0, y0)
        self.u0 = math.atan2(y0, x0)
        self.psi0 = math.atan2(self.e * z0, c * (rho0 - c) + a * a)
        # s0 = c + a cos v0 = e^2 / (c - a cos psi0), computed as in `evaluate`
        self.s0 = float(self.e**2 / self._denominator(np.sin(0.5 * np.array(self.psi0))))
        #: w-length of one turn round the tube
        self.W = 2 * math.pi * a / self.e
        self.periods = (2 * math.pi * self.s0, self.W * self.s0)

    def evaluate(self, uv: Array, jacobian: bool = True) -> tuple[Array, Array | None]:
        """Points and Jacobians (closed form in ``psi``, see the module docstring)."""
        c, a, e, s0 = self.c, self.a, self.e, self.s0
        u = self.u0 + uv[..., 0] / s0
        half = 0.5 * self.psi0 + uv[..., 1] * (0.5 * e / (a * s0))  # psi / 2
        cu, su = np.cos(u), np.sin(u)
        sh, ch = np.sin(half), np.cos(half)
        # half angles keep c - a cos psi accurate when a is close to c
        inv_d = 1.0 / self._denominator(sh)
        sp = 2.0 * sh * ch  # sin psi
        rho = (e * e) * inv_d
        p = np.empty(uv.shape[:-1] + (3,))
        p[..., 0] = rho * cu
        p[..., 1] = rho * su
        p[..., 2] = (a * e) * sp * inv_d
        if not jacobian:
            return p, None
        f = rho / s0  # the conformal scale factor
        cv = ((c - a) - 2.0 * c * sh * sh) * inv_d  # (c cos psi - a) / (c - a cos psi)
        sv = e * sp * inv_d
        jac = np.empty(uv.shape[:-1] + (3, 2))
        jac[..., 0, 0] = -f * su
        jac[..., 1, 0] = f * cu
        jac[..., 2, 0] = 0.0
        fsv = f * sv
        jac[..., 0, 1] = -fsv * cu
        jac[..., 1, 1] = -fsv * su
        jac[..., 2, 1] = f * cv
        return p, jac

    def inverse(self, p: Array) -> Array:
        """Flat coordinates in the domain (each reduced by its period about the centre)."""
        c, a, e, s0 = self.c, self.a, self.e, self.s0
        rho = np.hypot(p[..., 0], p[..., 1])
        u = np.arctan2(p[..., 1], p[..., 0])
        psi = np.arctan2(e * p[..., 2], c * (rho - c) + a * a)
        out = np.empty(p.shape[:-1] + (2,))
        out[..., 0] = s0 * wrap_centered(u - self.u0, 2 * math.pi)
        out[..., 1] = (s0 * a / e) * wrap_centered(psi - self.psi0, 2 * math.pi)
        return out

    def _denominator(self, sin_half_psi: Array) -> Array:
        """``c - a cos psi = (c - a) + 2 a sin^2(psi / 2)`` (no cancellation)."""
        return (self.c - self.a) + (2.0 * self.a) * sin_half_psi * sin_half_psi

    def scale(self, uv: Array) -> Array:
        """(..., 2) -> (...,) the conformal scale factor ``(c + a cos v) / s0``."""
        half = 0.5 * self.psi0 + uv[..., 1] * (0.5 * self.e / (self.a * self.s0))
        return (self.e**2 / self.s0) / self._denominator(np.sin(half))

    def domain(self) -> Domain:
        pu, pv = self.periods
        return Domain(
            u=(-pu / 2, pu / 2), v=(-pv / 2, pv / 2), periods=(pu, pv),
            description=(
                f"u in [-{pu / 2:g}, {pu / 2:g}) round the axis and v in [-{pv / 2:g},"
                f" {pv / 2:g}) round the tube, both periodic"
            ),
        )

    def seams(self) -> list[str]:
        return [
            "u = +-pi s0: the meridian circle opposite the chart centre",
            "v = +-W s0 / 2: the parallel circle opposite the chart centre round the tube",
        ]

    def sample_box(self) -> tuple[tuple[float, float], tuple[float, float]]:
        pu, pv = self.periods
        return (-0.45 * pu, 0.45 * pu), (-0.45 * pv, 0.45 * pv)


Torus.CHARTS = {"conformal": TorusConformal, "paper": TorusPaper}
SHAPE = Torus
