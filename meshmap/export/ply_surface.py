"""PLY of the surface under the path (binary, little-endian): a triangle mesh whose vertices
carry the surface's unit normal and the chart's flat coordinates.

``element vertex`` with ``double x, y, z, nx, ny, nz, u, v`` and ``element face`` with
``list uchar int vertex_indices`` (counter-clockwise seen from the side the normals point
to). Binary because the mesh is large where the path PLY is short: eight doubles a vertex
take 64 bytes instead of about 190 as exact text, they keep every bit, and every mesh tool
(MeshLab, CloudCompare, Blender, trimesh, plyfile, Open3D) reads them faster.
"""

from __future__ import annotations

import numpy as np

from meshmap.export.layers import SceneSettings, oriented_faces, patch
from meshmap.toolpath import Toolpath

VERTEX = np.dtype([(name, "<f8") for name in ("x", "y", "z", "nx", "ny", "nz", "u", "v")])
FACE = np.dtype([("n", "u1"), ("i", "<i4", (3,))])


def render(toolpath: Toolpath, options: SceneSettings | None = None) -> bytes:
    """Binary PLY bytes of the surface patch under the path."""
    mesh = patch(toolpath, options)
    faces = oriented_faces(mesh)
    surface = toolpath.surface
    header = "\n".join([
        "ply",
        "format binary_little_endian 1.0",
        (f"comment meshmap: the {surface.label} under the {toolpath.name}"
         f" ({surface.map_name} map; u, v are its flat coordinates)"),
        f"element vertex {len(mesh.vertices)}",
        *(f"property double {name}" for name in VERTEX.names),
        f"element face {len(faces)}",
        "property list uchar int vertex_indices",
        "end_header",
    ]) + "\n"
    vertices = np.empty(len(mesh.vertices), dtype=VERTEX)
    for k, name in enumerate(("x", "y", "z")):  # eight columns
        vertices[name] = mesh.vertices[:, k]
        vertices["n" + name] = mesh.normals[:, k]
    vertices["u"], vertices["v"] = mesh.uv[:, 0], mesh.uv[:, 1]
    records = np.empty(len(faces), dtype=FACE)
    records["n"], records["i"] = 3, faces
    return header.encode("ascii", "replace") + vertices.tobytes() + records.tobytes()
