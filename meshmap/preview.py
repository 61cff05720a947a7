"""PNG previews without a plotting library: a small orthographic software renderer.

A :class:`Figure` collects layers -- a shaded surface (dense samples with normals), point clouds
coloured by value, polylines -- plus a title and colour bars, and :meth:`Figure.to_png` renders
them with numpy alone and encodes the result with :func:`write_png` (``zlib`` + ``struct``).

Rendering is splatting: every sample becomes a small disk of pixels, and a z-buffer keeps the
nearest. The surface is resolved first; points and polylines are then drawn over it, and where
they lie behind it (beyond a small tolerance) they show only faintly. Text uses a built-in
5x8 bitmap font. The output is deterministic: the same calls give the same bytes.

Examples
--------
>>> import numpy as np
>>> t = np.linspace(0, 1, 50)
>>> u, v = np.meshgrid(t, t)
>>> samples = np.stack([u.ravel(), v.ravel(), 0.2 * u.ravel() ** 2], axis=1)
>>> normals = np.tile([0.0, 0.0, 1.0], (len(samples), 1))
>>> fig = Figure(320, 240)
>>> _ = fig.surface(samples, normals)
>>> _ = fig.points(samples[::7] + [0, 0, 0.01], values=samples[::7, 2], label="height")
>>> _ = fig.title("a patch")
>>> fig.to_png()[1:4]
b'PNG'
"""

from __future__ import annotations

import struct
import zlib
from dataclasses import dataclass

import numpy as np

__all__ = ["Figure", "write_png", "colormap"]

Color = tuple[float, float, float]

# --------------------------------------------------------------------------------------------
# Font: 5x8 glyphs for ASCII 32..126, five column bytes each (bit 0 = top row, row 6 is the
# baseline, row 7 holds descenders), eight glyphs a line.
_FONT_HEX = (
    #           !          "          #          $          %          &          '
    "0000000000 00005f0000 0007000700 147f147f14 242a7f2a12 2313086462 3649552250 0005030000"
    #(          )          *          +          ,          -          .          /
    "001c224100 0041221c00 082a1c2a08 08083e0808 0050300000 0808080808 0060600000 2010080402"
    #0          1          2          3          4          5          6          7
    "3e5149453e 00427f4000 4261514946 2141454b31 1814127f10 2745454539 3c4a494930 0171090503"
    #8          9          :          ;          <          =          >          ?
    "3649494936 064949291e 0036360000 0056360000 0008142241 1414141414 4122140800 0201510906"
    #@          A          B          C          D          E          F          G
    "324979413e 7e1111117e 7f49494936 3e41414122 7f4141221c 7f49494941 7f09090101 3e41415132"
    #H          I          J          K          L          M          N          O
    "7f0808087f 00417f4100 2040413f01 7f08142241 7f40404040 7f0204027f 7f0408107f 3e4141413e"
    #P          Q          R          S          T          U          V          W
    "7f09090906 3e4151215e 7f09192946 4649494931 01017f0101 3f4040403f 1f2040201f 7f2018207f"
    #X          Y          Z          [          \          ]          ^          _
    "6314081463 0304780403 6151494543 00007f4141 0204081020 41417f0000 0402010204 4040404040"
    #`          a          b          c          d          e          f          g
    "0001020400 2054545478 7f48444438 3844444420 384444487f 3854545418 087e090102 18a4a4a47c"
    #h          i          j          k          l          m          n          o
    "7f08040478 00447d4000 4080807d00 007f102844 00417f4000 7c04180478 7c08040478 3844444438"
    #p          q          r          s          t          u          v          w
    "fc24242418 18242424fc 7c08040408 4854545420 043f444020 3c4040207c 1c2040201c 3c4030403c"
    #x          y          z          {          |          }          ~
    "4428102844 1ca0a0a07c 4464544c44 0008364100 00007f0000 0041360800 0804081008"
)
_GLYPHS = (
    (np.frombuffer(bytes.fromhex(_FONT_HEX.replace(" ", "")), np.uint8).reshape(-1, 5)[:, :, None]
     >> np.arange(8, dtype=np.uint8)) & 1
).transpose(0, 2, 1).astype(bool)                                  # (95, 8 rows, 5 columns)
_SUBSTITUTE = {"µ": "u", "μ": "u", "°": "deg", "±": "+/-", "−": "-", "–": "-", "×": "x"}

