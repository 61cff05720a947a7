"""A pattern in several pieces: the strokes of a drawing (an SVG file, a planar G-code file).

A :class:`Drawing` holds its pieces as polylines in the plane (curves are sampled to a chord
tolerance when the file is read, :mod:`meshmap.designs`). Its parameter ``theta`` is the
length along the pen path: along each piece, then straight across the *travel* to the start
of the next one, so ``theta`` is continuous and increasing over the whole drawing. The travels
are marked (:meth:`Drawing.on_travel`, :meth:`Drawing.piece_ranges`):
:func:`meshmap.mapping.map_pattern` puts no sample on them, keeps each piece's ends among the
samples and starts a new piece of the toolpath (a break) at every piece after the first.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from meshmap.errors import InputError
from meshmap.patterns import Array, _PiecewiseLinear

__all__ = ["Drawing"]

#: Consecutive points closer than this fraction of the drawing's extent are one point, and a
#: piece that starts where the previous one ended continues it (no travel between them).
SAME_POINT = 1e-12


class Drawing(_PiecewiseLinear):
    """The pieces of a drawing, each a polyline, ``theta`` = length along the pen path.

    Consecutive duplicate points are dropped, pieces of a single point are dropped, and a
    piece that begins where the previous one ended (to ``1e-12`` of the drawing's extent) is
    joined to it: there is no travel between them.

    Parameters
    ----------
    pieces : sequence of (m_i, 2) float
        The pieces in drawing order, each the vertices of a polyline in the plane.
    source : str, optional
        The file they came from, for messages and :meth:`describe`.
    kind : str
        What the file is (``svg``, ``gcode``, ``drawing``), for :meth:`describe`.
    details : mapping, optional
        More about how the file was read (units, chord tolerance), for :meth:`describe`.

    Attributes
    ----------
    starts, ends : (k,) float
        Theta of the first and last vertex of each piece.
    drawn_length, travel_length : float
        Length of the pieces, and of the straight travels between them, in the plane.

    Raises
    ------
    InputError
        For points that are not finite numbers, or a drawing with nothing of positive length.
    """

    name = "drawing"
    formula = ("the pieces of a drawing as polylines; theta = length along the pen path, the"
               " straight travels between pieces included (no sample lies on a travel)")

    def __init__(self, pieces: Sequence[ArrayLike], source: str | None = None,
                 kind: str = "drawing", details: Mapping[str, Any] | None = None) -> None:
        self.params = {}
        self.file = source
        self.kind = kind
        self.details = dict(details or {})
        label = f"pattern file {source!r}" if source else "drawing"
        arrays = [np.asarray(p, dtype=np.float64) for p in pieces]
        if any(a.ndim != 2 or a.shape[1] != 2 for a in arrays):
            raise InputError(f"{label}: each piece must be an (m, 2) array of points")
        if not arrays or sum(len(a) for a in arrays) == 0:
            raise InputError(f"{label} has nothing to draw")
        points = np.concatenate(arrays)
        if not np.all(np.isfinite(points)):
            raise InputError(f"{label}: points must be finite")
        piece = np.repeat(np.arange(len(arrays)), [len(a) for a in arrays])
        vertices, first, last = _join(points, piece)
        if len(first) == 0:
            raise InputError(f"{label} has nothing of positive length to draw")
        self._set_vertices(vertices)
        self.default_theta = self._default_theta()
        self.starts = self._cum[first]
        self.ends = self._cum[last]
        self._gap = np.zeros(len(self._seg), dtype=bool)
        self._gap[last[:-1]] = True  # the segment from a piece's last vertex to the next piece
        self.travel_length = float(np.sum(self._seg[self._gap]))
        self.drawn_length = self.length - self.travel_length

    @property
    def pieces(self) -> int:
        """How many pieces the drawing has."""
        return len(self.starts)

    def piece_ranges(self, start: float, end: float) -> Array:
        """The pieces (and parts of pieces) within ``[start, end]``, as theta intervals."""
        lo = np.maximum(self.starts, start)
        hi = np.minimum(self.ends, end)
        keep = hi > lo
        return np.stack([lo[keep], hi[keep]], axis=-1)

    def on_travel(self, theta: ArrayLike) -> NDArray[np.bool_]:
        """Whether each theta lies strictly between the end of a piece and the next start."""
        t = np.asarray(theta, dtype=np.float64)
        k = np.searchsorted(self.ends, t, side="left")  # the first piece not ended before t
        inside = (k > 0) & (k < len(self.starts))
        out = np.zeros(t.shape, dtype=bool)
        out[inside] = t[inside] < self.starts[k[inside]]
        return out

    def _derivative(self, theta: Array) -> Array:
        # at the last vertex of a piece, the direction it arrives in, not the travel's
        k = self._segment(theta)
        at_end = self._gap[k] & (theta == self._cum[k])
        return self._direction[np.where(at_end, k - 1, k)]

    @property
    def source(self) -> str:  # type: ignore[override]
        """The file the drawing came from, or ``"points"``."""
        return f"file {self.file}" if self.file else "points"

    def describe(self) -> dict:
        """JSON-ready description: the file, its kind, pieces, points and lengths."""
        out = super().describe()
        out.update(file=self.file, format=self.kind, pieces=self.pieces,
                   points=len(self.vertices), length=self.drawn_length,
                   travel=self.travel_length, **self.details)
        return out

    def __repr__(self) -> str:
        where = f"{self.file!r}, " if self.file else ""
        return (f"Drawing({where}{self.pieces} pieces, {len(self.vertices)} points,"
                f" length={self.drawn_length:g})")


def _join(points: Array, piece: NDArray[np.intp]) -> tuple[Array, NDArray[np.intp],
                                                             NDArray[np.intp]]:
    """The vertices of the drawing with duplicates dropped, empty pieces dropped and touching
    pieces joined; the index of each remaining piece's first and last vertex."""
    extent = float(np.max(np.abs(points - points[0])))
    same = SAME_POINT * extent
    step = np.max(np.abs(np.diff(points, axis=0)), axis=1) if len(points) > 1 else np.zeros(0)
    new_piece = np.concatenate([[True], piece[1:] != piece[:-1]])
    # within a piece, a point that does not move is dropped
    keep = new_piece | np.concatenate([[True], step > same])
    points, piece, new_piece = points[keep], piece[keep], new_piece[keep]
    # a piece of one point draws nothing
    counts = np.bincount(piece, minlength=int(piece.max()) + 1)
    keep = counts[piece] > 1
    points, piece = points[keep], piece[keep]
    if len(points) == 0:
        return points, np.zeros(0, np.intp), np.zeros(0, np.intp)
    new_piece = np.concatenate([[True], piece[1:] != piece[:-1]])
    # a piece that starts where the previous one ended goes on from it
    step = np.max(np.abs(np.diff(points, axis=0)), axis=1)
    touching = new_piece[1:] & (step <= same)
    drop = np.concatenate([[False], touching])
    new_piece[1:] &= ~touching
    points, new_piece = points[~drop], new_piece[~drop]
    first = np.flatnonzero(new_piece)
    last = np.concatenate([first[1:] - 1, [len(points) - 1]])
    return points, first, last
