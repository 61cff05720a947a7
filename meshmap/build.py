"""Build a placed :class:`~meshmap.surface.AnalyticSurface` from names and numbers."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from numpy.typing import ArrayLike

from meshmap.surface import AnalyticSurface, as_points
from meshmap.surfaces import shape_class


def surface_from_option(
    text: str, params: Mapping[str, float] | None = None, map: str = "auto",
    chart_center: ArrayLike | None = None,
) -> AnalyticSurface:
    """``--surface`` as the commands take it: a family name, or a ``.json`` surface file."""
    if text.lower().endswith(".json"):
        if params:
            from meshmap.errors import ParameterError

            raise ParameterError("a surface file carries its own parameters; drop --param")
        return load_surface(text, map=map, chart_center=chart_center)
    return make_surface(text, params, map=map, chart_center=chart_center)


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
    shape = shape_class(kind)(**dict(params or {}))
    surface = AnalyticSurface(
        shape=shape,
        chart=shape.chart("auto"),  # replaced below once the pose is known
        rotation=np.eye(3) if rotation is None else rotation,
        center=np.zeros(3) if center is None else center,
    )
    local_center = None
    if chart_center is not None:
        local_center = surface.to_local(as_points(chart_center, "chart_center"))
    surface.chart = shape.chart(map, local_center)
    surface.map_name = surface.chart.name
    surface.map_kind = surface.chart.map_kind
    return surface


def load_surface(
    path: str, map: str = "auto", chart_center: ArrayLike | None = None
) -> AnalyticSurface:
    """Read a surface saved as JSON: ``type``, ``params``, ``rotation``, ``center``.

    Accepts the object ``meshmap fit --json`` prints (and ``-o surface.json`` writes), or any
    report with those fields under ``surface`` (``meshmap map --json``).
    """
    import json

    from meshmap.errors import InputError

    try:
        with open(path, encoding="utf-8") as fh:
            doc = json.load(fh)
    except FileNotFoundError:
        raise InputError(f"surface file {path!r} not found") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise InputError(f"surface file {path!r} is not readable JSON: {err}") from None
    if isinstance(doc, dict) and isinstance(doc.get("surface"), dict):
        doc = doc["surface"]
    if not isinstance(doc, dict) or "type" not in doc:
        raise InputError(f"surface file {path!r} has no surface 'type'")
    params = doc.get("params") or {}
    if not isinstance(params, dict):
        raise InputError(f"surface file {path!r}: 'params' must be an object")
    try:
        rotation = None if doc.get("rotation") is None else np.asarray(doc["rotation"], float)
        center = None if doc.get("center") is None else np.asarray(doc["center"], float)
    except (TypeError, ValueError):
        raise InputError(f"surface file {path!r}: rotation and center must be numbers") from None
    if center is not None and center.shape != (3,):
        raise InputError(f"surface file {path!r}: center must be three numbers")
    return make_surface(doc["type"], params, map=map, chart_center=chart_center,
                        rotation=rotation, center=center)
