"""The dense method for way points alone: the paper's cases certified, and never above a
brute-force search written here independently of meshmap's solver."""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np
import pytest

from meshmap import make_surface
from meshmap.patterns import make_pattern
from meshmap.placement import Bound, place
from meshmap.tables import read_points
from meshmap.tolerances import GOAL_MET

DATA = Path(__file__).resolve().parent.parent / "data" / "waypoints"
#: ||K||^2 of Fig. 3 before the dense method ("not proven global"), and the share below it
#: an independent search reached.
FIG3_BEFORE = 2.2222528
FIG3_GAIN = 0.21


def _place(*args, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return place(*args, **kw)


def _met_on_path(result, size: float) -> float:
    """The worst distance from the written path, at each way point's theta, to the projected
    way point (the path's own samples: the thetas are among them)."""
    path = result.path
    worst = 0.0
    for w in result.waypoints:
        i = int(np.argmin(np.abs(path.parameter - w["theta"])))
        assert abs(path.parameter[i] - w["theta"]) <= 1e-12 * (1 + abs(w["theta"]))
        worst = max(worst, float(np.linalg.norm(path.points[i] - np.array(w["projected"]))))
    return worst / size


def _fig3(seed: int):
    return _place(make_pattern("square_spiral", {"alpha": 1.0, "omega": 5.0}),
                  make_surface("paraboloid", {"a": 1.0}),
                  read_points(DATA / "paper-fig3-paraboloid.csv"),
                  theta_range=(0, 4 * math.pi), project_waypoints_=True, seed=seed)


def test_fig3_certified_below_the_local_optimum_from_every_seed():
    results = [_fig3(seed) for seed in (0, 3)]
    for r in results:
        assert r.norm2 <= (1 - FIG3_GAIN) * FIG3_BEFORE
        assert r.optimality["status"] == "certified"
        assert r.optimality["local_minima"] >= 1 and r.optimality["resolution"] > 0
        assert r.verdict == "feasible"
        assert _met_on_path(r, 1.0) <= GOAL_MET
        assert r.as_dict()["optimality"] == r.optimality
    assert np.allclose(results[0].K, results[1].K, rtol=0, atol=1e-12)


def test_fig3_warns_of_nothing_numerical():
    """The walk's refused moves may have no F; their differences are not kept, and say
    nothing (a user's ``place`` would print them)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the placement's own warnings have their tests
        warnings.simplefilter("error", RuntimeWarning)
        place(make_pattern("square_spiral", {"alpha": 1.0, "omega": 5.0}),
              make_surface("paraboloid", {"a": 1.0}),
              read_points(DATA / "paper-fig3-paraboloid.csv"),
              theta_range=(0, 4 * math.pi), project_waypoints_=True)


@pytest.mark.parametrize("case, before", [
    ("cone", 1.5297039), ("sphere-spiral", 2.1004221), ("sphere-rose", 1277.125)])
def test_paper_cases_no_worse_and_certified(case, before):
    sphere = make_surface("sphere", {"R": 38.1})
    if case == "cone":
        r = _place(make_pattern("spiral", {}), make_surface("cone", {"a": 1.0}),
                   read_points(DATA / "paper-fig4-cone.csv"), project_waypoints_=True)
    elif case == "sphere-spiral":
        r = _place(make_pattern("spiral", {}), sphere,
                   read_points(DATA / "paper-sphere-spiral.csv"), project_waypoints_=True)
    else:
        r = _place(make_pattern("rose", {}), sphere,
                   read_points(DATA / "paper-sphere-rose.csv"), project_waypoints_=True)
    assert r.norm2 <= before * (1 + 1e-7)
    assert r.optimality["status"] == "certified"
    assert r.verdict == "feasible"
    assert _met_on_path(r, r.path.surface.size) <= GOAL_MET


def test_no_walk_on_a_set_of_isolated_points(monkeypatch):
    """Six way points of an affine K leave a consistent set of dimension 2m - k = 0: each
    kept cell is projected onto one of its points, and there is nothing to walk down (the
    walk only spent its steps halving). Four way points of an affine K leave a surface of
    dimension 2, which is walked."""
    from meshmap.placement import dense

    walked = []
    descend = dense._descend

    def spy(*args, **kwargs):
        walked.append(len(args[1]))
        return descend(*args, **kwargs)

    monkeypatch.setattr(dense, "_descend", spy)
    cone = _place(make_pattern("spiral", {}), make_surface("cone", {"a": 1.0}),
                  read_points(DATA / "paper-fig4-cone.csv"), project_waypoints_=True)
    assert walked == []
    assert cone.optimality["status"] == "certified" and cone.verdict == "feasible"
    assert cone.norm2 == pytest.approx(1.2884842, rel=1e-7)
    sphere = _place(make_pattern("spiral", {}), make_surface("sphere", {"R": 38.1}),
                    read_points(DATA / "paper-sphere-spiral.csv"), project_waypoints_=True)
    assert walked and sphere.optimality["status"] == "certified"


def test_bounds_are_best_found_with_why():
    from meshmap.placement import Bound

    r = _place(make_pattern("spiral", {"alpha": 1.0, "omega": 1.0}),
               make_surface("cylinder", {"a": 1.0}), bounds=[Bound("z", -1, 2), Bound("y", 0.5, 1)],
               theta_range=(0, 6 * math.pi))
    assert r.optimality == {"status": "best found", "why": "bounds present"}


def test_too_many_way_points_are_best_found():
    # seven way points for the six of an affine K: over-determined
    surface = make_surface("plane", {})
    pts = [[math.cos(a), math.sin(a), 0.0] for a in np.linspace(0, 5, 7)]
    r = _place(make_pattern("spiral", {}), surface, pts)
    assert r.optimality["status"] == "best found"
    assert r.optimality["why"] == "too many way points for the dense method"


# the property: never above an independent brute force ------------------------------------

SURFACES = ["plane", "sphere", "ellipsoid", "paraboloid", "hyperbolic-paraboloid"]


def _brute_force(pattern, uv: np.ndarray, theta_range, n: int) -> float:
    """The least ||K||^2 over a plain grid of ``n`` thetas per way point, K by numpy's
    least-norm least squares (an affine K: 6 unknowns, 2 equations per way point)."""
    k = len(uv)
    axis = np.linspace(*theta_range, n)
    grid = np.stack(np.meshgrid(*[axis] * k, indexing="ij"), -1).reshape(-1, k)
    r = pattern(grid)  # (N, k, 2)
    A = np.zeros((len(grid), 2 * k, 6))
    A[:, 0::2, 0], A[:, 0::2, 1], A[:, 0::2, 2] = r[..., 0], r[..., 1], 1.0
    A[:, 1::2, 3], A[:, 1::2, 4], A[:, 1::2, 5] = r[..., 0], r[..., 1], 1.0
    b = uv.ravel()
    best = np.inf
    for i in range(0, len(grid), 4096):  # pinv of a stack is numpy's least-norm lstsq
        x = np.einsum("nij,j->ni", np.linalg.pinv(A[i: i + 4096]), b)
        ok = np.max(np.abs(np.einsum("nij,nj->ni", A[i: i + 4096], x) - b), axis=1) < 1e-9
        if np.any(ok):
            best = min(best, float(np.min(np.sum(x[ok] ** 2, axis=1))))
    return best + 1.0


@pytest.mark.parametrize("seed", range(6))
def test_never_above_a_brute_force(seed):
    rng = np.random.default_rng(seed)
    from meshmap.surfaces import shape_class

    name = SURFACES[seed % len(SURFACES)]
    params = {} if name == "plane" else shape_class(name).random_params(1.0, rng)
    surface = make_surface(name, params)
    pattern = make_pattern("spiral", {"alpha": 0.1, "omega": 1.0})
    theta_range = (0.0, 2 * math.pi)
    k = 2 + seed % 2
    M = rng.normal(scale=1.0, size=(2, 2))
    T = rng.normal(scale=0.3, size=2)
    known_norm2 = float(np.sum(M**2) + np.sum(T**2) + 1)
    theta = rng.uniform(*theta_range, size=k)
    uv = pattern(theta) @ M.T + T
    points = surface.point(uv)
    brute = _brute_force(pattern, surface.inverse(points), theta_range, 96 if k == 2 else 28)
    assert brute < known_norm2  # the known K is not the optimum
    r = _place(pattern, surface, points, theta_range=theta_range)
    assert r.optimality["status"] == "certified"
    assert r.verdict == "feasible"
    assert r.norm2 <= brute * (1 + 1e-9)


def test_a_stationary_start_is_recognised():
    """The refinement's shortcut: a gradient in the span of the equalities' gradients is a
    first-order point (polished briefly); one with a component along the set is not."""
    from meshmap.placement.targets import _stationary
    from meshmap.tolerances import STATIONARY

    rng = np.random.default_rng(3)
    jac = rng.normal(size=(2, 4))
    along = np.linalg.svd(jac)[2][-1]  # a direction in the set's tangent space
    in_span = jac.T @ np.array([1.5, -0.7])
    assert _stationary(in_span, jac)
    assert _stationary(in_span + 0.1 * STATIONARY * np.linalg.norm(in_span) * along, jac)
    assert not _stationary(in_span + 10 * STATIONARY * np.linalg.norm(in_span) * along, jac)
    assert not _stationary(in_span, None)
    assert not _stationary(np.zeros(4), jac)


def test_tied_copies_of_a_minimum_go_to_the_least_thetas():
    """The rose is symmetric: several copies of its best placement tie to rounding; the one
    returned (the least thetas among them) is the same whatever the seed."""
    sphere = make_surface("sphere", {"R": 38.1})
    wps = read_points(DATA / "paper-sphere-rose.csv")
    runs = [place(make_pattern("rose", {}), sphere, wps, project_waypoints_=True, seed=s)
            for s in (0, 7)]
    for sol in runs:
        assert sol.optimality["status"] == "certified"
    np.testing.assert_allclose(runs[0].K, runs[1].K, rtol=0, atol=1e-9)


def test_tied_copies_are_refined_once_for_the_same_placement(monkeypatch):
    """The rose's eight copies of its best placement (walked objectives within 1e-11 of each
    other) are refined once, the copy of least thetas: the placement and its count of
    minima are those of refining every one, to the bit, with fewer refinements."""
    from meshmap.placement import dense

    sphere = make_surface("sphere", {"R": 38.1})
    wps = read_points(DATA / "paper-sphere-rose.csv")

    def run():
        return _place(make_pattern("rose", {}), sphere, wps, project_waypoints_=True)

    once = run()
    monkeypatch.setattr(dense, "_copies", lambda zs, F: list(range(len(zs))))
    every = run()
    assert np.array_equal(once.K, every.K) and once.norm2 == every.norm2
    assert once.optimality["local_minima"] == every.optimality["local_minima"]
    assert once.optimality["refined"] <= every.optimality["refined"] - 7


def test_copies_group_minima_whose_walked_objectives_tie():
    from meshmap.placement.dense import _copies

    zs = [np.array([3.0, 1.0]), np.array([1.0, 2.0]), np.array([0.5, 9.0]),
          np.array([2.0, 2.0])]
    F = np.array([5.0, 5.0 * (1 + 1e-13), 6.0, 5.0 * (1 - 1e-13)])
    assert _copies(zs, F) == [1, 1, 2, 1]  # the least thetas of the tied ones: zs[1]
    assert _copies(zs, None) == [0, 1, 2, 3]


# inside bounds that the optimum without them already keeps ---------------------------------

def _sphere_case():
    sphere = make_surface("sphere", {"R": 2.0})
    pattern = make_pattern("spiral", {"alpha": 0.1, "omega": 1.0})
    points = [[2 * math.sin(a) * math.cos(b), 2 * math.sin(a) * math.sin(b), -2 * math.cos(a)]
              for a, b in [(0.3, 0.2), (0.5, 2.0)]]
    return pattern, sphere, points, (0.0, 2 * math.pi)


def test_inactive_inside_bounds_keep_the_certified_optimum():
    pattern, sphere, points, theta_range = _sphere_case()
    free = _place(pattern, sphere, points, theta_range=theta_range)
    assert free.optimality["status"] == "certified"
    z = free.path.points[:, 2]
    bounds = [Bound("z", float(z.min()) - 0.05, float(z.max()) + 0.05)]
    bounded = _place(pattern, sphere, points, bounds, theta_range=theta_range,
                     bounds_mode="inside")
    assert bounded.optimality["status"] == "certified"
    assert bounded.optimality["bounds"].startswith("inactive")
    assert bounded.norm2 == pytest.approx(free.norm2, rel=1e-12)
    assert all(b["error"] == 0 for b in bounded.bounds)
    assert _met_on_path(bounded, sphere.size) <= 1e-9


def test_active_inside_bounds_are_searched_with_the_bounds():
    pattern, sphere, points, theta_range = _sphere_case()
    free = _place(pattern, sphere, points, theta_range=theta_range)
    z = free.path.points[:, 2]
    top = float(z.min() + 0.8 * np.ptp(z))  # the free optimum's path goes above this
    bounded = _place(pattern, sphere, points, [Bound("z", -2.0, top)],
                     theta_range=theta_range, bounds_mode="inside")
    assert "bounds" not in bounded.optimality
    assert bounded.optimality["status"] == "best found"
    assert bounded.verdict == "feasible"
    assert bounded.path.points[:, 2].max() <= top + 1e-9 * sphere.size
    assert bounded.norm2 >= free.norm2 * (1 - 1e-12)  # a constraint more: never lower


# the grid's pieces against plain numpy -------------------------------------------------------

def _problem(transform: str, objective: str, surface=None):
    from meshmap.placement import transform_family
    from meshmap.placement.problem import Problem

    tr = transform_family(transform)
    Q, q0 = tr.objective(objective)
    return Problem(pattern=make_pattern("spiral", {"alpha": 0.3, "omega": 1.0}),
                   surface=surface or make_surface("plane", {}), transform=tr, Q=Q, q0=q0,
                   theta_range=(0, 4 * math.pi), targets=[], goals=[], samples=200)


@pytest.mark.parametrize("transform, objective",
                         [("affine", "paper"), ("affine", "shape"), ("similarity", "paper")])
def test_free_objective_matches_numpy(transform, objective):
    """``F = y^T S^-1 y``, ``S = B Q^-1 B^T``, over a batch of thetas: the affine K under
    ||K||^2 solves one system per coordinate of the targets, the others the whole one; both
    as numpy's solve does, and NaN where the way points are dependent
    (``det(S / (tr S / 2k)) <= 1e-12``: two on one pattern point, three nearly in line)."""
    from meshmap.placement.dense import _free_F, _row_block

    pr = _problem(transform, objective)
    Qinv = np.linalg.inv(pr.Q)
    assert (_row_block(pr, Qinv) is not None) == (objective == "paper" and transform == "affine")
    rng = np.random.default_rng(5)
    k = pr.transform.size // 2
    y = rng.normal(size=(k, 2))
    theta = rng.uniform(0, 4 * math.pi, size=(2000, k))
    theta[:10, 1] = theta[:10, 0]  # dependent: one point twice
    got = _free_F(pr, Qinv, theta, y)
    B = pr.transform.basis(pr.pattern(theta)).reshape(len(theta), 2 * k, -1)
    S = B @ Qinv @ np.swapaxes(B, 1, 2)
    scale = np.trace(S, axis1=1, axis2=2) / (2 * k)
    dependent = np.linalg.det(S / scale[:, None, None]) <= 1e-12
    assert np.all(dependent[:10]) and not np.all(dependent)
    want = np.einsum("i,ni->n", y.ravel(), np.linalg.solve(S[~dependent],
                                                         y.ravel()[None, :, None])[..., 0])
    assert np.array_equal(np.isnan(got), dependent)
    np.testing.assert_allclose(got[~dependent], want, rtol=1e-9)


@pytest.mark.parametrize("transform", ["affine", "similarity"])
def test_coefficient_scale_is_the_spectral_norm(transform):
    """Each combination coefficient of the constrained case is a scaled rotation: its closed-
    form scale is numpy's spectral norm, for every other way point and every base one."""
    from meshmap.placement.dense import _coefficients, _scale

    pr = _problem(transform, "paper")
    m = pr.transform.size // 2
    y = np.random.default_rng(11).normal(size=(m + 3, 2))
    coef = _coefficients(pr, y, list(range(m)))
    assert len(coef) == 3
    for row in coef:
        for c in row:
            assert _scale(c) == pytest.approx(np.linalg.norm(c, 2), rel=1e-14, abs=1e-300)


