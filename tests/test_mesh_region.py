"""The region of a mesh to flatten (:mod:`meshmap.mesh.region`) and geodesic distances
(:mod:`meshmap.mesh.geodesic`), checked against analytic geodesics and libigl's topology."""

from __future__ import annotations

import math
import re

import igl
import numpy as np
import pytest
import trimesh

from meshmap.errors import ParameterError
from meshmap.mesh import region as region_module
from meshmap.mesh.geodesic import geodesic_distance, longest_edge
from meshmap.mesh.region import CLOSED, TUBE, select_region
from meshmap.mesh.repair import make_mesh

R = 50.0


@pytest.fixture(scope="module")
def sphere():
    s = trimesh.creation.icosphere(6, radius=R)  # 81,920 faces, edges about 0.9
    return make_mesh(s.vertices, s.faces, source="sphere")


def square(n: int = 40, half: float = 20.0, bump: float = 0.0, shift=(0.0, 0.0, 0.0)):
    """A square grid of n x n cells over [-half, half]^2, heights ``bump * sin sin``."""
    t = np.linspace(-half, half, n + 1)
    u, v = np.meshgrid(t, t, indexing="ij")
    z = bump * np.sin(u / half * np.pi) * np.sin(v / half * np.pi)
    vertices = np.stack([u.ravel(), v.ravel(), z.ravel()], 1) + shift
    k = np.arange(n * (n + 1)).reshape(n, n + 1)[:, :n].ravel()
    faces = np.concatenate([np.stack([k, k + n + 1, k + n + 2], 1),
                            np.stack([k, k + n + 2, k + 1], 1)])
    return vertices, faces


def is_disk(region) -> bool:
    """One part, one boundary loop, Euler characteristic 1: by libigl, not by meshmap."""
    faces = region.faces
    return (igl.euler_characteristic(faces) == 1 and len(igl.boundary_loop_all(faces)) == 1
            and len(np.unique(faces)) == len(region.vertices))


def on_sphere_geodesic(points: np.ndarray, centre: np.ndarray) -> np.ndarray:
    """Exact geodesic distances on the sphere of radius R from the radial projection of
    ``centre`` to the radial projections of ``points``."""
    c = centre / np.linalg.norm(centre)
    p = points / np.linalg.norm(points, axis=1, keepdims=True)
    return R * np.arccos(np.clip(p @ c, -1.0, 1.0))


# --------------------------------------------------------------------------------------------
# geodesic disks
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("radius", [12.0, 30.0, 70.0])
def test_disk_on_a_sphere_matches_the_analytic_geodesic_radius(sphere, radius):
    h = longest_edge(sphere.vertices, sphere.faces)
    centre = np.array([10.0, -20.0, 60.0])
    region = select_region(sphere, centre, radius)
    assert region.radius == radius
    # the centre is the closest point of the mesh (libigl's), on its face
    _, face, foot = igl.point_mesh_squared_distance(centre[None], sphere.vertices, sphere.faces)
    np.testing.assert_allclose(region.center, foot[0], atol=1e-9 * R)
    corners = region.points[region.faces[region.center_face]]
    np.testing.assert_array_equal(corners, sphere.vertices[sphere.faces[face[0]]])
    np.testing.assert_allclose(region.center_bary @ corners, region.center, atol=1e-12)
    assert np.all(region.center_bary >= 0) and math.isclose(region.center_bary.sum(), 1.0)
    assert R - h ** 2 / R < np.linalg.norm(region.center) <= R + 1e-9
    # every vertex kept is within the radius (to mesh resolution: fast marching is within an
    # edge of the exact distance), every vertex well inside it is kept
    g = on_sphere_geodesic(sphere.vertices, region.center)
    assert g[region.vertices].max() <= radius + h
    inside = np.flatnonzero(g <= radius - 2 * h)
    assert np.isin(inside, region.vertices).all()
    assert is_disk(region)
    assert region.notes[0].startswith("centre (10, -20, 60) projected onto the mesh at (")


def test_region_faces_are_the_meshes(sphere):
    region = select_region(sphere, [0, 0, R], 10.0)
    assert np.all(np.diff(region.vertices) > 0)
    world = region.points[region.faces]
    mesh_faces = sphere.vertices[sphere.faces]
    key = {tuple(np.round(t.ravel(), 9)) for t in mesh_faces}
    assert all(tuple(np.round(t.ravel(), 9)) in key for t in world)  # same winding too


def test_geodesic_distance_on_a_sphere(sphere):
    h = longest_edge(sphere.vertices, sphere.faces)
    source = sphere.vertices[123] * 1.2  # a point off the mesh: projected first
    d = geodesic_distance(sphere, source)
    g = on_sphere_geodesic(sphere.vertices, sphere.vertices[123])
    assert d.shape == (len(sphere.vertices),)
    assert np.abs(d - g).max() < h
    region = select_region(sphere, source, 25.0)
    dr = geodesic_distance(region, source)
    assert dr.shape == (len(region.vertices),)
    assert np.abs(dr - g[region.vertices]).max() < h


