"""A picture of a fit: the cloud coloured by residual over the fitted surface (``--png``)."""

from __future__ import annotations

import numpy as np

from meshmap.fitting.pipeline import Fit
from meshmap.preview import Figure

Array = np.ndarray

#: Largest number of cloud points drawn (a random subset beyond it).
MAX_DRAWN = 150_000


def _surface_patch(fit: Fit, points: Array, grid: int = 260) -> tuple[Array, Array]:
    """Samples of the fitted surface where the data are: a (u, v) grid kept near the data."""
    from scipy.spatial import cKDTree

    surface = fit.surface
    foot, _ = surface.project(points)
    uv = surface.inverse(foot)
    ok = np.all(np.isfinite(uv), axis=1)
    uv = uv[ok]
    lo, hi = uv.min(axis=0), uv.max(axis=0)
    span = np.maximum(hi - lo, 1e-12)
    gu, gv = np.meshgrid(np.linspace(lo[0], hi[0], grid), np.linspace(lo[1], hi[1], grid))
    g = np.column_stack([gu.ravel(), gv.ravel()])
    # keep grid nodes near the data (in scaled uv): within a few grid steps, or within the
    # data's own spacing where the points are sparser than the grid
    tree = cKDTree(uv / span)
    spacing = float(np.median(tree.query(uv / span, k=2)[0][:, 1])) if len(uv) > 1 else 0.0
    dist, _ = tree.query(g / span, k=1)
    g = g[dist < max(3.0 / grid, 2.0 * spacing)]
    g = g[surface.contains(g)]
    p, n, _ = surface.evaluate(g)
    good = np.all(np.isfinite(p), axis=1) & np.all(np.isfinite(n), axis=1)
    return p[good], n[good]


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
    """
    points = np.asarray(points, dtype=np.float64)
    rng = np.random.default_rng(seed)
    if len(points) > MAX_DRAWN:
        points = points[np.sort(rng.choice(len(points), MAX_DRAWN, replace=False))]
    r = fit.residuals(points)
    inl = np.abs(r) <= fit.threshold
    fig = Figure(width, height)
    sample = points[inl] if inl.any() else points
    if len(sample) > 20000:
        sample = sample[rng.choice(len(sample), 20000, replace=False)]
    sp, sn = _surface_patch(fit, sample)
    if len(sp):
        fig.surface(sp, sn, color=(0.80, 0.80, 0.84))
    lim = fit.threshold if fit.threshold > 0 else float(np.max(np.abs(r)) or 1.0)
    fig.points(points, values=np.clip(r, -lim, lim), cmap="coolwarm", vmin=-lim, vmax=lim,
               size=2, label="signed distance to the fit")
    if title is None:
        params = ", ".join(f"{k} = {v:.4g}" for k, v in fit.params.items())
        title = f"{fit.family}  {params}  rms {fit.rms:.3g}"
    fig.title(title)
    return fig.to_png()
