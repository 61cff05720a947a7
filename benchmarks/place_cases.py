"""Time and quality of ``place`` on the paper's cases and a few others, beside a baseline.

For each case: the solve's wall time (``Placement.solve_time``, the median of ``--repeat``
runs), the verdict, ||K||^2, the sum of squared misses E_cd, the worst goal miss, the
optimality status (``placement.optimality``, ``-`` on versions without it) and the method that
found it (``general``, ``separable`` or ``way points``). With ``--baseline CHECKOUT`` the same
cases run on another checkout of meshmap (a subprocess with ``PYTHONPATH=CHECKOUT``, one pass
of it after each pass of this one) and both columns are printed with the ratio of the times::

    git worktree add /tmp/place-baseline BASE     # BASE: an older commit or branch
    python benchmarks/place_cases.py --baseline /tmp/place-baseline [--repeat 3]

``--json`` prints one JSON object per case instead of the table (what the baseline's
subprocess answers); ``--cases`` picks cases by a substring of their names.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

DATA = Path(__file__).resolve().parent.parent / "data" / "waypoints"


def cases(seed: int, starts: int) -> dict:
    """Name -> a function that runs one placement."""
    from meshmap import make_surface
    from meshmap.patterns import make_pattern
    from meshmap.placement import Bound, place
    from meshmap.tables import read_points

    cyl = make_surface("cylinder", {"a": 1.0})
    sphere = make_surface("sphere", {"R": 38.1})
    fig2 = [Bound("z", -1, 2), Bound("y", 0.5, 1)]
    six_pi = (0, 6 * math.pi)
    kw: dict = {"seed": seed}
    if starts != 32:  # (so that the script also runs on versions without the option)
        kw["starts"] = starts

    def spiral(**params):
        return make_pattern("spiral", params)

    return {
        "Fig. 2, omega 1": lambda: place(spiral(alpha=1.0, omega=1.0), cyl, bounds=fig2,
                                         theta_range=six_pi, **kw),
        "Fig. 2, omega 2": lambda: place(spiral(alpha=1.0, omega=2.0), cyl, bounds=fig2,
                                         theta_range=six_pi, **kw),
        "Fig. 2, similarity": lambda: place(spiral(alpha=1.0, omega=2.0), cyl, bounds=fig2,
                                            theta_range=six_pi, transform="similarity", **kw),
        "Fig. 3, 4 way points": lambda: place(
            make_pattern("square_spiral", {"alpha": 1.0, "omega": 5.0}),
            make_surface("paraboloid", {"a": 1.0}), read_points(DATA / "paper-fig3-paraboloid.csv"),
            theta_range=(0, 4 * math.pi), project_waypoints_=True, **kw),
        "cone, 6 way points": lambda: place(
            spiral(), make_surface("cone", {"a": 1.0}), read_points(DATA / "paper-fig4-cone.csv"),
            project_waypoints_=True, **kw),
        "sphere, spiral": lambda: place(
            spiral(), sphere, read_points(DATA / "paper-sphere-spiral.csv"),
            project_waypoints_=True, **kw),
        "sphere, spiral, similarity": lambda: place(
            spiral(), sphere, read_points(DATA / "paper-sphere-spiral.csv"),
            project_waypoints_=True, transform="similarity", **kw),
        "sphere, rose": lambda: place(
            make_pattern("rose", {}), sphere, read_points(DATA / "paper-sphere-rose.csv"),
            project_waypoints_=True, **kw),
        "plane, 1 way point, rigid": lambda: place(
            spiral(alpha=0.02, omega=2.0), make_surface("plane", {}), [[0.5, 0.0, 0.0]],
            theta_range=six_pi, transform="rigid", **kw),
        "cylinder, 1 way point, inside": lambda: place(
            spiral(alpha=0.02, omega=2.0), cyl, [[1.0, 0.0, 0.5]],
            [Bound("z", -1, 2), Bound("y", -0.5, 0.5)], theta_range=six_pi,
            bounds_mode="inside", transform="rigid", **kw),
    }


def run_cases(seed: int, starts: int, repeat: int, pick: str | None) -> dict[str, dict]:
    """Run every case ``repeat`` times; name -> the last run's figures and every run's time."""
    out: dict[str, dict] = {}
    for name, run in cases(seed, starts).items():
        if pick and pick not in name:
            continue
        times = []
        for _ in range(repeat):
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                t0 = time.perf_counter()
                r = run()
                wall = time.perf_counter() - t0
            times.append(getattr(r, "solve_time", wall) or wall)
        report = r.as_dict()
        out[name] = {
            "times": times, "wall": wall, "verdict": r.verdict, "norm2": r.norm2,
            "E_cd": r.E_cd, "max_error": r.max_error, "method": getattr(r, "method", "-"),
            "optimality": (report.get("optimality") or {}).get("status", "-"),
        }
    return out


def _baseline(checkout: str, args: argparse.Namespace) -> dict[str, dict]:
    """One pass of the cases on another checkout of meshmap, in a subprocess."""
    cmd = [sys.executable, str(Path(__file__).resolve()), "--json", "--repeat", "1",
           "--seed", str(args.seed), "--starts", str(args.starts)]
    if args.cases:
        cmd += ["--cases", args.cases]
    env = dict(os.environ, PYTHONPATH=str(Path(checkout).resolve()))
    done = subprocess.run(cmd, env=env, cwd=tempfile.gettempdir(), capture_output=True,
                          text=True, check=True)
    rows = [json.loads(line) for line in done.stdout.splitlines() if line.startswith("{")]
    if not rows or not rows[0]["module"].startswith(str(Path(checkout).resolve())):
        raise SystemExit(f"the baseline did not run meshmap from {checkout}: {rows[:1]}")
    return {row["case"]: row for row in rows}


def _merge(runs: list[dict[str, dict]]) -> dict[str, dict]:
    """Passes -> each case's figures with every pass's times."""
    out: dict[str, dict] = {}
    for run in runs:
        for name, row in run.items():
            merged = out.setdefault(name, dict(row, times=[]))
            merged["times"] = merged["times"] + list(row["times"])
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--starts", type=int, default=32)
    ap.add_argument("--repeat", type=int, default=3, help="runs of each case (the median)")
    ap.add_argument("--baseline", metavar="CHECKOUT",
                    help="another checkout of meshmap to run the same cases on, beside")
    ap.add_argument("--cases", help="only the cases whose names contain this")
    ap.add_argument("--json", action="store_true", help="one JSON object per case")
    args = ap.parse_args(argv)
    import scipy.optimize  # noqa: F401  (imported once here, not inside the first timing)

    import meshmap

    if args.json:
        for name, row in run_cases(args.seed, args.starts, args.repeat, args.cases).items():
            print(json.dumps(dict(row, case=name, module=meshmap.__file__)), flush=True)
        return 0
    ours, theirs = [], []
    for _ in range(args.repeat):  # interleaved: each pass of ours, then one of the baseline
        ours.append(run_cases(args.seed, args.starts, 1, args.cases))
        if args.baseline:
            theirs.append(_baseline(args.baseline, args))
    now, before = _merge(ours), _merge(theirs)
    print(f"meshmap from {Path(meshmap.__file__).parent.parent}"
          + (f"; baseline {Path(args.baseline).resolve()}" if args.baseline else "")
          + f"; solve time, median of {args.repeat}")
    print(f"{'case':30s} {'time s':>7s} {'verdict':15s} {'||K||^2':>11s} {'E_cd':>8s}"
          f" {'miss':>7s} {'optimality':10s} {'method':10s}"
          + (f" | {'base s':>7s} {'ratio':>6s} {'verdict':15s} {'||K||^2':>11s} {'E_cd':>8s}"
             f" {'method':10s}" if args.baseline else ""))
    for name, row in now.items():
        t = statistics.median(row["times"])
        line = (f"{name:30s} {t:7.3f} {row['verdict']:15s} {row['norm2']:11.8g}"
                f" {row['E_cd']:8.4g} {row['max_error']:7.1e} {row['optimality']:10s}"
                f" {row['method']:10s}")
        if name in before:
            b = before[name]
            tb = statistics.median(b["times"])
            line += (f" | {tb:7.3f} {t / tb:6.3f} {b['verdict']:15s} {b['norm2']:11.8g}"
                     f" {b['E_cd']:8.4g} {b['method']:10s}")
        print(line, flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
