"""meshmap: lay 2D patterns onto curved 3D surfaces with the least distortion.

The pipeline, in the order the verbs follow it: :func:`fit` a scan (or :func:`make_surface`
from a name and parameters, or :func:`load_surface` from JSON), :func:`make_pattern`,
:func:`place` it through way points and within bounds or :func:`map_pattern` it with a given
K, or :func:`fit_spline` through measured points; each gives a :class:`Toolpath`, which every
writer of :mod:`meshmap.export` takes.

>>> import math, meshmap
>>> surface = meshmap.make_surface("sphere", {"R": 38.1})
>>> path = meshmap.map_pattern(surface, meshmap.make_pattern("spiral"), (0, 6 * math.pi))
>>> len(path.points), path.surface.map_kind
(130, 'conformal')
"""

# The public API, imported on first use (PEP 562) so that `meshmap --help` stays instant.
_API = {
    # the verbs, in pipeline order
    "fit": "meshmap.fitting.pipeline",
    "make_surface": "meshmap.build",
    "load_surface": "meshmap.surface_io",
    "make_pattern": "meshmap.patterns",
    "map_pattern": "meshmap.mapping",
    "place": "meshmap.placement",
    "fit_spline": "meshmap.spline",
    # the types they take and return
    "Surface": "meshmap.surface",
    "Domain": "meshmap.surface",
    "AnalyticSurface": "meshmap.analytic",
    "Pattern": "meshmap.patterns",
    "Toolpath": "meshmap.toolpath",
    "Bound": "meshmap.placement",
    "Placement": "meshmap.placement",
    "Distortion": "meshmap.distortion",
    "distortion": "meshmap.distortion",
    "singular_values": "meshmap.distortion",
    "surface_from_dict": "meshmap.surface_io",
    "SURFACES": "meshmap.surfaces",
    "PATTERNS": "meshmap.patterns",
    "InputError": "meshmap.errors",
    "MeshmapError": "meshmap.errors",
    "ParameterError": "meshmap.errors",
    "UnknownNameError": "meshmap.errors",
}


def __getattr__(name: str):
    if name in _API:
        import importlib

        value = getattr(importlib.import_module(_API[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted([*globals(), *_API])


__version__ = "0.2.0"

__all__ = sorted(_API)
