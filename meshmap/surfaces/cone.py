"""Cone ``x^2/a^2 + y^2/b^2 = z^2`` (eq. 21) and its maps.

Write the cone as ``P(z, t) = z d(t)`` with the directrix ``d(t) = (a cos t, b sin t, 1)``.
With the unit direction ``e = d / |d|`` and slant distance ``rho = z |d|`` (distance from the
apex), ``P = rho e(t)`` and the metric is ``d rho^2 + rho^2 |e'|^2 dt^2``. So with the
development angle ``psi(t) = integral |e'| dt = integral |d x d'| / |d|^2 dt`` the map
``(rho, psi) -> flat polar coordinates`` is an isometry: every cone is developable.

* ``paper``: eq. (22) as printed, ``[a u cos v, b u sin v, u]``. The paper calls it isometric;
  in Cartesian ``(u, v)`` it is not (``|P_u|^2 = 1 + a^2 cos^2 v + b^2 sin^2 v``, ``|P_v| ~ u``).
* ``develop``: the development. For the circular cone (half-angle ``alpha = atan a``) ``|e'|``
  is the constant ``sin alpha``, so the flat image is a sector of angle ``2 pi sin alpha``.
  Flat ``(0, 0)`` is the chart centre, ``u`` points along the generator away from the apex and
  ``v`` towards increasing azimuth; the apex is at flat ``(-rho0, 0)`` and the seam is the
  generator opposite the centre (the sector's two edges).

Only the nappe of the chart centre (``z > 0`` by default) is covered; the apex is singular.
"""

from __future__ import annotations

import math
from functools import cached_property

import numpy as np
from numpy.typing import NDArray

from meshmap.analytic import Chart, ParamSpec
from meshmap.errors import ParameterError
from meshmap.numerics import PeriodicIntegral, PeriodicInverse, wrap_centered
from meshmap.surface import Array, Domain
from meshmap.surfaces.quadric import QuadricShape
from meshmap.tolerances import SUPPORT


