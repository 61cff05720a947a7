"""Hyperbolic paraboloid (saddle) ``z = x^2/a^2 - y^2/b^2`` and its map.

* ``graph``: the surface as the graph over its ``xy`` plane, shifted to the chart centre:
  ``(u, v) -> (x0 + u, y0 + v, (x0 + u)^2/a^2 - (y0 + v)^2/b^2)``. Closed form both ways
  (the inverse is ``u = x - x0, v = y - y0``), regular everywhere, covering the whole surface.
  It is neither conformal nor isometric: its metric ``I + grad z grad z^T`` stretches lengths
  along the gradient ``grad z = (2x/a^2, -2y/b^2)`` by ``sqrt(1 + |grad z|^2)`` and keeps them
  across it, so ``sigma1 = sqrt(1 + 4 (x^2/a^4 + y^2/b^4))``, ``sigma2 = 1``: isometric only
  at the saddle point itself, with distortion growing linearly away from it.

The saddle has negative Gaussian curvature ``K = -4 / (a^2 b^2 (1 + |grad z|^2)^2)``
everywhere, so no isometric map of any part of it exists. It is not a surface of revolution
(for ``a == b`` it is ``z = 2 x' y' / a^2`` in axes turned by 45 degrees) and no closed-form
conformal map is known. A pattern placed about the saddle point with ``graph`` has angle and
length distortion ``sigma1 - 1 ~ 2 (x^2/a^4 + y^2/b^4)`` (reported by
:func:`meshmap.distortion`), small within ``|x| << a^2, |y| << b^2``.
"""

from __future__ import annotations

import math

import numpy as np

from meshmap.analytic import Chart, ParamSpec
from meshmap.surface import Array, Domain
from meshmap.surfaces.hyperboloid import polish_nearest
from meshmap.surfaces.quadric import QuadricShape


class HyperbolicParaboloid(QuadricShape):
    """Hyperbolic paraboloid ``z = x^2/a^2 - y^2/b^2``, saddle point at the origin.

    Parameters
    ----------
    a, b : float
        The parabolas in the planes ``y = 0`` and ``x = 0`` are ``z = x^2/a^2`` (opening up)
        and ``z = -y^2/b^2`` (opening down); ``b`` defaults to ``a``. Both must be > 0.

    Notes
    -----
    Standard form ``d = (1/a^2, -1/b^2, 0)``, ``b = (0, 0, -1/2)``, ``c = 0``. The implicit
    value is positive below the surface, so normals point down (``-z`` at the saddle point),
    as on the paraboloid.
    """

    name = "hyperbolic-paraboloid"
    equation = "z = x^2/a^2 - y^2/b^2"
    PARAMS = (
        ParamSpec("a", "z = x^2/a^2 along the x axis (the parabola opening up)"),
        ParamSpec("b", "z = -y^2/b^2 along the y axis (defaults to a)", default_from="a"),
    )
    EXAMPLES = ({"a": 1.0}, {"a": 2.5}, {"a": 1.0, "b": 2.0}, {"a": 3.0, "b": 0.5})
    AXIS_PARAMS = ("a", "b")
    NEGATIVE_PARAMS = ("b",)

    @classmethod
    def axis_form_rhs(cls, p: Array) -> Array:
        """``z``: the saddle's equation ``x^2/a^2 - y^2/b^2 = z``."""
        return p[:, 2].copy()

    def validate(self) -> None:
        """a > 0 and b > 0."""
        self.require_positive("a", "b")

    def coefficients_local(self) -> tuple[Array, Array, float]:
        """Standard form ``x^2/a^2 - y^2/b^2 - z = 0``."""
        a, b = self.params["a"], self.params["b"]
        return np.array([1 / a**2, -1 / b**2, 0.0]), np.array([0.0, 0.0, -0.5]), 0.0

    def nearest(self, p: Array) -> Array:
        """Exact nearest points: :func:`~meshmap.numerics.quadric_nearest`, then
        :func:`~meshmap.surfaces.hyperboloid.polish_nearest` for points with two nearest
        points (on the planes ``x = 0`` or ``y = 0`` beyond the focal parabolas; one is
        returned)."""
        p = np.asarray(p, dtype=np.float64)
        d, b, c = self.coefficients_local()
        with np.errstate(invalid="ignore", divide="ignore"):
            rough = super().nearest(p)
        out = polish_nearest(p, rough, d, b, c, self.size)
        # On the z axis the saddle point is always a stationary point; at (and near) the focal
        # points (0, 0, a^2/2) and (0, 0, -b^2/2) the minimum is so flat (quartic) that the
        # root above may stop short of it.
        on_axis = (p[..., 0] == 0) & (p[..., 1] == 0)
        if np.any(on_axis):
            closer = on_axis & (np.abs(p[..., 2]) <= np.linalg.norm(out - p, axis=-1))
            out = np.where(closer[..., None], 0.0, out)
        return out

    def default_center(self) -> Array:
        """The saddle point, ``(0, 0, 0)``."""
        return np.zeros(3)

    def support(self, d: Array) -> tuple[float, Array | None]:
        """Unbounded for every ``d != 0``: along ``y = 0`` (``d_z > 0``) or ``x = 0``
        (``d_z < 0``) ``d . x`` grows quadratically, and for ``d_z = 0`` linearly in ``x, y``."""
        _, n = self._direction(d)
        if n == 0:
            return 0.0, self.default_center()
        return math.inf, None

    @property
    def size(self) -> float:
        """``max(a, b)``."""
        return max(self.params["a"], self.params["b"])


