"""Which files are meshes or point clouds, and how a cloud is meshed (no numpy: the command
line's parser uses it)."""

from __future__ import annotations

#: Mesh files read as surfaces.
MESH_SUFFIXES = (".stl", ".obj", ".ply", ".off")
#: Point clouds read as surfaces after a reconstruction (a PLY may be either).
SCAN_SUFFIXES = (".ply", ".pcd", ".xyz", ".pts", ".txt", ".csv")
#: How a point cloud is meshed (Open3D).
RECONSTRUCTIONS = ("poisson", "ball-pivoting")


def is_mesh_file(path: str) -> bool:
    """Whether ``--surface`` names a mesh or point-cloud file (by its ending)."""
    return path.lower().endswith(MESH_SUFFIXES + SCAN_SUFFIXES)
