"""A stand-in for the paper's MATLAB ``fmincon`` on the Fig. 2 placement problem.

The problem is the one of :mod:`fig2_reference`: place the spiral
``alpha theta [cos(omega theta), sin(omega theta)]``, ``theta`` in ``[0, 6 pi]``, on the unit
cylinder (meshmap's ``make_surface("cylinder", {"a": 1.0})``, chart ``[cos v, sin v, u]``) by
``K = [[M, T], [0, 0, 1]]``, minimising ``||K||_F^2`` subject to ``max z = 2``, ``min z = -1``,
``max y = 1``, ``min y = 0.5`` along the path.

The solver
----------
:func:`scipy.optimize.minimize` with ``method="SLSQP"``, no ``jac`` (forward finite differences,
scipy's default step), ``maxiter = 200`` and scipy's default ``ftol = 1e-6`` unless ``ftol``
is given. The 6 variables are ``x = [M00, M01, M10, M11, T0, T1]`` (``M`` row-major, then
``T``); the objective is ``1 + x . x`` (``||K||_F^2``, the 1 of ``K[2, 2]`` included). The
path is the pattern on ``samples`` (2000) points ``theta = linspace(0, 6 pi, samples)``,
mapped by meshmap (``surface.point``); the constraints are equalities on those samples:

* ``literal``: ``max z - 2``, ``min z + 1``, ``max y - 1``, ``min y - 0.5``, with ``z`` and
  ``y`` the mapped 3D points' coordinates (the problem as stated);
* ``reformulated``: the sine branch fixed by hand: the ``y`` constraints replaced by
  ``max v - pi/2`` and ``min v - pi/6`` on the flat ``v`` (equivalent on that branch:
  ``v`` in ``[pi/6, pi/2]`` touching both ends gives ``y`` in ``[0.5, 1]`` touching both).

Random starts: a seeded :func:`numpy.random.default_rng`; each start draws its 6 entries
(``M`` row-major then ``T``) uniformly in ``[-1, 1]``; start ``i`` is the same for both
formulations. The time of a start is :func:`time.perf_counter` around the ``minimize`` call
alone (the pattern samples are computed once per run, outside).

A result is *feasible* when the largest absolute residual of the four **literal** constraints
(the stated problem, the same samples) is below 1e-6, for both formulations, so they are
judged by the same rule. ``own_constraint_error`` is the residual of the formulation's own
constraints.

    python benchmarks/fmincon_standin.py [--starts 10] [--seed 0] [--samples 2000] [--ftol F]
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import minimize

Array = NDArray[np.float64]

FORMULATIONS = ("literal", "reformulated")
FEASIBLE_TOL = 1e-6
GLOBAL_RTOL = 1e-6
THETA_END = 6 * math.pi


def x_to_K(x: Array) -> Array:
    """``x = [M00, M01, M10, M11, T0, T1]`` -> ``K = [[M, T], [0, 0, 1]]`` (3x3)."""
    return np.array([[x[0], x[1], x[4]], [x[2], x[3], x[5]], [0.0, 0.0, 1.0]])


def make_problem(
    omega: float, samples: int = 2000, alpha: float = 1.0, theta_end: float = THETA_END
) -> tuple[Callable[[Array], tuple[Array, Array]], Array]:
    """The sampled path as a function of the variables.

    Parameters
    ----------
    omega, alpha : float
        Spiral parameters.
    samples : int
        Number of ``theta`` samples, ``linspace(0, theta_end, samples)``.
    theta_end : float
        End of the ``theta`` range.

    Returns
    -------
    path : callable
        ``x -> (uv, points)``: flat ``(samples, 2)`` and mapped 3D ``(samples, 3)``.
    theta : ndarray
        The samples.
    """
    from meshmap import make_surface
    from meshmap.patterns import make_pattern

    surf = make_surface("cylinder", {"a": 1.0})
    pat = make_pattern("spiral", {"alpha": alpha, "omega": omega})
    theta = np.linspace(0.0, theta_end, samples)
    r = pat(theta)

    def path(x: Array) -> tuple[Array, Array]:
        M = np.array([[x[0], x[1]], [x[2], x[3]]])
        uv = r @ M.T + x[4:6]
        return uv, surf.point(uv)

    return path, theta


def literal_constraints(uv: Array, pts: Array) -> Array:
    """The stated problem's four residuals on the samples (``z``, ``y`` of the 3D points)."""
    z, y = pts[:, 2], pts[:, 1]
    return np.array([z.max() - 2.0, z.min() + 1.0, y.max() - 1.0, y.min() - 0.5])


def reformulated_constraints(uv: Array, pts: Array) -> Array:
    """``z`` as stated; ``y`` replaced by the flat ``v`` on the branch ``[pi/6, pi/2]``."""
    z, v = pts[:, 2], uv[:, 1]
    return np.array([z.max() - 2.0, z.min() + 1.0, v.max() - math.pi / 2, v.min() - math.pi / 6])


