"""Parameters of surfaces in standard position from points on them (meshmap.fitting.standard)."""

from __future__ import annotations

import doctest
import math
from pathlib import Path

import numpy as np
import pytest

from meshmap import make_surface
from meshmap.errors import InputError, ParameterError, UnknownNameError
from meshmap.fitting import estimate_params, estimate_report, standard
from meshmap.patterns import make_pattern
from meshmap.sampling import sample_arclength
from meshmap.surfaces import SURFACES, shape_class
from meshmap.tables import read_points

DATA = Path(__file__).resolve().parent.parent / "data" / "waypoints"
CASES = [
    pytest.param(kind, params, id=f"{kind}({','.join(f'{k}={v:g}' for k, v in params.items())})")
    for kind, cls in SURFACES.items()
    for params in cls.EXAMPLES
]
RADIAL = ("cylinder", "cone", "paraboloid")


def sample(kind, params, n=400, seed=3, map_name="auto"):
    """Exact points of the family in standard position, over its chart's sample box."""
    s = make_surface(kind, params, map=map_name)
    rng = np.random.default_rng(seed)
    (u0, u1), (v0, v1) = s.chart.sample_box()
    return s.point(np.stack([rng.uniform(u0, u1, n), rng.uniform(v0, v1, n)], axis=-1))


def full(kind, params):
    """All the family's parameters, defaults (b = a) filled in."""
    return shape_class(kind)(**params).params


def assert_close(kind, got, want, rtol):
    got, want = full(kind, got), full(kind, want)
    assert got.keys() == want.keys()
    for name in want:
        assert abs(got[name] - want[name]) <= rtol * abs(want[name]), (name, got, want)


# ---------------------------------------------------------------------------------------------
# exact points
# ---------------------------------------------------------------------------------------------

@pytest.mark.parametrize("kind,params", CASES)
def test_exact_points_give_the_parameters(kind, params):
    pts = sample(kind, params)
    got = estimate_params(kind, pts)
    assert all(isinstance(v, float) for v in got.values())
    assert_close(kind, got, params, 1e-9)
    circular = kind in RADIAL and full(kind, params)["a"] == full(kind, params)["b"]
    if kind in RADIAL:
        assert set(got) == ({"a"} if circular else {"a", "b"})
    else:
        assert set(got) == {p.name for p in shape_class(kind).PARAMS}


@pytest.mark.parametrize("kind,params", CASES)
def test_report_of_exact_points(kind, params):
    pts = sample(kind, params, n=123)
    report = estimate_report(kind, pts)
    assert set(report) == {"params", "rms", "max_offset", "points"}
    assert report["params"] == estimate_params(kind, pts)
    assert report["points"] == 123
    size = make_surface(kind, params).size
    assert 0.0 <= report["rms"] <= report["max_offset"] <= 1e-12 * size


@pytest.mark.parametrize("kind", RADIAL)
def test_nearly_circular_keeps_b(kind):
    params = {"a": 1.3, "b": 1.3 * (1 + 1e-7)}
    got = estimate_params(kind, sample(kind, params))
    assert set(got) == {"a", "b"}
    assert_close(kind, got, params, 1e-9)
    assert got["b"] != got["a"]


@pytest.mark.parametrize("params", [{"a": 2.0, "b": 2.0, "c": 1.0}, {"a": 1.5, "b": 1.5, "c": 1.5}])
def test_spheroid_axes_come_back_exactly_equal(params):
    # Equal to 1e-9 means equal: the spheroid keeps its exact conformal map.
    got = estimate_params("ellipsoid", sample("ellipsoid", params))
    assert got["a"] == got["b"]
    if params["c"] == params["a"]:
        assert got["c"] == got["a"]
    assert make_surface("ellipsoid", got).map_name == "conformal"


def test_circular_result_is_the_best_circular_fit():
    # Circular points: the returned a is the tied (b = a) least-squares solution.
    pts = sample("cone", {"a": 0.7})
    got = estimate_params("cone", pts)
    r2 = pts[:, 0] ** 2 + pts[:, 1] ** 2
    assert got == {"a": pytest.approx(math.sqrt(np.dot(r2, r2) / np.dot(r2, pts[:, 2] ** 2)),
                                      rel=1e-14)}


