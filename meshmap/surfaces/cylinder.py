"""Cylinder ``x^2/a^2 + y^2/b^2 = 1`` (eq. 10 for ``a = b``) and its maps.

* ``paper``: eq. (11) as printed, ``[a cos v, b sin v, u]`` (``v`` an angle). It is isometric
  only for ``a = b = 1``; otherwise lengths along ``v`` are scaled by the radius.
* ``unroll``: the isometric development. ``u`` runs along the axis and ``v`` is arc length
  around the cross-section, both measured from the chart centre. For the circular cylinder
  ``[a cos(phi0 + v/a), a sin(phi0 + v/a), z0 + u]``; for the elliptic one ``v`` is the arc
  length of the ellipse ``(a cos t, b sin t)`` from the centre's ``t0`` (computed with
  :class:`~meshmap.numerics.PeriodicIntegral`). ``v`` is periodic with the perimeter; the seam
  is the generator opposite the chart centre.
"""

from __future__ import annotations

import math
from functools import cached_property

import numpy as np

from meshmap.analytic import Chart, ParamSpec
from meshmap.numerics import PeriodicIntegral, PeriodicInverse, wrap_centered
from meshmap.surface import Array, Domain
from meshmap.surfaces.quadric import QuadricShape
from meshmap.tolerances import SUPPORT


class Cylinder(QuadricShape):
    """Elliptic cylinder ``x^2/a^2 + y^2/b^2 = 1`` around the z axis (circular when a = b)."""

    name = "cylinder"
    equation = "x^2/a^2 + y^2/b^2 = 1 (eq. 10 when a = b)"
    PARAMS = (
        ParamSpec("a", "radius (semi-axis along x)"),
        ParamSpec("b", "semi-axis along y (defaults to a: circular)", default_from="a"),
    )
    EXAMPLES = ({"a": 1.0}, {"a": 2.5}, {"a": 2.0, "b": 1.0}, {"a": 1.0, "b": 1.6})
    AXIS_PARAMS = ("a", "b")

    def validate(self) -> None:
        """a, b > 0."""
        self.require_positive("a", "b")

    @property
    def circular(self) -> bool:
        """Whether the cross-section is a circle (a = b)."""
        return self.params["a"] == self.params["b"]

    def coefficients_local(self) -> tuple[Array, Array, float]:
        """Standard form ``x^2/a^2 + y^2/b^2 - 1 = 0``."""
        a, b = self.params["a"], self.params["b"]
        return np.array([1 / a**2, 1 / b**2, 0.0]), np.zeros(3), -1.0

    @property
    def scaled_quadric(self) -> bool:
        """Only when elliptic: the circular one's implicit value is the exact signed distance."""
        return not self.circular

    def implicit(self, p: Array) -> Array:
        """Signed distance ``sqrt(x^2 + y^2) - a`` (circular); ``g / |grad g|`` otherwise."""
        if not self.circular:
            return super().implicit(p)
        return np.hypot(p[..., 0], p[..., 1]) - self.params["a"]

    def gradient(self, p: Array) -> Array:
        """Unit radial direction in the xy plane (circular; +x on the axis)."""
        if not self.circular:
            return super().gradient(p)
        out = np.zeros(np.shape(p))
        out[..., :2] = self._radial(p)
        return out

    @staticmethod
    def _radial(p: Array) -> Array:
        """(..., 2) unit vector ``(x, y) / r``; ``(1, 0)`` on the axis (a deterministic choice)."""
        r = np.hypot(p[..., 0], p[..., 1])[..., None]
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(r > 0, p[..., :2] / r, np.array([1.0, 0.0]))

    def signed_distance(self, p: Array) -> tuple[Array, Array, Array]:
        """Circular: ``rho - a`` with the radial foot and normal, closed form (the general
        solver for points on the axis and for elliptic cylinders)."""
        a = self.params["a"]
        if a != self.params["b"]:
            return super().signed_distance(p)
        x, y = p[..., 0], p[..., 1]
        rho = np.sqrt(x * x + y * y)  # faster than hypot; no overflow at any sane size
        if not np.all(rho > 0):
            return super().signed_distance(p)
        n = np.zeros(np.shape(p))
        n[..., 0] = p[..., 0] / rho
        n[..., 1] = p[..., 1] / rho
        foot = a * n
        foot[..., 2] = p[..., 2]
        return rho - a, foot, n

    def nearest(self, p: Array) -> Array:
        """Nearest points: radial projection (circular), else the Lagrange root, polished.

        Circular: axis points have a circle of nearest points; the one towards +x is
        returned. Elliptic: :func:`~meshmap.numerics.quadric_nearest` picks the global
        minimiser; near the ridge ``y = 0, |x| < (a^2 - b^2)/a`` (``a > b``), where two points
        tie, its root sits next to a pole and loses digits, so two Newton steps on the angle
        ``t`` of ``(a cos t, b sin t)`` put the result exactly on the surface.
        """
        p = np.asarray(p, dtype=np.float64)
        out = np.array(p, dtype=np.float64, copy=True)
        if self.circular:
            out[..., :2] = self.params["a"] * self._radial(p)
            return out
        a, b = self.params["a"], self.params["b"]
        # on the ridge the root reaches the pole of 1 / (1 + mu d): 0/0 there, which
        # quadric_nearest detects (non-finite) and redoes from a nudged point
        with np.errstate(invalid="ignore", divide="ignore"):
            rough = super().nearest(p)
        t = np.arctan2(rough[..., 1] / b, rough[..., 0] / a)
        px, py = p[..., 0], p[..., 1]
        for _ in range(3):
            c, s = np.cos(t), np.sin(t)
            ex, ey = a * c - px, b * s - py
            slope = b * c * ey - a * s * ex  # d/dt of |E(t) - p|^2 / 2
            curv = (a * s) ** 2 + (b * c) ** 2 - a * c * ex - b * s * ey
            t = t - np.where(curv > 0, slope / np.where(curv > 0, curv, 1.0), 0.0)
        out[..., 0] = a * np.cos(t)
        out[..., 1] = b * np.sin(t)
        return out

    def default_center(self) -> Array:
        """The point (a, 0, 0)."""
        return np.array([self.params["a"], 0.0, 0.0])

    def support(self, d: Array) -> tuple[float, Array | None]:
        """``sup d . x = sqrt(a^2 d_x^2 + b^2 d_y^2)`` when ``d_z = 0``, else unbounded.

        ``|d_z| <= SUPPORT |d|`` counts as zero. The maximisers form the generator through
        ``(a^2 d_x, b^2 d_y) / sup``; its point at ``z = 0`` (nearest the default centre) is
        returned.
        """
        d, n = self._direction(d)
        if abs(d[2]) > SUPPORT * n:
            return math.inf, None
        if n == 0:
            return 0.0, self.default_center()
        a, b = self.params["a"], self.params["b"]
        h = math.hypot(a * d[0], b * d[1])
        return h, np.array([a * a * d[0] / h, b * b * d[1] / h, 0.0])

    @property
    def size(self) -> float:
        """The larger semi-axis."""
        return max(self.params["a"], self.params["b"])

    @cached_property
    def arc_length(self) -> PeriodicIntegral:
        """Arc length ``s(t)`` of the cross-section ``(a cos t, b sin t)`` from ``t = 0``."""
        a, b = self.params["a"], self.params["b"]

        def speed(t: Array) -> Array:
            return np.hypot(a * np.sin(t), b * np.cos(t))

        return PeriodicIntegral(speed, constant=a if self.circular else None)

    @cached_property
    def arc_length_inverse(self) -> PeriodicInverse:
        """Fast inverse ``t(s)`` of :attr:`arc_length` (built once per shape)."""
        return PeriodicInverse(self.arc_length)

    @property
    def perimeter(self) -> float:
        """Perimeter of the cross-section (``2 pi a`` when circular)."""
        return self.arc_length.total


