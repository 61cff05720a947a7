"""How much filament a millimetre of path takes.

The bead is taken as a rectangle ``line_width x layer_height`` in cross-section; the filament
is a cylinder of diameter ``filament_diameter``. Volume is kept, so one millimetre of path
pushes

    E per mm = line_width * layer_height / (pi * filament_diameter^2 / 4)

millimetres of filament into the hot end. (Slicers that round the bead's sides, a stadium of
area ``(w - h) h + pi h^2 / 4``, extrude a little less; ``--e-per-mm`` sets the ratio directly.)
"""

from __future__ import annotations

import math

__all__ = ["e_per_mm"]


def e_per_mm(line_width: float, layer_height: float, filament_diameter: float) -> float:
    """Filament length per unit path length for a rectangular bead.

    Parameters
    ----------
    line_width, layer_height : float
        The bead's width and height (mm).
    filament_diameter : float
        The filament's diameter (mm).

    Examples
    --------
    >>> round(e_per_mm(0.45, 0.2, 1.75), 6)  # a 1.75 mm printer's usual bead
    0.037418
    >>> round(e_per_mm(0.4, 0.25, 2.85), 6)  # the LulzBot TAZ 5's, "3 mm" filament
    0.015675
    """
    return line_width * layer_height / (math.pi * filament_diameter ** 2 / 4)
