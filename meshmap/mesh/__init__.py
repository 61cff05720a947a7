"""Meshes as surfaces: a triangle mesh (or a reconstructed scan), the disk-like region of it to
flatten, a discrete map of that region onto the plane, and :class:`MeshSurface`, which puts
them behind the same :class:`meshmap.surface.Surface` contract as the quadrics.

The pipeline: :func:`meshmap.mesh.io.read_mesh` (or :mod:`meshmap.mesh.reconstruct` for a
point cloud) -> :func:`meshmap.mesh.region.select_region` ->
:func:`meshmap.mesh.parametrize.parametrize` -> :class:`meshmap.mesh.surface.MeshSurface`.
The types they pass along are in :mod:`meshmap.mesh.data`.
"""
