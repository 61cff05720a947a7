"""Way points alone: K eliminated in closed form, the thetas searched (placement/targets.py)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from quiet_place import place_quietly as _place

from meshmap import make_surface
from meshmap.patterns import make_pattern
from meshmap.placement import Bound, dense, targets
from meshmap.placement import solver as solver_module


@pytest.fixture(autouse=True)
def local_search_only(monkeypatch):
    """These tests are of the local search over the thetas: the dense method
    (tests/test_place_dense.py), which would otherwise run first, is off."""
    monkeypatch.setattr(dense, "why_not", lambda problem: "off in this test")


@pytest.fixture
def problems(monkeypatch):
    """The problems ``solve`` saw, and whether the closed form applied to each."""
    seen: list = []
    real = targets.applies

    def recording(problem):
        seen.append((problem, real(problem)))
        return seen[-1][1]

    monkeypatch.setattr(targets, "applies", recording)
    return seen


SPIRAL = {"alpha": 0.05, "omega": 1.0}
PLANE_POINTS = [[0.6, 0.1, 0.0], [-0.3, 0.5, 0.0], [0.2, -0.7, 0.0], [0.9, 0.9, 0.0],
                [-0.8, -0.2, 0.0], [0.4, 0.8, 0.0]]


@pytest.mark.parametrize("transform, count, bounds, expected", [
    ("affine", 1, False, True),
    ("affine", 3, False, True),
    ("affine", 4, False, True),  # 8 equations for 6 parameters: the thetas are constrained
    ("affine", 5, False, True),
    ("affine", 6, False, False),  # as many way points as degrees of freedom: isolated K
    ("similarity", 2, False, True),
    ("similarity", 3, False, True),
    ("similarity", 4, False, False),
    ("similarity", 5, False, False),  # over-determined: least squares
    ("rigid", 1, False, True),  # M a rotation by phi, searched with the thetas
    ("rigid", 3, False, False),
    ("affine", 1, True, False),  # bounds too
])
def test_the_closed_form_applies_to_way_points_alone_not_over_determined(
        problems, transform, count, bounds, expected):
    # (a bound the way points alone would break: the solver then sees the bounded problem too)
    _place(make_pattern("spiral", SPIRAL), make_surface("plane", {}), PLANE_POINTS[:count],
           [Bound("x", 0.55, 2)] if bounds else None, theta_range=(0, 6 * math.pi),
           transform=transform, bounds_mode="inside")
    seen = [applies for problem, applies in problems if bool(problem.goals) == bounds]
    assert seen and seen[0] is expected


@pytest.mark.parametrize("transform, count", [("affine", 2), ("affine", 3), ("similarity", 2)])
def test_gradient_matches_central_differences(problems, transform, count):
    _place(make_pattern("spiral", SPIRAL), make_surface("sphere", {"R": 2.0}),
           [[2 * math.sin(a) * math.cos(b), 2 * math.sin(a) * math.sin(b), -2 * math.cos(a)]
            for a, b in [(0.3, 0.2), (0.5, 2.0), (0.4, 4.0)][:count]],
           theta_range=(0, 6 * math.pi), transform=transform)
    problem = problems[0][0]
    Qinv = np.linalg.inv(problem.Q)
    y = np.array([t.target for t in problem.targets])
    rng = np.random.default_rng(1)
    for _ in range(5):
        theta = rng.uniform(2, 16, count)
        f, g = targets._value_and_gradient(problem, Qinv, theta, y)
        h = 1e-6
        fd = [(targets._value_and_gradient(problem, Qinv, theta + h * e, y)[0]
               - targets._value_and_gradient(problem, Qinv, theta - h * e, y)[0]) / (2 * h)
              for e in np.eye(count)]
        np.testing.assert_allclose(g, fd, rtol=1e-6, atol=1e-9 * abs(f))


def test_two_way_points_reach_the_least_norm_of_a_dense_search():
    """Paper objective, affine K, plane: for thetas fixed the least ||K|| is the minimum-norm
    solution of the way points' 4 equations (numpy's lstsq); a dense grid of theta pairs
    bounds the optimum from above, and meshmap must be at or below it."""
    pattern = make_pattern("spiral", SPIRAL)
    pts = np.array(PLANE_POINTS[:2])
    placed = _place(pattern, make_surface("plane", {}), pts, theta_range=(0, 6 * math.pi))
    grid = np.linspace(0, 6 * math.pi, 600)
    a, b = np.meshgrid(grid, grid, indexing="ij")
    r1, r2 = pattern(a.ravel()), pattern(b.ravel())
    n = r1.shape[0]
    B = np.zeros((n, 4, 6))
    B[:, 0, :3] = np.c_[r1, np.ones(n)]
    B[:, 1, 3:] = np.c_[r1, np.ones(n)]
    B[:, 2, :3] = np.c_[r2, np.ones(n)]
    B[:, 3, 3:] = np.c_[r2, np.ones(n)]
    y = pts[:, :2].ravel()
    p = np.einsum("nij,j->ni", np.linalg.pinv(B), y)  # minimum-norm solutions
    meets = np.linalg.norm(np.einsum("nij,nj->ni", B, p) - y, axis=1) < 1e-9  # not a == b
    best_grid = float(np.min(np.sum(p * p, axis=1)[meets])) + 1.0
    assert placed.verdict == "feasible" and placed.max_error < 1e-12
    assert placed.norm2 <= best_grid + 1e-12
    assert placed.norm2 >= best_grid * (1 - 1e-3)  # the grid is fine enough to be close


@pytest.mark.parametrize("count", [3, 4])
def test_closed_form_matches_the_general_solver_where_both_run(monkeypatch, count):
    """Three (p from them) or four (p from the best three, the fourth's miss a constraint on
    the thetas) way points on a sphere, affine: the closed form's optimum is no worse than
    the SLSQP polish's, and meets the way points as exactly."""
    pattern = make_pattern("spiral", {"alpha": 0.5, "omega": 1.0})
    sphere = make_surface("sphere", {"R": 10.0})
    pts = [[10 * math.sin(a) * math.cos(b), 10 * math.sin(a) * math.sin(b), -10 * math.cos(a)]
           for a, b in [(0.3, 0.2), (0.5, 2.0), (0.4, 4.0), (0.6, 5.2)][:count]]
    fast = _place(pattern, sphere, pts, theta_range=(0, 6 * math.pi))
    monkeypatch.setattr(solver_module.targets, "applies", lambda problem: False)
    slow = _place(pattern, sphere, pts, theta_range=(0, 6 * math.pi))
    assert fast.max_error < 1e-12 * 10 and slow.max_error < 1e-9 * 10
    assert fast.norm2 <= slow.norm2 * (1 + 1e-12)


