"""Placement speed and quality: meshmap's ``place`` beside a finite-difference SLSQP stand-in.

The Fig. 2 problem (unit cylinder; spiral alpha = 1, theta in [0, 6 pi]; z in [-1, 2],
y in [0.5, 1]; min ||K||^2), at 2000 samples, in one run:

* the stand-in for the paper's ``fmincon`` (:mod:`fmincon_standin`): SLSQP with finite
  differences from 10 random starts, ``literal`` (equalities on the sampled max/min of z and y)
  and ``reformulated`` (the sine branch fixed by hand: max v = pi/2, min v = pi/6);
* meshmap: ``place`` with seeds 0..9, each run its own screening, polish and refinement.
  Fig. 2 is separable (z depends on u only, y on v only), so meshmap re-aims each row of K
  by a global search over its direction (:mod:`meshmap.placement.separable`); the row
  "general solver" is the same runs with that step switched off, as a problem whose goals
  couple the rows would be solved.

Each is judged against the global optimum of :mod:`fig2_reference` (a dense search over each
row of K): *feasible* when every bound is met to 1e-6 on the samples (stand-in) or on the
continuous path (meshmap), *global* when also ||K||^2 is within 1e-6 of the optimum. Times are
medians per run (meshmap) and per start (stand-in).

The goal is a meshmap run in under a tenth of the time of a run of 10 starts of the
reformulated stand-in. So the ratio printed first is meshmap's median run over 10 of the
stand-in's median starts; the ratio to a single start follows.

    python benchmarks/bench_place.py [--omega 1] [--runs 10] [--no-general]
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
import time
import warnings
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from fig2_reference import fig2_global
from fmincon_standin import run_standin


def run_meshmap(omega: float, runs: int, samples: int, general: bool = False) -> list[dict]:
    """``place`` on Fig. 2 with seeds 0..runs-1: time, ||K||^2, worst bound error each
    (``general``: without the separable step)."""
    from meshmap import make_surface
    from meshmap.patterns import make_pattern
    from meshmap.placement import Bound, place, solver

    separable_rows = solver.separable_rows
    if general:
        solver.separable_rows = lambda problem, p: None

    surface = make_surface("cylinder", {"a": 1.0})
    pattern = make_pattern("spiral", {"alpha": 1.0, "omega": omega})
    bounds = [Bound("z", -1, 2), Bound("y", 0.5, 1)]
    out = []
    for seed in range(runs):
        t0 = time.perf_counter()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the optimum flattens M (reported by place)
            placed = place(pattern, surface, bounds=bounds, theta_range=(0, 6 * math.pi),
                           solver_samples=samples, seed=seed)
        out.append({"time": time.perf_counter() - t0, "norm2": placed.norm2,
                    "error": placed.max_error})
    solver.separable_rows = separable_rows
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--omega", type=float, default=1.0)
    ap.add_argument("--runs", type=int, default=10)
    ap.add_argument("--samples", type=int, default=2000)
    ap.add_argument("--no-general", action="store_true",
                    help="skip the runs without the separable step (slow)")
    args = ap.parse_args(argv)
    best = fig2_global(args.omega, n_phi=20000, n_theta=4000)["norm2"]
    print(f"Fig. 2, omega = {args.omega:g}, {args.samples} samples; global ||K||^2 = {best:.10f}")
    rows = []
    for form in ("literal", "reformulated"):
        res = run_standin(form, args.omega, starts=args.runs, samples=args.samples)
        feasible = [r for r in res if r["feasible"]]
        glob = [r for r in feasible if abs(r["norm2"] - best) <= 1e-6 * best]
        med = statistics.median(r["time"] for r in res)
        worst = max((r["constraint_error"] for r in feasible), default=math.nan)
        rows.append((f"stand-in {form}", len(feasible), len(glob), med, worst,
                     sum(r["time"] for r in res)))
    runs = {"meshmap place": run_meshmap(args.omega, args.runs, args.samples)}
    if not args.no_general:
        runs["  general solver"] = run_meshmap(args.omega, args.runs, args.samples, True)
    for name, ours in runs.items():
        feasible = [r for r in ours if r["error"] <= 1e-6]
        glob = [r for r in feasible if abs(r["norm2"] - best) <= 1e-6 * best]
        rows.append((name, len(feasible), len(glob),
                     statistics.median(r["time"] for r in ours), max(r["error"] for r in ours),
                     sum(r["time"] for r in ours)))
    print(f"{'solver':24s} {'feasible':>9s} {'global':>7s} {'median s':>9s} {'total s':>8s}"
          f" {'worst error':>12s}")
    for name, nf, ng, med, err, total in rows:
        print(f"{name:24s} {nf:>5d}/{args.runs:<3d} {ng:>4d}/{args.runs:<2d} {med:9.3f}"
              f" {total:8.2f} {err:12.2e}")
    start = rows[1][3]
    for name, _, _, med, _, _ in rows[2:]:
        print(f"{name.strip()}: median run / 10 reformulated stand-in starts"
              f" {med / (10 * start):.3f}x (goal: below 0.1x); / one start {med / start:.2f}x")
    ours = runs["meshmap place"]
    print(f"spread of meshmap's ||K||^2 over the runs"
          f" {max(r['norm2'] for r in ours) - min(r['norm2'] for r in ours):.2e}")
    print("worst error: the largest bound miss of the feasible runs (stand-in: on its samples;"
          " meshmap: on the continuous path)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