# --------------------------------------------------------------------------------------------
# Colour maps: anchors at evenly spaced positions, interpolated linearly in RGB.
_CMAPS = {
    "viridis": np.array([
        [0.267, 0.005, 0.329], [0.283, 0.141, 0.458], [0.230, 0.322, 0.546],
        [0.173, 0.449, 0.558], [0.128, 0.567, 0.551], [0.158, 0.684, 0.502],
        [0.369, 0.789, 0.383], [0.678, 0.864, 0.190], [0.993, 0.906, 0.144]]),
    "coolwarm": np.array([
        [0.230, 0.299, 0.754], [0.384, 0.510, 0.917], [0.552, 0.690, 0.996],
        [0.722, 0.818, 0.980], [0.865, 0.865, 0.865], [0.969, 0.762, 0.667],
        [0.958, 0.604, 0.484], [0.877, 0.395, 0.312], [0.706, 0.016, 0.150]]),
}
_DIVERGING = {"coolwarm"}

_INK: Color = (0.13, 0.13, 0.15)
_NAN_COLOR: Color = (0.6, 0.6, 0.6)
_GHOST = 0.22          # opacity of overlay pixels that lie behind the surface
_SCALE = 2             # text magnification


def colormap(values, cmap: str = "viridis", vmin: float = 0.0, vmax: float = 1.0) -> np.ndarray:
    """RGB colours in ``[0, 1]`` for ``values`` mapped linearly from ``[vmin, vmax]``.

    Parameters
    ----------
    values : array_like
        Any shape; values outside the range are clipped, NaN maps to grey.
    cmap : {"viridis", "coolwarm"}
        Sequential or diverging colour map.
    vmin, vmax : float
        The values mapped to the two ends of the map.

    Returns
    -------
    numpy.ndarray
        ``values.shape + (3,)`` floats.
    """
    if cmap not in _CMAPS:
        raise ValueError(f"unknown colour map {cmap!r}; choose from {sorted(_CMAPS)}")
    anchors = _CMAPS[cmap]
    v = np.asarray(values, dtype=np.float64)
    span = vmax - vmin
    t = (v - vmin) / span if span > 0 else np.full_like(v, 0.5)
    t = np.clip(np.nan_to_num(t, nan=0.0), 0.0, 1.0) * (len(anchors) - 1)
    i = np.minimum(t.astype(np.intp), len(anchors) - 2)
    f = (t - i)[..., None]
    rgb = anchors[i] * (1.0 - f) + anchors[i + 1] * f
    rgb[np.isnan(v)] = _NAN_COLOR
    return rgb


def write_png(rgb: np.ndarray) -> bytes:
    """Encode an image as PNG bytes (8-bit RGB, or RGBA for four channels).

    Parameters
    ----------
    rgb : numpy.ndarray
        ``(H, W, 3)`` or ``(H, W, 4)`` array of ``uint8``.

    Returns
    -------
    bytes
        A complete PNG file: signature, ``IHDR``, one ``IDAT`` (filter type 0 on every row,
        zlib level 6) and ``IEND``, each chunk with its CRC.
    """
    img = np.ascontiguousarray(rgb)
    if img.dtype != np.uint8 or img.ndim != 3 or img.shape[2] not in (3, 4):
        raise ValueError(f"expected an (H, W, 3|4) uint8 array, got {img.dtype} {img.shape}")
    h, w, c = img.shape
    rows = np.concatenate([np.zeros((h, 1), np.uint8), img.reshape(h, w * c)], axis=1)

    def chunk(kind: bytes, data: bytes) -> bytes:
        return (struct.pack(">I", len(data)) + kind + data
                + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF))

    ihdr = struct.pack(">IIBBBBB", w, h, 8, 2 if c == 3 else 6, 0, 0, 0)
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr)
            + chunk(b"IDAT", zlib.compress(rows.tobytes(), 6)) + chunk(b"IEND", b""))


# --------------------------------------------------------------------------------------------
# Text

def _clean_text(text: str) -> str:
    for a, b in _SUBSTITUTE.items():
        text = text.replace(a, b)
    return "".join(c if 32 <= ord(c) <= 126 else "?" for c in text)


def text_mask(text: str, scale: int = _SCALE) -> np.ndarray:
    """Boolean ``(9*scale, 6*len(text)*scale)`` bitmap of one line of text (5x8 font)."""
    codes = np.frombuffer(_clean_text(text).encode("ascii"), np.uint8).astype(np.intp) - 32
    cells = np.zeros((len(codes), 9, 6), bool)
    cells[:, :8, :5] = _GLYPHS[codes]
    line = cells.transpose(1, 0, 2).reshape(9, -1)
    return np.repeat(np.repeat(line, scale, axis=0), scale, axis=1)


