"""SVG drawings as patterns, round-tripped through a plane: mapped onto ``plane`` with K the
identity, the path reproduces the drawing (in mm, y up) to the chord tolerance. The true
curves are computed here from the SVG rules (units, viewBox, transforms), not by svgelements.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from curve_distance import round_trip_error

from meshmap import make_surface
from meshmap.cli.main import main
from meshmap.errors import InputError
from meshmap.mapping import map_pattern
from meshmap.patterns import make_pattern

SVG = '<svg xmlns="http://www.w3.org/2000/svg" {attrs}>{body}</svg>'
PLANE = make_surface("plane", {})


def write(tmp_path, body: str, attrs: str = 'width="100mm" height="100mm" viewBox="0 0 100 100"',
          name: str = "d.svg"):
    path = tmp_path / name
    path.write_text(SVG.format(attrs=attrs, body=body))
    return path


def mapped(path, tol=0.01, samples=130, **kw):
    pattern = make_pattern(str(path), chord_tolerance=tol, **kw)
    return pattern, map_pattern(PLANE, pattern, samples=samples)


def rotation(deg: float) -> np.ndarray:
    a = math.radians(deg)
    return np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])


def ellipse(center, radius, n=100_001, linear=None, shift=(0.0, 0.0)):
    """Dense points of ``shift + linear (center + radius (cos t, sin t))``, closed."""
    t = np.linspace(0.0, 2 * math.pi, n)
    pts = np.asarray(center) + radius * np.stack([np.cos(t), np.sin(t)], -1)
    return pts @ (np.eye(2) if linear is None else linear).T + np.asarray(shift)


def cubic(p, n=100_001, linear=None, shift=(0.0, 0.0)):
    """Dense points of the cubic Bezier with control points ``p`` (4, 2), transformed."""
    t = np.linspace(0.0, 1.0, n)[:, None]
    p = np.asarray(p, dtype=np.float64)
    pts = ((1 - t) ** 3 * p[0] + 3 * (1 - t) ** 2 * t * p[1] + 3 * (1 - t) * t ** 2 * p[2]
           + t ** 3 * p[3])
    return pts @ (np.eye(2) if linear is None else linear).T + np.asarray(shift)


def page(user: np.ndarray, mm_per_unit: float, height_mm: float) -> np.ndarray:
    """User units (y down) -> meshmap's (u, v) in mm: scaled, y flipped about the page."""
    return np.stack([user[:, 0] * mm_per_unit, height_mm - user[:, 1] * mm_per_unit], -1)


@pytest.mark.parametrize("tol", [0.1, 0.01, 0.001])
def test_circle_round_trip_within_the_chord_tolerance(tmp_path, tol):
    path = write(tmp_path, '<circle cx="30" cy="40" r="20"/>')
    pattern, tp = mapped(path, tol)
    assert pattern.pieces == 1 and tp.breaks == ()
    np.testing.assert_allclose(tp.points[:, 2], 0.0, atol=0)
    center, r = np.array([30.0, 60.0]), 20.0  # y flipped: 100 - 40
    radial = np.abs(np.linalg.norm(tp.points[:, :2] - center, axis=1) - r)
    assert radial.max() <= tol  # every sample on the circle to the tolerance
    there, back = round_trip_error(tp.points[:, :2], ellipse(center, r))
    assert there <= tol and back <= tol
    # the tolerance is what sets the chords (not far finer): the polyline does come near it
    assert back > 0.25 * tol
    # the drawing's own points lie on the circle (to rounding)
    assert np.abs(np.linalg.norm(pattern.vertices - center, axis=1) - r).max() < 1e-12


def test_cubic_bezier_round_trip(tmp_path):
    ctrl = np.array([[10.0, 10.0], [20.0, 80.0], [70.0, -30.0], [90.0, 50.0]])
    path = write(tmp_path, '<path d="M 10 10 C 20 80 70 -30 90 50"/>')
    for tol in (0.05, 0.002):
        _, tp = mapped(path, tol)
        truth = page(cubic(ctrl), 1.0, 100.0)
        there, back = round_trip_error(tp.points[:, :2], truth)
        assert there <= tol and back <= tol
        np.testing.assert_allclose(tp.points[[0, -1], :2], truth[[0, -1]], rtol=0, atol=1e-12)


