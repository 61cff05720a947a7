"""Pictures: the depth-sorted 3D scene (meshmap.plot3d) and the path PNG (meshmap.export.png).

The PNGs are decoded by Pillow (through matplotlib.image), and what they must show is known
by construction: which overlay lies behind the surface, where the collision ranges are.
"""

from __future__ import annotations

import io
import math
import os
import subprocess
import sys

import numpy as np
import pytest

from meshmap import make_pattern, make_surface, map_pattern
from meshmap.export import png
from meshmap.plot3d import Scene, new_figure, view_toward

BLUE, ORANGE = np.array([0.0, 0.2, 1.0]), np.array([1.0, 0.55, 0.0])


def decode(data: bytes) -> np.ndarray:
    from matplotlib.image import imread

    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    return imread(io.BytesIO(data), format="png")[..., :3]


def canvas(scene: Scene, size=(480, 400)) -> np.ndarray:
    fig = new_figure(*size)
    scene.draw(fig.add_subplot(projection="3d"))
    fig.canvas.draw()
    return np.asarray(fig.canvas.buffer_rgba())[..., :3] / 255.0


def near(img: np.ndarray, colour, tol: float = 0.2) -> np.ndarray:
    return np.linalg.norm(img - np.asarray(colour), axis=-1) < tol


def inside(mask: np.ndarray, k: int = 3) -> np.ndarray:
    """The mask shrunk by ``k`` pixels: the surface away from its outline, where a line
    going round behind it may still show by half its width."""
    out = mask.copy()
    for dy in range(-k, k + 1):
        for dx in range(-k, k + 1):
            out &= np.roll(mask, (dy, dx), axis=(0, 1))
    return out


def red(img: np.ndarray) -> np.ndarray:
    return (img[..., 0] > 0.7) & (img[..., 1] < 0.3) & (img[..., 2] < 0.3)


def grid_faces(rows: int, cols: int) -> np.ndarray:
    index = np.arange(rows * cols).reshape(rows, cols)
    a, b = index[:-1, :-1].ravel(), index[:-1, 1:].ravel()
    c, d = index[1:, 1:].ravel(), index[1:, :-1].ravel()
    return np.concatenate([np.column_stack([a, b, c]), np.column_stack([a, c, d])])


def spiral_on_sphere(samples: int = 130):
    return map_pattern(make_surface("sphere", {"R": 38.1}), make_pattern("spiral"),
                       (0, 6 * math.pi), samples=samples)


def path_on(surface, samples: int = 80):
    """A toolpath on any surface straight from the contract (``evaluate``): a small spiral
    of flat coordinates (mapping it would sample by arc length, slow on a triangulated
    surface)."""
    from meshmap.distortion import distortion
    from meshmap.toolpath import Toolpath, unit_tangents

    t = np.linspace(0, 4 * np.pi, samples)
    r = 0.02 * surface.size * t
    uv = np.column_stack([r * np.cos(t), r * np.sin(t)])
    points, normals, jac = surface.evaluate(uv)
    return Toolpath(surface=surface, parameter_name="theta", parameter=t, uv=uv,
                    points=points, normals=normals,
                    tangents=unit_tangents(np.gradient(points, t, axis=0), points),
                    distortion=distortion(jac, points, uv), name="small spiral")


# ------------------------------------------------------------------------- the 3D scene

def test_a_plane_hides_the_line_below_it_and_not_the_one_above():
    g = np.linspace(-1, 1, 41)
    x, y = np.meshgrid(g, g)
    plane = np.column_stack([x.ravel(), y.ravel(), np.zeros(x.size)])
    line = np.column_stack([np.linspace(-0.8, 0.8, 50), np.zeros(50), np.zeros(50)])
    for below in (False, True):
        scene = Scene(azimuth=-60.0, elevation=40.0)
        scene.mesh(plane, grid_faces(41, 41), (0.8, 0.8, 0.8))
        scene.polyline(line + [0, 0.4, 0.3], ORANGE, width=3)         # above, seen
        scene.polyline(line + [0, -0.4, -0.3], BLUE, width=3)         # below, hidden
        img = canvas(scene)
        assert near(img, ORANGE).sum() > 100
        assert near(img, BLUE).sum() == 0


