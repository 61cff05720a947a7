"""3D pictures with matplotlib that hide what is behind the surface: one depth-sorted collection.

mplot3d sorts whole artists by depth, not pixels, so a path drawn as a line over a surface
shows through the surface wherever the surface should hide it (``docs/dependencies.md``,
section 3). A :class:`Scene` puts everything (the surface's triangles, the path as a ribbon of
triangles, dots as small triangles facing the viewer) into one
:class:`~mpl_toolkits.mplot3d.art3d.Poly3DCollection`, whose triangles mplot3d paints from back
to front. Overlays are moved towards the viewer by a little more than the largest surface
triangle: in the orthographic view this moves nothing on the screen and puts each overlay in
front of the triangle it lies on, while a part of the surface truly in front of it still hides
it (except within that depth of a silhouette).

matplotlib is imported when a picture is drawn, with its Agg canvas and no pyplot (no global
state, no display).

Examples
--------
>>> import numpy as np
>>> scene = Scene(azimuth=-60.0, elevation=35.0)
>>> xy = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [1.0, 1.0]])
>>> scene.mesh(np.column_stack([xy, np.zeros(4)]), [[0, 1, 3], [0, 3, 2]], (0.8, 0.8, 0.8))
>>> scene.polyline([[0.1, 0.1, 0.0], [0.9, 0.9, 0.0]], (0.1, 0.3, 0.9), width=2.0)
>>> fig = new_figure(320, 240)
>>> collection = scene.draw(fig.add_subplot(projection="3d"))
>>> png_bytes(fig)[1:4]
b'PNG'
"""

from __future__ import annotations

import io
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

if TYPE_CHECKING:
    from matplotlib.figure import Figure

Array = np.ndarray

__all__ = ["Scene", "new_figure", "png_bytes", "view_toward"]

#: Direction of the light, from the viewer's upper left, in camera coordinates
#: (right, up, towards the viewer).
_LIGHT = np.array([-0.35, 0.45, 0.82]) / np.linalg.norm([-0.35, 0.45, 0.82])
#: Width in pixels of the edge drawn round every triangle (in its own colour: it closes the
#: hairline seams antialiasing leaves between neighbours).
_SEAM = 0.3


def new_figure(width: int, height: int, dpi: int = 100) -> Figure:
    """A matplotlib figure of ``width`` x ``height`` pixels on an Agg canvas (headless)."""
    import mpl_toolkits.mplot3d  # noqa: F401  (registers the 3d projection)
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width / dpi, height / dpi), dpi=dpi)
    FigureCanvasAgg(fig)
    return fig


