"""5-axis G-code: the tool held along the surface normal (with lead and tilt), in one of two
forms (:data:`~meshmap.machine.kinematics.KINEMATICS`; ``docs/poses.md`` has the equations):

* ``ac-table``: ``G1 X Y Z A C`` for a table-table A/C machine, the joints from
  :func:`~meshmap.machine.kinematics.ac_table_inverse` (X, Y, Z the tip in machine
  coordinates, A and C in degrees, continuous);
* ``tool-vector``: ``G1 X Y Z I J K``, the tip in part coordinates and the unit tool vector
  (from the tip towards the holder), for controllers that solve their own joints.

The file: comments in parentheses describing the job, ``G21 G90 G94``, a rapid move to above
the first sample (``retract`` along the tool vector; for ``ac-table`` the rotary axes first),
then one ``G1`` per sample, the feed on the first. Between the pieces of a path the tool
retracts along its vector, moves rapidly to above the next piece's start and plunges; at the
end it retracts. Those travels are straight (joint-interpolated for ``ac-table``) and are not
checked against the part. No spindle, coolant, tool or program-end words: the machine's own
start and end code goes around the file. Lengths have 4 decimals, angles 4 (degrees), tool
vectors 6.
"""

from __future__ import annotations

import io
import math
from dataclasses import dataclass, field

import numpy as np

from meshmap.errors import ParameterError
from meshmap.machine.kinematics import KINEMATICS, ac_table_inverse
from meshmap.machine.poses import PoseSettings, tool_poses
from meshmap.toolpath import Toolpath

LENGTH_DECIMALS, ANGLE_DECIMALS, VECTOR_DECIMALS = 4, 4, 6


@dataclass(frozen=True)
class FiveAxisSettings:
    """Settings of the 5-axis G-code.

    Attributes
    ----------
    kinematics : str
        ``ac-table`` or ``tool-vector``.
    rotary_center : (3,) float
        The A/C machine's rotary centre in part coordinates (``ac-table``).
    feed : float
        Feed of the tip along the path, length units per minute (``G94``), > 0.
    retract : float
        Distance the tool backs off along its vector before and after each piece, >= 0.
    singular_deg : float
        Cone about the vertical where C is interpolated (``ac-table``), in ``[0, 90)`` degrees.
    negative_a : bool
        Start on the branch A <= 0 (``ac-table``).
    pose : PoseSettings
        Standoff, lead and tilt.
    """

    kinematics: str = "ac-table"
    rotary_center: tuple[float, float, float] = (0.0, 0.0, 0.0)
    feed: float = 1000.0
    retract: float = 5.0
    singular_deg: float = 0.0
    negative_a: bool = False
    pose: PoseSettings = field(default_factory=PoseSettings)

    def __post_init__(self) -> None:
        if self.kinematics not in KINEMATICS:
            raise ParameterError(f"--kinematics must be one of {', '.join(KINEMATICS)},"
                                 f" got {self.kinematics!r}")
        centre = tuple(float(v) for v in self.rotary_center)
        if len(centre) != 3 or not all(math.isfinite(v) for v in centre):
            raise ParameterError(f"--rotary-center must be three finite numbers, got"
                                 f" {self.rotary_center!r}")
        object.__setattr__(self, "rotary_center", centre)
        if not (isinstance(self.feed, (int, float)) and math.isfinite(self.feed)
                and self.feed > 0):
            raise ParameterError(f"--tool-feed must be a finite number above 0, got {self.feed!r}")
        if not (isinstance(self.retract, (int, float)) and math.isfinite(self.retract)
                and self.retract >= 0):
            raise ParameterError(f"--tool-retract must be a finite number >= 0, got"
                                 f" {self.retract!r}")
        if not (isinstance(self.singular_deg, (int, float)) and 0 <= self.singular_deg < 90):
            raise ParameterError(f"--singular-angle must lie in [0, 90) degrees, got"
                                 f" {self.singular_deg!r}")


