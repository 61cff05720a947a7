"""From a file to a mesh surface, and the region that grows until a job's path fits on it.

A scan of a whole part has far more triangles than the few square centimetres a pattern
covers, and flattening the whole of it costs time and adds distortion the path never meets.
So unless the user fixes the region (``radius``), :func:`on_region` starts from a geodesic disk
just large enough for the job (its reach, plus a margin), runs the job, and grows the disk
whenever the path leaves it (:class:`meshmap.errors.OutsideDomainError`), so that the cost
follows the pattern, not the scan.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import TypeVar

import numpy as np
from numpy.typing import ArrayLike

from meshmap.errors import OutsideDomainError, ParameterError
from meshmap.mesh.data import Mesh
from meshmap.mesh.formats import MESH_SUFFIXES, RECONSTRUCTIONS

__all__ = ["Grown", "flat_reach", "load_mesh", "mesh_surface", "on_region", "points_reach"]

#: The region's radius is the job's reach times (1 + MARGIN), plus EDGES mean edge lengths:
#: an isometric map's flat distances are geodesic ones to its length distortion (a percent or
#: two), and a path that still leaves the region grows it (each round is a job run again).
MARGIN = 0.1
EDGES = 3.0
#: Each growth multiplies the radius by GROWTH, at most ROUNDS times.
GROWTH = 1.5
ROUNDS = 12

T = TypeVar("T")


def load_mesh(path: str | os.PathLike[str], *, unit: float = 1.0,
              reconstruct: str | None = None) -> Mesh:
    """Read a mesh file, or a point cloud meshed by ``reconstruct``.

    Parameters
    ----------
    path : str or path-like
        STL, OBJ, PLY or OFF mesh; with ``reconstruct``, any point cloud ``meshmap fit`` reads.
    unit : float
        Scale of the file's coordinates (e.g. 25.4 for a file in inches, to work in mm).
    reconstruct : {"poisson", "ball-pivoting"}, optional
        Mesh a point cloud first (Open3D), with normals estimated and oriented consistently.

    Returns
    -------
    Mesh
        With every repair made while reading listed in ``repairs``.
    """
    if not (isinstance(unit, (int, float)) and math.isfinite(unit) and unit > 0):
        raise ParameterError(f"--unit must be a finite number > 0, got {unit!r}")
    if reconstruct is not None:
        if reconstruct not in RECONSTRUCTIONS:
            raise ParameterError(f"unknown reconstruction {reconstruct!r} (choose from"
                                 f" {', '.join(RECONSTRUCTIONS)})")
        from meshmap.mesh.reconstruct import read_scan

        mesh = read_scan(path, reconstruct, unit=unit)
        return mesh if mesh.reconstruct else replace(mesh, reconstruct=reconstruct)
    if not os.fspath(path).lower().endswith(MESH_SUFFIXES):
        raise ParameterError(f"{os.fspath(path)!r} is a point cloud: give --reconstruct"
                             f" {' or '.join(RECONSTRUCTIONS)} to mesh it first")
    from meshmap.mesh.io import read_mesh

    return read_mesh(path, unit=unit)


def mesh_surface(mesh: Mesh, *, map: str = "auto", center: ArrayLike | None = None,
                 radius: float | None = None):
    """The mesh surface of a region of ``mesh``, flattened by ``map``.

    Parameters
    ----------
    mesh : Mesh
        The whole mesh (:func:`load_mesh`).
    map : str
        ``auto`` (the least length distortion) or a method of
        :data:`meshmap.mesh.parametrize.METHODS`.
    center : (3,) float, optional
        Centre of the region and of the chart (projected onto the mesh); the mesh's geodesic
        centre when None.
    radius : float, optional
        Geodesic radius of the region; the whole mesh (which must then be a topological disk)
        when None.

    Returns
    -------
    meshmap.mesh.surface.MeshSurface
    """
    from meshmap.mesh.parametrize import parametrize
    from meshmap.mesh.region import select_region
    from meshmap.mesh.surface import MeshSurface

    if radius is not None and not (math.isfinite(radius) and radius > 0):
        raise ParameterError(f"the region's radius must be a finite number > 0, got {radius!r}")
    region = select_region(mesh, center=center, radius=radius)
    return MeshSurface(region, parametrize(region, map))


@dataclass(frozen=True)
class Grown:
    """What :func:`on_region` found: the surface the job ran on, its result, and the radii
    tried (the last one held the path; None: the region was fixed)."""

    surface: object
    result: object
    radii: tuple[float | None, ...]


def on_region(mesh: Mesh, job: Callable[[object], T], *, map: str = "auto",
              center: ArrayLike | None = None, radius: float | None = None,
              reach: float | None = None) -> Grown:
    """Run ``job`` on the mesh surface of a region that holds its path.

    Parameters
    ----------
    mesh : Mesh
        The whole mesh.
    job : callable
        ``job(surface) -> result``; raises :class:`meshmap.errors.OutsideDomainError` when its
        path leaves the surface's region (as :func:`meshmap.mapping.map_pattern`,
        :func:`meshmap.placement.place` and :func:`meshmap.spline.fit_spline` do).
    map, center : optional
        As in :func:`mesh_surface`.
    radius : float, optional
        A fixed region: the job runs once on it.
    reach : float, optional
        How far from the centre the job's path is expected to go (the flat radius of a pattern,
        the farthest way point); the first region's radius is ``reach * (1 + MARGIN)`` plus
        ``EDGES`` mean edge lengths. None: the whole mesh.

    Returns
    -------
    Grown

    Raises
    ------
    OutsideDomainError
        When the path leaves even the largest region the mesh offers around the centre.
    """
    if radius is not None or reach is None:
        surface = mesh_surface(mesh, map=map, center=center, radius=radius)
        return Grown(surface, job(surface), (radius,))
    if not (math.isfinite(reach) and reach >= 0):
        raise ParameterError(f"the job's reach must be a finite number >= 0, got {reach!r}")
    r = reach * (1.0 + MARGIN) + EDGES * mean_edge(mesh)
    radii: list[float] = []
    faces = -1
    for _ in range(ROUNDS):
        surface = mesh_surface(mesh, map=map, center=center, radius=r)
        radii.append(r)
        try:
            return Grown(surface, job(surface), tuple(radii))
        except OutsideDomainError:
            count = len(surface.region.faces)
            if count == faces:  # the region no longer grows: it is all the mesh offers
                raise OutsideDomainError(
                    f"the path leaves the mesh: a region of geodesic radius {r:.6g} around"
                    f" ({', '.join(f'{c:.6g}' for c in surface.region.center)}) holds all"
                    f" {count:,} triangles it can reach and still not the path; shrink the"
                    " pattern or move --center") from None
            faces = count
            r *= GROWTH
    raise OutsideDomainError(f"the path leaves every region tried (radius up to {r:.6g});"
                             " give --radius")


def mean_edge(mesh: Mesh) -> float:
    """Mean edge length of the mesh's triangles (each interior edge counted twice)."""
    from meshmap.mesh.geodesic import edge_figures

    return edge_figures(mesh)[0]


def flat_reach(pattern, theta_range: tuple[float, float] | None = None,
               samples: int = 4097) -> float:
    """How far from flat (0, 0) a pattern goes over ``theta_range`` (its default when None),
    from ``samples`` evenly spaced thetas: the reach of :func:`on_region` for a map with K
    the identity."""
    start, end = pattern.default_theta if theta_range is None else theta_range
    uv = pattern(np.linspace(start, end, samples))
    return float(np.max(np.hypot(uv[:, 0], uv[:, 1])))


def points_reach(points: ArrayLike, center: ArrayLike | None = None) -> float:
    """How far the points are from ``center`` (their centroid when None), in the world: a
    lower bound of their geodesic distance, the reach of :func:`on_region` for way points."""
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    c = p.mean(axis=0) if center is None else np.asarray(center, dtype=np.float64)
    return float(np.max(np.linalg.norm(p - c, axis=1)))
