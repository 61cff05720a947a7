"""The one ``Surface`` idea every stage of meshmap works with.

A :class:`Surface` is a surface placed in the world together with a chart (a map from flat
coordinates ``(u, v)`` to the surface). Placement, splines and export only use this interface,
so analytic surfaces and (later) meshes are interchangeable.

An analytic surface is built from three parts, each with one job:

* a :class:`Shape`: the surface in its standard position (implicit equation, gradient, nearest
  point, parameters, default chart centre);
* a :class:`Chart`: one map of that shape (forward point and Jacobian, inverse, domain, seams,
  singular points, and the kind of map: isometric, conformal, equiareal or none);
* a pose: ``world = rotation @ local + center``.

All methods vectorise over leading dimensions: ``uv`` may be ``(2,)`` or ``(..., 2)`` and points
``(3,)`` or ``(..., 3)``.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from meshmap.errors import ParameterError
from meshmap.numerics import rotate, rotate_jacobian

Array = NDArray[np.float64]

#: The kinds of map, strongest first. ``auto`` picks the strongest a surface offers.
MAP_KINDS = ("isometric", "conformal", "equiareal", "none")

#: Relative tolerance of :meth:`Shape.support` on a direction's components: a component
#: below ``SUPPORT_TOL * |d|`` that alone decides boundedness (e.g. ``d_z`` on a cylinder)
#: is taken as zero.
SUPPORT_TOL = 1e-12


@dataclass(frozen=True)
class ParamSpec:
    """One named parameter of a surface family."""

    name: str
    description: str
    default_from: str | None = None  # e.g. b defaults to a (circular case)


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
    """

    u: tuple[float, float] = (-math.inf, math.inf)
    v: tuple[float, float] = (-math.inf, math.inf)
    periods: tuple[float | None, float | None] = (None, None)
    description: str = "the whole plane"
    #: Flat coordinates must satisfy ``|uv| < max_radius`` (disc-shaped domains).
    max_radius: float = math.inf

    def reduce(self, delta: ArrayLike) -> Array:
        """(..., 2) differences of flat coordinates reduced modulo the periods (shortest)."""
        out = np.array(delta, dtype=np.float64, copy=True)
        for axis, period in enumerate(self.periods):
            if period:
                out[..., axis] -= period * np.round(out[..., axis] / period)
        return out


def as_points(x: ArrayLike, name: str = "points", dim: int = 3) -> Array:
    """Return ``x`` as a float64 array of shape ``(..., dim)`` or raise ``ValueError``."""
    arr = np.asarray(x, dtype=np.float64)
    if arr.ndim == 0 or arr.shape[-1] != dim:
        raise ValueError(f"expected `{name}` to have shape (..., {dim}), got {arr.shape}")
    return arr


