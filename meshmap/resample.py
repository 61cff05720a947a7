"""Resampling a toolpath to a chord tolerance and a longest segment.

A writer draws straight segments between samples; the path is a curve on the surface.
:func:`resample` refines every segment of every piece, from the path's own curve
(:attr:`meshmap.toolpath.Toolpath.curve`), until

* ``max_deviation``: the curve between the two samples stays within the tolerance of the
  chord between them, probed at a quarter, half and three quarters of the segment's parameter
  interval (the distance of each probe to the chord, in 3D); a failing segment, whose worst
  probe is ``e`` off, is split into ``max(2, ceil(sqrt(e / tolerance)))`` equal parameter
  steps (a chord's deviation shrinks as the square of its length);
* ``max_segment``: the chord is no longer than the length; a failing segment is split into
  ``ceil(chord / max_segment)`` equal parameter steps.

Each pass refines every failing segment at once (vectorised) and probes only the new ones; the
samples already there stay, and so do the breaks between pieces (the moves between pieces are
not segments of the path). The count of samples is limited
(:data:`meshmap.limits.MAX_PATH_SAMPLES`).
"""

from __future__ import annotations

import numpy as np

from meshmap.errors import ParameterError
from meshmap.limits import MAX_PATH_SAMPLES, PATH_SAMPLE_BYTES, human_bytes
from meshmap.surface import Array
from meshmap.toolpath import Toolpath

__all__ = ["chord_deviation", "resample"]

#: Where each segment is probed, as fractions of its parameter interval.
PROBES = (0.25, 0.5, 0.75)
#: Passes before giving up (each splits every failing segment in two or more).
MAX_PASSES = 60


def chord_deviation(points: Array, starts: Array, ends: Array) -> Array:
    """(m,) distance of each point (m, 3) to the segment from ``starts`` to ``ends`` ((m, 3)).

    >>> chord_deviation(np.array([[0.5, 1.0, 0.0]]), np.zeros((1, 3)), np.array([[1.0, 0, 0]]))
    array([1.])
    """
    chord = ends - starts
    length2 = np.einsum("ij,ij->i", chord, chord)
    t = np.divide(np.einsum("ij,ij->i", points - starts, chord), length2,
                  out=np.zeros(len(points)), where=length2 > 0)
    foot = starts + np.clip(t, 0.0, 1.0)[:, None] * chord
    return np.linalg.norm(points - foot, axis=1)


def _curve_points(toolpath: Toolpath, t: Array) -> Array:
    return toolpath.surface.point(toolpath.curve.flat(t))