def run_standin(
    formulation: str,
    omega: float,
    starts: int = 10,
    seed: int = 0,
    samples: int = 2000,
    *,
    maxiter: int = 200,
    ftol: float | None = None,
) -> list[dict]:
    """Run SLSQP from random starts on one formulation of the Fig. 2 problem.

    Parameters
    ----------
    formulation : {"literal", "reformulated"}
        Which constraints (see the module docstring).
    omega : float
        Spiral frequency (``alpha = 1``, ``theta`` in ``[0, 6 pi]``).
    starts : int
        Number of random starts.
    seed : int
        Seed of the :func:`numpy.random.default_rng` drawing the starts (uniform in
        ``[-1, 1]``, ``M`` row-major then ``T``).
    samples : int
        Number of ``theta`` samples the constraints are enforced on.
    maxiter : int
        SLSQP's iteration limit.
    ftol : float, optional
        SLSQP's ``ftol``; scipy's default (1e-6) when omitted.

    Returns
    -------
    list of dict
        One per start: ``time`` (s, that start's ``minimize`` call), ``K`` (3x3),
        ``norm2`` (``||K||_F^2``), ``feasible`` (``constraint_error < 1e-6``),
        ``constraint_error`` (max absolute residual of the four literal constraints on the
        samples), ``own_constraint_error`` (the same for the formulation's own constraints),
        ``success`` (scipy's flag), ``message``, ``nit``, ``nfev`` and ``x0``.
    """
    if formulation not in FORMULATIONS:
        raise ValueError(f"formulation must be one of {FORMULATIONS}, got {formulation!r}")
    own = literal_constraints if formulation == "literal" else reformulated_constraints
    path, _ = make_problem(omega, samples)

    def objective(x: Array) -> float:
        return 1.0 + float(x @ x)

    def cons(x: Array) -> Array:
        return own(*path(x))

    options: dict = {"maxiter": maxiter}
    if ftol is not None:
        options["ftol"] = ftol
    rng = np.random.default_rng(seed)
    x0s = rng.uniform(-1.0, 1.0, size=(starts, 6))
    out = []
    for x0 in x0s:
        t0 = time.perf_counter()
        res = minimize(objective, x0, method="SLSQP",
                       constraints=[{"type": "eq", "fun": cons}], options=options)
        elapsed = time.perf_counter() - t0
        uv, pts = path(res.x)
        err = float(np.max(np.abs(literal_constraints(uv, pts))))
        out.append({
            "time": elapsed,
            "K": x_to_K(res.x),
            "norm2": objective(res.x),
            "feasible": err < FEASIBLE_TOL,
            "constraint_error": err,
            "own_constraint_error": float(np.max(np.abs(own(uv, pts)))),
            "success": bool(res.success),
            "message": str(res.message),
            "nit": int(res.nit),
            "nfev": int(res.nfev),
            "x0": x0,
        })
    return out


def main(argv: list[str] | None = None) -> int:
    """For omega 1 and 2 and each formulation: feasible and global counts, median time."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--starts", type=int, default=10)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--samples", type=int, default=2000)
    ap.add_argument("--ftol", type=float, default=None, help="SLSQP ftol (scipy default 1e-6)")
    ap.add_argument("--verbose", action="store_true", help="one line per start")
    args = ap.parse_args(argv)

    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from fig2_reference import fig2_global

    ftol = "scipy default 1e-6" if args.ftol is None else f"{args.ftol:g}"
    print(f"SLSQP, finite differences, maxiter 200, ftol {ftol}; {args.starts} starts,"
          f" seed {args.seed}, {args.samples} samples; feasible: literal residual < 1e-6")
    for omega in (1.0, 2.0):
        ref = fig2_global(omega)["norm2"]
        ref_s = fig2_global(omega, samples=args.samples)["norm2"]
        print(f"omega = {omega:g}: global norm2 {ref:.10f} (continuous),"
              f" {ref_s:.10f} (on the {args.samples} samples)")
        for form in FORMULATIONS:
            runs = run_standin(form, omega, args.starts, args.seed, args.samples,
                               ftol=args.ftol)
            feas = [r for r in runs if r["feasible"]]
            glob = [r for r in feas if abs(r["norm2"] / ref - 1) <= GLOBAL_RTOL]
            glob_s = [r for r in feas if abs(r["norm2"] / ref_s - 1) <= GLOBAL_RTOL]
            glob_3 = [r for r in feas if abs(r["norm2"] / ref - 1) <= 1e-3]
            med = statistics.median(r["time"] for r in runs)
            print(f"  {form:13s} feasible {len(feas):2d}/{len(runs)}"
                  f"  global (1e-6 rel. of continuous) {len(glob):2d}"
                  f"  [of sampled optimum: {len(glob_s):2d}; within 1e-3: {len(glob_3):2d}]"
                  f"  success {sum(r['success'] for r in runs):2d}"
                  f"  median time {1e3 * med:8.1f} ms")
            if args.verbose:
                for i, r in enumerate(runs):
                    print(f"      start {i}: norm2 {r['norm2']:.10f}"
                          f" err {r['constraint_error']:.2e}"
                          f" own {r['own_constraint_error']:.2e}"
                          f" nit {r['nit']:3d} nfev {r['nfev']:5d}"
                          f" {1e3 * r['time']:7.1f} ms  {r['message']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