class Shape(ABC):
    """A surface family in its standard position (local coordinates).

    Subclasses set :attr:`name`, :attr:`PARAMS`, :attr:`CHARTS` and implement the geometry.
    ``implicit`` is scaled so that its gradient has unit length on the surface: near the
    surface its value is a first-order signed distance (negative inside, where that has a
    meaning), which makes "satisfies the implicit equation to 1e-12 relative" a statement
    about distance.
    """

    name: ClassVar[str]
    PARAMS: ClassVar[tuple[ParamSpec, ...]] = ()
    CHARTS: ClassVar[dict[str, type[Chart]]] = {}
    #: The paper's equation number for the implicit form, for people.
    equation: ClassVar[str] = ""
    #: Parameter sets the contract tests and benchmarks run over (special cases included).
    EXAMPLES: ClassVar[tuple[dict[str, float], ...]] = ({},)

    def __init__(self, **params: float) -> None:
        self.params = self._resolve(params)
        self.validate()

    @classmethod
    def _resolve(cls, params: dict[str, float]) -> dict[str, float]:
        known = {p.name for p in cls.PARAMS}
        unknown = sorted(set(params) - known)
        if unknown:
            expected = ", ".join(sorted(known)) or "none"
            raise ParameterError(
                f"{cls.name}: unknown parameter {unknown[0]!r} (parameters: {expected})"
            )
        out: dict[str, float] = {}
        for spec in cls.PARAMS:
            if spec.name in params:
                value = params[spec.name]
            elif spec.default_from is not None and spec.default_from in out:
                value = out[spec.default_from]
            else:
                raise ParameterError(
                    f"{cls.name}: missing parameter {spec.name} ({spec.description});"
                    f" give it as --param {spec.name}=VALUE"
                )
            try:
                value = float(value)
            except (TypeError, ValueError):
                raise ParameterError(
                    f"{cls.name}: parameter {spec.name} must be a number, got {value!r}"
                ) from None
            if not math.isfinite(value):
                raise ParameterError(f"{cls.name}: parameter {spec.name} must be finite")
            out[spec.name] = value
        return out

    def require_positive(self, *names: str) -> None:
        """Raise :class:`ParameterError` unless each named parameter is > 0."""
        for n in names:
            if not self.params[n] > 0:
                raise ParameterError(f"{self.name}: {n} must be > 0 (got {self.params[n]:g})")

    def validate(self) -> None:
        """Raise :class:`ParameterError` for impossible parameters."""

    # geometry ---------------------------------------------------------------------------
    @abstractmethod
    def implicit(self, p: Array) -> Array:
        """(..., 3) local points -> (...,) scaled implicit value (zero on the surface)."""

    @abstractmethod
    def gradient(self, p: Array) -> Array:
        """(..., 3) local points -> (..., 3) gradient of :meth:`implicit`."""

    @abstractmethod
    def nearest(self, p: Array) -> Array:
        """(..., 3) local points -> (..., 3) nearest points on the surface."""

    def signed_distance(self, p: Array) -> tuple[Array, Array, Array]:
        """Signed orthogonal distances of local points, their nearest points, unit normals.

        The sign is that of :meth:`implicit` (positive outside). Families with closed forms
        override this; the default takes :meth:`nearest` and the gradient there.
        """
        foot = self.nearest(p)
        n = self.gradient(foot)
        n = n / np.maximum(np.linalg.norm(n, axis=-1, keepdims=True), 1e-300)
        return np.einsum("...i,...i->...", p - foot, n), foot, n

    @abstractmethod
    def default_center(self) -> Array:
        """The default chart centre, a regular point where a pattern would naturally go."""

    @property
    @abstractmethod
    def size(self) -> float:
        """A characteristic length of the surface (for tolerances and summaries)."""

    def quadric_matrix(self) -> Array | None:
        """4x4 symmetric matrix Q with ``[x, 1] Q [x, 1]^T = 0`` (eq. 1), or None."""
        return None

    def support(self, d: Array) -> tuple[float, Array | None]:
        """Support function: the supremum of ``d . x`` over the surface and a point attaining it.

        The surface is the part the family's charts cover (e.g. the upper nappe ``z >= 0`` of
        the cone, apex included; the upper sheet of the two-sheet hyperboloid). Every family
        overrides this with a closed form.

        Parameters
        ----------
        d : (3,) float
            Direction in local coordinates (any length; ``d = 0`` gives ``(0, default centre)``).

        Returns
        -------
        sup : float
            ``sup d . x``; ``math.inf`` when unbounded above.
        point : (3,) float or None
            A local surface point with ``d . x = sup``. Where several tie (a line, a circle,
            a whole generator) the one nearest :meth:`default_center` is returned. None when
            the supremum is not attained: always when it is infinite, and on the two-sheet
            hyperboloid for directions normal to an asymptote (within :data:`SUPPORT_TOL`).
            Components of ``d`` below ``SUPPORT_TOL * |d|`` that alone decide boundedness are
            taken as zero.
        """
        raise NotImplementedError(f"{self.name}: no support function")

    @staticmethod
    def _direction(d: ArrayLike) -> tuple[Array, float]:
        """``d`` as a finite float (3,) array and its length; ``ValueError`` otherwise."""
        arr = np.asarray(d, dtype=np.float64)
        if arr.shape != (3,) or not np.all(np.isfinite(arr)):
            raise ValueError(f"expected a finite direction of shape (3,), got {arr!r}")
        return arr, float(np.linalg.norm(arr))

    # maps -------------------------------------------------------------------------------
    def available_maps(self) -> dict[str, str | None]:
        """Map name -> None if available here, else the reason it is not."""
        return {name: cls.unavailable_reason(self) for name, cls in self.CHARTS.items()}

    def auto_map(self) -> str:
        """Name of the least-distortion map available for these parameters."""
        ranked = []
        for name, cls in self.CHARTS.items():
            if cls.unavailable_reason(self) is None and name != "paper":
                ranked.append((MAP_KINDS.index(cls.kind_for(self)), cls.auto_rank, name))
        if not ranked:
            return "paper"
        return min(ranked)[2]

    def chart(self, name: str = "auto", center: ArrayLike | None = None) -> Chart:
        """Build the chart ``name`` centred at the local point ``center`` (projected)."""
        from meshmap.errors import UnknownNameError

        if name == "auto":
            name = self.auto_map()
        if name not in self.CHARTS:
            known = ", ".join(["auto", *self.CHARTS])
            raise UnknownNameError(f"unknown map {name!r} for a {self.name} (maps: {known})")
        cls = self.CHARTS[name]
        reason = cls.unavailable_reason(self)
        if reason is not None:
            raise ParameterError(f"map {name!r} is not available for this {self.name}: {reason}")
        if not cls.centred:
            if center is not None:
                raise ParameterError(
                    f"map {name!r} keeps the paper's own coordinates, so a chart centre does not"
                    " apply; choose another map or place the pattern with K"
                )
            chart = cls(self, self.default_center())
            chart.center = chart.evaluate(np.zeros(2), jacobian=False)[0]
            return chart
        c = self.default_center() if center is None else self.nearest(as_points(center, "center"))
        return cls(self, np.asarray(c, dtype=np.float64))


