"""Sampling curves evenly by arc length.

A :class:`Curve` is anything parametrised by ``theta`` with an analytic derivative: a planar
pattern (:mod:`meshmap.patterns`), a pattern placed on a surface (:mod:`meshmap.mapping`) or a
spline on a surface (:mod:`meshmap.spline`). :func:`sample_arclength` spaces samples evenly
along a whole range (the paper printed 130 evenly spaced points per pattern);
:func:`sample_between` does so within each interval between given knots (the points a spline
passes through stay among the samples); :func:`sample_pieces` spreads samples over disjoint
pieces of a curve (a drawing's strokes), none between them.
"""

from __future__ import annotations

import math
import operator
from abc import ABC, abstractmethod
from collections.abc import Callable
from typing import Any, ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from meshmap.errors import ParameterError
from meshmap.tolerances import RANGE_ROUNDING

Array = NDArray[np.float64]

__all__ = ["Curve", "sample_arclength", "sample_between", "sample_pieces"]


class Curve(ABC):
    """A curve ``theta -> (..., d)`` with its derivative, as the samplers use it.

    Subclasses implement :meth:`__call__` and :meth:`derivative`; the rest has defaults a
    curve overrides where it knows better (a pattern's closed-form speed, its corners).
    """

    #: True when theta is the arc length (``|r'| = 1``): sampling is then exact and cheap.
    unit_speed: ClassVar[bool] = False
    #: Where ``theta`` is meaningful.
    bounds: tuple[float, float] = (-math.inf, math.inf)
    #: The range sampled when none is given (None: a range must be given).
    default_theta: tuple[float, float] | None = None

    @abstractmethod
    def __call__(self, theta: ArrayLike) -> Array:
        """(...,) -> (..., d) points of the curve."""

    @abstractmethod
    def derivative(self, theta: ArrayLike) -> Array:
        """(...,) -> (..., d) ``d point / d theta``."""

    def speed(self, theta: ArrayLike) -> Array:
        """(...,) -> (...,) ``|d point / d theta|``, the arc length per unit of theta."""
        return np.linalg.norm(self.derivative(theta), axis=-1)

    def breakpoints(self, start: float, end: float) -> Array:
        """(k,) sorted theta values in ``(start, end)`` where the second derivative jumps
        (arc-length quadrature puts panel boundaries there); none for a smooth curve."""
        return np.zeros(0)

    @property
    def frequency(self) -> float:
        """Rough number of radians the curve turns per unit theta (sets quadrature density)."""
        return 1.0


_GL_X, _GL_W = np.polynomial.legendre.leggauss(16)
_MIN_PANELS = 2048
_MAX_PANELS = 1 << 20


def _gauss(speed: Callable[[Array], Array], a: Array, b: Array) -> Array:
    """(k,) integrals of ``speed`` over ``[a, b]`` by 16-point Gauss-Legendre."""
    half = 0.5 * (b - a)
    t = (0.5 * (a + b))[:, None] + half[:, None] * _GL_X
    return half * (speed(t) @ _GL_W)


def _check_range(theta_range: Any) -> tuple[float, float]:
    try:
        start, end = (float(x) for x in theta_range)
    except (TypeError, ValueError):
        raise ParameterError(
            f"theta range must be two numbers (start, end), got {theta_range!r}"
        ) from None
    if not (math.isfinite(start) and math.isfinite(end)):
        raise ParameterError(f"theta range must be finite, got {start:g}:{end:g}")
    if not end > start:
        raise ParameterError(
            f"theta range must have end > start (got {start:g}:{end:g}); a zero-length"
            " range has nothing to sample"
        )
    return start, end


def _check_count(n: Any) -> int:
    if isinstance(n, bool):
        raise ParameterError(f"the number of samples must be an integer >= 2, got {n!r}")
    try:
        count = operator.index(n)
    except TypeError:
        raise ParameterError(
            f"the number of samples must be an integer >= 2, got {n!r}"
        ) from None
    if count < 2:
        raise ParameterError(f"the number of samples must be an integer >= 2, got {count}")
    return count