def test_kept_minima_against_a_loop():
    """A kept cell is a minimum when no kept neighbour (of the 3^m - 1 around it) whose
    projected thetas lie within 3 cells of its own has a smaller F: the vectorised grid
    against a loop over every pair."""
    from itertools import product

    from meshmap.placement.dense import _kept_minima

    rng = np.random.default_rng(11)
    n, m, h = 9, 3, 0.1
    idx = np.sort(rng.choice(n**m, size=500, replace=False))
    cells = np.stack(np.unravel_index(idx, (n,) * m), axis=-1)
    # thetas near the cell's centre, a fifth of them on another branch, far away
    z = np.concatenate([(cells + 0.5) * h, rng.uniform(0, 1, size=(len(idx), 1))], axis=1)
    z[rng.random(len(idx)) < 0.2] += 1.0
    F = rng.random(len(idx))
    F[:5] = np.inf  # kept cells whose base points do not fix K
    where = {tuple(c): i for i, c in enumerate(cells)}
    want = []
    for i, c in enumerate(cells):
        if not np.isfinite(F[i]):
            continue
        better = False
        for step in product((-1, 0, 1), repeat=m):
            j = where.get(tuple(c + step)) if any(step) else None
            if j is not None and np.max(np.abs(z[j] - z[i])) <= 3 * h and F[j] < F[i]:
                better = True
        if not better:
            want.append(i)
    assert _kept_minima(idx, z, F, n, m, h) == want