class Chart(ABC):
    """One map from flat coordinates ``(u, v)`` onto a :class:`Shape` (local coordinates).

    Flat coordinates are in the surface's length unit and ``(0, 0)`` is the chart centre
    (except for the ``paper`` maps, which keep the paper's own coordinates verbatim).
    """

    name: ClassVar[str]
    kind: ClassVar[str] = "none"
    #: Where the formula comes from, e.g. "paper eq. (17)".
    source: ClassVar[str] = ""
    description: ClassVar[str] = ""
    #: Tie-break among maps of the same kind for ``auto`` (lower wins).
    auto_rank: ClassVar[int] = 0
    #: Whether ``center`` moves this chart (the paper's maps keep their own origin).
    centred: ClassVar[bool] = True

    def __init__(self, shape: Shape, center: Array) -> None:
        self.shape = shape
        self.center = center

    @classmethod
    def unavailable_reason(cls, shape: Shape) -> str | None:
        """None when this map exists for ``shape``'s parameters, else why not."""
        return None

    @classmethod
    def kind_for(cls, shape: Shape) -> str:
        """The kind of this map for ``shape``'s parameters (some become exact in special cases)."""
        return cls.kind

    @property
    def map_kind(self) -> str:
        """Kind of this map instance: isometric, conformal, equiareal or none."""
        return self.kind_for(self.shape)

    @abstractmethod
    def evaluate(self, uv: Array, jacobian: bool = True) -> tuple[Array, Array | None]:
        """(..., 2) -> local points (..., 3) and, if asked, Jacobians (..., 3, 2)."""

    @abstractmethod
    def inverse(self, p: Array) -> Array:
        """(..., 3) local points on the surface -> (..., 2) flat coordinates in the domain."""

    #: +1 when du x dv points along the implicit gradient (outwards), -1 otherwise.
    orientation: ClassVar[float] = 1.0

    def domain(self) -> Domain:
        """Where the flat coordinates are valid."""
        return Domain()

    def contains(self, uv: Array) -> NDArray[np.bool_]:
        """(..., 2) -> (...,) whether each flat point is inside the domain."""
        dom = self.domain()
        ok = np.all(np.isfinite(uv), axis=-1)
        for axis, (lo, hi) in enumerate((dom.u, dom.v)):
            if dom.periods[axis] is None:
                ok &= (uv[..., axis] >= lo) & (uv[..., axis] <= hi)
        if math.isfinite(dom.max_radius):
            ok &= np.hypot(uv[..., 0], uv[..., 1]) < dom.max_radius
        return ok

    def sample_box(self) -> tuple[tuple[float, float], tuple[float, float]]:
        """A box of flat coordinates well inside the domain, clear of singular points.

        Used by the tests and benchmarks to draw regular samples.
        """
        h = 0.4 * self.shape.size
        return (-h, h), (-h, h)

    def seams(self) -> list[str]:
        """Plain-language descriptions of the chart's seams (cuts)."""
        return []

    def singular_points(self) -> Array:
        """(k, 3) local points where the chart is singular or does not reach."""
        return np.zeros((0, 3))