def test_a_larger_radius_reuses_the_distances_and_agrees(sphere):
    centre = [0.0, R, 0.0]
    small = select_region(sphere, centre, 20.0)
    grown = select_region(sphere, centre, 24.0)
    fresh = select_region(make_mesh(sphere.vertices, sphere.faces), centre, 24.0)
    assert len(small.faces) < len(grown.faces)
    np.testing.assert_array_equal(grown.vertices, fresh.vertices)
    np.testing.assert_array_equal(grown.faces, fresh.faces)
    much = select_region(sphere, centre, 40.0)  # beyond the ball of the first call
    g = on_sphere_geodesic(sphere.vertices[much.vertices], much.center)
    assert g.max() <= 40.0 + longest_edge(sphere.vertices, sphere.faces)


def test_radius_covering_a_closed_surface(sphere):
    with pytest.raises(ParameterError) as err:
        select_region(sphere, [0, 0, R], 200.0)
    msg = str(err.value)
    assert msg.startswith("the region of radius 200 around (")
    hint = float(re.search(r"it is a disk up to ([0-9.]+)\)$", msg).group(1))
    assert "covers the whole closed surface; use a smaller --radius" in msg
    assert hint < math.pi * R
    assert is_disk(select_region(sphere, [0, 0, R], hint))


def test_region_with_a_hole():
    v, f = square(60, 30.0)
    centres = v[f].mean(axis=1)
    plate = make_mesh(v, f[np.hypot(centres[:, 0] - 8, centres[:, 1]) > 5], source="plate")
    assert is_disk(select_region(plate, [-10, 0, 0], 10.0))
    with pytest.raises(ParameterError) as err:
        select_region(plate, [-10, 0, 0], 32.0)
    msg = str(err.value)
    assert msg.startswith("the region of radius 32 around (-10, 0, 0) has 1 hole; use a"
                          " smaller --radius (it is a disk up to ")
    hint = float(re.search(r"up to ([0-9.]+)\)$", msg).group(1))
    assert 13 <= hint < 32  # the hole's edge is 13 from the centre
    assert is_disk(select_region(plate, [-10, 0, 0], hint))


def test_region_with_a_handle():
    t = trimesh.creation.torus(30, 10, major_sections=96, minor_sections=48)
    torus = make_mesh(t.vertices, t.faces, source="torus")
    start = [40.0, 0.0, 0.0]
    far = geodesic_distance(torus, start).max()
    with pytest.raises(ParameterError, match=r"has 1 handle; use a smaller --radius"):
        select_region(torus, start, 0.9 * far)
    with pytest.raises(ParameterError, match="has 1 hole; use a smaller --radius"):
        select_region(torus, start, 40.0)  # a band around the tube


def test_boundary_touching_itself_is_trimmed():
    # a ring of cells around a 2 x 2 block, one corner cell missing: its two ends meet at
    # one vertex
    v, f = square(4, 2.0)
    mesh = make_mesh(v, f)
    d = np.zeros(len(v))
    d[[0, 12]] = np.inf  # the grid's corner (0, 0) and its middle vertex
    face = int(np.flatnonzero((f == 20).any(axis=1))[0])  # a face of the far corner
    candidates = np.arange(len(f))
    faces, trimmed, loops, euler, pinches = region_module._disk(mesh, candidates, d, face, 1.0)
    assert trimmed > 0 and pinches == 0 and (loops, euler) == (1, 1)
    local = np.unique(mesh.faces[faces], return_inverse=True)[1].reshape(-1, 3)
    assert igl.euler_characteristic(local) == 1 and len(igl.boundary_loop_all(local)) == 1
    # 24 faces avoid both vertices; the two that meet only at vertex (1, 1) are trimmed
    assert (faces == face).any() and len(faces) == 22 and trimmed == 2


# --------------------------------------------------------------------------------------------
# the whole mesh
# --------------------------------------------------------------------------------------------


def test_a_disk_mesh_is_taken_whole_about_its_geodesic_centre():
    v, f = square(40, 20.0, bump=3.0)
    mesh = make_mesh(v, f)
    region = select_region(mesh)
    assert region.radius is None and len(region.faces) == len(f)
    np.testing.assert_array_equal(region.vertices, np.arange(len(v)))
    # symmetric: the centre is the middle vertex
    np.testing.assert_allclose(region.center, [0, 0, 0], atol=1e-12)
    assert region.notes[0].startswith("centre: the mesh's geodesic centre, the vertex at (0,")
    assert is_disk(region)
    given = select_region(mesh, [5.0, 5.0, 10.0])
    assert len(given.faces) == len(f) and given.center[2] < 10


def test_hemisphere_centre_is_its_pole():
    s = trimesh.creation.icosphere(4, radius=R)
    keep = s.vertices[s.faces].mean(axis=1)[:, 2] > 0
    cap = make_mesh(s.vertices, s.faces[keep])
    region = select_region(cap)
    np.testing.assert_allclose(region.center, [0, 0, R], atol=1e-9)
    assert is_disk(region)


