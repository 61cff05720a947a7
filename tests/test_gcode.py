"""G-code for 3-axis printers, read back with gcode-lib and Printrun's gcoder (tests/gcode_read.py
says what each parser does and does not do): the tip on the surface, E, feeds, the bed,
travels that clear the surface, layers and the fold rule, on analytic and triangulated
surfaces."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from gcode_read import read, runs, sample_segments, travels
from meshmap import make_pattern, make_surface, map_pattern
from meshmap.errors import ParameterError
from meshmap.export import WRITERS, write_toolpath
from meshmap.export.gcode import render
from meshmap.patterns import Polyline
from meshmap.printing.settings import gcode_settings
from triangulated import TriangulatedSurface, grid

R = 38.1


def dome_path(samples=130, breaks=()):
    sphere = make_surface("sphere", {"R": R})
    path = map_pattern(sphere, make_pattern("spiral", {"alpha": 1.0}), (0, 6 * math.pi),
                       samples=samples)
    return path.resampled(path.parameter, breaks=breaks) if breaks else path


def dome_height(x, y, radius=R):
    """The height of the upper hemisphere above (x, y); -inf beyond its rim."""
    r2 = radius ** 2 - x ** 2 - y ** 2
    return np.where(r2 >= 0, np.sqrt(np.maximum(r2, 0.0)), -np.inf)


def e_per_mm(w, h, d):
    return w * h / (math.pi * d * d / 4)


# --- the tip on the surface, E, feeds ----------------------------------------------------
@pytest.mark.parametrize("extrusion", ["relative", "absolute"])
def test_printing_moves_end_on_the_surface_with_e_proportional_to_length(extrusion):
    s = gcode_settings("lulzbot-taz5", overrides={"extrusion": extrusion}, layers=3)
    path = dome_path(breaks=(50, 90))
    m = read(render(path, s))
    ox, oy, oz = 149.0, 137.5, 0.0  # the TAZ 5's bed centre
    assert s.origin == (ox, oy, oz)
    printing = m.printing
    end = m.end[printing] - [ox, oy, oz]
    d = end[:, 2] - dome_height(end[:, 0], end[:, 1])
    # three layers, each the same moves, 0.25, 0.5, 0.75 mm above the surface along +Z
    per_layer = np.split(d, 3)
    for k, dk in enumerate(per_layer):
        np.testing.assert_allclose(dk, 0.25 * (k + 1), atol=1e-3)
    assert len(per_layer[0]) == len(path) - 3  # every segment but the two moves between pieces
    ratio = m.e[printing] / m.length[printing]
    expected = e_per_mm(0.4, 0.25, 2.85)
    np.testing.assert_allclose(ratio, expected, rtol=0.01)
    # the filament pushed is the printed length times E per mm, and retractions cancel
    assert np.sum(m.e[printing]) == pytest.approx(expected * np.sum(m.length[printing]),
                                                  rel=1e-4)
    assert np.sum(m.e[~printing]) == pytest.approx(-1.0, abs=1e-9)  # the last retraction


def test_feeds_are_present_and_the_ones_set():
    s = gcode_settings(overrides={"feed": 900, "travel_feed": 5000, "z_feed": 400,
                                  "retract": 0.5, "retract_feed": 1800})
    m = read(render(dome_path(breaks=(60,)), s))
    assert np.all(np.isfinite(m.feed))
    np.testing.assert_array_equal(m.feed[m.printing], 900)
    g0 = m.command == "G0"
    assert not np.any(m.printing & g0) and np.all(m.e[g0] == 0)
    vertical = g0 & np.all(m.start[:, :2] == m.end[:, :2], axis=1)
    np.testing.assert_array_equal(m.feed[vertical], 400)
    np.testing.assert_array_equal(m.feed[g0 & ~vertical], 5000)
    retracting = ~m.xyz & (m.e != 0)
    assert np.count_nonzero(retracting) == 2 * 1 + 1  # one travel (out and back), the end
    np.testing.assert_array_equal(m.feed[retracting], 1800)
    np.testing.assert_allclose(np.abs(m.e[retracting]), 0.5)


def test_modes_header_and_no_temperatures_or_homing_but_the_start_and_end_code(tmp_path):
    s = gcode_settings(overrides={"start_gcode": "G28 X ; mine\n", "end_gcode": "M84\n"},
                       start_source="start.gcode")
    text = render(dome_path(), s)
    code = [line.split(";")[0].strip() for line in text.splitlines()]
    code = [c for c in code if c]
    assert code[:3] == ["G21", "G90", "M83"]
    assert code[3] == "G28 X" and code[-1] == "M84"
    assert not any(re.match(r"M(104|109|140|190)\b|G28\b", c) for c in code[4:])
    header = [line for line in text.splitlines() if line.startswith(";")][:12]
    joined = "\n".join(header)
    for word in ("surface: sphere (R=38.1)", "stereographic", '"name": "spiral"', "K: [[1.0",
                 "distortion: lengths", "E per mm", "estimated: printed", "filament", "time",
                 "layers: 1"):
        assert word in joined, word
    assert "start code (start.gcode)" in text


def test_numbers_have_fixed_decimals_and_are_finite():
    for decimals in (2, 4):
        text = render(dome_path(breaks=(40,)), gcode_settings(decimals=decimals, layers=2))
        assert not re.search(r"nan|inf", text, re.IGNORECASE)
        ours = text.split("; end of the start code\n")[1].split("; end code")[0]
        for line in ours.splitlines():
            code = line.split(";")[0]
            if not code.startswith(("G0", "G1")):
                continue
            for word, value in re.findall(r"([XYZFE])(-?\d+(?:\.\d*)?)", code):
                want = decimals + 2 if word == "E" else decimals
                assert len(value.partition(".")[2]) == want, line
                assert value != "-0." + "0" * want, line


def test_absolute_extrusion_counts_up_from_zero():
    s = gcode_settings(overrides={"extrusion": "absolute"}, layers=2)
    text = render(dome_path(breaks=(70,)), s)
    assert "\nM82 ; absolute E\n" in text and "\nG92 E0\n" in text
    from printrun import gcoder

    g = gcoder.GCode(text.splitlines())
    m = read(text)
    assert g.filament_length == pytest.approx(np.sum(m.e[m.printing]), rel=1e-6)
    e_words = [ln.words["E"] for ln in m.lines if "E" in ln.words]
    assert e_words[0] > 0 and e_words[-1] < max(e_words)  # the final retraction


# --- the machine's volume ----------------------------------------------------------------
def test_the_bed_is_honoured_and_read_back_inside_it():
    import gcode_lib

    s = gcode_settings("lulzbot-taz5", layers=2)
    text = render(dome_path(breaks=(50,)), s)
    lines = gcode_lib.parse_lines(text)
    bed = [(0, 0), (298, 0), (298, 275), (0, 275)]
    assert gcode_lib.find_oob_moves(lines, bed) == []
    m = read(text)
    assert 0 <= m.end[:, 2].min() and m.end[:, 2].max() <= 250
    # the same job on a bed too small for it is refused, naming the first sample outside
    small = gcode_settings("lulzbot-taz5", overrides={"bed": (160, 150, 250)},
                           origin=(149.0, 137.5, 0.0))
    with pytest.raises(ParameterError, match=r"sample \d+ goes to .* mm beyond X max 160"):
        render(dome_path(), small)


def test_a_job_outside_the_volume_writes_no_file(tmp_path):
    path = dome_path()
    outside = gcode_settings(origin=(0, 0, 0))
    targets = [(WRITERS["csv"], tmp_path / "a.csv"), (WRITERS["gcode"], tmp_path / "a.gcode")]
    with pytest.raises(ParameterError, match="beyond X min 0"):
        write_toolpath(path, targets, options={"gcode": outside})
    assert list(tmp_path.iterdir()) == []
    too_low = gcode_settings(origin=(110, 110, -40))
    with pytest.raises(ParameterError, match="beyond Z min 0"):
        render(path, too_low)
    too_high = gcode_settings(overrides={"bed": (220, 220, 39)})
    with pytest.raises(ParameterError, match="above the top"):
        render(path, too_high)


# --- travels -----------------------------------------------------------------------------
def across_the_dome():
    """Two pieces on either side of the dome's top: the straight travel between them at the
    height of its ends would cut through the dome."""
    sphere = make_surface("sphere", {"R": R})
    line = Polyline([[-20.0, 0.0], [-10.0, 0.0], [10.0, 0.0], [20.0, 5.0]])
    path = map_pattern(sphere, line, samples=200)
    t = path.parameter
    keep = (t <= 10.0) | (t >= 30.0)
    return path.resampled(t[keep], breaks=(int(np.argmax(t[keep] >= 30.0)),))


def raster_in_pieces(surface, spacing, length, passes):
    """A raster whose passes are pieces (the turns dropped)."""
    raster = make_pattern("raster", {"length": length, "spacing": spacing, "passes": passes})
    path = map_pattern(surface, raster, samples=40 * passes)
    t = path.parameter
    corners = raster.corners(t[0], t[-1])  # pass ends and starts, in pairs
    inside = np.ones(len(t), dtype=bool)
    for a, b in zip(corners[0::2][:passes - 1], corners[1::2][:passes - 1]):
        inside &= ~((t > a) & (t < b))
    t = t[inside]
    starts = corners[1::2][:passes - 1]
    breaks = tuple(int(np.searchsorted(t, c)) for c in starts)
    return path.resampled(t, breaks=breaks)


def check_travels_clear(text, height, origin, clearance):
    """Every travel: no point below the surface; its horizontal part ``clearance`` above
    every surface point under its line (sampled); ``height(x, y)`` is the surface's."""
    m = read(text)
    trav = travels(m)
    assert trav, "no travel"
    for idx in trav:
        pts = sample_segments(m.start[idx], m.end[idx]) - origin
        below = pts[:, 2] - height(pts[:, 0], pts[:, 1])
        assert np.min(below) >= -1e-9, np.min(below)
        flat = idx[np.abs(m.end[idx, 2] - m.start[idx, 2]) < 1e-12]
        if len(flat):
            pts = sample_segments(m.start[flat], m.end[flat], 2000) - origin
            gap = pts[:, 2] - height(pts[:, 0], pts[:, 1])
            assert np.min(gap) >= clearance - 1e-9, np.min(gap)
    return m, trav


