"""Analytic surfaces: a family in standard form, one of its exact maps, and a pose.

An :class:`AnalyticSurface` satisfies the :class:`~meshmap.surface.Surface` contract from three
parts, each with one job:

* a :class:`Shape`: the surface in its standard position (implicit equation, gradient, nearest
  point, support function, parameters, default chart centre);
* a :class:`Chart`: one map of that shape (forward point and Jacobian, inverse, domain, seams,
  singular points, and the kind of map: isometric, conformal, equiareal or none);
* a pose: ``world = rotation @ local + center``.

The families themselves are in :mod:`meshmap.surfaces`, one module each with its maps. Build one
with :func:`meshmap.make_surface`.
"""

from __future__ import annotations

import math
import numbers
import warnings
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from meshmap.errors import ParameterError, UnknownNameError
from meshmap.numerics import rotate, rotate_jacobian
from meshmap.surface import MAP_KINDS, Array, Domain, MapOption, Surface, as_points
from meshmap.tolerances import MEDIAL_GAIN, MEDIAL_STEP, ORTHONORMAL, ROUNDED_ROTATION

__all__ = ["AnalyticSurface", "Chart", "ParamSpec", "Shape", "unit_normal"]

@dataclass(frozen=True)
class ParamSpec:
    """One named parameter of a surface family."""

    name: str
    description: str
    default_from: str | None = None  # e.g. b defaults to a (circular case)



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
    #: The implicit equation has two parts (a cone's nappes, a hyperboloid's sheets) of which
    #: the charts, the support function and a fit cover one, the chart centre's.
    TWO_PARTS: ClassVar[bool] = False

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
            if isinstance(value, bool) or not isinstance(value, numbers.Real):
                raise ParameterError(
                    f"{cls.name}: parameter {spec.name} must be a number, got {value!r}")
            value = float(value)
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

    def implicit_and_gradient(self, p: Array) -> tuple[Array, Array]:
        """:meth:`implicit` and :meth:`gradient` at once (shapes that share work override)."""
        return self.implicit(p), self.gradient(p)

    @property
    def scaled_quadric(self) -> bool:
        """Whether :meth:`implicit` is ``g / |grad g|`` of a quadric in standard form, ``g =
        x^T D x + 2 b.x + c`` (:meth:`~meshmap.surfaces.quadric.QuadricShape.implicit_derivatives`
        applies): no for shapes that are not quadrics."""
        return False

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
            hyperboloid for directions normal to an asymptote (within
            :data:`meshmap.tolerances.SUPPORT`).
            Components of ``d`` below ``SUPPORT * |d|`` that alone decide boundedness are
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

    def chart(self, name: str = "auto", center: ArrayLike | None = None,
              on_surface: bool = False) -> Chart:
        """Build the chart ``name`` centred at the local point ``center``.

        ``center`` is projected onto the surface unless ``on_surface`` says it lies there
        already (a saved chart's own origin, kept bit for bit); None takes the default centre.
        """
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
            if center is not None and not on_surface:
                raise ParameterError(
                    f"map {name!r} keeps the paper's own coordinates, so a chart centre does not"
                    " apply; choose another map or place the pattern with K"
                )
            chart = cls(self, self.default_center())
            chart.center = chart.evaluate(np.zeros(2), jacobian=False)[0]
            return chart
        if center is None:
            c = self.default_center()
        else:
            c = as_points(center, "center")
            if not on_surface:
                c = self.nearest(c)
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
        return self.domain().contains(uv)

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


def _check_unique_nearest(shape: Shape, local: Array, world: Array) -> None:
    """Refuse a chart centre whose nearest surface point is not unique, or so ill-conditioned
    that moving the centre by a millionth of the size moves it a thousand times as far (a
    sphere's centre, a torus's axis: every direction is as near)."""
    foot = shape.nearest(local)
    step = MEDIAL_STEP * shape.size
    probes = local + step * np.vstack([np.eye(3), -np.eye(3)])
    moved = np.linalg.norm(shape.nearest(probes) - foot, axis=-1)
    if not (np.all(np.isfinite(foot)) and np.max(moved) <= MEDIAL_GAIN * step):
        where = ", ".join(f"{c:.6g}" for c in world)
        raise ParameterError(
            f"the chart centre ({where}) has no unique nearest point on the {shape.name}: it"
            " is (nearly) as far from several of its points, like a sphere's centre or a"
            " torus's axis; give a point on or near the surface")


