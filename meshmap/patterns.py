"""Planar patterns ``r_cp(theta) -> (u, v)`` (paper section III.A) and arc-length sampling.

A :class:`Pattern` is a curve in the plane, parametrised by ``theta``, with its analytic
derivative. The paper's four patterns are here with their formulas as printed (``alpha`` and
``omega`` as in the paper), plus a true lawn-mower :class:`Raster` and user :class:`Polyline`
patterns read from CSV files:

========================  ========================================================  ===========
name                      formula                                                   theta
========================  ========================================================  ===========
``spiral``                ``alpha theta [cos w theta, sin w theta]``                0 .. 6 pi
``square_spiral``         ``alpha theta [|c| c + |s| s, |c| c - |s| s]``,           0 .. 4 pi
                          ``c = cos w theta``, ``s = sin w theta``
``boustrophedon``         ``alpha [w theta, |c| c + |s| s]`` (as printed; meanders)  0 .. 4 pi
``rose``                  ``alpha cos 2 theta [cos theta, sin theta]``              0 .. 2 pi
``raster``                straight passes joined by steps, theta = arc length       0 .. length
CSV file of ``u,v``       the polyline through the points, theta = arc length       0 .. length
========================  ========================================================  ===========

Build one with :func:`make_pattern`; sample it evenly by arc length with
:func:`meshmap.sampling.sample_arclength` (the paper printed 130 evenly spaced points per
pattern).
"""

from __future__ import annotations

import math
import numbers
import os
from abc import abstractmethod
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from meshmap.errors import InputError, ParameterError, UnknownNameError
from meshmap.sampling import Curve
from meshmap.tables import read_table as _read_table

Array = NDArray[np.float64]

__all__ = [
    "PATTERNS",
    "Boustrophedon",
    "Pattern",
    "PatternParam",
    "Polyline",
    "Raster",
    "Rose",
    "SquareSpiral",
    "Spiral",
    "make_pattern",
    "read_polyline_csv",
]


# ---------------------------------------------------------------------------------------------
# the Pattern idea
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class PatternParam:
    """One named parameter of a pattern family, with its default."""

    name: str
    default: float
    description: str


def _as_theta(theta: ArrayLike) -> Array:
    return np.asarray(theta, dtype=np.float64)


def _g(x: Array) -> tuple[Array, Array, Array, Array]:
    """The paper's square-wave pieces ``A = |cos x| cos x``, ``B = |sin x| sin x``, ``A'``, ``B'``.

    Both are C1: ``A' = -2 |cos x| sin x`` and ``B' = 2 |sin x| cos x``; their second
    derivatives jump where ``x`` is a multiple of ``pi / 2``.
    """
    c, s = np.cos(x), np.sin(x)
    ac, as_ = np.abs(c), np.abs(s)
    return ac * c, as_ * s, -2.0 * ac * s, 2.0 * as_ * c