class CylinderPaper(Chart):
    """The paper's eq. (11), verbatim: ``[a cos v, b sin v, u]`` (``b = a`` as printed)."""

    name = "paper"
    kind = "none"
    source = "paper eq. (11)"
    description = (
        "u along the axis, v the angle around it; isometric only for a = b = 1"
        " (lengths along v are scaled by the radius)"
    )
    centred = False
    orientation = -1.0  # du x dv points towards the axis

    @classmethod
    def kind_for(cls, shape: Cylinder) -> str:
        """Isometric for the unit circular cylinder, else none."""
        return "isometric" if shape.params["a"] == shape.params["b"] == 1.0 else "none"

    def evaluate(self, uv: Array, jacobian: bool = True) -> tuple[Array, Array | None]:
        """Points and Jacobians of eq. (11)."""
        a, b = self.shape.params["a"], self.shape.params["b"]
        v = uv[..., 1]
        c, s = np.cos(v), np.sin(v)
        p = np.empty(uv.shape[:-1] + (3,))
        np.multiply(a, c, out=p[..., 0])
        np.multiply(b, s, out=p[..., 1])
        p[..., 2] = uv[..., 0]
        if not jacobian:
            return p, None
        jac = np.zeros(uv.shape[:-1] + (3, 2))
        jac[..., 2, 0] = 1.0
        np.multiply(-a, s, out=jac[..., 0, 1])
        np.multiply(b, c, out=jac[..., 1, 1])
        return p, jac

    def inverse(self, p: Array) -> Array:
        """``u = z``, ``v = atan2(y / b, x / a)`` in ``(-pi, pi]``."""
        a, b = self.shape.params["a"], self.shape.params["b"]
        v = np.arctan2(p[..., 1] / b, p[..., 0] / a)
        return np.stack([p[..., 2], v], axis=-1)

    def domain(self) -> Domain:
        return Domain(
            v=(-math.pi, math.pi), periods=(None, 2 * math.pi),
            description="u = z (any), v the angle in (-pi, pi], periodic",
        )

    def seams(self) -> list[str]:
        return [f"v = +-pi: the generator through (x, y) = ({-self.shape.params['a']:g}, 0)"]

    def sample_box(self) -> tuple[tuple[float, float], tuple[float, float]]:
        h = self.shape.size
        return (-h, h), (-3.0, 3.0)


