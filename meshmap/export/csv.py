"""CSV: one row per sample, ``x,y,z,nx,ny,nz,u,v`` and the path parameter.

``(u, v)`` are the flat coordinates in the surface's length unit (an isometric map keeps
polyline lengths), the normals are unit and outward, the last column is ``theta`` for a
pattern's path and ``t`` for a spline's; a path in several pieces has a ``piece`` column too
(0, 1, ...). Numbers are written to full precision.
"""

from __future__ import annotations

import io

import numpy as np

from meshmap.surface import Array
from meshmap.toolpath import Toolpath


def render(toolpath: Toolpath) -> str:
    """CSV text with the header ``x,y,z,nx,ny,nz,u,v,<parameter>``."""
    return table(path_columns(toolpath))


def path_columns(toolpath: Toolpath) -> dict[str, Array]:
    """The columns ``x,y,z,nx,ny,nz,u,v`` and the path parameter, by name."""
    cols = dict(zip(("x", "y", "z"), toolpath.points.T))
    cols.update(zip(("nx", "ny", "nz"), toolpath.normals.T))
    cols.update(zip(("u", "v"), toolpath.uv.T))
    cols[toolpath.parameter_name] = toolpath.parameter
    if toolpath.breaks:
        cols["piece"] = np.repeat(np.arange(len(toolpath.pieces)),
                                  [p.stop - p.start for p in toolpath.pieces])
    return cols


def table(columns: dict[str, Array]) -> str:
    """CSV text: a header row of the column names, then full-precision rows."""
    data = np.column_stack([np.asarray(c, dtype=np.float64) for c in columns.values()])
    buf = io.StringIO()
    buf.write(",".join(columns) + "\n")
    np.savetxt(buf, data, delimiter=",", fmt="%.17g")  # a piece number is written as 0, 1, ...
    return buf.getvalue()