def test_closed_and_tube_without_radius(sphere):
    with pytest.raises(ParameterError, match=re.escape(CLOSED)):
        select_region(sphere)
    theta = np.linspace(0, 2 * np.pi, 33)[:-1]
    z = np.linspace(0, 30, 11)
    tt, zz = np.meshgrid(theta, z, indexing="ij")
    v = np.stack([10 * np.cos(tt).ravel(), 10 * np.sin(tt).ravel(), zz.ravel()], 1)
    i, j = np.meshgrid(np.arange(32), np.arange(10), indexing="ij")
    a, b = i * 11 + j, ((i + 1) % 32) * 11 + j
    faces = np.concatenate([np.stack([a, b, b + 1], -1).reshape(-1, 3),
                            np.stack([a, b + 1, a + 1], -1).reshape(-1, 3)])
    tube = make_mesh(v, faces)
    with pytest.raises(ParameterError, match=re.escape(TUBE)):
        select_region(tube)
    assert is_disk(select_region(tube, [10, 0, 15], 8.0))


def test_several_parts():
    v1, f1 = square(20, 10.0)
    v2, f2 = square(10, 3.0, shift=(50.0, 0.0, 0.0))
    mesh = make_mesh(np.vstack([v1, v2]), np.vstack([f1, f2 + len(v1)]))
    region = select_region(mesh)
    assert len(region.faces) == len(f1)
    assert region.notes[0] == ("kept the largest of 2 parts (area 400); left out 1 other part"
                               " (area 36)")
    small = select_region(mesh, [50.0, 1.0, 0.0])
    assert len(small.faces) == len(f2) and np.all(small.points[:, 0] >= 47)
    assert "kept the part holding the centre; left out 1 other part" in small.notes
    on_small = select_region(mesh, [50.0, 0.0, 0.0], 2.0)
    assert np.all(on_small.points[:, 0] >= 47)


# --------------------------------------------------------------------------------------------
# bad values
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("radius", [0, -3.0, math.nan, math.inf, True, "5"])
def test_bad_radius(sphere, radius):
    with pytest.raises(ParameterError, match="radius must be a finite number > 0"):
        select_region(sphere, [0, 0, R], radius)


@pytest.mark.parametrize("center", [[1, 2], [0, 0, math.nan], "middle"])
def test_bad_center(sphere, center):
    with pytest.raises(ParameterError, match="center must be three finite numbers"):
        select_region(sphere, center, 5.0)


def test_radius_below_the_faces(sphere):
    with pytest.raises(ParameterError, match=r"the radius 0.01 is smaller than the mesh's"
                                             r" faces at \("):
        select_region(sphere, sphere.vertices[0] + [0.3, 0.2, 0], 0.01)


# --------------------------------------------------------------------------------------------
# obtuse triangles
# --------------------------------------------------------------------------------------------


def sphere_patch(n: int):
    """A grid of n x n cells on a cube face, projected onto the sphere of radius R; every
    cell cut along the same diagonal, so half of them along the long one (obtuse)."""
    t = np.linspace(-0.6, 0.6, n + 1)
    u, w = np.meshgrid(t, t, indexing="ij")
    p = np.stack([u.ravel(), w.ravel(), np.ones(u.size)], 1)
    vertices = R * p / np.linalg.norm(p, axis=1, keepdims=True)
    k = np.arange(n * (n + 1)).reshape(n, n + 1)[:, :n].ravel()
    faces = np.concatenate([np.stack([k, k + n + 1, k + n + 2], 1),
                            np.stack([k, k + n + 2, k + 1], 1)])
    return vertices, faces


def test_geodesic_distance_across_obtuse_triangles():
    v, f = sphere_patch(56)
    mesh = make_mesh(v, f)
    src = int(np.argmin(np.linalg.norm(v - [0, 0, R], axis=1)))
    edge = np.mean(np.linalg.norm(v[f[:, 0]] - v[f[:, 1]], axis=1))
    d = geodesic_distance(mesh, v[src])
    assert np.abs(d - on_sphere_geodesic(v, v[src])).max() < 0.5 * edge


def test_delaunay_flips_leave_no_edge_facing_more_than_180_degrees():
    from meshmap.mesh.topology import delaunay_flips, edges

    v, f = sphere_patch(20)
    flipped, count = delaunay_flips(v, f)
    assert count == 200  # half the cells
    assert make_mesh(v, flipped).repairs == ()  # consistent winding, nothing degenerate
    assert igl.euler_characteristic(flipped) == 1
    e = edges(flipped, len(v))
    tri = v[flipped]

    def opposite_angle(half):
        face, k = np.divmod(half, 3)
        at, p, q = tri[face, (k + 2) % 3], tri[face, k], tri[face, (k + 1) % 3]
        x, y = p - at, q - at
        return np.arccos(np.einsum("ij,ij->i", x, y) / np.linalg.norm(x, axis=1)
                         / np.linalg.norm(y, axis=1))

    total = opposite_angle(e.pairs[:, 0]) + opposite_angle(e.pairs[:, 1])
    assert total.max() <= np.pi + 1e-9
