"""Placement (eqs. 23, 25, 26): the paper's cases, the global optimum, properties, refusals."""

from __future__ import annotations

import math
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from quiet_place import place_quietly as _place
from quiet_place import record_refinements

from meshmap import ParameterError, make_surface
from meshmap.errors import UnknownNameError
from meshmap.patterns import make_pattern
from meshmap.placement import TRANSFORMS, Bound, parse_bound, place
from meshmap.tables import read_points

DATA = Path(__file__).resolve().parent.parent / "data" / "waypoints"
sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "benchmarks"))


# --- Fig. 2: bounds on a cylinder, and the global optimum --------------------------------------
@pytest.fixture(scope="module")
def fig2():
    surface = make_surface("cylinder", {"a": 1.0})
    pattern = make_pattern("spiral", {"alpha": 1.0, "omega": 2.0})
    with pytest.warns(UserWarning, match="flattens the pattern onto a line"):
        placed = place(pattern, surface, bounds=[Bound("z", -1, 2), Bound("y", 0.5, 1)],
                       theta_range=(0, 6 * math.pi))
    return placed


def test_fig2_bounds_met_on_the_continuous_path(fig2):
    assert fig2.verdict == "feasible"
    by_side = {(b["axis"], b["side"]): b for b in fig2.bounds}
    for (axis, side), target in {("z", "min"): -1, ("z", "max"): 2, ("y", "min"): 0.5,
                                 ("y", "max"): 1}.items():
        assert abs(by_side[axis, side]["achieved"] - target) < 1e-9
    # independently of the report: a dense sampling never leaves the box by more than 1e-9
    theta = np.linspace(0, 6 * math.pi, 200001)
    k = fig2.K
    uv = make_pattern("spiral", {"omega": 2.0})(theta) @ k[:2, :2].T + k[:2, 2]
    pts = make_surface("cylinder", {"a": 1.0}).point(uv)
    assert pts[:, 2].min() > -1 - 1e-9 and pts[:, 2].max() < 2 + 1e-9
    assert pts[:, 1].min() > 0.5 - 1e-9 and pts[:, 1].max() <= 1 + 1e-12
    assert by_side["y", "max"]["kind"] == "rim-line"  # y = 1 is the cylinder's own extreme


def test_fig2_is_the_global_optimum(fig2):
    from fig2_reference import fig2_global

    best = fig2_global(2.0, n_phi=20000, n_theta=4000)
    assert abs(fig2.norm2 - best["norm2"]) < 1e-9 * best["norm2"]
    assert fig2.norm2 == pytest.approx(2.2396276114, abs=1e-9)


def test_fig2_exported_samples_attain_the_bounds(fig2):
    pts = fig2.path.points
    assert abs(pts[:, 2].min() + 1) < 1e-9 and abs(pts[:, 2].max() - 2) < 1e-9
    assert abs(pts[:, 1].min() - 0.5) < 1e-9


def test_fig2_similarity_is_infeasible_and_goes_straight_to_the_compromise(monkeypatch):
    """A similarity cannot make the round spiral 3 tall in z and pi/3 wide round the axis:
    every polished start misses y min by more than 1, so no constrained refinement runs (it
    took SLSQP's iteration limit 8 times over, for nothing). The least-squares compromise
    meets z on both sides and y max, and misses y min by 0.598 (E_cd 0.3575): a round of its
    refinement reached it, and a later round, tracking another extreme of y than the one that
    became the least, ended at 0.746 (E_cd 0.5559), which was returned before the best round
    was kept. The exact compromise then finishes it (E_cd 0.0914:
    ``test_place_compromise.py``)."""
    seen = record_refinements(monkeypatch)
    placed = _place(make_pattern("spiral", {"alpha": 1.0, "omega": 2.0}),
                    make_surface("cylinder", {"a": 1.0}),
                    bounds=[Bound("z", -1, 2), Bound("y", 0.5, 1)],
                    theta_range=(0, 6 * math.pi), transform="similarity")
    regimes = [c.problem.combination.name for c in seen]
    sse = [c.result.sse for c in seen]
    assert placed.verdict == "infeasible"
    assert regimes and set(regimes) == {"compromise", "exact compromise"}
    assert regimes.index("exact compromise") == len(regimes) - 1
    assert min(sse[:-1]) == pytest.approx(0.3575, abs=1e-4)  # the compromise's best
    assert placed.E_cd < 0.26 * min(sse[:-1])


