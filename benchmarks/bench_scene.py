"""The scene clean-up steps of ``meshmap fit`` at 1M and 5M points, beside the plain fit.

For each size (``--sizes``, default 1M and 5M) a scan of a sphere cap on its table is drawn
with :func:`meshmap.fitting.synthetic.part_on_table` (the table 60 % of the points, a clamp
5 %, three stray clusters 3 %, 1 % uniform outliers, noise 0.2 % of the radius 40, a random
pose). In one process, each timed as the median of ``--repeat`` (3) runs:

* ``fit``: :func:`meshmap.fitting.fit` on the whole scan, the baseline (what ``meshmap fit``
  does today, reading aside; its time depends on the family the table and part give);
* ``numpy pass``: one vectorised pass over the points (the squared distance of each to a
  point), a second baseline for the steps that are a few such passes;
* ``suggest``: :func:`meshmap.fitting.scene.suggest` on that fit (the report's suggestions);
* ``crop``, ``near``: the box and the ball about the part;
* ``remove_planes``: on the whole scan (the table found and removed);
* ``cluster``: on what ``remove_planes`` kept;
* ``fit after``: the fit of what ``cluster`` kept, with the radius error against the truth.

Open3D is imported before the timing starts. Machines here are noisy (two cores): read the
ratios to the baseline of the same run, not the absolute times.

    python benchmarks/bench_scene.py [--sizes 1e6,5e6] [--repeat 3]
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from meshmap._open3d import open3d
from meshmap.fitting import fit, scene
from meshmap.fitting.synthetic import part_on_table


def timed(repeat: int, job):
    """The median wall time of ``repeat`` runs of ``job()`` and its last result."""
    times, out = [], None
    for _ in range(repeat):
        t = time.perf_counter()
        out = job()
        times.append(time.perf_counter() - t)
    return statistics.median(times), out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="1e6,5e6")
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    open3d()
    print(f"{'points':>10} {'step':<14} {'seconds':>8} {'x fit':>6} {'x numpy':>8}  result")
    for n in (int(float(s)) for s in args.sizes.split(",")):
        for name, secs, base, floor, what in bench_size(n, args.repeat):
            print(f"{n:>10,} {name:<14} {secs:>8.2f} {secs / base:>6.2f}"
                  f" {secs / floor:>8.1f}  {what}")


def bench_size(n: int, repeat: int) -> list[tuple[str, float, float, float, str]]:
    """``(step, seconds, fit seconds, numpy seconds, result)`` rows for one size."""
    s = part_on_table(n, rotation="random", center=(10.0, -5.0, 3.0), seed=1)
    p = s.points
    base, result = timed(repeat, lambda: fit(p))
    rows = [("fit", base, f"{result.family}, {result.inlier_count / n:.1%} inliers")]
    floor, _ = timed(repeat, lambda: np.sum((p - p[0]) ** 2, axis=1))
    rows.append(("numpy pass", floor, ""))
    t, sug = timed(repeat, lambda: scene.suggest(p, result.inliers, result.family))
    rows.append(("suggest", t, ", ".join(x["option"].split()[0] for x in sug)))
    c, r = s.part.center, s.part.params["R"]
    t, st = timed(repeat, lambda: scene.crop(p, c - 1.2 * r, c + 1.2 * r))
    rows.append(("crop", t, f"removed {st.report['removed']:,}"))
    t, st = timed(repeat, lambda: scene.near(p, c, 1.2 * r))
    rows.append(("near", t, f"removed {st.report['removed']:,}"))
    t, planes = timed(repeat, lambda: scene.remove_planes(p))
    table = int(np.count_nonzero(s.label == 1))
    rows.append(("remove_planes", t,
                 f"removed {planes.report['removed']:,} (table {table:,})"))
    q = p[planes.keep]
    t, cl = timed(repeat, lambda: scene.clusters(q))
    rows.append(("cluster", t, f"removed {cl.report['removed']:,} of {len(q):,}"))
    kept = q[cl.keep]
    t, after = timed(repeat, lambda: fit(kept))
    err = abs(after.params.get("R", np.nan) - r) / r
    rows.append(("fit after", t, f"{after.family}, R relative error {err:.1e}"))
    return [(name, secs, base, floor, what) for name, secs, what in rows]

if __name__ == "__main__":
    main()