class Pattern(Curve):
    """A planar curve ``theta -> r(theta) = (u, v)``, vectorised, with its derivative.

    Subclasses set :attr:`name`, :attr:`PARAMS`, :attr:`formula` and implement
    :meth:`_evaluate` and :meth:`_derivative` on float arrays of shape ``(...,)``.

    Parameters
    ----------
    **params : float
        Values for the family's :attr:`PARAMS` (real numbers); missing ones take their
        defaults.

    Attributes
    ----------
    params : dict of str to float
        The resolved parameters.
    default_theta : (2,) float
        The parameter range the paper uses for this pattern (or the whole pattern).
    bounds : (2,) float
        Where ``theta`` is meaningful; ``(-inf, inf)`` for the analytic patterns.
    """

    name: ClassVar[str]
    PARAMS: ClassVar[tuple[PatternParam, ...]] = ()
    #: The formula, for people and for :meth:`describe`.
    formula: ClassVar[str] = ""
    #: Where the formula comes from.
    source: ClassVar[str] = ""
    #: Extra remarks for :meth:`describe`.
    note: ClassVar[str] = ""
    default_theta: tuple[float, float]

    def __init__(self, **params: Any) -> None:
        self.params = self._resolve(params)
        self.validate()
        self.default_theta = self._default_theta()

    # parameters -------------------------------------------------------------------------
    @classmethod
    def _resolve(cls, params: Mapping[str, Any]) -> dict[str, float]:
        known = [p.name for p in cls.PARAMS]
        unknown = sorted(set(params) - set(known))
        if unknown:
            expected = ", ".join(known) or "none"
            raise ParameterError(
                f"{cls.name}: unknown parameter {unknown[0]!r} (parameters: {expected})"
            )
        out: dict[str, float] = {}
        for spec in cls.PARAMS:
            value = params.get(spec.name, spec.default)
            if isinstance(value, bool) or not isinstance(value, numbers.Real) or not (
                    math.isfinite(value)):
                raise ParameterError(
                    f"{cls.name}: parameter {spec.name} must be a finite number, got {value!r}"
                )
            out[spec.name] = float(value)
        return out

    def validate(self) -> None:
        """Raise :class:`ParameterError` for impossible or degenerate parameters."""

    def _require_nonzero(self, *names: str) -> None:
        for n in names:
            if self.params[n] == 0:
                raise ParameterError(
                    f"{self.name}: {n} must not be 0 (the pattern would be degenerate)"
                )

    def _require_positive(self, *names: str) -> None:
        for n in names:
            if not self.params[n] > 0:
                raise ParameterError(f"{self.name}: {n} must be > 0 (got {self.params[n]:g})")

    @abstractmethod
    def _default_theta(self) -> tuple[float, float]:
        """The default parameter range for these parameters."""

    # geometry ---------------------------------------------------------------------------
    @abstractmethod
    def _evaluate(self, theta: Array) -> Array:
        """(...,) float64 -> (..., 2) points."""

    @abstractmethod
    def _derivative(self, theta: Array) -> Array:
        """(...,) float64 -> (..., 2) ``d r / d theta``."""

    def __call__(self, theta: ArrayLike) -> Array:
        """Points of the pattern.

        Parameters
        ----------
        theta : (...,) float
            Parameter values.

        Returns
        -------
        uv : (..., 2) float
            ``r(theta)``.
        """
        return self._evaluate(_as_theta(theta))

    def derivative(self, theta: ArrayLike) -> Array:
        """Analytic tangent ``d r / d theta``.

        Parameters
        ----------
        theta : (...,) float
            Parameter values.

        Returns
        -------
        duv : (..., 2) float
            ``r'(theta)``; one-sided (from the right) at the corners of piecewise patterns.
        """
        return self._derivative(_as_theta(theta))

    def value_and_derivative(self, theta: ArrayLike) -> tuple[Array, Array]:
        """``r(theta)`` and ``r'(theta)`` together, equal to ``self(theta)`` and
        ``self.derivative(theta)`` bit for bit; the families of sines and cosines evaluate them
        once for both (what a Newton step on many thetas needs).

        Parameters
        ----------
        theta : (...,) float
            Parameter values.

        Returns
        -------
        uv, duv : (..., 2) float
        """
        t = _as_theta(theta)
        return self._evaluate(t), self._derivative(t)

    def corners(self, start: float, end: float) -> Array:
        """(k,) theta values in ``(start, end)`` where the direction jumps (none if smooth)."""
        return np.zeros(0)

    def piece_ranges(self, start: float, end: float) -> Array:
        """The pieces of the pattern within ``[start, end]``, as theta intervals.

        Returns
        -------
        ranges : (k, 2) float
            Increasing, disjoint ``[begin, end]`` intervals; ``[[start, end]]`` for a pattern
            in one piece (a drawing of several pieces has a travel between consecutive ones).
        """
        return np.array([[float(start), float(end)]])

    def on_travel(self, theta: ArrayLike) -> NDArray[np.bool_]:
        """Whether each theta lies on a travel between two pieces (strictly between them):
        never, for a pattern in one piece."""
        return np.zeros(np.shape(theta), dtype=bool)

    # description ------------------------------------------------------------------------
    def describe(self) -> dict:
        """JSON-ready description: name, params, formula, default theta, source, note."""
        out = {
            "name": self.name,
            "params": {k: float(v) for k, v in self.params.items()},
            "formula": self.formula,
            "default_theta": [float(self.default_theta[0]), float(self.default_theta[1])],
            "source": self.source,
        }
        if self.note:
            out["note"] = self.note
        return out

    def __repr__(self) -> str:
        args = ", ".join(f"{k}={v:g}" for k, v in self.params.items())
        return f"{type(self).__name__}({args})"