# --- Fig. 3: way points on a paraboloid ----------------------------------------------------------
def test_fig3_waypoints_met_after_projection():
    surface = make_surface("paraboloid", {"a": 1.0})
    pattern = make_pattern("square_spiral", {"alpha": 1.0, "omega": 5.0})
    points = read_points(DATA / "paper-fig3-paraboloid.csv")
    with pytest.raises(ParameterError, match="off the surface"):
        place(pattern, surface, points, theta_range=(0, 4 * math.pi))
    placed = _place(pattern, surface, points, theta_range=(0, 4 * math.pi),
                    project_waypoints_=True)
    assert placed.verdict == "feasible"
    offsets = [w["offset"] for w in placed.waypoints]
    assert max(offsets) == pytest.approx(0.0344, abs=5e-4)  # (1, 0.28, 1), see docs/maths.md
    for w in placed.waypoints:
        assert w["distance"] < 1e-9
        # the exported samples contain the way point itself
        gaps = np.linalg.norm(placed.path.points - np.array(w["projected"]), axis=1)
        assert gaps.min() < 1e-9
    assert placed.E_cd < 1e-18


# --- Fig. 4: six way points and four bounds on a cone: over-determined ---------------------------
def test_fig4_is_over_determined_and_reports_each_miss():
    surface = make_surface("cone", {"a": 1.0})
    pattern = make_pattern("square_spiral", {"alpha": 1.0, "omega": 5.0})
    points = read_points(DATA / "paper-fig4-cone.csv")
    with pytest.warns(UserWarning, match="over-determined: 10 equations"):
        placed = place(pattern, surface, points, [Bound("z", 1.07, 2.8), Bound("y", -0.67, 1.4)],
                       theta_range=(0, 4 * math.pi), project_waypoints_=True)
    assert placed.verdict == "over-determined"
    assert (placed.equations, placed.dof) == (10, 6)
    misses = [w["distance"] for w in placed.waypoints] + [b["error"] for b in placed.bounds]
    assert len(misses) == 10 and all(np.isfinite(misses))
    assert placed.E_cd == pytest.approx(sum(m * m for m in misses), rel=1e-12)
    assert 0 < placed.E_cd < 1e-2  # a compromise, not a failure (the paper: about 1e-3)


# --- the sphere experiment (section V) -------------------------------------------------------------
@pytest.mark.parametrize("name, file", [("spiral", "paper-sphere-spiral.csv"),
                                        ("rose", "paper-sphere-rose.csv")])
def test_sphere_experiment_on_the_top_hemisphere(name, file):
    surface = make_surface("sphere", {"R": 38.1})
    points = read_points(DATA / file)
    placed = _place(make_pattern(name, {}), surface, points, project_waypoints_=True)
    assert placed.verdict == "feasible"
    assert max(w["distance"] for w in placed.waypoints) < 1e-9 * 38.1
    assert placed.path.points[:, 2].min() > 0  # the whole path on the top hemisphere
    if name == "rose":  # (1.78, -20.33, 31.18) lies 0.83 mm inside the sphere
        assert placed.waypoints[0]["offset"] == pytest.approx(0.83, abs=0.01)


