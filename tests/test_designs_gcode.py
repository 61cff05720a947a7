"""Planar G-code files as patterns, checked against independent readers: gcode-lib (moves,
modes, G92 E, its own arc linearisation) and Printrun's gcoder (inches, G92 X Y, G91 making E
relative as Marlin does), then round-tripped through a plane.

gcode-lib tracks the logical position (a ``G92 X`` renames it), knows no ``G20`` and keeps E's
mode through ``G90``/``G91``; gcoder follows the nozzle through ``G92`` and reads inches and
``G91`` as Marlin does, but stores coordinates in single precision (compared to 2e-5 mm).
Neither reads a line of coordinates without a motion word; that case is checked by hand.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from curve_distance import round_trip_error

from meshmap import make_surface
from meshmap.cli.main import main
from meshmap.errors import InputError
from meshmap.mapping import map_pattern
from meshmap.patterns import make_pattern

gl = pytest.importorskip("gcode_lib")
PLANE = make_surface("plane", {})

#: A square, a lifted travel, a half circle and a full one (IJ), a G92 E reset, relative E,
#: and a wipe (moving while E goes back: a travel).
MM_FILE = """\
; meshmap test: millimetres, absolute then relative E
G21
G90
M82
G92 E0
G1 Z0.3 F600
G0 X10 Y10
G1 X30 Y10 E1.5
G1 X30 Y30 E3
G1 X10 Y30 E4.5
G1 X10 Y10 E6
G1 E5.2 (retract)
G0 X50 Y20 Z0.8 ; lift and travel
G0 Z0.3
G1 E6
G2 X70 Y20 I10 J0 E7 ; half circle, clockwise
G3 X70 Y20 I-5 J5 E9 ; a full circle, counter-clockwise
G92 E0
G1 X80 Y40 E1
M83
G1 X90 Y40 E0.5
G1 X90 Y50 E-0.1 ; wipe
G1 X95 Y50 E0.4
M117 done X1 Y1
"""

#: Inches, G92 X Y in the middle of a stroke, relative positioning.
INCH_FILE = """\
G20
G90
M83
G0 X1 Y1
G1 X2 Y1 E0.02
G1 X2 Y2 E0.02
G92 X0 Y0 ; the nozzle, at (2, 2) in, is now called (0, 0)
G1 X1 Y0 E0.02
G91
G1 X0 Y1 E0.02
G0 X1 Y0
G1 X0 Y1 E0.02
G90
M83
G1 X2 Y3 E0.02
"""

#: Absolute E, then G91, which makes E relative too (Marlin, gcoder), then G90 again.
G91_E_FILE = """\
M82
G92 E0
G1 X10 Y0 E5
G91
G1 X10 Y0 E0.5
G90
G1 X30 Y0 E5.4
G1 X40 Y0 E6
"""


def write(tmp_path, text, name="d.gcode"):
    path = tmp_path / name
    path.write_text(text)
    return path


def chain(segments):
    """Segments (a, b) in order -> polylines, joined where one starts at the last's end."""
    pieces = []
    for a, b in segments:
        if pieces and np.array_equal(pieces[-1][-1], a):
            pieces[-1].append(b)
        else:
            pieces.append([a, b])
    return [np.array(p) for p in pieces]


def gcode_lib_segments(text, arc_step=None):
    """Extruding moves as gcode-lib reads them: (start, end) for lines, and each arc's own
    linearisation (``arc_step`` mm) when asked."""
    lines = gl.parse_lines(text)
    extruding = {id(line) for line, _ in gl.iter_extruding(lines)}
    out = []
    for line, before in gl.iter_with_state(lines):
        after = before.copy()
        gl.advance_state(after, line)
        a, b = np.array([before.x, before.y]), np.array([after.x, after.y])
        if id(line) not in extruding:
            continue
        if line.is_arc and arc_step:
            pts = [a] + [np.array(p) for p in gl.linearize_arc_points(
                before, line.words, line.command == "G2", seg_mm=arc_step, max_deg=0.05)]
            out += list(zip(pts[:-1], pts[1:]))
        elif line.is_arc or not np.array_equal(a, b):
            out.append((a, b))
    return out


def gcoder_segments(text):
    """Extruding XY moves as Printrun's gcoder reads them (machine positions, mm)."""
    gcoder = pytest.importorskip("printrun.gcoder")
    g = gcoder.GCode(text.splitlines())
    out, here = [], np.zeros(2)
    for line in g.lines:
        if not line.command:
            continue
        there = np.array([line.current_x, line.current_y], dtype=np.float64)
        if line.is_move and getattr(line, "extruding", False) and not np.array_equal(here, there):
            out.append((here, there))
        here = there
    return out