def test_paper_fig5_rose_points_on_the_cone():
    # Fig. 5: rose-shaped points on the cone a = b = 1, through the paper's own map (22) and
    # through the development.
    rose = make_pattern("rose", {"alpha": 0.4})
    _, uv = sample_arclength(rose, None, 25)
    for map_name, centre in (("paper", [1.2, 0.0]), ("develop", [0.0, 0.0])):
        pts = make_surface("cone", {"a": 1.0}, map=map_name).point(uv + centre)
        got = estimate_params("cone", pts)
        assert set(got) == {"a"} and got["a"] == pytest.approx(1.0, rel=1e-12)
        report = estimate_report("cone", pts)
        assert report["rms"] < 1e-14 and report["points"] == 25


def test_paper_fig4_waypoints_as_printed():
    # The printed way points of Fig. 4 (cone a = b = 1), rounded: within about 0.01.
    report = estimate_report("cone", read_points(DATA / "paper-fig4-cone.csv"))
    params = full("cone", report["params"])
    assert params["a"] == pytest.approx(1.0, abs=0.01)
    assert params["b"] == pytest.approx(1.0, abs=0.01)
    assert report["points"] == 6 and 0 < report["rms"] < 0.01


#: The families written as sum_j s_j x_(k_j)^2 / p_j^2 = rhs (the torus is not a quadric).
AXIS_FORM_CASES = [c for c in CASES if getattr(shape_class(c.values[0]), "AXIS_PARAMS", None)]


@pytest.mark.parametrize("kind,params", AXIS_FORM_CASES)
def test_axis_form_is_the_shapes_own_equation(kind, params):
    # AXIS_PARAMS, NEGATIVE_PARAMS and axis_form_rhs restate the implicit equation: exact
    # points of the surface satisfy sum_j s_j x_j^2 / p_j^2 = rhs.
    cls = shape_class(kind)
    named = [n for n in cls.AXIS_PARAMS if n is not None]
    assert sorted(named) == sorted(spec.name for spec in cls.PARAMS)
    assert set(cls.NEGATIVE_PARAMS) <= set(named)
    p, pts = full(kind, params), sample(kind, params)
    terms = [(-1.0 if n in cls.NEGATIVE_PARAMS else 1.0) * pts[:, k] ** 2 / p[n] ** 2
             for k, n in enumerate(cls.AXIS_PARAMS) if n is not None]
    rhs = cls.axis_form_rhs(pts)
    scale = 1.0 + np.max(np.abs(terms), axis=0) + np.abs(rhs)
    assert np.max(np.abs(sum(terms) - rhs) / scale) <= 1e-12


def test_plane_has_no_parameters_and_reports_offsets():
    pts = np.array([[0.0, 0.0, 0.1], [1.0, 2.0, -0.1], [5.0, 1.0, 0.0], [3.0, 3.0, 0.0]])
    assert estimate_params("plane", pts) == {}
    report = estimate_report("plane", pts)
    assert report["params"] == {}
    assert report["rms"] == pytest.approx(0.1 / math.sqrt(2))
    assert report["max_offset"] == pytest.approx(0.1)


# ---------------------------------------------------------------------------------------------
# fixed parameters
# ---------------------------------------------------------------------------------------------

@pytest.mark.parametrize("kind,params,fixed", [
    ("cylinder", {"a": 2.0, "b": 1.0}, {"a": 2.0}),
    ("cylinder", {"a": 2.0, "b": 1.0}, {"b": 1.0}),
    ("cone", {"a": 1.0, "b": 0.6}, {"b": 0.6}),
    ("paraboloid", {"a": 1.0, "b": 2.0}, {"a": 1.0}),
    ("ellipsoid", {"a": 3.0, "b": 2.0, "c": 1.0}, {"c": 1.0}),
    ("ellipsoid", {"a": 3.0, "b": 2.0, "c": 1.0}, {"a": 3.0, "b": 2.0}),
    ("torus", {"c": 3.0, "a": 1.0}, {"c": 3.0}),
    ("torus", {"c": 3.0, "a": 1.0}, {"a": 1.0}),
    ("torus", {"c": 2.0, "a": 0.5}, {"a": 0.5}),
    ("sphere", {"R": 38.1}, {"R": 38.1}),
    ("torus", {"c": 2.0, "a": 0.5}, {"a": 0.5, "c": 2.0}),
])
def test_fixed_parameters_are_kept_and_the_rest_estimated(kind, params, fixed):
    got = estimate_params(kind, sample(kind, params), fixed)
    assert_close(kind, got, params, 1e-9)
    for name, value in fixed.items():
        assert got[name] == value


