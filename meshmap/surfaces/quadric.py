"""Shared geometry of quadrics in standard form: ``x^T diag(d) x + 2 b.x + c = 0``."""

from __future__ import annotations

import numpy as np

from meshmap.analytic import Shape
from meshmap.numerics import quadric_nearest
from meshmap.surface import Array


class QuadricShape(Shape):
    """A quadric in standard (diagonal) form; subclasses give ``d``, ``b``, ``c``.

    The implicit value is ``g / |grad g|``: zero on the surface with unit gradient there, so
    it reads as a first-order signed distance (negative inside).

    Families whose equation reads ``sum_j s_j x_j^2 / p_j^2 = rhs(x)`` (a coordinate's square
    over a parameter's, for some coordinates) say so in :attr:`AXIS_PARAMS`,
    :attr:`NEGATIVE_PARAMS` and :meth:`axis_form_rhs`; ``meshmap.fitting`` solves that form
    for the parameters.
    """

    #: The parameter ``p_j`` each coordinate ``x_j`` goes with in the form above, x first
    #: (None: no such term); empty for families not written in it.
    AXIS_PARAMS: tuple[str | None, ...] = ()
    #: The parameters whose term has the sign ``s_j = -1`` in that form.
    NEGATIVE_PARAMS: tuple[str, ...] = ()

    @classmethod
    def axis_form_rhs(cls, p: Array) -> Array:
        """The right side ``rhs`` of the form above at (n, 3) local points: 1 unless the
        family says otherwise."""
        return np.ones(len(p))

    @staticmethod
    def circular_or_not(a: float, rng: np.random.Generator) -> float:
        """A ``b`` for property tests: ``a`` half the time (circular), else ``a`` times a ratio
        in ``[0.3, 3]``."""
        return a if rng.uniform(0.0, 1.0) < 0.5 else a * rng.uniform(0.3, 3.0)

    @classmethod
    def random_params(cls, size: float, rng: np.random.Generator) -> dict[str, float]:
        """Parameters for property tests of the families with ``a`` and ``b``: ``a = size``,
        ``b`` from :meth:`circular_or_not`; only ``rng.uniform(lo, hi)`` is called, so tests
        may pass their own draws."""
        return {"a": size, "b": cls.circular_or_not(size, rng)}

    def coefficients_local(self) -> tuple[Array, Array, float]:
        """``(d, b, c)`` of the standard form."""
        raise NotImplementedError

    def _g(self, p: Array) -> tuple[Array, Array]:
        """``g(p)`` and ``w = D p + b`` (half the gradient), written out by components: a
        reduction over a last axis of length 3 costs more than the arithmetic."""
        d, b, c = self.coefficients_local()
        w = d * p + b
        x, y, z = p[..., 0], p[..., 1], p[..., 2]
        g = (w[..., 0] + b[0]) * x + (w[..., 1] + b[1]) * y + (w[..., 2] + b[2]) * z + c
        return g, w

    @staticmethod
    def _norm(w: Array) -> Array:
        return np.sqrt(w[..., 0] ** 2 + w[..., 1] ** 2 + w[..., 2] ** 2)

    def implicit(self, p: Array) -> Array:
        """Scaled implicit value ``g / |grad g|`` (0 where the gradient vanishes)."""
        g, w = self._g(p)
        return self._value(g, self._norm(w))

    def gradient(self, p: Array) -> Array:
        """Gradient of :meth:`implicit` (unit length on the surface)."""
        g, w = self._g(p)
        return self._gradient(g, w, self._norm(w))

    def implicit_and_gradient(self, p: Array) -> tuple[Array, Array]:
        """:meth:`implicit` and :meth:`gradient`, from one evaluation of ``g`` where
        :attr:`scaled_quadric`."""
        if not self.scaled_quadric:
            return self.implicit(p), self.gradient(p)
        g, w = self._g(p)
        nw = self._norm(w)
        return self._value(g, nw), self._gradient(g, w, nw)

    @staticmethod
    def _value(g: Array, nw: Array) -> Array:
        """``g / 2|w|`` (``g`` where ``w = 0``)."""
        h = 2 * nw
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(h > 0, g / h, g)

    def _gradient(self, g: Array, w: Array, nw: Array) -> Array:
        """The gradient of ``g / 2|w|``: ``w / |w| - g D w / (2 |w|^3)`` (0 where ``w = 0``)."""
        d, _, _ = self.coefficients_local()
        nw = nw[..., None]
        with np.errstate(divide="ignore", invalid="ignore"):
            out = w / nw - (g[..., None] / (2 * nw**3)) * (d * w)
        return np.where(nw > 0, out, 0.0)

    @property
    def scaled_quadric(self) -> bool:
        """Yes, unless a subclass with a closed-form distance for its implicit value says
        otherwise."""
        return True

    def implicit_derivatives(self, p: Array, dd: Array, db: Array, dc: Array) -> Array:
        """Derivatives of :meth:`implicit` (``g / |grad g|``) at (n, 3) points along ``k``
        changes of the coefficients: ``dd``, ``db`` (k, 3) and ``dc`` (k,) -> (n, k).

        ``g`` is linear in the coefficients, ``d(g / 2|w|) = dg / 2|w| - g (w . dw) /
        2|w|^3`` with ``dw = dD p + db``; where ``w = 0`` the value is ``g`` and so is its
        derivative. Written out by components, leaving out the coefficients a change keeps
        (a parameter moves one or two of them). Only for :attr:`scaled_quadric` shapes.
        """
        g, w = self._g(p)
        nw = self._norm(w)
        out = np.empty((len(p), len(dc)))
        with np.errstate(divide="ignore", invalid="ignore"):
            first, second = 1.0 / (2.0 * nw), g / (2.0 * nw**3)
        for j in range(len(dc)):
            dg = np.full(len(p), float(dc[j]))
            wdw = np.zeros(len(p))
            for i in range(3):
                x, wi = p[:, i], w[:, i]
                if dd[j, i] != 0:
                    dg += dd[j, i] * (x * x)
                    wdw += dd[j, i] * (wi * x)
                if db[j, i] != 0:
                    dg += (2.0 * db[j, i]) * x
                    wdw += db[j, i] * wi
            out[:, j] = np.where(nw > 0, dg * first - second * wdw, dg)
        return out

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


