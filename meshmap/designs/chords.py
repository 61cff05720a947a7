"""How many chords keep a curve within a chord tolerance: bounds from the second derivative.

Cutting a curve ``f(t)`` into ``n`` equal steps ``h`` of its parameter and joining the cuts by
straight chords, the distance from ``f(t)`` to the chord of its step is at most
``h^2 / 8 max |f''|`` (the interpolation error of a straight line, for each component of
``f - chord`` along the direction of the largest miss). Every point of the curve is then that
close to the polyline and every point of the polyline that close to the curve, so ``n`` is
chosen with ``h^2 / 8 max |f''| <= tolerance``:

=============================  ==================================================
curve                          ``M = max |f''|`` (parameter), steps ``n``
=============================  ==================================================
quadratic Bezier ``P0 P1 P2``  ``2 |P0 - 2 P1 + P2|`` (``t`` in 0..1);
                               ``n = sqrt(M / 8 tol)``
cubic Bezier ``P0 .. P3``      ``6 max(|P0 - 2 P1 + P2|, |P1 - 2 P2 + P3|)``;
                               ``n = sqrt(M / 8 tol)``
elliptic arc, semi-axes a, b   ``max(a, b)`` (the ellipse's angle ``t``);
(a circle: a = b = r)          ``n = |sweep| sqrt(M / 8 tol)``
=============================  ==================================================

(``n`` rounded up, at least 1.) A cubic's ``f''`` is linear in ``t``, so its largest value is
at an end: the bound is its exact maximum.
"""

from __future__ import annotations

import math

from meshmap.errors import InputError

__all__ = ["arc_steps", "bezier_steps", "check_total"]


def _steps(second: float, span: float, tolerance: float) -> float:
    """``span sqrt(second / (8 tolerance))`` rounded up, at least 1 (inf when unbounded)."""
    n = span * math.sqrt(second / (8.0 * tolerance))
    return max(1.0, math.ceil(n)) if math.isfinite(n) else math.inf


def bezier_steps(points: list[complex], tolerance: float) -> float:
    """Steps of ``t`` that keep a quadratic (3 points) or cubic (4 points) Bezier within
    ``tolerance`` of its chords (points as complex numbers ``x + iy``)."""
    if len(points) == 3:
        second = 2.0 * abs(points[0] - 2 * points[1] + points[2])
    else:
        second = 6.0 * max(abs(points[0] - 2 * points[1] + points[2]),
                           abs(points[1] - 2 * points[2] + points[3]))
    return _steps(second, 1.0, tolerance)


def arc_steps(radius: float, sweep: float, tolerance: float) -> float:
    """Steps of the angle that keep an arc of an ellipse (largest semi-axis ``radius``,
    ``sweep`` radians of its angle parameter) within ``tolerance`` of its chords."""
    return _steps(abs(radius), abs(sweep), tolerance)


def check_total(total: float, limit: int, label: str, tolerance: float) -> None:
    """Refuse a drawing whose curves would take more than ``limit`` points."""
    if total > limit:
        raise InputError(
            f"{label}: its curves sampled to the chord tolerance {tolerance:g} mm take more"
            f" than {limit:,} points (the limit); raise --chord-tolerance or simplify the"
            " drawing"
        )