@pytest.mark.parametrize("transform, count", [("affine", 4), ("affine", 5), ("similarity", 3)])
def test_square_system_derivatives_match_central_differences(problems, transform, count):
    _place(make_pattern("spiral", SPIRAL), make_surface("plane", {}), PLANE_POINTS[:count],
           theta_range=(0, 6 * math.pi), transform=transform)
    problem = problems[0][0]
    y = np.array([t.target for t in problem.targets])
    rng = np.random.default_rng(2)
    h = 1e-6
    for _ in range(5):
        theta = rng.uniform(2, 16, count)
        p, dp, _, dmiss = targets._square_p(problem, theta, y)
        fd_p, fd_miss = [], []
        for e in np.eye(count):
            up, down = (targets._square_p(problem, theta + s * e, y) for s in (h, -h))
            fd_p.append((up[0] - down[0]) / (2 * h))
            fd_miss.append((up[2] - down[2]) / (2 * h))
        np.testing.assert_allclose(dp, np.array(fd_p).T, rtol=1e-6, atol=1e-8 * np.abs(p).max())
        np.testing.assert_allclose(dmiss, np.array(fd_miss).T, rtol=1e-6, atol=1e-8)


def test_rigid_derivatives_match_central_differences(problems):
    _place(make_pattern("spiral", SPIRAL), make_surface("plane", {}), PLANE_POINTS[:3],
           theta_range=(0, 6 * math.pi), transform="rigid")
    problem = problems[0][0]
    y = np.array([t.target for t in problem.targets])
    rng = np.random.default_rng(3)
    h = 1e-6
    for _ in range(5):
        z = np.r_[rng.uniform(-3, 3), rng.uniform(2, 16, 3)]
        _, dp, _, dmiss = targets._rigid_p(problem, z, y)
        fd = [[(a - b) / (2 * h) for a, b in zip(targets._rigid_p(problem, z + h * e, y)[::2],
                                                 targets._rigid_p(problem, z - h * e, y)[::2])]
              for e in np.eye(4)]
        np.testing.assert_allclose(dp, np.array([f[0] for f in fd]).T, atol=1e-8)
        np.testing.assert_allclose(dmiss, np.array([f[1] for f in fd]).T, atol=1e-8)


