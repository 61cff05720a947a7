"""Time of the nozzle clearance check on 100,000-sample paths, beside making the same path.

Three cases, each path made and checked ``--repeat`` times, interleaved (make, check, make,
check, ...), medians printed:

* the paper's hemisphere (R = 38.1): the spiral placed through the paper's way points with
  ``place`` (the baseline is that placement), a 30-degree nozzle 10 long: no collision, the
  common case;
* a bowl (the inside of a sphere of radius 10, chart at the bottom): a spiral climbing to 50
  degrees up, mapped with ``map_pattern`` (the baseline), the same nozzle: the rim enters the
  cone of most samples, and the mesh grows far to cover every tip's reach;
* a cone of 45 degrees (the funnel x^2 + y^2 = z^2), mapped, with a 44-degree nozzle: the
  surface runs within a degree of the nozzle's side everywhere, the search's worst case.

Goal: the check in well under the time of making the path: below half of it (below a tenth
of the placement's).

    python benchmarks/bench_clearance.py [--samples 100000] [--repeat 3] [--resolution 300]
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
import time
import warnings
from pathlib import Path

DATA = Path(__file__).resolve().parent.parent / "data" / "waypoints"


def cases(samples: int) -> dict:
    """Name -> (what the baseline is, a function making the path, half angle, length)."""
    from meshmap import make_pattern, make_surface, map_pattern
    from meshmap.placement import place
    from meshmap.tables import read_points

    sphere = make_surface("sphere", {"R": 38.1})
    waypoints = read_points(DATA / "paper-sphere-spiral.csv")
    bowl = make_surface("sphere", {"R": 10.0}, chart_center=[0, 0, -10])
    funnel = make_surface("cone", {"a": 1.0}, chart_center=[20, 0, 20])
    return {
        "hemisphere, placed spiral": (
            "place", lambda: place(make_pattern("spiral", {}), sphere, waypoints,
                                   project_waypoints_=True, samples=samples).toolpath, 30, 10),
        "bowl, spiral up the wall": (
            "map", lambda: map_pattern(bowl, make_pattern("spiral", {"alpha": 0.5}),
                                       (0, 6 * math.pi), samples=samples), 30, 10),
        "cone 45 deg, nozzle 44 deg": (
            "map", lambda: map_pattern(funnel, make_pattern("spiral", {"alpha": 0.5}),
                                       (0, 6 * math.pi), samples=samples), 44, 10),
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=100_000)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--resolution", type=int, default=300)
    args = ap.parse_args(argv)
    from meshmap.clearance import check_clearance

    warnings.simplefilter("ignore")  # the placement's notes
    print(f"nozzle clearance on {args.samples:,}-sample paths, median of {args.repeat} runs,"
          f" resolution {args.resolution}")
    print(f"{'case':28s} {'make':>5s} {'make s':>7s} {'check s':>8s} {'ratio':>6s}"
          f" {'local':>7s} {'global':>7s} {'delta':>7s} {'vertices':>9s}  goal")
    worst = 0.0
    for name, (kind, make, angle, length) in cases(args.samples).items():
        made, checked = [], []
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            path = make()
            made.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            found = check_clearance(path, angle, length, resolution=args.resolution)
            checked.append(time.perf_counter() - t0)
        m, c = statistics.median(made), statistics.median(checked)
        r = found.as_dict()
        worst = max(worst, c / m)
        goal = 0.1 if kind == "place" else 0.5
        print(f"{name:28s} {kind:>5s} {m:7.2f} {c:8.2f} {c / m:6.2f} {r['local']:7d}"
              f" {r['global']:7d} {found.tolerance:7.3f} {found.vertices:9,d}"
              f"  {'ok' if c / m < goal else 'MISSED'} (< {goal:g})")
    print(f"(make: the placement or the mapping that makes the path; delta: the depth of"
          f" intrusion always found; the largest ratio {worst:.2f})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
