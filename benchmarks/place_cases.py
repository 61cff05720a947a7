"""Time and quality of ``place`` on the paper's cases and a few others, one run each.

For each case: the solve's wall time, the verdict, ||K||^2, the worst goal miss and the method
that found it (``general``, ``separable`` or ``way points``). No baseline: this is for
comparing versions of meshmap on the same machine (run it on both, in the same session; an
older checkout: ``PYTHONPATH=/path/to/checkout python benchmarks/place_cases.py``).

    python benchmarks/place_cases.py [--seed 0] [--starts 32]
"""

from __future__ import annotations

import argparse
import math
import sys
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


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--starts", type=int, default=32)
    args = ap.parse_args(argv)
    import scipy.optimize  # noqa: F401  (imported once here, not inside the first timing)

    print(f"{'case':32s} {'time s':>7s}  {'verdict':15s} {'||K||^2':>12s} {'worst miss':>10s}"
          f"  method")
    for name, run in cases(args.seed, args.starts).items():
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            t0 = time.perf_counter()
            r = run()
            seconds = time.perf_counter() - t0
        print(f"{name:32s} {seconds:7.2f}  {r.verdict:15s} {r.norm2:12.8g} {r.max_error:10.1e}"
              f"  {getattr(r, 'method', '-')}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
