"""The exact compromise: exact bounds' misses as slacks, and the solver of its rounds."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from quiet_place import place_quietly as _place
from quiet_place import record_refinements

from meshmap import make_surface
from meshmap.patterns import make_pattern
from meshmap.placement import Bound
from meshmap.placement.newton import inequality_qp, slack_least_squares


# --- the quadratic programs of each step --------------------------------------------------------
@pytest.mark.parametrize("seed", range(12))
def test_inequality_qp_meets_the_kkt_conditions(seed):
    """Random convex programs, feasible by construction: the answer is stationary for its
    multipliers, which are non-negative and zero off the active rows, and it keeps every
    row (KKT: for a convex program, the optimum)."""
    rng = np.random.default_rng(seed)
    n, m = rng.integers(2, 8), rng.integers(1, 15)
    root = rng.normal(size=(n, n))
    H = root @ root.T + 0.1 * np.eye(n)
    g = rng.normal(size=n)
    G = rng.normal(size=(m, n))
    inside = rng.normal(size=n)
    h = G @ inside - rng.uniform(0, 1, m) * rng.integers(0, 2, m)  # some rows tight there
    y, lam = inequality_qp(H, g, G, h)
    size = 1 + np.max(np.abs(np.r_[g, h]))
    assert np.min(G @ y - h) >= -1e-9 * size
    assert np.min(lam) >= 0
    assert np.max(np.abs(H @ y + g - G.T @ lam)) <= 1e-9 * size
    assert np.max(np.abs(lam * (G @ y - h))) <= 1e-9 * size


def test_inequality_qp_without_binding_rows_is_the_unconstrained_minimum():
    H, g = np.diag([2.0, 4.0]), np.array([-2.0, 4.0])
    y, lam = inequality_qp(H, g, np.array([[1.0, 0.0]]), np.array([-5.0]))
    assert np.allclose(y, [1.0, -1.0]) and np.all(lam == 0)


def test_inequality_qp_refuses_incompatible_rows_and_an_indefinite_hessian():
    H, g = np.eye(2), np.zeros(2)
    incompatible = np.array([[1.0, 0.0], [-1.0, 0.0]]), np.array([1.0, 0.0])  # x >= 1, x <= 0
    assert inequality_qp(H, g, *incompatible) is None
    assert inequality_qp(np.diag([1.0, -1.0]), g, np.array([[1.0, 0.0]]), np.array([1.0])) is None


# --- the round solver on a small problem of known answer ---------------------------------------
class _Maxima:
    """Least squares of ``max_i f_i(x)`` (at least 0) with a weak pull of ``x`` to ``x0``:
    ``z = [x (2), slack]``, rows ``slack - f_i(x) >= 0`` with curved ``f_i``, residuals
    ``[slack, 0.1 (x - x0)]``: what :func:`slack_least_squares` asks of a task."""

    def __init__(self, rng) -> None:
        self.c = rng.uniform(-1, 1, 5)
        self.b = rng.normal(size=(5, 2))
        self.q = rng.uniform(0.2, 2.0, (5, 2))
        self.x0 = rng.normal(size=2)

    def f(self, x: np.ndarray) -> np.ndarray:
        """Each ``f_i`` at points ``x (..., 2)``: shape ``(..., 5)``."""
        x = np.asarray(x)[..., None, :]
        return self.c + np.sum(self.b * x + self.q * x * x, axis=-1)

    def true_sum(self, x: np.ndarray) -> np.ndarray:
        top = np.maximum(np.max(self.f(x), axis=-1), 0.0)
        return top ** 2 + 0.01 * np.sum((np.asarray(x) - self.x0) ** 2, axis=-1)

    def equalities(self, z):
        return np.zeros(0), np.zeros((0, 3))

    def inequalities(self, z):
        x = z[:2]
        jac = np.zeros((5, 3))
        jac[:, :2] = -(self.b + 2 * self.q * x)
        jac[:, 2] = 1.0
        return z[2] - self.f(x), jac

    def residuals(self, z):
        jac = np.zeros((3, 3))
        jac[0, 2] = 1.0
        jac[1:, :2] = 0.1 * np.eye(2)
        return np.r_[z[2], 0.1 * (z[:2] - self.x0)], jac

    def objective(self, z):
        r, jac = self.residuals(z)
        return float(r @ r), 2 * jac.T @ r

    def start_slacks(self, x):
        return np.array([max(0.0, float(np.max(self.f(x))))])

    def tie_hessian(self, n):
        return np.zeros((n, n))

    def checkpoint(self):
        return None

    def restore(self, kept):
        pass


@pytest.mark.parametrize("seed", range(8))
def test_slack_least_squares_is_no_worse_than_a_dense_search(seed):
    """The least sum of squares of a maximum of five curved functions (a kink wherever two
    are equal) from a random start: never above the best of a 1201 x 1201 grid around the
    answer. Settled within 15 iterations: with the rows' curvature Newton converges fast
    (without it, none of these eight settles in 15)."""
    rng = np.random.default_rng(seed)
    task = _Maxima(rng)
    z0 = np.r_[rng.normal(size=2), 0.0]
    res = slack_least_squares(task, z0, 2, (0.0, 1.0), 1, iterations=15)
    assert res is not None and res.status == 0
    found = float(task.true_sum(res.x[:2]))
    assert res.x[2] == pytest.approx(task.start_slacks(res.x[:2])[0], abs=1e-12)
    axis = np.linspace(-0.3, 0.3, 1201)
    grid = res.x[:2] + np.stack(np.meshgrid(axis, axis, indexing="ij"), axis=-1)
    assert found <= float(np.min(task.true_sum(grid))) + 1e-12


def test_slack_least_squares_leaves_equalities_to_slsqp():
    task = _Maxima(np.random.default_rng(0))
    task.equalities = lambda z: (np.ones(1), np.ones((1, 3)))
    assert slack_least_squares(task, np.zeros(3), 2, (0.0, 1.0), 1) is None


# --- on the paper's Fig. 2 with a similarity ---------------------------------------------------
def _refinements(monkeypatch, transform: str, omega: float):
    """Fig. 2 (its spiral of frequency ``omega``, the ``transform``) placed, and each
    refinement it ran (:func:`quiet_place.record_refinements`)."""
    seen = record_refinements(monkeypatch)
    placed = _place(make_pattern("spiral", {"alpha": 1.0, "omega": omega}),
                    make_surface("cylinder", {"a": 1.0}),
                    bounds=[Bound("z", -1, 2), Bound("y", 0.5, 1)],
                    theta_range=(0, 6 * math.pi), transform=transform)
    monkeypatch.undo()
    return placed, seen


def _fig2_similarity(monkeypatch):
    """Fig. 2 with a similarity, the regime and rounds of each refinement it ran, and the
    problem of its first refinement."""
    placed, seen = _refinements(monkeypatch, "similarity", 2.0)
    return placed, [(c.problem.combination.name, c.rounds) for c in seen], seen[0].problem


def test_exact_slacks_are_the_bounds_misses_and_their_rows_have_exact_jacobians(monkeypatch):
    """Each exact bound's least slack is its miss as evaluate counts it (at its global
    extreme, the shortfall or the excess), and the rows' Jacobian, the tracked extremes moving
    with ``z``, is their central differences'."""
    from meshmap.placement import polish
    from meshmap.placement.combination import EXACT_COMPROMISE
    from meshmap.placement.problem import evaluate, target_shifts

    _, _, first = _fig2_similarity(monkeypatch)
    problem = dataclasses.replace(first, combination=EXACT_COMPROMISE)
    exact = [g for g, goal in enumerate(problem.goals) if goal.mode == "equal"]
    assert len(exact) == 3  # z min, z max, y min (y max is the cylinder's rim)
    kinds = set()
    for p in ([0.08, 0.01, 0.43, 1.3], [0.12, 0.01, 0.43, 1.3]):  # z short, then too long
        p = np.array(p)
        sol = evaluate(problem, p, np.zeros(0))
        task = polish._Tracked(problem, sol.extremes, sol.values,
                               target_shifts(problem, p, np.zeros(0)))
        assert task.slacks == exact
        signed = [goal.side * (float(e.value[e.best]) - goal.value)
                  for e, goal in zip(sol.extremes, problem.goals) if goal.mode == "equal"]
        kinds |= {"excess" if s > 0 else "shortfall" for s in signed}
        slacks = task.start_slacks(p)
        assert np.allclose(slacks, np.abs(signed), rtol=0, atol=1e-12)
        assert np.all(slacks > 0.01)
    assert kinds == {"excess", "shortfall"}
    z = np.r_[p, slacks + 0.01]
    _, jac = task.inequalities(z)
    jac = jac.copy()
    for j in range(len(z)):
        h = 1e-6
        up, down = z.copy(), z.copy()
        up[j] += h
        down[j] -= h
        fd = (task.inequalities(up)[0] - task.inequalities(down)[0]) / (2 * h)
        assert np.max(np.abs(fd - jac[:, j])) <= 1e-6 * (1 + np.max(np.abs(jac[:, j])))


