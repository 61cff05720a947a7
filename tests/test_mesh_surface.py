"""MeshSurface: a flattened mesh region behind the surface contract, checked against brute force
(the tests' triangulated surface, which tries every triangle), finite differences, the analytic
sphere, and the whole pipeline (map, place, spline, every writer, patch, clearance).

The regions and their flat maps are made here by hand: a height field with its (x, y), an
exactly unrolled half cylinder, a sphere cap with the stereographic coordinates of its
vertices.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest
from quiet_place import place_quietly
from triangulated import TriangulatedSurface, grid

from meshmap import fit_spline, make_pattern, make_surface, map_pattern
from meshmap.clearance import check_clearance, mesh_tolerance
from meshmap.errors import ParameterError
from meshmap.export import WRITERS, write_toolpath
from meshmap.mesh.closest import BACKENDS, ClosestPoints, closest_on_triangles
from meshmap.mesh.data import Mesh, Parametrization, Region
from meshmap.mesh.distortion import face_jacobians
from meshmap.mesh.locate import FlatLocator
from meshmap.mesh.surface import MeshSurface
from meshmap.patch import surface_patch
from meshmap.printing.settings import gcode_settings

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "benchmarks"))


# --- regions made by hand ----------------------------------------------------------------
def mesh_surface(xyz, faces, uv, centre: int, method="hand", kind="none", radius=None,
                 source="a mesh made in memory", sha256=None, maps=()):
    """The whole mesh as the region, flat (0, 0) at vertex ``centre``."""
    xyz, faces, uv = np.asarray(xyz, float), np.asarray(faces, np.int64), np.asarray(uv, float)
    mesh = Mesh(xyz, faces, source=source, sha256=sha256)
    face = int(np.flatnonzero(np.any(faces == centre, axis=1))[0])
    bary = (faces[face] == centre).astype(float)
    region = Region(mesh, np.arange(len(xyz)), faces, xyz[centre].copy(), face, bary, radius)
    param = Parametrization(uv - uv[centre], method, kind, distortion={"sigma_max": 1.0})
    return MeshSurface(region, param, maps=maps)


def height(uv):
    return 2.0 * np.sin(uv[..., 0] / 4) * np.cos(uv[..., 1] / 5) + 0.02 * uv[..., 0] * uv[..., 1]


def height_field(n=21, jitter=0.0, offset=(0.0, 0.0, 0.0)):
    """z = height(x, y) over [-10, 10]^2, flat coordinates (x, y); vertices moved off the
    grid by ``jitter`` of a cell (the boundary kept straight)."""
    uv, faces = grid((-10, 10), (-10, 10), n, n)
    if jitter:
        rng = np.random.default_rng(3)
        inner = np.all(np.abs(uv) < 10 - 1e-9, axis=1)
        uv[inner] += rng.uniform(-jitter, jitter, (int(inner.sum()), 2)) * 20 / (n - 1)
    xyz = np.column_stack([uv, height(uv)]) + np.asarray(offset)
    centre = int(np.argmin(np.linalg.norm(uv, axis=1)))
    return mesh_surface(xyz, faces, uv, centre)


def half_cylinder(R=5.0, n_around=25, n_along=13):
    """x^2 + y^2 = R^2, x > 0, unrolled: u = R phi, v = z (corners on the cylinder)."""
    uv, faces = grid((-0.5 * math.pi * R, 0.5 * math.pi * R), (-6, 6), n_around, n_along)
    phi = uv[:, 0] / R
    xyz = np.column_stack([R * np.cos(phi), R * np.sin(phi), uv[:, 1]])
    centre = int(np.argmin(np.linalg.norm(uv, axis=1)))
    return mesh_surface(xyz, faces, uv, centre, kind="isometric")


def disk_triangulation(radius: float, step: float):
    """Flat vertices on concentric rings (the centre a vertex) and their Delaunay triangles,
    counter-clockwise."""
    from scipy.spatial import Delaunay

    rings = [np.zeros((1, 2))]
    for r in np.arange(step, radius + 1e-9, step):
        k = max(6, round(2 * math.pi * r / step))
        a = 2 * math.pi * np.arange(k) / k + 0.3 * r
        rings.append(np.column_stack([r * np.cos(a), r * np.sin(a)]))
    uv = np.vstack(rings)
    faces = Delaunay(uv).simplices.astype(np.int64)
    a, b, c = (uv[faces[:, k]] for k in range(3))
    cw = (b - a)[:, 0] * (c - a)[:, 1] - (b - a)[:, 1] * (c - a)[:, 0] < 0
    faces[cw] = faces[cw][:, [0, 2, 1]]
    return uv, faces


def sphere_cap(R=20.0, radius=15.0, step=0.5):
    """The sphere's stereographic chart at its vertices: a mesh of the cap, and the sphere."""
    sphere = make_surface("sphere", {"R": R}, map="stereographic")
    uv, faces = disk_triangulation(radius, step)
    mesh = mesh_surface(sphere.point(uv), faces, uv, 0, method="stereographic-mesh",
                        kind="conformal", radius=None)
    return mesh, sphere


