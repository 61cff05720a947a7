"""Point clouds to surfaces (``meshmap fit``). Installed as ``meshmap.fitting``.

* :func:`load_points` reads a scan (PLY, PCD, XYZ/PTS/TXT, CSV, STL, OBJ, OFF).
* :func:`fit` finds the surface type, its parameters in standard form, its pose and its map,
  robustly (:mod:`~meshmap.fitting.pipeline` describes the pipeline), returning a :class:`Fit`;
  its :class:`Ambiguity` says when the data do not tell the family from a rival.
* :func:`sample_cloud` makes synthetic clouds with known truth (tests, benchmarks).
* :func:`estimate_params` estimates a family's parameters for points already in standard
  position (``meshmap spline`` uses it).

Heavy modules load on first use, so importing this package is cheap.
"""

from __future__ import annotations

import importlib
from typing import Any

_EXPORTS = {
    "load_points": "readers",
    "point_count": "readers",
    "fit": "pipeline",
    "Fit": "pipeline",
    "Candidate": "pipeline",
    "Ambiguity": "ambiguity",
    "sample_cloud": "synthetic",
    "Cloud": "synthetic",
    "estimate_params": "standard",
    "estimate_report": "standard",
}

__all__ = ["Ambiguity", "Candidate", "Cloud", "Fit", "estimate_params", "estimate_report", "fit",
           "load_points", "point_count", "sample_cloud"]


def __getattr__(name: str) -> Any:
    if name in _EXPORTS:
        return getattr(importlib.import_module(f"{__name__}.{_EXPORTS[name]}"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