def test_fig2_similarity_ends_with_the_exact_compromise(monkeypatch):
    """No start meets Fig. 2's bounds with a similarity. The compromise's rounds count each
    exact bound at one extreme, and swing between two of y's: they end at E_cd 0.3575 (y min
    missed by 0.598). The exact compromise, from there, shares the misses: z short by 0.117 at
    both ends and y min by 0.253, E_cd 0.0914."""
    from meshmap.placement.solver import CANDIDATE_ROUNDS

    placed, refined, _ = _fig2_similarity(monkeypatch)
    assert placed.verdict == "infeasible"
    # five candidates in a few rounds each (every polished start missed y min by more than
    # 1: none was refined in the least-squares sense before), the best finished in full
    assert refined == [("compromise", (CANDIDATE_ROUNDS,))] * 5 + [("exact compromise", ())]
    assert placed.E_cd <= 0.0913737
    misses = {(b["axis"], b["side"]): b["error"] for b in placed.bounds}
    assert placed.E_cd == pytest.approx(sum(m * m for m in misses.values()), rel=1e-12)
    assert misses[("z", "min")] == pytest.approx(0.11706, abs=1e-4)
    assert misses[("z", "max")] == pytest.approx(0.11706, abs=1e-4)
    assert misses[("y", "min")] == pytest.approx(0.25292, abs=1e-4)
    assert misses[("y", "max")] < 1e-12


def test_a_feasible_placement_never_runs_the_exact_compromise(monkeypatch):
    placed, seen = _refinements(monkeypatch, "affine", 1.0)
    assert placed.verdict == "feasible"
    assert "exact compromise" not in [c.problem.combination.name for c in seen]