CASES = {"height field": lambda: height_field(),
         "jittered height field": lambda: height_field(jitter=0.3),
         "half cylinder": lambda: half_cylinder(),
         "sphere cap": lambda: sphere_cap(step=1.5)[0]}


@pytest.fixture(scope="module", params=list(CASES))
def surface(request):
    return CASES[request.param]()


def brute(s: MeshSurface) -> TriangulatedSurface:
    """The tests' surface that tries every triangle, on the same vertices and triangles."""
    return TriangulatedSurface(s.uv, s.xyz, s.faces, "none", "brute force")


def inside_faces(s: MeshSurface, n: int, seed: int, margin: float = 0.0):
    """Flat points in random triangles, every barycentric coordinate at least ``margin``."""
    rng = np.random.default_rng(seed)
    face = rng.integers(len(s.faces), size=n)
    w = margin + (1 - 3 * margin) * rng.dirichlet([1.0, 1.0, 1.0], size=n)
    return np.einsum("nk,nkj->nj", w, s.uv[s.faces[face]]), face, w


def edge_points(s: MeshSurface):
    """Flat and world points on every edge (midpoints and a quarter along) and at every
    vertex: where float32 search may pick the triangle across."""
    pairs = np.concatenate([s.faces[:, [0, 1]], s.faces[:, [1, 2]], s.faces[:, [2, 0]]])
    out_uv, out_xyz = [s.uv.copy()], [s.xyz.copy()]
    for t in (0.5, 0.25):
        out_uv.append((1 - t) * s.uv[pairs[:, 0]] + t * s.uv[pairs[:, 1]])
        out_xyz.append((1 - t) * s.xyz[pairs[:, 0]] + t * s.xyz[pairs[:, 1]])
    return np.vstack(out_uv), np.vstack(out_xyz)


def near_edges(s: MeshSurface, gap: float, seed: int):
    """Flat and world points inside random triangles, ``gap`` (a fraction of the size) from
    a side: nearer than float32 resolves, farther than the round trip's tolerance."""
    rng = np.random.default_rng(seed)
    face = rng.integers(len(s.faces), size=600)
    side = rng.integers(3, size=600)
    heights = ClosestPoints(s.xyz, s.faces)._heights[face, side]
    w = np.zeros((600, 3))
    w[np.arange(600), side] = gap * s.size / heights
    t = rng.uniform(0.1, 0.9, 600)
    w[np.arange(600), (side + 1) % 3] = t * (1 - w[np.arange(600), side])
    w[np.arange(600), (side + 2) % 3] = 1 - w.sum(axis=1)
    uv = np.einsum("nk,nkj->nj", w, s.uv[s.faces[face]])
    return uv, np.einsum("nk,nkj->nj", w, s.xyz[s.faces[face]])


def brute_distance(s: MeshSurface, p: np.ndarray) -> np.ndarray:
    return brute(s).project(p)[1]


def flat_distances(s: MeshSurface, p: np.ndarray) -> np.ndarray:
    """(n, k) flat distance from each point to each flat triangle."""
    zero = np.zeros((len(p), 1))
    q = np.hstack([p, zero])
    out = np.empty((len(p), len(s.faces)))
    for f, tri in enumerate(s.faces):  # a loop over triangles, vectorised over the points
        corners = [np.append(s.uv[v], 0.0) for v in tri]
        near, _ = closest_on_triangles(q, *corners)
        out[:, f] = np.linalg.norm(near - q, axis=1)
    return out


# --- the chart ---------------------------------------------------------------------------
def test_mapped_points_lie_on_the_mesh(surface):
    uv, _, _ = inside_faces(surface, 300, 1)
    rng = np.random.default_rng(2)
    lo, hi = np.array(surface.domain().u), np.array(surface.domain().v)
    box = np.column_stack([rng.uniform(*lo, 300), rng.uniform(*hi, 300)])
    uv = np.vstack([uv, box[surface.contains(box)], edge_points(surface)[0]])
    points = surface.point(uv)
    assert np.max(brute_distance(surface, points)) <= 1e-9 * surface.size