def render(toolpath: Toolpath, options: FiveAxisSettings | None = None) -> str:
    """The G-code text for ``toolpath``."""
    settings = options or FiveAxisSettings()
    poses = tool_poses(toolpath, settings.pose)
    tips, vectors = poses.positions, poses.tool_vectors
    starts = [0, *toolpath.breaks]
    ends = [b - 1 for b in toolpath.breaks] + [len(toolpath) - 1]
    ends_of_pieces = starts + ends  # where the tool backs off: before and after each piece
    if settings.kinematics == "ac-table":
        joints = ac_table_inverse(tips, vectors, settings.rotary_center,
                                  along=toolpath.parameter, singular_deg=settings.singular_deg,
                                  negative_a=settings.negative_a)
        words, fmt = "XYZAC", [LENGTH_DECIMALS] * 3 + [ANGLE_DECIMALS] * 2
        rows = np.column_stack([joints.xyz, np.degrees(joints.a), np.degrees(joints.c)])
        up = rows[ends_of_pieces]
        up[:, 2] += settings.retract  # the tool vector is machine +Z: backing off is going up
    else:
        joints = None
        words, fmt = "XYZIJK", [LENGTH_DECIMALS] * 3 + [VECTOR_DECIMALS] * 3
        rows = np.column_stack([tips, vectors])
        up = np.column_stack([tips[ends_of_pieces] + settings.retract * vectors[ends_of_pieces],
                              vectors[ends_of_pieces]])
    if not (np.all(np.isfinite(rows)) and np.all(np.isfinite(up))):
        raise ParameterError("the 5-axis G-code would hold numbers that are not finite")
    line = " ".join(f"{w}%.{d}f" for w, d in zip(words, fmt))
    ups = dict(zip(ends_of_pieces, _lines(up, fmt, line).splitlines()))
    body = _lines(rows, fmt, "G1 " + line)
    first_line, _, rest = body.partition("\n")
    body = f"{first_line} F{_feed(settings.feed)}\n{rest}"  # the feed is modal: once
    if toolpath.breaks:
        # before each piece but the first: retract from the last sample, rapid to above the
        # next; placed among the sample lines by index, with no loop over samples
        lines = body.splitlines()
        out = np.empty(len(lines) + 2 * len(toolpath.breaks), dtype=object)
        breaks = np.asarray(toolpath.breaks, dtype=np.int64)
        at = np.arange(len(lines)) + 2 * np.searchsorted(breaks, np.arange(len(lines)),
                                                         side="right")
        out[at] = lines
        out[at[breaks] - 2] = ["G1 " + ups[i] for i in ends[:-1]]
        out[at[breaks] - 1] = ["G0 " + ups[i] for i in starts[1:]]
        body = "\n".join(out.tolist()) + "\n"
    if joints is not None:
        first = (f"G0 {' '.join(ups[0].split()[3:])}\n"  # turn the table first, then move
                 f"G0 {' '.join(ups[0].split()[:3])}\n")
    else:
        first = f"G0 {ups[0]}\n"
    return _header(toolpath, settings, joints) + first + body + f"G1 {ups[ends[-1]]}\n"


def _lines(rows: np.ndarray, decimals: list[int], fmt: str) -> str:
    """Each row through ``fmt``, one a line, rounded first so that no ``-0.0000`` is written."""
    rounded = np.column_stack([np.round(rows[:, k], d) + 0.0 for k, d in enumerate(decimals)])
    buf = io.StringIO()
    np.savetxt(buf, rounded, fmt=fmt)
    return buf.getvalue()


def _feed(feed: float) -> str:
    """A feed with at most 3 decimals, no trailing zeros."""
    return f"{round(feed, 3):.3f}".rstrip("0").rstrip(".")


def _header(toolpath: Toolpath, settings: FiveAxisSettings, joints) -> str:
    surface = toolpath.surface
    pose = settings.pose
    c = settings.rotary_center
    lines = [
        (f"meshmap 5-axis G-code: {toolpath.name} on the {surface.label},"
         f" {surface.map_name} map"),
        (f"samples {len(toolpath)}, pieces {len(toolpath.breaks) + 1},"
         f" length {toolpath.length_3d:.6g}"),
        (f"tool tip: the surface point + standoff {pose.standoff:g} along the outward normal;"
         f" lead {pose.lead_deg:g} deg, tilt {pose.tilt_deg:g} deg"),
        (f"feed {settings.feed:g} per minute; retract {settings.retract:g} along the tool"
         " before and after each piece; lengths in the surface's unit (G21: mm)"),
    ]
    if joints is not None:
        a, cc = np.degrees(joints.a), np.degrees(joints.c)
        lines += [
            ("kinematics ac-table: table-table; A tilts the table about machine X, C turns it"
             " about the table's Z; both right-handed, through the rotary centre"
             f" X{c[0]:g} Y{c[1]:g} Z{c[2]:g}; tool vector machine +Z"),
            (f"A {a.min():.4f} .. {a.max():.4f} deg, C {cc.min():.4f} .. {cc.max():.4f} deg;"
             f" samples in the singular cone of {settings.singular_deg:g} deg [C interpolated]"
             f" {int(joints.singular.sum())}, largest tool direction error"
             f" {math.degrees(float(joints.deviation.max())):.3g} deg"),
        ]
    else:
        lines.append("kinematics tool-vector: X Y Z the tool tip in part coordinates, I J K the"
                     " unit tool vector from the tip towards the holder")
    head = "".join(f"({_comment(text)})\n" for text in lines)
    return head + "G21 G90 G94\n"


def _comment(text: str) -> str:
    """Text safe inside a parenthesised comment."""
    return text.replace("(", "[").replace(")", "]")
