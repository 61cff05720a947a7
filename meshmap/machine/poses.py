"""Tool frames along a toolpath, as a robot or a 5-axis machine follows them.

The frame at each sample, before lead and tilt (``docs/poses.md`` has the picture):

* **z** (the tool's axis, from the holder towards the tip) is the surface normal turned
  inwards: ``z = -n``, as the toolpath's normals are unit and outward;
* **x** is the direction of travel: the path's unit tangent, projected onto the plane normal to
  ``z`` and normalised;
* **y** = ``z x x``, to the right of the travel seen from outside the surface.

So ``(x, y, z)`` is forward, right, down for a tool above a part, a right-handed frame. Where a
tangent vanishes or lies along the normal, ``x`` is taken from the nearest sample before it that
has one (after it, for the first samples), projected the same way; a path with none at all gets
a fixed perpendicular. The tool's tip is at the surface point plus ``standoff`` along the
outward normal.

**Lead and tilt** turn the frame about the tip, in its own axes: first the lead ``lam`` about
``y`` (by ``-lam``: a positive lead leans the holder forward, along the travel, the tip
trailing), then the tilt ``tau`` about the new ``x`` (a positive tilt leans the holder to the
right of the travel). The axis from the tip to the holder is then

``a = sin(lam) cos(tau) x + sin(tau) y + cos(lam) cos(tau) n``,

so ``lam`` is the angle of ``a`` from the normal within the plane of travel and normal, and
``tau`` the angle of ``a`` out of that plane.

Quaternions are ``(qx, qy, qz, qw)`` (scalar last, as ROS and SciPy write them) of the rotation
whose matrix has columns ``x, y, z``: it takes tool coordinates to world coordinates. ``q`` and
``-q`` are one rotation; the sign is chosen so that the first has ``qw >= 0`` and each next one
has a positive dot product with the one before (across the pieces of a path too), so that a
controller interpolating between them takes the short way.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from meshmap.errors import ParameterError
from meshmap.surface import Array

if TYPE_CHECKING:
    from meshmap.toolpath import Toolpath

__all__ = ["PoseSettings", "ToolPoses", "frame_quaternions", "tool_frames", "tool_poses"]

#: A projected tangent shorter than this (of a unit tangent) gives no direction.
TINY = 1e-9


@dataclass(frozen=True)
class PoseSettings:
    """Where the tool sits against the surface.

    Attributes
    ----------
    standoff : float
        Distance of the tool's tip from the surface along the outward normal (negative: below).
    lead_deg : float
        Lead angle in degrees, in ``(-90, 90)``: positive leans the holder forward along the
        travel.
    tilt_deg : float
        Tilt angle in degrees, in ``(-90, 90)``: positive leans the holder to the right of the
        travel.
    """

    standoff: float = 0.0
    lead_deg: float = 0.0
    tilt_deg: float = 0.0

    def __post_init__(self) -> None:
        for value, name in ((self.standoff, "--standoff"), (self.lead_deg, "--lead-angle"),
                            (self.tilt_deg, "--tilt-angle")):
            if not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ParameterError(f"{name} must be a finite number, got {value!r}")
        for value, name in ((self.lead_deg, "--lead-angle"), (self.tilt_deg, "--tilt-angle")):
            if not -90.0 < value < 90.0:
                raise ParameterError(f"{name} must lie strictly between -90 and 90 degrees"
                                     f" (the tool would not point into the surface), got {value:g}")

    @property
    def turn(self) -> Array:
        """(3, 3) the lead and tilt as a rotation in tool coordinates: ``R_y(-lead) R_x(tilt)``."""
        lam, tau = math.radians(self.lead_deg), math.radians(self.tilt_deg)
        cl, sl, ct, st = math.cos(lam), math.sin(lam), math.cos(tau), math.sin(tau)
        lead = np.array([[cl, 0.0, -sl], [0.0, 1.0, 0.0], [sl, 0.0, cl]])
        tilt = np.array([[1.0, 0.0, 0.0], [0.0, ct, -st], [0.0, st, ct]])
        return lead @ tilt

    def as_dict(self) -> dict:
        """The settings for a JSON report."""
        return {"standoff": self.standoff, "lead_deg": self.lead_deg, "tilt_deg": self.tilt_deg}


@dataclass(frozen=True)
class ToolPoses:
    """The tool at every sample of a path.

    Attributes
    ----------
    positions : (n, 3) float
        The tool's tip: the surface point plus the standoff along the outward normal.
    frames : (n, 3, 3) float
        The tool's axes in world coordinates, as columns ``x, y, z`` (after lead and tilt).
    borrowed : (n,) bool
        Samples whose x-axis came from a neighbour (their own tangent vanished or lay along
        the normal).
    """

    positions: Array
    frames: Array
    borrowed: NDArray[np.bool_]

    def __len__(self) -> int:
        return len(self.positions)

    @property
    def axes(self) -> Array:
        """(n, 3) the tool's z-axis: from the holder towards the tip (into the surface)."""
        return self.frames[:, :, 2]

    @property
    def tool_vectors(self) -> Array:
        """(n, 3) the unit tool vector from the tip towards the holder (``-axes``): what a
        5-axis controller reads as ``I J K``; the outward normal without lead or tilt."""
        return -self.frames[:, :, 2]

    @property
    def quaternions(self) -> Array:
        """(n, 4) ``(qx, qy, qz, qw)`` of :attr:`frames`, continuous (see the module)."""
        return frame_quaternions(self.frames)


