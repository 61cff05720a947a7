"""Build an analytic surface from names and numbers: :func:`make_surface`."""

from __future__ import annotations

from collections.abc import Mapping

from numpy.typing import ArrayLike

from meshmap.analytic import AnalyticSurface
from meshmap.errors import ParameterError
from meshmap.surfaces import shape_class

__all__ = ["make_surface"]


def make_surface(
    kind: str,
    params: Mapping[str, float] | None = None,
    map: str = "auto",
    chart_center: ArrayLike | None = None,
    rotation: ArrayLike | None = None,
    center: ArrayLike | None = None,
) -> AnalyticSurface:
    """Build a surface with a chart, placed by ``world = rotation @ local + center``.

    Parameters
    ----------
    kind : str
        Surface family (``meshmap surfaces`` lists them): plane, cylinder, cone, sphere,
        ellipsoid, paraboloid, torus, hyperbolic-paraboloid, hyperboloid-one-sheet,
        hyperboloid-two-sheets.
    params : mapping of str to float
        The family's parameters in the paper's standard form (e.g. ``{"R": 38.1}``).
    map : str
        ``auto`` (least distortion), ``paper`` (the paper's formula) or a map name.
    chart_center : (3,) float, optional
        World point where flat ``(0, 0)`` goes; projected onto the surface. Defaults to the
        family's natural centre (the top of a sphere, the vertex of a paraboloid, ...).
    rotation : (3, 3) float, optional
        Rotation of the standard form into the world (identity by default).
    center : (3,) float, optional
        Translation of the standard form into the world (origin by default).

    Returns
    -------
    AnalyticSurface

    Examples
    --------
    >>> s = make_surface("sphere", {"R": 38.1})
    >>> s.map_name, s.map_kind
    ('stereographic', 'conformal')
    >>> s.point([0.0, 0.0]).round(6).tolist()
    [0.0, 0.0, 38.1]
    """
    if not isinstance(kind, str):
        raise ParameterError(f"the surface type must be text, got {type(kind).__name__}")
    return AnalyticSurface.build(shape_class(kind)(**dict(params or {})), map, chart_center,
                                 rotation, center)