def test_point_location_agrees_with_brute_force(surface):
    rng = np.random.default_rng(4)
    (u0, u1), (v0, v1) = surface.domain().u, surface.domain().v
    uv = np.column_stack([rng.uniform(u0, u1, 500), rng.uniform(v0, v1, 500)])
    where = surface._locator.locate(uv)
    face, bary = brute(surface)._face(uv)
    worst = np.min(bary, axis=1)  # > 0 inside a triangle, < 0 outside them all
    clear = np.abs(worst) > 1e-9
    assert np.array_equal(where.inside[clear], worst[clear] > 0)
    assert np.array_equal(surface.contains(uv), where.inside)
    inside = where.inside & clear
    assert np.array_equal(where.face[inside], face[inside])
    np.testing.assert_allclose(surface.point(uv[inside]), brute(surface).point(uv[inside]),
                               rtol=0, atol=1e-12 * surface.size)


def test_points_outside_take_the_nearest_triangle(surface):
    rng = np.random.default_rng(5)
    (u0, u1), (v0, v1) = surface.domain().u, surface.domain().v
    pad = 0.3 * max(u1 - u0, v1 - v0)
    uv = np.column_stack([rng.uniform(u0 - pad, u1 + pad, 400),
                          rng.uniform(v0 - pad, v1 + pad, 400)])
    uv = uv[~surface.contains(uv)]
    assert len(uv) > 50
    where = surface._locator.locate(uv)
    assert not where.inside.any()
    d = flat_distances(surface, uv)
    chosen = d[np.arange(len(uv)), where.face]
    np.testing.assert_allclose(chosen, d.min(axis=1), rtol=0, atol=1e-12 * surface.size)
    # the affine extension of that triangle, with a unit normal
    p, n, jac = surface.evaluate(uv)
    corners = surface.xyz[surface.faces[where.face]]
    np.testing.assert_allclose(p, np.einsum("nk,nkj->nj", where.bary, corners), rtol=0,
                               atol=1e-12 * surface.size)
    assert np.allclose(np.linalg.norm(n, axis=1), 1.0, rtol=0, atol=1e-12)
    assert np.array_equal(jac, surface._jac[where.face])


def test_contains_inside_on_the_boundary_and_outside(surface):
    uv, _, _ = inside_faces(surface, 200, 6)
    on, _ = edge_points(surface)
    assert surface.contains(uv).all() and surface.contains(on).all()
    # just outside the boundary: a boundary edge's midpoint moved out by 1e-6 of the size
    pairs = np.concatenate([surface.faces[:, [0, 1]], surface.faces[:, [1, 2]],
                            surface.faces[:, [2, 0]]])
    key = np.sort(pairs, axis=1)
    _, first, count = np.unique(key, axis=0, return_index=True, return_counts=True)
    edge = pairs[first[count == 1]]  # counter-clockwise: the outside is on the right
    a, b = surface.uv[edge[:, 0]], surface.uv[edge[:, 1]]
    d = b - a
    right = np.column_stack([d[:, 1], -d[:, 0]]) / np.linalg.norm(d, axis=1)[:, None]
    mid = 0.5 * (a + b)
    assert not surface.contains(mid + 1e-6 * surface.size * right).any()
    assert surface.contains(mid - 1e-6 * surface.size * right).all()
    assert not surface.contains([[np.nan, 0.0], [np.inf, 1.0]]).any()
    assert surface.contains(np.zeros((2, 3, 2))).shape == (2, 3)


