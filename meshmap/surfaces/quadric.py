"""Shared geometry of quadrics in standard form: ``x^T diag(d) x + 2 b.x + c = 0``."""

from __future__ import annotations

import numpy as np

from ..numerics import quadric_nearest
from ..surface import Array, Shape


class QuadricShape(Shape):
    """A quadric in standard (diagonal) form; subclasses give ``d``, ``b``, ``c``.

    The implicit value is ``g / |grad g|``: zero on the surface with unit gradient there, so
    it reads as a first-order signed distance (negative inside).
    """

    def coefficients_local(self) -> tuple[Array, Array, float]:
        """``(d, b, c)`` of the standard form."""
        raise NotImplementedError

    def _g(self, p: Array) -> tuple[Array, Array]:
        d, b, c = self.coefficients_local()
        w = d * p + b
        g = np.sum(p * (d * p + 2 * b), axis=-1) + c
        return g, w

    def implicit(self, p: Array) -> Array:
        """Scaled implicit value ``g / |grad g|`` (0 where the gradient vanishes)."""
        g, w = self._g(p)
        h = 2 * np.linalg.norm(w, axis=-1)
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(h > 0, g / h, g)

    def gradient(self, p: Array) -> Array:
        """Gradient of :meth:`implicit` (unit length on the surface)."""
        d, _, _ = self.coefficients_local()
        g, w = self._g(p)
        nw = np.linalg.norm(w, axis=-1, keepdims=True)
        h = 2 * nw
        with np.errstate(divide="ignore", invalid="ignore"):
            grad_h = 2 * d * w / nw
            out = 2 * w / h - g[..., None] * grad_h / h**2
        return np.where(h > 0, out, 0.0)

    def nearest(self, p: Array) -> Array:
        """Exact nearest points (Lagrange root, see :func:`meshmap.numerics.quadric_nearest`)."""
        d, b, c = self.coefficients_local()
        return quadric_nearest(p, d, b, c)

    def quadric_matrix(self) -> Array:
        """4x4 symmetric matrix of eq. (1) in local coordinates."""
        d, b, c = self.coefficients_local()
        q = np.zeros((4, 4))
        q[:3, :3] = np.diag(d)
        q[:3, 3] = q[3, :3] = b
        q[3, 3] = c
        return q
