"""meshmap.numerics.solve_spd_many: many small SPD systems at once, against LAPACK."""

import numpy as np
import pytest

from meshmap.numerics import solve_spd_many


@pytest.mark.parametrize("n", [1, 2, 3, 4, 6])
def test_matches_lapack_on_random_systems(n):
    rng = np.random.default_rng(n)
    N = 500
    A = rng.normal(size=(N, n, n))
    S = A @ np.swapaxes(A, 1, 2) + 1e-3 * np.eye(n)  # condition numbers up to ~1e6
    b = rng.normal(size=(N, n))
    x, pivots = solve_spd_many(np.moveaxis(S, 0, -1), b.T)
    want = np.linalg.solve(S, b[..., None])[..., 0]
    assert np.all(pivots > 0)
    assert np.allclose(np.prod(pivots, axis=0), np.linalg.det(S), rtol=1e-10, atol=0)
    scale = np.linalg.norm(want, axis=1) * np.linalg.cond(S)
    assert np.all(np.linalg.norm(x.T - want, axis=1) <= 1e-13 * scale)


def test_reads_the_lower_triangle_only():
    S = np.array([[4.0, 99.0], [2.0, 3.0]])[:, :, None]  # the upper entry is ignored
    x, pivots = solve_spd_many(S, np.array([[2.0], [1.0]]))
    assert np.all(pivots > 0) and np.allclose(x.ravel(), [0.5, 0.0], atol=1e-15)


def test_systems_not_positive_definite_are_flagged_and_zero():
    good = np.array([[2.0, 0.0], [0.0, 1.0]])
    indefinite = np.array([[1.0, 2.0], [2.0, 1.0]])
    singular = np.array([[1.0, 1.0], [1.0, 1.0]])
    S = np.stack([good, indefinite, singular, -good], axis=-1)
    x, pivots = solve_spd_many(S, np.ones((2, 4)))
    assert np.all(pivots > 0, axis=0).tolist() == [True, False, False, False]
    assert np.allclose(x[:, 0], [0.5, 1.0]) and np.all(x[:, 1:] == 0)


def test_several_right_hand_sides_at_once():
    rng = np.random.default_rng(7)
    N, n, r = 300, 3, 2
    A = rng.normal(size=(N, n, n))
    S = A @ np.swapaxes(A, 1, 2) + 1e-2 * np.eye(n)
    S[0] = -np.eye(n)  # one system not positive definite: all of its solutions are 0
    b = rng.normal(size=(n, r, N))
    x, pivots = solve_spd_many(np.moveaxis(S, 0, -1), b)
    assert x.shape == b.shape
    for j in range(r):
        one, piv = solve_spd_many(np.moveaxis(S, 0, -1), b[:, j])
        assert np.array_equal(x[:, j], one) and np.array_equal(pivots, piv)
    assert np.all(x[..., 0] == 0)
