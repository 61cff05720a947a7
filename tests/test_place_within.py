"""Way points within a radius (``place(waypoint_radius=R)``, ``--waypoint-radius``): every way
point within R on the written samples, ||K||^2 no larger than the exact placement's, R = 0 the
exact placement itself, a tiny R converging to it through the cone program, and a local
optimum no worse than one found independently (SLSQP on the true 3D distances)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from quiet_place import place_quietly as _place
from scipy.optimize import minimize
from triangulated import triangulated_height_field

from meshmap import ParameterError, make_surface
from meshmap.cli.main import main
from meshmap.patterns import make_pattern
from meshmap.placement import Bound
from meshmap.tables import read_points

DATA = Path(__file__).resolve().parent.parent / "data" / "waypoints"
ROSE = DATA / "paper-sphere-rose.csv"
SPHERE = {"R": 38.1}
#: The written samples may pass a way point no farther than R by this share of R.
SAMPLED = 1e-9


def _rose(**kw):
    return _place(make_pattern("rose", {}), make_surface("sphere", SPHERE), read_points(ROSE),
                  project_waypoints_=True, **kw)


@pytest.fixture(scope="module")
def exact():
    return _rose()


@pytest.fixture(scope="module", params=[0.5, 1.0])
def within(request):
    return request.param, _rose(waypoint_radius=request.param)


def _sample_distances(points: np.ndarray, placed) -> np.ndarray:
    """Each projected way point's distance to the nearest of ``points`` (the path's samples)."""
    proj = np.array([w["projected"] for w in placed.waypoints])
    return np.linalg.norm(points[None, :, :] - proj[:, None, :], axis=-1).min(axis=1)


def _params(K: np.ndarray) -> np.ndarray:
    return np.array([K[0, 0], K[0, 1], K[0, 2], K[1, 0], K[1, 1], K[1, 2]])


def _slsqp_reference(exact, radius: float) -> float:
    """The least ||K||^2 with every true 3D distance within ``radius``, by SLSQP over K and the
    thetas from the exact placement (independent of the cone programs): a local optimum."""
    surface, pattern = make_surface("sphere", SPHERE), make_pattern("rose", {})
    proj = np.array([w["projected"] for w in exact.waypoints])
    z0 = np.r_[_params(exact.K), [w["theta"] for w in exact.waypoints]]

    def misses(z):
        k = z[:6].reshape(2, 3)
        uv = pattern(z[6:]) @ k[:, :2].T + k[:, 2]
        return radius**2 - np.sum((surface.point(uv) - proj) ** 2, axis=1)

    found = minimize(lambda z: z[:6] @ z[:6] + 1, z0, jac=lambda z: np.r_[2 * z[:6], 0, 0, 0, 0],
                     constraints=[{"type": "ineq", "fun": misses}], method="SLSQP",
                     options={"maxiter": 500, "ftol": 1e-14})
    # SLSQP meets its constraints to about 1e-8 of R (its line search stops there)
    assert np.all(np.sqrt(radius**2 - misses(found.x)) <= radius * (1 + 1e-8))
    return float(found.fun)


# --- the paper's sphere rose -----------------------------------------------------------------
def test_every_waypoint_within_the_radius_on_the_samples(within):
    radius, placed = within
    assert placed.verdict == "feasible" and placed.max_error == 0
    assert np.all(_sample_distances(placed.path.points, placed) <= radius * (1 + SAMPLED))
    for w in placed.waypoints:  # the reported distance is the one at the sampled theta
        assert w["radius"] == radius and w["distance"] <= radius
        i = int(np.argmin(np.abs(placed.path.parameter - w["theta"])))
        at = np.linalg.norm(placed.path.points[i] - np.array(w["projected"]))
        assert at == pytest.approx(w["distance"], rel=1e-9, abs=1e-12)


def test_norm_below_the_exact_placement(within, exact):
    radius, placed = within
    report = placed.as_dict()
    assert report["exact"]["norm2"] == exact.norm2
    assert report["exact"]["objective_value"] == exact.objective_value
    assert report["exact"]["K"] == exact.K.tolist()
    assert report["waypoint_radius"] == radius
    # R matters here: the least ||K||^2 drops strictly, by percents (1277.125 exactly)
    assert placed.norm2 < (1 - 0.05) * exact.norm2
    assert placed.objective_value == pytest.approx(placed.norm2, rel=1e-12)


def test_a_local_optimum_no_worse_than_an_independent_search(within, exact):
    radius, placed = within
    reference = _slsqp_reference(exact, radius)
    assert reference < exact.norm2
    assert placed.norm2 <= reference * (1 + 1e-5)


def test_active_constraints_are_the_ones_at_the_radius(within):
    radius, placed = within
    flags = [w["active"] for w in placed.waypoints]
    assert any(flags)
    for w in placed.waypoints:
        assert 0 < w["linear_radius"] <= radius
        if w["active"]:
            assert w["distance"] >= 0.99 * radius
        else:  # an inactive way point is passed well inside its ball
            assert w["distance"] < (1 - 1e-3) * radius


def test_best_found_with_why(within):
    _, placed = within
    assert placed.optimality["status"] == "best found"
    assert "fixed thetas" in placed.optimality["why"]
    assert placed.method == "within radius"
    assert placed.within["from_cone"] and placed.within["rounds"] >= 1


def test_radius_zero_is_the_exact_placement_bit_for_bit(exact):
    zero = _rose(waypoint_radius=0.0)
    assert np.array_equal(zero.K, exact.K)
    assert np.array_equal(zero.path.points, exact.path.points)
    a, b = zero.as_dict(), exact.as_dict()
    a.pop("solve_time"), b.pop("solve_time")
    assert a == b and "waypoint_radius" not in a


def test_a_tiny_radius_converges_to_the_exact_placement(exact):
    radius = 1e-9 * 38.1
    tiny = _rose(waypoint_radius=radius)
    assert tiny.within["from_cone"]  # the cone program's solution, not the exact one kept
    assert not np.array_equal(tiny.K, exact.K)
    assert np.max(np.abs(tiny.K - exact.K)) <= 1e-6
    assert tiny.norm2 <= exact.norm2
    assert np.all(_sample_distances(tiny.path.points, tiny) <= radius * (1 + SAMPLED))


def test_similarity_keeps_the_shape():
    exact = _rose(transform="similarity")
    placed = _rose(transform="similarity", waypoint_radius=1.0)
    K = placed.K
    assert K[0, 0] == K[1, 1] and K[0, 1] == -K[1, 0]
    assert placed.norm2 < exact.norm2
    assert np.all(_sample_distances(placed.path.points, placed) <= 1.0 * (1 + SAMPLED))


# --- other surfaces and objectives -------------------------------------------------------------
def _cylinder_case():
    """A spiral on the unit cylinder and four way points made by a known K."""
    cylinder = make_surface("cylinder", {"a": 1.0})
    pattern = make_pattern("spiral", {"alpha": 1.0, "omega": 1.0})
    K = np.array([[0.05, -0.02, 0.3], [0.03, 0.06, -0.2], [0, 0, 1]])
    pts = cylinder.point(pattern(np.array([2.0, 7.0, 11.0, 15.0])) @ K[:2, :2].T + K[:2, 2])
    return pattern, cylinder, pts, {"theta_range": (0, 6 * math.pi), "solver_samples": 800}


def test_affine_on_a_periodic_cylinder():
    """The cylinder's chart is periodic around: way points met modulo the perimeter."""
    pattern, cylinder, pts, kw = _cylinder_case()
    exact = _place(pattern, cylinder, pts, **kw)
    placed = _place(pattern, cylinder, pts, waypoint_radius=0.05, **kw)
    assert placed.norm2 < exact.norm2
    assert np.all(_sample_distances(placed.path.points, placed) <= 0.05 * (1 + SAMPLED))


