"""The software PNG renderer: encoding, z-buffer, colour maps, text, lines, speed."""

import struct
import time
import zlib

import numpy as np
import pytest

from meshmap.export.atomic import AtomicOutputs
from meshmap.preview import Figure, colormap, nice_ticks, text_mask, write_png

WHITE = (255, 255, 255)


def decode_png(data: bytes) -> np.ndarray:
    """A minimal decoder for the PNGs we write: checks every CRC, filter type 0 only."""
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    pos, chunks = 8, []
    while pos < len(data):
        (length,) = struct.unpack(">I", data[pos:pos + 4])
        kind, body = data[pos + 4:pos + 8], data[pos + 8:pos + 8 + length]
        (crc,) = struct.unpack(">I", data[pos + 8 + length:pos + 12 + length])
        assert crc == zlib.crc32(kind + body) & 0xFFFFFFFF, kind
        chunks.append((kind, body))
        pos += 12 + length
    assert pos == len(data)
    kinds = [k for k, _ in chunks]
    assert kinds[0] == b"IHDR" and kinds[-1] == b"IEND" and b"IDAT" in kinds
    w, h, depth, ctype, comp, filt, interlace = struct.unpack(">IIBBBBB", chunks[0][1])
    assert (depth, comp, filt, interlace) == (8, 0, 0, 0) and ctype in (2, 6)
    c = 3 if ctype == 2 else 4
    raw = zlib.decompress(b"".join(b for k, b in chunks if k == b"IDAT"))
    rows = np.frombuffer(raw, np.uint8).reshape(h, 1 + w * c)
    assert (rows[:, 0] == 0).all()
    return rows[:, 1:].reshape(h, w, c)


def top_view(width=200, height=160) -> Figure:
    return Figure(width, height, view=(-90.0, 90.0))    # looking down -z, +x right, +y up


# ------------------------------------------------------------------------------- PNG encoding

@pytest.mark.parametrize("channels", [3, 4])
def test_write_png_round_trip(rng, channels):
    img = rng.integers(0, 256, (17, 23, channels), dtype=np.uint8)
    data = write_png(img)
    w, h, _, ctype = struct.unpack(">IIBB", data[16:26])
    assert (w, h, ctype) == (23, 17, 2 if channels == 3 else 6)
    np.testing.assert_array_equal(decode_png(data), img)


def test_write_png_rejects_bad_arrays():
    with pytest.raises(ValueError):
        write_png(np.zeros((4, 4, 3)))                   # float, not uint8
    with pytest.raises(ValueError):
        write_png(np.zeros((4, 4), np.uint8))


def test_figure_png_decodes_to_its_size_and_background():
    png = Figure(120, 90).to_png()
    img = decode_png(png)
    assert img.shape == (90, 120, 3)
    assert (img == 255).all()
    black = decode_png(Figure(40, 30, background="black").to_png())
    assert (black == 0).all()


# ------------------------------------------------------------------------------- z-buffer

@pytest.mark.parametrize("near_first", [True, False])
def test_near_point_hides_far_one(near_first):
    frame = np.array([[-1.0, -1.0, 0.0], [1.0, 1.0, 0.0]])
    near = ([[0.0, 0.0, 1.0]], (1.0, 0.0, 0.0))
    far = ([[0.0, 0.0, -1.0]], (0.0, 0.0, 1.0))
    fig = top_view().points(frame, color=(0, 0, 0), size=0)
    for p, c in ([near, far] if near_first else [far, near]):
        fig.points(p, color=c, size=3)
    img = fig.render()
    assert tuple(img[80, 100]) == (255, 0, 0)
    assert not (np.all(img == (0, 0, 255), axis=2)).any()