def sample_arclength(
    curve: Curve, theta_range: tuple[float, float] | None, n: int
) -> tuple[Array, Array]:
    """``n`` samples evenly spaced by arc length along a curve, endpoints included.

    The cumulative arc length is integrated from the curve's :meth:`~Curve.speed` by 16-point
    Gauss-Legendre on at least 2048 panels (with panel boundaries at its
    :meth:`~Curve.breakpoints`); the theta of each target length is found in its panel by
    interpolation and polished by Newton steps, so the arc lengths between consecutive samples
    are equal to about 1e-12 relative for the smooth patterns. For curves whose theta is the
    arc length (raster, polyline) the samples are exact.

    Parameters
    ----------
    curve : Curve
        The curve (a pattern, or a pattern placed on a surface).
    theta_range : (2,) float or None
        ``(start, end)`` with ``end > start``; the curve's ``default_theta`` when None.
    n : int
        Number of samples, ``n >= 2``.

    Returns
    -------
    theta : (n,) float
        Increasing; ``theta[0] = start`` and ``theta[-1] = end`` exactly.
    points : (n, d) float
        ``curve(theta)``.

    Raises
    ------
    ParameterError
        For ``n < 2``, an empty or reversed range, a range outside the curve's
        :attr:`~Curve.bounds`, a curve of zero length, or one that is not finite there.

    Examples
    --------
    >>> from meshmap.patterns import make_pattern
    >>> theta, uv = sample_arclength(make_pattern("spiral"), (0.0, 6 * math.pi), 130)
    >>> theta.shape, uv.shape
    ((130,), (130, 2))
    """
    if theta_range is None:
        if curve.default_theta is None:
            raise ParameterError("give the theta range: this curve has no default range")
        theta_range = curve.default_theta
    start, end = _check_range(theta_range)
    count = _check_count(n)
    lo, hi = curve.bounds
    span = max(1.0, abs(lo), abs(hi))
    if start < lo - RANGE_ROUNDING * span or end > hi + RANGE_ROUNDING * span:
        raise ParameterError(
            f"theta range {start:g}:{end:g} is outside the pattern, which is defined on"
            f" {lo:g}:{hi:g}"
        )

    if curve.unit_speed:
        theta = np.linspace(start, end, count)
    else:
        theta = _invert_arclength(curve, start, end, count)
    theta[0], theta[-1] = start, end
    return theta, np.asarray(curve(theta), dtype=np.float64)


def _cumulative_length(
    speed: Callable[[Array], Array], grid: Array, start: float, end: float
) -> tuple[Array, float]:
    """Arc length from ``grid[0]`` to each grid point, refusing non-finite or zero length."""
    with np.errstate(over="ignore", invalid="ignore"):  # refused below, in one line
        pieces = _gauss(speed, grid[:-1], grid[1:])
    if not np.all(np.isfinite(pieces)):
        bad = grid[:-1][~np.isfinite(pieces)][0]
        raise ParameterError(
            f"the curve is not finite near theta = {bad:.6g} (it leaves the domain where it is"
            " defined), so its arc length cannot be measured"
        )
    cum = np.concatenate([[0.0], np.cumsum(pieces)])
    total = float(cum[-1])
    if not total > 0:
        raise ParameterError(
            f"the curve has zero length over theta {start:g}:{end:g}; nothing to sample"
        )
    return cum, total


def _theta_at_lengths(
    speed: Callable[[Array], Array], grid: Array, cum: Array, targets: Array
) -> Array:
    """Theta where the arc length from ``grid[0]`` equals each target (Newton per panel)."""
    a, b = grid[:-1], grid[1:]
    k = np.clip(np.searchsorted(cum, targets, side="right") - 1, 0, len(a) - 1)
    a_k, b_k, base = a[k], b[k], cum[k]
    width = cum[k + 1] - base
    with np.errstate(divide="ignore", invalid="ignore"):
        frac = np.where(width > 0, (targets - base) / width, 0.0)
    theta = a_k + np.clip(frac, 0.0, 1.0) * (b_k - a_k)
    tol = 4 * np.finfo(float).eps * max(float(cum[-1]), np.finfo(float).tiny)
    tiny = np.finfo(float).tiny
    for _ in range(12):  # Newton on s(theta) = target, panel by panel
        if theta.size == 0:
            break
        resid = base + _gauss(speed, a_k, theta) - targets
        if np.max(np.abs(resid)) <= tol:
            break
        theta = np.clip(theta - resid / np.maximum(speed(theta), tiny), a_k, b_k)
    return theta