class _SharedTrig:
    """A pattern whose value and derivative share their trigonometry: ``_both(theta, value,
    derivative)`` computes either or both from one evaluation of it."""

    def _evaluate(self, theta: Array) -> Array:
        return self._both(theta, derivative=False)[0]

    def _derivative(self, theta: Array) -> Array:
        return self._both(theta, value=False)[1]

    def value_and_derivative(self, theta: ArrayLike) -> tuple[Array, Array]:
        return self._both(_as_theta(theta))


class _AlphaOmega(Pattern):
    """The paper's patterns with amplitude ``alpha`` and frequency ``omega`` (both non-zero)."""

    PARAMS = (
        PatternParam("alpha", 1.0, "scale (the paper's alpha); must not be 0"),
        PatternParam("omega", 1.0, "angular frequency (the paper's omega); must not be 0"),
    )
    source = "paper III.A"
    #: Default range as multiples of pi.
    _range_pi: ClassVar[tuple[float, float]] = (0.0, 2.0)

    def validate(self) -> None:
        """alpha != 0 and omega != 0 (either would collapse the pattern)."""
        self._require_nonzero(*(p.name for p in self.PARAMS))

    def _default_theta(self) -> tuple[float, float]:
        return self._range_pi[0] * math.pi, self._range_pi[1] * math.pi

    @property
    def frequency(self) -> float:
        """``|omega|``."""
        return abs(self.params.get("omega", 1.0))

    def _quarter_turns(self, start: float, end: float) -> Array:
        """Theta in ``(start, end)`` where ``omega theta`` is a multiple of ``pi / 2``."""
        w = self.params["omega"]
        lo, hi = sorted((w * start, w * end))
        k = np.arange(math.ceil(lo / (0.5 * math.pi)), math.floor(hi / (0.5 * math.pi)) + 1)
        if k.size > 10_000_000:
            raise ParameterError(
                f"{self.name}: theta range {start:g}:{end:g} spans too many turns to sample"
            )
        t = np.sort(k * (0.5 * math.pi) / w)
        return t[(t > start) & (t < end)]


class Spiral(_SharedTrig, _AlphaOmega):
    """Archimedean spiral ``alpha theta [cos(omega theta), sin(omega theta)]`` (paper III.A).

    Its arc length has the closed form
    ``s(theta) = alpha / 2 (theta sqrt(1 + w^2 theta^2) + asinh(w theta) / w)`` (alpha, w > 0).
    """

    name = "spiral"
    formula = "alpha*theta*[cos(omega*theta), sin(omega*theta)]"
    note = "the paper's Fig. 2 uses alpha = 1, omega = 2, theta in [0, 6pi]"
    _range_pi = (0.0, 6.0)

    def _both(self, theta: Array, value: bool = True, derivative: bool = True) -> tuple:
        """``(r, r')`` from one cosine and sine of ``omega theta`` (either may be skipped)."""
        a, w = self.params["alpha"], self.params["omega"]
        wt = w * theta
        c, s = np.cos(wt), np.sin(wt)
        r = d = None
        if value:
            r = np.empty(theta.shape + (2,))  # filled in place: solvers call this on few points
            np.multiply(c, a * theta, out=r[..., 0])
            np.multiply(s, a * theta, out=r[..., 1])
        if derivative:
            d = np.empty(theta.shape + (2,))
            np.subtract(c, wt * s, out=d[..., 0])
            np.add(s, wt * c, out=d[..., 1])
            d *= a
        return r, d

    def speed(self, theta: ArrayLike) -> Array:
        """``|alpha| sqrt(1 + omega^2 theta^2)``."""
        t = _as_theta(theta)
        return abs(self.params["alpha"]) * np.hypot(1.0, self.params["omega"] * t)


