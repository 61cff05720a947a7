"""Sphere ``x^2 + y^2 + z^2 = R^2`` (eq. 16) and its maps.

The azimuthal maps all have the form ``p = R (cos g n0 + sin g (u e1 + v e2) / rho)`` with
``rho = |(u, v)|`` and a radial law ``g(rho)`` (the angle at the sphere's centre between ``p``
and the chart centre ``R n0``):

* stereographic, ``g = 2 atan(rho / 2R)``: conformal, unit scale at the chart centre;
* azimuthal equidistant (geodesic polar), ``g = rho / R``: distances from the centre kept;
* Lambert equal-area, ``g = 2 asin(rho / 2R)``: areas kept.

The paper's eq. (17) is stereographic with ``g = 2 atan(rho / R)`` about the south pole
(scale 2 there); eq. (18) is the spherical-angle map.
"""

from __future__ import annotations

import math

import numpy as np

from meshmap.analytic import Chart, ParamSpec
from meshmap.numerics import rotate, rotate_jacobian, tangent_frame
from meshmap.surface import Array, Domain
from meshmap.surfaces.quadric import QuadricShape


class Sphere(QuadricShape):
    """Sphere of radius ``R`` centred at the origin."""

    name = "sphere"
    equation = "x^2 + y^2 + z^2 = R^2 (eq. 16)"
    PARAMS = (ParamSpec("R", "radius"),)
    EXAMPLES = ({"R": 38.1}, {"R": 1.0})

    @classmethod
    def random_params(cls, size: float, rng: np.random.Generator) -> dict[str, float]:
        """Parameters for property tests, a surface about ``size`` long; only
        ``rng.uniform(lo, hi)`` is called, so tests may pass their own draws."""
        return {"R": size}

    def validate(self) -> None:
        """R > 0."""
        self.require_positive("R")

    def coefficients_local(self) -> tuple[Array, Array, float]:
        """Standard form coefficients."""
        return np.ones(3), np.zeros(3), -self.params["R"] ** 2

    @property
    def scaled_quadric(self) -> bool:
        """No: its implicit value is the exact signed distance."""
        return False

    def implicit(self, p: Array) -> Array:
        """Signed distance ``|p| - R``."""
        return np.linalg.norm(p, axis=-1) - self.params["R"]

    def gradient(self, p: Array) -> Array:
        """Unit radial direction."""
        with np.errstate(invalid="ignore", divide="ignore"):
            return p / np.linalg.norm(p, axis=-1, keepdims=True)

    def nearest(self, p: Array) -> Array:
        """Radial projection (the north pole for the centre itself)."""
        r = np.linalg.norm(p, axis=-1, keepdims=True)
        top = np.array([0.0, 0.0, 1.0])
        with np.errstate(invalid="ignore", divide="ignore"):
            unit = np.where(r > 0, p / r, top)
        return self.params["R"] * unit

    def signed_distance(self, p: Array) -> tuple[Array, Array, Array]:
        """``|p| - R`` and the radial foot and normal: closed form (the general solver for
        the centre itself, which every surface point is nearest)."""
        rho = np.sqrt(np.einsum("...i,...i->...", p, p))
        if not np.all(rho > 0):
            return super().signed_distance(p)
        n = p / rho[..., None]
        return rho - self.params["R"], self.params["R"] * n, n

    def default_center(self) -> Array:
        """The top, (0, 0, R)."""
        return np.array([0.0, 0.0, self.params["R"]])

    def support(self, d: Array) -> tuple[float, Array | None]:
        """``sup d . x = R |d|`` at ``R d / |d|``."""
        d, n = self._direction(d)
        if n == 0:
            return 0.0, self.default_center()
        return self.params["R"] * n, (self.params["R"] / n) * d

    @property
    def size(self) -> float:
        """The radius."""
        return self.params["R"]


