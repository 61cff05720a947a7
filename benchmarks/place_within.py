"""Way points within a radius on the paper's sphere rose, beside the exact placement, in one run.

For each transform and radius: the wall time of ``place`` through the way points exactly and
within R (the latter includes the exact solve it starts from), the alternation's own time and
cone programs, and ||K||^2 of both. Medians of ``--repeat`` runs::

    python benchmarks/place_within.py [--repeat 3] [--radius 0.5 1.0]
"""

from __future__ import annotations

import argparse
import statistics
import time
import warnings
from pathlib import Path

DATA = Path(__file__).resolve().parent.parent / "data" / "waypoints"


def run(transform: str, radius: float | None):
    """One placement of the rose on the 38.1 mm sphere; ``(placement, wall seconds)``."""
    from meshmap import make_surface
    from meshmap.patterns import make_pattern
    from meshmap.placement import place
    from meshmap.tables import read_points

    sphere = make_surface("sphere", {"R": 38.1})
    points = read_points(DATA / "paper-sphere-rose.csv")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        t0 = time.perf_counter()
        placed = place(make_pattern("rose", {}), sphere, points, project_waypoints_=True,
                       transform=transform, waypoint_radius=radius)
        return placed, time.perf_counter() - t0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--radius", type=float, nargs="+", default=[0.5, 1.0])
    parser.add_argument("--transforms", nargs="+", default=["affine", "similarity"])
    args = parser.parse_args()
    run("affine", None)  # imports and caches (cvxpy's first import is not timed)
    run("affine", 0.5)
    print(f"sphere rose (R = 38.1 mm), medians of {args.repeat} runs")
    print(f"{'transform':<11} {'R mm':>5} {'exact s':>8} {'within s':>9} {'cone s':>7}"
          f" {'programs':>8} {'||K||^2 exact':>14} {'||K||^2 within':>15} {'change':>8}"
          f" {'worst d/R':>13}")
    for transform in args.transforms:
        exact_times = []
        for _ in range(args.repeat):
            exact, wall = run(transform, None)
            exact_times.append(wall)
        for radius in args.radius:
            walls, cones = [], []
            for _ in range(args.repeat):
                placed, wall = run(transform, radius)
                walls.append(wall)
                cones.append(placed.within["solve_time"])
            worst = max(w["distance"] for w in placed.waypoints) / radius
            print(f"{transform:<11} {radius:>5g} {statistics.median(exact_times):>8.2f}"
                  f" {statistics.median(walls):>9.2f} {statistics.median(cones):>7.2f}"
                  f" {placed.within['rounds']:>8d} {exact.norm2:>14.7f} {placed.norm2:>15.7f}"
                  f" {100 * (placed.norm2 - exact.norm2) / exact.norm2:>7.2f}%"
                  f" {worst:>13.10f}")


if __name__ == "__main__":
    main()
