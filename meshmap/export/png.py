"""PNG: a picture of the path like the paper's figures, in three panels.

* the surface around the path (:func:`meshmap.patch.surface_patch`, shaded) with the path, its
  start, its way points and, in red, the stretches where a nozzle collides, in 3D (hidden
  parts hidden: :mod:`meshmap.plot3d`);
* the planar pattern after K: the path's flat coordinates (u, v), and for a placed or mapped
  pattern the pattern's own coordinates ``r_cp(theta)`` before K;
* the world coordinates x, y, z against the path parameter, with a placement's bounds (the
  target as a dashed line, the extreme reached as a diamond), the way points and the
  collision ranges.

Pieces of a path are drawn as separate lines. Drawn with matplotlib (Agg, no display).
"""

from __future__ import annotations

import numpy as np

from meshmap.errors import ParameterError
from meshmap.export.layers import (
    SceneSettings,
    bounds,
    collision_ranges,
    collision_segments,
    parameter_values,
    patch,
    waypoints,
)
from meshmap.surface import Array
from meshmap.toolpath import Toolpath

#: The picture's size in pixels.
SIZE = (1500, 1050)
#: Grid cells of the surface drawn, along its larger side, at most (a finer --patch-resolution
#: is for the 3D files).
PICTURE_RESOLUTION = 120
#: Samples drawn at most (every k-th beyond it, with the ends of every piece).
MAX_DRAWN = 20_000

PATH = (0.12, 0.35, 0.80)
COLLISION = (0.85, 0.08, 0.10)
WAYPOINT = (1.0, 0.55, 0.0)
START = (0.10, 0.60, 0.20)
SURFACE = (0.80, 0.81, 0.85)
AXES = {"x": (0.11, 0.62, 0.47), "y": (0.46, 0.44, 0.70), "z": (0.85, 0.37, 0.01)}


def render(toolpath: Toolpath, options: SceneSettings | None = None) -> bytes:
    """PNG bytes of the picture."""
    from meshmap.plot3d import png_bytes

    return png_bytes(figure(toolpath, options))


def drawn_samples(toolpath: Toolpath, limit: int = MAX_DRAWN) -> tuple[Array, Array]:
    """Indices of the samples a picture draws (all of them up to ``limit``, else about
    ``limit`` evenly spread, the ends of every piece kept) and, for each step between them,
    whether it is drawn (False across a break between pieces)."""
    n = len(toolpath)
    breaks = np.asarray(toolpath.breaks, dtype=np.int64)
    if n <= limit:
        idx = np.arange(n)
    else:
        step = int(np.ceil(n / limit))
        idx = np.unique(np.concatenate([np.arange(0, n, step), breaks, breaks - 1, [n - 1]]))
    piece = np.searchsorted(breaks, idx, side="right")
    return idx, piece[1:] == piece[:-1]


def _with_gaps(values: Array, drawn: Array) -> Array:
    """Rows with a NaN row wherever a step is not drawn, so one plot call draws the pieces
    as separate lines."""
    cut = np.flatnonzero(~drawn) + 1
    return np.insert(values, cut, np.nan, axis=0)


def figure(toolpath: Toolpath, options: SceneSettings | None = None):
    """The picture as a matplotlib figure (Agg canvas), to add to or save."""
    from meshmap.plot3d import new_figure

    settings = options or SceneSettings()
    fig = new_figure(*SIZE)
    grid = fig.add_gridspec(2, 2, height_ratios=(1.45, 1.0), width_ratios=(1.2, 1.0),
                            left=0.06, right=0.86, bottom=0.07, top=0.92, hspace=0.22,
                            wspace=0.12)
    idx, drawn = drawn_samples(toolpath)
    red = drawn & collision_segments(toolpath, toolpath.parameter[idx])
    _surface_panel(fig.add_subplot(grid[0, 0], projection="3d"), toolpath, settings, idx,
                   drawn, red)
    _planar_panel(fig.add_subplot(grid[0, 1]), toolpath, idx, drawn, red)
    _coordinates_panel(fig.add_subplot(grid[1, :]), toolpath, idx, drawn)
    surface = toolpath.surface
    title = (f"{toolpath.name} on the {surface.label}, {surface.map_name} map"
             f" ({surface.map_kind}), length {toolpath.length_3d:.4g}")
    clearance = toolpath.report.get("clearance")
    if clearance:
        title += f"; nozzle collides at {clearance.get('violations', 'some')} samples"
    fig.suptitle(title, fontsize=13)
    return fig


def _legend_line(color, label: str, **style):
    from matplotlib.lines import Line2D

    return Line2D([], [], color=color, label=label, **style)