def sample_between(
    curve: Curve, knots: ArrayLike, counts: ArrayLike, panels: int = 64
) -> tuple[Array, Array]:
    """Samples evenly spaced by arc length within each interval between knots.

    Parameters
    ----------
    curve : Curve
        The curve.
    knots : (k + 1,) float
        Increasing parameter values; every knot is among the samples.
    counts : (k,) int
        Number of segments (>= 1) in each interval.
    panels : int
        Quadrature panels per interval.

    Returns
    -------
    theta : (sum(counts) + 1,) float
        Increasing, with each knot exactly.
    lengths : (k,) float
        Arc length of each interval.
    """
    knots = np.asarray(knots, dtype=np.float64)
    counts = np.asarray(counts, dtype=np.intp)
    if knots.ndim != 1 or len(knots) < 2 or np.any(np.diff(knots) <= 0):
        raise ParameterError("knots must be an increasing sequence of at least two values")
    if counts.shape != (len(knots) - 1,) or np.any(counts < 1):
        raise ParameterError("each interval needs at least one segment")
    speed = curve.speed
    frac = np.linspace(0.0, 1.0, panels + 1)[:-1]
    grid = np.concatenate([(knots[:-1, None] + np.diff(knots)[:, None] * frac).ravel(),
                           knots[-1:]])
    cum, _ = _cumulative_length(speed, grid, float(knots[0]), float(knots[-1]))
    at_knots = cum[::panels]
    lengths = np.diff(at_knots)
    # interior targets of interval i: at_knots[i] + j / counts[i] * lengths[i], j = 1..counts-1
    interval = np.repeat(np.arange(len(counts)), counts - 1)
    j = np.arange(len(interval)) - np.repeat(np.cumsum(counts - 1) - (counts - 1), counts - 1) + 1
    targets = at_knots[interval] + j / counts[interval] * lengths[interval]
    inner = _theta_at_lengths(speed, grid, cum, targets)
    theta = np.sort(np.concatenate([knots, inner]))
    return theta, lengths


def _invert_arclength(curve: Curve, start: float, end: float, count: int) -> Array:
    """(count,) theta at evenly spaced arc lengths along a smooth-by-panels curve."""
    speed = curve.speed
    freq = curve.frequency
    panels = int(min(_MAX_PANELS, max(_MIN_PANELS, math.ceil(16 * (end - start) * freq))))
    corners = np.asarray(curve.breakpoints(start, end), dtype=np.float64).reshape(-1)
    grid = np.union1d(np.linspace(start, end, panels + 1), corners)
    grid = grid[(grid >= start) & (grid <= end)]
    cum, total = _cumulative_length(speed, grid, start, end)
    targets = np.linspace(0.0, total, count)[1:-1]
    theta = _theta_at_lengths(speed, grid, cum, targets)
    return np.concatenate([[start], theta, [end]])


