"""The smoothest spline within a tolerance of its points (``spline --within``).

Checked against independent computations: scipy's own splines for the spline space, the
interpolating spline at tolerance 0, the written samples for the tolerance, and a dense
polyline of the true curve for the claim that the path is closer to it than interpolation.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.interpolate import CubicSpline
from scipy.spatial import cKDTree

from meshmap import make_surface
from meshmap.cli.main import main
from meshmap.errors import ParameterError
from meshmap.smoothing import SplineSpace, smoothest_within
from meshmap.spline import fit_spline


# --- the spline space: linear in the knot values and second derivatives, as scipy's -------
@pytest.mark.parametrize("bc", ["not-a-knot", "natural", "clamped", "periodic"])
@pytest.mark.parametrize("n", [2, 3, 4, 7])
def test_the_spline_space_is_scipys(bc, n):
    if bc == "periodic" and n < 4:
        pytest.skip("a loop has at least three distinct points")
    rng = np.random.default_rng(n)
    t = np.concatenate([[0.0], np.cumsum(rng.uniform(0.3, 2.0, n - 1))])
    y = rng.normal(size=(n, 2))
    if bc == "periodic":
        y[-1] = y[0]
    spline = CubicSpline(t, y, bc_type=bc, axis=0)
    space = SplineSpace(t, "not-a-knot" if bc == "periodic" else bc, bc == "periodic")
    x = space.x_of(spline)
    # its knot values and second derivatives satisfy the C2 and end equations ...
    assert np.max(np.abs(space.equations() @ x)) <= 1e-12 * np.max(np.abs(x))
    # ... and give its values and second derivatives anywhere
    tau = np.sort(rng.uniform(t[0], t[-1], 50))
    np.testing.assert_allclose((space.value(tau) @ x).reshape(-1, 2), spline(tau),
                               atol=1e-12 * np.max(np.abs(y)))
    np.testing.assert_allclose((space.second(tau) @ x).reshape(-1, 2), spline(tau, 2),
                               atol=1e-11 * np.max(np.abs(x)))
    # the equations fix the spline once the values are given (as many as the unknowns)
    C = space.equations().toarray()
    assert C.shape[0] == space.knots * 2 and np.linalg.matrix_rank(C[:, space.size // 2:]) \
        == space.size // 2


# --- curves on surfaces ----------------------------------------------------------------------
SURFACES = {"cone": {"a": 1.0}, "sphere": {"R": 10.0}, "cylinder": {"a": 5.0}}


def true_curve(surface, s):
    """A smooth arc inside the chart's sample box, at parameters ``s`` in [0, 1]."""
    (u0, u1), (v0, v1) = surface.chart.sample_box()
    th = 1.5 * np.pi * np.asarray(s)
    uv = np.stack([0.5 * (u0 + u1) + 0.4 * (u1 - u0) * np.cos(th),
                   0.5 * (v0 + v1) + 0.3 * (v1 - v0) * np.sin(th)], -1)
    return surface.point(uv)


def noisy_points(surface, n, sigma_of_extent, seed=7):
    truth = true_curve(surface, np.linspace(0, 1, n))
    sigma = sigma_of_extent * float(np.linalg.norm(np.ptp(truth, axis=0)))
    rng = np.random.default_rng(seed)
    return truth + rng.normal(0.0, sigma, truth.shape), sigma


@pytest.mark.parametrize("kind", list(SURFACES))
@pytest.mark.parametrize("closed", [False, True])
def test_tolerance_zero_is_the_interpolating_spline(kind, closed):
    surface = make_surface(kind, SURFACES[kind])
    pts, _ = noisy_points(surface, 15, 0.002)
    exact = fit_spline(surface, pts, project=True, closed=closed, samples=300)
    zero = fit_spline(surface, pts, project=True, closed=closed, samples=300, within=0.0)
    assert zero.report["within"]["alternations"] == 0
    np.testing.assert_allclose(zero.points, exact.points, rtol=0, atol=1e-9 * surface.size)
    np.testing.assert_allclose(zero.parameter, exact.parameter, rtol=1e-12)
    assert zero.report["within"]["max_deviation"] <= 1e-12 * surface.size
    assert zero.report["within"]["smoother"] == pytest.approx(1.0, rel=1e-12)


