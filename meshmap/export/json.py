"""JSON: the path's report (:meth:`meshmap.toolpath.Toolpath.as_dict`).

The surface is written in the schema of :mod:`meshmap.surface_io`, so the file is also a
surface file: ``meshmap map --surface report.json`` maps onto the same surface and chart.
"""

from __future__ import annotations

import json
import math

from meshmap.toolpath import Toolpath


def render(toolpath: Toolpath) -> str:
    """The report as indented JSON text."""
    return dumps(toolpath.as_dict())


def dumps(report: dict) -> str:
    """JSON text of a report (finite floats only: inf and nan become null)."""
    return json.dumps(_clean(report), indent=2) + "\n"


def _clean(x: object) -> object:
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, dict):
        return {k: _clean(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_clean(v) for v in x]
    return x