def _draw_text(img: np.ndarray, text: str, x: float, y: float, color: Color = _INK,
               align: str = "left", scale: int = _SCALE) -> None:
    """Paint ``text`` with its top at row ``y``; ``x`` is its left, centre or right edge."""
    mask = text_mask(text, scale)[:, : -scale or None]             # drop the trailing gap
    h, w = mask.shape
    x0 = int(round(x - {"left": 0, "center": w / 2, "right": w}[align]))
    y0 = int(round(y))
    ys, xs = np.nonzero(mask)
    ys, xs = ys + y0, xs + x0
    ok = (ys >= 0) & (ys < img.shape[0]) & (xs >= 0) & (xs < img.shape[1])
    img[ys[ok], xs[ok]] = color


def _text_width(text: str, scale: int = _SCALE) -> int:
    return max(6 * len(_clean_text(text)) - 1, 0) * scale


# --------------------------------------------------------------------------------------------
# Ticks

def nice_ticks(vmin: float, vmax: float, n: int = 6) -> tuple[np.ndarray, list[str]]:
    """About ``n`` round tick values in ``[vmin, vmax]`` (steps 1, 2, 5 x 10^k) and labels."""
    if not (np.isfinite(vmin) and np.isfinite(vmax)) or vmax <= vmin:
        return np.array([vmin]), [_format_tick(vmin, abs(vmin) or 1.0)]
    mag = 10.0 ** np.floor(np.log10((vmax - vmin) / n))
    steps = np.array([1.0, 2.0, 5.0, 10.0, 20.0, 50.0]) * mag
    counts = np.floor(vmax / steps + 1e-9) - np.ceil(vmin / steps - 1e-9) + 1
    step = steps[np.argmin(np.abs(counts - n) - steps * 1e-12 / mag)]   # ties: larger step
    k = np.arange(np.ceil(vmin / step - 1e-9), np.floor(vmax / step + 1e-9) + 1)
    ticks = k * step
    return ticks, [_format_tick(t, step) for t in ticks]


def _format_tick(v: float, step: float) -> str:
    """Short label: fixed notation for moderate numbers, ``1.5e-3`` style otherwise."""
    if v == 0 or abs(v) < step * 1e-6:
        return "0"
    big = max(abs(v), step)
    if 1e-2 <= big < 1e4:
        decimals = max(0, -int(np.floor(np.log10(step) + 1e-9)))
        return f"{v:.{decimals}f}"
    digits = max(0, int(np.floor(np.log10(abs(v)) + 1e-9)) - int(np.floor(np.log10(step) + 1e-9)))
    mant, exp = f"{v:.{digits}e}".split("e")
    if "." in mant:
        mant = mant.rstrip("0").rstrip(".")
    return f"{mant}e{int(exp)}"


# --------------------------------------------------------------------------------------------
# Rasterisation

def _disk(radius: float) -> np.ndarray:
    """Integer pixel offsets ``(k, 2)`` of a disk of the given radius (one pixel at most 0.5)."""
    r = max(float(radius), 0.0)
    n = int(np.ceil(r))
    d = np.arange(-n, n + 1)
    dx, dy = np.meshgrid(d, d)
    keep = dx * dx + dy * dy <= r * r + r + 1e-9
    return np.column_stack([dx[keep], dy[keep]])


def _stamp(px: np.ndarray, py: np.ndarray, key: np.ndarray, radius: float, width: int,
           height: int) -> tuple[np.ndarray, np.ndarray]:
    """Pixels covered by disks at ``(px, py)``: linear indices, each with its sample's ``key``."""
    off = _disk(radius)
    r = int(np.abs(off).max())
    cx, cy = np.rint(px).astype(np.int64), np.rint(py).astype(np.int64)
    inner = (cx >= r) & (cx < width - r) & (cy >= r) & (cy < height - r)
    # disks wholly inside the image: no per-pixel bounds test
    base = (cy[inner] * width + cx[inner]).astype(np.int32)
    lin = (base[:, None] + (off[:, 1] * width + off[:, 0]).astype(np.int32)).reshape(-1)
    keys = np.repeat(key[inner], len(off))
    # disks crossing the border, or samples off the image
    if not inner.all():
        ex = cx[~inner][:, None] + off[:, 0]
        ey = cy[~inner][:, None] + off[:, 1]
        ok = (ex >= 0) & (ex < width) & (ey >= 0) & (ey < height)
        lin = np.concatenate([lin, (ey[ok] * width + ex[ok]).astype(np.int32)])
        keys = np.concatenate([keys, np.broadcast_to(key[~inner][:, None], ok.shape)[ok]])
    return lin, keys