# --- properties --------------------------------------------------------------------------------
SURFACES = [("sphere", {"R": 2.0}), ("cylinder", {"a": 1.5}), ("cone", {"a": 0.7}),
            ("paraboloid", {"a": 1.0}), ("torus", {"c": 3.0, "a": 1.0}), ("plane", {}),
            ("ellipsoid", {"a": 3.0, "b": 2.0, "c": 1.5})]


@settings(max_examples=8, deadline=None, derandomize=True)
@given(which=st.integers(0, len(SURFACES) - 1), angle=st.floats(0, 2 * math.pi),
       scale=st.floats(0.03, 0.08), count=st.integers(2, 4), seed=st.integers(0, 10**6))
def test_waypoints_from_a_known_K_are_met(which, angle, scale, count, seed):
    kind, params = SURFACES[which]
    surface = make_surface(kind, params)
    pattern = make_pattern("spiral", {"alpha": 1.0, "omega": 1.0})
    c, s = math.cos(angle), math.sin(angle)
    K = np.array([[scale * c, -scale * s, 0.05], [scale * s, scale * c, -0.03], [0, 0, 1]])
    rng = np.random.default_rng(seed)
    theta = np.sort(rng.uniform(0.5, 6 * math.pi - 0.5, count))
    uv = pattern(theta) @ K[:2, :2].T + K[:2, 2]
    points = surface.point(uv)
    placed = _place(pattern, surface, points, theta_range=(0, 6 * math.pi),
                    transform="similarity", solver_samples=800)
    assert placed.verdict == "feasible"
    assert max(w["distance"] for w in placed.waypoints) < 1e-9 * surface.size


@pytest.mark.parametrize("transform", ["affine", "similarity", "rigid"])
def test_one_waypoint_goes_where_the_least_norm_puts_it(transform):
    """One way point w on the plane, a spiral of outer radius rho: the least ||K||^2 puts w
    at the spiral's far end (theta = 6 pi), with M r aligned to w. In closed form:
    affine 1 + |w|^2 / (1 + rho^2), similarity 1 + 2 |w|^2 / (2 + rho^2) (M = s R),
    rigid 3 + (|w| - rho)^2. Starts centred on w alone all stop at the spiral's centre."""
    pattern = make_pattern("spiral", {"alpha": 0.02, "omega": 2.0})
    w, rho = 0.5, 0.02 * 6 * math.pi
    best = {"affine": 1 + w**2 / (1 + rho**2), "similarity": 1 + 2 * w**2 / (2 + rho**2),
            "rigid": 3 + (w - rho) ** 2}[transform]
    placed = _place(pattern, make_surface("plane", {}), [[w, 0.0, 0.0]],
                    theta_range=(0, 6 * math.pi), transform=transform)
    assert placed.waypoints[0]["distance"] < 1e-12 and placed.method in ("way points", "dense")
    assert placed.waypoints[0]["theta"] == pytest.approx(6 * math.pi, abs=1e-9)
    assert abs(placed.norm2 - best) < 1e-12 * best


def test_similarity_and_rigid_keep_the_shape():
    surface = make_surface("sphere", {"R": 38.1})
    points = read_points(DATA / "paper-sphere-spiral.csv")[:2]
    sim = _place(make_pattern("spiral", {}), surface, points, project_waypoints_=True,
                 transform="similarity")
    m = sim.K[:2, :2]
    assert abs(m[0, 0] - m[1, 1]) < 1e-14 and abs(m[0, 1] + m[1, 0]) < 1e-14
    rigid = _place(make_pattern("spiral", {}), surface, points[:1], project_waypoints_=True,
                   transform="rigid")
    assert np.allclose(np.linalg.svd(rigid.K[:2, :2], compute_uv=False), 1.0, atol=1e-12)
    assert rigid.verdict == "feasible"