def test_the_cover_is_the_same_on_one_core(monkeypatch):
    """The grid's chunks run on every core; each cell's result depends on its cell only, so
    one thread gives the same placement to the bit."""
    import meshmap.chunks

    both = _fig3(0)
    monkeypatch.setattr(meshmap.chunks, "workers", lambda: 1)
    one = _fig3(0)
    assert np.array_equal(one.K, both.K) and one.optimality == both.optimality


def test_the_path_at_a_theta_array_seen_before_is_the_path_there():
    """``Problem.path`` keeps the pattern's points at the last few large theta arrays: asked
    again, at a changed copy, or at the same array changed in place, it answers as if new."""
    pr = _problem("affine", "paper", make_surface("sphere", {"R": 3.0}))
    rng = np.random.default_rng(2)
    p = rng.normal(scale=0.3, size=6)
    theta = np.linspace(0.0, 4.0, 200)

    def fresh(theta):
        M, T = pr.transform.linear_part(p), pr.transform.translation(p)
        pts, jac = pr.surface.point_and_jacobian(pr.pattern(theta) @ M.T + T)
        return pts, jac, pr.pattern.derivative(theta) @ M.T

    for _ in range(2):
        for got, want in zip(pr.path(p, theta), fresh(theta)):
            assert np.array_equal(got, want)
    moved = theta.copy()
    moved[7] += 0.1
    assert np.array_equal(pr.path(p, moved)[0], fresh(moved)[0])
    theta[9] += 0.2  # the array asked for before, changed in place
    assert np.array_equal(pr.path(p, theta)[2], fresh(theta)[2])
    assert np.array_equal(pr.flat(p, theta), pr.pattern(theta) @ pr.transform.linear_part(p).T
                          + pr.transform.translation(p))