def pieces_of(pattern):
    """The drawing's pieces as vertex arrays."""
    cut = np.searchsorted(pattern._cum, np.r_[pattern.starts, pattern.ends])
    k = pattern.pieces
    return [pattern.vertices[a:b + 1] for a, b in zip(cut[:k], cut[k:])]


def test_moves_and_modes_as_gcode_lib_reads_them(tmp_path):
    pattern = make_pattern(str(write(tmp_path, MM_FILE)))
    # the straight moves: gcode-lib's segments, arcs as their end points only
    lines_only = MM_FILE.replace("G2 X70", "G1 X70").replace("G3 X70 Y20 I-5 J5 E9",
                                                             "G1 X70 Y20 E9")
    expect = chain(gcode_lib_segments(lines_only))
    assert [len(p) for p in expect] == [5, 4, 2]  # the full circle: no move, as a line
    got = pieces_of(pattern)
    assert len(got) == 3
    for g, e in zip(got, expect):
        np.testing.assert_array_equal(g[[0, -1]], e[[0, -1]])
    np.testing.assert_array_equal(got[0], expect[0])
    assert all(np.any(np.all(got[1] == v, axis=1)) for v in expect[1])  # arcs' ends
    np.testing.assert_array_equal(got[2], expect[2])
    # the arcs: every point within the tolerance of gcode-lib's own fine linearisation
    fine = chain(gcode_lib_segments(MM_FILE, arc_step=2e-3))
    assert len(fine) == 3
    tol = pattern.details["chord_tolerance"]
    there, back = round_trip_error(got[1], fine[1])
    assert there <= tol + 1e-9 and back <= tol + 1e-9
    d = pattern.describe()
    assert d["z"] == 0.3 and d["arcs"] == 2 and d["format"] == "gcode"


@pytest.mark.parametrize("text", [MM_FILE, INCH_FILE, G91_E_FILE])
def test_extruding_moves_as_gcoder_reads_them(tmp_path, text):
    pattern = make_pattern(str(write(tmp_path, text)))
    plain = text.replace("G2 X70", "G1 X70").replace("G3 X70 Y20 I-5 J5 E9", "G1 X70 Y20 E9")
    expect = chain(gcoder_segments(plain))
    got = pieces_of(pattern)
    if text is MM_FILE:  # arcs are more than their end points here
        got = [g for g in got if len(g) == len(expect[0]) or len(g) == 2]
        expect = [expect[0], expect[2]]
    assert len(got) == len(expect)
    for g, e in zip(got, expect):
        np.testing.assert_allclose(g, e, rtol=0, atol=2e-5)


def test_inches_and_g92_by_hand(tmp_path):
    pattern = make_pattern(str(write(tmp_path, INCH_FILE)))
    got = pieces_of(pattern)
    inch = 25.4
    np.testing.assert_allclose(got[0], inch * np.array([[1, 1], [2, 1], [2, 2], [3, 2], [3, 3]]),
                               rtol=1e-15)
    np.testing.assert_allclose(got[1], inch * np.array([[4, 3], [4, 4], [4, 5]]), rtol=1e-15)


def test_modal_motion_and_r_arcs(tmp_path):
    text = ("G1 X10 Y0 E1\nX20 E2\nY10 E3\nG0 X0\nE4\n"
            "G0 X0 Y40\nG2 X20 Y40 R10 E5\n"  # the short way: a half circle over (10, 50)
            "G0 X0 Y80\nG2 X10 Y80 R-10 E6\n")  # the long way round
    pattern = make_pattern(str(write(tmp_path, text)), chord_tolerance=1e-3)
    got = pieces_of(pattern)
    np.testing.assert_array_equal(got[0], [[0, 0], [10, 0], [20, 0], [20, 10]])
    half = got[1]
    assert np.abs(np.linalg.norm(half - [10, 40], axis=1) - 10).max() < 1e-12
    assert half[:, 1].max() == pytest.approx(50.0, abs=1e-3)
    long = got[2]
    centre = np.array([5.0, 80 + math.sqrt(75)])  # left of the chord: the long arc's centre
    assert np.abs(np.linalg.norm(long - centre, axis=1) - 10).max() < 1e-12
    assert long[:, 1].max() == pytest.approx(centre[1] + 10, abs=1e-3)  # over the top
    arc = 10 * (2 * math.pi - math.pi / 3)  # chords are shorter, by at most tol / 3r of it
    assert arc * (1 - 1e-3 / 10) <= np.linalg.norm(np.diff(long, axis=0), axis=1).sum() <= arc


