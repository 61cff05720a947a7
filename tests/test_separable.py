"""Separable placements: detection, the re-aiming step, and the global optimum it reaches."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest
from quiet_place import place_quietly as _place

from meshmap import make_surface
from meshmap.patterns import make_pattern
from meshmap.placement import Bound
from meshmap.placement import solver as solver_module
from meshmap.placement.separable import reaim

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "benchmarks"))

FIG2_BOUNDS = [Bound("z", -1, 2), Bound("y", 0.5, 1)]


@pytest.fixture
def spy(monkeypatch):
    """Records what ``separable_rows`` said, with the problem and the screened starts."""
    seen: list[tuple] = []
    real = solver_module.separable_rows

    def recording(problem, p):
        rows = real(problem, p)
        seen.append((rows, problem, p.copy()))
        return rows

    monkeypatch.setattr(solver_module, "separable_rows", recording)
    return seen


def _spiral(omega: float = 1.0):
    return make_pattern("spiral", {"alpha": 1.0, "omega": omega})


@pytest.mark.parametrize("case, expected", [
    ("fig2", [0, 1]),
    ("plane x only", [0]),
    ("plane y only", [1]),
    ("tilted cylinder", None),
    ("way point", None),
    ("similarity", None),
    ("shape objective", None),
])
def test_separable_rows_are_detected(spy, case, expected):
    cylinder = make_surface("cylinder", {"a": 1.0})
    plane = make_surface("plane", {})
    kwargs: dict = {"theta_range": (0, 6 * math.pi)}
    surface, bounds = cylinder, FIG2_BOUNDS
    if case == "plane x only":
        surface, bounds = plane, [Bound("x", -1, 2)]
    elif case == "plane y only":
        surface, bounds = plane, [Bound("y", -1, 2)]
    elif case == "tilted cylinder":
        c, s = math.cos(0.3), math.sin(0.3)
        surface = make_surface("cylinder", {"a": 1.0},
                               rotation=np.array([[1, 0, 0], [0, c, -s], [0, s, c]]))
        bounds = [Bound("z", -1, 1)]
    elif case == "way point":
        surface, bounds = plane, [Bound("x", -1, 2)]
        kwargs["waypoints"] = [[0.5, 0.5, 0.0]]
    elif case in ("similarity", "shape objective"):  # on a problem separable otherwise
        surface, bounds = plane, [Bound("x", -1, 2)]
        kwargs["transform" if case == "similarity" else "objective"] = case.split()[0]
    _place(_spiral(), surface, bounds=bounds, **kwargs)
    assert spy[0][0] == expected


def test_reaim_keeps_each_flat_range_and_never_costs_more(spy):
    _place(_spiral(2.0), make_surface("cylinder", {"a": 1.0}), bounds=FIG2_BOUNDS,
           theta_range=(0, 6 * math.pi))
    rows, problem, p = spy[0]
    aimed = reaim(problem, p, rows)
    r = problem.pattern(problem.theta)
    for row in rows:
        cols = slice(3 * row, 3 * row + 3)
        before = r @ p[:, cols][:, :2].T + p[:, cols][:, 2]
        after = r @ aimed[:, cols][:, :2].T + aimed[:, cols][:, 2]
        span = np.ptp(before, axis=0)
        np.testing.assert_allclose(after.min(axis=0), before.min(axis=0), rtol=0,
                                   atol=1e-12 * span.max())
        np.testing.assert_allclose(after.max(axis=0), before.max(axis=0), rtol=0,
                                   atol=1e-12 * span.max())
        cost_before = np.einsum("si,si->s", p[:, cols], p[:, cols])
        cost_after = np.einsum("si,si->s", aimed[:, cols], aimed[:, cols])
        assert np.all(cost_after <= cost_before)
    assert np.any(aimed != p)  # the screening leaves directions to improve


@pytest.mark.parametrize("omega", [0.5, 1.0, 3.0])
def test_fig2_family_reaches_the_global_optimum_from_every_seed(omega):
    from fig2_reference import fig2_global

    best = fig2_global(omega, n_phi=20000, n_theta=4000)["norm2"]
    pattern, surface = _spiral(omega), make_surface("cylinder", {"a": 1.0})
    for seed in range(4):
        placed = _place(pattern, surface, bounds=FIG2_BOUNDS, theta_range=(0, 6 * math.pi),
                        seed=seed)
        assert placed.max_error < 1e-12 and placed.method == "separable"
        assert abs(placed.norm2 - best) < 1e-9 * best, (omega, seed)


def test_plane_rows_match_a_dense_search_of_each_row():
    """x in [-1, 2] and y in [0.5, 1.5] on the plane z = 0: row u's range is [-1, 2] and
    row v's [0.5, 1.5]; each row's least cost is found by the reference's dense search."""
    from fig2_reference import optimise_row, support

    n_phi = 20000
    phi = 2 * np.pi * np.arange(n_phi) / n_phi
    h = support(phi, omega=1.0, n_theta=4000)
    g = -np.roll(h, -n_phi // 2)
    rows = [optimise_row(h, g, width, low, 1.0, 1.0, 6 * math.pi, n_theta=4000)["cost"]
            for width, low in ((3.0, -1.0), (1.0, 0.5))]
    best = 1.0 + sum(rows)
    placed = _place(_spiral(1.0), make_surface("plane", {}),
                    bounds=[Bound("x", -1, 2), Bound("y", 0.5, 1.5)],
                    theta_range=(0, 6 * math.pi))
    assert placed.max_error < 1e-12
    assert abs(placed.norm2 - best) < 1e-9 * best


def test_the_general_solver_alone_also_reaches_fig2s_optimum(monkeypatch):
    """The separable step only speeds the search up: without it the general solver finds
    the same optimum (Fig. 2, omega = 2)."""
    from fig2_reference import fig2_global

    monkeypatch.setattr(solver_module, "separable_rows", lambda problem, p: None)
    best = fig2_global(2.0, n_phi=20000, n_theta=4000)["norm2"]
    placed = _place(_spiral(2.0), make_surface("cylinder", {"a": 1.0}), bounds=FIG2_BOUNDS,
                    theta_range=(0, 6 * math.pi))
    assert placed.method == "general"
    assert abs(placed.norm2 - best) < 1e-9 * best