def test_normals_are_unit_continuous_and_oriented(surface):
    uv, face, _ = inside_faces(surface, 500, 7)
    _, n, _ = surface.evaluate(uv)
    assert np.max(np.abs(np.linalg.norm(n, axis=1) - 1)) <= 1e-12
    assert np.all(np.sum(n * surface._face_normals[face], axis=1) > 0.5)
    # across every inner edge: the two triangles' normals at the edge agree as the flat
    # points close in on it, while the triangles' own normals differ
    pairs = np.concatenate([surface.faces[:, [0, 1]], surface.faces[:, [1, 2]],
                            surface.faces[:, [2, 0]]])
    key = np.sort(pairs, axis=1)
    order = np.lexsort((key[:, 1], key[:, 0]))
    same = np.all(key[order[1:]] == key[order[:-1]], axis=1)
    edge = pairs[order[:-1][same]]
    k = len(surface.faces)
    left, right = order[:-1][same] % k, order[1:][same] % k
    a, b = surface.uv[edge[:, 0]], surface.uv[edge[:, 1]]
    mid = 0.5 * (a + b)
    jumps = []
    for eps in (1e-4, 1e-7):
        inward = [surface.uv[surface.faces[f]].mean(axis=1) - mid for f in (left, right)]
        sides = [surface.evaluate(mid + eps * w)[1] for w in inward]
        jumps.append(np.max(np.linalg.norm(sides[0] - sides[1], axis=1)))
    face_jump = np.max(np.linalg.norm(surface._face_normals[left]
                                      - surface._face_normals[right], axis=1))
    assert face_jump > 1e-3
    assert jumps[1] <= 1e-5 * face_jump and jumps[1] <= 2e-3 * jumps[0] + 1e-12


def test_jacobian_equals_finite_differences_inside_triangles(surface):
    uv, _, _ = inside_faces(surface, 300, 8, margin=0.1)
    jac = surface.jacobian(uv)
    h = 1e-6 * float(np.min(np.ptp(surface.uv, axis=0)))
    fd = np.stack([(surface.point(uv + h * e) - surface.point(uv - h * e)) / (2 * h)
                   for e in np.eye(2)], axis=-1)
    scale = np.max(np.linalg.norm(jac, axis=(1, 2)))
    assert np.max(np.abs(jac - fd)) <= 1e-7 * scale
    # and the shared helper agrees with the brute-force surface's own
    np.testing.assert_allclose(face_jacobians(surface.xyz, surface.faces, surface.uv),
                               brute(surface)._jac, rtol=0, atol=1e-12 * scale)


def test_batched_shapes(surface):
    uv, _, _ = inside_faces(surface, 12, 9)
    p, n, jac = surface.evaluate(uv.reshape(3, 4, 2))
    assert p.shape == (3, 4, 3) and n.shape == (3, 4, 3) and jac.shape == (3, 4, 3, 2)
    assert surface.point(uv[0]).shape == (3,) and surface.inverse(p).shape == (3, 4, 2)
    assert np.array_equal(surface.point(uv).reshape(3, 4, 3), p)
    bad = surface.evaluate([[np.nan, 0.0]])
    assert all(np.isnan(x).all() for x in bad)


# --- closest point -----------------------------------------------------------------------
def test_inverse_round_trip_on_the_mesh(surface):
    uv, _, _ = inside_faces(surface, 400, 10)
    on_uv, on_xyz = edge_points(surface)
    uv = np.vstack([uv, on_uv])
    p = surface.point(uv)
    back = surface.inverse(p)
    np.testing.assert_allclose(surface.point(back), p, rtol=0, atol=1e-9 * surface.size)
    np.testing.assert_allclose(back, uv, rtol=0, atol=1e-9 * surface.size)
    np.testing.assert_allclose(surface.point(surface.inverse(on_xyz)), on_xyz, rtol=0,
                               atol=1e-9 * surface.size)
    near_uv, near_xyz = near_edges(surface, 1e-8, 18)
    back = surface.inverse(near_xyz)
    np.testing.assert_allclose(surface.point(back), near_xyz, rtol=0, atol=1e-9 * surface.size)
    np.testing.assert_allclose(back, near_uv, rtol=0, atol=1e-9 * surface.size)


def test_round_trip_far_from_the_origin():
    """float32 search, float64 answer: a mesh 1e4 of its size from the origin round-trips its
    vertices and edges to 1e-9 of its size."""
    s = height_field(jitter=0.3, offset=(3e5, -2e5, 1e5))
    on_uv, on_xyz = edge_points(s)
    near_uv, near_xyz = near_edges(s, 1e-8, 19)
    on_uv, on_xyz = np.vstack([on_uv, near_uv]), np.vstack([on_xyz, near_xyz])
    back = s.inverse(on_xyz)
    np.testing.assert_allclose(s.point(back), on_xyz, rtol=0, atol=1e-9 * s.size)
    np.testing.assert_allclose(back, on_uv, rtol=0, atol=1e-9 * s.size)


