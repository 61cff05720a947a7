"""Point + normal + Jacobian for 1M (u, v) on each surface, beside bare numpy.

For every surface's default (``auto``) map, ``Surface.evaluate`` is timed against a bare numpy
evaluation of the same formula written out here, in the same run; the bare result is checked
to agree (so both compute the same thing). Goal (foundation issue): within 2x of bare numpy.
Machines here are noisy: medians of several runs are quoted, and the ratio is what counts.

    python benchmarks/bench_surfaces.py [--n 1000000] [--repeat 5]
"""

from __future__ import annotations

import argparse
import math
import statistics
import time

import numpy as np

from meshmap import make_surface


def _unit_normal(du, dv):
    n = np.cross(du, dv)
    return n / np.linalg.norm(n, axis=-1, keepdims=True)


# Bare numpy versions of each default map, standard position -------------------------------
def bare_plane(uv, p):
    pts = np.column_stack([uv, np.zeros(len(uv))])
    du = np.broadcast_to([1.0, 0.0, 0.0], pts.shape)
    dv = np.broadcast_to([0.0, 1.0, 0.0], pts.shape)
    return pts, _unit_normal(du, dv), np.stack([du, dv], -1)


def bare_sphere_stereographic(uv, p):
    """Stereographic about the north pole, unit scale there: x = 4R^2 xi / (4R^2 + rho^2)."""
    r = p["R"]
    u, v = uv[:, 0], uv[:, 1]
    q = 4 * r * r
    den = q + u * u + v * v
    x, y = q * u / den, q * v / den
    z = r * (q - u * u - v * v) / den
    d2 = den * den
    du = np.column_stack([q * (den - 2 * u * u) / d2, -2 * q * u * v / d2, -4 * r * q * u / d2])
    dv = np.column_stack([-2 * q * u * v / d2, q * (den - 2 * v * v) / d2, -4 * r * q * v / d2])
    return np.column_stack([x, y, z]), _unit_normal(du, dv), np.stack([du, dv], -1)


BARE = {
    ("plane", "identity"): bare_plane,
    ("sphere", "stereographic"): bare_sphere_stereographic,
}


def median_time(fn, repeat):
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=1_000_000)
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    from meshmap import SURFACES

    rng = np.random.default_rng(0)
    print(f"point + normal + Jacobian, {args.n:,} (u, v), median of {args.repeat} runs")
    print(f"{'surface':<34}{'map':<15}{'meshmap ms':>11}{'bare ms':>9}{'ratio':>7}  goal <= 2")
    for kind, cls in SURFACES.items():
        for params in cls.EXAMPLES:
            surface = make_surface(kind, params)
            key = (kind, surface.map_name)
            if key not in BARE:
                continue
            (u0, u1), (v0, v1) = surface.chart.sample_box()
            uv = np.column_stack([rng.uniform(u0, u1, args.n), rng.uniform(v0, v1, args.n)])
            ours = surface.evaluate(uv)
            bare = BARE[key](uv, surface.shape.params)
            for a, b in zip(ours, bare):
                err = np.max(np.abs(a - b))
                assert err < 1e-9 * max(1.0, surface.size), f"{key}: results differ by {err}"
            t_ours = median_time(lambda: surface.evaluate(uv), args.repeat)
            t_bare = median_time(lambda: BARE[key](uv, surface.shape.params), args.repeat)
            ratio = t_ours / t_bare
            label = f"{kind}({', '.join(f'{k}={v:g}' for k, v in params.items())})"
            verdict = "ok" if ratio <= 2 else "MISS"
            print(f"{label:<34}{surface.map_name:<15}{1e3 * t_ours:>11.1f}{1e3 * t_bare:>9.1f}"
                  f"{ratio:>7.2f}  {verdict}")


if __name__ == "__main__":
    main()