class SquareSpiral(_SharedTrig, _AlphaOmega):
    """The paper's square spiral ``alpha theta [A + B, A - B]`` with ``A = |cos wt| cos wt``,
    ``B = |sin wt| sin wt`` (paper III.A).

    ``[A + B, A - B]`` runs round the square with corners ``(+-1, +-1)`` (at ``omega theta`` a
    multiple of ``pi / 2``, where ``r''`` jumps), so the edges are straight at fixed theta scale
    and the spiral's radius grows with theta.
    """

    name = "square_spiral"
    formula = (
        "alpha*theta*[|cos(omega*theta)|*cos(omega*theta) + |sin(omega*theta)|*sin(omega*theta),"
        " |cos(omega*theta)|*cos(omega*theta) - |sin(omega*theta)|*sin(omega*theta)]"
    )
    note = "the paper's Figs. 3-4 use alpha = 1, omega = 5, theta in [0, 4pi]"
    _range_pi = (0.0, 4.0)

    def _both(self, theta: Array, value: bool = True, derivative: bool = True) -> tuple:
        """``(r, r')`` from one evaluation of the square-wave pieces (either may be skipped)."""
        a, w = self.params["alpha"], self.params["omega"]
        wt = w * theta
        pa, pb, da, db = _g(wt)
        r = a * theta[..., None] * np.stack([pa + pb, pa - pb], axis=-1) if value else None
        d = (a * np.stack([pa + pb + wt * (da + db), pa - pb + wt * (da - db)], axis=-1)
             if derivative else None)
        return r, d

    def breakpoints(self, start: float, end: float) -> Array:
        """Where ``omega theta`` is a multiple of ``pi / 2`` (the square's corners)."""
        return self._quarter_turns(start, end)


class Boustrophedon(_AlphaOmega):
    """The paper's "boustrophedon" formula as printed: ``alpha [omega theta, A + B]``.

    ``A = |cos w theta| cos w theta`` and ``B = |sin w theta| sin w theta``; the paper writes
    ``omega t`` for the first component, read here as ``omega theta``. The second component
    holds at ``+1`` and ``-1`` for quarter periods, joined by half-cosine steps, while ``u``
    only increases: the curve meanders (a rounded square wave) rather than running back and
    forth. For a true lawn-mower path use :class:`Raster`.
    """

    name = "boustrophedon"
    formula = (
        "alpha*[omega*theta, |cos(omega*theta)|*cos(omega*theta)"
        " + |sin(omega*theta)|*sin(omega*theta)]"
    )
    note = (
        "the paper's formula as printed (its t read as theta); it meanders as a rounded square"
        " wave instead of running back-and-forth passes; use 'raster' for a lawn-mower path."
        " The paper gives no range; the default shows two periods"
    )
    _range_pi = (0.0, 4.0)

    def _evaluate(self, theta: Array) -> Array:
        a, w = self.params["alpha"], self.params["omega"]
        pa, pb, _, _ = _g(w * theta)
        return a * np.stack([w * theta, pa + pb], axis=-1)

    def _derivative(self, theta: Array) -> Array:
        a, w = self.params["alpha"], self.params["omega"]
        _, _, da, db = _g(w * theta)
        return a * w * np.stack([np.ones_like(theta), da + db], axis=-1)

    def breakpoints(self, start: float, end: float) -> Array:
        """Where ``omega theta`` is a multiple of ``pi / 2`` (ends of the plateaus)."""
        return self._quarter_turns(start, end)


class Rose(_SharedTrig, Pattern):
    """Four-petal rose ``alpha cos(2 theta) [cos theta, sin theta]`` (paper III.A)."""

    name = "rose"
    PARAMS = (PatternParam("alpha", 1.0, "scale (petal length); must not be 0"),)
    formula = "alpha*cos(2*theta)*[cos(theta), sin(theta)]"
    source = "paper III.A"
    note = "printed on the hemisphere in the paper's experiment (section V)"

    def validate(self) -> None:
        """alpha != 0."""
        self._require_nonzero("alpha")

    def _default_theta(self) -> tuple[float, float]:
        return 0.0, 2.0 * math.pi

    @property
    def frequency(self) -> float:
        """The petals turn at ``2`` per unit theta."""
        return 2.0

    def _both(self, theta: Array, value: bool = True, derivative: bool = True) -> tuple:
        """``(r, r')`` from one cosine and sine of ``theta`` and ``2 theta`` (either may be
        skipped; the value needs no sine of ``2 theta``)."""
        a = self.params["alpha"]
        c2, c, s = np.cos(2 * theta), np.cos(theta), np.sin(theta)
        r = a * c2[..., None] * np.stack([c, s], -1) if value else None
        d = None
        if derivative:
            s2 = np.sin(2 * theta)
            d = a * np.stack([-2 * s2 * c - c2 * s, -2 * s2 * s + c2 * c], axis=-1)
        return r, d


