"""A picture of a fit: the cloud coloured by residual over the fitted surface (``--png``).

Drawn with matplotlib through :class:`meshmap.plot3d.Scene`: the surface's triangles and the
points in one depth-sorted collection, so the surface hides the points behind it.
"""

from __future__ import annotations

import numpy as np

from meshmap.fitting.pipeline import Fit

Array = np.ndarray

#: Largest number of cloud points drawn (a random subset beyond it).
MAX_DRAWN = 60_000
#: Grid of flat coordinates the surface is drawn from (per side).
GRID = 140


def _surface_mesh(fit: Fit, points: Array, grid: int = GRID) -> tuple[Array, Array, Array]:
    """Triangles of the fitted surface where the data are: the cells of a (u, v) grid whose
    corners all lie near the data. Returns the vertices, their normals and the faces."""
    from scipy.spatial import cKDTree

    surface = fit.surface
    foot, _ = surface.project(points)
    uv = surface.inverse(foot)
    uv = uv[np.all(np.isfinite(uv), axis=1)]
    if not len(uv):
        return np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64)
    lo, hi = uv.min(axis=0), uv.max(axis=0)
    span = np.maximum(hi - lo, 1e-12)
    gu, gv = np.meshgrid(np.linspace(lo[0], hi[0], grid), np.linspace(lo[1], hi[1], grid))
    g = np.column_stack([gu.ravel(), gv.ravel()])
    # keep grid nodes near the data (in scaled uv): within a few grid steps, or within the
    # data's own spacing where the points are sparser than the grid
    tree = cKDTree(uv / span)
    spacing = float(np.median(tree.query(uv / span, k=2)[0][:, 1])) if len(uv) > 1 else 0.0
    dist, _ = tree.query(g / span, k=1)
    keep = (dist < max(3.0 / grid, 2.0 * spacing)) & surface.contains(g)
    p, n = np.full((len(g), 3), np.nan), np.full((len(g), 3), np.nan)
    if np.any(keep):
        p[keep], n[keep], _ = surface.evaluate(g[keep])
    keep &= np.all(np.isfinite(p), axis=1) & np.all(np.isfinite(n), axis=1)
    index = np.arange(len(g)).reshape(grid, grid)
    a, b = index[:-1, :-1].ravel(), index[:-1, 1:].ravel()
    c, d = index[1:, 1:].ravel(), index[1:, :-1].ravel()
    cells = keep[a] & keep[b] & keep[c] & keep[d]
    faces = np.concatenate([np.column_stack([a, b, c])[cells], np.column_stack([a, c, d])[cells]])
    return p, n, faces


def fit_picture(fit: Fit, points: Array, *, title: str | None = None, seed: int = 0,
                width: int = 960, height: int = 720) -> bytes:
    """PNG bytes: the points coloured by signed residual over the fitted surface.

    Parameters
    ----------
    fit : Fit
        The result of :func:`meshmap.fitting.fit`.
    points : (n, 3) float
        The points that were fitted (a random subset of at most :data:`MAX_DRAWN` is drawn).
    title : str, optional
        The title line (default: family, parameters and RMS).
    seed : int
        Seed of the random subsets.
    width, height : int
        The picture's size in pixels.
    """
    from matplotlib import colormaps
    from matplotlib.cm import ScalarMappable
    from matplotlib.colors import Normalize

    from meshmap.plot3d import Scene, new_figure, png_bytes, view_toward

    points = np.asarray(points, dtype=np.float64)
    rng = np.random.default_rng(seed)
    if len(points) > MAX_DRAWN:
        points = points[np.sort(rng.choice(len(points), MAX_DRAWN, replace=False))]
    r = fit.residuals(points)
    inl = np.abs(r) <= fit.threshold
    sample = points[inl] if inl.any() else points
    if len(sample) > 20000:
        sample = sample[rng.choice(len(sample), 20000, replace=False)]
    vertices, normals, faces = _surface_mesh(fit, sample)
    a, b, c = (vertices[faces[:, k]] for k in range(3))
    cross = np.cross(b - a, c - a)
    area = np.linalg.norm(cross, axis=1)
    facing = np.divide(cross, area[:, None], out=np.zeros_like(cross), where=area[:, None] > 0)
    facing *= np.sign(np.sum(facing * normals[faces].sum(axis=1), axis=1))[:, None]
    scene = Scene(*view_toward(_outward(facing, (a + b + c) / 3), area))
    if len(faces):
        scene.mesh(vertices, faces, (0.80, 0.80, 0.84))
    lim = fit.threshold if fit.threshold > 0 else float(np.max(np.abs(r)) or 1.0)
    norm = Normalize(-lim, lim)
    cmap = colormaps["coolwarm"]
    scene.dots(points, cmap(norm(np.clip(r, -lim, lim))), size=3.5, lift=lim, sides=3)
    fig = new_figure(width, height)
    ax = fig.add_subplot(projection="3d")
    fig.subplots_adjust(left=0.0, right=0.9, bottom=0.02, top=0.93)
    scene.draw(ax)
    ax.set_xlabel("x"), ax.set_ylabel("y"), ax.set_zlabel("z")
    fig.colorbar(ScalarMappable(norm=norm, cmap=cmap), ax=ax, shrink=0.6, pad=0.08,
                 label="signed distance to the fit")
    if title is None:
        params = ", ".join(f"{k} = {v:.4g}" for k, v in fit.params.items())
        title = f"{fit.family}  {params}  rms {fit.rms:.3g}"
    fig.suptitle(title, fontsize=12)
    return png_bytes(fig)


def _outward(normals: Array, points: Array) -> Array:
    """The normals turned to face away from the cloud's centre (a closed or strongly curved
    scan is seen from outside)."""
    if not len(normals):
        return normals
    away = points - points.mean(axis=0)
    return np.where((np.sum(normals * away, axis=1) < 0)[:, None], -normals, normals)
