"""Planar G-code files as patterns: the extruding XY moves are the pieces, travels the breaks.

A small reader of the words that place the nozzle and the extrusion (Marlin's meaning, which
Klipper, RepRapFirmware and Prusa firmware share for these words):

* ``G0``/``G1`` straight moves, ``G2``/``G3`` arcs in the XY plane (``I``/``J`` centre offsets,
  relative unless ``G90.1``, or a radius ``R``, negative for the long way round), sampled to the
  chord tolerance; the motion word is modal (a line of coordinates alone repeats it);
* ``G90``/``G91`` absolute or relative positioning (E included, as Marlin does), ``M82``/``M83``
  absolute or relative extrusion (E alone), ``G20``/``G21`` inches or millimetres, ``G92`` sets
  the logical position (the drawing follows the nozzle's real position through it), ``G28``
  homes the named axes (all without any) to 0;
* comments (``;`` to the end of the line, ``( ... )``), line numbers ``N`` and checksums ``*``.

A move **extrudes** when it changes X or Y and its E increases (absolute E above the current
value, relative E above 0): consecutive extruding moves are one piece; any other move that
changes X or Y is a travel, which ends the piece. Moves without XY motion (Z hops,
retractions, primes) neither draw nor break. Every extruding move must lie at one height (a
planar file: one layer); another height, or a move that extrudes while Z changes, is refused.
Other commands are ignored; ``G5`` (Bezier moves), arcs outside the XY plane (``G18``,
``G19``) and coordinates before any motion word are refused. The nozzle starts at (0, 0, 0),
as gcode-lib and Printrun's gcoder assume.
"""

from __future__ import annotations

import math
import os
import re
from collections.abc import Callable

import numpy as np

from meshmap.designs.chords import arc_steps, check_total
from meshmap.errors import InputError
from meshmap.surface import Array
from meshmap.tables import _read_text

__all__ = ["read_gcode"]

_COMMENT = re.compile(r"\([^)]*\)|;.*")
_LINE_NUMBER = re.compile(r"^N\s*\d+\s*")
_CHECKSUM = re.compile(r"\*\s*\d+\s*$")
_WORD = re.compile(r"([A-Z])\s*([+-]?(?:\d+\.?\d*|\.\d+))")
_WORDS_ONLY = re.compile(r"(?:\s*[A-Z]\s*[+-]?(?:\d+\.?\d*|\.\d+))*\s*$")
_MOTION = {0.0, 1.0, 2.0, 3.0}
#: Extruding moves whose heights differ by less than this (mm) are at one height.
SAME_HEIGHT = 1e-6
#: An arc's end may miss its circle by this much (mm), or this fraction of its radius.
ARC_MISS, ARC_MISS_REL = 2e-3, 1e-3
#: G words that neither move the nozzle nor change how coordinates are read.
_STILL = {4.0, 10.0, 11.0, 17.0, 18.0, 19.0, 20.0, 21.0, 80.0, 90.0, 91.0, 90.1, 91.1, 94.0}


class _State:
    """Where the nozzle is and how the next words are read."""

    def __init__(self) -> None:
        self.unit = 1.0  # mm per file unit
        self.relative = False  # G91
        self.relative_e = False  # M83 (or G91)
        self.absolute_ij = False  # G90.1
        self.plane = 17
        self.pos = [0.0, 0.0, 0.0]  # the nozzle, machine coordinates (mm)
        self.offset = [0.0, 0.0, 0.0]  # machine = logical + offset (G92)
        self.e = 0.0  # logical E (mm)
        self.motion: float | None = None