def resample(toolpath: Toolpath, max_deviation: float | None = None,
             max_segment: float | None = None, limit: int = MAX_PATH_SAMPLES) -> Toolpath:
    """The path with samples added until every segment meets the tolerances.

    Parameters
    ----------
    toolpath : Toolpath
        A path with a :attr:`~meshmap.toolpath.Toolpath.curve`.
    max_deviation : float, optional
        The largest distance of the curve from a chord (in the surface's length unit).
    max_segment : float, optional
        The longest chord.
    limit : int
        The most samples the result may have.

    Returns
    -------
    Toolpath
        The path at the new parameters (its old samples among them), with the same pieces,
        and ``resampling`` added to its report; the path itself when neither tolerance is
        given.

    Raises
    ------
    ParameterError
        The path has no curve, the tolerances would need more than ``limit`` samples, or a
        segment's parameter interval cannot be split any more.

    Examples
    --------
    >>> from meshmap import make_pattern, make_surface, map_pattern
    >>> path = map_pattern(make_surface("sphere", {"R": 10.0}), make_pattern("rose"),
    ...                    samples=50)
    >>> fine = resample(path, max_deviation=0.01)
    >>> len(fine) > len(path), fine.report["resampling"]["samples_before"]
    (True, 50)
    """
    if max_deviation is None and max_segment is None:
        return toolpath
    if toolpath.curve is None:
        raise ParameterError(f"cannot resample the {toolpath.name}: it keeps no curve to"
                             " evaluate between its samples")
    t = toolpath.parameter.copy()
    points = toolpath.points.copy()
    starts_piece = np.zeros(len(t), dtype=bool)
    starts_piece[list(toolpath.breaks)] = True
    checked = np.zeros(len(t) - 1, dtype=bool)  # segments known to meet the tolerances
    for _ in range(MAX_PASSES):
        drawn = ~starts_piece[1:]
        todo = np.flatnonzero(drawn & ~checked)
        if not len(todo):
            break
        pieces = _pieces_needed(toolpath, t, points, todo, max_deviation, max_segment)
        checked[todo[pieces == 1]] = True
        split, k = todo[pieces > 1], pieces[pieces > 1]
        if not len(split):
            continue
        total = len(t) + int(np.sum(k - 1))
        if total > limit:
            raise ParameterError(
                f"resampling to {_tolerances(max_deviation, max_segment)} needs more than"
                f" {limit:,} samples (the limit; it would take about"
                f" {human_bytes(total * PATH_SAMPLE_BYTES)} of memory); ask for a larger one")
        owner = np.repeat(split, k - 1)
        step = np.arange(len(owner)) - np.repeat(np.cumsum(k - 1) - (k - 1), k - 1) + 1
        new_t = t[owner] + step / np.repeat(k, k - 1) * (t[owner + 1] - t[owner])
        if np.any(new_t <= t[owner]) or np.any(new_t >= t[owner + 1]):
            raise ParameterError(
                f"resampling to {_tolerances(max_deviation, max_segment)} needs segments finer"
                f" than the path's parameter can tell apart (near {toolpath.parameter_name} ="
                f" {float(t[owner[0]]):.9g}); ask for a larger one")
        new_points = _curve_points(toolpath, new_t)
        counts = np.ones(len(checked), dtype=np.int64)
        counts[split] = k
        checked = np.repeat(checked, counts)  # the split segments' parts are not checked
        t = np.insert(t, owner + 1, new_t)
        points = np.insert(points, owner + 1, new_points, axis=0)
        starts_piece = np.insert(starts_piece, owner + 1, False)
    else:
        raise ParameterError(f"resampling to {_tolerances(max_deviation, max_segment)} did not"
                             f" converge in {MAX_PASSES} passes")
    breaks = tuple(int(i) for i in np.flatnonzero(starts_piece))
    out = toolpath.resampled(t, breaks=breaks)
    return out.with_report(resampling={
        "max_deviation": max_deviation, "max_segment": max_segment,
        "samples_before": len(toolpath), "samples_after": len(out),
    })


def _pieces_needed(toolpath: Toolpath, t: Array, points: Array, segments: Array,
                   max_deviation: float | None, max_segment: float | None) -> Array:
    """(m,) into how many equal parameter steps each segment must be split (1: it passes)."""
    a, b = points[segments], points[segments + 1]
    need = np.ones(len(segments), dtype=np.int64)
    if max_segment is not None:
        chord = np.linalg.norm(b - a, axis=1)
        need = np.maximum(need, np.ceil(chord / max_segment).astype(np.int64))
    if max_deviation is not None:
        t0, t1 = t[segments], t[segments + 1]
        worst = np.zeros(len(segments))
        for f in PROBES:
            probe = _curve_points(toolpath, t0 + f * (t1 - t0))
            worst = np.maximum(worst, chord_deviation(probe, a, b))
        # a chord's deviation shrinks as the square of its length: split into about
        # sqrt(worst / tolerance) steps (at least two) and check again
        steps = np.ceil(np.sqrt(np.maximum(worst / max_deviation, 1.0))).astype(np.int64)
        need = np.where(worst > max_deviation, np.maximum(need, np.maximum(steps, 2)), need)
    return need


def _tolerances(max_deviation: float | None, max_segment: float | None) -> str:
    parts = [f"--max-deviation {max_deviation:g}" if max_deviation is not None else "",
             f"--max-segment {max_segment:g}" if max_segment is not None else ""]
    return " and ".join(p for p in parts if p)