@pytest.mark.parametrize("a", [0.2, 1.0, 1.7, 5.0])
def test_torus_with_fixed_a_minimises_the_residual(a, rng):
    # The one non-linear case: c minimises sum (|p|^2 - a^2 - 2 rho c + c^2)^2 (a cubic).
    pts = sample("torus", {"c": 3.0, "a": 1.0}) + rng.normal(scale=1e-3, size=(400, 3))
    rho, r2 = np.hypot(pts[:, 0], pts[:, 1]), np.sum(pts**2, axis=1)

    def cost(c):
        return np.sum((r2 - a * a - 2 * rho * c + c * c) ** 2)

    got = estimate_params("torus", pts, {"a": a})
    assert got["a"] == a
    grid = np.linspace(a, 12.0, 20001)
    assert cost(got["c"]) <= min(cost(c) for c in grid) * (1 + 1e-12)
    if a == 1.0:
        assert got["c"] == pytest.approx(3.0, rel=1e-3)


@pytest.mark.parametrize("kind", RADIAL)
def test_fixed_a_on_circular_points_collapses_to_a(kind):
    pts = sample(kind, {"a": 1.5})
    assert estimate_params(kind, pts, {"a": 1.5}) == {"a": 1.5}
    assert estimate_params(kind, pts, {"b": 1.5}) == {"a": 1.5}


def test_fixed_wrong_value_shows_in_the_report():
    pts = sample("cylinder", {"a": 2.0})
    report = estimate_report("cylinder", pts, {"a": 2.2})  # wrong: b cannot make up for it
    assert report["params"]["a"] == 2.2 and report["rms"] > 0.05
    with pytest.raises(ParameterError, match="1/b\\^2 = .* <= 0"):
        estimate_params("cylinder", pts, {"a": 1.0})  # so wrong that no b fits


def test_fixed_parameter_lets_degenerate_points_through():
    # All points with y = 0 determine nothing about b, unless b is given.
    t = np.linspace(-1.0, 1.0, 9)
    pts = np.stack([np.full(9, 2.0), np.zeros(9), t], axis=-1)
    with pytest.raises(ParameterError, match="nothing about b: all have y = 0"):
        estimate_params("cylinder", pts)
    assert estimate_params("cylinder", pts, {"b": 0.5}) == {"a": 2.0, "b": 0.5}


# ---------------------------------------------------------------------------------------------
# noisy points
# ---------------------------------------------------------------------------------------------

@pytest.mark.parametrize("kind,params", CASES)
def test_noisy_points_give_parameters_within_1e3(kind, params, rng):
    pts = sample(kind, params, n=400)
    size = make_surface(kind, params).size
    sigma = 1e-4 * size
    noisy = pts + rng.normal(scale=sigma, size=pts.shape)
    report = estimate_report(kind, noisy)
    assert_close(kind, report["params"], params, 1e-3)
    # Offsets of about the noise along the normal (sigma per coordinate).
    assert 0.5 * sigma < report["rms"] < 2.0 * sigma
    assert report["max_offset"] < 6 * sigma


def test_noisy_fig5_cone():
    rose = make_pattern("rose", {"alpha": 0.4})
    _, uv = sample_arclength(rose, None, 130)
    pts = make_surface("cone", {"a": 1.0}, map="paper").point(uv + [1.2, 0.0])
    noisy = pts + np.random.default_rng(5).normal(scale=1e-4, size=pts.shape)
    got = full("cone", estimate_params("cone", noisy))
    assert got["a"] == pytest.approx(1.0, rel=1e-3) and got["b"] == pytest.approx(1.0, rel=1e-3)