class CircularConformalMap:
    """What the closed-form ``conformal`` maps of the surfaces of revolution share: they exist
    for a circular cross-section (``a == b``) only. Subclasses set :attr:`surface_words`."""

    #: The elliptic surface, for the message: ``an elliptic paraboloid``.
    surface_words = "an elliptic surface"

    @classmethod
    def unavailable_reason(cls, shape: Shape) -> str | None:
        if shape.circular:
            return None
        return (
            f"no closed-form conformal map exists for {cls.surface_words} (a != b); use"
            " 'stretched', whose distortion is reported, or a numerical parametrization"
        )


def radial_jacobian(shape: tuple[int, ...], sx: float, sy: float, g: Array, mu: Array,
                    dz: Array, zx: Array, zy: Array) -> Array:
    """(..., 3, 2) Jacobian of ``(sx g (1 - mu Z Z^T) ..., z(|Z|))``: the isothermal charts of
    the surfaces of revolution (paraboloid, two-sheet hyperboloid), with ``Z = (zx, zy)``,
    ``d(x, y)/dZ = g (I - mu Z Z^T)`` stretched by ``(sx, sy)`` and ``dz/dZ = dz Z``."""
    jac = np.empty(shape + (3, 2))
    cross = -g * mu * zx * zy
    jac[..., 0, 0] = sx * g * (1.0 - mu * zx * zx)
    jac[..., 0, 1] = sx * cross
    jac[..., 1, 0] = sy * cross
    jac[..., 1, 1] = sy * g * (1.0 - mu * zy * zy)
    jac[..., 2, 0] = dz * zx
    jac[..., 2, 1] = dz * zy
    return jac


class StretchedMap:
    """What the ``stretched`` maps share (put before the conformal chart they stretch).

    Each is the conformal map of the circular surface of radius ``sqrt(a b)``, stretched by
    ``(a, b) / sqrt(a b)``: available for every ``a, b``, conformal exactly when ``a == b``
    (``auto`` then prefers the ``conformal`` map itself), of no kind otherwise.
    """

    name = "stretched"
    kind = "none"
    auto_rank = 1

    @classmethod
    def unavailable_reason(cls, shape: Shape) -> str | None:
        return None

    @classmethod
    def kind_for(cls, shape: Shape) -> str:
        return "conformal" if shape.circular else "none"