@pytest.mark.parametrize("kind", list(SURFACES))
def test_a_tiny_tolerance_at_fixed_parameters_is_the_interpolating_spline(kind):
    """Through the convex solver: the points held at their knots, 1e-7 of the extent gives
    the interpolating spline to a few times that."""
    surface = make_surface(kind, SURFACES[kind])
    pts, _ = noisy_points(surface, 15, 0.002)
    exact = fit_spline(surface, pts, project=True)
    tol = 1e-7 * float(np.linalg.norm(np.ptp(pts, axis=0)))
    s = exact.curve
    n = len(exact.projected)
    fit = smoothest_within(s.surface, s.knot_t, exact.knot_uv[:n], exact.projected,
                           np.full(n, tol), "not-a-knot", False, s.drift, slide=False)
    assert fit.alternations >= 1 and np.all(fit.deviation <= tol)
    t = np.linspace(s.knot_t[0], s.knot_t[-1], 2001)
    gap = np.linalg.norm(s.surface.point(fit.spline(t)) - s(t), axis=1)
    assert np.max(gap) <= 10 * tol


@pytest.mark.parametrize("kind", list(SURFACES))
def test_a_tiny_tolerance_passes_the_points_no_less_smooth(kind):
    """Sliding parameters: within the tolerance of every point, and no more bending energy
    than the interpolating spline (one of the candidates)."""
    surface = make_surface(kind, SURFACES[kind])
    pts, _ = noisy_points(surface, 15, 0.002)
    tol = 1e-7 * float(np.linalg.norm(np.ptp(pts, axis=0)))
    near = fit_spline(surface, pts, project=True, within=tol)
    w = near.report["within"]
    assert w["alternations"] >= 1 and w["max_deviation"] <= tol
    assert w["bending_energy"] <= w["bending_energy_interpolating"] * (1 + 1e-6)
    assert cKDTree(near.points).query(near.projected)[0].max() <= tol * (1 + 1e-9)


def test_active_tolerances_are_the_ones_that_bind():
    """At fixed parameters (one convex program): the active points are on their tolerance,
    loosening every inactive one changes nothing, loosening an active one lowers the energy."""
    surface = make_surface("sphere", {"R": 10.0})
    pts, sigma = noisy_points(surface, 40, 0.005)
    base = fit_spline(surface, pts, project=True)
    c, n = base.curve, len(base.projected)

    def fit(tol):
        return smoothest_within(c.surface, c.knot_t, base.knot_uv[:n], base.projected, tol,
                                "not-a-knot", False, c.drift, slide=False)

    tol = np.full(n, 2 * sigma)
    first = fit(tol)
    active = first.active
    assert 0 < np.sum(active) < n
    # on the tolerance to the cones' first-order error (about the tolerance over the radius)
    assert np.all(first.deviation[active] >= (1 - 2e-2) * tol[active])
    loose = np.where(active, tol, 10 * tol)
    assert fit(loose).energy == pytest.approx(first.energy, rel=1e-4)
    one = tol.copy()
    one[np.flatnonzero(active)[0]] *= 3
    assert fit(one).energy < first.energy * (1 - 1e-4)


def distances_to(curve_points, dense_truth):
    return cKDTree(dense_truth).query(curve_points)[0]


def polyline_distance(points, line):
    """Each point's distance to a dense polyline: to the two segments at its nearest vertex."""
    i = cKDTree(line).query(points)[1]
    best = np.full(len(points), np.inf)
    for a, b in ((np.maximum(i - 1, 0), i), (i, np.minimum(i + 1, len(line) - 1))):
        seg = line[b] - line[a]
        f = np.clip(np.sum((points - line[a]) * seg, axis=1)
                    / np.maximum(np.sum(seg * seg, axis=1), 1e-300), 0, 1)
        best = np.minimum(best, np.linalg.norm(points - line[a] - f[:, None] * seg, axis=1))
    return best


