"""The affine heat log map (meshmap.mesh.logmap) against exact answers and potpourri3d's."""

from __future__ import annotations

import numpy as np
import pytest

import meshes as M
from meshmap.mesh.logmap import log_map


def _mean_edge(points, faces):
    return float(np.mean(M.edge_lengths(points, faces)))


def _middle_vertex(points):
    return int(np.argmin(np.linalg.norm(points - points.mean(axis=0), axis=1)))


def _rigid_residual(uv, exact):
    """Per vertex, |uv - exact| after the best rotation and translation of ``uv``."""
    z, e = uv[:, 0] + 1j * uv[:, 1], exact[:, 0] + 1j * exact[:, 1]
    z, e = z - z.mean(), e - e.mean()
    turn = np.sum(e * np.conj(z))
    return np.abs(z * turn / abs(turn) - e)


@pytest.mark.parametrize("surface", ["half cylinder", "cone patch"])
def test_a_developable_patch_maps_to_its_unrolling(surface):
    """Geodesics of a developable patch whose unrolling is star-shaped from the source are
    straight in the unrolling, so the log map is the unrolling itself: measured 0.003 mean
    edge lengths h at most on both (tested to 0.01 h), boundary vertices included."""
    v, f, exact, _ = (M.half_cylinder if surface == "half cylinder" else M.cone_patch)()
    s = _middle_vertex(v)
    uv = log_map(v, f, s)
    assert np.all(uv[s] == 0)
    assert np.max(_rigid_residual(uv, exact)) < 0.01 * _mean_edge(v, f)


def test_potpourri3d_misplaces_boundary_vertices():
    """Why meshmap computes the log map itself: potpourri3d's ``AffineAdaptive`` log map of the
    same half cylinder misses the unrolling by 0.75 mean edge lengths at boundary vertices
    (measured; 0.07 inside)."""
    import potpourri3d as pp3d

    v, f, exact, _ = M.half_cylinder()
    s = _middle_vertex(v)
    theirs = np.asarray(pp3d.MeshVectorHeatSolver(v, f).compute_log_map(s, "AffineAdaptive"))
    assert np.max(_rigid_residual(theirs, exact)) > 0.5 * _mean_edge(v, f)


def test_sphere_caps_agree_with_potpourri3d_ever_closer():
    """On sphere caps seen from their pole the two implementations differ by 0.038, 0.018,
    0.009 mean edge lengths at 8, 16, 32 rings (measured, after the best rotation), boundary
    included: both converge to the same smooth log map."""
    import potpourri3d as pp3d

    gaps = []
    for n_rings in (8, 16, 32):
        v, f, _, _ = M.sphere_cap(n_rings)
        ours = log_map(v, f, 0)
        theirs = np.asarray(pp3d.MeshVectorHeatSolver(v, f).compute_log_map(0, "AffineAdaptive"))
        z, t = ours[:, 0] + 1j * ours[:, 1], theirs[:, 0] + 1j * theirs[:, 1]
        turn = np.sum(t * np.conj(z))
        gaps.append(np.max(np.abs(z * turn / abs(turn) - t)) / _mean_edge(v, f))
    assert gaps[0] < 0.05
    assert gaps[1] < 0.6 * gaps[0] and gaps[2] < 0.6 * gaps[1]


@pytest.mark.parametrize("normal", [0, 1, 2])
def test_a_flat_disk_is_its_own_log_map(normal):
    """On a plane the log map is the plane about the source (to rounding), whatever the
    triangles' shapes and whichever world axis the plane faces."""
    flat = M.disk_points(6)
    f = M.disk_faces(flat)
    rng = np.random.default_rng(3)
    flat = flat + rng.uniform(-0.02, 0.02, flat.shape) * (np.hypot(*flat.T) < 0.99)[:, None]
    points = np.insert(flat, normal, 0.0, axis=1)
    s = _middle_vertex(points)
    uv = log_map(points, f, s)
    assert np.max(_rigid_residual(uv, flat - flat[s])) < 1e-9