def test_inside_bounds_keep_the_path_inside():
    surface = make_surface("cylinder", {"a": 1.0})
    pattern = make_pattern("spiral", {"alpha": 0.02, "omega": 2.0})  # 0.38 across: it fits
    placed = _place(pattern, surface, [[1.0, 0.0, 0.5]], [Bound("z", -1, 2), Bound("y", -0.5, 0.5)],
                    theta_range=(0, 6 * math.pi), bounds_mode="inside", transform="rigid")
    assert placed.verdict == "feasible"
    for b in placed.bounds:
        assert b["error"] <= 1e-9
    assert placed.path.points[:, 2].min() >= -1 - 1e-9 and placed.path.points[:, 2].max() <= 2 + 1e-9


def test_exact_bounds_are_met_from_the_way_points_own_optimum():
    """A way point and an exact z range on a cylinder: the screened starts' polish runs off
    (it once ended "infeasible" with ||K||^2 = 1.25e9); bending the way point's own optimum
    onto the bounds meets every goal with a K of ordinary size."""
    cyl = make_surface("cylinder", {"a": 1.0})
    pattern = make_pattern("spiral", {"alpha": 0.1, "omega": 1.0})
    point = [[0.9997888996582449, 0.020546438137931198, 1.1699269564582637]]
    bound = Bound("z", 0.5672400003090977, 1.0945239130358886)
    r = _place(pattern, cyl, point, [bound], theta_range=(0, 2 * math.pi), bounds_mode="exact")
    assert r.verdict == "feasible"
    assert r.max_error <= 1e-9
    z = r.path.points[:, 2]
    assert z.min() >= bound.low - 1e-9 and z.max() <= bound.high + 1e-9
    assert r.norm2 < 2.5


def test_least_squares_compromises_equal_to_rounding_are_ranked_by_the_objective():
    from types import SimpleNamespace

    from meshmap.placement.combination import LEAST_SQUARES
    from meshmap.tolerances import GOAL_MET

    def key(sse, objective):
        return LEAST_SQUARES.rank_key(SimpleNamespace(sse=sse, objective=objective), 2.0)

    # the same optimum reached from two starts: its misses differ in the last digits
    assert key(0.000130113800179143, 21.2) < key(0.00013011380017914154, 2824.0)
    # misses apart by more than GOAL_MET of the size: the smaller wins, whatever K costs
    rms = 0.0114
    assert key(rms**2, 5000.0) < key((rms + 4 * GOAL_MET)**2, 1.0)


def test_ordered_waypoints_keep_their_order():
    surface = make_surface("plane", {})
    pattern = make_pattern("spiral", {"omega": 1.0})
    pts = [[2.0, 0.0, 0.0], [0.0, 1.0, 0.0], [-1.0, -1.0, 0.0]]
    placed = _place(pattern, surface, pts, theta_range=(0, 6 * math.pi), ordered=True)
    thetas = [w["theta"] for w in placed.waypoints]
    assert thetas == sorted(thetas)
    assert placed.verdict == "feasible"


# --- refusals ------------------------------------------------------------------------------------
def test_bounds_outside_the_surface_are_refused():
    cyl = make_surface("cylinder", {"a": 1.0})
    with pytest.raises(ParameterError, match="outside the surface: its y range is"):
        place(make_pattern("spiral", {}), cyl, bounds=[Bound("y", 0.5, 1.5)])
    with pytest.raises(ParameterError, match="outside the surface"):
        place(make_pattern("spiral", {}), make_surface("sphere", {"R": 1}),
              bounds=[Bound("z", 2, 3)], bounds_mode="inside")


def test_far_waypoints_and_no_goals_are_refused():
    sphere = make_surface("sphere", {"R": 38.1})
    with pytest.raises(ParameterError, match=r"way point 1 .* off the surface"):
        place(make_pattern("spiral", {}), sphere, [[0, 0, 40.0]])
    with pytest.raises(ParameterError, match="nothing to place"):
        place(make_pattern("spiral", {}), sphere)