def _check_pose(rotation: ArrayLike | None, center: ArrayLike | None) -> tuple[Array, Array]:
    """Copies of ``rotation`` (a proper rotation) and ``center`` (three finite numbers); the
    identity and the origin when None; :class:`ParameterError` otherwise."""
    if center is None:
        center = np.zeros(3)
    try:
        c = np.array(center, dtype=np.float64).reshape(3)
    except (TypeError, ValueError):
        raise ParameterError("center must be three numbers") from None
    if not np.all(np.isfinite(c)):
        raise ParameterError("center must be three finite numbers")
    return _check_rotation(rotation), c


def _check_rotation(rotation: ArrayLike | None) -> Array:
    """A copy of ``rotation`` as a proper 3x3 rotation, or :class:`ParameterError`."""
    if rotation is None:
        return np.eye(3)
    try:
        r = np.array(rotation, dtype=np.float64)
    except (TypeError, ValueError):
        raise ParameterError("rotation must be a 3x3 matrix of numbers") from None
    if r.shape != (3, 3):
        raise ParameterError(f"rotation must be a 3x3 matrix, got shape {r.shape}")
    if not np.all(np.isfinite(r)):
        raise ParameterError("rotation must be finite numbers")
    off = float(np.max(np.abs(r @ r.T - np.eye(3))))
    if np.linalg.det(r) < 0 or off > ROUNDED_ROTATION:
        raise ParameterError(
            "rotation must be a proper rotation matrix (orthonormal, det +1): |R R^T - I| is"
            f" {off:.2g}, det R {np.linalg.det(r):.6g}")
    if off > ORTHONORMAL:  # a rotation written with fewer digits: the nearest rotation
        u, _, vt = np.linalg.svd(r)
        r = u @ vt
        warnings.warn(f"rotation re-orthonormalised: |R R^T - I| was {off:.2g} (a rotation"
                      " written with fewer digits); using the nearest rotation", stacklevel=4)
    return r