def tool_frames(normals: Array, tangents: Array) -> tuple[Array, NDArray[np.bool_]]:
    """The frames before lead and tilt: ``z = -normal``, ``x`` the tangent projected normal to
    ``z``, ``y = z x x``.

    Parameters
    ----------
    normals : (n, 3) float
        Unit outward normals.
    tangents : (n, 3) float
        Tangents of the path (any length; zero where the path stands still).

    Returns
    -------
    frames : (n, 3, 3) float
        Columns ``x, y, z`` of each frame.
    borrowed : (n,) bool
        Samples whose ``x`` came from a neighbour, or from a fixed perpendicular.

    Examples
    --------
    >>> f, _ = tool_frames(np.array([[0.0, 0.0, 1.0]]), np.array([[1.0, 0.0, 0.0]]))
    >>> (f[0].round(12) + 0.0).tolist()  # x forward, y to the right (-Y), z down
    [[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]]
    """
    z = -np.asarray(normals, dtype=np.float64)
    z = z / np.linalg.norm(z, axis=1, keepdims=True)
    x, length = _project(np.asarray(tangents, dtype=np.float64), z)
    good = length > TINY
    borrowed = ~good
    if not np.all(good):
        n = len(z)
        if np.any(good):
            source = np.maximum.accumulate(np.where(good, np.arange(n), -1))
            source[source < 0] = int(np.argmax(good))
            x, length = _project(x[source], z)
        bad = ~(length > TINY)
        if np.any(bad):
            x[bad] = _project(_least_axis(z[bad]), z[bad])[0]
    y = np.cross(z, x)
    return np.stack([x, y, z], axis=-1), borrowed


def _project(v: Array, z: Array) -> tuple[Array, Array]:
    """``v`` without its component along unit ``z``, normalised, and its length before."""
    p = v - np.einsum("ij,ij->i", v, z)[:, None] * z
    length = np.linalg.norm(p, axis=1)
    out = np.divide(p, length[:, None], out=np.zeros_like(p), where=length[:, None] > 0)
    return out, length


def _least_axis(z: Array) -> Array:
    """For each unit ``z``, the coordinate axis least along it (never parallel to it)."""
    return np.eye(3)[np.argmin(np.abs(z), axis=1)]