def test_bounds_on_a_faceted_chart_match_the_smooth_one():
    """A chart that says it is piecewise linear (as a triangulated mesh's) has its extremes
    found at edge crossings and inside faces instead of by curvature: on a plane, where both
    apply, the placements agree."""
    plane = make_surface("plane", {})

    class Faceted(type(plane)):
        smooth = False

    faceted = Faceted(plane.shape, plane.chart, plane.rotation, plane.center)
    pattern = make_pattern("spiral", {"alpha": 0.02, "omega": 2.0})
    kw = {"theta_range": (0, 6 * math.pi)}
    smooth = _place(pattern, plane, [[0.5, 0.0, 0.0]], [Bound("x", -1, 1)], **kw)
    placed = _place(pattern, faceted, [[0.5, 0.0, 0.0]], [Bound("x", -1, 1)], **kw)
    assert placed.verdict == smooth.verdict == "feasible"
    np.testing.assert_allclose(placed.K, smooth.K, atol=1e-9)
    assert [b["achieved"] for b in placed.bounds] == pytest.approx([-1, 1], abs=1e-12)


def test_transforms_by_name_or_family():
    pattern = make_pattern("spiral", {"alpha": 0.02, "omega": 2.0})
    plane = make_surface("plane", {})
    by_name = _place(pattern, plane, [[0.5, 0.0, 0.0]], theta_range=(0, 6 * math.pi),
                     transform="similarity")
    by_family = _place(pattern, plane, [[0.5, 0.0, 0.0]], theta_range=(0, 6 * math.pi),
                       transform=TRANSFORMS["similarity"])
    assert by_family.transform == "similarity" and np.array_equal(by_family.K, by_name.K)
    with pytest.raises(UnknownNameError, match="transforms: affine, similarity, rigid"):
        place(pattern, plane, [[0.5, 0.0, 0.0]], transform="shear")


@pytest.mark.parametrize("text", ["z=abc:1", "q=0:1", "z=2:1", "z=:", "z 0:1"])
def test_malformed_bounds_are_refused(text):
    with pytest.raises(ParameterError):
        parse_bound(text)


def test_parse_bound_open_sides():
    assert parse_bound("y=0.5:") == Bound("y", 0.5, None)
    assert parse_bound("Z=-1:2") == Bound("z", -1.0, 2.0)


@pytest.mark.parametrize("kind, params, bound, rim", [
    ("sphere", {"R": 38.1}, Bound("z", 30, 38.1), "rim-point"),  # the top: a way point
    ("torus", {"c": 3.0, "a": 1.0}, Bound("z", 0.5, 1.0), "rim-line"),  # the top circle
    ("paraboloid", {"a": 1.0}, Bound("z", 0, 2), "rim-point"),  # the vertex
])
def test_bounds_at_the_surface_extreme_are_rims_and_met(kind, params, bound, rim):
    placed = _place(make_pattern("spiral", {}), make_surface(kind, params), bounds=[bound],
                    transform="similarity")
    assert placed.verdict == "feasible"
    assert rim in [b["kind"] for b in placed.bounds]
    for b in placed.bounds:
        assert b["error"] < 1e-9 * make_surface(kind, params).size


def _first_refinement(monkeypatch, omega: float, transform: str = "affine"):
    """The problem and the result of the first refinement that Fig. 2's placement (its
    spiral of frequency ``omega``) runs."""
    seen = record_refinements(monkeypatch)
    _place(make_pattern("spiral", {"alpha": 1.0, "omega": omega}),
           make_surface("cylinder", {"a": 1.0}), bounds=[Bound("z", -1, 2), Bound("y", 0.5, 1)],
           theta_range=(0, 6 * math.pi), transform=transform)
    monkeypatch.undo()
    return seen[0].problem, seen[0].result