def test_surface_occludes_points_behind_it():
    g = np.linspace(-1, 1, 120)
    x, y = np.meshgrid(g, g)
    plane = np.column_stack([x.ravel(), y.ravel(), np.zeros(x.size)])
    normals = np.tile([0.0, 0.0, 1.0], (len(plane), 1))
    fig = top_view().surface(plane, normals, color=(0.5, 0.5, 0.5))
    fig.points([[-0.5, 0.0, 0.3]], color=(1.0, 0.0, 0.0), size=3)      # in front
    fig.points([[0.5, 0.0, -0.3]], color=(1.0, 0.0, 0.0), size=3)      # behind: faint
    img = fig.render().astype(int)
    red = np.argwhere(np.all(img == (255, 0, 0), axis=2))
    assert len(red) and (red[:, 1] < 100).all()                        # the front point
    bare = img[40, 100]
    assert bare[0] == bare[1] < 255                                    # shaded grey surface
    right = img[:, 100:].reshape(-1, 3)
    ghost = right[np.argmax(right[:, 0] - right[:, 1])]
    assert bare[0] < ghost[0] < 255 and ghost[1] < bare[1]             # a faint red ghost


def test_surface_splats_close_up(rng):
    theta = rng.uniform(0, 2 * np.pi, 40_000)
    r = np.sqrt(rng.uniform(0, 1, theta.size))
    disk = np.column_stack([r * np.cos(theta), r * np.sin(theta), np.zeros_like(r)])
    img = top_view(300, 240).surface(disk, np.tile([0, 0, 1.0], (len(disk), 1))).render()
    inner = img[120 - 60:120 + 60, 150 - 60:150 + 60]
    assert not np.all(inner == 255, axis=2).any()                      # no pinholes


# ------------------------------------------------------------------------------- colour maps

def test_colormap_endpoints_and_clipping():
    np.testing.assert_allclose(colormap([0.0, 1.0]), [[0.267, 0.005, 0.329],
                                                      [0.993, 0.906, 0.144]], atol=2e-3)
    np.testing.assert_allclose(colormap([-5.0, 7.0], vmin=0, vmax=1), colormap([0.0, 1.0]))
    cw = colormap([-1.0, 0.0, 1.0], "coolwarm", -1.0, 1.0)
    assert cw[0, 2] > cw[0, 0] and cw[2, 0] > cw[2, 2]                 # blue to red
    assert np.ptp(cw[1]) < 1e-9                                        # grey middle
    np.testing.assert_allclose(colormap([np.nan]), [[0.6, 0.6, 0.6]])
    with pytest.raises(ValueError):
        colormap([0.5], "jet")


