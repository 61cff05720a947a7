"""meshmap: lay 2D patterns onto curved 3D surfaces with the least distortion.

The pipeline, in the order the modules follow it: a surface (:mod:`meshmap.surfaces`, built
with :func:`make_surface`), a pattern (:mod:`meshmap.patterns`), its placement and mapping
(:mod:`meshmap.mapping`), the distortion it really has (:mod:`meshmap.distortion`), and export
(:mod:`meshmap.export`).
"""

from .build import make_surface
from .distortion import Distortion, distortion, singular_values
from .errors import InputError, MeshmapError, ParameterError, UnknownNameError
from .surface import AnalyticSurface, Chart, Domain, Shape, Surface
from .surfaces import SURFACES

__version__ = "0.1.0"

__all__ = [
    "SURFACES",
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
