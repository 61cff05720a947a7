"""PLY (ASCII): the path's samples as vertices with normals, and edges between consecutive ones
(none between the pieces of a path in several).

Mesh viewers (MeshLab, CloudCompare, Blender) show it as a polyline over the part.
"""

from __future__ import annotations

import io

import numpy as np

from meshmap.toolpath import Toolpath


def render(toolpath: Toolpath) -> str:
    """ASCII PLY text."""
    n = len(toolpath)
    idx = np.arange(n - 1)[toolpath.drawn]
    edges = np.column_stack([idx, idx + 1])
    surface = toolpath.surface
    header = "\n".join([
        "ply",
        "format ascii 1.0",
        f"comment meshmap {toolpath.name} on the {surface.label} ({surface.map_name} map)",
        f"element vertex {n}",
        "property double x",
        "property double y",
        "property double z",
        "property double nx",
        "property double ny",
        "property double nz",
        f"element edge {len(edges)}",
        "property int vertex1",
        "property int vertex2",
        "end_header",
    ])
    buf = io.StringIO()
    buf.write(header + "\n")
    np.savetxt(buf, np.column_stack([toolpath.points, toolpath.normals]), fmt="%.17g")
    np.savetxt(buf, edges, fmt="%d")
    return buf.getvalue()