@pytest.mark.parametrize("backend", BACKENDS)
def test_closest_points_agree_with_brute_force(surface, backend):
    if backend == "igl":
        pytest.importorskip("igl")
    rng = np.random.default_rng(11)
    lo, hi = surface.xyz.min(axis=0), surface.xyz.max(axis=0)
    pad = 0.2 * (hi - lo) + 0.05 * surface.size
    q = rng.uniform(lo - pad, hi + pad, (400, 3))
    uv, _, _ = inside_faces(surface, 200, 12)
    p, n, _ = surface.evaluate(uv)
    q = np.vstack([q, p + rng.normal(0, 0.01 * surface.size, (200, 1)) * n])
    near = ClosestPoints(surface.xyz, surface.faces, backend).query(q)
    expected = brute_distance(surface, q)
    np.testing.assert_allclose(near.distance, expected, rtol=0, atol=1e-9 * surface.size)
    np.testing.assert_allclose(np.linalg.norm(near.points - q, axis=1), near.distance,
                               rtol=0, atol=1e-12 * surface.size)
    assert np.max(brute_distance(surface, near.points)) <= 1e-9 * surface.size
    corners = surface.xyz[surface.faces[near.face]]
    np.testing.assert_allclose(np.einsum("nk,nkj->nj", near.bary, corners), near.points,
                               rtol=0, atol=1e-12 * surface.size)


@pytest.mark.parametrize("backend", BACKENDS)
def test_many_queries_in_a_spatial_order_give_the_same_answers(backend):
    """Enough queries to be answered in a Morton order (random points near and off the mesh,
    some beyond its box, some not finite) give bit for bit the answers of the same points
    asked a few at a time, in the order given; a path's points are answered as given."""
    if backend == "igl":
        pytest.importorskip("igl")
    from meshmap.mesh import closest

    s = height_field(n=41, jitter=0.3)
    rng = np.random.default_rng(5)
    lo, hi = s.xyz.min(axis=0), s.xyz.max(axis=0)
    q = rng.uniform(lo - 0.3 * (hi - lo), hi + 0.3 * (hi - lo), (closest._SORT_FROM + 999, 3))
    q[::997] = np.nan
    many = ClosestPoints(s.xyz, s.faces, backend)
    assert many._spatial_order(q[1:997]) is not None  # random points: reordered
    got = many.query(q)
    few = ClosestPoints(s.xyz, s.faces, backend)
    parts = [few.query(q[i:i + 4000]) for i in range(0, len(q), 4000)]
    for name in ("points", "face", "bary", "distance"):
        np.testing.assert_array_equal(getattr(got, name),
                                      np.concatenate([getattr(p, name) for p in parts]))
    sample = np.flatnonzero(np.isfinite(q[:, 0]))[::80]
    np.testing.assert_allclose(got.distance[sample], brute_distance(s, q[sample]), rtol=0,
                               atol=1e-9 * s.size)
    t = np.linspace(0, 1, 5000)
    path = s.point(np.column_stack([9 * t * np.cos(40 * t), 9 * t * np.sin(40 * t)]))
    assert many._spatial_order(path) is None


def test_plane_foot_agrees_with_ericson_on_every_kind_of_triangle():
    """The fast path (the foot on the triangle's plane where it falls inside) gives Ericson's
    closest point and barycentrics, on ordinary triangles, slivers and degenerate ones."""
    rng = np.random.default_rng(31)
    ordinary = rng.normal(size=(300, 3, 3))
    sliver = ordinary[:100].copy()
    sliver[:, 2] = sliver[:, 0] + (1 + 1e-7) * (sliver[:, 1] - sliver[:, 0])  # nearly a line
    line = ordinary[:100].copy()
    line[:, 2] = 0.5 * (line[:, 0] + line[:, 1])  # no area at all
    point = ordinary[:50].copy()
    point[:, 1] = point[:, 2] = point[:, 0]
    corners = np.concatenate([ordinary, sliver, line, point])
    vertices = corners.reshape(-1, 3)
    faces = np.arange(len(vertices)).reshape(-1, 3)
    closest = ClosestPoints(vertices, faces)
    face = np.repeat(np.arange(len(faces)), 8)
    w = rng.dirichlet([1.0, 1.0, 1.0], size=len(face))
    inside = np.einsum("nk,nkj->nj", w, corners[face])
    p = inside + rng.normal(0, 0.5, inside.shape)  # some above the face, some beyond a side
    q, bary, _ = closest._on_found(p, face)
    q_ref, bary_ref = closest_on_triangles(p, *(corners[face, k] for k in range(3)))
    np.testing.assert_allclose(q, q_ref, rtol=0, atol=1e-12)
    ok = np.linalg.norm(corners[face, 1] - corners[face, 0], axis=1) > 0
    ordinary_faces = face < 300
    np.testing.assert_allclose(bary[ordinary_faces], bary_ref[ordinary_faces], rtol=0,
                               atol=1e-12)
    np.testing.assert_allclose(np.einsum("nk,nkj->nj", bary[ok], corners[face[ok]]), q[ok],
                               rtol=0, atol=1e-12)


