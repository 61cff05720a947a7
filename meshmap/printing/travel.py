"""Travel that cannot hit the part: how high the nozzle must pass between two points.

A straight travel between pieces at the height of its ends cuts through a dome between
them. :class:`HeightField` bounds, from the surface itself, the highest point of the surface
under any horizontal line: the surface around the path is gridded
(:func:`meshmap.patch.surface_patch`), its vertices binned in XY on a square grid of side
``b = 2 (r + delta)`` (``r`` the nozzle's radius, ``delta`` the patch's longest edge), each bin
keeping its highest vertex. A travel's XY line is sampled at spacing at most ``b``; at each
sample the highest vertex of the 3 x 3 bins around it, plus ``delta``, bounds every surface
point of the patch within ``r`` of the line horizontally:

* a line point is within ``b / 2`` of a sample, a surface point within ``r`` of it horizontally
  is within ``delta`` of a vertex (a cell's corner; ``delta`` is twice what a cell small
  against the curvature needs), so that vertex lies within ``r + b / 2 + delta = b`` of the
  sample: in the 3 x 3 bins around the sample's bin;
* the surface point is at most ``delta`` above that vertex.

The bound is conservative by at most about ``3 b`` times the slope of the surface under the
line. It covers the surface patch (the path's flat box grown by a margin), not the parts of
an infinite surface far from the path.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from meshmap.patch import MAX_PATCH_RESOLUTION, surface_patch
from meshmap.surface import Array, Surface

__all__ = ["HeightField", "height_field"]

#: The patch's cells are at most about the nozzle's radius across, and at most this many.
MAX_CELLS = 1000
MIN_CELLS = 32
#: The most bins along each side of the height field.
MAX_BINS = 2000


@dataclass(frozen=True, eq=False)
class HeightField:
    """The highest surface vertex in each square bin of the XY plane.

    Attributes
    ----------
    lo : (2,) float
        XY of the corner of bin (0, 0).
    bin : float
        The bins' side, ``2 (radius + slack)``.
    top : (ny, nx) float
        The highest vertex in each bin (-inf for an empty bin), padded by one empty bin on
        every side.
    slack : float
        ``delta``: the patch's longest edge, added to every height.
    peak : float
        The highest vertex of the patch plus ``slack``.
    """

    lo: Array
    bin: float
    top: Array
    slack: float
    peak: float

    def highest(self, xy: Array) -> Array:
        """(m,) an upper bound of the surface's height within the radius of each XY point
        (-inf where no part of the patch is near)."""
        xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        ij = np.floor((xy - self.lo) / self.bin).astype(np.int64)
        ny, nx = self.top.shape
        out = np.full(len(xy), -np.inf)
        for di in (-1, 0, 1):
            for dj in (-1, 0, 1):
                i, j = ij[:, 0] + di, ij[:, 1] + dj
                ok = (i >= 0) & (i < nx) & (j >= 0) & (j < ny)
                out[ok] = np.maximum(out[ok], self.top[j[ok], i[ok]])
        return out + self.slack

    def along(self, starts: Array, ends: Array, chunk: int = 1 << 20) -> Array:
        """(t,) an upper bound of the surface's height within the radius of each horizontal
        line from ``starts[k]`` to ``ends[k]`` ((t, 2) XY), -inf where none is near."""
        starts = np.asarray(starts, dtype=np.float64).reshape(-1, 2)
        ends = np.asarray(ends, dtype=np.float64).reshape(-1, 2)
        length = np.linalg.norm(ends - starts, axis=1)
        count = np.ceil(length / self.bin).astype(np.int64) + 1  # spacing <= bin
        out = np.full(len(starts), -np.inf)
        total = np.cumsum(count)
        first = 0
        while first < len(starts):  # chunks of about `chunk` samples
            done = int(total[first - 1]) if first else 0
            last = max(first + 1, int(np.searchsorted(total, done + chunk, side="right")))
            c = count[first:last]
            owner = np.repeat(np.arange(len(c)), c)
            offset = np.cumsum(c) - c
            step = np.arange(len(owner)) - offset[owner]
            frac = step / np.maximum(c[owner] - 1, 1)
            a, b = starts[first:last][owner], ends[first:last][owner]
            heights = self.highest(a + frac[:, None] * (b - a))
            out[first:last] = np.maximum.reduceat(heights, offset)
            first = last
        return out


def height_field(surface: Surface, uv: Array, radius: float) -> HeightField:
    """The :class:`HeightField` of the surface around the flat points ``uv`` (a path's), for
    a nozzle of radius ``radius``.

    The patch reaches a tenth of the path's flat extent (at least a hundredth of the
    surface's size, and four bins) beyond it; its cells are about ``radius`` across (between
    :data:`MIN_CELLS` and :data:`MAX_CELLS` along the larger side).

    Examples
    --------
    >>> from meshmap import make_surface
    >>> dome = make_surface("sphere", {"R": 10.0})
    >>> field = height_field(dome, np.array([[-3.0, 0.0], [3.0, 0.0]]), 0.2)
    >>> bool(field.along(np.array([[-3.0, 0.0]]), np.array([[3.0, 0.0]]))[0] >= 10.0)
    True
    """
    flat = np.asarray(uv, dtype=np.float64).reshape(-1, 2)
    side = float(np.max(np.ptp(flat, axis=0))) if len(flat) else 0.0
    margin = max(0.1 * side, 0.01 * surface.size, 8 * radius)
    cells = int(np.clip(np.ceil((side + 2 * margin) / max(radius, 1e-12)), MIN_CELLS,
                        min(MAX_CELLS, MAX_PATCH_RESOLUTION)))
    patch = surface_patch(surface, flat, margin=margin, resolution=cells)
    v, f = patch.vertices, patch.faces
    edges = np.concatenate([v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 1]],
                            v[f[:, 0]] - v[f[:, 2]]])
    slack = float(np.max(np.linalg.norm(edges, axis=1)))
    extent = float(np.max(np.ptp(v[:, :2], axis=0)))
    size = max(2 * (radius + slack), extent / MAX_BINS)  # larger bins only widen the bound
    lo = v[:, :2].min(axis=0) - size  # one empty bin of padding on every side
    ij = np.floor((v[:, :2] - lo) / size).astype(np.int64)
    nx, ny = int(ij[:, 0].max()) + 2, int(ij[:, 1].max()) + 2
    top = np.full((ny, nx), -np.inf)
    np.maximum.at(top, (ij[:, 1], ij[:, 0]), v[:, 2])
    return HeightField(lo=lo, bin=size, top=top, slack=slack,
                       peak=float(v[:, 2].max()) + slack)
