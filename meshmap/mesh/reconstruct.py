"""A mesh from a point cloud (``--reconstruct poisson|ball-pivoting``), with Open3D.

1. **Spacing**: the mean distance from a point to its nearest neighbour, the length every
   choice below is measured in.
2. **Normals** from the :data:`KNN` nearest points (a plane fitted to them, Open3D), then
   oriented: along the outward normal of a fitted quadric (:func:`meshmap.fitting.fit`) at
   each point's foot on it, when one fits (its residuals within :data:`FIT_NOISE` times the
   scan's noise, at least :data:`FIT_INLIERS` of the points its inliers, and
   :data:`FIT_AGREE` of the normals within :data:`FIT_ANGLE` degrees of its normal line);
   else by Open3D's tangent-plane propagation (``orient_normals_consistent_tangent_plane``),
   turned so that on the whole they point away from the cloud's centroid.
3. **Poisson** (screened Poisson reconstruction, Open3D): octree depth chosen so a cell is
   about a spacing (from 5 to 10), run on one thread (its threads make it non-deterministic);
   then trimmed to the scan: vertices farther than :data:`TRIM_SPACINGS` spacings from the
   nearest point, and vertices whose density is more than :data:`DENSITY_DROP` below the
   median density of the vertices next to the points, are dropped with their faces (no
   balloon beyond the data), then parts of less than :data:`MIN_PART` of the area.
   **Ball pivoting** (Open3D): balls of :data:`BALL_RADII` spacings; its vertices are the
   points themselves, so nothing needs trimming; faces are turned to agree with the point
   normals, and faces folded over a neighbour (an edge that both run through the same way:
   they overlap) are dropped, the smaller of each pair; after the repairs, holes of at most
   :data:`HOLE_EDGES` edges (where no ball found three points) are closed, each by a fan of
   faces about a new vertex at the mean of its vertices
   (:func:`meshmap.mesh.cleanup.fill_small_holes`).
4. Faces on edges of three or more faces are dropped (a reconstruction may leave a few), then
   the repairs of :mod:`meshmap.mesh.repair`. Every choice is a line of ``Mesh.repairs``.

Open3D's random generator is seeded, and Poisson runs single-threaded: the same points give
the same mesh.
"""

from __future__ import annotations

import dataclasses
import math
import os
import warnings

import numpy as np
from numpy.typing import ArrayLike

from meshmap.errors import InputError, MeshmapError, ParameterError
from meshmap.limits import MAX_RECONSTRUCT_POINTS, RECONSTRUCT_POINT_BYTES, human_bytes
from meshmap.mesh import cleanup, topology
from meshmap.mesh.data import Array, Index, Mesh
from meshmap.mesh.repair import check_unit, make_mesh, plural

METHODS = ("poisson", "ball-pivoting")
#: Fewest points reconstructed.
MIN_POINTS = 20
#: Neighbours a normal is estimated from.
KNN = 20
#: A quadric orients the normals when this fraction of the points are its inliers and this
#: fraction of the normals lie within FIT_ANGLE degrees of its normal line.
FIT_INLIERS = 0.9
FIT_AGREE = 0.9
FIT_ANGLE = 30.0
#: ... and its residuals (rms) are at most this many times the scan's noise (the scatter of
#: the nearest points about their own plane, :func:`local_noise`, on NOISE_SAMPLE points).
FIT_NOISE = 3.0
NOISE_SAMPLE = 20000
#: Poisson: vertices farther than this many spacings from the nearest point are dropped, and
#: so are those whose density is below the median density near the points by more than this.
TRIM_SPACINGS = 4.0
DENSITY_DROP = 1.0
#: Parts of a trimmed reconstruction below this fraction of its area are dropped.
MIN_PART = 0.01
#: Ball pivoting: ball radii, in spacings; holes of at most HOLE_EDGES edges are filled.
BALL_RADII = (2.0, 3.0, 5.0)
HOLE_EDGES = 8
#: Poisson octree depths allowed.
DEPTHS = (5, 10)
#: Poisson's bounding cube over the points' (Open3D's default).
POISSON_SCALE = 1.1


