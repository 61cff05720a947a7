"""Resampling to a chord tolerance and a longest segment, measured against the true curve on
the surface, for the paths of map, place and spline, in pieces, and on a triangulated
surface; the command-line stage gives every writer the resampled path."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from meshmap import fit_spline, make_pattern, make_surface, map_pattern, place
from meshmap.cli.main import main
from meshmap.errors import ParameterError
from meshmap.placement import parse_bound
from meshmap.resample import resample
from triangulated import triangulated_cylinder


def map_path():
    sphere = make_surface("sphere", {"R": 38.1})
    return map_pattern(sphere, make_pattern("rose", {"alpha": 15.0}), samples=40)


def place_path():
    cylinder = make_surface("cylinder", {"a": 1.0})
    placement = place(make_pattern("spiral", {"omega": 2.0}), cylinder,
                      bounds=[parse_bound("z=-1:2"), parse_bound("y=0.5:1")],
                      theta_range=(0, 6 * math.pi), transform="similarity", samples=50)
    return placement.toolpath


def spline_path():
    sphere = make_surface("sphere", {"R": 10.0})
    t = np.linspace(0.2, 1.2, 6)
    points = 10.0 * np.column_stack([np.sin(t) * np.cos(2 * t), np.sin(t) * np.sin(2 * t),
                                     np.cos(t)])
    return fit_spline(sphere, points, samples=12)


def triangulated_path():
    surface = triangulated_cylinder()
    return map_pattern(surface, make_pattern("spiral", {"alpha": 0.05}), (0, 4 * math.pi),
                       samples=30)


PATHS = {"map": map_path, "place": place_path, "spline": spline_path,
         "triangulated": triangulated_path}


def worst_deviation(path, probes=65):
    """The largest distance, over every drawn segment, of the true curve between its two
    samples from their chord (``probes`` points a segment), measured here."""
    i = np.flatnonzero(path.drawn)
    t0, t1 = path.parameter[i], path.parameter[i + 1]
    f = np.linspace(0, 1, probes)[1:-1]
    t = (t0[:, None] + f[None, :] * (t1 - t0)[:, None]).ravel()
    q = path.surface.point(path.curve.flat(t)).reshape(len(i), len(f), 3)
    a, b = path.points[i][:, None, :], path.points[i + 1][:, None, :]
    ab = b - a
    length2 = np.sum(ab * ab, axis=-1)
    s = np.clip(np.sum((q - a) * ab, axis=-1) / np.where(length2 > 0, length2, 1), 0, 1)
    return float(np.max(np.linalg.norm(q - (a + s[..., None] * ab), axis=-1)))


@pytest.mark.parametrize("kind", list(PATHS))
def test_resampling_meets_the_chord_tolerance_on_the_true_curve(kind):
    path = PATHS[kind]()
    tol = 1e-3 * path.surface.size
    assert worst_deviation(path) > tol  # there is work to do
    fine = resample(path, max_deviation=tol)
    assert worst_deviation(fine) <= tol
    assert len(fine) > len(path)
    assert np.all(np.isin(path.parameter, fine.parameter))  # the old samples stay
    np.testing.assert_allclose(fine.points[np.isin(fine.parameter, path.parameter)],
                               path.points, atol=1e-9 * path.surface.size)
    r = fine.report["resampling"]
    assert r["samples_before"] == len(path) and r["samples_after"] == len(fine)


@pytest.mark.parametrize("kind", list(PATHS))
def test_resampling_meets_the_longest_segment(kind):
    path = PATHS[kind]()
    longest = 0.01 * path.surface.size
    fine = resample(path, max_segment=longest)
    chords = np.linalg.norm(np.diff(fine.points, axis=0), axis=1)
    assert chords.max() <= longest
    # the steps are not much finer than they must be
    assert len(fine) < 2.5 * path.length_3d / longest + 2 * len(path)


def test_resampling_keeps_the_pieces_and_skips_the_moves_between_them():
    path = map_path()
    two = path.resampled(path.parameter, breaks=(15, 30))
    fine = resample(two, max_deviation=0.01, max_segment=0.5)
    assert len(fine.pieces) == 3
    assert [fine.parameter[b] for b in fine.breaks] == [two.parameter[b] for b in two.breaks]
    # the moves between pieces are not refined: the samples either side are the old ones
    for b in fine.breaks:
        assert fine.parameter[b - 1] == two.parameter[two.breaks[fine.breaks.index(b)] - 1]
    drawn = np.linalg.norm(np.diff(fine.points, axis=0), axis=1)[fine.drawn]
    assert drawn.max() <= 0.5
    assert worst_deviation(fine) <= 0.01


def test_resampling_beyond_the_sample_limit_is_refused():
    with pytest.raises(ParameterError, match="needs more than 1,000 samples"):
        resample(map_path(), max_deviation=1e-6, limit=1000)
    with pytest.raises(ParameterError, match="no curve"):
        import dataclasses

        resample(dataclasses.replace(map_path(), curve=None), max_segment=1.0)


def test_no_tolerance_is_the_same_path():
    path = map_path()
    assert resample(path) is path


def test_the_command_line_resamples_for_every_writer(tmp_path, capsys):
    csv, gcode = tmp_path / "p.csv", tmp_path / "p.gcode"
    code = main(["map", "--surface", "sphere", "--param", "R=38.1", "--pattern", "spiral",
                 "--samples", "30", "--max-deviation", "0.01", "--max-segment", "2",
                 "--csv", str(csv), "--gcode", str(gcode), "--json"])
    assert code == 0
    report = json.loads(capsys.readouterr().out)
    n = report["resampling"]["samples_after"]
    assert report["samples"] == n > 30
    rows = np.loadtxt(csv, delimiter=",", skiprows=1)
    assert len(rows) == n
    assert np.max(np.linalg.norm(np.diff(rows[:, :3], axis=0), axis=1)) <= 2
    moves = [ln for ln in gcode.read_text().splitlines() if ln.startswith("G1 X")]
    assert len(moves) == n - 1
    assert report["gcode"]["printer"] == "generic-marlin"