class Cone(QuadricShape):
    """Elliptic double cone ``x^2/a^2 + y^2/b^2 = z^2``, apex at the origin, axis z."""

    name = "cone"
    equation = "x^2/a^2 + y^2/b^2 = z^2 (eq. 21)"
    TWO_PARTS = True
    PARAMS = (
        ParamSpec("a", "radius at z = 1 (semi-axis along x); tan of the half-angle"),
        ParamSpec("b", "semi-axis along y at z = 1 (defaults to a: circular)", default_from="a"),
    )
    EXAMPLES = ({"a": 1.0}, {"a": 0.5}, {"a": 1.0, "b": 0.6})
    AXIS_PARAMS = ("a", "b")

    @classmethod
    def axis_form_rhs(cls, p: Array) -> Array:
        """``z^2``: the cone's equation ``x^2/a^2 + y^2/b^2 = z^2``."""
        return p[:, 2] * p[:, 2]

    @classmethod
    def random_params(cls, size: float, rng: np.random.Generator) -> dict[str, float]:
        """Parameters for property tests: ``a`` and ``b`` are slopes, whatever ``size``; only
        ``rng.uniform(lo, hi)`` is called, so tests may pass their own draws."""
        a = rng.uniform(0.2, 5.0)
        return {"a": a, "b": cls.circular_or_not(a, rng)}

    def validate(self) -> None:
        """a, b > 0."""
        self.require_positive("a", "b")

    @property
    def circular(self) -> bool:
        """Whether the cross-sections are circles (a = b)."""
        return self.params["a"] == self.params["b"]

    @property
    def half_angle(self) -> float:
        """Half-angle ``alpha = atan(a)`` of the circular cone (largest one if elliptic)."""
        return math.atan(max(self.params["a"], self.params["b"]))

    def coefficients_local(self) -> tuple[Array, Array, float]:
        """Standard form ``x^2/a^2 + y^2/b^2 - z^2 = 0``."""
        a, b = self.params["a"], self.params["b"]
        return np.array([1 / a**2, 1 / b**2, -1.0]), np.zeros(3), 0.0

    @property
    def scaled_quadric(self) -> bool:
        """Only when elliptic: the circular one's implicit value is the exact signed distance."""
        return not self.circular

    def implicit(self, p: Array) -> Array:
        """Signed distance ``r cos(alpha) - |z| sin(alpha)`` (circular), else ``g / |grad g|``.

        For the circular double cone this is the exact signed distance (negative inside,
        around the axis); it has a kink on the plane ``z = 0``, where both nappes are equally
        near. The elliptic form is smooth away from the apex and homogeneous of degree 1.
        """
        if not self.circular:
            return super().implicit(p)
        al = self.half_angle
        r = np.hypot(p[..., 0], p[..., 1])
        return r * math.cos(al) - np.abs(p[..., 2]) * math.sin(al)

    def gradient(self, p: Array) -> Array:
        """Gradient of :meth:`implicit` (``z = 0`` taken as the upper side, +x on the axis)."""
        if not self.circular:
            return super().gradient(p)
        al = self.half_angle
        out = np.empty(np.shape(p))
        out[..., :2] = math.cos(al) * self._radial(p)
        out[..., 2] = np.where(p[..., 2] < 0, math.sin(al), -math.sin(al))
        return out

    @staticmethod
    def _radial(p: Array) -> Array:
        """(..., 2) unit vector ``(x, y) / r``; ``(1, 0)`` on the axis (a deterministic choice)."""
        r = np.hypot(p[..., 0], p[..., 1])[..., None]
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(r > 0, p[..., :2] / r, np.array([1.0, 0.0]))

    def nearest(self, p: Array) -> Array:
        """Nearest points: closed form (circular), else the Lagrange root, polished.

        Circular: in the half plane ``(r, z)`` the cone is the two rays ``(sin a, +-cos a)``;
        the nearer is the one on the side of ``z`` (the upper one for ``z = 0``) and the
        projection onto it, ``r sin(alpha) + |z| cos(alpha) >= 0``, is never behind the apex.
        Axis points have a circle of nearest points; the one towards +x is returned.
        Elliptic: :func:`~meshmap.numerics.quadric_nearest` (global minimiser) followed by
        :meth:`_polish`. The apex is its own nearest point; no other point's is the apex.
        """
        p = np.asarray(p, dtype=np.float64)
        if not self.circular:
            # 0/0 on the ridge is detected and redone by quadric_nearest (see Cylinder)
            with np.errstate(invalid="ignore", divide="ignore"):
                rough = super().nearest(p)
            return self._polish(p, rough)
        al = self.half_angle
        sa, ca = math.sin(al), math.cos(al)
        r = np.hypot(p[..., 0], p[..., 1])
        z = p[..., 2]
        t = r * sa + np.abs(z) * ca
        out = np.empty(np.shape(p))
        out[..., :2] = (t * sa)[..., None] * self._radial(p)
        out[..., 2] = np.where(z < 0, -t * ca, t * ca)
        return out

    def _polish(self, p: Array, rough: Array, iterations: int = 3) -> Array:
        """Newton steps on ``(z, t)`` of ``z d(t)`` minimising the distance to ``p``.

        :func:`~meshmap.numerics.quadric_nearest` finds the global minimiser, but near the
        ridge where two nearest points tie (the plane through the axis and the minor axis) its
        root sits next to a pole and loses digits; these steps put it back on the surface.
        Points whose nearest point is the apex are left as they are.
        """
        a, b = self.params["a"], self.params["b"]
        sign = np.where(rough[..., 2] < 0, -1.0, 1.0)
        qx, qy, qz = p[..., 0], p[..., 1], sign * p[..., 2]
        z = sign * rough[..., 2]
        ok = z > 1e-12 * self.size
        zs = np.where(ok, z, 1.0)
        t = np.arctan2(rough[..., 1] / (b * zs), rough[..., 0] / (a * zs))
        for _ in range(iterations):
            c, s = np.cos(t), np.sin(t)
            dx, dy = a * c, b * s  # d = (dx, dy, 1)
            tx, ty = -a * s, b * c  # d' = (tx, ty, 0), d'' = -(dx, dy, 0)
            rx, ry, rz = z * dx - qx, z * dy - qy, z - qz
            g1 = rx * dx + ry * dy + rz
            rt = rx * tx + ry * ty
            g2 = z * rt
            h11 = dx * dx + dy * dy + 1.0
            h12 = z * (dx * tx + dy * ty) + rt
            h22 = z * z * (tx * tx + ty * ty) - z * (rx * dx + ry * dy)
            det = h11 * h22 - h12 * h12
            good = ok & (det > 0)
            det = np.where(good, det, 1.0)
            z = z - np.where(good, (h22 * g1 - h12 * g2) / det, 0.0)
            t = t - np.where(good, (h11 * g2 - h12 * g1) / det, 0.0)
        keep = ok & (z > 0) & np.isfinite(z) & np.isfinite(t)
        out = np.empty(np.shape(rough))
        out[..., 0] = np.where(keep, z * a * np.cos(t), rough[..., 0])
        out[..., 1] = np.where(keep, z * b * np.sin(t), rough[..., 1])
        out[..., 2] = np.where(keep, sign * z, rough[..., 2])
        return out

    def default_center(self) -> Array:
        """The point (a, 0, 1) on the upper nappe."""
        return np.array([self.params["a"], 0.0, 1.0])

    def support(self, d: Array) -> tuple[float, Array | None]:
        """Support function of the upper nappe ``z >= 0`` (apex included), the one the charts
        cover by default.

        On the generator ``z g(t)``, ``g = (a cos t, b sin t, 1)``, ``d . x`` is ``z`` times
        at most ``s = sqrt(a^2 d_x^2 + b^2 d_y^2) + d_z``. So ``s > 0`` is unbounded and
        ``s < 0`` has ``sup = 0`` at the apex. For ``|s| <= SUPPORT |d|`` (``d`` normal to
        a generator) the whole generator with ``(cos t, sin t) ~ (a d_x, b d_y)`` ties at 0 and
        its point nearest the default centre is returned.
        """
        d, n = self._direction(d)
        if n == 0:
            return 0.0, self.default_center()
        a, b = self.params["a"], self.params["b"]
        h = math.hypot(a * d[0], b * d[1])
        s = h + d[2]
        if s > SUPPORT * n:
            return math.inf, None
        if s < -SUPPORT * n:
            return 0.0, np.zeros(3)
        g = np.array([a * a * d[0] / h, b * b * d[1] / h, 1.0])  # h > 0 here, as |d_z| ~ |d|
        z = max(0.0, float(g @ self.default_center()) / float(g @ g))
        return 0.0, z * g

    @property
    def size(self) -> float:
        """Slant length at ``z = 1`` along the wider side, ``sqrt(1 + max(a, b)^2)``."""
        return math.sqrt(1.0 + max(self.params["a"], self.params["b"]) ** 2)

    @cached_property
    def development_angle(self) -> PeriodicIntegral:
        """``psi(t) = integral_0^t |d x d'| / |d|^2`` (constant ``sin alpha`` when circular)."""
        a, b = self.params["a"], self.params["b"]

        def rate(t: Array) -> Array:
            c, s = np.cos(t), np.sin(t)
            cross = np.sqrt((b * c) ** 2 + (a * s) ** 2 + (a * b) ** 2)
            return cross / ((a * c) ** 2 + (b * s) ** 2 + 1.0)

        const = math.sin(self.half_angle) if self.circular else None
        return PeriodicIntegral(rate, constant=const)

    @cached_property
    def development_angle_inverse(self) -> PeriodicInverse:
        """Fast inverse ``t(psi)`` of :attr:`development_angle` (built once per shape)."""
        return PeriodicInverse(self.development_angle)

    @property
    def sector_angle(self) -> float:
        """Angle of the flat sector the development fills (``2 pi sin alpha`` when circular)."""
        return self.development_angle.total