def test_quadratic_and_arc_segments(tmp_path):
    # Q and A (with its own rotation) against their definitions
    path = write(tmp_path, '<path d="M 10 50 Q 50 0 90 50"/>'
                           '<path d="M 20 80 A 30 10 0 0 1 80 80"/>')
    pattern, tp = mapped(path, 0.005)
    assert pattern.pieces == 2 and len(tp.breaks) == 1
    t = np.linspace(0, 1, 100_001)[:, None]
    quad = (1 - t) ** 2 * [10, 50] + 2 * (1 - t) * t * np.array([50, 0]) + t ** 2 * [90, 50]
    # the arc: from (20, 80) to (80, 80) on the ellipse rx 30, ry 10 centred at (50, 80),
    # sweep flag 1 (positive angles in SVG's y-down frame): over the top in y-down terms,
    # that is through y = 70
    a = np.linspace(math.pi, 2 * math.pi, 100_001)
    arc = np.stack([50 + 30 * np.cos(a), 80 + 10 * np.sin(a)], -1)
    assert arc[50_000, 1] == pytest.approx(70.0)
    for piece, truth in zip(tp.pieces, (quad, arc)):
        there, back = round_trip_error(tp.points[piece, :2], page(truth, 1.0, 100.0))
        assert there <= 0.005 and back <= 0.005


def test_nested_groups_with_transforms(tmp_path):
    body = ('<g transform="translate(120,90)">'
            '<g transform="rotate(30) scale(1.5,0.75)">'
            '<g transform="matrix(1,0.2,-0.3,1,10,-5)">'
            '<circle cx="10" cy="-5" r="25"/>'
            '<path d="M -30 20 C -10 60 20 -40 40 10"/>'
            '</g></g></g>')
    path = write(tmp_path, body, 'width="120mm" height="90mm" viewBox="0 0 240 180"')
    tol = 0.01
    pattern, tp = mapped(path, tol)
    assert pattern.pieces == 2 and len(tp.breaks) == 1
    # SVG matrix(a,b,c,d,e,f) is [[a, c, e], [b, d, f]]; rotate(t) is [[cos, -sin], [sin, cos]]
    m = np.array([[1.0, -0.3], [0.2, 1.0]])
    linear = rotation(30) @ np.diag([1.5, 0.75]) @ m
    shift = np.array([120.0, 90.0]) + rotation(30) @ np.diag([1.5, 0.75]) @ np.array([10.0, -5])
    circle = ellipse([10.0, -5.0], 25.0, linear=linear, shift=shift)
    curve = cubic([[-30, 20], [-10, 60], [20, -40], [40, 10]], linear=linear, shift=shift)
    for piece, truth in zip(tp.pieces, (circle, curve)):
        there, back = round_trip_error(tp.points[piece, :2], page(truth, 0.5, 90.0))
        assert there <= tol and back <= tol


def test_use_and_defs(tmp_path):
    # a circle defined once, drawn twice through <use> (x, y and a transform), not in <defs>
    body = ('<defs><circle id="c" cx="0" cy="0" r="4"/></defs>'
            '<use href="#c" x="20" y="30"/>'
            '<use href="#c" transform="translate(60,50) scale(2)"/>')
    path = write(tmp_path, body)
    tol = 0.01
    pattern, tp = mapped(path, tol)
    assert pattern.pieces == 2
    for piece, (center, r) in zip(tp.pieces, (([20.0, 70.0], 4.0), ([60.0, 50.0], 8.0))):
        there, back = round_trip_error(tp.points[piece, :2], ellipse(center, r))
        assert there <= tol and back <= tol


@pytest.mark.parametrize("width, mm", [
    ("50.8mm", 50.8), ("5.08cm", 50.8), ("2in", 50.8), ("144pt", 50.8), ("12pc", 50.8),
    ("192px", 50.8), ("192", 50.8)])
def test_units_and_viewbox(tmp_path, width, mm):
    # a 100 x 50 viewBox shown at the given width (and half of it as height)
    height = width.replace(width.rstrip("abcdefghijklmnopqrstuvwxyz"),
                           repr(float(width.rstrip("abcdefghijklmnopqrstuvwxyz")) / 2))
    path = write(tmp_path, '<path d="M 0 0 L 100 50 L 100 0"/>',
                 f'width="{width}" height="{height}" viewBox="0 0 100 50"')
    pattern, _ = mapped(path)
    k = mm / 100.0
    np.testing.assert_allclose(pattern.vertices, [[0.0, 50 * k], [100 * k, 0.0], [100 * k, 50 * k]],
                               rtol=1e-13, atol=1e-12)
    assert pattern.describe()["page_height"] == pytest.approx(mm / 2, rel=1e-13)