# ---------------------------------------------------------------------------------------------
# piecewise-linear patterns, parametrised by arc length
# ---------------------------------------------------------------------------------------------


class _PiecewiseLinear(Pattern):
    """A polyline through vertices ``(m, 2)``, theta = arc length from the first vertex.

    Outside ``[0, length]`` the first and last segments are continued in a straight line (theta
    stays the arc length), so small excursions by an optimiser are harmless;
    :func:`~meshmap.sampling.sample_arclength` refuses ranges outside :attr:`bounds`.
    """

    unit_speed = True

    def _set_vertices(self, vertices: Array) -> None:
        self.vertices = vertices
        delta = np.diff(vertices, axis=0)
        seg = np.hypot(delta[:, 0], delta[:, 1])
        self._delta = delta
        self._seg = seg
        self._direction = delta / seg[:, None]
        self._cum = np.concatenate([[0.0], np.cumsum(seg)])
        self.length = float(self._cum[-1])
        self.bounds = (0.0, self.length)

    def _default_theta(self) -> tuple[float, float]:
        return 0.0, self.length

    def _segment(self, theta: Array) -> Array:
        k = np.searchsorted(self._cum, theta, side="right") - 1
        return np.clip(k, 0, len(self._seg) - 1)

    def _evaluate(self, theta: Array) -> Array:
        k = self._segment(theta)
        f = (theta - self._cum[k]) / self._seg[k]
        uv = self.vertices[k] + f[..., None] * self._delta[k]
        # land exactly on the last vertex at theta = length (interior vertices have f = 0)
        return np.where((theta == self._cum[k + 1])[..., None], self.vertices[k + 1], uv)

    def _derivative(self, theta: Array) -> Array:
        return self._direction[self._segment(theta)]

    def speed(self, theta: ArrayLike) -> Array:
        """1 everywhere: theta is the arc length."""
        return np.ones(np.shape(theta))

    def breakpoints(self, start: float, end: float) -> Array:
        """The interior vertices' arc lengths inside ``(start, end)``."""
        c = self._cum[1:-1]
        return c[(c > start) & (c < end)]

    def corners(self, start: float, end: float) -> Array:
        """The interior vertices: the path turns there, so samples keep them."""
        return self.breakpoints(start, end)

    @property
    def frequency(self) -> float:
        """Not used (theta is the arc length)."""
        return 1.0


