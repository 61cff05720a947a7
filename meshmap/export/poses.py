"""Tool poses: ``x,y,z,qx,qy,qz,qw`` per sample (CSV), or the same rows in JSON.

``x, y, z`` is the tool's tip (the surface point plus the standoff along the outward normal),
``qx, qy, qz, qw`` the unit quaternion (scalar last) of the tool frame: its z-axis along the
surface normal into the surface, its x-axis along the travel, turned by the lead and tilt
(:mod:`meshmap.machine.poses`; ``docs/poses.md``). Quaternions are continuous: each has a
positive dot product with the one before. A path in several pieces has a ``piece`` column too
(0, 1, ...) in CSV, and its ``breaks`` in JSON. Numbers are written to full precision.

The format comes from the file's ending: ``.json`` is JSON, anything else CSV.
"""

from __future__ import annotations

import io
import json

import numpy as np

from meshmap.machine.poses import PoseSettings, tool_poses
from meshmap.toolpath import Toolpath

COLUMNS = ("x", "y", "z", "qx", "qy", "qz", "qw")
#: What the frame is, for the JSON file's readers.
FRAME = ("tool z-axis along the surface normal, into the surface; x-axis along the travel;"
         " y = z cross x; quaternion (qx, qy, qz, qw) of the rotation taking tool to world"
         " coordinates; lead, then tilt, about the tip")


def render(toolpath: Toolpath, options: PoseSettings | None = None, suffix: str = ".csv"
           ) -> str:
    """The poses as CSV text (header ``x,y,z,qx,qy,qz,qw``), or as JSON for ``suffix`` .json."""
    settings = options or PoseSettings()
    poses = tool_poses(toolpath, settings)
    data = np.column_stack([poses.positions, poses.quaternions])
    if suffix == ".json":
        return _json(toolpath, settings, data)
    columns = list(COLUMNS)
    if toolpath.breaks:
        columns.append("piece")
        data = np.column_stack([data, np.repeat(np.arange(len(toolpath.pieces)),
                                                [p.stop - p.start for p in toolpath.pieces])])
    buf = io.StringIO()
    buf.write(",".join(columns) + "\n")
    np.savetxt(buf, data, delimiter=",", fmt="%.17g")
    return buf.getvalue()


def _json(toolpath: Toolpath, settings: PoseSettings, data: np.ndarray) -> str:
    head = {"name": toolpath.name, "frame": FRAME, **settings.as_dict(), "samples": len(data),
            "breaks": list(toolpath.breaks), "columns": list(COLUMNS)}
    buf = io.StringIO()
    # the rows as JSON arrays, formatted by numpy (every value is finite: %.17g is JSON)
    np.savetxt(buf, data, fmt="    [" + ", ".join(["%.17g"] * data.shape[1]) + "]")
    rows = buf.getvalue().rstrip("\n").replace("\n", ",\n")
    text = json.dumps(head, indent=2)
    return f'{text[:-2]},\n  "poses": [\n{rows}\n  ]\n}}\n'