def test_user_units_without_a_size_are_css_pixels(tmp_path):
    path = write(tmp_path, '<line x1="0" y1="0" x2="96" y2="0"/>', 'viewBox="10 20 200 100"')
    pattern, _ = mapped(path)
    mm = 25.4 / 96
    # the viewBox's corner (10, 20) is the page's: the line starts 10 px left, 20 px above
    np.testing.assert_allclose(pattern.vertices, [[-10 * mm, 120 * mm], [86 * mm, 120 * mm]],
                               rtol=1e-13)


def test_viewbox_aspect_is_kept(tmp_path):
    # preserveAspectRatio's default (xMidYMid meet): a square viewBox on a 100 x 50 mm page
    # is scaled by 0.5 and centred across
    path = write(tmp_path, '<path d="M 0 0 L 100 100"/>',
                 'width="100mm" height="50mm" viewBox="0 0 100 100"')
    pattern, _ = mapped(path)
    np.testing.assert_allclose(pattern.vertices, [[25.0, 50.0], [75.0, 0.0]], atol=1e-12)


def test_y_is_flipped_to_a_right_handed_frame(tmp_path):
    # right then up on the screen (y down in SVG): right then up in (u, v)
    path = write(tmp_path, '<path d="M 10 90 L 20 90 L 20 80"/>')
    pattern, _ = mapped(path)
    d1, d2 = np.diff(pattern.vertices, axis=0)
    assert d1[0] > 0 and d2[1] > 0 and d1[0] * d2[1] - d1[1] * d2[0] > 0  # a left turn


def test_shapes_and_several_paths_are_pieces(tmp_path):
    body = ('<rect x="10" y="10" width="30" height="20"/>'
            '<rect x="50" y="10" width="30" height="20" rx="5"/>'
            '<line x1="10" y1="50" x2="40" y2="60"/>'
            '<polyline points="50,50 60,60 70,50"/>'
            '<polygon points="10,70 30,70 20,90"/>'
            '<ellipse cx="70" cy="80" rx="15" ry="8"/>'
            '<path d="M 85 40 L 95 40 M 85 45 L 95 45"/>')
    path = write(tmp_path, body)
    tol = 0.01
    pattern, tp = mapped(path, tol)
    assert pattern.pieces == 8 and len(tp.breaks) == 7
    v = lambda pts: np.array([[x, 100.0 - y] for x, y in pts])
    pieces = [tp.points[p, :2] for p in tp.pieces]
    # straight shapes: their corners exactly, every sample on their sides
    for got, corners in ((pieces[0], v([(10, 10), (40, 10), (40, 30), (10, 30), (10, 10)])),
                         (pieces[2], v([(10, 50), (40, 60)])),
                         (pieces[3], v([(50, 50), (60, 60), (70, 50)])),
                         (pieces[4], v([(10, 70), (30, 70), (20, 90), (10, 70)])),
                         (pieces[6], v([(85, 40), (95, 40)])),
                         (pieces[7], v([(85, 45), (95, 45)]))):
        assert all(np.any(np.all(np.abs(got - c) < 1e-12, axis=1)) for c in corners)
        there, back = round_trip_error(got, np.concatenate([
            np.linspace(a, b, 20001) for a, b in zip(corners[:-1], corners[1:])]))
        assert there < 1e-12 and back < 1e-12
    # the rounded rectangle: distance rx from its inner rectangle
    lo, hi = np.array([55.0, 100 - 25.0]), np.array([75.0, 100 - 15.0])
    outside = np.linalg.norm(pieces[1] - np.clip(pieces[1], lo, hi), axis=1)
    assert np.abs(outside - 5.0).max() <= tol
    there, back = round_trip_error(pieces[5], ellipse([0.0, 0.0], 1.0, linear=np.diag([15, 8]),
                                                      shift=[70.0, 20.0]))
    assert there <= tol and back <= tol


def test_text_is_ignored_with_a_warning_and_hidden_shapes_are_not_drawn(tmp_path):
    path = write(tmp_path, '<text x="5" y="5">label</text><circle cx="50" cy="50" r="5"'
                           ' style="display:none"/><g display="none"><rect width="9"'
                           ' height="9"/></g><line x1="0" y1="0" x2="10" y2="0"/>')
    with pytest.warns(UserWarning, match="1 text element ignored"):
        pattern = make_pattern(str(path))
    assert pattern.pieces == 1 and len(pattern.vertices) == 2