class Raster(_PiecewiseLinear):
    """A lawn-mower raster: ``passes`` straight passes along ``u`` joined by steps along ``v``.

    The first pass runs in ``+u`` at ``v = -(passes - 1) spacing / 2``; each pass is followed
    by a step of ``spacing`` in ``+v`` and the next pass runs the other way. The raster is
    centred on the origin: ``u`` spans ``[-length / 2, length / 2]``, ``v`` spans
    ``[-(passes - 1) spacing / 2, (passes - 1) spacing / 2]``. Theta is the arc length, from
    0 to ``passes * length + (passes - 1) * spacing``.
    """

    name = "raster"
    PARAMS = (
        PatternParam("length", 10.0, "length of each pass along u (> 0)"),
        PatternParam("spacing", 1.0, "distance between passes along v (> 0)"),
        PatternParam("passes", 5.0, "number of passes (an integer >= 1)"),
    )
    formula = (
        "passes straight passes of the given length along u, alternating direction, joined by"
        " steps of spacing along +v, centred on the origin; theta = arc length"
    )
    source = "meshmap (a true boustrophedon / lawn-mower path)"
    _MAX_PASSES = 1_000_000

    def __init__(self, **params: Any) -> None:
        self.params = self._resolve(params)
        self.validate()
        self._set_vertices(self._build())
        self.default_theta = self._default_theta()

    def validate(self) -> None:
        """length > 0, spacing > 0, passes an integer >= 1."""
        self._require_positive("length", "spacing")
        p = self.params["passes"]
        if not (p >= 1 and float(p).is_integer()):
            raise ParameterError(f"raster: passes must be an integer >= 1 (got {p:g})")
        if p > self._MAX_PASSES:
            raise ParameterError(f"raster: passes must be at most {self._MAX_PASSES} (got {p:g})")

    def _build(self) -> Array:
        length, spacing = self.params["length"], self.params["spacing"]
        passes = int(self.params["passes"])
        v = (np.arange(passes) - 0.5 * (passes - 1)) * spacing
        start = np.where(np.arange(passes) % 2 == 0, -0.5 * length, 0.5 * length)
        ends = np.empty((passes, 2, 2))
        ends[:, 0, 0], ends[:, 1, 0] = start, -start
        ends[:, :, 1] = v[:, None]
        return ends.reshape(-1, 2)

    @property
    def total_length(self) -> float:
        """``passes * length + (passes - 1) * spacing``."""
        return self.length


class Polyline(_PiecewiseLinear):
    """The polyline through user points ``(m, 2)``, theta = arc length.

    Non-finite points are refused here (:func:`read_polyline_csv` drops them with a warning);
    consecutive duplicates (closer than ``1e-12`` of the extent) are dropped silently.

    Parameters
    ----------
    points : (m, 2) float
        The vertices, in order, ``m >= 2``, not all the same.
    source : str, optional
        Where they came from (a file name), for messages and :meth:`describe`.
    """

    name = "polyline"
    formula = "the polyline through the given (u, v) points; theta = arc length"

    def __init__(self, points: ArrayLike, source: str | None = None) -> None:
        self.params = {}
        self.file = source
        label = f"pattern file {source!r}" if source else "polyline"
        try:
            pts = np.asarray(points, dtype=np.float64)
        except (TypeError, ValueError):
            raise InputError(f"{label}: points must be numbers") from None
        if pts.ndim != 2 or pts.shape[1] != 2:
            raise InputError(f"{label}: points must have shape (m, 2), got {pts.shape}")
        if not np.all(np.isfinite(pts)):
            raise InputError(f"{label}: points must be finite")
        if len(pts) < 2:
            raise InputError(f"{label}: has {len(pts)} point(s); a polyline needs at least 2")
        extent = float(np.max(np.abs(pts - pts[0])))
        if extent == 0.0:
            raise InputError(f"{label}: all {len(pts)} points are identical")
        step = np.max(np.abs(np.diff(pts, axis=0)), axis=1)
        keep = np.concatenate([[True], step > 1e-12 * extent])
        self._set_vertices(pts[keep])
        self.default_theta = self._default_theta()

    @property
    def source(self) -> str:  # type: ignore[override]
        """The file the points came from, or ``"points"``."""
        return f"file {self.file}" if self.file else "points"

    def describe(self) -> dict:
        """JSON-ready description, with the file, vertex count and length."""
        out = super().describe()
        out.update(file=self.file, points=len(self.vertices), length=self.length)
        return out

    def __repr__(self) -> str:
        where = f"{self.file!r}, " if self.file else ""
        return f"Polyline({where}{len(self.vertices)} points, length={self.length:g})"

    @classmethod
    def from_csv(cls, path: str | os.PathLike[str]) -> Polyline:
        """Read ``u,v`` points from a CSV file (see :func:`read_polyline_csv`)."""
        return cls(read_polyline_csv(path), source=str(path))