class Surface(ABC):
    """What every stage of meshmap needs from a surface, in world coordinates.

    Methods take ``uv`` of shape ``(..., 2)`` (flat coordinates) or points ``(..., 3)``.
    """

    map_name: str
    map_kind: str

    @abstractmethod
    def evaluate(self, uv: ArrayLike) -> tuple[Array, Array, Array]:
        """Points (..., 3), unit normals (..., 3) and Jacobians (..., 3, 2) in one pass."""

    @abstractmethod
    def point(self, uv: ArrayLike) -> Array:
        """(..., 2) flat coordinates -> (..., 3) world points."""

    def point_and_jacobian(self, uv: ArrayLike) -> tuple[Array, Array]:
        """Points (..., 3) and Jacobians (..., 3, 2), for callers that need no normals."""
        p, _, jac = self.evaluate(uv)
        return p, jac

    @abstractmethod
    def jacobian(self, uv: ArrayLike) -> Array:
        """(..., 2) -> (..., 3, 2); columns are d point / du and d point / dv."""

    def normal(self, uv: ArrayLike) -> Array:
        """(..., 2) -> (..., 3) unit normals (outward where the surface has an inside)."""
        return self.evaluate(uv)[1]

    @abstractmethod
    def inverse(self, xyz: ArrayLike) -> Array:
        """(..., 3) world points on or near the surface -> (..., 2) flat coordinates."""

    @abstractmethod
    def project(self, xyz: ArrayLike) -> tuple[Array, Array]:
        """Nearest surface points (..., 3) and their distances (...,)."""

    @abstractmethod
    def implicit(self, xyz: ArrayLike) -> Array:
        """(..., 3) -> (...,) implicit value, scaled to a first-order signed distance."""

    @abstractmethod
    def implicit_gradient(self, xyz: ArrayLike) -> Array:
        """(..., 3) -> (..., 3) gradient of :meth:`implicit`."""

    @abstractmethod
    def contains(self, uv: ArrayLike) -> NDArray[np.bool_]:
        """(..., 2) -> (...,) whether flat points lie in the chart's domain."""

    @property
    @abstractmethod
    def size(self) -> float:
        """A characteristic length, for tolerances."""


def unit_normal(jac: Array, orientation: float = 1.0) -> Array:
    """(..., 3, 2) Jacobians -> (..., 3) unit normals ``orientation * (J_u x J_v) / |...|``.

    Written out by components: about twice as fast as ``np.cross`` on large batches.
    """
    a0, a1, a2 = jac[..., 0, 0], jac[..., 1, 0], jac[..., 2, 0]
    b0, b1, b2 = jac[..., 0, 1], jac[..., 1, 1], jac[..., 2, 1]
    n = np.empty(jac.shape[:-1])
    n[..., 0] = a1 * b2 - a2 * b1
    n[..., 1] = a2 * b0 - a0 * b2
    n[..., 2] = a0 * b1 - a1 * b0
    with np.errstate(invalid="ignore", divide="ignore"):
        n *= (orientation / np.sqrt(np.einsum("...i,...i->...", n, n)))[..., None]
    return n


