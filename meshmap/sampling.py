"""Sampling curves evenly by arc length.

A :class:`Curve` is anything parametrised by ``theta`` with an analytic derivative: a planar
pattern (:mod:`meshmap.patterns`), a pattern placed on a surface (:mod:`meshmap.mapping`) or a
spline on a surface (:mod:`meshmap.spline`). :func:`sample_arclength` spaces samples evenly
along a whole range (the paper printed 130 evenly spaced points per pattern);
:func:`sample_between` does so within each interval between given knots (the points a spline
passes through stay among the samples).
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

__all__ = ["Curve", "sample_arclength", "sample_between"]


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