def test_a_travel_across_the_dome_clears_its_top():
    path = across_the_dome()
    assert len(path.pieces) == 2
    ends = path.points[[path.breaks[0] - 1, path.breaks[0]]]
    assert np.all(ends[:, 2] < R - 1)  # a straight travel at the ends' height cuts the dome
    s = gcode_settings(overrides={"travel_clearance": 1.5})
    m, trav = check_travels_clear(render(path, s), dome_height, np.array([110, 110, 0]), 1.5)
    assert len(trav) == 1 and m.end[trav[0], 2].max() >= R + 1.5


@pytest.mark.parametrize("layers,along", [(1, "z"), (3, "normal")])
def test_a_raster_in_pieces_travels_clear_of_the_dome(layers, along):
    sphere = make_surface("sphere", {"R": 20.0})
    path = raster_in_pieces(sphere, 3.0, 24.0, 8)
    assert len(path.pieces) == 8
    s = gcode_settings(layers=layers, offset_along=along)
    check_travels_clear(render(path, s), lambda x, y: dome_height(x, y, 20.0),
                        np.array([110, 110, 0]), 2.0)


#: Turns a cylinder's axis (local z) to world x, its default chart centre (a, 0, 0) to the top.
ALONG_X = [[0, 0, -1], [0, 1, 0], [1, 0, 0]]