def test_ordered_way_points_keep_their_order():
    pattern, cylinder, pts, kw = _cylinder_case()
    placed = _place(pattern, cylinder, pts, ordered=True, waypoint_radius=0.05, **kw)
    thetas = [w["theta"] for w in placed.waypoints]
    assert thetas == sorted(thetas)
    assert np.all(_sample_distances(placed.path.points, placed) <= 0.05 * (1 + SAMPLED))


def test_shape_objective_on_the_paraboloid():
    args = (make_pattern("square_spiral", {"alpha": 1.0, "omega": 5.0}),
            make_surface("paraboloid", {"a": 1.0}), read_points(DATA / "paper-fig3-paraboloid.csv"))
    kw = {"theta_range": (0, 4 * math.pi), "project_waypoints_": True, "objective": "shape"}
    exact = _place(*args, **kw)
    placed = _place(*args, waypoint_radius=0.02, **kw)
    assert placed.objective_value < exact.objective_value
    assert placed.as_dict()["exact"]["objective_value"] == exact.objective_value
    assert np.all(_sample_distances(placed.path.points, placed) <= 0.02 * (1 + SAMPLED))


def test_on_a_piecewise_linear_surface():
    surface = triangulated_height_field()
    pattern = make_pattern("spiral", {"alpha": 1.0, "omega": 1.0})
    K = np.array([[0.08, -0.03, 0.1], [0.03, 0.08, -0.1], [0, 0, 1]])
    pts = surface.point(pattern(np.array([3.0, 8.0, 13.0])) @ K[:2, :2].T + K[:2, 2])
    kw = {"theta_range": (0, 6 * math.pi), "solver_samples": 800}
    exact = _place(pattern, surface, pts, **kw)
    placed = _place(pattern, surface, pts, waypoint_radius=0.05, **kw)
    assert placed.norm2 < exact.norm2
    assert np.all(_sample_distances(placed.path.points, placed) <= 0.05 * (1 + SAMPLED))


