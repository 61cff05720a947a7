"""The fitting's numerical pieces: Levenberg-Marquardt, chunked passes, moments, finite rows.

Tolerances: LM reaches a noise-free optimum to 1e-10 and a noisy one to the same cost as
scipy's MINPACK (relative 1e-9); chunked sums equal one-shot sums to 1e-12 relative and are
bit-identical from run to run.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import least_squares

from meshmap.chunks import over_chunks, workers
from meshmap.fitting import algebraic
from meshmap.fitting.lm import levenberg_marquardt
from meshmap.numerics import finite_rows, median


# --- Levenberg-Marquardt -----------------------------------------------------------------
def _circle_problem(noise: float, seed: int = 0):
    """Fit a circle (cx, cy, log r) to points on an arc: a small nonlinear least squares."""
    rng = np.random.default_rng(seed)
    t = rng.uniform(0, 2.0, 400)
    truth = np.array([0.3, -0.2, np.log(1.7)])
    xy = truth[:2] + np.exp(truth[2]) * np.column_stack([np.cos(t), np.sin(t)])
    xy += noise * rng.normal(size=xy.shape)

    def fun(x):
        return np.hypot(*(xy - x[:2]).T) - np.exp(x[2])

    def jac(x):
        d = xy - x[:2]
        rho = np.hypot(*d.T)[:, None]
        return np.column_stack([-d / rho, -np.full(len(xy), np.exp(x[2]))])

    return fun, jac, truth


def test_lm_noise_free_optimum():
    fun, jac, truth = _circle_problem(0.0)
    sol = levenberg_marquardt(fun, np.array([0.0, 0.0, 0.0]), jac, max_nfev=100)
    assert sol.converged
    assert np.max(np.abs(sol.x - truth)) < 1e-10
    assert np.max(np.abs(sol.fun)) < 1e-10


@pytest.mark.parametrize("seed", range(4))
def test_lm_matches_minpack_on_noisy_data(seed):
    fun, jac, truth = _circle_problem(0.02, seed)
    x0 = truth + np.array([0.4, -0.3, 0.2])
    ours = levenberg_marquardt(fun, x0, jac, max_nfev=200)
    ref = least_squares(fun, x0, jac=jac, method="lm", xtol=1e-12, ftol=1e-12, gtol=1e-12)
    assert ours.converged
    cost, ref_cost = ours.fun @ ours.fun, ref.fun @ ref.fun
    assert cost == pytest.approx(ref_cost, rel=1e-9)
    assert np.max(np.abs(ours.x - ref.x)) < 1e-6


def test_lm_respects_its_budget():
    fun, jac, _ = _circle_problem(0.02)
    calls = []

    def counted(x):
        calls.append(1)
        return fun(x)

    sol = levenberg_marquardt(counted, np.array([3.0, 3.0, 1.0]), jac, max_nfev=5)
    assert len(calls) == sol.nfev <= 5
    assert not sol.converged


def test_lm_with_nothing_to_move():
    sol = levenberg_marquardt(lambda x: np.ones(5), np.zeros(2), lambda x: np.zeros((5, 2)))
    assert np.array_equal(sol.x, np.zeros(2))


# --- chunked passes ----------------------------------------------------------------------
def test_over_chunks_in_order_with_progress():
    seen = []
    out = list(over_chunks(10, lambda a, b: (a, b), chunk=3,
                           progress=lambda d, t: seen.append((d, t))))
    assert out == [(0, 3), (3, 6), (6, 9), (9, 10)]
    assert seen == [(3, 10), (6, 10), (9, 10), (10, 10)]
    assert workers() >= 1


def test_over_chunks_writes_every_row_once():
    n = 200_001
    out = np.zeros(n)

    def work(a, b):
        out[a:b] += np.arange(a, b)

    for _ in over_chunks(n, work, chunk=4096):
        pass
    assert np.array_equal(out, np.arange(n))


def test_chunked_scatter_equals_one_shot_and_is_deterministic():
    rng = np.random.default_rng(0)
    p = rng.normal(size=(300_000, 3))
    c, s = np.array([0.1, 0.2, 0.3]), 1.3
    M, _ = algebraic.scatter(p, center=c, scale=s)
    m = algebraic.monomials((p - c) / s)
    ref = m.T @ m
    assert np.max(np.abs(M - ref)) < 1e-12 * np.max(np.abs(ref))
    again, _ = algebraic.scatter(p, center=c, scale=s)
    assert np.array_equal(M, again)


def test_moments_from_the_scatter_matrix():
    rng = np.random.default_rng(1)
    p = rng.normal(size=(5000, 3)) @ np.diag([3.0, 1.0, 0.2]) + [0.5, -0.2, 0.1]
    mean, cov = algebraic.moments(algebraic.scatter(p)[0])
    assert np.allclose(mean, p.mean(axis=0), rtol=0, atol=1e-12)
    assert np.allclose(cov, np.cov(p.T, bias=True), rtol=0, atol=1e-11)


# --- finite rows -------------------------------------------------------------------------
def test_finite_rows():
    p = np.ones((6, 3))
    assert finite_rows(p) is None
    p[2, 1], p[4, 0] = np.nan, -np.inf
    assert finite_rows(p).tolist() == [True, True, False, True, False, True]
    big = np.full((4, 3), 1e308)  # finite, but the sum overflows: the row test decides
    assert finite_rows(big).all()


@pytest.mark.parametrize("n", [1, 2, 3, 10, 11, 1000, 1001])
def test_median_is_numpys(n):
    """The fit's median is :func:`numpy.median`'s to the bit: odd and even counts, ties,
    infinities, integers; NaN wherever a value is NaN, and for no value."""
    rng = np.random.default_rng(n)
    x = rng.normal(size=n)
    cases = [x, np.round(x, 1), np.where(x > 1, np.inf, x), np.where(x < -1, -np.inf, x),
             rng.integers(0, 5, n)]
    for a in cases:
        assert median(a) == float(np.median(a))
    bad = x.copy()
    bad[rng.integers(n)] = np.nan
    assert np.isnan(median(bad))
    assert np.isnan(median(np.zeros(0)))


def test_a_fit_imports_no_numpy_ma(tmp_path):
    """``meshmap fit`` on a shipped scan, with its report, never imports ``numpy.ma`` (10-17 ms
    of a fit's start, which numpy.median's first call would pay)."""
    scan = Path(__file__).resolve().parent.parent / "data" / "scans" / "cylinder-partial.ply"
    code = ("import sys; from meshmap.cli.main import main; main(['fit', sys.argv[1], '--json']);"
            " print('numpy.ma' in sys.modules, file=sys.stderr)")
    # run away from the source tree, whose meshmap/ folder would shadow the installed package
    out = subprocess.run([sys.executable, "-c", code, str(scan)], capture_output=True,
                         text=True, check=True, cwd=tmp_path)
    assert out.stderr.strip().splitlines()[-1] == "False"
