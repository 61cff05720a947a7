"""Pattern placement: the planar transform K through way points and within bounds.

The paper's eqs. (23), (25) and (26): :func:`place` finds K (eq. 9) so that the mapped
pattern passes through way points and meets bounds on world coordinates, with the least
||K||^2 (or the least change of shape), and reports each goal's miss.
"""

from meshmap.placement.goals import Bound, parse_bound
from meshmap.placement.placing import Placement, place
from meshmap.placement.transforms import (
    OBJECTIVES,
    TRANSFORMS,
    Affine,
    Rigid,
    Similarity,
    Transform,
    transform_family,
)

__all__ = ["OBJECTIVES", "TRANSFORMS", "Affine", "Bound", "Placement", "Rigid", "Similarity",
           "Transform", "parse_bound", "place", "transform_family"]