def test_a_refinement_that_stalls_off_the_goals_stops_after_two_rounds(monkeypatch):
    """Two rounds in a row that leave the worst miss above 90% of the least so far end a
    constrained refinement, whether SLSQP finished them or stopped at its iteration limit (an
    infeasible placement would run all 8, most to that limit); a start that meets every goal
    is not cut short."""
    from types import SimpleNamespace

    from meshmap.placement import polish

    problem, good = _first_refinement(monkeypatch, 1.0)  # Fig. 2, omega 1: every goal met
    assert problem.combination.name == "constrained" and problem.met(good)

    calls = []

    def stuck_slsqp(task, z0, d, theta_range, maxiter, ftol, slacks=0):
        calls.append(1)
        return SimpleNamespace(x=np.array(z0, dtype=float), status=9)  # iteration limit, unmoved

    monkeypatch.setattr(polish, "_newton", lambda *args: None)
    monkeypatch.setattr(polish, "_slsqp", stuck_slsqp)
    off = polish._polish_tracked(problem, 0.8 * good.p, good.target_theta)
    assert not problem.met(off) and len(calls) == polish.STALLED_ROUNDS == 2
    calls.clear()
    polish._polish_tracked(problem, good.p, good.target_theta)
    assert len(calls) == 8  # met from the start: every round runs

    def finished_slsqp(task, z0, d, theta_range, maxiter, ftol, slacks=0):
        calls.append(1)  # SLSQP says it converged, and the goals are no nearer
        return SimpleNamespace(x=np.array(z0, dtype=float), status=0)

    monkeypatch.setattr(polish, "_slsqp", finished_slsqp)
    calls.clear()
    off = polish._polish_tracked(problem, 0.8 * good.p, good.target_theta)
    assert not problem.met(off) and len(calls) == 2


def test_a_windowed_polish_stops_after_two_rounds_at_the_iteration_limit_off_the_goals(
        monkeypatch):
    """Two rounds in a row that SLSQP ran to its iteration limit, leaving the worst miss
    above 90% of the least so far, end a windowed polish (``place_cases.py --infeasible``'s
    z bound ran its 8 rounds to that limit from its first start); rounds SLSQP ends
    otherwise, and a start that meets every goal, are not cut short."""
    from types import SimpleNamespace

    from meshmap.placement import polish

    problem, good = _first_refinement(monkeypatch, 1.0)  # Fig. 2, omega 1: every goal met
    calls = []
    status = {"value": 9}

    def unmoved(task, z0, d, theta_range, maxiter, ftol, slacks=0):
        calls.append(1)
        return SimpleNamespace(x=np.array(z0, dtype=float), status=status["value"])

    monkeypatch.setattr(polish, "_slsqp", unmoved)
    off = polish.polish(problem, 0.8 * good.p)
    assert not problem.met(off) and len(calls) == polish.STALLED_ROUNDS == 2
    status["value"] = 8  # a failed line search: every round runs
    calls.clear()
    polish.polish(problem, 0.8 * good.p)
    assert len(calls) == 8


def test_a_least_squares_refinement_stops_after_two_rounds_that_lower_no_miss(monkeypatch):
    """In the least-squares sense a round that does not lower the least misses so far is
    stuck too: two in a row end the refinement (the cylinder band of place_cases.py ran its
    rounds to SLSQP's iteration limit), and the round of least misses is returned, here the
    start."""
    from types import SimpleNamespace

    from meshmap.placement import polish

    # Fig. 2 with a similarity: infeasible, least squares
    problem, compromise = _first_refinement(monkeypatch, 2.0, "similarity")
    assert problem.combination.name == "compromise"

    calls = []

    def away(task, z0, d, theta_range, maxiter, ftol, slacks=0):
        calls.append(1)  # every round moves K 5% away from the compromise
        z = np.array(z0, dtype=float)
        z[:d] *= 1.05
        return SimpleNamespace(x=z, status=0)

    monkeypatch.setattr(polish, "_newton", lambda *args: None)
    monkeypatch.setattr(polish, "_slsqp", away)
    out = polish._polish_tracked(problem, compromise.p, compromise.target_theta)
    assert len(calls) == polish.STALLED_ROUNDS == 2
    assert out.sse == compromise.sse and np.array_equal(out.p, compromise.p)