class CylinderUnroll(Chart):
    """Isometric unrolling: ``u`` along the axis, ``v`` arc length around it (see module doc)."""

    name = "unroll"
    kind = "isometric"
    source = "unrolling the developable cylinder (docs/maths.md)"
    description = (
        "isometric; u along the axis, v arc length around the cross-section, both from the"
        " chart centre; v is periodic with the perimeter"
    )
    orientation = -1.0  # du x dv points towards the axis

    def __init__(self, shape: Cylinder, center: Array) -> None:
        super().__init__(shape, center)
        self.a, self.b = shape.params["a"], shape.params["b"]
        self.circular = shape.circular
        self.z0 = float(center[2])
        self.t0 = math.atan2(center[1] / self.b, center[0] / self.a)
        self.arc = shape.arc_length
        self.perimeter = self.arc.total
        self.s0 = float(self.arc(np.float64(self.t0)))
        self._t_of_s = None if self.circular else shape.arc_length_inverse

    def evaluate(self, uv: Array, jacobian: bool = True) -> tuple[Array, Array | None]:
        """Points and Jacobians; ``dp/du = z``, ``dp/dv`` the unit tangent of the section."""
        a, b = self.a, self.b
        v = uv[..., 1]
        if self.circular:
            t = v * (1.0 / a)
            t += self.t0
        else:
            t = self._t_of_s(v + self.s0)
        c, s = np.cos(t), np.sin(t)
        p = np.empty(uv.shape[:-1] + (3,))
        np.multiply(a, c, out=p[..., 0])
        np.multiply(b, s, out=p[..., 1])
        np.add(uv[..., 0], self.z0, out=p[..., 2])
        if not jacobian:
            return p, None
        jac = np.zeros(uv.shape[:-1] + (3, 2))
        jac[..., 2, 0] = 1.0
        if self.circular:
            np.negative(s, out=jac[..., 0, 1])
            jac[..., 1, 1] = c
        else:
            tx, ty = -a * s, b * c
            inv = 1.0 / np.hypot(tx, ty)
            np.multiply(tx, inv, out=jac[..., 0, 1])
            np.multiply(ty, inv, out=jac[..., 1, 1])
        return p, jac

    def inverse(self, p: Array) -> Array:
        """``u = z - z0``; ``v`` the arc length from the centre, in ``(-P/2, P/2]``."""
        t = np.arctan2(p[..., 1] / self.b, p[..., 0] / self.a)
        if self.circular:
            v = self.a * (t - self.t0)
        else:
            v = self.arc(t) - self.s0
        return np.stack([p[..., 2] - self.z0, wrap_centered(v, self.perimeter)], axis=-1)

    def domain(self) -> Domain:
        h = 0.5 * self.perimeter
        return Domain(
            v=(-h, h), periods=(None, self.perimeter),
            description=(
                f"u = z - z0 (any); v arc length in (-{h:g}, {h:g}], periodic with the"
                f" perimeter {self.perimeter:g}"
            ),
        )

    def seams(self) -> list[str]:
        h = 0.5 * self.perimeter
        if self.circular:
            t = self.t0 + math.pi
        else:
            t = float(self._t_of_s(np.float64(self.s0 + h)))
        x, y = self.a * math.cos(t), self.b * math.sin(t)
        return [
            f"v = +-{h:g}: the generator through (x, y) = ({x:.6g}, {y:.6g}), opposite the"
            " chart centre"
        ]

    def sample_box(self) -> tuple[tuple[float, float], tuple[float, float]]:
        h = self.shape.size
        w = 0.45 * self.perimeter
        return (-h, h), (-w, w)


Cylinder.CHARTS = {"unroll": CylinderUnroll, "paper": CylinderPaper}
SHAPE = Cylinder