@pytest.mark.parametrize("kind", list(SURFACES))
def test_noisy_points_within_two_sigma(kind, tmp_path, capsys):
    """Gaussian noise of known sigma on a known curve; TOL = 2 sigma: every point within TOL
    of the written samples, the path closer to the true curve than the interpolating spline,
    and its sharpest turn smaller."""
    surface = make_surface(kind, SURFACES[kind])
    pts, sigma = noisy_points(surface, 100, 0.005)
    np.savetxt(tmp_path / "p.csv", pts, delimiter=",", header="x,y,z", comments="",
               fmt="%.17g")
    params = [f"{k}={v:g}" for k, v in SURFACES[kind].items()]
    common = ["spline", str(tmp_path / "p.csv"), "--surface", kind,
              *[a for p in params for a in ("--param", p)], "--project", "--json"]
    tol = 2 * sigma
    assert main([*common, "--within", repr(tol), "--csv", str(tmp_path / "w.csv")]) == 0
    report = json.loads(capsys.readouterr().out)
    assert main([*common, "--csv", str(tmp_path / "i.csv")]) == 0
    capsys.readouterr()
    written = np.loadtxt(tmp_path / "w.csv", delimiter=",", skiprows=1)[:, :3]
    interpolated = np.loadtxt(tmp_path / "i.csv", delimiter=",", skiprows=1)[:, :3]
    projected = np.array([p["projected"] for p in report["points"]])
    # within TOL of every point, from the written samples (17 digits: 1e-15 of rounding)
    nearest = cKDTree(written).query(projected)[0]
    assert np.all(nearest <= tol * (1 + 1e-12))
    deviation = np.array([p["deviation"] for p in report["points"]])
    np.testing.assert_allclose(nearest, deviation, rtol=1e-9, atol=1e-12 * tol)
    # some tolerances bind, not all
    active = np.array([p["active"] for p in report["points"]])
    assert 0 < np.sum(active) < len(active) == report["within"]["active"] + np.sum(~active)
    # closer to the true curve than the interpolating spline (RMS and worst distance)
    dense = true_curve(surface, np.linspace(0, 1, 200_001))
    d_within = distances_to(written, dense)
    d_interp = distances_to(interpolated, dense)
    assert np.sqrt(np.mean(d_within**2)) < np.sqrt(np.mean(d_interp**2))
    assert np.max(d_within) < np.max(d_interp)
    # smoother: the sharpest turn between samples and the bending energy
    w = report["within"]
    assert w["max_turn_deg"] < w["max_turn_deg_interpolating"]
    assert w["bending_energy"] < w["bending_energy_interpolating"]
    assert w["smoother"] == pytest.approx(w["bending_energy_interpolating"]
                                          / w["bending_energy"])
    assert w["solver"] == "CLARABEL"


def test_per_point_tolerances_and_exact_ends():
    surface = make_surface("sphere", {"R": 10.0})
    pts, sigma = noisy_points(surface, 40, 0.005)
    tol = np.full(len(pts), 2 * sigma)
    tol[[0, -1]] = 0.0
    tol[20] = 0.5 * sigma
    path = fit_spline(surface, pts, project=True, within=tol)
    dev = np.array([p["deviation"] for p in path.report["points"]])
    assert np.all(dev <= tol)
    assert dev[0] <= 1e-12 * surface.size and dev[-1] <= 1e-12 * surface.size
    np.testing.assert_allclose(path.points[[0, -1]], path.projected[[0, -1]],
                               atol=1e-12 * surface.size)
    assert [p["within"] for p in path.report["points"]] == tol.tolist()


def test_a_closed_loop_within_a_tolerance():
    surface = make_surface("cylinder", {"a": 5.0})
    s = np.linspace(0, 1, 60, endpoint=False)
    uv = np.stack([5 * 2 * np.pi * s * 0.3 + 2 * np.cos(2 * np.pi * s),
                   3 * np.sin(2 * np.pi * s)], -1)
    pts = surface.point(uv) + np.random.default_rng(2).normal(0, 0.02, (60, 3))
    path = fit_spline(surface, pts, project=True, closed=True, within=0.04)
    assert path.closed and path.report["within"]["max_deviation"] <= 0.04
    near = cKDTree(path.points).query(path.projected)[0]
    assert np.all(near <= 0.04 * (1 + 1e-12))
    np.testing.assert_allclose(path.points[-1], path.points[0], atol=1e-9 * surface.size)
    assert path.report["within"]["smoother"] > 1


def test_on_a_piecewise_linear_surface():
    from triangulated import triangulated_cylinder

    surface = triangulated_cylinder()
    exact = make_surface("cylinder", {"a": 1.0})
    s = np.linspace(0.1, 0.9, 30)
    pts = exact.point(np.stack([0.8 * s, 0.5 + 0.3 * np.sin(3 * s)], -1))
    pts = pts + np.random.default_rng(4).normal(0, 0.002, pts.shape)
    path = fit_spline(surface, pts, project=True, within=0.004)
    near = cKDTree(path.points).query(path.projected)[0]
    assert np.all(near <= 0.004 * (1 + 1e-12))
    assert path.report["within"]["bending_energy"] < \
        path.report["within"]["bending_energy_interpolating"]


