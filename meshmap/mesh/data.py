"""The data a mesh surface is built from: the mesh, the region to flatten, its flat map."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]
Index = NDArray[np.int64]


@dataclass(frozen=True, eq=False)
class Mesh:
    """A triangle mesh as read (and safely repaired), in the file's units times ``unit``.

    Parameters
    ----------
    vertices : (n, 3) float
        Vertex positions in the world.
    faces : (f, 3) int
        Triangles, consistently wound (normals outward where the mesh has an inside).
    source : str
        Where it came from, for people and for the surface document (a file path).
    sha256 : str or None
        SHA-256 of the source file's bytes (None for a mesh made in memory).
    unit : float
        Scale applied to the file's coordinates.
    repairs : tuple of str
        One line per repair made while reading (merged vertices, dropped faces, ...).
    reconstruct : str or None
        How a point cloud was meshed (``poisson``, ``ball-pivoting``); None for a mesh file.
    """

    vertices: Array
    faces: Index
    source: str = "a mesh made in memory"
    sha256: str | None = None
    unit: float = 1.0
    repairs: tuple[str, ...] = ()
    reconstruct: str | None = None


@dataclass(frozen=True, eq=False)
class Region:
    """The topological disk of a mesh that is flattened.

    Parameters
    ----------
    mesh : Mesh
        The whole mesh.
    vertices : (m,) int
        Indices into ``mesh.vertices`` of the region's vertices (sorted).
    faces : (k, 3) int
        The region's triangles, indexing ``vertices`` (local indices ``0 .. m-1``).
    center : (3,) float
        The region's centre: a point on the mesh, where flat (0, 0) goes.
    center_face : int
        The local face (row of ``faces``) holding ``center``.
    center_bary : (3,) float
        Barycentric coordinates of ``center`` in that face.
    radius : float or None
        Geodesic radius of the region around ``center``; None when it is the whole mesh.
    notes : tuple of str
        One line per choice made in selecting it (components dropped, radius grown, ...).
    """

    mesh: Mesh
    vertices: Index
    faces: Index
    center: Array
    center_face: int
    center_bary: Array
    radius: float | None = None
    notes: tuple[str, ...] = ()

    @property
    def points(self) -> Array:
        """(m, 3) world positions of the region's vertices."""
        return self.mesh.vertices[self.vertices]


@dataclass(frozen=True, eq=False)
class Parametrization:
    """A flat map of a region: flat coordinates for each of its vertices.

    Parameters
    ----------
    uv : (m, 2) float
        Flat coordinates of ``region.vertices``, scaled so that lengths are kept on average and
        placed so that ``region.center`` maps to (0, 0); every face counter-clockwise seen
        from the side its normal points to.
    method : str
        The map's name (``lscm``, ``arap``, ``slim``, ``harmonic``, ``logmap``).
    kind : str
        What the method aims for, one of :data:`meshmap.surface.MAP_KINDS`; ``distortion``
        says how near it comes.
    scale : float
        Factor applied to the method's own flat coordinates.
    distortion : dict
        Measured distortion over the region (see :func:`meshmap.mesh.distortion.measure`).
    notes : tuple of str
        Failure modes caught and what was done about them.
    """

    uv: Array
    method: str
    kind: str
    scale: float = 1.0
    distortion: dict = field(default_factory=dict)
    notes: tuple[str, ...] = ()