def read_gcode(path: str | os.PathLike[str], chord_tolerance: float,
               limit: int) -> tuple[list[Array], dict]:
    """The extruding XY moves of a planar G-code file, as pieces in millimetres.

    Parameters
    ----------
    path : str or path-like
        The G-code file (text).
    chord_tolerance : float
        Largest distance in mm between an arc (``G2``/``G3``) and its chords (> 0).
    limit : int
        The most points the drawing may take.

    Returns
    -------
    pieces : list of (m_i, 2) float
        Each run of extruding moves, ``(x, y)`` in mm, in file order.
    details : dict
        ``units``, ``chord_tolerance``, ``z`` (the height of the extruding moves),
        ``moves`` (extruding moves), ``arcs`` (extruding arcs among them), ``travels``.

    Raises
    ------
    InputError
        A missing or unreadable file, a line that cannot be read, a file that is not planar,
        one without any extruding move, or one whose points exceed ``limit``.
    """
    label = f"pattern file {os.fspath(path)!r}"
    text = _read_text(path, label)
    s = _State()
    pieces: list[Array] = []
    current: list[tuple[float, float]] = []
    z_design: float | None = None
    count = moves = arcs = travels = 0

    def flush() -> None:
        if len(current) > 1:
            pieces.append(np.array(current, dtype=np.float64))
        current.clear()

    for lineno, raw in enumerate(text.split("\n"), 1):
        code = raw
        if ";" in code or "(" in code:
            code = _COMMENT.sub("", code)
        code = code.strip().upper()
        if not code:
            continue
        if code[0] == "N":
            code = _LINE_NUMBER.sub("", code)
        if "*" in code:
            code = _CHECKSUM.sub("", code)
        head = _WORD.match(code)
        if head is None or head.group(1) not in "GXYZEIJR":
            if head is not None and head.group(1) == "M" and float(head.group(2)) in (82, 83):
                s.relative_e = float(head.group(2)) == 83
            continue  # M, T, F, S lines and macros: their text is theirs (M117 shows it)
        gs: list[float] = []
        axes: dict[str, float] = {}
        for k, v in _WORD.findall(code):
            if k == "G":
                gs.append(float(v))
            elif k in "XYZEIJR":
                if k in axes:
                    raise InputError(f"{label}: line {lineno}: {k} given twice in {_show(raw)}")
                axes[k] = float(v)
        if gs:
            for g in gs:  # the modes first, as the line's motion is read in them
                if g in (20.0, 21.0):
                    s.unit = 25.4 if g == 20.0 else 1.0
                elif g in (90.0, 91.0):
                    s.relative = s.relative_e = g == 91.0
                elif g in (90.1, 91.1):
                    s.absolute_ij = g == 90.1
                elif g in (17.0, 18.0, 19.0):
                    s.plane = int(g)
            if 92.0 in gs:
                for i, k in enumerate("XYZ"):
                    if k in axes:
                        s.offset[i] = s.pos[i] - axes[k] * s.unit
                if "E" in axes:
                    s.e = axes["E"] * s.unit
                continue
            if 28.0 in gs:
                named = [i for i, k in enumerate("XYZ") if k in axes] or [0, 1, 2]
                for i in named:
                    s.pos[i] = s.offset[i] = 0.0
                flush()
                travels += 1
                continue
            motion = [g for g in gs if g in _MOTION]
            other = [g for g in gs if g not in _MOTION and g not in _STILL]
            if any(math.floor(g) in (5.0, 6.0) for g in other):
                raise InputError(f"{label}: line {lineno}: G{_g(other[0])} (Bezier or direct"
                                 " moves) is not supported; export the design with G1 (or"
                                 " G2/G3) moves")
            if other:  # a move meshmap does not follow (probing, parking, cleaning): a travel
                flush()
                continue
            if motion:
                s.motion = motion[-1]
        if not axes:
            continue
        where = f"{label}: line {lineno}"
        if s.motion is None:
            raise InputError(f"{where}: coordinates before any motion word (G0, G1, G2, G3)")
        if not _WORDS_ONLY.match(code):
            raise InputError(f"{where}: cannot read {_show(raw)} as G-code words")
        start = list(s.pos)
        target = [start[i] if k not in axes else start[i] + axes[k] * s.unit if s.relative
                  else axes[k] * s.unit + s.offset[i] for i, k in enumerate("XYZ")]
        extruding = False
        if "E" in axes:
            e = axes["E"] * s.unit
            extruding = e > 0 if s.relative_e else e > s.e
            s.e = s.e + e if s.relative_e else e
        arc = s.motion in (2.0, 3.0)
        moved = target[0] != start[0] or target[1] != start[1]
        s.pos = target
        if not extruding or not (moved or arc):
            if moved or arc:
                flush()
                travels += 1
            continue
        if target[2] != start[2]:
            raise InputError(f"{where}: this move extrudes while Z changes ({start[2]:g} to"
                             f" {target[2]:g} mm): not a planar file")
        if z_design is None:
            z_design = start[2]
        elif abs(start[2] - z_design) > SAME_HEIGHT:
            raise InputError(f"{where}: extrudes at z = {start[2]:g} mm, and earlier moves at"
                             f" z = {z_design:g} mm: not a planar file (take one layer)")
        if arc:
            if s.plane != 17:
                raise InputError(f"{where}: arcs outside the XY plane (G{s.plane}) are not"
                                 " supported")
            points = _arc(s, start, target, axes, chord_tolerance, where,
                          lambda steps, used=count: check_total(used + 1 + steps, limit,
                                                                label, chord_tolerance))
            arcs += 1
        else:
            points = [(target[0], target[1])]
        if not current or current[-1] != (start[0], start[1]):
            flush()
            current.append((start[0], start[1]))
            count += 1
        count += len(points)
        check_total(count, limit, label, chord_tolerance)
        current.extend(points)
        moves += 1
    flush()
    if not pieces:
        raise InputError(f"{label} has no extruding moves (G1 or G2/G3 changing X or Y with E"
                         " increasing)")
    return pieces, {"units": "mm", "chord_tolerance": float(chord_tolerance),
                    "z": float(z_design or 0.0), "moves": moves, "arcs": arcs,
                    "travels": travels}


