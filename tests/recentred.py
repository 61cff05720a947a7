"""A shared step of the property tests: a posed surface whose chart is centred off its default."""

from __future__ import annotations

import numpy as np

from meshmap import make_surface


def recentred_surface(kind: str, params: dict, rotation: np.ndarray, centre: np.ndarray,
                      rng: np.random.Generator, n: int = 64):
    """The surface with its chart centre at a random point of the default chart's regular
    region (half-way into its sample box), and ``n`` random flat samples of the new chart."""
    base = make_surface(kind, params, rotation=rotation, center=centre)
    (u0, u1), (v0, v1) = base.chart.sample_box()
    uv_c = np.array([rng.uniform(u0, u1), rng.uniform(v0, v1)]) * 0.5
    surface = make_surface(kind, params, rotation=rotation, center=centre,
                           chart_center=base.point(uv_c))
    (u0, u1), (v0, v1) = surface.chart.sample_box()
    uv = np.stack([rng.uniform(u0, u1, n), rng.uniform(v0, v1, n)], -1)
    return surface, uv