def test_round_trip_through_a_plane_with_breaks(tmp_path):
    tol = 0.005
    pattern = make_pattern(str(write(tmp_path, MM_FILE)), chord_tolerance=tol)
    path = map_pattern(PLANE, pattern, samples=200)
    assert len(path.breaks) == 2
    truth = chain(gcode_lib_segments(MM_FILE, arc_step=2e-3))
    for piece, expect in zip(path.pieces, truth):
        np.testing.assert_array_equal(path.points[piece][[0, -1], :2], expect[[0, -1]])
        there, back = round_trip_error(path.points[piece, :2], expect)
        assert there <= tol + 1e-9 and back <= tol + 1e-9
    assert np.all(path.points[:, 2] == 0)
    # each break starts at the first point of a piece, after a travel
    for b, expect in zip(path.breaks, truth[1:]):
        np.testing.assert_array_equal(path.points[b, :2], expect[0])
        assert not path.drawn[b - 1]


def test_travels_and_retractions(tmp_path):
    # a Z hop and a retraction at one XY do not break a stroke; a travel does
    text = ("G1 X10 Y0 E1\nG1 E0.5\nG1 Z1\nG1 Z0\nG1 E1\nG1 X20 Y0 E2\n"
            "G1 X30 Y0\nG1 X40 Y0 E3\n")
    got = pieces_of(make_pattern(str(write(tmp_path, text))))
    assert [p.tolist() for p in got] == [[[0, 0], [10, 0], [20, 0]], [[30, 0], [40, 0]]]


@pytest.mark.parametrize("text, needle", [
    ("G0 X10 Y10\nG1 X20 Y20 F100\nG1 E5\n", "no extruding moves"),
    ("G1 X10 Y0 E1\nG1 Z0.4\nG1 X20 Y0 E2\n", "not a planar file"),
    ("G1 X10 Y0 Z1 E1\n", "while Z changes"),
    ("G1 X10 Y0 E1\nG1 X12 Y=3 E2\n", "cannot read"),
    ("X10 Y10 E1\n", "before any motion word"),
    ("G1 X1 X2 E1\n", "X given twice"),
    ("G2 X10 Y0 E1\n", "needs I and J"),
    ("G2 X10 Y0 I1 J0 E1\n", "not on its circle"),
    ("G2 X0 Y0 R5 E1\n", "cannot end where it starts"),
    ("G2 X10 Y0 R2 E1\n", "less than half the chord"),
    ("G18\nG2 X10 Y0 I5 E1\n", "outside the XY plane"),
    ("G5 I1 J1 P1 Q1 X10 Y0 E1\n", "Bezier"),
])
def test_bad_files(tmp_path, text, needle):
    with pytest.raises(InputError, match=needle):
        make_pattern(str(write(tmp_path, text)))


def test_points_beyond_the_limit_are_refused_before_they_are_made(tmp_path):
    path = write(tmp_path, "G2 X0 Y0 I1000000 J0 E1\n")
    with pytest.raises(InputError, match="more than 5,000,000 points"):
        make_pattern(str(path), chord_tolerance=1e-9)


def test_other_endings_and_the_cli(tmp_path, capsys):
    for name in ("d.gco", "d.g", "D.GCODE"):
        assert make_pattern(str(write(tmp_path, G91_E_FILE, name))).pieces == 2
    src = write(tmp_path, MM_FILE)
    out = tmp_path / "p.csv"
    code = main(["map", "--surface", "cylinder", "--param", "a=40", "--pattern", str(src),
                 "--design-origin", "center", "--csv", str(out)])
    text, err = capsys.readouterr()
    assert code == 0, err
    assert "gcode drawing" in text and "pieces      3" in text
    table = np.loadtxt(out, delimiter=",", skiprows=1)
    assert sorted(set(table[:, -1])) == [0.0, 1.0, 2.0]
    # the pattern file is an input: never written over
    before = src.read_bytes()
    assert main(["map", "--surface", "plane", "--pattern", str(src), "--csv", str(src)]) == 2
    assert src.read_bytes() == before