def _surface_panel(ax, toolpath: Toolpath, settings: SceneSettings, idx: Array, drawn: Array,
                   red: Array) -> None:
    from meshmap.plot3d import Scene, view_toward

    try:
        mesh = patch(toolpath, SceneSettings(min(settings.resolution, PICTURE_RESOLUTION),
                                             settings.margin))
    except ParameterError:  # no part of the surface to draw: the path alone
        mesh = None
    # from where the path is seen best: the side its normals face
    scene = Scene(*view_toward(toolpath.normals))
    if mesh is not None:
        scene.mesh(mesh.vertices, mesh.faces, SURFACE)
    colours = np.where(red[:, None], COLLISION, PATH)
    scene.polyline(toolpath.points[idx], colours, width=2.2, drawn=drawn)
    wps = waypoints(toolpath)
    if wps:
        scene.dots(np.array([w.point for w in wps]), WAYPOINT, size=11)
    scene.dots(toolpath.points[:1], START, size=11, lift=1e-3 * toolpath.surface.size)
    scene.draw(ax)
    ax.set_xlabel("x"), ax.set_ylabel("y"), ax.set_zlabel("z")
    ax.set_title("the path on the surface", fontsize=11)
    handles = [_legend_line(PATH, "path", lw=2), _legend_line(START, "start", ls="", marker="o")]
    if np.any(red):
        handles.append(_legend_line(COLLISION, "nozzle collision", lw=2))
    if wps:
        handles.append(_legend_line(WAYPOINT, "way points", ls="", marker="o"))
    ax.legend(handles=handles, loc="upper left", fontsize=9, framealpha=0.8)


def _planar_panel(ax, toolpath: Toolpath, idx: Array, drawn: Array, red: Array) -> None:
    from matplotlib.collections import LineCollection

    from meshmap.mapping import MappedPath

    uv = toolpath.uv[idx]
    if isinstance(toolpath, MappedPath) and np.array_equal(toolpath.K, np.eye(3)):
        ax.plot(*_with_gaps(uv, drawn).T, color=PATH, lw=1.6,
                label="r_cp(θ) = (u, v), K = I")
        ax.set_title("the planar pattern (K the identity)", fontsize=11)
    elif isinstance(toolpath, MappedPath):
        design = _with_gaps(toolpath.pattern(toolpath.parameter[idx]), drawn)
        ax.plot(*design.T, color="0.55", lw=1.4, ls="--", label="r_cp(θ), before K")
        ax.plot(*_with_gaps(uv, drawn).T, color=PATH, lw=1.6, label="after K: (u, v)")
        ax.set_title("the planar pattern after K", fontsize=11)
    else:
        ax.plot(*_with_gaps(uv, drawn).T, color=PATH, lw=1.6, label="flat (u, v)")
        ax.set_title(f"the path in the {toolpath.surface.map_name} map's flat coordinates",
                     fontsize=11)
    if np.any(red):
        segments = np.stack([uv[:-1], uv[1:]], axis=1)[red]
        ax.add_collection(LineCollection(segments, colors=[COLLISION], linewidths=2.4,
                                         label="nozzle collision"))
    wps = waypoints(toolpath)
    if wps:
        flat = parameter_values(toolpath, np.array([w.parameter for w in wps]), toolpath.uv)
        ax.plot(*flat.T, "o", color=WAYPOINT, ms=8, label="way points")
    ax.plot(*uv[0], "o", color=START, ms=5, label="start")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("u"), ax.set_ylabel("v")
    ax.grid(True, lw=0.4, alpha=0.5)
    ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=9)


def _parameter_label(toolpath: Toolpath) -> str:
    name = toolpath.parameter_name
    if name == "theta":
        return "θ, the pattern's parameter"
    if name == "t":
        return "t, the spline's parameter (chord length through the points)"
    return name


def _coordinates_panel(ax, toolpath: Toolpath, idx: Array, drawn: Array) -> None:
    t = _with_gaps(toolpath.parameter[idx][:, None], drawn)[:, 0]
    xyz = _with_gaps(toolpath.points[idx], drawn)
    for k, (axis, colour) in enumerate(AXES.items()):
        ax.plot(t, xyz[:, k], color=colour, lw=1.5, label=axis)
    for b in bounds(toolpath):
        colour = AXES.get(b["axis"], "0.3")
        ax.axhline(b["target"], color=colour, lw=1.0, ls="--",
                   label=f"{b['axis']} {b['side']} {b['target']:.4g} ({b['mode']})")
        ax.plot(b["theta"], b["achieved"], "D", color=colour, ms=6, mec="k", mew=0.6)
    wps = waypoints(toolpath)
    if wps:
        at = np.repeat([w.parameter for w in wps], 3)
        ax.plot(at, np.concatenate([w.point for w in wps]), "o", color=WAYPOINT, ms=6,
                mec="k", mew=0.5, label="way points")
    ranges = np.array([(a, b) for a, b, _ in collision_ranges(toolpath)]).reshape(-1, 2)
    if len(ranges):
        wide, band = ranges[:, 1] > ranges[:, 0], ax.get_xaxis_transform()
        ax.broken_barh(np.column_stack([ranges[wide, 0], np.diff(ranges[wide], axis=1)[:, 0]]),
                       (0, 1), transform=band, color=COLLISION, alpha=0.22, lw=0,
                       label="nozzle collision")
        if not np.all(wide):
            ax.vlines(ranges[~wide, 0], 0, 1, transform=band, color=COLLISION, alpha=0.6,
                      lw=1.5, label=None if np.any(wide) else "nozzle collision")
    ax.set_xlabel(_parameter_label(toolpath))
    ax.set_ylabel("world coordinates")
    ax.set_title("x, y, z along the path" + (" and the bounds" if bounds(toolpath) else ""),
                 fontsize=11)
    ax.grid(True, lw=0.4, alpha=0.5)
    ax.legend(loc="center left", bbox_to_anchor=(1.01, 0.5), fontsize=9)