def test_points_of_another_family_show_a_large_rms():
    pts = sample("sphere", {"R": 2.0})
    report = estimate_report("cylinder", pts)
    assert report["rms"] > 0.05 * 2.0


# ---------------------------------------------------------------------------------------------
# degenerate and impossible input
# ---------------------------------------------------------------------------------------------

T = np.linspace(0.0, 1.0, 12)
LINE = np.stack([np.full(12, 0.6), np.full(12, 0.8), T], axis=-1)  # a line on the cylinder a = 1
GENERATOR = np.stack([T, T, np.sqrt(2) * T], axis=-1)  # a line through the cone's apex
# A band of the cylinder a = 1 only 1e-12 rad wide: exactly solvable, numerically hopeless.
SLIVER = np.stack([np.cos(0.5 + 1e-12 * T), np.sin(0.5 + 1e-12 * T), T], axis=-1)
RING = np.stack([3 * np.cos(5 * T), 3 * np.sin(5 * T), np.zeros(12)], axis=-1)


@pytest.mark.parametrize("kind,points,fixed,needle", [
    ("cylinder", [[1.0, 0.5, 0.0]], None, "estimating a and b needs at least 2 points, got 1"),
    ("ellipsoid", [[1.0, 0.5, 0.2], [0.2, 0.5, 1.0]], None, "needs at least 3 points, got 2"),
    ("torus", [[3.0, 0.5, 0.2]], None, "estimating c and a needs at least 2 points"),
    ("sphere", np.zeros((0, 3)), None, "no points"),
    ("plane", np.zeros((0, 3)), None, "no points"),
    ("cylinder", [[0.6, 0.8, 0.0]] * 5, None, "all 5 points are at one place"),
    ("paraboloid", [[0.3, 0.4, 0.25]] * 3, None, "all 3 points are at one place"),
    ("cylinder", LINE, None, "all points lie on one straight line"),
    ("cylinder", SLIVER, None, "cannot determine a and b: all points lie on one straight line"),
    ("cone", GENERATOR, None, "all points lie on one straight line"),
    ("paraboloid", np.stack([T, 2 * T, 5 * T**2], axis=-1), None,
     "all points lie in one plane through the z axis"),
    ("torus", RING, None, "all points are at the same distance from the z axis"),
    ("torus", RING, {"a": 1.0}, "all points are at the same distance from the z axis"),
    ("cylinder", np.stack([2 * np.cos(5 * T), 0 * T, T], axis=-1), None,
     "nothing about b: all have y = 0"),
    ("cone", np.stack([T, 0 * T, T], axis=-1), None, "nothing about b: all have y = 0"),
    ("cone", np.stack([T, 0 * T, T], axis=-1), {"a": 1.0}, "nothing about b: all have y = 0"),
    ("paraboloid", np.stack([T, 0 * T, T**2], axis=-1), None, "nothing about b: all have y = 0"),
    ("ellipsoid", np.stack([np.cos(5 * T), np.sin(5 * T), 0 * T], axis=-1), None,
     "nothing about c: all have z = 0"),
    ("ellipsoid", np.stack([0 * T, np.cos(5 * T), np.sin(5 * T)], axis=-1), None,
     "nothing about a: all have x = 0"),
    ("cone", np.zeros((4, 3)), None, "all 4 are at the origin"),
    ("paraboloid", np.zeros((4, 3)), None, "all 4 are at the origin"),
])
def test_degenerate_points_raise(kind, points, fixed, needle):
    with pytest.raises(ParameterError) as err:
        estimate_params(kind, points, fixed)
    message = str(err.value)
    assert needle in message and "\n" not in message


def spindle_torus(c, a, n=200, seed=0):
    """Points of (c - rho)^2 + z^2 = a^2 with a > c (the tube crosses the axis)."""
    rng = np.random.default_rng(seed)
    u = rng.uniform(-3, 3, n)
    v = rng.uniform(-np.arccos(-c / a) * 0.9, np.arccos(-c / a) * 0.9, n)
    rho = c + a * np.cos(v)
    return np.stack([rho * np.cos(u), rho * np.sin(u), a * np.sin(v)], axis=-1)