def _splat(groups: list, width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
    """Z-buffer disks of samples given as ``(px, py, depth, radius, attrs)`` groups.

    Samples are ranked front to back (a stable sort, so equal depths keep their order) and
    every pixel keeps the lowest rank that covers it (``np.minimum.at``), which makes the
    result independent of the order numpy applies the updates in.

    Returns
    -------
    attrs : numpy.ndarray
        ``(width*height, C)`` attributes of the nearest sample at each pixel, zero where none.
    hit : numpy.ndarray
        ``(width*height,)`` mask of covered pixels.
    """
    depth = np.concatenate([g[2] for g in groups])
    order = np.argsort(depth, kind="stable")
    rank = np.empty(len(depth), np.int32)
    rank[order] = np.arange(len(depth), dtype=np.int32)
    lins, keys, start = [], [], 0
    for px, py, _, radius, _ in groups:                        # one entry per layer
        lin, key = _stamp(px, py, rank[start:start + len(px)], radius, width, height)
        lins.append(lin), keys.append(key)
        start += len(px)
    none = np.int32(len(depth))
    best = np.full(width * height, none, np.int32)
    np.minimum.at(best, np.concatenate(lins), np.concatenate(keys))
    hit = best < none
    attrs = np.concatenate([g[4] for g in groups])
    out = np.zeros((width * height, attrs.shape[1]))
    out[hit] = attrs[order[best[hit]]]
    return out, hit


@dataclass
class _Layer:
    kind: str                      # "surface", "points" or "line"
    xyz: np.ndarray                # (n, 3)
    rgb: np.ndarray                # (n, 3) or (3,)
    radius: float | None           # pixels; None = automatic (surfaces)
    normals: np.ndarray | None = None
    alpha: float = 1.0


def _as_points(points, name: str) -> np.ndarray:
    p = np.asarray(points, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 3:
        raise ValueError(f"{name} must be an (n, 3) array, got shape {p.shape}")
    return p


def _as_color(color, n: int) -> np.ndarray:
    c = np.asarray(color, dtype=np.float64)
    if c.shape not in ((3,), (n, 3)):
        raise ValueError(f"a colour must be an RGB triple or (n, 3) array, got shape {c.shape}")
    return np.clip(c, 0.0, 1.0)


class Figure:
    """An orthographic 3D preview rendered in software and written as PNG.

    Parameters
    ----------
    width, height : int
        Image size in pixels.
    view : tuple of float, optional
        ``(azimuth, elevation)`` in degrees: the camera sits in direction
        ``(cos el cos az, cos el sin az, sin el)`` from the scene, with world ``+z`` up on
        screen. ``None`` picks a 3/4 view of the data's principal axes: looking onto the plane
        of the two largest axes from 35 degrees above it, from the side the surface normals
        face (else the side the points bulge towards, else from world ``+z``).
    background : str or tuple of float
        ``"white"``, ``"black"`` or an RGB triple in ``[0, 1]``.

    Notes
    -----
    Layers are only stored when added; :meth:`to_png` fits the projection to the bounding box
    of everything added and renders. Points and polylines lying behind the surface by more than
    1 % of the scene's size are drawn faintly rather than hidden.
    """

    def __init__(self, width: int = 960, height: int = 720, *,
                 view: tuple[float, float] | None = None,
                 background: str | Color = "white") -> None:
        if width < 16 or height < 16:
            raise ValueError(f"image too small: {width}x{height}")
        self.width, self.height = int(width), int(height)
        self.view = view
        named = {"white": (1.0, 1.0, 1.0), "black": (0.0, 0.0, 0.0)}
        self.background = np.asarray(named.get(background, background), dtype=np.float64)
        self._ink = _INK if self.background.mean() > 0.5 else (0.92, 0.92, 0.92)
        self._layers: list[_Layer] = []
        self._colorbars: list[tuple[str, float, float, str]] = []
        self._legend: list[tuple[str, Color, str]] = []
        self._title: str | None = None

    # ---------------------------------------------------------------------------- adding layers
    def surface(self, points, normals, color: Color = (0.75, 0.75, 0.78), alpha: float = 1.0,
                size: float | None = None) -> Figure:
        """Add a surface given by dense samples and their normals, drawn under everything else.

        Parameters
        ----------
        points, normals : array_like
            ``(n, 3)`` samples on the surface and their normals (any orientation: lighting is
            two-sided).
        color : tuple of float
            Base RGB colour, Lambert-shaded with a soft highlight.
        alpha : float
            Opacity of the surface over the background.
        size : float, optional
            Splat radius in pixels; by default chosen from the sample density so the splats
            close up.
        """
        p = _as_points(points, "points")
        nrm = _as_points(normals, "normals")
        if nrm.shape != p.shape:
            raise ValueError("points and normals must have the same shape")
        nrm = nrm / np.maximum(np.linalg.norm(nrm, axis=1, keepdims=True), 1e-300)
        ok = np.isfinite(p).all(axis=1) & np.isfinite(nrm).all(axis=1)
        self._layers.append(_Layer("surface", p[ok], _as_color(color, 1), size, nrm[ok],
                                   float(np.clip(alpha, 0.0, 1.0))))
        return self

    def points(self, points, values=None, color=None, cmap: str = "viridis",
               vmin: float | None = None, vmax: float | None = None, size: float = 2,
               label: str | None = None) -> Figure:
        """Add a point cloud, coloured by ``values`` through a colour map or in one colour.

        Parameters
        ----------
        points : array_like
            ``(n, 3)`` coordinates; rows with non-finite coordinates are skipped.
        values : array_like, optional
            ``(n,)`` scalars to colour by (NaN draws grey).
        color : tuple of float or array_like, optional
            Without ``values``: an RGB triple or ``(n, 3)`` colours (default a dark blue).
        cmap : {"viridis", "coolwarm"}
            Colour map for ``values``.
        vmin, vmax : float, optional
            Colour range; default the range of ``values``, symmetric about 0 for the diverging
            ``"coolwarm"``.
        size : float
            Radius of each point's disk in pixels.
        label : str, optional
            With ``values``, adds a colour bar with this label; otherwise a legend entry.
        """
        p = _as_points(points, "points")
        ok = np.isfinite(p).all(axis=1)
        if values is not None:
            v = np.asarray(values, dtype=np.float64).reshape(-1)
            if v.shape != (len(p),):
                raise ValueError(f"values must have shape ({len(p)},), got {v.shape}")
            vmin, vmax = self._value_range(v[ok], cmap, vmin, vmax)
            rgb = colormap(v[ok], cmap, vmin, vmax)
            if label is not None:
                self.colorbar(label, vmin, vmax, cmap)
        else:
            rgb = _as_color((0.12, 0.30, 0.60) if color is None else color, len(p))
            rgb = rgb[ok] if rgb.ndim == 2 else rgb
            if label is not None:
                self._legend.append((label, tuple(np.mean(rgb.reshape(-1, 3), axis=0)), "dot"))
        self._layers.append(_Layer("points", p[ok], rgb, float(size)))
        return self

    def polyline(self, points, color: Color = (0.85, 0.1, 0.1), width: float = 2,
                 label: str | None = None) -> Figure:
        """Add a polyline through ``(n, 3)`` points (a non-finite row breaks it).

        Parameters
        ----------
        points : array_like
            ``(n, 3)`` vertices in order.
        color : tuple of float
            RGB colour.
        width : float
            Line width in pixels.
        label : str, optional
            Legend entry.
        """
        p = _as_points(points, "points")
        self._layers.append(_Layer("line", p, _as_color(color, 1), max(float(width), 1.0) / 2))
        if label is not None:
            self._legend.append((label, tuple(_as_color(color, 1)), "line"))
        return self

    def colorbar(self, label: str, vmin: float, vmax: float, cmap: str = "viridis") -> Figure:
        """Add a vertical colour bar at the right with round tick values and a label on top."""
        if cmap not in _CMAPS:
            raise ValueError(f"unknown colour map {cmap!r}; choose from {sorted(_CMAPS)}")
        self._colorbars.append((str(label), float(vmin), float(vmax), cmap))
        return self

    def title(self, text: str) -> Figure:
        """Set the line of text shown centred at the top."""
        self._title = str(text)
        return self

    @staticmethod
    def _value_range(v, cmap, vmin, vmax) -> tuple[float, float]:
        finite = v[np.isfinite(v)]
        if finite.size == 0:
            return (0.0 if vmin is None else vmin), (1.0 if vmax is None else vmax)
        if cmap in _DIVERGING and vmin is None and vmax is None:
            m = float(np.max(np.abs(finite)))
            return -m, m
        lo = float(finite.min()) if vmin is None else float(vmin)
        hi = float(finite.max()) if vmax is None else float(vmax)
        return lo, hi

    # ------------------------------------------------------------------------------ camera
    def _camera(self) -> np.ndarray:
        """Rows: screen right, screen up, towards the viewer (an orthonormal basis)."""
        if self.view is not None:
            az, el = np.radians(self.view[0]), np.radians(self.view[1])
            toward = np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
            up = np.array([0.0, 0.0, 1.0]) if abs(np.cos(el)) > 1e-6 else \
                np.array([-np.cos(az), -np.sin(az), 0.0]) * np.sign(np.sin(el))
        else:
            toward, up = self._auto_view()
        up = up - toward * (up @ toward)
        up /= np.linalg.norm(up)
        return np.array([np.cross(up, toward), up, toward])

    def _auto_view(self) -> tuple[np.ndarray, np.ndarray]:
        data = [lay.xyz for lay in self._layers if lay.kind != "surface" and len(lay.xyz)]
        surf = [lay for lay in self._layers if lay.kind == "surface" and len(lay.xyz)]
        pts = np.concatenate(data or [s.xyz for s in surf] or [np.zeros((1, 3))])
        pts = pts[np.isfinite(pts).all(axis=1)]
        if len(pts) < 3:
            return np.array([0.5, -0.6, 0.62]) / np.linalg.norm([0.5, -0.6, 0.62]), \
                np.array([0.0, 0.0, 1.0])
        centre = pts.mean(axis=0)
        _, vecs = np.linalg.eigh(np.cov((pts - centre).T) + np.eye(3) * 1e-300)
        e1, e2 = vecs[:, 2], vecs[:, 1]
        e1 = e1 * np.sign(e1[np.argmax(np.abs(e1))])
        e2 = e2 * np.sign(e2[np.argmax(np.abs(e2))])
        e3 = np.cross(e1, e2)
        # which side to look from: surface normals, else the bulge of the data, else world +z
        side = 0.0
        if surf:
            nrm = np.concatenate([s.normals for s in surf]).mean(axis=0)
            side = nrm @ e3 if abs(nrm @ e3) > 0.2 else 0.0
            if side == 0.0 and data:
                off = centre - np.concatenate([s.xyz for s in surf]).mean(axis=0)
                scale = np.sqrt(np.trace(np.cov((pts - centre).T))) + 1e-300
                side = off @ e3 if abs(off @ e3) > 1e-3 * scale else 0.0
        if side == 0.0:
            side = e3[2] if abs(e3[2]) > 1e-6 else 1.0
        if side < 0:
            e3, e2 = -e3, -e2
        az, el = np.radians(-55.0), np.radians(35.0)
        toward = np.cos(el) * (np.cos(az) * e1 + np.sin(az) * e2) + np.sin(el) * e3
        return toward, e3

    # ------------------------------------------------------------------------------ layout
    def _colorbar_width(self, label: str, vmin: float, vmax: float) -> int:
        _, labels = nice_ticks(vmin, vmax)
        ticks = 18 + 8 + max(_text_width(s) for s in labels)
        return max(ticks, _text_width(label)) + 20

    def _render_colorbars(self, img: np.ndarray, top: int) -> None:
        right = self.width - 10
        bottom = self.height - 24
        for label, vmin, vmax, cmap in reversed(self._colorbars):
            w = self._colorbar_width(label, vmin, vmax)
            left = right - w + 10
            y0, y1 = top + 9 * _SCALE + 12, bottom
            _draw_text(img, label, left, top, self._ink)
            if y1 - y0 < 20:
                right -= w
                continue
            t = np.linspace(1.0, 0.0, y1 - y0)
            img[y0:y1, left:left + 18] = colormap(t, cmap)[:, None, :]
            img[[y0 - 1, y1], left - 1:left + 19] = self._ink
            img[y0 - 1:y1 + 1, [left - 1, left + 18]] = self._ink
            ticks, labels = nice_ticks(vmin, vmax)
            span = vmax - vmin if vmax > vmin else 1.0
            ty = y1 - 1 - (ticks - vmin) / span * (y1 - y0 - 1) if vmax > vmin else \
                np.array([(y0 + y1) / 2])
            for yy, s in zip(np.rint(ty).astype(int), labels):   # a handful of ticks
                img[yy, left + 18:left + 23] = self._ink
                _draw_text(img, s, left + 27, yy - 3.5 * _SCALE, self._ink)
            right -= w

    def _render_legend(self, img: np.ndarray, x: int, y: int) -> None:
        if not self._legend:
            return
        w = 36 + max(_text_width(label) for label, _, _ in self._legend)
        h = len(self._legend) * 11 * _SCALE + 2
        back = img[max(y - 4, 0):y + h, max(x - 6, 0):x + w]       # keep the text legible
        back[:] = 0.2 * back + 0.8 * self.background
        for i, (label, color, kind) in enumerate(self._legend):   # a handful of entries
            yy = y + i * 11 * _SCALE
            mid = yy + 7 * _SCALE // 2
            if kind == "line":
                img[mid - 1:mid + 2, x:x + 22] = color
            else:
                off = _disk(4)
                img[mid + off[:, 1], x + 11 + off[:, 0]] = color
            _draw_text(img, label, x + 30, yy, self._ink)

    # ------------------------------------------------------------------------------ rendering
    def render(self) -> np.ndarray:
        """Render the figure to an ``(height, width, 3)`` ``uint8`` array."""
        W, H = self.width, self.height
        img = np.empty((H, W, 3))
        img[:] = self.background
        top = 8 + (11 * _SCALE + 6 if self._title else 0)
        cb_w = sum(self._colorbar_width(*c[:3]) for c in self._colorbars)
        box = (10, top, W - 10 - cb_w, H - 10)                 # scene viewport x0, y0, x1, y1
        if box[2] - box[0] > 16 and box[3] - box[1] > 16:
            self._render_scene(img, box)
        if self._title:
            scale = _SCALE if _text_width(self._title) <= W - 16 else 1
            _draw_text(img, self._title, W / 2, 8, self._ink, "center", scale)
        self._render_colorbars(img, top + 4)
        self._render_legend(img, 14, top + 4)
        return np.rint(np.clip(img, 0.0, 1.0) * 255).astype(np.uint8)

    def to_png(self) -> bytes:
        """Render and encode as PNG bytes (deterministic)."""
        return write_png(self.render())

    def _render_scene(self, img: np.ndarray, box: tuple[int, int, int, int]) -> None:
        layers = [lay for lay in self._layers if len(lay.xyz)]
        if not layers:
            return
        W, H = self.width, self.height
        R = self._camera()
        Rt = R.T.copy()                           # (einsum: matmul is slow for (n, 3) @ (3, 3))
        allp = np.concatenate([lay.xyz for lay in layers])
        allp = allp[np.isfinite(allp).all(axis=1)]
        if not len(allp):
            return
        cam = np.einsum("ij,jk->ik", allp, Rt)
        lo, hi = cam.min(axis=0), cam.max(axis=0)
        pad = 6 + max((lay.radius or 3.0) for lay in layers)
        bw, bh = box[2] - box[0] - 2 * pad, box[3] - box[1] - 2 * pad
        ext = np.maximum(hi[:2] - lo[:2], 1e-12 * max(np.abs(cam).max(), 1.0))
        scale = min(bw / ext[0], bh / ext[1])
        mid = (lo + hi) / 2
        cx, cy = (box[0] + box[2]) / 2, (box[1] + box[3]) / 2
        diam = float(np.linalg.norm(hi - lo)) or 1.0
        zlo, zspan = -hi[2], max(hi[2] - lo[2], 1e-300)

        def project(xyz):
            c = np.einsum("ij,jk->ik", xyz, Rt)
            return cx + (c[:, 0] - mid[0]) * scale, cy - (c[:, 1] - mid[1]) * scale, -c[:, 2]

        toward = np.array([0.0, 0.0, 1.0])
        light = np.array([-0.35, 0.45, 0.82])
        light /= np.linalg.norm(light)
        half = (light + toward) / np.linalg.norm(light + toward)

        # -- surface: shaded splats, z-buffered, pinholes closed, blended over the background
        flat = img.reshape(-1, 3)
        sdepth = np.full(H * W, np.inf)
        groups = []
        for lay in layers:                                         # one entry per layer
            if lay.kind != "surface":
                continue
            px, py, d = project(lay.xyz)
            n = np.einsum("ij,jk->ik", lay.normals, Rt)
            radius = lay.radius if lay.radius is not None else \
                _auto_radius(px, py, d, n[:, 2], 0.02 * zspan)
            diffuse = np.abs(np.einsum("ij,j->i", n, light))
            spec = np.abs(np.einsum("ij,j->i", n, half)) ** 40
            fog = 1.0 - 0.18 * (d - zlo) / zspan
            shade = lay.rgb * ((0.34 + 0.66 * diffuse) * fog)[:, None] + 0.16 * spec[:, None]
            attrs = np.column_stack([shade, np.full(len(d), lay.alpha), d])
            groups.append((px, py, d, radius, attrs))
        if groups:
            layer, hit = _fill_holes(*_splat(groups, W, H), W, H)
            hit = np.flatnonzero(hit)
            a = layer[hit, 3:4]
            flat[hit] = flat[hit] * (1 - a) + layer[hit, :3] * a
            sdepth[hit] = layer[hit, 4]

        # -- overlays: points and polylines, z-buffered together, polylines slightly in front
        tol = 0.01 * diam
        groups = []
        for lay in layers:                                         # one entry per layer
            if lay.kind == "surface":
                continue
            px, py, d = project(lay.xyz)
            if lay.kind == "line":
                px, py, d = _sample_segments(px, py, d)
                d = d - tol
            rgb = np.broadcast_to(lay.rgb, (len(d), 3))
            groups.append((px, py, d, lay.radius, np.column_stack([rgb, d])))
        if groups:
            layer, hit = _splat(groups, W, H)
            hit = np.flatnonzero(hit)
            a = np.where(layer[hit, 3] > sdepth[hit] + tol, _GHOST, 1.0)[:, None]
            flat[hit] = flat[hit] * (1 - a) + layer[hit, :3] * a


def _auto_radius(px: np.ndarray, py: np.ndarray, depth: np.ndarray, nz: np.ndarray,
                 tol: float, cell: int = 4) -> float:
    """A splat radius that closes the gaps between surface samples.

    On a grid of ``cell``-pixel cells, only the samples within ``tol`` of a cell's nearest
    count (the front sheet); the screen area they cover, divided by their number weighted by
    ``|n_z|`` (undoing foreshortening), is the square of the sample spacing in pixels.
    """
    key = np.floor(py / cell).astype(np.int64) * (1 << 31) + np.floor(px / cell).astype(np.int64)
    cells, inv = np.unique(key, return_inverse=True)
    near = np.full(len(cells), np.inf)
    np.minimum.at(near, inv, depth)
    front = depth <= near[inv] + tol
    weight = float(np.sum(np.maximum(np.abs(nz[front]), 0.1)))
    spacing = np.sqrt(cell * cell * len(cells) / max(weight, 1.0))
    return float(np.clip(1.2 * spacing, 1.0, 12.0))


def _fill_holes(layer: np.ndarray, hit: np.ndarray, width: int, height: int,
                passes: int = 4) -> tuple[np.ndarray, np.ndarray]:
    """Close pinholes between splats.

    An empty pixel with at least 5 of its 8 neighbours covered takes their mean attributes
    (colour, alpha, depth); repeated ``passes`` times. Straight or convex outlines do not grow.
    ``layer`` is ``(H*W, C)`` with zeros where ``hit`` is false.
    """
    H, W, C = height, width, layer.shape[1]
    hp = np.pad(hit.reshape(H, W), 1)
    lp = np.pad(layer.reshape(H, W, C), ((1, 1), (1, 1), (0, 0)))
    shifts = [(dy, dx) for dy in (-1, 0, 1) for dx in (-1, 0, 1) if dy or dx]
    for _ in range(passes):
        count = sum(hp[1 + dy:H + 1 + dy, 1 + dx:W + 1 + dx].astype(np.uint8)
                    for dy, dx in shifts)
        ys, xs = np.nonzero(~hp[1:-1, 1:-1] & (count >= 5))
        if not len(ys):
            break
        total = sum(lp[ys + 1 + dy, xs + 1 + dx] for dy, dx in shifts)
        lp[ys + 1, xs + 1] = total / count[ys, xs][:, None]
        hp[ys + 1, xs + 1] = True
    return lp[1:-1, 1:-1].reshape(-1, C), hp[1:-1, 1:-1].reshape(-1)


def _sample_segments(px: np.ndarray, py: np.ndarray, d: np.ndarray, step: float = 0.5):
    """Points every ``step`` pixels along consecutive segments (non-finite vertices skipped)."""
    if len(px) < 2:
        ok = np.isfinite(px) & np.isfinite(py)
        return px[ok], py[ok], d[ok]
    x0, x1, y0, y1, d0, d1 = px[:-1], px[1:], py[:-1], py[1:], d[:-1], d[1:]
    ok = np.isfinite(px[:-1] + px[1:] + py[:-1] + py[1:] + d[:-1] + d[1:])
    x0, x1, y0, y1, d0, d1 = (a[ok] for a in (x0, x1, y0, y1, d0, d1))
    count = np.ceil(np.hypot(x1 - x0, y1 - y0) / step).astype(np.int64) + 1
    seg = np.repeat(np.arange(len(count)), count)
    t = (np.arange(count.sum()) - np.repeat(np.cumsum(count) - count, count)) / np.maximum(
        np.repeat(count - 1, count), 1)
    return (x0[seg] + (x1 - x0)[seg] * t, y0[seg] + (y1 - y0)[seg] * t,
            d0[seg] + (d1 - d0)[seg] * t)
