"""Meshes of known surfaces, made in the tests, with their exact flat maps where they have one.

Every mesh is wound so that face normals point outwards (away from the axis, the sphere's
centre, or up for a height field). The grids' quads of a half cylinder and of a cone are
planar, so those meshes are exactly developable: besides the smooth surface's unrolling, each
has an exact isometric unrolling of its own (chords in place of arcs), given here.
"""

from __future__ import annotations

import math

import numpy as np

from meshmap.mesh.data import Mesh, Region


def grid_faces(nu: int, nv: int) -> np.ndarray:
    """Two triangles per cell of an ``nu x nv`` grid of vertices ``i * nv + j``,
    counter-clockwise in the (i, j) plane."""
    i, j = np.meshgrid(np.arange(nu - 1), np.arange(nv - 1), indexing="ij")
    k = (i * nv + j).ravel()
    return np.concatenate([np.stack([k, k + nv, k + nv + 1], 1),
                           np.stack([k, k + nv + 1, k + 1], 1)]).astype(np.int64)


def half_cylinder(n_theta: int = 31, n_z: int = 21, radius: float = 1.0, length: float = 3.0,
                  noise: float = 0.0, seed: int = 0):
    """A half cylinder ``theta in [0, pi]``, ``z in [0, length]`` on a grid.

    Returns vertices, faces, the mesh's own isometric unrolling (``u = i * chord``, ``v = z``;
    only for ``noise = 0``) and the smooth surface's unrolling (``u = R theta``, ``v = z``).
    ``noise`` multiplies each vertex's radius by ``1 + noise * N(0, 1)``.
    """
    theta = np.linspace(0.0, math.pi, n_theta)
    z = np.linspace(0.0, length, n_z)
    t, zz = np.meshgrid(theta, z, indexing="ij")
    r = radius * (1 + noise * np.random.default_rng(seed).standard_normal(t.shape))
    vertices = np.stack([(r * np.cos(t)).ravel(), (r * np.sin(t)).ravel(), zz.ravel()], 1)
    chord = 2 * radius * math.sin(0.5 * math.pi / (n_theta - 1))
    i = np.repeat(np.arange(n_theta), n_z)
    mesh_flat = np.stack([i * chord, zz.ravel()], 1)
    smooth_flat = np.stack([radius * t.ravel(), zz.ravel()], 1)
    return vertices, grid_faces(n_theta, n_z), mesh_flat, smooth_flat


def cone_patch(n_phi: int = 31, n_s: int = 21, half_angle: float = math.radians(30),
               slant: tuple[float, float] = (1.0, 3.0), span: float = math.pi):
    """A patch of the cone with apex at the origin, axis +z and ``half_angle``: slant distance
    ``s in slant``, azimuth ``phi in [0, span]``, vertices on rulings and circles.

    Returns vertices, faces, the mesh's own isometric unrolling (polar, radius ``s``, angle
    ``i psi`` with ``sin(psi / 2) = sin(half_angle) sin(dphi / 2)``) and the smooth cone's
    (angle ``phi sin(half_angle)``); both counter-clockwise like the faces.
    """
    phi = np.linspace(0.0, span, n_phi)
    s = np.linspace(*slant, n_s)
    pp, ss = np.meshgrid(phi, s, indexing="ij")
    sa, ca = math.sin(half_angle), math.cos(half_angle)
    vertices = np.stack([(ss * sa * np.cos(pp)).ravel(), (ss * sa * np.sin(pp)).ravel(),
                         (ss * ca).ravel()], 1)
    psi = 2 * math.asin(sa * math.sin(0.5 * span / (n_phi - 1)))
    i = np.repeat(np.arange(n_phi), n_s)
    # the flat angle runs clockwise so that the faces stay counter-clockwise
    mesh_angle = -i * psi
    smooth_angle = -pp.ravel() * sa
    polar = lambda a: np.stack([ss.ravel() * np.cos(a), ss.ravel() * np.sin(a)], 1)
    return vertices, grid_faces(n_phi, n_s), polar(mesh_angle), polar(smooth_angle)


def disk_points(n_rings: int) -> np.ndarray:
    """Points of the unit disk: the centre, then ring ``k`` with ``6 k`` points."""
    pts = [np.zeros((1, 2))]
    for k in range(1, n_rings + 1):
        a = np.arange(6 * k) * 2 * math.pi / (6 * k)
        pts.append(k / n_rings * np.stack([np.cos(a), np.sin(a)], 1))
    return np.concatenate(pts)


def disk_faces(flat: np.ndarray) -> np.ndarray:
    """Delaunay triangles of flat points, counter-clockwise."""
    from scipy.spatial import Delaunay

    faces = Delaunay(flat).simplices.astype(np.int64)
    a, b, c = (flat[faces[:, k]] for k in range(3))
    cw = (b - a)[:, 0] * (c - a)[:, 1] - (b - a)[:, 1] * (c - a)[:, 0] < 0
    faces[cw] = faces[cw][:, [0, 2, 1]]
    return faces


