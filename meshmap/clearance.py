"""Nozzle clearance for 3-axis printing: where a vertical nozzle would meet the surface.

The nozzle is a cone, tip down, its apex at the sample (the tip) and its axis along +Z: half
angle ``alpha``, length ``L`` above the tip. A sample is in collision when the surface enters
that cone. Two ways, told apart by where the intruding surface is:

* **local**: the surface next to the tip rises into the cone. To first order the surface there
  is its tangent plane, which enters the cone exactly when the tilt of the normal from the
  vertical (either way up: ``arccos |n_z|``) exceeds ``90 - alpha`` degrees. Decided from the
  normal alone, exactly.
* **global**: another part of the surface (the rim of a bowl, a wall beside the path) lies
  inside the cone, at least ``delta`` above the tip. Decided on a triangle mesh of the surface
  around the path (:func:`meshmap.patch.surface_patch`), whose vertices lie on the surface: a
  vertex inside the cone is a true intrusion. The lowest ``delta`` of the cone is left out:
  that is the tip's own neighbourhood, where the mesh cannot tell the surface under the tip
  from an intruding one and where the local test decides. A sample already local is not
  tested again (a sample counts once, local first).

A plane, or any surface below its tangent plane (a dome), never enters the cone when its tilt
is below the threshold, so it has no global collisions: the mesh's vertices are surface
points, and none lies in the cone.

What the mesh guarantees: ``delta`` is the farthest any point of the mesh's triangles lies from
their nearest vertex. Any surface point inside the cone by more than ``delta`` (at least
``delta`` from its side and top, at least ``2 delta`` above the tip) has a vertex inside the
cone, so the sample is found; an intrusion shallower than ``delta`` may be missed. (The
surface departs from its triangles by their sagitta, of second order in the spacing.)

The mesh covers the path's flat box grown by a margin: first the cone's top radius
``L tan alpha`` in flat units (divided by the chart's smallest length scale on the path and
by the cosine of the steepest tilt; at most the path's flat size, or that reach if larger),
then grown by half, at the same spacing, until no vertex of the mesh's outer edge lies within any
tip's reach (the vertical cylinder of radius ``L tan alpha`` from ``L`` below the tip to ``L``
above it), up to :data:`MAX_CLEARANCE_CELLS` cells a side. Surface that leaves every reach and
comes back into a cone from beyond the mesh is not seen, nor surface the chart does not reach.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from meshmap.cone_search import any_inside, bounding_tree
from meshmap.errors import ParameterError
from meshmap.limits import check_count
from meshmap.patch import Patch, surface_patch
from meshmap.surface import Array
from meshmap.toolpath import Toolpath

__all__ = ["DEFAULT_CLEARANCE_RESOLUTION", "MAX_CLEARANCE_CELLS", "MAX_CLEARANCE_RESOLUTION",
           "Clearance", "check_clearance", "check_nozzle", "mesh_tolerance", "tilt_deg"]

#: Cells along the larger side of the first mesh (the grid spacing is kept as it grows).
DEFAULT_CLEARANCE_RESOLUTION = 300
MAX_CLEARANCE_RESOLUTION = 2000
#: Cells along a side the mesh may grow to (4 million vertices at most).
MAX_CLEARANCE_CELLS = 2000
#: Growths of the margin (by a factor of _GROWTH) before the check stops trying to cover
#: every tip's reach.
_GROWTHS, _GROWTH = 6, 1.5


@dataclass(frozen=True, eq=False)
class Clearance:
    """Where a vertical nozzle meets the surface along a path.

    Attributes
    ----------
    half_angle_deg, length : float
        The nozzle's cone.
    parameter : (n,) float
        The path's parameter at each sample.
    tilt_deg : (n,) float
        Angle between the surface's normal line and the vertical, 0 to 90 degrees.
    local, intruded : (n,) bool
        Samples in local collision (tilt above ``90 - half_angle_deg``), and samples in
        global collision (another part of the surface inside the cone; never local too).
    breaks : tuple of int
        The path's breaks: a range of samples in collision never spans one.
    resolution : int
        Cells along the larger side of the first mesh.
    margin : float
        How far the mesh reaches beyond the path's flat box, in flat units.
    tolerance : float
        ``delta``: the farthest a point of the mesh's triangles lies from a vertex; also the
        height above the tip below which the global test does not look.
    vertices : int
        Vertices of the mesh the global test used.
    covered : bool
        Whether the mesh's outer edge lies outside every tip's reach.
    """

    half_angle_deg: float
    length: float
    parameter: Array
    tilt_deg: Array
    local: NDArray[np.bool_]
    intruded: NDArray[np.bool_]
    breaks: tuple[int, ...] = ()
    resolution: int = DEFAULT_CLEARANCE_RESOLUTION
    margin: float = 0.0
    tolerance: float = 0.0
    vertices: int = 0
    covered: bool = True

    @property
    def violations(self) -> int:
        """Samples in collision, local or global."""
        return int(np.count_nonzero(self.local | self.intruded))

    def ranges(self) -> list[dict]:
        """Runs of consecutive samples in collision of one kind, within one piece each:
        ``{"start", "end", "kind", "samples"}`` with the parameter of the run's first and
        last sample."""
        kind = np.where(self.local, 1, np.where(self.intruded, 2, 0))
        change = np.flatnonzero(np.diff(kind) != 0) + 1
        cuts = np.union1d(change, np.asarray(self.breaks, dtype=np.int64))
        starts = np.concatenate([[0], cuts]).astype(np.int64)
        ends = np.concatenate([cuts, [len(kind)]]).astype(np.int64)
        out = []
        for a, b in zip(starts[kind[starts] > 0], ends[kind[starts] > 0]):  # runs, not samples
            out.append({"start": float(self.parameter[a]), "end": float(self.parameter[b - 1]),
                        "kind": "local" if kind[a] == 1 else "global",
                        "samples": int(b - a)})
        return out

    def as_dict(self) -> dict:
        """The JSON report's ``clearance`` entry."""
        return {
            "nozzle_half_angle_deg": self.half_angle_deg,
            "nozzle_length": self.length,
            "violations": self.violations,
            "worst_tilt_deg": float(np.max(self.tilt_deg)) if len(self.tilt_deg) else 0.0,
            "ranges": self.ranges(),
            "local": int(np.count_nonzero(self.local)),
            "global": int(np.count_nonzero(self.intruded)),
        }

    def check_dict(self) -> dict:
        """How the global test was made (the JSON report's ``clearance_check``)."""
        return {"resolution": self.resolution, "margin": self.margin,
                "tolerance": self.tolerance, "mesh_vertices": self.vertices,
                "covered": self.covered}