def reconstruct(points: ArrayLike, method: str, *, source: str) -> Mesh:
    """Mesh a point cloud (module doc): normals estimated and oriented, surface trimmed.

    Parameters
    ----------
    points : (n, 3) array_like
        The scan, finite.
    method : {"poisson", "ball-pivoting"}
        Screened Poisson reconstruction (a watertight fit, trimmed to the data: smooths the
        noise) or ball pivoting (triangles through the points themselves: keeps every point,
        noise included, and leaves holes where the points are sparse).
    source : str
        Where the points came from (stored in the mesh, named in messages).

    Returns
    -------
    Mesh
        ``repairs`` lists the choices (spacing, normals, depth, trimming) and the repairs.

    Raises
    ------
    ParameterError
        An unknown method.
    InputError
        Too few or too many points, non-finite points, or a reconstruction with no faces.
    """
    if method not in METHODS:
        raise ParameterError(f"unknown reconstruction {method!r}; choose one of"
                             f" {', '.join(METHODS)}")
    p = np.ascontiguousarray(points, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 3:
        raise InputError(f"{source}: points must be (n, 3), got shape {p.shape}")
    if not np.isfinite(p).all():
        raise InputError(f"{source} has points with NaN or infinite coordinates")
    if len(p) < MIN_POINTS:
        raise InputError(f"{source} has {len(p):,} points; a reconstruction needs at least"
                         f" {MIN_POINTS}")
    if len(p) > MAX_RECONSTRUCT_POINTS:
        raise InputError(
            f"{source} has {len(p):,} points, over the limit of {MAX_RECONSTRUCT_POINTS:,} for"
            f" a reconstruction (it would take about"
            f" {human_bytes(len(p) * RECONSTRUCT_POINT_BYTES)} of memory)")
    from meshmap._open3d import open3d

    o3d = open3d()
    o3d.utility.random.seed(0)
    with o3d.utility.VerbosityContextManager(o3d.utility.VerbosityLevel.Error):
        return _reconstruct(o3d, p, method, source)


def _reconstruct(o3d: object, p: Array, method: str, source: str) -> Mesh:
    from scipy.spatial import cKDTree

    lines = []
    unique = np.sort(np.unique(p, axis=0, return_index=True)[1])
    if len(unique) < len(p):
        lines.append(f"dropped {plural(len(p) - len(unique), 'repeated point')}")
        p = p[unique]
    if len(p) < MIN_POINTS:
        raise InputError(f"{source} has {plural(len(p), 'different point')}; a reconstruction"
                         f" needs at least {MIN_POINTS}")
    tree = cKDTree(p)
    spacing = float(tree.query(p, k=2)[0][:, 1].mean())
    lines.append(f"{len(p):,} points, {spacing:.4g} apart on average")
    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(p))
    cloud.estimate_normals(o3d.geometry.KDTreeSearchParamKNN(KNN))
    normals, how = _oriented_normals(cloud, p, tree)
    cloud.normals = o3d.utility.Vector3dVector(normals)
    lines.append(how)
    if method == "poisson":
        vertices, faces, more = _poisson(o3d, cloud, p, tree, spacing)
    else:
        vertices, faces, more = _ball_pivoting(o3d, cloud, normals, spacing)
    lines += more
    faces, dropped = cleanup.without_non_manifold(faces, len(vertices))
    if dropped:
        lines.append(f"dropped {plural(dropped, 'face')} on edges of three or more faces")
    if not len(faces):
        raise InputError(f"{source}: the {method} reconstruction has no faces")
    mesh = make_mesh(vertices, faces, source=source, label=source, repairs=tuple(lines))
    if method == "poisson":
        return mesh
    vertices, faces, filled = cleanup.fill_small_holes(mesh.vertices, mesh.faces, HOLE_EDGES)
    if not filled:
        return mesh
    line = (f"filled {plural(filled, 'hole')} of at most {HOLE_EDGES} edges (where no ball"
            " found three points), each by a fan about a new vertex at its middle")
    return make_mesh(vertices, faces, source=source, label=source,
                     repairs=(*mesh.repairs, line), merge=False)


def read_scan(path: str | os.PathLike[str], method: str, unit: float = 1.0) -> Mesh:
    """Read a point cloud (any format :func:`meshmap.fitting.readers.load_points` reads) and
    mesh it with :func:`reconstruct`; ``unit`` scales the points first."""
    from meshmap.fitting.readers import load_points
    from meshmap.mesh.io import file_sha256

    unit = check_unit(unit)
    if method not in METHODS:
        raise ParameterError(f"unknown reconstruction {method!r}; choose one of"
                             f" {', '.join(METHODS)}")
    points = load_points(path, min_points=0) * unit
    mesh = reconstruct(points, method, source=f"scan {str(os.fspath(path))!r}")
    return dataclasses.replace(mesh, source=str(os.fspath(path)), sha256=file_sha256(path),
                               unit=unit)


def _oriented_normals(cloud: object, p: Array, tree: object) -> tuple[Array, str]:
    """The estimated normals, oriented (module doc, step 2), and how."""
    normals = np.asarray(cloud.normals).copy()  # type: ignore[attr-defined]
    fitted = _fitted_normals(p)
    if fitted is not None:
        g, fit = fitted
        dots = np.einsum("ij,ij->i", normals, g)
        agree = float(np.mean(np.abs(dots) >= math.cos(math.radians(FIT_ANGLE))))
        inliers = fit.inlier_count / len(p)
        noise = local_noise(p, tree)
        if inliers >= FIT_INLIERS and agree >= FIT_AGREE and fit.rms <= FIT_NOISE * noise:
            normals[dots < 0] *= -1
            params = ", ".join(f"{k} = {v:.4g}" for k, v in fit.params.items())
            return normals, (f"normals from the {KNN} nearest points, oriented along the fitted"
                             f" {fit.family}'s outward normal ({params}, rms {fit.rms:.3g}, the"
                             f" scan's noise {noise:.3g}; {100 * agree:.1f}% of the normals"
                             f" within {FIT_ANGLE:g} degrees of it)")
        why = (f"the best quadric, a {fit.family}, is {fit.rms:.3g} from the points (rms),"
               f" {fit.rms / noise:.3g} times the scan's noise {noise:.3g}; it keeps"
               f" {100 * inliers:.0f}% of the points and {100 * agree:.0f}% of the normals")
    else:
        why = "no quadric could be fitted"
    cloud.orient_normals_consistent_tangent_plane(KNN)  # type: ignore[attr-defined]
    normals = np.asarray(cloud.normals).copy()  # type: ignore[attr-defined]
    if np.einsum("ij,ij->", normals, p - p.mean(axis=0)) < 0:
        normals = -normals
    return normals, (f"normals from the {KNN} nearest points, oriented by tangent-plane"
                     f" propagation (Open3D), away from the centroid on the whole ({why})")