def test_over_determined_exact_placement_met_within_a_radius():
    """Seven noisy way points for the six parameters of an affine K: no K passes them all,
    but the true one passes each within its noise."""
    plane = make_surface("plane", {})
    pattern = make_pattern("spiral", {"alpha": 1.0, "omega": 1.0})
    K = np.array([[0.1, -0.02, 0.2], [0.03, 0.09, -0.1], [0, 0, 1]])
    uv = pattern(np.linspace(2, 16, 7)) @ K[:2, :2].T + K[:2, 2]
    noise = 0.004 * np.random.default_rng(3).standard_normal((7, 2))
    pts = np.column_stack([uv + noise, np.zeros(7)])
    kw = {"theta_range": (0, 6 * math.pi), "solver_samples": 800}
    exact = _place(pattern, plane, pts, **kw)
    assert exact.verdict == "over-determined" and exact.max_error > 1e-3
    placed = _place(pattern, plane, pts, waypoint_radius=0.02, **kw)
    assert placed.verdict == "feasible"
    assert np.all(_sample_distances(placed.path.points, placed) <= 0.02 * (1 + SAMPLED))
    with pytest.raises(ParameterError, match="no placement passes every way point within"):
        _place(pattern, plane, pts, waypoint_radius=1e-6, **kw)


@pytest.mark.parametrize("kw, needle", [
    ({"waypoint_radius": -1.0}, "finite length >= 0"),
    ({"waypoint_radius": math.nan}, "finite length >= 0"),
    ({"waypoint_radius": math.inf}, "finite length >= 0"),
    ({"waypoint_radius": 0.5, "transform": "rigid"}, "rigid K is not"),
    ({"waypoint_radius": 0.5, "bounds": [Bound("z", 0, 30)]}, "with bounds is not supported"),
])
def test_refusals(kw, needle):
    with pytest.raises(ParameterError, match=needle):
        _rose(**kw)


def test_needs_waypoints():
    with pytest.raises(ParameterError, match="needs way points"):
        _place(make_pattern("spiral", {}), make_surface("cylinder", {"a": 1.0}),
               bounds=[Bound("z", -1, 2)], theta_range=(0, 6 * math.pi), waypoint_radius=0.1)


