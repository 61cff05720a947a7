"""Limits on every count a user sets, checked before anything is allocated.

A count beyond its limit is refused with a message that says the limit and the memory (or
time) the count would take, so that a typing slip (``--samples 1000000000``) ends in one line,
not in an exhausted machine.
"""

from __future__ import annotations

import math
import numbers

from meshmap.errors import InputError, ParameterError

__all__ = ["MAX_DESIGN_POINTS", "MAX_GCODE_MOVES", "MAX_MESH_BYTES", "MAX_MESH_FACES",
           "MAX_MESH_VERTICES", "MAX_PATCH_RESOLUTION", "MAX_PATH_SAMPLES",
           "MAX_RECONSTRUCT_POINTS", "MAX_SOLVER_SAMPLES", "MAX_STARTS", "check_count",
           "check_mesh_size", "human_bytes"]

#: Samples of a written path (map, place, spline): each holds its point, normal, tangent,
#: flat coordinates, parameter and Jacobian, about :data:`PATH_SAMPLE_BYTES` while it is built.
MAX_PATH_SAMPLES = 5_000_000
PATH_SAMPLE_BYTES = 320
#: Samples that bracket a placement's extremes: every solver step evaluates the surface there.
MAX_SOLVER_SAMPLES = 1_000_000
SOLVER_SAMPLE_BYTES = 400
#: Points of a drawing read from an SVG or G-code file, its curves sampled to the chord
#: tolerance: every point becomes a sample of the path, so the limit is the path's.
MAX_DESIGN_POINTS = MAX_PATH_SAMPLES
#: Starts of a placement's search: each is screened on 384 samples and may be polished.
MAX_STARTS = 10_000
START_BYTES = 400 * 384
#: Printing moves of a G-code job (samples x layers): each is a line of about 50 bytes, held
#: in memory with its numbers while the file is written, about :data:`GCODE_MOVE_BYTES`.
MAX_GCODE_MOVES = 10_000_000
GCODE_MOVE_BYTES = 200
#: Grid cells along each side of the surface patch under a path (16 million vertices at most).
MAX_PATCH_RESOLUTION = 4000
#: A mesh file (``--surface FILE``): its size, checked first, then its vertex and face counts
#: (from its header, or bounded by its size), before anything is loaded. Reading and
#: repairing a mesh holds about :data:`MESH_FACE_BYTES` a face at its peak (measured on a
#: binary STL, whose corners are all separate until merged).
MAX_MESH_BYTES = 1_000_000_000
MAX_MESH_VERTICES = 10_000_000
MAX_MESH_FACES = 10_000_000
MESH_FACE_BYTES = 1000
MESH_VERTEX_BYTES = 2000
#: Points of a scan meshed by ``--reconstruct``: Poisson reconstruction holds about
#: :data:`RECONSTRUCT_POINT_BYTES` a point (its octree, the mesh it extracts).
MAX_RECONSTRUCT_POINTS = 5_000_000
RECONSTRUCT_POINT_BYTES = 3000


def human_bytes(n: float) -> str:
    """``1.5 GB``, ``320 MB``, ``12 kB``: decimal units, three significant figures."""
    for unit, size in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if n >= size:
            return f"{n / size:.3g} {unit}"
    return f"{n:.0f} bytes"


def check_count(value: object, name: str, *, minimum: int, limit: int,
                bytes_each: int | None = None) -> int:
    """``value`` as an int in ``[minimum, limit]``, or :class:`ParameterError`.

    Parameters
    ----------
    value : int
        The count (a float with an integer value is accepted; a bool is not).
    name : str
        How the user set it, for the message (``--samples``, ``samples``).
    minimum, limit : int
        The smallest and largest count allowed.
    bytes_each : int, optional
        Memory per unit, to say what a count beyond the limit would take.

    Examples
    --------
    >>> check_count(130, "samples", minimum=2, limit=MAX_PATH_SAMPLES)
    130
    """
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not (
            math.isfinite(value) and float(value).is_integer()):
        raise ParameterError(f"{name} must be a whole number, got {value!r}")
    count = int(value)
    if count < minimum:
        raise ParameterError(f"{name} must be at least {minimum:,}, got {count:,}")
    if count > limit:
        cost = "" if bytes_each is None else \
            f" (it would take about {human_bytes(count * bytes_each)} of memory)"
        raise ParameterError(f"{name} {count:,} is over the limit of {limit:,}{cost}")
    return count


def check_mesh_size(label: str, vertices: int, faces: int) -> None:
    """Refuse a mesh file of more than :data:`MAX_MESH_VERTICES` vertices or
    :data:`MAX_MESH_FACES` faces with :class:`InputError`, saying the memory it would take.

    ``label`` names the file (``mesh 'part.stl'``).
    """
    for count, noun, limit, each in ((vertices, "vertices", MAX_MESH_VERTICES, MESH_VERTEX_BYTES),
                                     (faces, "faces", MAX_MESH_FACES, MESH_FACE_BYTES)):
        if count > limit:
            raise InputError(
                f"{label} has {count:,} {noun}, over the limit of {limit:,} (reading it would"
                f" take about {human_bytes(count * each)} of memory)")