def test_project_and_inverse_of_points_off_the_mesh(surface):
    uv, _, _ = inside_faces(surface, 200, 13, margin=0.2)
    p, n, _ = surface.evaluate(uv)
    foot, dist = surface.project(p)
    np.testing.assert_allclose(foot, p, rtol=0, atol=1e-9 * surface.size)
    assert np.max(dist) <= 1e-9 * surface.size
    np.testing.assert_allclose(dist, brute_distance(surface, p), rtol=0,
                               atol=1e-9 * surface.size)
    off = p + 1e-3 * surface.size * n
    foot, dist = surface.project(off)
    np.testing.assert_allclose(dist, brute_distance(surface, off), rtol=0,
                               atol=1e-9 * surface.size)
    np.testing.assert_allclose(surface.point(surface.inverse(off)), foot, rtol=0,
                               atol=1e-9 * surface.size)
    assert np.isnan(surface.inverse([np.nan, 0.0, 0.0])).all()


# --- the surface -------------------------------------------------------------------------
def test_support_against_brute_force(surface):
    rng = np.random.default_rng(14)
    uv, _, _ = inside_faces(surface, 20000, 15)
    dense = np.vstack([surface.point(uv), surface.xyz])
    for d in rng.normal(size=(10, 3)):
        sup, at = surface.support(d)
        assert sup == pytest.approx(float(np.max(dense @ d)), rel=0, abs=1e-12 * surface.size)
        assert abs(at @ d - sup) <= 1e-12 * surface.size
        assert brute_distance(surface, at[None])[0] <= 1e-12 * surface.size
    lo, hi = surface.coordinate_range(2)
    assert (lo, hi) == (surface.xyz[:, 2].min(), surface.xyz[:, 2].max())
    with pytest.raises(ValueError):
        surface.support([1.0, np.nan, 0.0])


def test_size_domain_and_singular_points(surface):
    assert surface.size == pytest.approx(float(np.linalg.norm(np.ptp(surface.xyz, axis=0))))
    dom = surface.domain()
    assert dom.periods == (None, None) and dom.description.startswith("the flattened region")
    assert dom.u == (surface.uv[:, 0].min(), surface.uv[:, 0].max())
    assert surface.singular_points().shape == (0, 3)
    assert surface.smooth is False and surface.map_name == surface.param.method


def test_the_chart_centre_is_flat_zero_and_moves():
    s = height_field(jitter=0.3)
    np.testing.assert_allclose(s.point([0.0, 0.0]), s.chart_center, rtol=0, atol=1e-12)
    assert np.array_equal(s.chart_center, s.region.center)
    target = s.point([3.3, -2.1]) + [0.0, 0.0, 0.5]  # above the mesh
    moved = s.with_chart("auto", target)
    foot, _ = s.project(target)
    np.testing.assert_allclose(moved.chart_center, foot, rtol=0, atol=1e-12 * s.size)
    np.testing.assert_allclose(moved.point([0.0, 0.0]), foot, rtol=0, atol=1e-9 * s.size)
    # a translation of the flat coordinates: the same surface
    shift = s.inverse(foot)
    uv, _, _ = inside_faces(s, 50, 16)
    np.testing.assert_allclose(moved.point(uv - shift), s.point(uv), rtol=0,
                               atol=1e-9 * s.size)
    assert moved.to_dict()["chart_center"] == moved.chart_center.tolist()
    back = moved.with_chart("hand")  # no centre: the region's own
    np.testing.assert_allclose(back.point([0.0, 0.0]), s.region.center, rtol=0, atol=1e-12)
    with pytest.raises(ParameterError, match="unknown map 'lscm'"):
        s.with_chart("lscm")  # this surface offers no other map
    with pytest.raises(ParameterError, match="three finite numbers"):
        s.with_chart("auto", [0.0, np.nan, 1.0])