def test_a_cylinder_hides_the_back_of_a_helix_round_it():
    s = np.linspace(0, 1, 1500)
    helix = np.column_stack([5 * np.cos(4 * np.pi * s), 5 * np.sin(4 * np.pi * s), 16 * s - 8])
    scene = Scene(azimuth=30.0, elevation=20.0)
    behind = helix[:, :2] @ scene.eye[:2] < 0
    colours = np.where((behind[:-1] | behind[1:])[:, None], BLUE, ORANGE)
    tu, tz = np.meshgrid(np.linspace(0, 2 * np.pi, 120), np.linspace(-9, 9, 40))
    band = np.stack([5 * np.cos(tu), 5 * np.sin(tu), tz], axis=-1).reshape(-1, 3)
    alone = Scene(azimuth=30.0, elevation=20.0)
    alone.polyline(helix, colours, width=2.5)
    bare = canvas(alone)
    plain = Scene(azimuth=30.0, elevation=20.0)
    plain.mesh(band, grid_faces(40, 120), (0.8, 0.8, 0.84))
    plain.polyline(helix, (1.0, 1.0, 1.0, 0.0))                           # the same extent
    over = inside(np.max(canvas(plain), axis=-1) < 0.9)                   # the cylinder
    scene.mesh(band, grid_faces(40, 120), (0.8, 0.8, 0.84))
    scene.polyline(helix, colours, width=2.5)
    img = canvas(scene)
    assert near(bare, BLUE).sum() > 300 and (near(bare, BLUE) & over).sum() > 300
    assert (near(img, BLUE) & over).sum() == 0                            # the back: hidden
    assert near(img, BLUE).sum() < 40                                     # but at the outline
    assert near(img, ORANGE).sum() > 0.8 * near(bare, ORANGE).sum()       # the front: seen


