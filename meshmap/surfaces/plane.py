"""The plane ``z = 0`` and its identity map."""

from __future__ import annotations

import math

import numpy as np

from meshmap.analytic import Chart
from meshmap.surface import Array, Domain
from meshmap.surfaces.quadric import QuadricShape
from meshmap.tolerances import SUPPORT


class Plane(QuadricShape):
    """The plane ``z = 0`` (place it anywhere with the pose)."""

    name = "plane"
    equation = "z = 0"
    PARAMS = ()

    @classmethod
    def random_params(cls, size: float, rng: np.random.Generator) -> dict[str, float]:
        """No parameters (property tests draw the pose)."""
        return {}

    def coefficients_local(self) -> tuple[Array, Array, float]:
        """Standard form ``2 * (z / 2) = 0``."""
        return np.zeros(3), np.array([0.0, 0.0, 0.5]), 0.0

    @property
    def scaled_quadric(self) -> bool:
        """No: its implicit value is the exact signed distance."""
        return False

    def implicit(self, p: Array) -> Array:
        """Signed distance ``z``."""
        return p[..., 2].copy()

    def gradient(self, p: Array) -> Array:
        """The unit normal ``+z``."""
        return np.broadcast_to(np.array([0.0, 0.0, 1.0]), p.shape).copy()

    def nearest(self, p: Array) -> Array:
        """Orthogonal projection onto ``z = 0``."""
        q = np.array(p, dtype=np.float64, copy=True)
        q[..., 2] = 0.0
        return q

    def signed_distance(self, p: Array) -> tuple[Array, Array, Array]:
        """``z``, the projection and ``+z``: closed form."""
        n = np.zeros(np.shape(p))
        n[..., 2] = 1.0
        return np.array(p[..., 2], dtype=np.float64), self.nearest(p), n

    def default_center(self) -> Array:
        """The origin."""
        return np.zeros(3)

    def support(self, d: Array) -> tuple[float, Array | None]:
        """``sup d . x = 0`` at the origin when ``d`` is along ``z`` (the whole plane ties and
        the default centre is returned); unbounded otherwise (``|d_xy| > SUPPORT |d|``)."""
        d, n = self._direction(d)
        if math.hypot(d[0], d[1]) > SUPPORT * n:
            return math.inf, None
        return 0.0, self.default_center()

    @property
    def size(self) -> float:
        """A plane has no size; 1 length unit."""
        return 1.0


class PlaneIdentity(Chart):
    """``(u, v) -> chart centre + (u, v, 0)``: isometric."""

    name = "identity"
    kind = "isometric"
    source = "identity"
    description = "the plane itself; no distortion"

    def evaluate(self, uv: Array, jacobian: bool = True) -> tuple[Array, Array | None]:
        """Points and the constant Jacobian."""
        p = np.concatenate([uv + self.center[:2], np.zeros(uv.shape[:-1] + (1,))], axis=-1)
        if not jacobian:
            return p, None
        jac = np.broadcast_to(np.eye(3, 2), uv.shape[:-1] + (3, 2)).copy()
        return p, jac

    def inverse(self, p: Array) -> Array:
        """``(x, y)`` relative to the chart centre."""
        return p[..., :2] - self.center[:2]

    def domain(self) -> Domain:
        return Domain()


Plane.CHARTS = {"identity": PlaneIdentity}
SHAPE = Plane
