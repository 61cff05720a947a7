"""``spline --within``: the smoothest spline within a tolerance, beside the interpolating one.

Noisy points (Gaussian, sigma 0.5 % of the curve's extent) on a known arc of a cylinder, a
sphere and a cone, at 20, 200 and 2,000 points; tolerance 2 sigma. For each: the median time
of ``fit_spline`` interpolating and within the tolerance (interleaved, in the same run), their
ratio, the convex solves and the solver's share, the largest deviation over the tolerance,
how much smaller the bending energy and the sharpest turn are, and each path's RMS distance
to the true curve in sigmas.

``--solvers``: one convex program (the points held at their knots) solved by each cone
solver cvxpy has here (Clarabel, SCS, OSQP, ...): time, objective and the worst tolerance
excess, for the choice of meshmap's solver.

    python benchmarks/bench_within.py [--sizes 20,200,2000] [--repeat 3] [--solvers]
"""

from __future__ import annotations

import argparse
import statistics
import time
import warnings

import numpy as np
from scipy.spatial import cKDTree

from meshmap import make_surface
from meshmap.spline import fit_spline

SURFACES = {"cylinder": {"a": 5.0}, "sphere": {"R": 10.0}, "cone": {"a": 1.0}}


def true_curve(surface, s):
    (u0, u1), (v0, v1) = surface.chart.sample_box()
    th = 1.5 * np.pi * np.asarray(s)
    uv = np.stack([0.5 * (u0 + u1) + 0.4 * (u1 - u0) * np.cos(th),
                   0.5 * (v0 + v1) + 0.3 * (v1 - v0) * np.sin(th)], -1)
    return surface.point(uv)


def case(kind: str, n: int, seed: int = 1):
    surface = make_surface(kind, SURFACES[kind])
    truth = true_curve(surface, np.linspace(0, 1, n))
    sigma = 0.005 * float(np.linalg.norm(np.ptp(truth, axis=0)))
    noisy = truth + np.random.default_rng(seed).normal(0, sigma, truth.shape)
    return surface, noisy, sigma


def timed(fn, repeat: int):
    times, out = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), out


def compare(sizes: list[int], repeat: int) -> None:
    t0 = time.perf_counter()
    import cvxpy  # noqa: F401 - imported once a command: not part of the timings

    print(f"cvxpy imported in {time.perf_counter() - t0:.2f} s")
    print(f"{'surface':9s} {'points':>6s} {'interp s':>9s} {'within s':>9s} {'ratio':>6s}"
          f" {'solves':>6s} {'solver s':>8s} {'dev/TOL':>8s} {'energy /':>9s}"
          f" {'turn deg':>14s} {'rms to truth':>14s}")
    for n in sizes:
        for kind in SURFACES:
            surface, pts, sigma = case(kind, n)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                t_i, t_w = [], []
                for _ in range(repeat):  # interleaved
                    a, path_i = timed(lambda: fit_spline(surface, pts, project=True), 1)
                    b, path_w = timed(lambda: fit_spline(surface, pts, project=True,
                                                         within=2 * sigma), 1)
                    t_i.append(a), t_w.append(b)
            w = path_w.report["within"]
            dense = true_curve(surface, np.linspace(0, 1, 400_001))
            tree = cKDTree(dense)
            rms = [np.sqrt(np.mean(tree.query(p.points)[0] ** 2)) / sigma
                   for p in (path_i, path_w)]
            ti, tw = statistics.median(t_i), statistics.median(t_w)
            print(f"{kind:9s} {n:6d} {ti:9.3f} {tw:9.3f} {tw / ti:6.1f} {w['alternations']:6d}"
                  f" {w['solver_seconds']:8.3f} {w['max_deviation'] / (2 * sigma):8.6f}"
                  f" {w['smoother']:9.3g} {w['max_turn_deg_interpolating']:6.2f}->"
                  f"{w['max_turn_deg']:6.2f} {rms[0]:6.3f}->{rms[1]:6.3f}")


def solvers(n: int, repeat: int) -> None:
    import cvxpy

    from meshmap.smoothing import smoothest_within

    surface, pts, sigma = case("sphere", n)
    base = fit_spline(surface, pts, project=True)
    c = base.curve
    m = len(base.projected)
    args = (c.surface, c.knot_t, base.knot_uv[:m], base.projected, np.full(m, 2 * sigma),
            "not-a-knot", False, c.drift)
    print(f"one program at fixed parameters, {n} points on a sphere (cvxpy"
          f" {cvxpy.__version__}), median of {repeat}:")
    print(f"{'solver':10s} {'seconds':>8s} {'bending energy':>15s} {'worst excess/TOL':>17s}")
    for name in cvxpy.installed_solvers():
        try:
            seconds, fit = timed(lambda: smoothest_within(*args, slide=False, solver=name),
                                 repeat)
        except Exception as exc:  # a solver without cones, or one that fails
            print(f"{name:10s} {'-':>8s}  {type(exc).__name__}: {str(exc)[:70]}")
            continue
        excess = float(np.max(fit.deviation / (2 * sigma))) - 1
        print(f"{name:10s} {seconds:8.3f} {fit.energy:15.9g} {excess:17.2e}")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sizes", default="20,200,2000")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--solvers", action="store_true")
    args = ap.parse_args()
    if args.solvers:
        solvers(200, args.repeat)
    else:
        compare([int(s) for s in args.sizes.split(",")], args.repeat)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