@pytest.mark.parametrize("within,needle", [
    (-1.0, "distance >= 0"), (float("nan"), "distance >= 0"), (float("inf"), "distance >= 0"),
    ([0.1, 0.1], "one a point"), ("0.1", "one a point"), ([0.1, -0.1, 0.1], "point 2"),
])
def test_bad_tolerances_are_refused(within, needle):
    surface = make_surface("sphere", {"R": 1.0})
    pts = surface.point(np.array([[0.1, 0.1], [0.3, 0.2], [0.5, 0.1]]))
    with pytest.raises(ParameterError, match=needle):
        fit_spline(surface, pts, within=within)


def test_cli_tolerances_from_a_file(tmp_path, capsys):
    surface = make_surface("cylinder", {"a": 5.0})
    pts, sigma = noisy_points(surface, 30, 0.005)
    pts[7] = np.nan  # dropped with its tolerance
    tol = np.full(len(pts), 2 * sigma)
    tol[0] = 0.0
    np.savetxt(tmp_path / "p.csv", pts, delimiter=",", header="x,y,z", comments="",
               fmt="%.17g")
    np.savetxt(tmp_path / "t.csv", tol, header="within", comments="", fmt="%.17g")
    argv = ["spline", str(tmp_path / "p.csv"), "--surface", "cylinder", "--param", "a=5",
            "--project", "--within-file", str(tmp_path / "t.csv")]
    assert main([*argv, "--json"]) == 0
    r = json.loads(capsys.readouterr().out)
    assert len(r["points"]) == 29 and r["points"][0]["deviation"] <= 1e-12
    assert [p["within"] for p in r["points"]] == np.delete(tol, 7).tolist()
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert out.startswith("spline within 29 points") and "on their tolerance (active)" in out
    assert "the interpolating spline's" in out and "CLARABEL" in out
    with pytest.raises(SystemExit):  # one or the other
        main([*argv, "--within", "0.1"])
    assert "not allowed with" in capsys.readouterr().err


def test_a_failed_later_solve_keeps_the_smoothest_curve_so_far(monkeypatch):
    import meshmap.smoothing as smoothing

    surface = make_surface("sphere", {"R": 10.0})
    pts, sigma = noisy_points(surface, 30, 0.005)
    solve = smoothing._Program.solve
    calls = []

    def failing(self, *args):
        calls.append(1)
        if len(calls) == 3:
            raise ParameterError("no solution within the tolerances (infeasible)")
        return solve(self, *args)

    monkeypatch.setattr(smoothing._Program, "solve", failing)
    with pytest.warns(UserWarning, match="stopped early: solve 3 failed"):
        path = fit_spline(surface, pts, project=True, within=2 * sigma)
    w = path.report["within"]
    assert w["alternations"] == 2 and "solve 3 failed" in w["stopped"]
    assert w["max_deviation"] <= 2 * sigma and w["smoother"] > 1
    calls.clear()
    monkeypatch.setattr(smoothing._Program, "solve",
                        lambda self, *a: (_ for _ in ()).throw(ParameterError("failed")))
    with pytest.raises(ParameterError, match="failed"):  # the first solve: no result at all
        fit_spline(surface, pts, project=True, within=2 * sigma)


def test_a_loop_round_the_seam_within_a_tolerance(recwarn):
    """A loop once round a cylinder: its flat spline drifts by a whole period; a point whose
    parameter slides across the loop's start keeps its place on the surface."""
    surface = make_surface("cylinder", {"a": 5.0})
    phi = np.linspace(0, 2 * np.pi, 80, endpoint=False)
    pts = np.column_stack([5 * np.cos(phi), 5 * np.sin(phi), 1.5 * np.sin(3 * phi)])
    pts = pts + np.random.default_rng(3).normal(0, 0.03, pts.shape)
    path = fit_spline(surface, pts, project=True, closed=True, within=0.06)
    w = path.report["within"]
    assert np.linalg.norm(path.curve.drift) == pytest.approx(2 * np.pi * 5, rel=1e-12)
    assert "stopped" not in w and not [x for x in recwarn if "stopped" in str(x.message)]
    near = cKDTree(path.points).query(path.projected)[0]
    assert np.all(near <= 0.06 * (1 + 1e-12)) and w["smoother"] > 2
    t = np.array([p["t"] for p in path.report["points"]])
    assert np.all((t >= path.knot_t[0]) & (t < path.knot_t[-1]))
    np.testing.assert_allclose(path.points[-1], path.points[0], atol=1e-9 * surface.size)
