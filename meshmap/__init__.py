"""meshmap: lay 2D patterns onto curved 3D surfaces with the least distortion.

The pipeline, in the order the modules follow it: a surface (:mod:`meshmap.surfaces`, built
with :func:`make_surface`), a pattern (:mod:`meshmap.patterns`), its placement and mapping
(:mod:`meshmap.mapping`), the distortion it really has (:mod:`meshmap.distortion`), and export
(:mod:`meshmap.export`).
"""

# The public API, imported on first use (PEP 562) so that `meshmap --help` stays instant.
_API = {
    "make_surface": "build",
    "load_surface": "build",
    "Distortion": "distortion",
    "distortion": "distortion",
    "singular_values": "distortion",
    "InputError": "errors",
    "MeshmapError": "errors",
    "ParameterError": "errors",
    "UnknownNameError": "errors",
    "AnalyticSurface": "surface",
    "Chart": "surface",
    "Domain": "surface",
    "Shape": "surface",
    "Surface": "surface",
    "SURFACES": "surfaces",
}


def __getattr__(name: str):
    if name in _API:
        import importlib

        value = getattr(importlib.import_module(f"{__name__}.{_API[name]}"), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted([*globals(), *_API])


__version__ = "0.1.0"

__all__ = [
    "SURFACES",
    "load_surface",
    "AnalyticSurface",
    "Chart",
    "Distortion",
    "Domain",
    "InputError",
    "MeshmapError",
    "ParameterError",
    "Shape",
    "Surface",
    "UnknownNameError",
    "distortion",
    "make_surface",
    "singular_values",
]
