"""The part of a surface around a path, as a triangle mesh.

Pictures, 3D files and the clearance of a nozzle need the surface near the path, not the whole
(often infinite) quadric: :func:`surface_patch` grids the chart over the flat box of the path
grown by a margin, keeps the cells inside the chart's domain and splits each in two triangles.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from meshmap.errors import ParameterError
from meshmap.limits import MAX_PATCH_RESOLUTION, check_count
from meshmap.surface import Array, Surface

__all__ = ["MAX_PATCH_RESOLUTION", "Patch", "surface_patch"]

#: Memory a grid vertex takes: point, normal, flat coordinates and the Jacobian, float64.
_VERTEX_BYTES = 8 * (3 + 3 + 2 + 6)


@dataclass(frozen=True, eq=False)
class Patch:
    """A triangle mesh of part of a surface, with the chart's flat coordinates.

    Attributes
    ----------
    vertices, normals : (m, 3) float
        Points on the surface and their unit outward normals.
    uv : (m, 2) float
        Flat coordinates of the vertices.
    faces : (f, 3) int
        Triangles, counter-clockwise in the flat coordinates (so their normals agree with
        the surface's where the chart keeps orientation).
    """

    vertices: Array
    normals: Array
    uv: Array
    faces: NDArray[np.int64]


def surface_patch(surface: Surface, uv: ArrayLike, margin: float | None = None,
                  resolution: int = 120) -> Patch:
    """The surface around the flat points ``uv``, as a triangle mesh.

    Parameters
    ----------
    surface : Surface
        The surface, with the chart ``uv`` are in.
    uv : (n, 2) float
        Flat points the patch must cover (a toolpath's ``uv``).
    margin : float, optional
        How far the patch reaches beyond the box of ``uv``, in flat units (default: a tenth of
        the box's larger side, at least a hundredth of the surface's size).
    resolution : int
        Grid cells along the box's larger side (2 to :data:`MAX_PATCH_RESOLUTION`); the
        cells are square.

    Returns
    -------
    Patch
        The grid's vertices inside the chart's domain (with finite normals) and the
        triangles of the cells whose four corners are all kept.

    Raises
    ------
    ParameterError
        A resolution out of range, a negative or non-finite margin, or no cell inside the
        domain.

    Examples
    --------
    >>> from meshmap import make_surface
    >>> sphere = make_surface("sphere", {"R": 1.0})
    >>> patch = surface_patch(sphere, [[-0.2, -0.2], [0.2, 0.2]], resolution=10)
    >>> bool(np.allclose(np.linalg.norm(patch.vertices, axis=1), 1.0))
    True
    """
    res = check_count(resolution, "patch resolution", minimum=2, limit=MAX_PATCH_RESOLUTION,
                      bytes_each=MAX_PATCH_RESOLUTION * _VERTEX_BYTES)
    flat = np.asarray(uv, dtype=np.float64).reshape(-1, 2)
    flat = flat[np.all(np.isfinite(flat), axis=1)]
    if not len(flat):
        raise ParameterError("a surface patch needs at least one finite flat point")
    lo, hi = flat.min(axis=0), flat.max(axis=0)
    side = float(np.max(hi - lo))
    if margin is None:
        margin = max(0.1 * side, 0.01 * surface.size)
    if not (np.isfinite(margin) and margin >= 0):
        raise ParameterError(f"the patch margin must be a length >= 0, got {margin!r}")
    lo, hi = lo - margin, hi + margin
    step = float(np.max(hi - lo)) / res
    if not step > 0:
        raise ParameterError("a surface patch needs a flat box of some size (add a margin)")
    nu, nv = (np.ceil((hi - lo) / step).astype(int) + 1).tolist()
    gu = np.linspace(lo[0], lo[0] + (nu - 1) * step, nu)
    gv = np.linspace(lo[1], lo[1] + (nv - 1) * step, nv)
    grid = np.stack(np.meshgrid(gu, gv, indexing="xy"), axis=-1).reshape(-1, 2)
    keep = surface.contains(grid)
    points = np.full((len(grid), 3), np.nan)
    normals = np.full((len(grid), 3), np.nan)
    if np.any(keep):
        points[keep], normals[keep], _ = surface.evaluate(grid[keep])
    keep &= np.all(np.isfinite(points), axis=1) & np.all(np.isfinite(normals), axis=1)
    index = np.arange(len(grid)).reshape(nv, nu)
    a, b = index[:-1, :-1].ravel(), index[:-1, 1:].ravel()
    c, d = index[1:, 1:].ravel(), index[1:, :-1].ravel()
    cells = keep[a] & keep[b] & keep[c] & keep[d]
    if not np.any(cells):
        raise ParameterError(
            f"no part of the {surface.label} around the path lies in the"
            f" {surface.map_name} map's domain ({surface.domain().description})")
    faces = np.concatenate([np.column_stack([a, b, c])[cells],
                            np.column_stack([a, c, d])[cells]])
    used = np.zeros(len(grid), dtype=bool)
    used[faces.ravel()] = True
    renumber = np.cumsum(used) - 1
    return Patch(vertices=points[used], normals=normals[used], uv=grid[used],
                 faces=renumber[faces].astype(np.int64))