def read_polyline_csv(path: str | os.PathLike[str]) -> Array:
    """Read the points of a user pattern from a text file of ``u,v`` rows.

    Cells are separated by commas or whitespace. The first non-blank line may be a header
    naming the columns; it must name ``u`` and ``v`` (other columns are ignored). Without a
    header every row holds exactly two numbers, ``u`` then ``v``. Blank lines and ``#``
    comments are skipped. Rows with NaN or infinite values are dropped with a warning that
    says how many. The reader is shared with :func:`meshmap.tables.read_points`.

    Parameters
    ----------
    path : str or path-like
        The file.

    Returns
    -------
    points : (m, 2) float
        The finite rows, in file order (``m >= 2`` is checked by :class:`Polyline`).

    Raises
    ------
    InputError
        When the file is missing, unreadable, empty, has a bad header, a row with the wrong
        number of cells, or a cell that is not a number (the message names the line).
    """
    return _read_table(path, ("u", "v"), what="pattern file", min_rows=0, stacklevel=3)


# ---------------------------------------------------------------------------------------------
# registry
# ---------------------------------------------------------------------------------------------

#: Pattern name -> class, in the order ``meshmap patterns`` lists them. A CSV file of u,v points
#: is also a pattern (see :func:`make_pattern`).
PATTERNS: dict[str, type[Pattern]] = {
    cls.name: cls for cls in (Spiral, SquareSpiral, Boustrophedon, Rose, Raster)
}

_PATH_SUFFIXES = {".csv", ".txt", ".tsv", ".dat", ".xy", ".svg", ".gcode", ".gco", ".g"}


def _looks_like_path(text: str) -> bool:
    return (
        os.path.exists(text)
        or "/" in text
        or os.sep in text
        or Path(text).suffix.lower() in _PATH_SUFFIXES
    )


def make_pattern(
    name_or_path: str | os.PathLike[str], params: Mapping[str, Any] | None = None, *,
    chord_tolerance: float | None = None, origin: str | None = None,
) -> Pattern:
    """Build a pattern by name (:data:`PATTERNS`), from a CSV file of ``u,v`` points, or from
    a design (an SVG drawing or a planar G-code file: :func:`meshmap.designs.read_design`).

    Parameters
    ----------
    name_or_path : str or path-like
        ``spiral``, ``square_spiral``, ``boustrophedon``, ``rose``, ``raster`` (``-`` and
        capitals are accepted: ``Square-Spiral``), the path of a CSV file (see
        :func:`read_polyline_csv`), or of a ``.svg``, ``.gcode``, ``.gco`` or ``.g`` file.
    params : mapping of str to float, optional
        The pattern's parameters (real numbers); defaults for missing
        ones. A file pattern takes none.
    chord_tolerance : float, optional
        For a design: the largest distance in mm between its curves and their chords.
    origin : {"file", "center"}, optional
        For a design: its coordinates as in the file (the default), or centred on (0, 0).

    Returns
    -------
    Pattern

    Raises
    ------
    UnknownNameError
        For a name that is neither a pattern nor a path.
    ParameterError
        For unknown, non-numeric or degenerate parameters.
    InputError
        For a file that is missing or cannot be used.

    Examples
    --------
    >>> make_pattern("spiral", {"omega": 2}).describe()["params"]
    {'alpha': 1.0, 'omega': 2.0}
    """
    params = dict(params or {})
    key = os.fspath(name_or_path)
    if not isinstance(key, str):
        raise ParameterError(f"pattern name must be text, got {type(key).__name__}")
    normal = key.strip().lower().replace("-", "_")
    from meshmap.designs import is_design, read_design

    design = bool(key.strip()) and is_design(key)
    if not design:
        for value, what in ((chord_tolerance, "a chord tolerance"), (origin, "an origin")):
            if value is not None:
                raise ParameterError(f"{what} applies to SVG and G-code patterns only, not to"
                                     f" {key!r}")
    if normal in PATTERNS:
        return PATTERNS[normal](**params)
    if key.strip() and _looks_like_path(key):
        if params:
            raise ParameterError(
                f"pattern file {key!r} takes no parameters (got {', '.join(sorted(params))});"
                " place it with K instead"
            )
        if design:
            return read_design(key, chord_tolerance, origin or "file")
        return Polyline.from_csv(key)
    known = ", ".join(PATTERNS)
    raise UnknownNameError(
        f"unknown pattern {key!r} (patterns: {known}, the path of a CSV file of u,v points,"
        " or of an SVG or G-code design)"
    )