@dataclass(frozen=True, eq=False)
class AnalyticSurface(Surface):
    """A :class:`Shape` with a :class:`Chart`, placed by ``world = rotation @ local + center``.

    Immutable; build one with :func:`meshmap.make_surface` or :meth:`build`. Besides the
    :class:`~meshmap.surface.Surface` contract it offers the implicit equation, the pose
    transforms, the chart's seams and the world coefficients of eq. (1).
    """

    shape: Shape
    chart: Chart
    rotation: Array = field(default_factory=lambda: np.eye(3))
    center: Array = field(default_factory=lambda: np.zeros(3))
    #: False in standard position, where the pose transforms are skipped.
    _posed: bool = field(default=True, init=False, repr=False)

    def __post_init__(self) -> None:
        rotation, center = _check_pose(self.rotation, self.center)
        rotation.flags.writeable = False
        center.flags.writeable = False
        object.__setattr__(self, "rotation", rotation)
        object.__setattr__(self, "center", center)
        object.__setattr__(self, "_posed",
                           not (np.array_equal(rotation, np.eye(3)) and not np.any(center)))

    @classmethod
    def build(cls, shape: Shape, map: str = "auto", chart_center: ArrayLike | None = None,
              rotation: ArrayLike | None = None, center: ArrayLike | None = None,
              ) -> AnalyticSurface:
        """The shape posed by ``rotation`` and ``center``, with the chart ``map`` centred at
        the world point ``chart_center`` (projected; the family's default when None)."""
        rotation, center = _check_pose(rotation, center)
        local = None
        if chart_center is not None:
            world = as_points(chart_center, "chart_center")
            if world.shape != (3,) or not np.all(np.isfinite(world)):
                raise ParameterError("the chart centre must be three finite numbers")
            local = rotate(rotation.T, world - center)
            _check_unique_nearest(shape, local, world)
        return cls(shape, shape.chart(map, local), rotation, center)

    # frames ----------------------------------------------------------------------------
    def to_local(self, xyz: ArrayLike) -> Array:
        """World points -> local (standard-form) points."""
        return rotate(self.rotation.T, as_points(xyz, "xyz") - self.center)

    def to_world(self, p: Array) -> Array:
        """Local points -> world points."""
        return rotate(self.rotation, p) + self.center if self._posed else p

    # the chart ---------------------------------------------------------------------------
    @property
    def map_name(self) -> str:
        """Name of the chart's map."""
        return self.chart.name

    @property
    def map_kind(self) -> str:
        """Kind of the chart's map for these parameters."""
        return self.chart.map_kind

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

    def normal(self, uv: ArrayLike) -> Array:
        """(..., 2) -> (..., 3) unit outward normals."""
        return self.evaluate(uv)[1]

    def inverse(self, xyz: ArrayLike) -> Array:
        """Flat coordinates of the nearest surface points (back-projection)."""
        return self.chart.inverse(self.shape.nearest(self.to_local(xyz)))

    def domain(self) -> Domain:
        """The chart's domain in flat coordinates."""
        return self.chart.domain()

    def contains(self, uv: ArrayLike) -> NDArray[np.bool_]:
        """Whether flat points are inside the chart's domain."""
        return self.chart.contains(as_points(uv, "uv", 2))

    @property
    def chart_center(self) -> Array:
        """World position of the chart centre (image of uv = 0 for centred maps)."""
        return self.to_world(self.chart.center)

    def seams(self) -> list[str]:
        """The chart's seams, described."""
        return self.chart.seams()

    def singular_points(self) -> Array:
        """(k, 3) world points where the chart is singular."""
        return self.to_world(self.chart.singular_points())

    def maps(self) -> list[MapOption]:
        """The maps available for these parameters, in the family's order."""
        return [MapOption(name, cls.kind_for(self.shape), cls.centred)
                for name, cls in self.shape.CHARTS.items()
                if cls.unavailable_reason(self.shape) is None]

    def with_chart(self, map: str = "auto", center: ArrayLike | None = None
                   ) -> AnalyticSurface:
        """The same surface and pose with the chart ``map`` centred at the world point
        ``center`` (projected; the map's default when None)."""
        return AnalyticSurface.build(self.shape, map, center, self.rotation, self.center)

    # the surface -------------------------------------------------------------------------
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

    @property
    def label(self) -> str:
        """``sphere (R=38.1)``."""
        params = ", ".join(f"{k}={v:g}" for k, v in self.shape.params.items())
        return f"{self.shape.name} ({params})" if params else self.shape.name

    def support(self, direction: ArrayLike) -> tuple[float, Array | None]:
        """:meth:`Surface.support <meshmap.surface.Surface.support>`:
        ``direction . center + shape.support(rotation^T direction)``; see :meth:`Shape.support`
        for the part of the surface covered and how ties are broken."""
        w, _ = Shape._direction(direction)
        value, local = self.shape.support(self.rotation.T @ w)
        if not math.isfinite(value):
            return math.inf, None
        value += float(w @ self.center)
        return value, None if local is None else self.to_world(np.asarray(local, dtype=np.float64))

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

    # serialisation -----------------------------------------------------------------------
    def to_dict(self) -> dict:
        """The surface document (schema in :mod:`meshmap.surface_io`): type, params, pose,
        map and the chart's origin in standard-form coordinates."""
        from meshmap.surface_io import SCHEMA_VERSION

        return {
            "version": SCHEMA_VERSION,
            "kind": "analytic",
            "type": self.shape.name,
            "params": dict(self.shape.params),
            "rotation": self.rotation.tolist(),
            "center": self.center.tolist(),
            "map": self.map_name,
            "map_kind": self.map_kind,
            "chart_origin": self.chart.center.tolist(),
        }
