"""PNG: a picture of the path on the part of the surface around it.

The surface is drawn from a grid of flat coordinates over the path's extent (a fifth wider
on each side, clipped to the chart's domain), shaded; the path over it, its start marked. The
renderer is :mod:`meshmap.preview` (numpy and zlib).
"""

from __future__ import annotations

import numpy as np

from meshmap.preview import Figure
from meshmap.toolpath import Toolpath

#: Flat grid of the surface patch (per side), and the image size.
GRID = 160
SIZE = (800, 600)


def render(toolpath: Toolpath) -> bytes:
    """PNG bytes of the path on its surface."""
    return figure(toolpath).to_png()


def figure(toolpath: Toolpath) -> Figure:
    """The picture as a :class:`~meshmap.preview.Figure`, to add layers to before rendering."""
    surface = toolpath.surface
    lo, hi = toolpath.uv.min(axis=0), toolpath.uv.max(axis=0)
    margin = 0.2 * np.maximum(hi - lo, 1e-3 * surface.size)
    u = np.linspace(lo[0] - margin[0], hi[0] + margin[0], GRID)
    v = np.linspace(lo[1] - margin[1], hi[1] + margin[1], GRID)
    grid = np.stack(np.meshgrid(u, v, indexing="ij"), axis=-1).reshape(-1, 2)
    grid = grid[surface.contains(grid)]
    fig = Figure(*SIZE)
    if len(grid):
        points, normals, _ = surface.evaluate(grid)
        fig.surface(points, normals)
    # a NaN row lifts the pen: the moves between pieces are not drawn
    fig.polyline(np.insert(toolpath.points, list(toolpath.breaks), np.nan, axis=0),
                 label=toolpath.name)
    fig.points(toolpath.points[:1], color=(0.1, 0.6, 0.2), size=5, label="start")
    fig.title(f"{toolpath.name} on the {surface.label}, {surface.map_name} map"
              f" ({surface.map_kind}), length {toolpath.length_3d:.4g}")
    return fig
