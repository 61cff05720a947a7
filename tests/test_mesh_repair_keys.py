"""The repairs' fast tests for duplicate vertices and faces, against plain sorts."""

from __future__ import annotations

import numpy as np
import pytest

from meshmap.mesh import repair


def _duplicates_by_sorting(v: np.ndarray) -> bool:
    w = v + 0.0
    s = w[np.lexsort((w[:, 2], w[:, 1], w[:, 0]))]
    return bool(np.any(np.all(s[1:] == s[:-1], axis=1)))


@pytest.mark.parametrize("colliding", [False, True])
def test_duplicate_vertices_found_as_a_sort_finds_them(monkeypatch, colliding):
    if colliding:  # every hash equal: the rows themselves decide
        monkeypatch.setattr(repair, "_HASH", (np.uint64(0),) * 3)
    rng = np.random.default_rng(3)
    for t in range(300):
        n = int(rng.integers(2, 80))
        v = rng.normal(size=(n, 3)) if t % 2 else rng.integers(-2, 3, (n, 3)).astype(float)
        if t % 7 == 0:
            v[0] = -0.0 * v[1]  # a signed zero: one position with its 0.0
            v[1] = 0.0 * v[1]
        if t % 11 == 0:
            v[int(rng.integers(n))] = np.nan  # unreferenced NaNs are never one position
        maybe, really = repair._maybe_duplicates(v + 0.0), _duplicates_by_sorting(v)
        assert maybe == really or (maybe and np.isnan(v).any()), t


def test_a_hash_collision_is_not_a_duplicate(monkeypatch):
    monkeypatch.setattr(repair, "_HASH", (np.uint64(1),) * 3)  # x ^ y ^ z: (a, b) = (b, a)
    v = np.array([[1.0, 2.0, 0.0], [2.0, 1.0, 0.0], [3.0, 4.0, 5.0]])
    assert not repair._maybe_duplicates(v)
    assert repair._maybe_duplicates(np.vstack([v, v[1]]))


def test_duplicate_faces_one_key_or_three():
    rng = np.random.default_rng(5)
    for _ in range(100):
        f = rng.integers(0, 40, size=(int(rng.integers(1, 300)), 3))
        f = np.vstack([f, f[rng.integers(0, len(f), 40)][:, rng.permutation(3)]])
        kept = repair._first_of_duplicates(f)  # one int64 key
        wide = repair._first_of_duplicates(f + (1 << 21))  # too many vertices: three keys
        assert np.array_equal(kept, wide)
        s = np.sort(f, axis=1)
        firsts = [i for i in range(len(f)) if not any((s[j] == s[i]).all() for j in range(i))]
        assert kept.tolist() == firsts
