"""Time and quality of ``place`` on the paper's cases and a few others, beside a baseline.

For each case: the solve's wall time (``Placement.solve_time``, the median of ``--repeat``
runs after one untimed run, so that first calls' imports and caches are not timed, here or in
the baseline), the verdict, ||K||^2, the sum of squared misses E_cd, the worst goal miss, the
optimality status (``placement.optimality``, ``-`` on versions without it) and the method that
found it (``general``, ``separable`` or ``way points``). With ``--baseline CHECKOUT`` the same
cases run on another checkout of meshmap (a subprocess with ``PYTHONPATH=CHECKOUT``, one pass
of it after each pass of this one) and both columns are printed with the ratio of the times::

    git worktree add /tmp/place-baseline BASE     # BASE: an older commit or branch
    python benchmarks/place_cases.py --baseline /tmp/place-baseline [--repeat 3]

``--json`` prints one JSON object per case instead of the table (what the baseline's
subprocess answers); ``--cases`` picks cases by a substring of their names. ``--random N``
adds N random placements through one to three way points (at most as many as fix K, so the
dense grid covers every theta), made from a known K on seven kinds of surface, three patterns,
affine and similarity, and prints the median time of each group (transform and count of way
points) beside the baseline's, with the largest relative difference of ||K||^2.
``--infeasible`` adds two slow placements whose goals cannot be met, each beside a feasible
neighbour.
``--bounded N`` adds N random placements through one or two way points under a z bound that
cuts into their free path (:func:`bounded_cases`; exact and inside, some infeasible): the
robustness of the general search with bounds, case by case beside the baseline.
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
    # a small sphere and three points near its bottom: every theta on the dense grid
    small = make_surface("sphere", {"R": 2.0})
    few = [[2 * math.sin(a) * math.cos(b), 2 * math.sin(a) * math.sin(b), -2 * math.cos(a)]
           for a, b in [(0.3, 0.2), (0.5, 2.0), (0.4, 4.0)]]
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
        "Fig. 4, with its bounds": lambda: place(
            make_pattern("square_spiral", {"alpha": 1.0, "omega": 5.0}),
            make_surface("cone", {"a": 1.0}), read_points(DATA / "paper-fig4-cone.csv"),
            [Bound("z", 1.07, 2.8), Bound("y", -0.67, 1.4)], theta_range=(0, 4 * math.pi),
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
        "sphere, 3 way points": lambda: place(
            spiral(), small, few, theta_range=six_pi, **kw),
        "sphere, 2 way points, simil.": lambda: place(
            spiral(), small, few[:2], theta_range=six_pi, transform="similarity", **kw),
        "plane, 1 way point, rigid": lambda: place(
            spiral(alpha=0.02, omega=2.0), make_surface("plane", {}), [[0.5, 0.0, 0.0]],
            theta_range=six_pi, transform="rigid", **kw),
        "cylinder, 1 way point, inside": lambda: place(
            spiral(alpha=0.02, omega=2.0), cyl, [[1.0, 0.0, 0.5]],
            [Bound("z", -1, 2), Bound("y", -0.5, 0.5)], theta_range=six_pi,
            bounds_mode="inside", transform="rigid", **kw),
    }


#: The random placements' surfaces and patterns (with their parameters).
RANDOM_SURFACES = ("plane", "sphere", "ellipsoid", "paraboloid", "hyperbolic-paraboloid",
                   "cylinder", "cone")
RANDOM_PATTERNS = (("spiral", {"alpha": 0.1, "omega": 1.0}), ("rose", {"alpha": 0.3}),
                   ("square_spiral", {"alpha": 0.1, "omega": 1.0}))


def infeasible_cases() -> dict:
    """Name -> a function that runs one of two slow infeasible placements (``--infeasible``):
    a rigid spiral 0.75 across through a way point of the unit cylinder, kept inside a band
    0.4 wide, and a spiral through two way points near a sphere's bottom kept under a z bound
    its path must cross; and beside each a feasible neighbour, what a compromise's time is
    measured against (the band 0.8 wide, the z bound 0.1 higher)."""
    from meshmap import make_surface
    from meshmap.patterns import make_pattern
    from meshmap.placement import Bound, place

    sphere = make_surface("sphere", {"R": 2.0})
    two = [[2 * math.sin(a) * math.cos(b), 2 * math.sin(a) * math.sin(b), -2 * math.cos(a)]
           for a, b in [(0.3, 0.2), (0.5, 2.0)]]
    return {
        "cylinder band, rigid": lambda: place(
            make_pattern("spiral", {"alpha": 0.02, "omega": 2.0}),
            make_surface("cylinder", {"a": 1.0}), [[1.0, 0.0, 0.5]], [Bound("y", -0.2, 0.2)],
            theta_range=(0, 6 * math.pi), bounds_mode="inside", transform="rigid"),
        "cylinder band 0.8, feasible": lambda: place(
            make_pattern("spiral", {"alpha": 0.02, "omega": 2.0}),
            make_surface("cylinder", {"a": 1.0}), [[1.0, 0.0, 0.5]], [Bound("y", -0.4, 0.4)],
            theta_range=(0, 6 * math.pi), bounds_mode="inside", transform="rigid"),
        "sphere, 2 way points, z bound": lambda: place(
            make_pattern("spiral", {}), sphere, two, [Bound("z", -2, -1.6)],
            theta_range=(0, 6 * math.pi), bounds_mode="inside"),
        "sphere, z bound -1.5, feasible": lambda: place(
            make_pattern("spiral", {}), sphere, two, [Bound("z", -2, -1.5)],
            theta_range=(0, 6 * math.pi), bounds_mode="inside"),
    }


def random_cases(count: int, seed: int) -> dict:
    """Name -> a function that runs one of ``count`` random placements (module doc)."""
    import numpy as np

    from meshmap import make_surface
    from meshmap.patterns import make_pattern
    from meshmap.placement import place
    from meshmap.surfaces import shape_class

    out = {}
    for i in range(count):
        rng = np.random.default_rng(seed + i)
        kind = RANDOM_SURFACES[i % len(RANDOM_SURFACES)]
        surface = make_surface(kind, {} if kind == "plane"
                               else shape_class(kind).random_params(1.0, rng))
        name, params = RANDOM_PATTERNS[i % len(RANDOM_PATTERNS)]
        pattern = make_pattern(name, params)
        transform = ("affine", "similarity")[(i // 3) % 2]
        k = 1 + i % (3 if transform == "affine" else 2)
        theta_range = (0.0, 2 * math.pi)
        M, T = rng.normal(size=(2, 2)), rng.normal(scale=0.3, size=2)
        uv = pattern(rng.uniform(*theta_range, size=k)) @ M.T + T
        points = surface.point(uv)
        out[f"random {i}: {transform} k={k}"] = (
            lambda p=pattern, s=surface, w=points, t=transform:
            place(p, s, w, theta_range=theta_range, transform=t))
    return out


def bounded_cases(count: int, seed: int) -> dict:
    """Name -> a function that runs one of ``count`` random placements under a z bound
    (``--bounded``): a spiral through one or two random points of a sphere, a paraboloid or a
    cylinder, its z range cut to below 85% of the way points' own optimum's (and reaching 0.1
    below it, or half way to the paraboloid's vertex), exact or inside. Some are infeasible."""
    import numpy as np

    from meshmap import make_surface
    from meshmap.patterns import make_pattern
    from meshmap.placement import Bound, place

    out = {}
    pattern = make_pattern("spiral", {"alpha": 0.1, "omega": 1.0})
    theta_range = (0.0, 2 * math.pi)
    for i in range(count):
        rng = np.random.default_rng(seed + 100 + i)
        kind = ("sphere", "paraboloid", "cylinder")[i % 3]
        surface = make_surface(kind, {"R": 2.0} if kind == "sphere" else {"a": 1.0})
        k = 1 + i % 2
        points = surface.point(rng.normal(scale=0.4, size=(k, 2)))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            free = place(pattern, surface, points, theta_range=theta_range)
        z = free.path.points[:, 2]
        lo, hi = float(z.min()), float(z.max())
        low = 0.5 * lo if kind == "paraboloid" else lo - 0.1
        mode = ("exact", "inside")[(i // 3) % 2]
        out[f"bounded {i}: {kind} k={k} {mode}"] = (
            lambda s=surface, w=points, b=Bound("z", low, hi - 0.15 * (hi - lo)), m=mode:
            place(pattern, s, w, [b], theta_range=theta_range, bounds_mode=m))
    return out


def run_cases(seed: int, starts: int, repeat: int, pick: str | None, random: int = 0,
              infeasible: bool = False, bounded: int = 0) -> dict[str, dict]:
    """Run every case ``repeat`` times; name -> the last run's figures and every run's time."""
    out: dict[str, dict] = {}
    todo = dict(cases(seed, starts), **(infeasible_cases() if infeasible else {}),
                **random_cases(random, seed), **bounded_cases(bounded, seed))
    for name, run in todo.items():
        if pick and pick not in name:
            continue
        times = []
        with warnings.catch_warnings():  # untimed: first calls import and cache what later
            warnings.simplefilter("ignore")  # ones reuse, in this process and a baseline's
            run()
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
           "--seed", str(args.seed), "--starts", str(args.starts), "--random", str(args.random),
           "--bounded", str(args.bounded)]
    if args.infeasible:
        cmd.append("--infeasible")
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
    ap.add_argument("--random", type=int, default=0, metavar="N",
                    help="N random placements through one to three way points besides")
    ap.add_argument("--bounded", type=int, default=0, metavar="N",
                    help="N random placements through way points under a z bound besides")
    ap.add_argument("--infeasible", action="store_true",
                    help="two slow infeasible placements besides, each with a feasible neighbour")
    args = ap.parse_args(argv)
    import scipy.optimize  # noqa: F401  (imported once here, not inside the first timing)

    import meshmap

    if args.json:
        for name, row in run_cases(args.seed, args.starts, args.repeat, args.cases,
                                   args.random, args.infeasible, args.bounded).items():
            print(json.dumps(dict(row, case=name, module=meshmap.__file__)), flush=True)
        return 0
    ours, theirs = [], []
    for _ in range(args.repeat):  # interleaved: each pass of ours, then one of the baseline
        ours.append(run_cases(args.seed, args.starts, 1, args.cases, args.random,
                              args.infeasible, args.bounded))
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
        if not name.startswith("random "):
            print(line, flush=True)
    if args.random:
        _random_summary(now, before)
    return 0


def _random_summary(now: dict[str, dict], before: dict[str, dict]) -> None:
    """The random placements' median time by group, beside the baseline's."""
    groups: dict[str, list[str]] = {}
    for name in now:
        if name.startswith("random "):
            groups.setdefault(name.split(": ")[1], []).append(name)
    print(f"random placements: {sum(map(len, groups.values()))}, median solve time by group"
          + ("; largest relative ||K||^2 difference from the baseline" if before else ""))
    for group, names in sorted(groups.items()):
        t = statistics.median(statistics.median(now[n]["times"]) for n in names)
        line = f"  {group:16s} {len(names):3d} cases {t:7.3f} s"
        if all(n in before for n in names):
            tb = statistics.median(statistics.median(before[n]["times"]) for n in names)
            diff = max(abs(now[n]["norm2"] - before[n]["norm2"]) / abs(before[n]["norm2"])
                       for n in names)
            line += f"  base {tb:7.3f} s  ratio {t / tb:6.3f}  ||K||^2 {diff:.1e}"
        print(line, flush=True)


if __name__ == "__main__":
    sys.exit(main())
