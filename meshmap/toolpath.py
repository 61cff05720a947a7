"""The toolpath: a sampled path on a surface, the one type every writer takes.

:func:`meshmap.map_pattern`, :func:`meshmap.place` and :func:`meshmap.fit_spline` all give a
:class:`Toolpath` (a pattern's path is a :class:`~meshmap.mapping.MappedPath`, a spline's a
:class:`~meshmap.spline.SplinePath`: toolpaths with the details of how they were made), and
every format of :mod:`meshmap.export` writes one.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from meshmap.distortion import Distortion, distortion
from meshmap.surface import Array, Surface

__all__ = ["SurfaceCurve", "Toolpath", "unit_tangents"]


class SurfaceCurve(Protocol):
    """A continuous path on a surface through its flat coordinates: what a toolpath was
    sampled from (a placed pattern, a spline)."""

    surface: Surface

    def flat(self, t: ArrayLike) -> Array:
        """(m,) -> (m, 2) flat coordinates of the path at parameters ``t``."""

    def flat_derivative(self, t: ArrayLike) -> Array:
        """(m,) -> (m, 2) ``d uv / dt``."""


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
    breaks : tuple of int
        Samples that start a new piece of the path (sorted, each in ``1 .. n - 1``): the move
        from sample ``i - 1`` to a break ``i`` is not part of the path (a printer travels
        there, lifted). Empty for a path in one piece.
    curve : SurfaceCurve, optional
        The continuous path the samples were taken from, when known: :meth:`resampled`
        evaluates it at other parameters.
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
    breaks: tuple[int, ...] = ()
    curve: SurfaceCurve | None = None

    def __post_init__(self) -> None:
        for name in ("parameter", "uv", "points", "normals", "tangents"):
            value = np.array(getattr(self, name), dtype=np.float64)
            value.flags.writeable = False
            object.__setattr__(self, name, value)
        breaks = tuple(int(i) for i in self.breaks)
        if any(not 0 < i < len(self.parameter) for i in breaks) or list(breaks) != sorted(
                set(breaks)):
            raise ValueError(f"breaks must be sorted sample indices in 1 .. n - 1, got {breaks}")
        if breaks and self.closed:
            raise ValueError("a closed path is in one piece (no breaks)")
        object.__setattr__(self, "breaks", breaks)

    def __len__(self) -> int:
        return len(self.parameter)

    @property
    def pieces(self) -> list[slice]:
        """The samples of each piece of the path, in order (one slice without breaks)."""
        edges = [0, *self.breaks, len(self)]
        return [slice(a, b) for a, b in zip(edges[:-1], edges[1:])]

    @property
    def drawn(self) -> NDArray[np.bool_]:
        """(n - 1,) whether the segment from each sample to the next is part of the path
        (False for the moves between pieces)."""
        drawn = np.ones(max(len(self) - 1, 0), dtype=bool)
        drawn[np.asarray(self.breaks, dtype=np.int64) - 1] = False
        return drawn

    @property
    def segment_lengths(self) -> Array:
        """(n - 1,) lengths of the segments between consecutive samples (in 3D), the moves
        between pieces included (see :attr:`drawn`)."""
        return np.linalg.norm(np.diff(self.points, axis=0), axis=1)

    @property
    def length_3d(self) -> float:
        """Length of the sampled path on the surface (polyline, its pieces only)."""
        return float(np.sum(self.segment_lengths[self.drawn]))

    @property
    def length_2d(self) -> float:
        """Length of the sampled path in flat coordinates (polyline, its pieces only)."""
        flat = np.linalg.norm(np.diff(self.uv, axis=0), axis=1)
        return float(np.sum(flat[self.drawn]))

    @property
    def max_turn_deg(self) -> float:
        """Largest turning angle between consecutive sampled segments of a piece, in degrees."""
        seg = np.diff(self.points, axis=0)
        drawn = self.drawn
        if self.closed:
            seg, drawn = np.vstack([seg, seg[:1]]), np.append(drawn, True)
        if len(seg) < 2:
            return 0.0
        a, b = seg[:-1], seg[1:]
        cos = np.sum(a * b, axis=1)
        sin = np.linalg.norm(np.cross(a, b), axis=1)
        turn = np.arctan2(sin, cos)[drawn[:-1] & drawn[1:]]
        return float(np.degrees(np.max(turn))) if len(turn) else 0.0

    def resampled(self, parameter: ArrayLike, breaks: tuple[int, ...] = ()) -> Toolpath:
        """The path at other parameters, evaluated on :attr:`curve`: a plain toolpath with the
        same surface, report, name and closedness.

        Parameters
        ----------
        parameter : (m,) float
            Increasing parameters, within the range of the samples.
        breaks : tuple of int
            The pieces of the new samples (see :attr:`breaks`).

        Raises
        ------
        ValueError
            When the path has no :attr:`curve`, or a parameter is outside the samples' range.
        """
        if self.curve is None:
            raise ValueError(f"the {self.name} has no curve to evaluate at other parameters")
        t = np.asarray(parameter, dtype=np.float64)
        lo, hi = self.parameter[0], self.parameter[-1]
        if t.ndim != 1 or len(t) < 2 or not (np.all(np.diff(t) > 0) and t[0] >= lo
                                             and t[-1] <= hi):
            raise ValueError("parameters must increase, within the samples' range")
        uv = self.curve.flat(t)
        points, normals, jac = self.surface.evaluate(uv)
        tangents = unit_tangents(np.einsum("...ij,...j->...i", jac, self.curve.flat_derivative(t)),
                                 points)
        drawn = None
        if breaks and all(0 < int(i) < len(t) for i in breaks):  # (bad ones refused below)
            drawn = np.ones(len(t) - 1, dtype=bool)
            drawn[np.asarray(breaks, dtype=np.int64) - 1] = False
        return Toolpath(
            surface=self.surface, parameter_name=self.parameter_name, parameter=t, uv=uv,
            points=points, normals=normals, tangents=tangents,
            distortion=distortion(jac, points, uv, drawn), report=self.report,
            closed=self.closed,
            name=self.name, breaks=breaks, curve=self.curve,
        )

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
            "pieces": len(self.breaks) + 1,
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
