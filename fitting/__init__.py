"""Point clouds to surfaces (``meshmap fit``). Installed as ``meshmap.fitting``.

Fitting scans is not built yet: see the fitting issue. Nothing here pretends to fit a surface
to a point cloud in an unknown pose.

What is here: estimating the parameters of a surface already in its standard position from
points on it (:func:`estimate_params`, :func:`estimate_report`, by linear least squares), which
``meshmap spline`` uses when a surface's parameters are not given.
"""

from .standard import estimate_params, estimate_report

__all__ = ["estimate_params", "estimate_report"]