def test_points_colored_by_value_and_symmetric_diverging_range():
    pts = np.array([[-1.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    img = top_view().points(pts, values=[0.0, 1.0], size=3).render()
    row = img[80]
    lo, hi = (np.rint(colormap([0.0, 1.0]) * 255)).astype(int)
    assert {tuple(lo), tuple(hi)} <= {tuple(p) for p in row}
    # coolwarm with no limits: symmetric about zero, so 0 is the grey middle
    img = top_view().points(pts, values=[0.0, 2.0], cmap="coolwarm", size=3).render()
    left = img[80, :100][np.any(img[80, :100] != 255, axis=1)][0].astype(int)
    assert np.ptp(left) <= 1


def test_colorbar_and_ticks():
    ticks, labels = nice_ticks(0.0, 1.0)
    np.testing.assert_allclose(ticks, [0, 0.2, 0.4, 0.6, 0.8, 1.0])
    assert labels == ["0", "0.2", "0.4", "0.6", "0.8", "1.0"]
    assert nice_ticks(0.0, 3e-3)[1] == ["0", "5e-4", "1e-3", "1.5e-3", "2e-3", "2.5e-3", "3e-3"]
    assert nice_ticks(-12000, 12000)[1][0] == "-1e4"
    assert nice_ticks(2.0, 2.0)[0].tolist() == [2.0]
    img = Figure(320, 240).colorbar("residual [mm]", -1.0, 1.0, "coolwarm").render()
    right = img[:, 100:].reshape(-1, 3).astype(int)
    top, bottom = (np.rint(colormap([1.0, -1.0], "coolwarm", -1, 1) * 255)).astype(int)
    colors = {tuple(p) for p in right}
    assert tuple(top) in colors and tuple(bottom) in colors


# ------------------------------------------------------------------------------- text

def test_font_glyphs_are_distinct():
    chars = [chr(c) for c in range(33, 127)]
    masks = [text_mask(c, 1).tobytes() for c in chars]
    assert len(set(masks)) == len(chars)
    assert not text_mask(" ", 1).any()
    assert text_mask("Ab1", 2).shape == (18, 36)


def test_title_text_is_drawn():
    img = Figure(320, 240).title("fit: rms 1.2e-3 mm").render()
    band = img[:30]
    ink = np.any(band != 255, axis=2)
    assert ink.sum() > 200
    cols = np.flatnonzero(ink.any(axis=0))
    assert abs((cols[0] + cols[-1]) / 2 - 160) <= 2                    # centred
    assert (img[40:] == 255).all()


# ------------------------------------------------------------------------------- polylines

def test_polyline_pixels():
    line = np.array([[-1.0, 0.0, 0.0], [1.0, 0.0, 0.0], [np.nan] * 3, [1.0, 1.0, 0.0]])
    img = top_view().polyline(line, color=(0.0, 0.0, 1.0), width=2).render()
    blue = np.all(img == (0, 0, 255), axis=2)
    rows = np.flatnonzero(blue.any(axis=1))
    cols = np.flatnonzero(blue.any(axis=0))
    assert len(rows) <= 3 and cols[-1] - cols[0] > 100                 # a thin horizontal line
    assert blue[rows[0], cols[0]:cols[-1] + 1].all() or blue[rows[-1], cols[0]:cols[-1] + 1].all()


def test_legend_entries():
    fig = Figure(320, 240).polyline([[0, 0, 0], [1, 1, 0]], label="path")
    fig.points([[0, 1, 0]], label="start")
    img = fig.render()
    assert np.any(img[10:60, 10:120] != 255)


# ------------------------------------------------------------------------------- whole figures

def _sample_figure(rng) -> Figure:
    theta = rng.uniform(0, 2 * np.pi, 5000)
    phi = rng.uniform(0, 0.8, 5000)
    d = np.column_stack([np.sin(phi) * np.cos(theta), np.sin(phi) * np.sin(theta), np.cos(phi)])
    fig = Figure(320, 240)
    fig.surface(d, d)
    fig.points(d * 1.01, values=theta, label="theta")
    fig.polyline(d[:50])
    fig.title("determinism")
    return fig


def test_deterministic_bytes():
    a = _sample_figure(np.random.default_rng(3)).to_png()
    b = _sample_figure(np.random.default_rng(3)).to_png()
    assert a == b
    fig = _sample_figure(np.random.default_rng(3))
    assert fig.to_png() == fig.to_png() == a


def test_auto_view_is_oblique(rng):
    xy = rng.uniform(-1, 1, (20_000, 2)) * [3.0, 1.0]
    flat = np.column_stack([xy, np.zeros(len(xy))])
    covered = np.any(Figure(320, 240).points(flat, size=1).render() != 255, axis=2).mean()
    edge_on = np.any(Figure(320, 240, view=(90.0, 0.0)).points(flat, size=1).render() != 255,
                     axis=2).mean()
    assert covered > 0.2 and edge_on < 0.05


def test_rejects_bad_input():
    with pytest.raises(ValueError):
        Figure(320, 240).points(np.zeros((5, 2)))
    with pytest.raises(ValueError):
        Figure(320, 240).points(np.zeros((5, 3)), values=np.zeros(4))
    with pytest.raises(ValueError):
        Figure(320, 240).surface(np.zeros((5, 3)), np.zeros((4, 3)))


def test_200k_points_render_quickly(rng):
    pts = rng.normal(size=(200_000, 3)) * [30.0, 20.0, 3.0]
    fig = Figure().points(pts, values=pts[:, 2], label="z [mm]")
    fig.title("200k points")
    best = np.inf
    for _ in range(3):
        t = time.perf_counter()
        png = fig.to_png()
        best = min(best, time.perf_counter() - t)
    assert decode_png(png).shape == (720, 960, 3)
    assert best < 1.0, f"{best:.2f} s"


# ------------------------------------------------------------------------------- AtomicOutputs

def test_atomic_outputs_write_bytes_and_text(tmp_path):
    png = write_png(np.zeros((2, 2, 3), np.uint8))
    with AtomicOutputs() as out:
        out.add(tmp_path / "a.png", png)
        out.add(tmp_path / "a.csv", "x\n1\n")
    assert (tmp_path / "a.png").read_bytes() == png
    assert (tmp_path / "a.csv").read_text() == "x\n1\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.csv", "a.png"]