def tilt_deg(normals: Array) -> Array:
    """(n, 3) unit normals -> (n,) angle of the normal line from the vertical, in degrees
    (0 to 90: a surface printed from above, whichever way its outward normal points)."""
    n = np.asarray(normals, dtype=np.float64)
    return np.degrees(np.arctan2(np.hypot(n[..., 0], n[..., 1]), np.abs(n[..., 2])))


def check_nozzle(half_angle_deg: float, length: float) -> tuple[float, float]:
    """The nozzle's half angle (0 to 90 degrees, both excluded) and length (> 0), checked."""
    a, L = float(half_angle_deg), float(length)
    if not (math.isfinite(a) and 0 < a < 90):
        raise ParameterError(f"the nozzle's half angle must be between 0 and 90 degrees"
                             f" (both excluded), got {half_angle_deg!r}")
    if not (math.isfinite(L) and L > 0):
        raise ParameterError(f"the nozzle's length must be a length > 0, got {length!r}")
    return a, L


def check_clearance(toolpath: Toolpath, half_angle_deg: float, length: float,
                    resolution: int = DEFAULT_CLEARANCE_RESOLUTION) -> Clearance:
    """Where a vertical nozzle (a cone, tip down, at each sample) meets the surface.

    Parameters
    ----------
    toolpath : Toolpath
        The path, on its surface.
    half_angle_deg : float
        The cone's half angle, in degrees (0 to 90, both excluded).
    length : float
        The cone's length above the tip, in the surface's unit.
    resolution : int
        Cells along the larger side of the first mesh of the surface (8 to
        :data:`MAX_CLEARANCE_RESOLUTION`); finer finds shallower intrusions (see
        :attr:`Clearance.tolerance`).

    Returns
    -------
    Clearance

    Examples
    --------
    On the outside of an upright cylinder every sample is in local collision:

    >>> from meshmap import make_surface, make_pattern, map_pattern
    >>> wall = make_surface("cylinder", {"a": 10.0})
    >>> path = map_pattern(wall, make_pattern("spiral"), (0, 2 * math.pi), samples=50)
    >>> report = check_clearance(path, 30, 5).as_dict()
    >>> report["violations"] == report["local"] == len(path), report["worst_tilt_deg"]
    (True, 90.0)
    """
    a, L = check_nozzle(half_angle_deg, length)
    res = check_count(resolution, "clearance resolution", minimum=8,
                      limit=MAX_CLEARANCE_RESOLUTION)
    tilt = tilt_deg(toolpath.normals)
    local = tilt > 90.0 - a
    intruded = np.zeros(len(toolpath), dtype=bool)
    common = {"half_angle_deg": a, "length": L, "parameter": toolpath.parameter,
              "tilt_deg": tilt, "local": local, "breaks": toolpath.breaks, "resolution": res}
    rest = np.flatnonzero(~local)
    if not len(rest):
        return Clearance(intruded=intruded, **common)
    alpha = math.radians(a)
    reach = L * math.tan(alpha)
    # the cone's top radius, on a plane as steep as the steepest tip, in flat units
    # (at most the path's own size, or that reach: a chart stretched somewhere along the
    # path would give a mesh of the margin alone, and the growth below finds what is missing)
    sigma = toolpath.distortion.sigma_min
    along = reach / math.cos(math.radians(float(np.max(tilt[rest]))))
    lo, hi = _box(toolpath, 0.0)
    margin = 1.05 * min(along / (sigma if math.isfinite(sigma) and sigma > 0 else 1.0),
                        max(along, float(np.max(hi - lo))))
    tips = bounding_tree(toolpath.points[rest])
    cylinder = [(1.0, 0.0, reach), (0.0, 1.0, L), (0.0, -1.0, L)]
    step = None
    for growth in range(_GROWTHS + 1):
        patch, grid, frame, step = _mesh(toolpath, margin, res, step)
        covered = not frame.size or not np.any(any_inside(tips, frame, cylinder))
        if covered or growth == _GROWTHS:
            break
        if _cells(toolpath, _GROWTH * margin, step) > MAX_CLEARANCE_CELLS:
            break
        margin *= _GROWTH
    delta = mesh_tolerance(patch)
    cone = [(math.cos(alpha), -math.sin(alpha), 0.0), (0.0, 1.0, L), (0.0, -1.0, -delta)]
    intruded[rest] = any_inside(tips, grid, cone)
    return Clearance(intruded=intruded, margin=margin, tolerance=delta,
                     vertices=len(patch.vertices), covered=covered, **common)