def local_noise(p: Array, tree: object, sample: int = NOISE_SAMPLE) -> float:
    """The scan's noise: the median RMS distance of a point's :data:`KNN` nearest points to
    their own best plane, over at most ``sample`` points (a seeded choice)."""
    pick = p if len(p) <= sample else p[np.random.default_rng(0).choice(len(p), sample,
                                                                        replace=False)]
    near = p[tree.query(pick, k=min(KNN, len(p)))[1]]  # type: ignore[attr-defined]
    near = near - near.mean(axis=1, keepdims=True)
    least = np.linalg.eigvalsh(np.einsum("nki,nkj->nij", near, near) / near.shape[1])[:, 0]
    return float(np.sqrt(np.median(np.maximum(least, 0.0))))


def _fitted_normals(p: Array) -> tuple[Array, object] | None:
    """Outward normals of the best quadric at the points' feet, and the fit; None if none."""
    from meshmap.fitting import fit

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            result = fit(p)
        foot, _ = result.surface.project(p)
        g = result.surface.implicit_gradient(foot)
    except (MeshmapError, ValueError, np.linalg.LinAlgError):
        return None
    norm = np.linalg.norm(g, axis=1, keepdims=True)
    if not np.isfinite(g).all() or not (norm > 0).all():
        return None
    return g / norm, result


def _poisson(o3d: object, cloud: object, p: Array, tree: object,
             spacing: float) -> tuple[Array, Index, list[str]]:
    extent = float(np.ptp(p, axis=0).max())
    depth = int(np.clip(round(math.log2(POISSON_SCALE * extent / spacing)), *DEPTHS))
    mesh, density = o3d.geometry.TriangleMesh.create_from_point_cloud_poisson(  # type: ignore
        cloud, depth=depth, scale=POISSON_SCALE, n_threads=1)
    vertices = np.asarray(mesh.vertices, dtype=np.float64)
    faces = np.asarray(mesh.triangles, dtype=np.int64)
    density = np.asarray(density)
    cell = POISSON_SCALE * extent / 2 ** depth
    lines = [f"Poisson reconstruction, octree depth {depth} (cells of {cell:.3g}), one thread"]
    gap = tree.query(vertices)[0]  # type: ignore[attr-defined]
    near = gap <= spacing
    floor = (np.median(density[near]) if near.any() else np.median(density)) - DENSITY_DROP
    keep = (gap <= TRIM_SPACINGS * spacing) & (density >= floor)
    faces = faces[keep[faces].all(axis=1)]
    faces, small = cleanup.large_parts(vertices, faces, MIN_PART)
    used = topology.used_vertices(faces, len(vertices))
    what = f" and {plural(small, 'small part')} left" if small else ""
    lines.append(f"trimmed to the scan: dropped {len(vertices) - len(used):,} of"
                 f" {len(vertices):,} vertices farther than {TRIM_SPACINGS:g} spacings"
                 f" ({TRIM_SPACINGS * spacing:.3g}) from the points or of low density{what}")
    renumber = np.full(len(vertices), -1, dtype=np.int64)
    renumber[used] = np.arange(len(used))
    return vertices[used], renumber[faces], lines


def _ball_pivoting(o3d: object, cloud: object, normals: Array,
                   spacing: float) -> tuple[Array, Index, list[str]]:
    radii = [r * spacing for r in BALL_RADII]
    mesh = o3d.geometry.TriangleMesh.create_from_point_cloud_ball_pivoting(  # type: ignore
        cloud, o3d.utility.DoubleVector(radii))
    vertices = np.asarray(mesh.vertices, dtype=np.float64)
    faces = np.asarray(mesh.triangles, dtype=np.int64).reshape(-1, 3)
    lines = ["ball pivoting, balls of radius " + ", ".join(f"{r:.3g}" for r in radii)]
    if not len(faces):
        return vertices, faces, lines
    a, b, c = (vertices[faces[:, k]] for k in range(3))
    against = np.einsum("ij,ij->i", np.cross(b - a, c - a), normals[faces].sum(axis=1)) < 0
    faces = np.where(against[:, None], faces[:, ::-1], faces)
    faces, folded = cleanup.unfolded(vertices, faces)
    if folded:
        lines.append(f"dropped {plural(folded, 'face')} folded over a neighbour")
    return vertices, faces, lines