def test_design_origin_center(tmp_path):
    path = write(tmp_path, '<rect x="10" y="20" width="30" height="10"/>')
    pattern, _ = mapped(path, origin="center")
    np.testing.assert_allclose(pattern.vertices.min(axis=0), [-15.0, -5.0], atol=1e-12)
    np.testing.assert_allclose(pattern.vertices.max(axis=0), [15.0, 5.0], atol=1e-12)
    assert pattern.describe()["shift"] == pytest.approx([-25.0, -75.0])


def test_the_bundled_leaf():
    from pathlib import Path

    leaf = Path(__file__).resolve().parent.parent / "data" / "patterns" / "leaf.svg"
    pattern = make_pattern(str(leaf))
    # outline, midrib, stalk, six veins (three of them mirrored by scale(1,-1)), the drop
    assert pattern.pieces == 10
    assert pattern.describe()["page_height"] == pytest.approx(30.0, rel=1e-13)
    cut = np.searchsorted(pattern._cum, np.r_[pattern.starts, pattern.ends])
    pieces = [pattern.vertices[a:b + 1] for a, b in zip(cut[:10], cut[10:])]
    np.testing.assert_allclose(pieces[1][:, 1], 15.0, atol=1e-12)  # the midrib, y = 30 of 60
    for drawn, mirrored in zip(pieces[3:6], pieces[6:9]):  # mirrored about the midrib
        np.testing.assert_allclose(mirrored, drawn * [1, -1] + [0, 30.0], atol=1e-12)


def test_bad_svg_files(tmp_path):
    for text, needle in (("not xml", "cannot be read as an SVG"),
                         ("<html><body/></html>", "root element is not <svg>"),
                         (SVG.format(attrs="", body=""), "no paths to draw"),
                         (SVG.format(attrs="", body='<path d="M 1 1"/>'), "no paths to draw"),
                         (SVG.format(attrs='width="40Q" height="40Q"', body='<path d="M 0 0 L'
                                     ' 1 1"/>'), "Q \\(quarter"),
                         (SVG.format(attrs='width="4em" height="4em" viewBox="0 0 9 9"',
                                     body='<path d="M 0 0 L 1 1"/>'), "cannot be read")):
        p = tmp_path / "bad.svg"
        p.write_text(text)
        with pytest.raises(InputError, match=needle):
            make_pattern(str(p))
    big = write(tmp_path, '<circle cx="0" cy="0" r="1e9"/>', "")
    with pytest.raises(InputError, match="over|more than"):
        make_pattern(str(big), chord_tolerance=1e-6)


def test_cli_map_and_place_take_an_svg(tmp_path, capsys):
    svg = write(tmp_path, '<circle cx="20" cy="50" r="8"/><rect x="50" y="40" width="20"'
                          ' height="20"/>')
    out = tmp_path / "path.csv"
    code = main(["map", "--surface", "sphere", "--param", "R=38.1", "--pattern", str(svg),
                 "--design-origin", "center", "--chord-tolerance", "0.02", "--csv", str(out)])
    text, err = capsys.readouterr()
    assert code == 0, err
    assert "svg drawing" in text and "pieces      2" in text
    header = out.read_text().splitlines()[0].split(",")
    table = np.loadtxt(out, delimiter=",", skiprows=1)
    assert header[-1] == "piece" and set(table[:, -1]) == {0.0, 1.0}
    np.testing.assert_allclose(np.linalg.norm(table[:, :3], axis=1), 38.1, rtol=1e-12)
    # place it through two points of the drawn pieces (made with a known K)
    sphere = make_surface("sphere", {"R": 38.1})
    pattern = make_pattern(str(svg), origin="center", chord_tolerance=0.02)
    k = 0.5 * rotation(20)
    wps = sphere.point(pattern.vertices[[3, len(pattern.vertices) - 2]] @ k.T + [2.0, 1.0])
    rows = [",".join(f"{c:.17g}" for c in w) for w in wps]
    (tmp_path / "w.csv").write_text("x,y,z\n" + "\n".join(rows) + "\n")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        code = main(["place", "--surface", "sphere", "--param", "R=38.1", "--pattern", str(svg),
                     "--design-origin", "center", "--chord-tolerance", "0.02",
                     "--waypoints", str(tmp_path / "w.csv"), "--transform", "similarity",
                     "--starts", "8",
                     "--json"])
    text, err = capsys.readouterr()
    assert code == 0, err
    import json

    r = json.loads(text)
    assert r["placement"]["verdict"] == "feasible" and r["pieces"] == 2