def test_travels_clear_a_cylinder_lying_along_x():
    cyl = make_surface("cylinder", {"a": 15.0}, rotation=ALONG_X)  # y^2 + z^2 = 15^2
    path = raster_in_pieces(cyl, 2.0, 20.0, 6)
    assert cyl.chart_center[2] == pytest.approx(15.0)

    def height(x, y):
        return np.where(np.abs(y) <= 15, np.sqrt(np.maximum(225 - y ** 2, 0)), -np.inf)

    pts = path.points
    np.testing.assert_allclose(pts[:, 2], height(pts[:, 0], pts[:, 1]), atol=1e-9)
    check_travels_clear(render(path, gcode_settings()), height, np.array([110, 110, 0]), 2.0)


# --- layers and the fold rule ------------------------------------------------------------
def test_layers_along_the_normal_on_a_dome_are_spheres_of_growing_radius():
    s = gcode_settings(layers=4, offset_along="normal", overrides={"layer_height": 0.3})
    m = read(render(dome_path(breaks=(65,)), s))
    tips = m.end[m.printing] - [110, 110, 0]
    radius = np.split(np.linalg.norm(tips, axis=1) - R, 4)
    for k, dk in enumerate(radius):
        np.testing.assert_allclose(dk, 0.3 * (k + 1), atol=1e-3)