# --- the command --------------------------------------------------------------------------------
def test_cli_json_summary_and_written_samples(tmp_path, capsys):
    from meshmap.cli.place_cmd import summary

    csv = tmp_path / "rose.csv"
    code = main(["place", "--surface", "sphere", "--param", "R=38.1", "--pattern", "rose",
                 "--waypoints", str(ROSE), "--project-waypoints", "--waypoint-radius", "0.5",
                 "--csv", str(csv), "--json"])
    out, err = capsys.readouterr()
    assert code == 0, err
    doc = json.loads(out)
    report = doc["placement"]
    assert report["waypoint_radius"] == 0.5
    assert report["norm2"] < report["exact"]["norm2"] == pytest.approx(1277.125, abs=1e-3)
    assert all({"radius", "distance", "active"} <= set(w) for w in report["waypoints"])
    header = csv.read_text().splitlines()[0].split(",")
    rows = np.loadtxt(csv, delimiter=",", skiprows=1)
    xyz = rows[:, [header.index(c) for c in ("x", "y", "z")]]
    proj = np.array([w["projected"] for w in report["waypoints"]])
    nearest = np.linalg.norm(xyz[None] - proj[:, None], axis=-1).min(axis=1)
    # the CSV's digits: R plus the rounding of the written coordinates
    assert np.all(nearest <= 0.5 * (1 + SAMPLED) + 1e-9 * 38.1)
    text = summary(doc)
    assert "exact       ||K||^2 1277.13 through every way point; within 0.5:" in text
    assert text.count("of radius 0.5 (") == 4


# --- the cone program itself -----------------------------------------------------------------------
@pytest.mark.parametrize("radius", [1e-6, 0.5, 3.0])
def test_cone_program_against_slsqp_for_fixed_thetas(exact, radius):
    """The cone program (solved in units of R about the last p) has the optimum SLSQP finds
    for the same linearised constraints and thetas, written here from the definitions, to
    Clarabel's accuracy (1e-8), and meets its cones to 1e-4 of R even at R = 1e-6 (solved
    for p itself, unscaled, it misses them by 9% of R there)."""
    from meshmap.placement import transform_family
    from meshmap.placement.problem import Problem
    from meshmap.placement.within import _cone

    surface, pattern = make_surface("sphere", SPHERE), make_pattern("rose", {})
    tr = transform_family("affine")
    Q, q0 = tr.objective("paper")
    problem = Problem(pattern=pattern, surface=surface, transform=tr, Q=Q, q0=q0,
                      theta_range=(0, 2 * math.pi), targets=[], goals=[], samples=200)
    projected = np.array([w["projected"] for w in exact.waypoints])
    theta = np.array([w["theta"] for w in exact.waypoints])
    # a start off the way points, so the linearisation's point is not the way point itself
    p0 = _params(exact.K) * (1 + 1e-4)
    y = pattern(theta) @ p0.reshape(2, 3)[:, :2].T + p0.reshape(2, 3)[:, 2]
    at, jac = surface.point(y), surface.jacobian(y)
    r = np.full(len(theta), radius)
    p, residual, _ = _cone(problem, np.linalg.cholesky(Q).T, projected, p0, theta, r, radius)

    def gap(q):  # r_j^2 - ||S(y_j) - x_j + J(y_j) (B_j q - y_j)||^2, from K's rows
        k = q.reshape(2, 3)
        delta = pattern(theta) @ k[:, :2].T + k[:, 2] - y
        model = at - projected + np.einsum("kij,kj->ki", jac, delta)
        return radius**2 - np.sum(model**2, axis=1)

    # SLSQP in units where the step is about 1 and the cones' slack about 1 (for R = 1e-6 in
    # plain units it stops at its iteration limit, its constraints unmet)
    rows = np.einsum("kij,kjd->kid", jac, tr.basis(pattern(theta))).reshape(-1, 6)
    s = radius / np.max(np.linalg.norm(rows, axis=0))
    scale = s * np.linalg.norm(p0)

    def step_cost(u):  # (||p0 + s u||^2 - ||p0||^2) / scale
        return (2 * s * p0 @ u + s * s * u @ u) / scale

    ref = minimize(step_cost, np.zeros(6), jac=lambda u: (2 * s * p0 + 2 * s * s * u) / scale,
                   method="SLSQP",
                   constraints=[{"type": "ineq", "fun": lambda u: gap(p0 + s * u) / radius**2}],
                   options={"maxiter": 500, "ftol": 1e-15})
    ref_x = p0 + s * ref.x
    ref_fun = float(ref_x @ ref_x)
    assert np.all(residual <= radius * (1 + 1e-4))
    assert np.all(gap(ref_x) >= -1e-3 * radius**2)  # (SLSQP's own accuracy)
    assert abs(p @ p - ref_fun) <= 1e-8 * ref_fun
