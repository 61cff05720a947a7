"""The toolpath: a sampled path on a surface, the one type every writer takes.

:func:`meshmap.map_pattern`, :func:`meshmap.place` and :func:`meshmap.fit_spline` all give a
:class:`Toolpath` (a pattern's path is a :class:`~meshmap.mapping.MappedPath`, a spline's a
:class:`~meshmap.spline.SplinePath`: toolpaths with the details of how they were made), and
every format of :mod:`meshmap.export` writes one.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from meshmap.distortion import Distortion
from meshmap.surface import Array, Surface

__all__ = ["Toolpath", "unit_tangents"]


@dataclass(frozen=True, eq=False, kw_only=True)
class Toolpath:
    """A path on a surface, sampled, with the account of how it was made.

    Attributes
    ----------
    surface : Surface
        The surface the path lies on, with the chart its flat coordinates are in.
    parameter_name : str
        What parameterises the path: ``theta`` (a pattern's own parameter) or ``t`` (a
        spline's, the cumulative chord length between its points).
    parameter : (n,) float
        The parameter of each sample, increasing.
    uv : (n, 2) float
        Flat coordinates of the samples, in the surface's length unit.
    points, normals, tangents : (n, 3) float
        Samples on the surface, unit outward surface normals, and unit tangents of the path
        (the direction of increasing parameter; one-sided, from the right, at a corner).
    distortion : Distortion
        How much the chart distorts along the path.
    report : dict
        JSON-ready account of how the path was made (the pattern and K, the spline's points,
        the placement's goals), merged into :meth:`as_dict`.
    closed : bool
        Whether the path is a loop: its last sample is its first again, and the path goes on
        smoothly there.
    name : str
        What the path is, for people: ``spiral``, ``spline through 12 points``.
    """

    surface: Surface
    parameter_name: str
    parameter: Array
    uv: Array
    points: Array
    normals: Array
    tangents: Array
    distortion: Distortion
    report: dict = field(default_factory=dict)
    closed: bool = False
    name: str = "path"

    def __post_init__(self) -> None:
        for name in ("parameter", "uv", "points", "normals", "tangents"):
            value = np.array(getattr(self, name), dtype=np.float64)
            value.flags.writeable = False
            object.__setattr__(self, name, value)

    def __len__(self) -> int:
        return len(self.parameter)

    @property
    def segment_lengths(self) -> Array:
        """(n - 1,) lengths of the segments between consecutive samples (in 3D)."""
        return np.linalg.norm(np.diff(self.points, axis=0), axis=1)

    @property
    def length_3d(self) -> float:
        """Length of the sampled path on the surface (polyline)."""
        return float(np.sum(self.segment_lengths))

    @property
    def length_2d(self) -> float:
        """Length of the sampled path in flat coordinates (polyline)."""
        return float(np.sum(np.linalg.norm(np.diff(self.uv, axis=0), axis=1)))

    @property
    def max_turn_deg(self) -> float:
        """Largest turning angle between consecutive sampled segments, in degrees."""
        seg = np.diff(self.points, axis=0)
        if self.closed:
            seg = np.vstack([seg, seg[:1]])
        if len(seg) < 2:
            return 0.0
        a, b = seg[:-1], seg[1:]
        cos = np.sum(a * b, axis=1)
        sin = np.linalg.norm(np.cross(a, b), axis=1)
        return float(np.degrees(np.max(np.arctan2(sin, cos))))

    def with_report(self, **entries: object) -> Toolpath:
        """A copy whose report has ``entries`` added (a placement adds its goals)."""
        return dataclasses.replace(self, report={**self.report, **entries})

    def as_dict(self) -> dict:
        """The JSON report of the path: the surface document, the chart, the samples' extent,
        lengths and distortion, then :attr:`report`."""
        return {
            "surface": self.surface.to_dict(),
            "chart_center": self.surface.chart_center.tolist(),
            "map": self.surface.map_name,
            "map_kind": self.surface.map_kind,
            "name": self.name,
            "parameter": self.parameter_name,
            self.parameter_name: [float(self.parameter[0]), float(self.parameter[-1])],
            "samples": len(self),
            "closed": self.closed,
            "length_3d": self.length_3d,
            "length_2d": self.length_2d,
            "max_turn_deg": self.max_turn_deg,
            "distortion": self.distortion.as_dict(),
            **self.report,
        }


def unit_tangents(derivative: Array, points: Array) -> Array:
    """(n, 3) unit tangents from analytic derivatives; where a derivative vanishes (a cusp,
    a pattern at rest) the direction of the neighbouring samples is used instead."""
    speed = np.linalg.norm(derivative, axis=-1, keepdims=True)
    chord = np.gradient(points, axis=0) if len(points) > 1 else np.zeros_like(points)
    chord_len = np.linalg.norm(chord, axis=-1, keepdims=True)
    still = ~(speed[..., 0] > 0)
    out: NDArray[np.float64] = np.divide(derivative, speed, out=np.zeros_like(derivative),
                                         where=speed > 0)
    if np.any(still):
        out[still] = np.divide(chord, chord_len, out=np.zeros_like(chord),
                               where=chord_len > 0)[still]
    return out
