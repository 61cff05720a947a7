"""G-code read back by two independent parsers from the package index, for the tests.

* gcode-lib (``gcode_lib``): parses each line into a command and its words, and tracks the
  modal state (absolute or relative positions and E, the position, E and F) through G90/G91,
  M82/M83, G92 and G0/G1/G2/G3. Its limits: it knows no firmware (G28 does not move its
  position: it stays where it was, 0 at the start), it treats arcs by their end points only,
  and its bed check (``find_oob_moves``) is a polygon in XY, so Z is checked apart.
* Printrun's ``gcoder``: the parser of the Pronterface host; it tracks the position after every
  line (``current_x/y/z``), G92, M82/M83 and whether a move extrudes. Its limits: it does not
  carry F from line to line (only the F written on a line), G28 sends its position to 0, and it
  reads numbers with a regular expression of its own.

:func:`read` returns every move that changes the position or E, with its start, end, E, the
feed in force (gcode-lib's modal F) and gcoder's view of the same line, checked to agree.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import numpy as np


@dataclass
class Moves:
    """The G0/G1 moves of a file, in order (arrays of one row per move)."""

    command: np.ndarray  # "G0" or "G1"
    start: np.ndarray  # (m, 3) the position before the move
    end: np.ndarray  # (m, 3) after it
    e: np.ndarray  # (m,) filament pushed by the move (negative: retracted)
    feed: np.ndarray  # (m,) the feed in force (NaN: none)
    xyz: np.ndarray  # (m,) whether the move names X, Y or Z
    lines: list  # the gcode_lib lines

    @property
    def printing(self) -> np.ndarray:
        """Moves that go somewhere and push filament."""
        return self.xyz & (self.e > 0)

    @property
    def length(self) -> np.ndarray:
        return np.linalg.norm(self.end - self.start, axis=1)


def read(text: str) -> Moves:
    """The moves of ``text``, by gcode-lib, checked against gcoder."""
    import gcode_lib
    from printrun import gcoder

    lines = gcode_lib.parse_lines(text)
    rows = []
    for line, before in gcode_lib.iter_moves(lines):
        after = copy.copy(before)
        gcode_lib.advance_state(after, line)
        rows.append((line.command, (before.x, before.y, before.z), (after.x, after.y, after.z),
                     after.e - before.e, np.nan if after.f is None else after.f,
                     any(k in line.words for k in "XYZ"), line))
    other = [g for g in gcoder.GCode(text.splitlines()).lines if g.is_move]
    assert len(other) == len(rows), "gcoder and gcode-lib see different moves"
    ends = np.array([(g.current_x, g.current_y, g.current_z) for g in other])
    out = Moves(command=np.array([r[0] for r in rows]), start=np.array([r[1] for r in rows]),
                end=np.array([r[2] for r in rows]), e=np.array([r[3] for r in rows]),
                feed=np.array([r[4] for r in rows]), xyz=np.array([r[5] for r in rows]),
                lines=[r[6] for r in rows])
    moved = np.array([any(k in r[6].words for k in "XYZ") for r in rows])
    # gcoder puts G28 at 0 where gcode-lib stays put: compare from the first G0/G1 with XYZ on
    np.testing.assert_allclose(ends[moved], out.end[moved], atol=1e-12)
    extruding = np.array([bool(g.extruding) for g in other])
    np.testing.assert_array_equal(extruding & out.xyz, out.printing)
    return out


def runs(moves: Moves) -> list[np.ndarray]:
    """Indices of each run of consecutive printing moves."""
    idx = np.flatnonzero(moves.printing)
    if not len(idx):
        return []
    cuts = np.flatnonzero(np.diff(idx) > 1) + 1
    return np.split(idx, cuts)


def travels(moves: Moves) -> list[np.ndarray]:
    """Indices of the moves between consecutive runs (the travels), with XYZ words."""
    r = runs(moves)
    out = []
    for a, b in zip(r[:-1], r[1:]):
        between = np.arange(a[-1] + 1, b[0])
        out.append(between[moves.xyz[between]])
    return out


def sample_segments(start: np.ndarray, end: np.ndarray, n: int = 200) -> np.ndarray:
    """(m * n, 3) points along each straight move, ends included."""
    f = np.linspace(0.0, 1.0, n)
    return (start[:, None, :] + f[None, :, None] * (end - start)[:, None, :]).reshape(-1, 3)