def sphere_cap(n_rings: int, half_angle: float = math.radians(60), radius: float = 38.1):
    """A cap of the sphere of ``radius`` about +z, ``theta <= half_angle``.

    Vertices are the rings of :func:`disk_points` at ``theta = r * half_angle`` (the pole is
    vertex 0). Returns vertices, faces, and each vertex's polar angle ``theta`` and azimuth.
    """
    flat = disk_points(n_rings)
    faces = disk_faces(flat)
    theta = np.hypot(flat[:, 0], flat[:, 1]) * half_angle
    azimuth = np.arctan2(flat[:, 1], flat[:, 0])
    vertices = radius * np.stack([np.sin(theta) * np.cos(azimuth),
                                  np.sin(theta) * np.sin(azimuth), np.cos(theta)], 1)
    return vertices, faces, theta, azimuth


def stereographic(theta: np.ndarray, azimuth: np.ndarray, radius: float) -> np.ndarray:
    """The stereographic map of the sphere from the pole opposite the cap's centre."""
    rho = 2 * radius * np.tan(0.5 * theta)
    return np.stack([rho * np.cos(azimuth), rho * np.sin(azimuth)], 1)


def height_field(n: int = 41, amplitude: float = 0.05, half_width: float = 1.0):
    """``z = amplitude sin(2 x) cos(3 y)`` over ``[-half_width, half_width]^2`` on an
    ``n x n`` grid. Returns vertices and faces."""
    x = np.linspace(-half_width, half_width, n)
    xx, yy = np.meshgrid(x, x, indexing="ij")
    zz = amplitude * np.sin(2 * xx) * np.cos(3 * yy)
    return np.stack([xx.ravel(), yy.ravel(), zz.ravel()], 1), grid_faces(n, n)


def torus(n_major: int = 24, n_minor: int = 12, major: float = 3.0, minor: float = 1.0):
    """A closed torus on a periodic grid. Returns vertices and faces."""
    a = np.arange(n_major) * 2 * math.pi / n_major
    b = np.arange(n_minor) * 2 * math.pi / n_minor
    aa, bb = np.meshgrid(a, b, indexing="ij")
    r = major + minor * np.cos(bb)
    vertices = np.stack([(r * np.cos(aa)).ravel(), (r * np.sin(aa)).ravel(),
                         (minor * np.sin(bb)).ravel()], 1)
    i, j = np.meshgrid(np.arange(n_major), np.arange(n_minor), indexing="ij")
    k = lambda di, dj: ((i + di) % n_major * n_minor + (j + dj) % n_minor).ravel()
    faces = np.concatenate([np.stack([k(0, 0), k(1, 0), k(1, 1)], 1),
                            np.stack([k(0, 0), k(1, 1), k(0, 1)], 1)]).astype(np.int64)
    return vertices, faces


def region_of(vertices, faces, near=None, bary=(0.2, 0.3, 0.5), center_face=None) -> Region:
    """The whole mesh as a region, centred inside the face whose centroid is nearest to
    ``near`` (the vertices' centroid by default), at barycentrics ``bary``."""
    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
    if center_face is None:
        target = vertices.mean(axis=0) if near is None else np.asarray(near, dtype=np.float64)
        centroids = vertices[faces].mean(axis=1)
        center_face = int(np.argmin(np.linalg.norm(centroids - target, axis=1)))
    bary = np.asarray(bary, dtype=np.float64)
    center = bary @ vertices[faces[center_face]]
    return Region(Mesh(vertices, faces), np.arange(len(vertices)), faces, center,
                  int(center_face), bary)


def procrustes(moving: np.ndarray, fixed: np.ndarray) -> np.ndarray:
    """``moving`` after the rotation and translation (no scale, no reflection) that bring it
    nearest to ``fixed`` in the least-squares sense."""
    a = moving - moving.mean(axis=0)
    b = fixed - fixed.mean(axis=0)
    u, _, vt = np.linalg.svd(a.T @ b)
    d = np.sign(np.linalg.det(u @ vt))
    rot = u @ np.diag([1.0, d]) @ vt
    return a @ rot + fixed.mean(axis=0)


def similarity_fit(moving: np.ndarray, fixed: np.ndarray) -> np.ndarray:
    """Distances from ``fixed`` of ``moving`` after its best similarity (rotation, scale,
    translation; least squares, as complex numbers ``w = a z + b``)."""
    z = moving[:, 0] + 1j * moving[:, 1]
    w = fixed[:, 0] + 1j * fixed[:, 1]
    design = np.stack([z, np.ones_like(z)], 1)
    coef = np.linalg.lstsq(design, w, rcond=None)[0]
    return np.abs(design @ coef - w)


def edge_lengths(points: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Length of every edge of every face (edges inside counted twice)."""
    e = faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
    return np.linalg.norm(points[e[:, 0]] - points[e[:, 1]], axis=1)