def png_bytes(fig: Figure) -> bytes:
    """The figure as PNG bytes, at its own size (no matplotlib version in the metadata, so
    the same picture gives the same bytes)."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", metadata={"Software": None})
    return buf.getvalue()


def view_toward(normals: ArrayLike, weights: ArrayLike | None = None) -> tuple[float, float]:
    """``(azimuth, elevation)`` in degrees of a three-quarter view of a surface whose normals
    are ``normals`` (averaged with ``weights``, e.g. areas): from the side they face on
    average, or from the other side where that is below (a surface is drawn two-sided, and so
    world z stays up), 20 to 55 degrees above the horizon and 30 degrees round from the
    normal; from the usual azimuth -60 degrees for a surface facing up or down."""
    n = np.asarray(normals, dtype=np.float64).reshape(-1, 3)
    w = np.ones(len(n)) if weights is None else np.asarray(weights, dtype=np.float64).ravel()
    ok = np.all(np.isfinite(n), axis=1) & np.isfinite(w)
    mean = (w[ok, None] * n[ok]).sum(axis=0) / max(float(np.sum(w[ok])), 1e-300)
    size = float(np.linalg.norm(mean))
    mean = mean / size if size > 0.3 else np.array([0.0, 0.0, 1.0])
    if mean[2] < 0:
        mean = -mean
    elevation = float(np.degrees(np.arcsin(np.clip(mean[2], 0.0, 1.0))))
    across = float(np.hypot(mean[0], mean[1]))
    azimuth = float(np.degrees(np.arctan2(mean[1], mean[0]))) - 30.0 if across > 0.2 else -60.0
    return (azimuth + 180.0) % 360.0 - 180.0, float(np.clip(elevation, 20.0, 55.0))


def _eye(azimuth: float, elevation: float) -> Array:
    a, e = np.radians(azimuth), np.radians(elevation)
    return np.array([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)])


def _rgba(color: ArrayLike, n: int) -> Array:
    c = np.asarray(color, dtype=np.float64)
    if c.shape[-1] == 3:
        c = np.concatenate([c, np.ones(c.shape[:-1] + (1,))], axis=-1)
    if c.shape not in ((4,), (n, 4)):
        raise ValueError(f"a colour must be RGB(A) or one per item ({n}), got shape {c.shape}")
    return np.broadcast_to(np.clip(c, 0.0, 1.0), (n, 4))


@dataclass
class _Lines:
    points: Array            # (n, 3)
    drawn: Array             # (n - 1,) bool
    rgba: Array              # (n - 1, 4)
    width: float             # pixels


@dataclass
class _Dots:
    points: Array            # (n, 3)
    rgba: Array              # (n, 4)
    size: float              # pixels across
    lift: float              # extra depth towards the viewer, in data units
    sides: int               # 3 (cheap, for clouds) or 6


@dataclass
class Scene:
    """Triangles, ribbons and dots drawn as one depth-sorted collection on a 3D axes.

    Parameters
    ----------
    azimuth, elevation : float
        The view, in degrees (as matplotlib's ``view_init``); see :func:`view_toward`.
    """

    azimuth: float
    elevation: float
    _tris: list[Array] = field(default_factory=list)
    _tri_rgba: list[Array] = field(default_factory=list)
    _lines: list[_Lines] = field(default_factory=list)
    _dots: list[_Dots] = field(default_factory=list)

    @property
    def eye(self) -> Array:
        """Unit vector from the scene towards the viewer."""
        return _eye(self.azimuth, self.elevation)

    def mesh(self, vertices: ArrayLike, faces: ArrayLike, color: ArrayLike,
             shade: bool = True) -> None:
        """A triangle mesh, lit from the viewer's upper left when ``shade`` (both sides
        alike), in one colour (RGB or RGBA) or one a face."""
        v = np.asarray(vertices, dtype=np.float64)
        tris = v[np.asarray(faces, dtype=np.int64).reshape(-1, 3)]
        rgba = _rgba(color, len(tris)).copy()
        if shade and len(tris):
            n = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
            n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)
            light = self._light_world()
            rgba[:, :3] *= (0.35 + 0.65 * np.abs(n @ light))[:, None]
        self._tris.append(tris)
        self._tri_rgba.append(rgba)

    def polyline(self, points: ArrayLike, color: ArrayLike, width: float = 2.0,
                 drawn: ArrayLike | None = None) -> None:
        """A line through ``points``, ``width`` pixels wide, in one colour or one a segment;
        ``drawn`` (one bool a segment) leaves out the moves between pieces."""
        p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        m = max(len(p) - 1, 0)
        keep = np.ones(m, dtype=bool) if drawn is None else np.asarray(drawn, dtype=bool)
        self._lines.append(_Lines(p, keep, _rgba(color, m), float(width)))

    def dots(self, points: ArrayLike, color: ArrayLike, size: float = 6.0,
             lift: float = 0.0, sides: int = 6) -> None:
        """Dots ``size`` pixels across facing the viewer (hexagons, or triangles with
        ``sides=3``: a quarter of the triangles, for a cloud), in one colour or one a dot; ``lift``
        moves them towards the viewer by that much more than the surface's largest triangle
        (data lying up to ``lift`` behind the surface still shows)."""
        if sides not in (3, 6):
            raise ValueError(f"dots have 3 or 6 sides, got {sides}")
        p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        self._dots.append(_Dots(p, _rgba(color, len(p)), float(size), float(lift), sides))

    def _screen(self) -> tuple[Array, Array, Array]:
        """The screen's right and up directions in the world, and the eye's."""
        eye = self.eye
        right = np.cross([0.0, 0.0, 1.0], eye)
        size = float(np.linalg.norm(right))
        right = right / size if size > 1e-9 else np.array([1.0, 0.0, 0.0])  # looking along z
        return right, np.cross(eye, right), eye

    def _light_world(self) -> Array:
        return _LIGHT @ np.array(self._screen())

    def bounds(self) -> tuple[Array, Array]:
        """Lower and upper corners of everything added (finite coordinates only)."""
        parts = [t.reshape(-1, 3) for t in self._tris]
        parts += [line.points for line in self._lines] + [d.points for d in self._dots]
        allp = np.concatenate(parts) if parts else np.zeros((0, 3))
        allp = allp[np.all(np.isfinite(allp), axis=1)]
        if not len(allp):
            return np.zeros(3), np.zeros(3)
        return allp.min(axis=0), allp.max(axis=0)

    def draw(self, ax) -> object:
        """Draw on a 3D axes: equal scales on the three axes, orthographic, the scene's view;
        returns the collection."""
        from mpl_toolkits.mplot3d import proj3d
        from mpl_toolkits.mplot3d.art3d import Poly3DCollection

        lo, hi = self.bounds()
        centre, half = (lo + hi) / 2, max(float(np.max(hi - lo)) / 2, 1e-12)
        ax.set_xlim(centre[0] - half, centre[0] + half)
        ax.set_ylim(centre[1] - half, centre[1] + half)
        ax.set_zlim(centre[2] - half, centre[2] + half)
        ax.set_box_aspect((1, 1, 1))
        ax.set_proj_type("ortho")
        ax.view_init(elev=self.elevation, azim=self.azimuth)
        ax.apply_aspect()
        right, up, eye = self._screen()
        # pixels per data unit across the screen (the same along both screen axes)
        probe = np.array([centre, centre + half * right, centre + half * up])
        x, y, _ = proj3d.proj_transform(*probe.T, ax.get_proj())
        pix = ax.transData.transform(np.column_stack([x, y]))
        per_pixel = half / max(float(np.mean(np.linalg.norm(pix[1:] - pix[0], axis=1))), 1e-300)

        surface = np.concatenate(self._tris) if self._tris else np.zeros((0, 3, 3))
        edges = np.linalg.norm(surface - np.roll(surface, 1, axis=1), axis=2)
        facet = float(np.max(edges)) if len(edges) else 0.0
        tris, rgba = list(self._tris), list(self._tri_rgba)
        for line in self._lines:
            t, c = _ribbon(line, eye, right, up, per_pixel, facet)
            tris.append(t), rgba.append(c)
        for dots in self._dots:
            t, c = _dot_triangles(dots, eye, right, up, per_pixel, facet)
            tris.append(t), rgba.append(c)
        verts = np.concatenate(tris) if tris else np.zeros((0, 3, 3))
        colours = np.concatenate(rgba) if rgba else np.zeros((0, 4))
        ok = np.all(np.isfinite(verts), axis=(1, 2))
        coll = Poly3DCollection(verts[ok], facecolors=colours[ok], edgecolors=colours[ok],
                                linewidths=_SEAM, zsort="average")
        ax.add_collection3d(coll)
        return coll


def _dot_triangles(dots: _Dots, eye: Array, right: Array, up: Array, per_pixel: float,
                   facet: float) -> tuple[Array, Array]:
    """Triangles of dots facing the viewer, as large in area as disks of ``dots.size``
    pixels, lifted in front of the surface under them."""
    r = 0.5 * dots.size * per_pixel
    k = dots.sides
    angle = np.radians(90.0) + 2 * np.pi * np.arange(k) / k
    # the polygon's circumradius for the area of the disk
    radius = r * np.sqrt(2 * np.pi / (k * np.sin(2 * np.pi / k)))
    corners = radius * (np.cos(angle)[:, None] * right + np.sin(angle)[:, None] * up)
    fan = np.array([[0, i, i + 1] for i in range(1, k - 1)])
    lift = (1.5 * facet + r + dots.lift) * eye
    tris = dots.points[:, None, None, :] + lift + corners[fan][None]
    return tris.reshape(-1, 3, 3), np.repeat(dots.rgba, len(fan), axis=0)


def _ribbon(line: _Lines, eye: Array, right: Array, up: Array, per_pixel: float,
            facet: float) -> tuple[Array, Array]:
    """Triangles of a line ``line.width`` pixels wide facing the viewer, its segments cut
    to at most a surface triangle's size and lifted in front of the surface under them."""
    p = line.points
    if len(p) < 2:
        return np.zeros((0, 3, 3)), np.zeros((0, 4))
    a, b = p[:-1][line.drawn], p[1:][line.drawn]
    colour = line.rgba[line.drawn]
    length = np.linalg.norm(b - a, axis=1)
    step = facet if facet > 0 else float(np.max(length, initial=0.0))
    cuts = np.maximum(np.ceil(length / max(step, 1e-300)).astype(np.int64), 1)
    seg = np.repeat(np.arange(len(a)), cuts)
    k = np.arange(cuts.sum()) - np.repeat(np.cumsum(cuts) - cuts, cuts)
    t0, t1 = k / cuts[seg], (k + 1) / cuts[seg]
    d = b - a
    s0, s1 = a[seg] + t0[:, None] * d[seg], a[seg] + t1[:, None] * d[seg]
    # half the width across the segment's screen direction; round joins are not needed at
    # a couple of pixels
    screen = np.column_stack([(s1 - s0) @ right, (s1 - s0) @ up])
    screen /= np.maximum(np.linalg.norm(screen, axis=1, keepdims=True), 1e-300)
    side = (-screen[:, 1:2] * right + screen[:, 0:1] * up) * (0.5 * line.width * per_pixel)
    lift = (1.5 * facet + 0.5 * step) * eye
    s0, s1 = s0 + lift, s1 + lift
    quads = np.stack([s0 - side, s1 - side, s1 + side, s0 + side], axis=1)
    tris = np.concatenate([quads[:, [0, 1, 2]], quads[:, [0, 2, 3]]])
    return tris, np.concatenate([colour[seg], colour[seg]])