@pytest.mark.parametrize("width", [2.0, 6.0])
def test_a_line_is_as_wide_as_asked_in_pixels(width):
    scene = Scene(azimuth=-90.0, elevation=90.0)                         # x right, y up
    scene.polyline([[-1.0, 0.0, 0.0], [1.0, 0.0, 0.0]], BLUE, width=width)
    scene.dots([[-1.0, -1.0, 0.0], [1.0, 1.0, 0.0]], ORANGE, size=1.0)   # the frame
    img = canvas(scene)
    cols = np.flatnonzero(near(img, BLUE).any(axis=0))
    column = near(img, BLUE)[:, cols[len(cols) // 2]]
    assert width - 1 <= column.sum() <= width + 1.5


def test_dots_hidden_by_a_sphere_do_not_show():
    u, v = np.meshgrid(np.linspace(0, 2 * np.pi, 90), np.linspace(0, np.pi, 45))
    ball = np.stack([np.cos(u) * np.sin(v), np.sin(u) * np.sin(v), np.cos(v)], axis=-1)
    scene = Scene(azimuth=0.0, elevation=0.0)                            # from +x
    scene.mesh(ball.reshape(-1, 3), grid_faces(45, 90), (0.8, 0.8, 0.8))
    scene.dots([[1.0, 0.0, 0.0], [1.0, 0.3, 0.3]], ORANGE, size=8)       # facing the viewer
    scene.dots([[-1.0, 0.0, 0.0], [-0.9, 0.3, -0.2]], BLUE, size=8)      # behind the ball
    img = canvas(scene)
    assert near(img, ORANGE).sum() > 60
    assert near(img, BLUE).sum() == 0


def test_the_view_faces_the_surface_with_z_up():
    assert view_toward(np.tile([0.0, 0.0, 1.0], (5, 1))) == (-60.0, 55.0)
    assert view_toward(np.tile([0.0, 0.0, -1.0], (5, 1))) == (-60.0, 55.0)
    azimuth, elevation = view_toward(np.tile([0.0, 1.0, 0.0], (5, 1)))
    assert azimuth == pytest.approx(60.0) and elevation == 20.0
    # facing down and out: seen from the other side, above
    azimuth, elevation = view_toward([[1.0, 0.0, -1.0]])
    assert azimuth == pytest.approx(150.0) and elevation == pytest.approx(45.0)
    # weights: the large face decides
    assert view_toward([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0]], weights=[1.0, 9.0])[1] == 20.0


# ------------------------------------------------------------------------- the path PNG

def test_the_path_png_renders_headless_at_its_size_and_is_not_blank():
    img = decode(png.render(spiral_on_sphere()))
    assert img.shape == (png.SIZE[1], png.SIZE[0], 3)
    assert img.std() > 0.05
    assert not red(img).any()                       # no collisions, no red


def test_collision_ranges_are_drawn_red():
    path = spiral_on_sphere()
    t = path.parameter
    clearance = {"nozzle_half_angle_deg": 30.0, "nozzle_length": 20.0, "violations": 22,
                 "worst_tilt_deg": 65.0, "local": 21, "global": 1,
                 "ranges": [{"start": float(t[90]), "end": float(t[110]), "kind": "local",
                             "samples": 21},
                            {"start": float(t[40]), "end": float(t[40]), "kind": "global",
                             "samples": 1}]}
    img = decode(png.render(path.with_report(clearance=clearance)))
    h, w = img.shape[:2]
    top = red(img[: int(0.55 * h)])
    assert top[:, : w // 2].sum() > 200             # on the surface, in 3D
    assert top[:, w // 2:].sum() > 200              # in the planar pattern
    bottom = img[int(0.6 * h):]                     # the ranges shaded along the parameter
    pink = (bottom[..., 0] > 0.9) & (bottom[..., 1] < 0.85) & (bottom[..., 2] < 0.85)
    assert pink.sum() > 1000


def test_the_panels_show_the_placement_its_way_points_and_bounds():
    from meshmap import place
    from meshmap.placement import parse_bound

    surface = make_surface("sphere", {"R": 38.1})
    spiral = make_pattern("spiral")
    aim = map_pattern(surface, spiral, (0, 6 * math.pi), samples=7).points[[2, 5]]
    placement = place(spiral, surface, waypoints=aim, bounds=[parse_bound("z=32.7:")],
                      theta_range=(0, 6 * math.pi), bounds_mode="inside")
    path = placement.toolpath
    fig = png.figure(path)
    planar, coords = fig.axes[1], fig.axes[2]
    lines = {line.get_label(): line for line in planar.get_lines()}
    # the pattern before K, and the path after it: K applied to the pattern
    design = np.column_stack(lines["r_cp(θ), before K"].get_data())
    np.testing.assert_allclose(design, path.pattern(path.parameter), atol=1e-12)
    flat = path.K @ np.vstack([path.pattern(path.parameter).T, np.ones(len(path))])
    after = np.column_stack(lines["after K: (u, v)"].get_data())
    np.testing.assert_allclose(after, flat[:2].T, atol=1e-9)
    # the way points where the continuous path is at their theta
    theta = [w["theta"] for w in placement.waypoints]
    np.testing.assert_allclose(np.column_stack(lines["way points"].get_data()),
                               path.curve.flat(theta), atol=1e-9)
    # x, y, z against theta; the bound a dashed line at its target, a diamond at the extreme
    z = coords.get_lines()[2]
    np.testing.assert_allclose(z.get_xdata(), path.parameter)
    np.testing.assert_allclose(z.get_ydata(), path.points[:, 2])
    dashed = [line for line in coords.get_lines() if line.get_linestyle() == "--"]
    assert [line.get_ydata()[0] for line in dashed] == [32.7]
    (bound,) = placement.bounds
    diamonds = [line for line in coords.get_lines() if line.get_marker() == "D"]
    assert [(d.get_xdata()[0], d.get_ydata()[0]) for d in diamonds] == \
        [(bound["theta"], bound["achieved"])]
    assert decode(png.render(path)).std() > 0.05


def test_pieces_are_separate_lines():
    path = spiral_on_sphere(60).resampled(spiral_on_sphere(60).parameter, breaks=(20, 41))
    fig = png.figure(path)
    planar = fig.axes[1].get_lines()[0]
    x = np.asarray(planar.get_xdata(), dtype=float)
    assert np.isnan(x).sum() == 2 and len(x) == len(path) + 2
    np.testing.assert_allclose(x[~np.isnan(x)], path.uv[:, 0])
    assert np.flatnonzero(np.isnan(x)).tolist() == [20, 42]


def test_a_long_path_is_thinned_keeping_the_ends_of_its_pieces():
    path = spiral_on_sphere()
    path = path.resampled(np.linspace(path.parameter[0], path.parameter[-1], 50_000),
                          breaks=(12_345,))
    idx, drawn = png.drawn_samples(path)
    assert len(idx) <= png.MAX_DRAWN + 4
    assert {0, 12_344, 12_345, len(path) - 1} <= set(idx.tolist())
    assert (~drawn).sum() == 1 and idx[np.flatnonzero(~drawn)[0] + 1] == 12_345


def test_the_picture_of_a_path_on_a_triangulated_surface():
    from triangulated import triangulated_cylinder

    from meshmap.export.layers import SceneSettings

    path = path_on(triangulated_cylinder())
    assert decode(png.render(path, SceneSettings(resolution=30))).std() > 0.05


def test_pictures_need_no_display_and_leave_pyplot_alone():
    code = ("import math, sys; from meshmap import make_pattern, make_surface, map_pattern;"
            "from meshmap.export import png;"
            "p = map_pattern(make_surface('plane', {}), make_pattern('spiral'), (0, 2*math.pi));"
            "data = png.render(p); assert data[:4] == b'\\x89PNG';"
            "assert 'matplotlib.pyplot' not in sys.modules; print('ok')")
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY",
                                                              "MPLBACKEND")}
    done = subprocess.run([sys.executable, "-c", code], check=False, capture_output=True,
                          text=True, env=env, timeout=120)
    assert done.returncode == 0 and done.stdout.strip() == "ok", done.stderr