def test_a_way_point_beyond_a_bound_skips_the_constrained_refinements(monkeypatch):
    """A way point above the z max of an inside bound: infeasible, known before the search,
    so no constrained refinement runs (each would walk SLSQP to its limit); the compromise is
    the least-squares one, as when the refinements ran."""
    cyl = make_surface("cylinder", {"a": 1.0})
    pattern = make_pattern("spiral", {"alpha": 0.1, "omega": 1.0})
    kwargs = dict(theta_range=(0, 2 * math.pi), bounds_mode="inside")
    seen = record_refinements(monkeypatch)
    r = _place(pattern, cyl, [[0.0, 1.0, 0.5]], [Bound("z", -1, 0.4)], **kwargs)
    refined = [c.problem.combination.name if c.problem.goals else "free" for c in seen]
    assert r.verdict == "infeasible"
    assert r.optimality["infeasible"].startswith("way point 1 is 0.1 above the z max 0.4")
    assert "constrained" not in refined and "compromise" in refined
    # the way point is 0.1 beyond the bound: between them the misses' squares are at least
    # 0.1^2 / 2; the compromise found meets the way point and misses the bound by 0.1, as the
    # refinements' did
    assert 0.005 <= r.E_cd <= 0.01 * (1 + 1e-6)
    inside = _place(pattern, cyl, [[0.0, 1.0, 0.3]], [Bound("z", -1, 0.4)], **kwargs)
    assert "infeasible" not in (inside.optimality or {})


def test_a_start_whose_least_squares_refinement_misses_gets_no_constrained_one(monkeypatch):
    """``place_cases.py --infeasible``'s spiral through two way points near a sphere's bottom,
    under a z bound its path must cross: each polished start misses the bound, and refined in
    the least-squares sense from it still misses, so no constrained refinement runs (the three
    took 10 s of 15); the compromise refinement of each start is made once. The compromise
    found misses the bound by 6.9e-4 (E_cd 4.73e-7; 7.9e-4 and 6.27e-7 when the bound was an
    inequality of the least squares, and the constrained refinements ended there too)."""
    sphere = make_surface("sphere", {"R": 2.0})
    two = [[2 * math.sin(a) * math.cos(b), 2 * math.sin(a) * math.sin(b), -2 * math.cos(a)]
           for a, b in [(0.3, 0.2), (0.5, 2.0)]]
    seen = record_refinements(monkeypatch)
    r = _place(make_pattern("spiral", {}), sphere, two, [Bound("z", -2, -1.6)],
               theta_range=(0, 6 * math.pi), bounds_mode="inside")
    calls = [(c.problem.combination.name if c.problem.goals else "free", c.start.p.tobytes())
             for c in seen]
    assert r.verdict == "infeasible"
    assert [c for c, _ in calls if c == "constrained"] == []
    least = [start for c, start in calls if c == "compromise"]
    assert len(least) == len(set(least))
    assert 4.7e-7 <= r.E_cd <= 4.7345e-7
    assert r.max_error == pytest.approx(6.88e-4, rel=0.01)


def _band(**kwargs):
    """``place_cases.py --infeasible``'s rigid spiral 0.75 across through a way point of the
    unit cylinder, kept inside a band 0.4 wide: no placement keeps it inside."""
    return _place(make_pattern("spiral", {"alpha": 0.02, "omega": 2.0}),
                  make_surface("cylinder", {"a": 1.0}), [[1.0, 0.0, 0.5]],
                  [Bound("y", -0.2, 0.2)], theta_range=(0, 6 * math.pi), bounds_mode="inside",
                  transform="rigid", **kwargs)