def test_maps_offer_the_parametrizations():
    s = height_field()
    assert [(m.name, m.kind) for m in s.maps()] == [("hand", "none")]
    parametrize = pytest.importorskip("meshmap.mesh.parametrize")
    offered = MeshSurface(s.region, s.param)
    options = {m.name: m.kind for m in offered.maps()}
    assert options["hand"] == "none"
    for name, kind in parametrize.METHODS.items():
        assert options[name] == kind
    name = next(iter(parametrize.METHODS))
    other = offered.with_chart(name)
    assert other.map_name == name and other.map_kind == parametrize.METHODS[name]
    np.testing.assert_allclose(other.point([0.0, 0.0]), s.region.center, rtol=0,
                               atol=1e-9 * s.size)


def test_document_and_label():
    s = mesh_surface(half_cylinder().xyz, half_cylinder().faces, half_cylinder().uv, 0,
                     method="arap", kind="isometric", radius=12.5,
                     source="/parts/half cylinder.stl", sha256="ab" * 32)
    doc = json.loads(json.dumps(s.to_dict()))
    assert doc == {"version": 1, "kind": "mesh", "file": "/parts/half cylinder.stl",
                   "sha256": "ab" * 32, "unit": 1.0,
                   "region": {"center": s.region.center.tolist(), "radius": 12.5},
                   "map": "arap", "map_kind": "isometric", "distortion": {"sigma_max": 1.0},
                   "chart_center": s.chart_center.tolist()}
    at = ", ".join(f"{c:.6g}" for c in s.region.center)
    assert s.label == (f"mesh half cylinder.stl (region of radius 12.5 around ({at}),"
                       f" {len(s.faces):,} triangles, arap)")
    assert height_field().label == ("a mesh made in memory (the whole mesh, 800 triangles,"
                                    " hand)")
    assert height_field().to_dict()["region"]["radius"] is None


# --- the pipeline ------------------------------------------------------------------------
@pytest.fixture(scope="module")
def cap():
    return sphere_cap()


def test_map_pattern_agrees_with_the_analytic_sphere(cap):
    mesh, sphere = cap
    # the mesh's chordal error: how far its chart is from the sphere's, measured densely
    uv, _, _ = inside_faces(mesh, 200_000, 17)
    chordal = float(np.max(np.linalg.norm(mesh.point(uv) - sphere.point(uv), axis=1)))
    assert 1e-5 * mesh.size < chordal < 1e-3 * mesh.size
    pattern = make_pattern("spiral", {"alpha": 1.5 / (2 * math.pi)})
    on_mesh = map_pattern(mesh, pattern, (0, 12 * math.pi), samples=400)
    exact = map_pattern(sphere, pattern, (0, 12 * math.pi), samples=400)
    # the same theta on both: within the chordal error
    np.testing.assert_allclose(on_mesh.points, sphere.point(on_mesh.uv), rtol=0, atol=chordal)
    # and as curves (samples at their own arc lengths): within it too, plus the sampling's
    from curve_distance import densify, to_dense_curve

    assert np.max(to_dense_curve(on_mesh.points, densify(exact.points))) <= 1.1 * chordal
    assert np.max(to_dense_curve(exact.points, densify(on_mesh.points))) <= 1.1 * chordal
    assert on_mesh.length_3d == pytest.approx(exact.length_3d, rel=3e-4)
    assert np.max(np.linalg.norm(on_mesh.normals - sphere.normal(on_mesh.uv), axis=1)) < 3e-3
    assert np.max(brute_distance(mesh, on_mesh.points)) <= 1e-9 * mesh.size
    with pytest.raises(ParameterError, match="leaves the domain of the stereographic-mesh"):
        map_pattern(mesh, pattern, (0, 40 * math.pi), samples=100)


def test_place_through_way_points_on_a_mesh(cap):
    mesh, _ = cap
    spiral = make_pattern("spiral", {"alpha": 0.2})
    K = np.array([[0.9, -0.2, 0.5], [0.3, 0.8, -0.4], [0.0, 0.0, 1.0]])
    thetas = np.array([3.0, 9.0, 15.0])
    waypoints = mesh.point(spiral(thetas) @ K[:2, :2].T + K[:2, 2])
    placed = place_quietly(spiral, mesh, waypoints=waypoints, theta_range=(0, 6 * math.pi))
    assert placed.verdict == "feasible"
    assert max(w["distance"] for w in placed.waypoints) <= 1e-9 * mesh.size


def test_spline_through_points_on_a_mesh(cap):
    mesh, _ = cap
    uv = np.array([[-6.0, -5.0], [-2.0, -1.0], [1.0, 0.5], [5.0, 4.0]])
    points = mesh.point(uv)
    path = fit_spline(mesh, points, samples=61)
    np.testing.assert_allclose(path.points[path.is_input], points, rtol=0,
                               atol=1e-9 * mesh.size)
    assert np.max(brute_distance(mesh, path.points)) <= 1e-9 * mesh.size