class AzimuthalChart(Chart):
    """Azimuthal map about a centre ``R n0`` with radial law ``g(rho)`` (see module doc)."""

    def __init__(self, shape: Sphere, center: Array) -> None:
        super().__init__(shape, center)
        self.R = shape.params["R"]
        self.frame = self._frame(center)
        self._identity_frame = bool(np.array_equal(self.frame, np.eye(3)))
        diagonal = np.diag(self.frame)
        self._diagonal_frame = (
            diagonal
            if not self._identity_frame and np.array_equal(self.frame, np.diag(diagonal))
            else None
        )
        self.orientation = float(
            np.sign(np.cross(self.frame[:, 0], self.frame[:, 1]) @ self.frame[:, 2])
        )

    def _frame(self, center: Array) -> Array:
        return tangent_frame(center / np.linalg.norm(center))

    # radial law: angle, its derivative, inverse, derivative at 0 ------------------------
    def gamma(self, rho: Array) -> Array:
        raise NotImplementedError

    def dgamma(self, rho: Array) -> Array:
        raise NotImplementedError

    def rho(self, gamma: Array) -> Array:
        raise NotImplementedError

    def evaluate(self, uv: Array, jacobian: bool = True) -> tuple[Array, Array | None]:
        """Points and Jacobians (see module docstring for the formula).

        Computed in the chart's frame ``[e1, e2, n0]`` and rotated once at the end.
        """
        r = self.R
        u, v = uv[..., 0], uv[..., 1]
        rho = np.hypot(u, v)
        zero = rho == 0
        with np.errstate(divide="ignore", invalid="ignore"):
            inv = 1.0 / rho
            xh, yh = u * inv, v * inv
        g = self.gamma(rho)
        sg, cg = np.sin(g), np.cos(g)
        with np.errstate(invalid="ignore"):
            s_over = sg * inv
        if np.any(zero):  # the centre itself: any direction will do, sin(g)/rho -> g'(0)
            xh, yh, s_over = (np.where(zero, a, b) for a, b in
                              ((1.0, xh), (0.0, yh), (self.dgamma(np.zeros(1))[0], s_over)))
        p = np.empty(uv.shape[:-1] + (3,))
        p[..., 0] = r * sg * xh
        p[..., 1] = r * sg * yh
        p[..., 2] = r * cg
        jac = None
        if jacobian:
            gp = r * self.dgamma(rho)
            so = r * s_over
            radial = gp * cg
            jac = np.empty(uv.shape[:-1] + (3, 2))
            jac[..., 0, 0] = so + (radial - so) * xh * xh
            jac[..., 1, 1] = so + (radial - so) * yh * yh
            jac[..., 0, 1] = jac[..., 1, 0] = (radial - so) * xh * yh
            t = -gp * sg
            jac[..., 2, 0] = t * xh
            jac[..., 2, 1] = t * yh
        if self._diagonal_frame is not None:  # the paper's south-pole chart: flip z in place
            p *= self._diagonal_frame
            if jac is not None:
                jac *= self._diagonal_frame[:, None]
        elif not self._identity_frame:
            p = rotate(self.frame, p)
            if jac is not None:
                jac = rotate_jacobian(self.frame, jac)
        return p, jac

    def inverse(self, p: Array) -> Array:
        """Flat coordinates of sphere points."""
        e1, e2, n0 = self.frame[:, 0], self.frame[:, 1], self.frame[:, 2]
        along = p @ n0
        t1, t2 = p @ e1, p @ e2
        tn = np.hypot(t1, t2)
        g = np.arctan2(tn, along)
        r = self.rho(g)
        with np.errstate(invalid="ignore", divide="ignore"):
            scale = np.where(tn > 0, r / np.where(tn > 0, tn, 1.0), 0.0)
        return np.stack([t1 * scale, t2 * scale], axis=-1)

    def singular_points(self) -> Array:
        """The antipode of the chart centre."""
        return (-self.R * self.frame[:, 2])[None, :]


class Stereographic(AzimuthalChart):
    """Stereographic projection from the antipode, unit scale at the chart centre."""

    name = "stereographic"
    kind = "conformal"
    source = "stereographic projection centred on the chart centre (docs/maths.md)"
    description = "conformal; scale 1 at the chart centre, 1/cos^2(g/2) elsewhere"

    def gamma(self, rho: Array) -> Array:
        return 2 * np.arctan(rho / (2 * self.R))

    def dgamma(self, rho: Array) -> Array:
        return (1 / self.R) / (1 + (rho / (2 * self.R)) ** 2)

    def rho(self, gamma: Array) -> Array:
        return 2 * self.R * np.tan(gamma / 2)

    def domain(self) -> Domain:
        return Domain(description="the whole plane; infinity is the antipode of the centre")


class Equidistant(AzimuthalChart):
    """Azimuthal equidistant (geodesic polar) map: geodesic distance from the centre kept."""

    name = "equidistant"
    kind = "none"
    auto_rank = 1
    source = "azimuthal equidistant (geodesic polar coordinates)"
    description = "radial lengths kept exactly; circles stretched by g/sin g"

    def gamma(self, rho: Array) -> Array:
        return rho / self.R

    def dgamma(self, rho: Array) -> Array:
        return np.full(np.shape(rho), 1 / self.R)

    def rho(self, gamma: Array) -> Array:
        return self.R * gamma

    def domain(self) -> Domain:
        return Domain(
            description=f"the disc |uv| < pi R = {math.pi * self.R:g}", max_radius=math.pi * self.R
        )