@pytest.mark.parametrize("kind,points,fixed,needle", [
    ("paraboloid", sample("paraboloid", {"a": 1.0, "b": 2.0}) * [1, 1, -1], None,
     "paraboloid in standard position (z = x^2/a^2 + y^2/b^2): the least-squares fit gives 1/a"),
    ("ellipsoid", np.stack([np.cosh(T) * np.cos(7 * T), np.cosh(T) * np.sin(7 * T), np.sinh(T)],
                           axis=-1), None, "1/c^2 = -1 <= 0"),  # a hyperboloid of one sheet
    ("cylinder", sample("ellipsoid", {"a": 1.0, "b": 1.0, "c": 1.8}) * [1, 1, 0] + [0, 0, 1], None,
     None),  # a disc-like cloud is still a (bad) cylinder: no error expected
    ("torus", spindle_torus(1.0, 2.0), None, "a tube radius a = 2 >= c = 1"),
    ("torus", sample("sphere", {"R": 2.0}), None, "torus in standard position"),
    ("torus", sample("torus", {"c": 3.0, "a": 1.0}), {"c": 0.5}, "a tube radius a ="),
    ("torus", sample("torus", {"c": 3.0, "a": 1.0}), {"a": 5.0},
     None),  # a wrong tube radius still gives a torus, a bad one: no error expected
    ("cone", sample("cylinder", {"a": 1.0}) * [1, 1, 0] + [0, 0, 0.5], {"a": 0.1},
     "the least-squares fit gives 1/b^2"),
])
def test_impossible_results_raise(kind, points, fixed, needle):
    if needle is None:  # possible, but far off: the report says so
        report = estimate_report(kind, points, fixed)
        assert report["rms"] > 0.05 * np.max(np.abs(points))
        return
    with pytest.raises(ParameterError) as err:
        estimate_params(kind, points, fixed)
    message = str(err.value)
    assert needle in message and "\n" not in message
    assert message.startswith(f"the points do not look like a {kind} in standard position")


# ---------------------------------------------------------------------------------------------
# arguments
# ---------------------------------------------------------------------------------------------

def test_unknown_kind():
    with pytest.raises(UnknownNameError, match="unknown surface 'kone'.*cone"):
        estimate_params("kone", [[1.0, 0.0, 1.0]])
    with pytest.raises(UnknownNameError):
        estimate_report("hyperboloid", [[1.0, 0.0, 1.0]])


@pytest.mark.parametrize("kind,fixed,needle", [
    ("sphere", {"r": 1.0}, "unknown parameter 'r' to fix (parameters: R)"),
    ("plane", {"a": 1.0}, "parameters: none"),
    ("cylinder", {"a": -1.0}, "fixed parameter a must be > 0 (got -1)"),
    ("cylinder", {"a": 0}, "must be > 0"),
    ("cone", {"b": math.nan}, "must be > 0"),
    ("cone", {"b": "wide"}, "must be a number, got 'wide'"),
    ("torus", {"a": 3.0, "c": 2.0}, "must be smaller than the distance c"),
])
def test_bad_fixed_parameters(kind, fixed, needle):
    with pytest.raises(ParameterError) as err:
        estimate_params(kind, sample("torus", {"c": 3.0, "a": 1.0}), fixed)
    assert needle in str(err.value)


@pytest.mark.parametrize("points,needle", [
    (np.zeros((3, 2)), "shape (n, 3), got (3, 2)"),
    (np.zeros(3), "shape (n, 3), got (3,)"),
    ([[1.0, np.nan, 0.0]], "finite"),
    ([[1.0, np.inf, 0.0]], "finite"),
    ([["a", "b", "c"]], "numbers"),
])
def test_bad_points(points, needle):
    with pytest.raises(InputError) as err:
        estimate_params("sphere", points)
    assert needle in str(err.value)


def test_input_is_not_modified():
    pts = sample("cone", {"a": 1.0, "b": 0.6})
    before = pts.copy()
    estimate_report("cone", pts, {"a": 1.0})
    np.testing.assert_array_equal(pts, before)


def test_docstring_examples():
    assert doctest.testmod(standard, raise_on_error=False).failed == 0
