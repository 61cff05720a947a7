"""SLIM iterations (meshmap.mesh.slim) against libigl's ``slim_solve``, numpy's SVD and a
brute-force search for the step at which a face flips, on meshes made in tests/meshes.py."""

from __future__ import annotations

import meshes as M
import numpy as np
import pytest

from meshmap.mesh import parametrize as P
from meshmap.mesh import slim as S
from meshmap.mesh.distortion import face_jacobians


def _disk(name):
    if name == "noisy half cylinder":
        v, f, _, _ = M.half_cylinder(noise=0.05, seed=0)
    elif name == "height field":
        v, f = M.height_field(41)
    else:
        v, f, _, _ = M.sphere_cap(16)
    return P._check_disk(M.region_of(v, f))


def _start(disk, name):
    solvers = {"tutte": P._tutte, "harmonic": P._harmonic, "lscm": P._lscm, "arap": P._arap}
    uv = P._oriented(disk, solvers[name](disk))
    return uv * P._dirichlet_energy(disk, uv)[1]


def _libigl(disk, start, iterations):
    import igl

    data = igl.slim_precompute(
        np.asfortranarray(disk.points), np.asfortranarray(disk.faces, dtype=np.int32),
        np.asfortranarray(start), igl.MappingEnergyType.SYMMETRIC_DIRICHLET,
        np.zeros(0, dtype=np.int32), np.zeros((0, 2), order="F"), 0.0)
    return [np.ascontiguousarray(igl.slim_solve(data, 1)) for _ in range(iterations)]


@pytest.mark.parametrize("mesh, start, refactored", [("noisy half cylinder", "tutte", True),
                                                     ("height field", "harmonic", True),
                                                     ("sphere cap", "harmonic", False)])
def test_iterates_are_libigls(mesh, start, refactored):
    # 30 iterations from starts far from an isometry: the weights change most, the solves
    # need the most conjugate-gradient steps, and the first two refactor the preconditioner
    disk = _disk(mesh)
    uv = _start(disk, start)
    slim = S.Slim(disk.points, disk.faces, disk.frames)
    worst = 0.0
    for expected in _libigl(disk, uv, 30):
        uv = slim.step(uv)
        worst = max(worst, float(np.max(np.abs(uv - expected))))
    assert worst <= 1e-8 * disk.size
    assert (max(slim.cg_steps) > S.CG_REFACTOR) == refactored
    assert np.all(P.signed_areas(disk.faces, uv) > 0)


@pytest.mark.parametrize("start", ["arap", "lscm"])
def test_the_benchmarks_starts_until_the_stopping_rule(start):
    # bench_mesh_slim.py's starts on a smaller height field: meshmap's stopping rule, then
    # libigl for as many iterations
    disk = _disk("height field")
    slim = S.Slim(disk.points, disk.faces, disk.frames)
    maps = []

    def step(uv):
        maps.append(slim.step(uv))
        return maps[-1]

    _, note = P._until_still(step, _start(disk, start), P.SLIM_MAX, P.STEP_TOL * disk.size)
    assert len(maps) < P.SLIM_MAX and note == f"{len(maps)} iterations"
    for mine, theirs in zip(maps, _libigl(disk, _start(disk, start), len(maps))):
        assert np.max(np.abs(mine - theirs)) <= 1e-8 * disk.size


def test_whole_system_solve_is_the_same_step(monkeypatch):
    disk = _disk("height field")
    uv = _start(disk, "harmonic")
    by_cg = S.Slim(disk.points, disk.faces, disk.frames).step(uv)
    monkeypatch.setattr(S, "CG_MAX", 1)
    direct = S.Slim(disk.points, disk.faces, disk.frames)
    assert np.max(np.abs(direct.step(uv) - by_cg)) <= 1e-10 * disk.size
    assert direct.cg_steps == [-1]


def test_energy_is_the_symmetric_dirichlet_energy(rng):
    disk = _disk("sphere cap")
    uv = _start(disk, "harmonic") + rng.normal(0, 1e-3, (len(disk.points), 2))
    slim = S.Slim(disk.points, disk.faces, disk.frames)
    jac = face_jacobians(disk.points, disk.faces, uv)  # d xyz / d uv: its inverse's sigmas
    sigma = 1.0 / np.linalg.svd(jac, compute_uv=False)
    expected = np.sum(disk.frames.area * np.sum(sigma ** 2 + sigma ** -2, axis=1))
    assert slim.energy(uv) == pytest.approx(expected, rel=1e-12)


def test_max_step_is_the_first_flip(rng):
    # each face's first positive t where det(uv + t d) = 0, by dense sampling and bisection
    uv = rng.uniform(-1, 1, (30, 2))
    faces = M.disk_faces(uv)
    slim = S.Slim(np.column_stack([uv, np.zeros(len(uv))]), faces)

    def det(t, d, which):
        """Signed doubled areas of faces ``which`` of ``uv + t d``, ``t`` one per face."""
        a, b, c = (uv[faces[which, k]] + t[:, None] * d[faces[which, k]] for k in range(3))
        return (b - a)[:, 0] * (c - a)[:, 1] - (b - a)[:, 1] * (c - a)[:, 0]

    checked = 0
    for _ in range(20):
        d = rng.normal(0, 0.5, uv.shape)
        ts = np.linspace(0, 20, 20001)
        moved = uv[None] + ts[:, None, None] * d[None]  # (t, vertex, 2)
        a, b, c = (moved[:, faces[:, k]] for k in range(3))
        signs = np.sign((b - a)[..., 0] * (c - a)[..., 1] - (b - a)[..., 1] * (c - a)[..., 0])
        flips = np.flatnonzero(np.any(signs <= 0, axis=0))
        if not len(flips):
            assert slim._max_step(uv, d) > 20
            continue
        first = np.argmax(signs[:, flips] <= 0, axis=0)
        lo, hi = ts[first - 1], ts[first]
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            positive = det(mid, d, flips) > 0
            lo, hi = np.where(positive, mid, lo), np.where(positive, hi, mid)
        assert slim._max_step(uv, d) == pytest.approx(float(np.min(lo)), rel=1e-9)
        checked += 1
    assert checked >= 10


def test_parametrize_slim_keeps_its_figures():
    # the noisy half cylinder of docs/meshes.md: slim 0.147 length_mean, no face flipped
    v, f, _, _ = M.half_cylinder(noise=0.05, seed=0)
    result = P.parametrize(M.region_of(v, f), "slim")
    assert result.distortion["flipped"] == 0
    assert result.distortion["length_mean"] == pytest.approx(0.147, abs=5e-4)


def test_an_isometry_stays_put():
    # a flat grid mapped by its own coordinates: every singular value 1, weights 1, and the
    # global step's solution is the map itself
    v, f = M.height_field(11)
    flat = v.copy()
    flat[:, 2] = 0.0
    slim = S.Slim(flat, f)
    uv = flat[:, :2].copy()
    assert slim.step(uv) == pytest.approx(uv, abs=1e-12)
    assert slim.cg_steps == [0]
    assert slim.energy(uv) == pytest.approx(4 * np.sum(0.5 * np.abs(np.cross(
        flat[f[:, 1]] - flat[f[:, 0]], flat[f[:, 2]] - flat[f[:, 0]])[:, 2])), rel=1e-12)