def sample_pieces(curve: Curve, pieces: ArrayLike, n: int) -> tuple[Array, tuple[int, ...]]:
    """About ``n`` samples over disjoint pieces of a curve, by arc length, none between them.

    Each piece gets a number of segments proportional to its arc length (at least one: its
    two ends are always among the samples), evenly spaced along it; nothing is sampled or
    evaluated between pieces. The arc length is integrated by 16-point Gauss-Legendre on
    panels bounded by the curve's :meth:`~Curve.breakpoints` and a uniform grid (at least
    2048 panels, four a piece), and inverted by Newton steps as in :func:`sample_arclength`.

    Parameters
    ----------
    curve : Curve
        The curve (a drawing placed on a surface).
    pieces : (k, 2) float
        Increasing, disjoint ``[begin, end]`` theta intervals, ``end > begin``.
    n : int
        Samples wanted, ``n >= 2``; ``2 k`` when that is more (each piece's two ends).

    Returns
    -------
    theta : (m,) float
        Increasing, with each piece's ends exactly.
    breaks : tuple of int
        The index of each piece's first sample, after the first piece.

    Raises
    ------
    ParameterError
        For pieces that overlap or are empty, a piece of zero length, or a curve that is not
        finite on them.
    """
    ranges = np.asarray(pieces, dtype=np.float64).reshape(-1, 2)
    count = _check_count(n)
    starts, ends = ranges[:, 0], ranges[:, 1]
    if len(ranges) == 0 or not (np.all(ends > starts) and np.all(starts[1:] > ends[:-1])):
        raise ParameterError("pieces must be increasing, disjoint theta intervals")
    k = len(ranges)
    width = ends - starts
    # panels of the quadrature: the breakpoints (a drawing's vertices, where the curve may
    # turn) and a uniform grid of at least 2048, a few per piece; between breakpoints the
    # curve is smooth, and 16-point Gauss-Legendre is exact to rounding on such panels
    panels = int(min(_MAX_PANELS, max(_MIN_PANELS, 4 * k)))
    per = np.maximum(1, np.ceil(panels * width / width.sum())).astype(np.intp)
    first = np.concatenate([[0], np.cumsum(per + 1)[:-1]])
    piece = np.repeat(np.arange(k), per + 1)
    step = (np.arange(len(piece)) - first[piece]) / per[piece]
    grid = starts[piece] + width[piece] * step
    grid[first + per] = ends
    corners = np.asarray(curve.breakpoints(float(starts[0]), float(ends[-1])),
                         dtype=np.float64).reshape(-1)
    at = np.searchsorted(starts, corners, side="right") - 1
    own = np.maximum(at, 0)
    inside = (at >= 0) & (corners > starts[own]) & (corners < ends[own])
    grid, index = np.unique(np.concatenate([grid, corners[inside]]), return_index=True)
    piece = np.concatenate([piece, at[inside]])[index]
    same = piece[1:] == piece[:-1]  # panels within a piece (the others span a travel)
    lengths = np.zeros(len(grid) - 1)
    with np.errstate(over="ignore", invalid="ignore"):  # refused below, in one line
        lengths[same] = _gauss(curve.speed, grid[:-1][same], grid[1:][same])
    if not np.all(np.isfinite(lengths)):
        bad = grid[:-1][~np.isfinite(lengths)][0]
        raise ParameterError(
            f"the curve is not finite near theta = {bad:.6g} (it leaves the domain where it is"
            " defined), so its arc length cannot be measured"
        )
    cum = np.concatenate([[0.0], np.cumsum(lengths)])
    begin = cum[np.searchsorted(grid, starts)]
    piece_length = cum[np.searchsorted(grid, ends)] - begin
    if not np.all(piece_length > 0):
        bad = int(np.argmin(piece_length > 0))
        raise ParameterError(
            f"piece {bad + 1} (theta {starts[bad]:g}:{ends[bad]:g}) has zero length; nothing"
            " to sample"
        )
    segments = _share(max(count - k, k), piece_length)
    interval = np.repeat(np.arange(k), segments - 1)
    j = np.arange(len(interval)) - np.repeat(np.cumsum(segments - 1) - (segments - 1),
                                             segments - 1) + 1
    targets = begin[interval] + j / segments[interval] * piece_length[interval]
    inner = _theta_at_lengths(curve.speed, grid, cum, targets)
    theta = np.unique(np.concatenate([starts, ends, inner]))
    breaks = tuple(int(i) for i in np.searchsorted(theta, starts[1:]))
    return theta, breaks


def _share(total: int, weights: Array) -> NDArray[np.intp]:
    """``total`` split in proportion to ``weights``, at least 1 each (largest remainders)."""
    ideal = total * weights / weights.sum()
    out = np.maximum(1, np.floor(ideal)).astype(np.intp)
    short = total - int(out.sum())
    if short > 0:
        out[np.argsort(-(ideal - out), kind="stable")[:short]] += 1
    return out