def _check_rotation(rotation: ArrayLike | None) -> Array:
    if rotation is None:
        return np.eye(3)
    r = np.asarray(rotation, dtype=np.float64)
    if r.shape != (3, 3):
        raise ParameterError(f"rotation must be a 3x3 matrix, got shape {r.shape}")
    if not np.allclose(r @ r.T, np.eye(3), atol=1e-9) or np.linalg.det(r) < 0:
        raise ParameterError("rotation must be a proper rotation matrix (orthonormal, det +1)")
    return r


@dataclass
class AnalyticSurface(Surface):
    """A :class:`Shape` with a :class:`Chart`, placed by ``world = rotation @ local + center``.

    Build one with :func:`meshmap.make_surface`.
    """

    shape: Shape
    chart: Chart
    rotation: Array = field(default_factory=lambda: np.eye(3))
    center: Array = field(default_factory=lambda: np.zeros(3))

    _pose_of: tuple = field(default=(None, None), init=False, repr=False, compare=False)
    _pose_moves: bool = field(default=True, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        self.rotation = _check_rotation(self.rotation)
        self.center = np.asarray(self.center, dtype=np.float64).reshape(3)
        self.map_name = self.chart.name
        self.map_kind = self.chart.map_kind

    # frames ----------------------------------------------------------------------------
    @property
    def _posed(self) -> bool:
        """False in standard position, where the pose transforms are skipped.

        Decided once per pose, that is per pair of rotation and centre arrays assigned (a
        solver asks on every evaluation of a handful of points); the arrays are kept, so a
        new one is always seen as new.
        """
        rotation, center = self._pose_of
        if rotation is not self.rotation or center is not self.center:
            self._pose_moves = not (np.array_equal(self.rotation, np.eye(3))
                                    and not np.any(self.center))
            self._pose_of = (self.rotation, self.center)
        return self._pose_moves

    def to_local(self, xyz: ArrayLike) -> Array:
        """World points -> local (standard-form) points."""
        return rotate(self.rotation.T, as_points(xyz, "xyz") - self.center)

    def to_world(self, p: Array) -> Array:
        """Local points -> world points."""
        return rotate(self.rotation, p) + self.center if self._posed else p

    # Surface interface -----------------------------------------------------------------
    def evaluate(self, uv: ArrayLike) -> tuple[Array, Array, Array]:
        """Points, unit normals and Jacobians, sharing the chart's intermediate results."""
        p, jac = self.chart.evaluate(as_points(uv, "uv", 2), jacobian=True)
        n = unit_normal(jac, self.chart.orientation)
        if self._posed:
            r = self.rotation
            return self.to_world(p), rotate(r, n), rotate_jacobian(r, jac)
        return p, n, jac

    def point_and_jacobian(self, uv: ArrayLike) -> tuple[Array, Array]:
        """Points and Jacobians without the normals (what a solver needs)."""
        p, jac = self.chart.evaluate(as_points(uv, "uv", 2), jacobian=True)
        if self._posed:
            return self.to_world(p), rotate_jacobian(self.rotation, jac)
        return p, jac

    def point(self, uv: ArrayLike) -> Array:
        """(..., 2) flat coordinates -> (..., 3) world points."""
        p, _ = self.chart.evaluate(as_points(uv, "uv", 2), jacobian=False)
        return self.to_world(p)

    def jacobian(self, uv: ArrayLike) -> Array:
        """(..., 2) -> (..., 3, 2) Jacobian of :meth:`point`."""
        _, jac = self.chart.evaluate(as_points(uv, "uv", 2), jacobian=True)
        return rotate_jacobian(self.rotation, jac) if self._posed else jac

    def inverse(self, xyz: ArrayLike) -> Array:
        """Flat coordinates of the nearest surface points (back-projection)."""
        return self.chart.inverse(self.shape.nearest(self.to_local(xyz)))

    def project(self, xyz: ArrayLike) -> tuple[Array, Array]:
        """Nearest surface points (world) and their distances."""
        local = self.to_local(xyz)
        near = self.shape.nearest(local)
        return self.to_world(near), np.linalg.norm(near - local, axis=-1)

    def implicit(self, xyz: ArrayLike) -> Array:
        """Scaled implicit value at world points (zero on the surface)."""
        return self.shape.implicit(self.to_local(xyz))

    def implicit_gradient(self, xyz: ArrayLike) -> Array:
        """Gradient of :meth:`implicit` in world coordinates."""
        return rotate(self.rotation, self.shape.gradient(self.to_local(xyz)))

    @property
    def size(self) -> float:
        """Characteristic length of the shape."""
        return self.shape.size

    def domain(self) -> Domain:
        """The chart's domain in flat coordinates."""
        return self.chart.domain()

    def contains(self, uv: ArrayLike) -> NDArray[np.bool_]:
        """Whether flat points are inside the chart's domain."""
        return self.chart.contains(as_points(uv, "uv", 2))

    def seams(self) -> list[str]:
        """The chart's seams, described."""
        return self.chart.seams()

    def singular_points(self) -> Array:
        """(k, 3) world points where the chart is singular."""
        return self.to_world(self.chart.singular_points())

    def support(self, direction: ArrayLike) -> tuple[float, Array | None]:
        """Supremum of ``direction . X`` over the surface (world) and a world point attaining it.

        ``direction . center + shape.support(rotation^T direction)``; see
        :meth:`Shape.support` for the part of the surface covered and how ties are broken.

        Parameters
        ----------
        direction : (3,) float
            World direction, any length.

        Returns
        -------
        sup : float
            ``math.inf`` when unbounded above.
        point : (3,) float or None
            World point attaining ``sup``, None where it is not attained.
        """
        w, _ = Shape._direction(direction)
        value, local = self.shape.support(self.rotation.T @ w)
        if not math.isfinite(value):
            return math.inf, None
        value += float(w @ self.center)
        return value, None if local is None else self.to_world(np.asarray(local, dtype=np.float64))

    def coordinate_range(self, axis: int) -> tuple[float, float]:
        """``(inf, sup)`` of world coordinate ``axis`` (0, 1 or 2) over the surface.

        Either end may be infinite; ``(-support(-e)[0], support(e)[0])`` with ``e`` the axis.
        """
        if axis not in (0, 1, 2):
            raise ValueError(f"axis must be 0, 1 or 2, got {axis!r}")
        e = np.zeros(3)
        e[axis] = 1.0
        return -self.support(-e)[0], self.support(e)[0]

    @property
    def chart_center(self) -> Array:
        """World position of the chart centre (image of uv = 0 for centred maps)."""
        return self.to_world(self.chart.center)

    def coefficients(self) -> Array | None:
        """A..J of eq. (1) in world coordinates, scaled so max |coefficient| = 1, or None."""
        q = self.shape.quadric_matrix()
        if q is None:
            return None
        t = np.eye(4)
        t[:3, :3] = self.rotation
        t[:3, 3] = self.center
        ti = np.linalg.inv(t)
        qw = ti.T @ q @ ti
        coeffs = np.array(
            [qw[0, 0], qw[1, 1], qw[2, 2], qw[0, 1], qw[0, 2], qw[1, 2],
             qw[0, 3], qw[1, 3], qw[2, 3], 0.5 * qw[3, 3]]  # eq. (1) writes 2J
        )
        return coeffs / np.max(np.abs(coeffs))

    def describe(self) -> dict:
        """JSON-ready description: type, params, pose, map."""
        return {
            "type": self.shape.name,
            "params": dict(self.shape.params),
            "rotation": self.rotation.tolist(),
            "center": self.center.tolist(),
            "chart_center": self.chart_center.tolist(),
        }
