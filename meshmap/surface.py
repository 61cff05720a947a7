"""The surface contract: what every stage of meshmap asks of a surface.

A :class:`Surface` is a surface placed in the world together with a chart, a map from flat
coordinates ``(u, v)`` onto it. Mapping, placement, splines and export use nothing else, so an
analytic surface (:class:`meshmap.analytic.AnalyticSurface`: a quadric or a torus with its
exact maps) and a triangulated one are interchangeable. A surface is immutable: another chart
or chart centre is another surface (:meth:`Surface.with_chart`).

All methods vectorise over leading dimensions: ``uv`` may be ``(2,)`` or ``(..., 2)`` and points
``(3,)`` or ``(..., 3)``.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

Array = NDArray[np.float64]

#: The kinds of map, strongest first. ``auto`` picks the strongest a surface offers.
MAP_KINDS = ("isometric", "conformal", "equiareal", "none")


@dataclass(frozen=True)
class Domain:
    """Where a chart's flat coordinates are valid.

    Parameters
    ----------
    u, v : (2,) float
        Bounds of each flat coordinate (may be infinite).
    periods : (2,) float or None
        Period of each flat coordinate, or None where it is not periodic.
    description : str
        Plain-language description, for people.
    max_radius : float
        Flat coordinates must satisfy ``|uv| < max_radius`` (disc-shaped domains).
    """

    u: tuple[float, float] = (-math.inf, math.inf)
    v: tuple[float, float] = (-math.inf, math.inf)
    periods: tuple[float | None, float | None] = (None, None)
    description: str = "the whole plane"
    max_radius: float = math.inf

    def reduce(self, delta: ArrayLike) -> Array:
        """(..., 2) differences of flat coordinates reduced modulo the periods (shortest)."""
        out = np.array(delta, dtype=np.float64, copy=True)
        for axis, period in enumerate(self.periods):
            if period:
                out[..., axis] -= period * np.round(out[..., axis] / period)
        return out

    def contains(self, uv: Array) -> NDArray[np.bool_]:
        """(..., 2) -> (...,) whether each flat point is inside the bounds (periodic
        coordinates are unbounded)."""
        ok = np.all(np.isfinite(uv), axis=-1)
        for axis, (lo, hi) in enumerate((self.u, self.v)):
            if self.periods[axis] is None:
                ok &= (uv[..., axis] >= lo) & (uv[..., axis] <= hi)
        if math.isfinite(self.max_radius):
            ok &= np.hypot(uv[..., 0], uv[..., 1]) < self.max_radius
        return ok


@dataclass(frozen=True)
class MapOption:
    """One map a surface offers: its name, its kind, and whether a chart centre moves it."""

    name: str
    kind: str
    centred: bool = True


def as_points(x: ArrayLike, name: str = "points", dim: int = 3) -> Array:
    """Return ``x`` as a float64 array of shape ``(..., dim)`` or raise ``ValueError``."""
    arr = np.asarray(x, dtype=np.float64)
    if arr.ndim == 0 or arr.shape[-1] != dim:
        raise ValueError(f"expected `{name}` to have shape (..., {dim}), got {arr.shape}")
    return arr


class Surface(ABC):
    """What every stage of meshmap needs from a surface, in world coordinates.

    Methods take flat coordinates ``uv`` of shape ``(..., 2)`` or world points ``(..., 3)``.
    Implementations: :class:`meshmap.analytic.AnalyticSurface` (exact maps of the quadrics
    and the torus); a triangulated surface implements the same methods with a piecewise-linear
    chart and ``smooth = False``.
    """

    #: True when the chart is twice continuously differentiable (analytic maps); False for a
    #: piecewise-linear chart, whose Jacobian is constant on each triangle and jumps across
    #: edges. Methods that rely on curvature (classifying a bound at the surface's own
    #: extreme, tracking extremes by Newton steps) check it and use exact piecewise-linear
    #: counterparts instead (:mod:`meshmap.placement.piecewise`).
    smooth: ClassVar[bool] = True

    # the chart ---------------------------------------------------------------------------
    @property
    @abstractmethod
    def map_name(self) -> str:
        """Name of the chart's map (``stereographic``, ``unroll``, ...)."""

    @property
    @abstractmethod
    def map_kind(self) -> str:
        """Kind of the chart's map: one of :data:`MAP_KINDS`."""

    @abstractmethod
    def evaluate(self, uv: ArrayLike) -> tuple[Array, Array, Array]:
        """Points (..., 3), unit normals (..., 3) and Jacobians (..., 3, 2) in one pass.

        Normals point outwards where the surface has an inside.
        """

    def point(self, uv: ArrayLike) -> Array:
        """(..., 2) flat coordinates -> (..., 3) world points."""
        return self.evaluate(uv)[0]

    def jacobian(self, uv: ArrayLike) -> Array:
        """(..., 2) -> (..., 3, 2); columns are d point / du and d point / dv."""
        return self.evaluate(uv)[2]

    def point_and_jacobian(self, uv: ArrayLike) -> tuple[Array, Array]:
        """Points (..., 3) and Jacobians (..., 3, 2), for callers that need no normals."""
        p, _, jac = self.evaluate(uv)
        return p, jac

    @abstractmethod
    def inverse(self, xyz: ArrayLike) -> Array:
        """(..., 3) world points on or near the surface -> (..., 2) flat coordinates of their
        nearest surface points."""

    @abstractmethod
    def domain(self) -> Domain:
        """Where the flat coordinates are valid."""

    @abstractmethod
    def contains(self, uv: ArrayLike) -> NDArray[np.bool_]:
        """(..., 2) -> (...,) whether flat points lie in the chart's domain."""

    @property
    @abstractmethod
    def chart_center(self) -> Array:
        """(3,) world point where flat ``(0, 0)`` goes (for a centred map)."""

    @abstractmethod
    def singular_points(self) -> Array:
        """(k, 3) world points where the chart is singular or does not reach."""

    @abstractmethod
    def maps(self) -> list[MapOption]:
        """The maps this surface offers, the chart's own included."""

    @abstractmethod
    def with_chart(self, map: str = "auto", center: ArrayLike | None = None) -> Surface:
        """The same surface with another map, centred at the world point ``center``
        (projected onto the surface; the map's default centre when None)."""

    # the surface -------------------------------------------------------------------------
    @abstractmethod
    def project(self, xyz: ArrayLike) -> tuple[Array, Array]:
        """Nearest surface points (..., 3) and their distances (...,)."""

    @abstractmethod
    def support(self, direction: ArrayLike) -> tuple[float, Array | None]:
        """Supremum of ``direction . x`` over the surface and a world point attaining it.

        Parameters
        ----------
        direction : (3,) float
            World direction, any length.

        Returns
        -------
        sup : float
            ``math.inf`` when unbounded above.
        point : (3,) float or None
            A world point attaining ``sup``; None where it is not attained.
        """

    @property
    @abstractmethod
    def size(self) -> float:
        """A characteristic length, for tolerances and summaries."""

    @property
    @abstractmethod
    def label(self) -> str:
        """A short description for people, e.g. ``sphere (R=38.1)``."""

    # serialisation -----------------------------------------------------------------------
    @abstractmethod
    def to_dict(self) -> dict:
        """JSON-ready description that :func:`meshmap.surface_io.surface_from_dict` turns back
        into the same surface (see :mod:`meshmap.surface_io` for the schema)."""

    @classmethod
    def from_dict(cls, doc: dict) -> Surface:
        """The surface a :meth:`to_dict` document describes (any implementation)."""
        from meshmap.surface_io import surface_from_dict

        return surface_from_dict(doc)

    # derived -----------------------------------------------------------------------------
    def coordinate_range(self, axis: int) -> tuple[float, float]:
        """``(inf, sup)`` of world coordinate ``axis`` (0, 1 or 2) over the surface.

        Either end may be infinite; ``(-support(-e)[0], support(e)[0])`` with ``e`` the axis.
        """
        if axis not in (0, 1, 2):
            raise ValueError(f"axis must be 0, 1 or 2, got {axis!r}")
        e = np.zeros(3)
        e[axis] = 1.0
        return -self.support(-e)[0], self.support(e)[0]