class EqualArea(AzimuthalChart):
    """Lambert azimuthal equal-area map."""

    name = "equal-area"
    kind = "equiareal"
    source = "Lambert azimuthal equal-area"
    description = "areas kept; radial scale cos(g/2), circles 1/cos(g/2)"

    def gamma(self, rho: Array) -> Array:
        return 2 * np.arcsin(np.minimum(rho / (2 * self.R), 1.0))

    def dgamma(self, rho: Array) -> Array:
        with np.errstate(divide="ignore", invalid="ignore"):
            return (1 / self.R) / np.sqrt(1 - (rho / (2 * self.R)) ** 2)

    def rho(self, gamma: Array) -> Array:
        return 2 * self.R * np.sin(gamma / 2)

    def domain(self) -> Domain:
        return Domain(
            description=f"the disc |uv| < 2R = {2 * self.R:g}", max_radius=2 * self.R
        )


class PaperStereographic(Stereographic):
    """The paper's eq. (17), verbatim: stereographic about the south pole, scale 2 there."""

    name = "paper"
    kind = "conformal"
    source = "paper eq. (17)"
    description = "conformal; scale 2 at (0, 0, -R) and infinite at the north pole"
    centred = False

    def _frame(self, center: Array) -> Array:
        # u -> x, v -> y and the centre at the south pole, as printed.
        return np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, -1.0]])

    def gamma(self, rho: Array) -> Array:
        return 2 * np.arctan(rho / self.R)

    def dgamma(self, rho: Array) -> Array:
        return (2 / self.R) / (1 + (rho / self.R) ** 2)

    def rho(self, gamma: Array) -> Array:
        return self.R * np.tan(gamma / 2)

    def domain(self) -> Domain:
        return Domain(description="the whole plane; infinity is the north pole (0, 0, R)")


class PaperSpherical(Chart):
    """The paper's eq. (18): ``[R sin u sin v, R cos u sin v, R cos v]``."""

    name = "paper-spherical"
    kind = "none"
    source = "paper eq. (18)"
    description = "spherical angles; neither conformal nor isometric (the paper says so)"
    centred = False

    def evaluate(self, uv: Array, jacobian: bool = True) -> tuple[Array, Array | None]:
        """Points and Jacobians of eq. (18)."""
        r = self.shape.params["R"]
        su, cu = np.sin(uv[..., 0]), np.cos(uv[..., 0])
        sv, cv = np.sin(uv[..., 1]), np.cos(uv[..., 1])
        p = r * np.stack([su * sv, cu * sv, cv], axis=-1)
        if not jacobian:
            return p, None
        du = r * np.stack([cu * sv, -su * sv, np.zeros_like(su)], axis=-1)
        dv = r * np.stack([su * cv, cu * cv, -sv], axis=-1)
        return p, np.stack([du, dv], axis=-1)

    def inverse(self, p: Array) -> Array:
        """Angles ``u = atan2(x, y)``, ``v = acos(z / R)``."""
        r = np.linalg.norm(p, axis=-1)
        v = np.arccos(np.clip(p[..., 2] / r, -1.0, 1.0))
        u = np.arctan2(p[..., 0], p[..., 1])
        return np.stack([u, v], axis=-1)

    def domain(self) -> Domain:
        return Domain(
            u=(-math.pi, math.pi), v=(0.0, math.pi), periods=(2 * math.pi, None),
            description="u in (-pi, pi] (periodic), v in [0, pi]",
        )

    def seams(self) -> list[str]:
        return ["u = +-pi: the half great circle x = 0, y < 0"]

    def sample_box(self) -> tuple[tuple[float, float], tuple[float, float]]:
        return (-3.0, 3.0), (0.2, 2.9)

    def singular_points(self) -> Array:
        r = self.shape.params["R"]
        return np.array([[0.0, 0.0, r], [0.0, 0.0, -r]])


Sphere.CHARTS = {
    "stereographic": Stereographic,
    "equidistant": Equidistant,
    "equal-area": EqualArea,
    "paper": PaperStereographic,
    "paper-spherical": PaperSpherical,
}
SHAPE = Sphere