def _box(toolpath: Toolpath, margin: float) -> tuple[Array, Array]:
    flat = toolpath.uv[np.all(np.isfinite(toolpath.uv), axis=1)]
    return flat.min(axis=0) - margin, flat.max(axis=0) + margin


def _cells(toolpath: Toolpath, margin: float, step: float) -> int:
    lo, hi = _box(toolpath, margin)
    return int(np.ceil(np.max(hi - lo) / step))


def _mesh(toolpath: Toolpath, margin: float, resolution: int, step: float | None
          ) -> tuple[Patch, Array, Array, float]:
    """The mesh around the path (at ``step``, or ``resolution`` cells along the larger side),
    its vertices as a grid (rows, cols, 3) with NaN where the domain ends, the outer edge of
    that grid in order (1, m, 3), and the step."""
    lo, hi = _box(toolpath, margin)
    side = float(np.max(hi - lo))
    cells = resolution if step is None else max(2, int(np.ceil(side / step)))
    patch = surface_patch(toolpath.surface, toolpath.uv, margin=margin, resolution=cells)
    step = side / cells
    idx = np.rint((patch.uv - lo) / step).astype(np.int64)
    if not np.allclose(idx * step + lo, patch.uv, rtol=0, atol=1e-6 * step):
        raise RuntimeError("the surface patch is not on the expected grid")
    cols, rows = (np.ceil((hi - lo) / step).astype(np.int64) + 1).tolist()
    grid = np.full((rows, cols, 3), np.nan)
    grid[idx[:, 1], idx[:, 0]] = patch.vertices
    ring = np.concatenate([grid[0, :], grid[1:, -1], grid[-1, -2::-1], grid[-2:0:-1, 0]])
    return patch, grid, ring[np.isfinite(ring).all(axis=1)][None], step


def mesh_tolerance(patch: Patch) -> float:
    """The farthest a point of a patch's triangles lies from the nearest vertex.

    In a triangle that is the circumradius when no angle is obtuse, else half the longest
    side; the largest over the triangles.
    """
    if not len(patch.faces):
        return 0.0
    a, b, c = (patch.vertices[patch.faces[:, k]] for k in range(3))
    ab, ac = b - a, c - a
    d_ab, d_ac, dot = (np.einsum("ij,ij->i", ab, ab), np.einsum("ij,ij->i", ac, ac),
                       np.einsum("ij,ij->i", ab, ac))
    d_bc = d_ab + d_ac - 2 * dot
    area2 = d_ab * d_ac - dot * dot  # (twice the area)^2, Lagrange's identity
    longest = np.maximum(np.maximum(d_ab, d_ac), d_bc)
    obtuse = 2 * longest >= d_ab + d_ac + d_bc  # the longest side^2 >= the other two's
    with np.errstate(divide="ignore", invalid="ignore"):
        circum2 = d_ab * d_ac * d_bc / (4 * area2)  # R = |ab| |ac| |bc| / (2 |ab x ac|)
    radius2 = np.where(obtuse | ~(area2 > 0), 0.25 * longest, circum2)
    return float(np.sqrt(np.max(radius2)))