class HyperbolicParaboloidGraph(Chart):
    """The graph over the ``xy`` plane, ``(u, v) = (x - x0, y - y0)`` (module docstring)."""

    name = "graph"
    kind = "none"
    source = "the graph z = x^2/a^2 - y^2/b^2"
    description = (
        "u, v along x and y from the chart centre; lengths along grad z stretched by"
        " sqrt(1 + |grad z|^2), across it kept (isometric only at the saddle point)"
    )
    orientation = -1.0  # du x dv points up; the implicit gradient points down

    def __init__(self, shape: HyperbolicParaboloid, center: Array) -> None:
        super().__init__(shape, center)
        self.ia2 = 1.0 / shape.params["a"] ** 2
        self.ib2 = 1.0 / shape.params["b"] ** 2
        self.x0, self.y0 = float(center[0]), float(center[1])

    def evaluate(self, uv: Array, jacobian: bool = True) -> tuple[Array, Array | None]:
        """Points and Jacobians of the graph."""
        x = uv[..., 0] + self.x0
        y = uv[..., 1] + self.y0
        p = np.empty(uv.shape[:-1] + (3,))
        p[..., 0] = x
        p[..., 1] = y
        p[..., 2] = x * x * self.ia2 - y * y * self.ib2
        if not jacobian:
            return p, None
        jac = np.zeros(uv.shape[:-1] + (3, 2))
        jac[..., 0, 0] = 1.0
        jac[..., 1, 1] = 1.0
        jac[..., 2, 0] = 2.0 * self.ia2 * x
        jac[..., 2, 1] = -2.0 * self.ib2 * y
        return p, jac

    def inverse(self, p: Array) -> Array:
        """``u = x - x0``, ``v = y - y0``."""
        out = np.empty(p.shape[:-1] + (2,))
        out[..., 0] = p[..., 0] - self.x0
        out[..., 1] = p[..., 1] - self.y0
        return out

    def domain(self) -> Domain:
        return Domain(description="the whole plane (the graph covers the whole saddle)")

    def sample_box(self) -> tuple[tuple[float, float], tuple[float, float]]:
        a, b = self.shape.params["a"], self.shape.params["b"]
        h = math.sqrt(a * b)
        return (-h, h), (-h, h)


HyperbolicParaboloid.CHARTS = {"graph": HyperbolicParaboloidGraph}
SHAPE = HyperbolicParaboloid