def _arc(s: _State, start: list[float], end: list[float], axes: dict[str, float],
         tolerance: float, where: str, check: Callable[[float], None]
         ) -> list[tuple[float, float]]:
    """The points after ``start`` of an arc in the XY plane, within ``tolerance`` (``check``
    refuses a count of points before they are made)."""
    x0, y0, x1, y1 = start[0], start[1], end[0], end[1]
    clockwise = s.motion == 2.0
    same = x0 == x1 and y0 == y1
    if "R" in axes:
        r = axes["R"] * s.unit
        if same:
            raise InputError(f"{where}: an R arc cannot end where it starts; give I and J")
        mx, my, dx, dy = 0.5 * (x0 + x1), 0.5 * (y0 + y1), x1 - x0, y1 - y0
        half = 0.5 * math.hypot(dx, dy)
        if abs(r) < half * (1 - 1e-9):
            raise InputError(f"{where}: radius {abs(r):g} mm is less than half the chord"
                             f" ({half:g} mm)")
        h = math.sqrt(max(r * r - half * half, 0.0))
        # the centre left of the chord for a short counter-clockwise arc (and a long clockwise)
        side = 1.0 if (r > 0) != clockwise else -1.0
        cx, cy = mx - side * h * dy / (2 * half), my + side * h * dx / (2 * half)
    elif "I" in axes or "J" in axes:
        i, j = axes.get("I", 0.0) * s.unit, axes.get("J", 0.0) * s.unit
        cx, cy = (i + s.offset[0], j + s.offset[1]) if s.absolute_ij else (x0 + i, y0 + j)
    else:
        raise InputError(f"{where}: an arc needs I and J (its centre) or R (its radius)")
    r0, r1 = math.hypot(x0 - cx, y0 - cy), math.hypot(x1 - cx, y1 - cy)
    if r0 == 0:
        raise InputError(f"{where}: the arc's centre is its start")
    if abs(r1 - r0) > max(ARC_MISS, ARC_MISS_REL * r0):
        raise InputError(f"{where}: the arc's end is not on its circle (radius {r0:g} mm at"
                         f" the start, {r1:g} mm at the end)")
    a0, a1 = math.atan2(y0 - cy, x0 - cx), math.atan2(y1 - cy, x1 - cx)
    if clockwise:
        sweep = -((a0 - a1) % (2 * math.pi)) or -2 * math.pi
    else:
        sweep = ((a1 - a0) % (2 * math.pi)) or 2 * math.pi
    if same:
        sweep = -2 * math.pi if clockwise else 2 * math.pi
    # the radius goes from r0 to r1 along the sweep: |p''| <= r + 2 |dr / d angle|
    steps = arc_steps(max(r0, r1) + 2 * abs(r1 - r0) / abs(sweep), sweep, tolerance)
    check(steps)
    k = np.arange(1, int(steps) + 1) / steps
    angle = a0 + sweep * k
    radius = r0 + (r1 - r0) * k
    pts = np.stack([cx + radius * np.cos(angle), cy + radius * np.sin(angle)], axis=-1)
    pts[-1] = (x1, y1)
    return [tuple(p) for p in pts.tolist()]


def _g(value: float) -> str:
    return f"{value:g}"


def _show(line: str) -> str:
    line = line.strip()
    return repr(line if len(line) <= 60 else line[:57] + "...")