def test_the_walk_moves_only_the_rows_whose_step_is_still_open():
    """A row whose step has halved below 1e-9 of the range has settled: the walk's later
    trials leave it out (it spent them halving), and it keeps where it settled."""
    from meshmap.placement import dense

    calls = []

    def trial(z, step, at_z):  # F = |theta|, every move towards 0
        calls.append(len(z))
        moved = z - step[:, None] * np.sign(z)
        return moved, np.abs(moved[:, 0]), np.ones(len(z), dtype=bool), ()

    z = np.array([[0.0], [1.0], [3.0]])
    out, F = dense._walk(z, np.abs(z[:, 0]), 0.5, (-5.0, 5.0), trial)
    assert calls[0] == 3 and min(calls) < 3
    assert out[0, 0] == 0.0 and np.all(F == np.abs(out[:, 0]))
    assert np.all(F <= 1e-5)  # 1 and 3 walked to within 1e-5 of 0 in the 40 steps


def test_the_walk_hands_each_trial_what_its_rows_own_trial_gave():
    """A trial's ``at_z`` is what the trial that moved each row there returned (the start's
    state for a row not moved yet): the free walk's parameters at z, not computed twice."""
    from meshmap.placement import dense

    def trial(z, step, at_z):  # F = |theta|; the state is the theta it was made at
        (made_at,) = at_z
        assert np.array_equal(made_at, z)
        moved = z - step[:, None] * np.sign(z)
        return moved, np.abs(moved[:, 0]), np.ones(len(z), dtype=bool), (moved.copy(),)

    z = np.array([[0.5], [1.0], [-3.0]])
    out, _ = dense._walk(z, np.abs(z[:, 0]), 0.5, (-5.0, 5.0), trial, (z.copy(),))
    assert np.all(np.abs(out) <= 1e-5)