def tool_poses(toolpath: Toolpath, settings: PoseSettings | None = None) -> ToolPoses:
    """The tool's pose at every sample of ``toolpath`` (a :class:`~meshmap.toolpath.Toolpath`).

    Parameters
    ----------
    toolpath : Toolpath
        The path: its points, unit outward normals and unit tangents.
    settings : PoseSettings, optional
        Standoff, lead and tilt (none by default).

    Returns
    -------
    ToolPoses
    """
    settings = settings or PoseSettings()
    frames, borrowed = tool_frames(toolpath.normals, toolpath.tangents)
    if settings.lead_deg or settings.tilt_deg:
        turn = settings.turn
        # F' = F @ turn, column by column (a batched matmul is slower than nine multiply-adds)
        x, y, z = frames[:, :, 0], frames[:, :, 1], frames[:, :, 2]
        frames = np.stack([turn[0, k] * x + turn[1, k] * y + turn[2, k] * z for k in range(3)],
                          axis=-1)
    positions = toolpath.points + settings.standoff * toolpath.normals
    return ToolPoses(positions=positions, frames=frames, borrowed=borrowed)


def frame_quaternions(frames: Array) -> Array:
    """Unit quaternions ``(qx, qy, qz, qw)`` of rotation matrices, continuous along the rows.

    Shepperd's method (the largest of ``w, x, y, z`` computed from the diagonal, the others
    from the off-diagonal sums and differences), then the signs: the first with ``qw >= 0``,
    each next with a positive dot product with the one before.

    Parameters
    ----------
    frames : (n, 3, 3) float
        Proper rotation matrices.

    Returns
    -------
    (n, 4) float

    Examples
    --------
    >>> half = np.array([[[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]])  # 90 deg about z
    >>> frame_quaternions(half).round(12).tolist()
    [[0.0, 0.0, 0.707106781187, 0.707106781187]]
    """
    m = np.asarray(frames, dtype=np.float64)
    m00, m11, m22 = m[:, 0, 0], m[:, 1, 1], m[:, 2, 2]
    d21, d02, d10 = m[:, 2, 1] - m[:, 1, 2], m[:, 0, 2] - m[:, 2, 0], m[:, 1, 0] - m[:, 0, 1]
    s01, s02, s12 = m[:, 0, 1] + m[:, 1, 0], m[:, 0, 2] + m[:, 2, 0], m[:, 1, 2] + m[:, 2, 1]
    big = (1 + m00 + m11 + m22, 1 + m00 - m11 - m22, 1 - m00 + m11 - m22,
           1 - m00 - m11 + m22)  # 4 w^2, 4 x^2, 4 y^2, 4 z^2
    # the largest of them: w when the trace beats every diagonal term, else the largest term's
    top = np.maximum(np.maximum(m00, m11), m22)
    k = np.where(m00 + m11 + m22 > top, 3, np.where(m00 == top, 0, np.where(m11 == top, 1, 2)))
    # (x, y, z, w) times 2 |largest|, for each choice of the largest
    cases = ((big[1], s01, s02, d21), (s01, big[2], s12, d02), (s02, s12, big[3], d10),
             (d21, d02, d10, big[0]))
    q = np.stack([np.choose(k, c) for c in zip(*cases)], axis=1)
    q /= np.sqrt(np.maximum(np.choose(k, (big[1], big[2], big[3], big[0])), 0.0))[:, None]
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    return _continuous(q)


def _continuous(q: Array) -> Array:
    """Flip signs so the first ``qw >= 0`` and consecutive dot products are not negative."""
    if not len(q):
        return q
    step = np.where(np.einsum("ij,ij->i", q[1:], q[:-1]) < 0, -1.0, 1.0)
    sign = np.concatenate([[1.0], np.cumprod(step)]) * (-1.0 if q[0, 3] < 0 else 1.0)
    return q * sign[:, None]