class ConePaper(Chart):
    """The paper's eq. (22), verbatim: ``[a u cos v, b u sin v, u]``."""

    name = "paper"
    kind = "none"
    source = "paper eq. (22)"
    description = (
        "u = z (height), v the angle; not isometric nor conformal in Cartesian (u, v):"
        " |P_u|^2 = 1 + a^2 cos^2 v + b^2 sin^2 v, |P_v| grows with u"
    )
    centred = False
    orientation = -1.0  # du x dv points towards the axis

    def evaluate(self, uv: Array, jacobian: bool = True) -> tuple[Array, Array | None]:
        """Points and Jacobians of eq. (22)."""
        a, b = self.shape.params["a"], self.shape.params["b"]
        u, v = uv[..., 0], uv[..., 1]
        c, s = np.cos(v), np.sin(v)
        au, bu = a * u, b * u
        p = np.empty(uv.shape[:-1] + (3,))
        np.multiply(au, c, out=p[..., 0])
        np.multiply(bu, s, out=p[..., 1])
        p[..., 2] = u
        if not jacobian:
            return p, None
        jac = np.empty(uv.shape[:-1] + (3, 2))
        np.multiply(a, c, out=jac[..., 0, 0])
        np.multiply(b, s, out=jac[..., 1, 0])
        jac[..., 2, 0] = 1.0
        np.multiply(-au, s, out=jac[..., 0, 1])
        np.multiply(bu, c, out=jac[..., 1, 1])
        jac[..., 2, 1] = 0.0
        return p, jac

    def inverse(self, p: Array) -> Array:
        """``u = z``, ``v = atan2(y / (b u), x / (a u))`` (``u < 0`` on the lower nappe)."""
        a, b = self.shape.params["a"], self.shape.params["b"]
        z = p[..., 2]
        sign = np.where(z < 0, -1.0, 1.0)
        v = np.arctan2(sign * p[..., 1] / b, sign * p[..., 0] / a)
        return np.stack([z, v], axis=-1)

    def domain(self) -> Domain:
        return Domain(
            u=(0.0, math.inf), v=(-math.pi, math.pi), periods=(None, 2 * math.pi),
            description="u = z > 0 (u = 0 is the apex), v the angle in (-pi, pi], periodic",
        )

    def seams(self) -> list[str]:
        return ["v = +-pi: the generator through (-a, 0, 1)"]

    def sample_box(self) -> tuple[tuple[float, float], tuple[float, float]]:
        return (0.25, 2.0), (-3.0, 3.0)

    def singular_points(self) -> Array:
        """The apex."""
        return np.zeros((1, 3))