def test_the_compromise_lets_inside_bounds_go_by_their_slack(monkeypatch):
    """The band no placement keeps: as inequalities of the compromise its two sides left
    SLSQP with incompatible constraints (its status 4) or at its iteration limit (9), round
    after round (6-8 s in all); with a slack each, every compromise round ends converged, and
    the compromise found misses less (E_cd 0.0334517 against 0.0334665)."""
    from meshmap.placement import polish

    statuses = []
    slsqp = polish._slsqp

    def spy(task, z0, d, theta_range, maxiter, ftol, slacks=0):
        res = slsqp(task, z0, d, theta_range, maxiter, ftol, slacks)
        if not task.pr.combination.equations_constrained:
            statuses.append((slacks, res.status))
        return res

    monkeypatch.setattr(polish, "_slsqp", spy)
    r = _band()
    assert r.verdict == "infeasible"
    assert statuses and all(slacks == 2 for slacks, _ in statuses)
    assert not [s for _, s in statuses if s in (4, 9)], statuses
    assert r.E_cd <= 0.0334518
    # the band's two sides are both missed: the spiral is wider than it
    assert all(b["error"] > 0.1 for b in r.bounds), r.bounds


def test_the_compromise_task_counts_the_misses_as_evaluate_does(monkeypatch):
    """The compromise's tracked task, at its start slacks: its sum of squares is the
    solution's E_cd (as :func:`evaluate` counts the misses: each inside bound's at its
    global extreme), its inequalities hold, and its gradient and constraint Jacobians agree
    with central differences."""
    from meshmap.placement import polish
    from meshmap.placement.problem import target_shifts

    seen = record_refinements(monkeypatch)
    _band()
    problem, sol = next((c.problem, c.start) for c in seen
                        if c.problem.combination.name == "compromise")
    task = polish._Tracked(problem, sol.extremes, sol.values,
                           target_shifts(problem, sol.p, sol.target_theta))
    assert len(task.slacks) == 2
    z = np.r_[sol.p, sol.target_theta]
    z = np.r_[z, task.start_slacks(z)]
    res, jac = task.residuals(z)
    reg = polish.LEAST_SQUARES_WEIGHT * problem.q_scale * float(sol.p @ problem.Q @ sol.p)
    f, g = task.objective(z)
    norm = problem.transform.norm_condition(sol.p)[0] * problem.scale  # rigid: met
    assert abs(norm) <= 1e-12
    assert f - reg == pytest.approx(sol.sse, rel=1e-9)
    ineq, ineq_jac = task.inequalities(z)
    assert ineq.min() >= -1e-12
    for j in range(len(z)):
        h = 1e-6 * (1 + abs(z[j]))
        up, down = z.copy(), z.copy()
        up[j] += h
        down[j] -= h
        assert (task.objective(up)[0] - task.objective(down)[0]) / (2 * h) == pytest.approx(
            g[j], rel=1e-5, abs=1e-8)
        fd = (task.inequalities(up)[0] - task.inequalities(down)[0]) / (2 * h)
        np.testing.assert_allclose(fd, ineq_jac[:, j], rtol=1e-5, atol=1e-7)


def test_the_bounded_benchmark_cases_meet_their_bounds():
    """``place_cases.py --bounded``: the cases are well formed, and a feasible one (the
    cylinder's exact z range through one way point, once reported infeasible) meets its
    bounds on the written path and passes its way point."""
    import place_cases

    cases = place_cases.bounded_cases(3, 0)
    assert list(cases) == ["bounded 0: sphere k=1 exact", "bounded 1: paraboloid k=2 exact",
                           "bounded 2: cylinder k=1 exact"]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        r = cases["bounded 2: cylinder k=1 exact"]()
    assert r.verdict == "feasible" and r.max_error <= 1e-9
    z = r.path.points[:, 2]
    for b in r.bounds:
        assert abs((z.max() if b["side"] == "max" else z.min()) - b["target"]) <= 1e-9