def test_rigid_way_points_match_the_general_solver(monkeypatch):
    """Two way points about 1 apart on a plane, rigid: no worse than the SLSQP polish."""
    pattern, plane = make_pattern("spiral", SPIRAL), make_surface("plane", {})
    pts = PLANE_POINTS[:2]
    fast = _place(pattern, plane, pts, theta_range=(0, 6 * math.pi), transform="rigid")
    monkeypatch.setattr(solver_module.targets, "applies", lambda problem: False)
    slow = _place(pattern, plane, pts, theta_range=(0, 6 * math.pi), transform="rigid")
    assert fast.verdict == "feasible" and fast.max_error < 1e-12
    assert np.allclose(np.linalg.svd(fast.K[:2, :2], compute_uv=False), 1.0, atol=1e-12)
    assert fast.norm2 <= slow.norm2 * (1 + 1e-12)


@pytest.mark.parametrize("count", [2, 4])
def test_ordered_way_points_keep_their_order_in_the_closed_form(problems, count):
    placed = _place(make_pattern("spiral", SPIRAL), make_surface("plane", {}),
                    PLANE_POINTS[:count], theta_range=(0, 6 * math.pi), ordered=True)
    assert problems[0][1] is True
    thetas = [w["theta"] for w in placed.waypoints]
    assert thetas == sorted(thetas)
    assert placed.verdict == "feasible" and placed.max_error < 1e-12


@pytest.mark.parametrize("count", [1, 7, 64])
def test_the_number_of_starts_is_the_callers(count):
    placed = _place(make_pattern("spiral", SPIRAL), make_surface("plane", {}), PLANE_POINTS[:2],
                    theta_range=(0, 6 * math.pi), starts=count)
    assert placed.starts == count
    assert placed.verdict == "feasible" and placed.max_error < 1e-12


def test_fig3_reaches_the_same_placement_from_every_seed():
    """The paper's Fig. 3 (4 way points on a paraboloid, affine): every seed reaches
    ||K||^2 = 2.2222528, the smallest any run has found (the searches seeded only by the
    screening ended between 6.2 and 28 depending on the seed and the number of starts)."""
    from meshmap.tables import read_points

    pts = read_points(Path(__file__).resolve().parent.parent / "data" / "waypoints"
                      / "paper-fig3-paraboloid.csv")
    pattern = make_pattern("square_spiral", {"alpha": 1.0, "omega": 5.0})
    paraboloid = make_surface("paraboloid", {"a": 1.0})
    for seed in range(3):
        placed = _place(pattern, paraboloid, pts, theta_range=(0, 4 * math.pi),
                        project_waypoints_=True, seed=seed)
        assert placed.max_error < 1e-12
        assert placed.norm2 == pytest.approx(2.2222528, abs=1e-6)