@pytest.mark.parametrize("name", list(WRITERS))
def test_every_writer_writes_a_path_on_a_mesh(cap, name, tmp_path):
    mesh, _ = cap
    path = map_pattern(mesh, make_pattern("rose", {"alpha": 8.0}), None, samples=60)
    writer = WRITERS[name]
    target = tmp_path / f"path{writer.suffixes[0]}"
    options = {"gcode": gcode_settings(origin=(110, 110, -15))}  # the cap's top is z = 20
    assert write_toolpath(path, [(writer, target)], options=options) == [str(target)]
    assert target.stat().st_size > 0
    if name == "json":
        doc = json.loads(target.read_text())
        assert doc["surface"]["kind"] == "mesh" and doc["surface"]["map"] == path.surface.map_name


def test_surface_patch_and_clearance_on_a_mesh():
    # a bowl z = r^2 / 4 as a mesh: its rim enters a long nozzle's cone, as on the smooth one
    uv, faces = disk_triangulation(9.0, 0.5)
    bowl = mesh_surface(np.column_stack([uv, (uv**2).sum(axis=1) / 4]), faces, uv, 0)
    path = map_pattern(bowl, make_pattern("spiral", {"alpha": 0.1}), (8 * math.pi, 10 * math.pi),
                       samples=60)
    patch = surface_patch(bowl, path.uv, resolution=60)
    assert np.max(brute_distance(bowl, patch.vertices)) <= 1e-9 * bowl.size
    assert np.all(bowl.contains(patch.uv)) and mesh_tolerance(patch) > 0
    found = check_clearance(path, 30, 20, resolution=60)
    assert not found.local.any() and found.intruded.all()
    assert check_clearance(path, 30, 0.5, resolution=60).violations == 0


# --- the pieces --------------------------------------------------------------------------
def test_locator_handles_degenerate_inputs():
    loc = FlatLocator([[0, 0], [1, 0], [0, 1], [1, 1]], [[0, 1, 2], [1, 3, 2]])
    where = loc.locate(np.array([[0.2, 0.2], [0.9, 0.9], [0.5, 0.5], [5.0, 5.0], [np.nan, 0]]))
    assert where.face[:2].tolist() == [0, 1] and where.inside.tolist() == [True, True, True,
                                                                          False, False]
    assert where.face[3] == 1 and where.face[4] == -1
    assert loc.locate(np.zeros((0, 2))).face.shape == (0,)


def test_a_vertex_on_no_triangle_and_a_collapsed_flat_triangle():
    """A vertex no triangle uses is not on the surface (support, size ignore it); a flat
    triangle collapsed to a segment holds no point (its Jacobian is infinite, never used)."""
    base = height_field(n=5)
    xyz = np.vstack([base.xyz, [[0.0, 0.0, 100.0]]])
    uv = np.vstack([base.uv, [[0.0, 0.0]]])
    s = mesh_surface(xyz, base.faces, uv, int(np.argmin(np.linalg.norm(base.uv, axis=1))))
    assert s.support([0.0, 0.0, 1.0])[0] == base.support([0.0, 0.0, 1.0])[0] < 10
    assert s.size == base.size
    flat = base.uv.copy()
    tri = base.faces[0]
    flat[tri[2]] = 0.5 * (flat[tri[0]] + flat[tri[1]])  # one flat triangle collapses
    folded = mesh_surface(base.xyz, base.faces, flat, 12)
    assert not np.all(np.isfinite(folded._jac[0]))
    uv, _, _ = inside_faces(folded, 200, 20)
    where = folded._locator.locate(uv)
    assert where.inside.all() and not np.any(where.face == 0)
    assert np.all(np.isfinite(folded.point(uv)))


def test_closest_point_refuses_an_unknown_backend():
    with pytest.raises(ValueError, match="backends: open3d, igl"):
        ClosestPoints(np.eye(3), [[0, 1, 2]], backend="bvh")


def test_the_benchmark_cases_are_correct():
    import bench_mesh_queries as bench

    pytest.importorskip("igl")

    results = bench.run(faces=2000, queries=3000, repeat=1, check=True)
    assert {r["what"] for r in results} >= {"locate", "evaluate", "closest open3d",
                                            "closest igl"}
    assert all(r["checked"] for r in results)
