"""Patterns in pieces (meshmap.drawing.Drawing): how map_pattern samples them and breaks the
path between them, checked against direct computations; single-piece patterns unchanged."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from meshmap import make_surface
from meshmap.distortion import path_errors
from meshmap.drawing import Drawing
from meshmap.errors import InputError, ParameterError
from meshmap.mapping import PlacedCurve, map_pattern
from meshmap.patterns import Polyline, make_pattern
from meshmap.placement import parse_bound, place
from meshmap.sampling import sample_arclength, sample_pieces

SQUARE = np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 4.0], [0.0, 4.0], [0.0, 0.0]])
#: Three strokes: a square, a segment, a zig-zag, apart from each other.
STROKES = [SQUARE - 8.0, np.array([[2.0, -6.0], [6.0, -6.0]]),
           np.array([[-6.0, 4.0], [-4.0, 6.0], [-2.0, 4.0], [0.0, 6.0]])]


def drawing() -> Drawing:
    return Drawing(STROKES, source="strokes")


def test_pieces_travels_and_theta_are_the_pen_path():
    d = drawing()
    assert d.pieces == 3 and len(d.vertices) == 5 + 2 + 4
    lengths = [16.0, 4.0, 3 * 2 * math.sqrt(2)]
    travels = [math.dist(STROKES[0][-1], STROKES[1][0]), math.dist(STROKES[1][-1], STROKES[2][0])]
    assert d.drawn_length == pytest.approx(sum(lengths), rel=1e-14)
    assert d.travel_length == pytest.approx(sum(travels), rel=1e-14)
    starts = np.cumsum([0.0, lengths[0] + travels[0], lengths[1] + travels[1]])
    np.testing.assert_allclose(d.starts, starts, rtol=1e-14)
    np.testing.assert_allclose(d.ends - d.starts, lengths, rtol=1e-14)
    # each piece's ends are its first and last vertex
    np.testing.assert_array_equal(d(d.starts), [s[0] for s in STROKES])
    np.testing.assert_array_equal(d(d.ends), [s[-1] for s in STROKES])
    mid_travel = 0.5 * (d.ends[:-1] + d.starts[1:])
    assert d.on_travel(mid_travel).all()
    assert not d.on_travel(np.r_[d.starts, d.ends, 0.5 * (d.starts + d.ends)]).any()
    np.testing.assert_array_equal(d.piece_ranges(0.0, d.length), np.c_[d.starts, d.ends])
    # a range starting on a travel begins at the next piece
    np.testing.assert_array_equal(d.piece_ranges(mid_travel[0], d.length)[0],
                                  [d.starts[1], d.ends[1]])
    # the direction at a piece's end is the one it arrives in, not the travel's
    np.testing.assert_allclose(d.derivative(d.ends[:2]), [[0.0, -1.0], [1.0, 0.0]], atol=1e-15)
    np.testing.assert_allclose(d.derivative(d.starts[1:]), [[1.0, 0.0], [1 / 2**0.5, 1 / 2**0.5]],
                               atol=1e-15)


def test_touching_pieces_are_joined_and_empty_ones_dropped():
    a = np.array([[0.0, 0.0], [1.0, 0.0]])
    b = np.array([[1.0, 0.0], [1.0, 1.0], [1.0, 1.0]])  # starts where a ends; a repeated point
    c = np.array([[5.0, 5.0], [5.0, 5.0]])  # a single point
    e = np.array([[3.0, 0.0], [4.0, 0.0]])
    d = Drawing([a, b, c, e])
    assert d.pieces == 2
    np.testing.assert_array_equal(d.vertices, [[0, 0], [1, 0], [1, 1], [3, 0], [4, 0]])
    with pytest.raises(InputError, match="nothing of positive length"):
        Drawing([c, c])
    with pytest.raises(InputError, match="finite"):
        Drawing([np.array([[0.0, 0.0], [np.nan, 1.0]])])


@pytest.mark.parametrize("surface", [("plane", {}), ("sphere", {"R": 30.0}),
                                     ("cylinder", {"a": 20.0})])
def test_map_pattern_breaks_the_path_between_pieces(surface):
    d = drawing()
    s = make_surface(*surface)
    path = map_pattern(s, d, samples=60)
    assert len(path.breaks) == 2 and len(path.pieces) == 3
    theta = path.theta
    assert not d.on_travel(theta).any()
    for piece, (a, b), stroke in zip(path.pieces, zip(d.starts, d.ends), STROKES):
        t = theta[piece]
        assert t[0] == a and t[-1] == b  # each piece's ends are samples, exactly
        np.testing.assert_array_equal(path.uv[piece][[0, -1]], stroke[[0, -1]])
        # every vertex of the stroke is a sample (the corners are kept)
        assert all(np.any(np.all(path.uv[piece] == v, axis=1)) for v in stroke)
    np.testing.assert_array_equal(path.drawn, np.isin(np.arange(1, len(path)), path.breaks,
                                                      invert=True))
    # the path's length leaves out the travels; E_i and E_c too (piece by piece)
    pieces_3d = sum(np.linalg.norm(np.diff(path.points[p], axis=0), axis=1).sum()
                    for p in path.pieces)
    assert path.length_3d == pytest.approx(pieces_3d, rel=1e-13)
    e = np.array([path_errors(path.points[p], path.uv[p]) for p in path.pieces]).sum(axis=0)
    assert path.distortion.E_i == pytest.approx(e[0], rel=1e-12, abs=1e-300)
    assert path.distortion.E_c == pytest.approx(e[1], rel=1e-12, abs=1e-300)
    assert path.as_dict()["pieces"] == 3


def test_samples_are_shared_by_length_and_evenly_spaced():
    # three straight strokes (no interior corners) on a sphere: within each, equal spacing on
    # the surface; across them, counts in proportion to length
    strokes = [np.array([[-10.0, -5.0], [10.0, -5.0]]), np.array([[-10.0, 0.0], [0.0, 0.0]]),
               np.array([[-10.0, 5.0], [-5.0, 5.0]])]
    s = make_surface("sphere", {"R": 30.0})
    d = Drawing(strokes)
    n = 203
    curve = PlacedCurve(d, s, np.eye(3))
    theta, breaks = sample_pieces(curve, d.piece_ranges(0, d.length), n)
    assert len(theta) == n and len(breaks) == 2
    pts = s.point(d(theta))
    edges = [0, *breaks, n]
    lengths, counts = [], []
    for a, b in zip(edges[:-1], edges[1:]):
        step = np.linalg.norm(np.diff(pts[a:b], axis=0), axis=1)
        np.testing.assert_allclose(step, step.mean(), rtol=1e-9)
        # the true arc length of the piece, integrated finely (chords of a dense sampling)
        dense = s.point(d(np.linspace(theta[a], theta[b - 1], 200001)))
        lengths.append(np.linalg.norm(np.diff(dense, axis=0), axis=1).sum())
        counts.append(b - a - 1)
    share = (n - 3) * np.array(lengths) / sum(lengths)
    assert np.all(np.abs(np.array(counts) - share) < 1.0)


def test_few_samples_still_keep_every_piece():
    path = map_pattern(make_surface("plane", {}), drawing(), samples=2, keep_corners=False)
    assert len(path) == 6 and len(path.breaks) == 2  # two ends a piece


def test_theta_range_clips_the_pieces():
    d = drawing()
    mid_travel = 0.5 * (d.ends[0] + d.starts[1])
    path = map_pattern(make_surface("plane", {}), d, (mid_travel, d.starts[2] + 1.0),
                       samples=30)
    assert path.theta[0] == d.starts[1] and path.theta[-1] == d.starts[2] + 1.0
    assert len(path.breaks) == 1
    with pytest.raises(ParameterError, match="none of the pieces"):
        map_pattern(make_surface("plane", {}), d, (mid_travel, mid_travel + 1e-3))


def test_single_piece_patterns_sample_as_before():
    # the old route exactly: samples by arc length over the whole range, then corners
    s = make_surface("sphere", {"R": 38.1})
    for pattern, theta in ((make_pattern("spiral"), (0.0, 6 * math.pi)),
                           (Polyline(SQUARE), (0.0, 16.0))):
        path = map_pattern(s, pattern, theta, samples=130)
        expect, _ = sample_arclength(PlacedCurve(pattern, s, np.eye(3)), theta, 130)
        expect = np.union1d(expect, pattern.corners(*theta))
        np.testing.assert_array_equal(path.theta, expect)
        assert path.breaks == ()
    # a drawing of one piece is that polyline
    one = map_pattern(s, Drawing([SQUARE]), samples=130)
    np.testing.assert_array_equal(one.theta, map_pattern(s, Polyline(SQUARE), samples=130).theta)


def test_resampled_keeps_the_travels_out_of_the_errors():
    path = map_pattern(make_surface("sphere", {"R": 30.0}), drawing(), samples=40)
    again = path.resampled(path.parameter, path.breaks)
    assert again.distortion.E_i == path.distortion.E_i
    assert again.distortion.E_c == path.distortion.E_c
    assert again.breaks == path.breaks


def test_place_through_way_points_on_pieces():
    # way points made from a known similarity K: two vertices of different strokes
    s = make_surface("sphere", {"R": 38.1})
    d = drawing()
    angle, scale, shift = 0.4, 0.9, np.array([1.0, -2.0])
    m = scale * np.array([[math.cos(angle), -math.sin(angle)], [math.sin(angle), math.cos(angle)]])
    chosen = np.array([STROKES[0][2], STROKES[2][1]])
    wps = s.point(chosen @ m.T + shift)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no way point on a travel
        result = place(d, s, waypoints=wps, transform="similarity", starts=8)
    assert result.verdict == "feasible"
    path = result.toolpath
    assert len(path.breaks) == 2 and not d.on_travel(path.theta).any()
    for w in wps:  # the written samples pass through each way point
        assert np.min(np.linalg.norm(path.points - w, axis=1)) < 1e-9


def test_place_refuses_bounds_on_pieces():
    with pytest.raises(ParameterError, match="pieces"):
        place(drawing(), make_surface("sphere", {"R": 38.1}), bounds=[parse_bound("z=20:")])


def test_pieces_on_a_triangulated_surface():
    # the Surface contract alone: a drawing on a piecewise-linear cylinder, and placed
    # through way points there
    from triangulated import triangulated_cylinder

    cyl = triangulated_cylinder()
    small = [0.08 * s for s in STROKES]
    d = Drawing(small)
    path = map_pattern(cyl, d, samples=80)
    assert len(path.breaks) == 2 and not d.on_travel(path.theta).any()
    _, dist = cyl.project(path.points)
    assert np.max(dist) <= 1e-12 * cyl.size
    for piece, stroke in zip(path.pieces, small):
        np.testing.assert_allclose(path.uv[piece][[0, -1]], stroke[[0, -1]], atol=1e-15)
    wps = cyl.point(np.array([small[0][2], small[2][1]]) + [0.1, 0.2])
    result = place(d, cyl, waypoints=wps, transform="rigid", starts=8)
    assert result.verdict == "feasible" and len(result.toolpath.breaks) == 2