class ConeDevelop(Chart):
    """The isometric development of the chart centre's nappe (see module docstring)."""

    name = "develop"
    kind = "isometric"
    source = "development of the cone (docs/maths.md)"
    description = (
        "isometric away from the apex; u along the generator away from the apex, v towards"
        " increasing azimuth; the flat image is a sector with its apex at (-rho0, 0)"
    )

    def __init__(self, shape: Cone, center: Array) -> None:
        super().__init__(shape, center)
        self.a, self.b = shape.params["a"], shape.params["b"]
        self.circular = shape.circular
        self.sign = -1.0 if center[2] < 0 else 1.0  # the nappe covered
        # du x dv points towards the axis on the upper nappe; the mirror flips it.
        self.orientation = -self.sign
        x0, y0, z0 = float(center[0]), float(center[1]), self.sign * float(center[2])
        self.rho0 = math.sqrt(x0 * x0 + y0 * y0 + z0 * z0)
        if not self.rho0 > 0:
            raise ParameterError("cone: the chart centre cannot be the apex (it is singular)")
        self.t0 = math.atan2(y0 / self.b, x0 / self.a)
        self.psi = shape.development_angle
        self.sector = self.psi.total
        self.psi0 = float(self.psi(np.float64(self.t0)))
        if self.circular:
            al = shape.half_angle
            self.sin_al, self.cos_al = math.sin(al), math.cos(al)
            self._t_of_psi = None
        else:
            self._t_of_psi = shape.development_angle_inverse

    def evaluate(self, uv: Array, jacobian: bool = True) -> tuple[Array, Array | None]:
        """Points ``rho e(t)`` and Jacobians ``[cos th e - sin th w, sin th e + cos th w]``.

        ``(rho, th)`` are the flat polar coordinates about the flat apex ``(-rho0, 0)``, ``e``
        the unit generator direction and ``w`` the unit tangent of ``e(t)``, orthogonal to it.
        """
        lead = uv.shape[:-1]
        big_x = uv[..., 0] + self.rho0
        big_y = uv[..., 1]
        rho = np.hypot(big_x, big_y)
        th = np.arctan2(big_y, big_x)
        if self.circular:
            t = th * (1.0 / self.sin_al)
            t += self.t0
            c, s = np.cos(t), np.sin(t)
            rs = rho * self.sin_al
            p = np.empty(lead + (3,))
            np.multiply(rs, c, out=p[..., 0])
            np.multiply(rs, s, out=p[..., 1])
            np.multiply(rho, self.sign * self.cos_al, out=p[..., 2])
            if not jacobian:
                return p, None
            with np.errstate(invalid="ignore", divide="ignore"):
                inv = 1.0 / rho
            ct, st = big_x * inv, big_y * inv
            # e = (sin_al c, sin_al s, cos_al), w = (-s, c, 0)
            jac = np.empty(lead + (3, 2))
            sc, ss = self.sin_al * c, self.sin_al * s
            jac[..., 0, 0] = ct * sc + st * s
            jac[..., 1, 0] = ct * ss - st * c
            np.multiply(ct, self.sign * self.cos_al, out=jac[..., 2, 0])
            jac[..., 0, 1] = st * sc - ct * s
            jac[..., 1, 1] = st * ss + ct * c
            np.multiply(st, self.sign * self.cos_al, out=jac[..., 2, 1])
            return p, jac
        a, b = self.a, self.b
        t = self._t_of_psi(th + self.psi0)
        c, s = np.cos(t), np.sin(t)
        d = np.empty(lead + (3,))
        np.multiply(a, c, out=d[..., 0])
        np.multiply(b, s, out=d[..., 1])
        d[..., 2] = 1.0
        d2 = np.einsum("...i,...i->...", d, d)
        inv_d = 1.0 / np.sqrt(d2)
        e = d * inv_d[..., None]
        p = e * rho[..., None]
        if self.sign < 0:
            p[..., 2] *= -1.0
        if not jacobian:
            return p, None
        # w ~ d' |d|^2 - d (d . d'), |.| = |d| |d x d'|
        dp0, dp1 = -a * s, b * c
        dd = (b * b - a * a) * s * c
        scale = inv_d / np.sqrt((b * c) ** 2 + (a * s) ** 2 + (a * b) ** 2)
        w = -d * (dd * scale)[..., None]
        w[..., 0] += dp0 * d2 * scale
        w[..., 1] += dp1 * d2 * scale
        with np.errstate(invalid="ignore", divide="ignore"):
            inv = 1.0 / rho
        ct, st = (big_x * inv)[..., None], (big_y * inv)[..., None]
        jac = np.empty(lead + (3, 2))
        jac[..., 0] = ct * e - st * w
        jac[..., 1] = st * e + ct * w
        if self.sign < 0:
            jac[..., 2, :] *= -1.0
        return p, jac

    def inverse(self, p: Array) -> Array:
        """Flat coordinates; NaN for points on the other nappe (not covered)."""
        x, y, z = p[..., 0], p[..., 1], self.sign * p[..., 2]
        rho = np.sqrt(x * x + y * y + z * z)
        t = np.arctan2(y / self.b, x / self.a)
        if self.circular:
            th = self.sin_al * (t - self.t0)
        else:
            th = self.psi(t) - self.psi0
        th = wrap_centered(th, self.sector)
        u = rho * np.cos(th) - self.rho0
        v = rho * np.sin(th)
        other = z < -1e-12 * self.shape.size
        if np.any(other):
            u = np.where(other, np.nan, u)
            v = np.where(other, np.nan, v)
        return np.stack([u, v], axis=-1)

    def domain(self) -> Domain:
        half = 0.5 * self.sector
        return Domain(
            u=(-self.rho0 if half <= 0.5 * math.pi else -math.inf, math.inf),
            description=(
                f"the sector of angle {self.sector:.6g} rad with its apex (the cone's apex) at"
                f" (u, v) = ({-self.rho0:.6g}, 0), symmetric about v = 0; not periodic"
            ),
        )

    def contains(self, uv: Array) -> NDArray[np.bool_]:
        """Inside the open sector (apex excluded): the flat image of the nappe, cut once."""
        big_x = uv[..., 0] + self.rho0
        th = np.arctan2(uv[..., 1], big_x)
        return (np.hypot(big_x, uv[..., 1]) > 0) & (np.abs(th) < 0.5 * self.sector)

    def seams(self) -> list[str]:
        half = 0.5 * self.sector
        return [
            f"the sector's edges, the rays at angle +-{half:.6g} rad from the flat apex"
            f" ({-self.rho0:.6g}, 0), glue along the generator opposite the chart centre"
        ]

    def sample_box(self) -> tuple[tuple[float, float], tuple[float, float]]:
        """A box with slant distance in [0.45, ~1.9] rho0 and polar angle within 80% of the edge."""
        r0 = self.rho0
        h = 0.45 * r0 * math.tan(min(0.4 * self.sector, 1.2))
        return (-0.55 * r0, 0.6 * r0), (-h, h)

    def singular_points(self) -> Array:
        """The apex."""
        return np.zeros((1, 3))


Cone.CHARTS = {"develop": ConeDevelop, "paper": ConePaper}
SHAPE = Cone
