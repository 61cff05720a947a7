"""Extremes of a world coordinate along a continuous path, by root-finding, not on samples.

The samples only bracket the extremes: each local maximum of ``side * x_axis(theta)`` lies
where its derivative changes sign from + to - between two samples (or at an end of the range),
and is then located by a vectorised Illinois (regula falsi) iteration on the analytic
derivative to the last bit of theta. Corners of a pattern, where the derivative jumps, are
found the same way: the bracket shrinks onto the corner.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from meshmap.tolerances import ROOT_STEP

Array = NDArray[np.float64]

#: ``coords(theta) -> (values (n, c), d values / d theta (n, c))``: functions along the path
#: (world coordinates, flat coordinates), one column each.
Coords = Callable[[Array], tuple[Array, Array]]


@dataclass
class Extremes:
    """Local maxima of ``side * column`` along the path: their thetas and the column's values."""

    theta: Array
    value: Array
    side: float
    #: On a piecewise-linear chart: pairs of samples whose stretch of path crosses more edges
    #: than were resolved (extremes inside them approximate; see :mod:`.piecewise`).
    unresolved: int = 0

    @property
    def best(self) -> int:
        """Index of the global extreme (largest ``side * value``)."""
        return int(np.argmax(self.side * self.value))


def locate_extremes(coords: Coords, theta: Array, sides: list[tuple[int, float]]
                    ) -> list[Extremes]:
    """Every local maximum of ``side * column(theta)`` over ``[theta[0], theta[-1]]``.

    Parameters
    ----------
    coords : callable
        The columns along the path and their theta-derivatives at given thetas.
    theta : (n,) float
        Increasing samples spanning the range (they bracket the extremes).
    sides : list of (column, side)
        Column index and +1 for maxima, -1 for minima.
    """
    points, tangents = coords(theta)
    axes = np.array([a for a, _ in sides], dtype=int)
    signs = np.array([s for _, s in sides], dtype=np.float64)
    slope = tangents[:, axes] * signs  # (n, k): d(side * x) / d theta
    lo_idx, which = np.nonzero((slope[:-1] > 0) & (slope[1:] <= 0))
    roots = _illinois(coords, axes[which], signs[which], theta[lo_idx], theta[lo_idx + 1],
                      slope[lo_idx, which], slope[lo_idx + 1, which])
    at_roots, _ = coords(roots) if len(roots) else (np.zeros((0, points.shape[1])), None)
    out = []
    for k, (axis, side) in enumerate(sides):
        mine = which == k
        ts = [roots[mine]]
        vs = [at_roots[mine, axis]]
        if slope[0, k] <= 0:  # decreasing from the start: the start is a local maximum
            ts.append(theta[:1])
            vs.append(points[:1, axis])
        if slope[-1, k] >= 0:
            ts.append(theta[-1:])
            vs.append(points[-1:, axis])
        out.append(Extremes(np.concatenate(ts), np.concatenate(vs), side))
    return out


def _illinois(coords: Coords, axes: Array, signs: Array, lo: Array, hi: Array,
              glo: Array, ghi: Array, iterations: int = 100) -> Array:
    """Roots of ``g = side * d column / d theta`` in brackets with ``g(lo) > 0 >= g(hi)``."""

    def g(x: Array, idx: NDArray[np.int64]) -> Array:
        _, tangent = coords(x)
        return tangent[np.arange(idx.size), axes[idx]] * signs[idx]

    return illinois(g, lo, hi, glo, ghi, iterations)


def illinois(fun: Callable[[Array, NDArray[np.int64]], Array], lo: Array, hi: Array,
             flo: Array, fhi: Array, iterations: int = 100) -> Array:
    """Roots of ``fun`` in brackets with ``fun(lo) > 0 >= fun(hi)``, by Illinois (regula
    falsi), vectorised over the brackets; ``fun(x, rows)`` is evaluated at ``x`` for the
    brackets ``rows``. Returns the end where ``fun <= 0``."""
    lo, hi, flo, fhi = (np.array(x, dtype=np.float64) for x in (lo, hi, flo, fhi))
    if lo.size == 0:
        return lo
    last = np.zeros(lo.shape, dtype=np.int8)  # which end moved last: +1 hi, -1 lo
    active = np.ones(lo.shape, dtype=bool)
    previous = np.full(lo.shape, np.nan)
    rows = np.arange(lo.size)
    for _ in range(iterations):
        idx = rows[active]
        if idx.size == 0:
            break
        a, b, fa, fb = lo[idx], hi[idx], flo[idx], fhi[idx]
        with np.errstate(invalid="ignore", divide="ignore"):
            x = b - fb * (b - a) / (fb - fa)
        # a secant landing on an end: that end's value is zero to rounding, the root
        on_end = (x == a) | (x == b)
        if np.any(on_end):
            hi[idx[on_end]] = x[on_end]
            active[idx[on_end]] = False
            keep = ~on_end
            idx, a, b, fa, fb, x = idx[keep], a[keep], b[keep], fa[keep], fb[keep], x[keep]
            if idx.size == 0:
                break
        bad = ~((x > a) & (x < b))  # outside the bracket, or not a number: bisect
        x[bad] = 0.5 * (a[bad] + b[bad])
        gx = fun(x, idx)
        move_hi = gx <= 0
        # Illinois: an end that stays put twice running has its value halved
        flo[idx] = np.where(move_hi & (last[idx] == 1), 0.5 * fa, fa)
        fhi[idx] = np.where(~move_hi & (last[idx] == -1), 0.5 * fb, fb)
        hi[idx] = np.where(move_hi, x, b)
        fhi[idx] = np.where(move_hi, gx, fhi[idx])
        lo[idx] = np.where(move_hi, lo[idx], x)
        flo[idx] = np.where(move_hi, flo[idx], gx)
        last[idx] = np.where(move_hi, 1, -1)
        scale = np.maximum(np.abs(x), 1.0)
        # Illinois converges superlinearly: a step this small is the error left
        settled = np.abs(x - previous[idx]) <= ROOT_STEP * scale
        previous[idx] = x
        found = (gx == 0) | settled
        hi[idx[found]] = x[found]
        active[idx[found | (hi[idx] - lo[idx] <= 4 * np.finfo(float).eps * scale)]] = False
    return hi
