"""Patterns from existing designs: SVG drawings and planar G-code files, as a
:class:`~meshmap.drawing.Drawing` (a pattern in pieces).

:func:`read_design` chooses the reader from the file's ending (:data:`SVG_SUFFIXES`,
:data:`GCODE_SUFFIXES`): :mod:`meshmap.designs.svg` (every shape's outline) or
:mod:`meshmap.designs.gcode` (the extruding moves). Both give millimetres, y up, and sample
curves to a chord tolerance (:mod:`meshmap.designs.chords`).
"""

from __future__ import annotations

import math
import numbers
import os
from pathlib import Path

import numpy as np

from meshmap.errors import ParameterError

__all__ = ["DEFAULT_CHORD_TOLERANCE", "GCODE_SUFFIXES", "ORIGINS", "SVG_SUFFIXES",
           "is_design", "read_design"]

SVG_SUFFIXES = frozenset({".svg"})
GCODE_SUFFIXES = frozenset({".gcode", ".gco", ".g"})
#: Largest distance (mm) between a curve of a design and the chords that replace it.
DEFAULT_CHORD_TOLERANCE = 0.01
#: Where a design's coordinates put it: as in the file, or its box centred on (0, 0).
ORIGINS = ("file", "center")


def is_design(path: str | os.PathLike[str]) -> bool:
    """Whether the file's ending names an SVG or G-code design."""
    return Path(os.fspath(path)).suffix.lower() in SVG_SUFFIXES | GCODE_SUFFIXES


def read_design(path: str | os.PathLike[str], chord_tolerance: float | None = None,
                origin: str = "file"):
    """Read an SVG or planar G-code file as a pattern in pieces.

    Parameters
    ----------
    path : str or path-like
        A ``.svg`` file, or a ``.gcode``/``.gco``/``.g`` file.
    chord_tolerance : float, optional
        Largest distance in mm between a curve (a Bezier, an arc) and its chords;
        :data:`DEFAULT_CHORD_TOLERANCE` when omitted.
    origin : {"file", "center"}
        ``file``: the coordinates as the file gives them (in mm); ``center``: moved so that
        the box around the drawn pieces is centred on (0, 0).

    Returns
    -------
    Drawing
        Theta is the length along the pen path, in mm.

    Raises
    ------
    ParameterError
        A tolerance that is not a positive number, or an unknown origin.
    InputError
        A file that cannot be read as its ending says, or one with too many points
        (:data:`meshmap.limits.MAX_DESIGN_POINTS`).
    """
    from meshmap.drawing import Drawing
    from meshmap.limits import MAX_DESIGN_POINTS

    tol = check_chord_tolerance(DEFAULT_CHORD_TOLERANCE if chord_tolerance is None
                                else chord_tolerance)
    if origin not in ORIGINS:
        raise ParameterError(f"design origin must be one of {', '.join(ORIGINS)}, got"
                             f" {origin!r}")
    suffix = Path(os.fspath(path)).suffix.lower()
    if suffix in SVG_SUFFIXES:
        from meshmap.designs.svg import read_svg

        pieces, details = read_svg(path, tol, MAX_DESIGN_POINTS)
        kind = "svg"
    elif suffix in GCODE_SUFFIXES:
        from meshmap.designs.gcode import read_gcode

        pieces, details = read_gcode(path, tol, MAX_DESIGN_POINTS)
        kind = "gcode"
    else:
        endings = ", ".join(sorted(SVG_SUFFIXES | GCODE_SUFFIXES))
        raise ParameterError(f"a design file ends in {endings}; got {os.fspath(path)!r}")
    shift = np.zeros(2)
    if origin == "center":
        every = np.concatenate(pieces)
        shift = -0.5 * (every.min(axis=0) + every.max(axis=0))
        pieces = [p + shift for p in pieces]
    details = {**details, "origin": origin, "shift": shift.tolist()}
    return Drawing(pieces, source=os.fspath(path), kind=kind, details=details)


def check_chord_tolerance(value: object) -> float:
    """The chord tolerance as a positive finite float, or :class:`ParameterError`."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not (
            math.isfinite(value) and value > 0):
        raise ParameterError(f"the chord tolerance (--chord-tolerance) must be a positive number"
                             f" of mm, got {value!r}")
    return float(value)