def bowl(radius=5.0):
    """A spiral at the bottom of a sphere seen from inside (its outward normals point down,
    the nozzle comes from above: the offsets go towards the centre)."""
    sphere = make_surface("sphere", {"R": radius}, chart_center=[0, 0, -radius],
                          center=[0, 0, radius])
    return map_pattern(sphere, make_pattern("spiral", {"alpha": 0.1}), (0, 4 * math.pi),
                       samples=80)


def test_inside_a_bowl_layers_go_towards_the_centre_until_they_fold():
    path = bowl(5.0)
    assert np.all(path.normals[:, 2] < 0)
    ok = gcode_settings(layers=10, offset_along="normal", overrides={"layer_height": 0.45})
    m = read(render(path, ok))
    tips = m.end[m.printing] - [110, 110, 5.0]
    radius = np.split(5.0 - np.linalg.norm(tips, axis=1), 10)
    for k, dk in enumerate(radius):
        np.testing.assert_allclose(dk, 0.45 * (k + 1), atol=1e-3)
    folds = gcode_settings(layers=12, offset_along="normal", overrides={"layer_height": 0.45})
    with pytest.raises(ParameterError, match=r"layer 12's offset 5.4 along the normal reaches"
                                             r" the surface's radius of curvature 5 at"):
        render(path, folds)
    # along +Z the offset surface is a translation: it never folds
    render(path, gcode_settings(layers=12, overrides={"layer_height": 0.45}))


def test_a_cylinder_seen_from_inside_folds_at_its_radius():
    trough = make_surface("cylinder", {"a": 2.0}, rotation=ALONG_X, chart_center=[0, 0, 0],
                          center=[0, 0, 2.0])
    path = map_pattern(trough, make_pattern("spiral", {"alpha": 0.05}), (0, 4 * math.pi),
                       samples=60)
    render(path, gcode_settings(layers=9, offset_along="normal"))  # up to 1.8 mm
    with pytest.raises(ParameterError, match="radius of curvature 2"):
        render(path, gcode_settings(layers=11, offset_along="normal"))  # 2.2 mm


# --- a triangulated surface --------------------------------------------------------------
def triangulated_dome(radius=20.0, half=12.0, n=13):
    uv, faces = grid((-half, half), (-half, half), n, n)
    z = np.sqrt(radius ** 2 - np.sum(uv ** 2, axis=1)) - 10.0
    xyz = np.column_stack([uv, z])
    return TriangulatedSurface(uv, xyz, faces, "none", "triangulated dome")


def test_a_triangulated_dome_prints_on_its_triangles_and_travels_clear():
    dome = triangulated_dome()
    path = raster_in_pieces(dome, 2.0, 18.0, 6)

    def height(x, y):  # the piecewise-linear surface above (x, y): its chart is u = x, v = y
        xy = np.column_stack([x, y])
        inside = dome.contains(xy)
        out = np.full(len(xy), -np.inf)
        out[inside] = dome.point(xy[inside])[:, 2]
        return out

    text = render(path, gcode_settings(layers=2))
    m = read(text)
    tips = m.end[m.printing] - [110, 110, 0]
    d = tips[:, 2] - height(tips[:, 0], tips[:, 1])
    for k, dk in enumerate(np.split(d, 2)):
        np.testing.assert_allclose(dk, 0.2 * (k + 1), atol=1e-3)
    check_travels_clear(text, height, np.array([110, 110, 0]), 2.0)
    with pytest.raises(ParameterError, match="not smooth"):
        render(path, gcode_settings(offset_along="normal"))
    render(path, gcode_settings(offset_along="normal", z_offset=0.0))  # no offset: no tear


def test_runs_follow_the_pieces_in_every_layer():
    path = dome_path(breaks=(30, 80))
    m = read(render(path, gcode_settings(layers=2)))
    assert [len(r) for r in runs(m)] == [29, 49, 49] * 2
