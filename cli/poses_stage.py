"""Export stage of the tool's pose: ``--poses`` and ``--gcode-5axis`` settings.

The options place the tool against the surface (``--standoff``, ``--lead-angle``,
``--tilt-angle``, shared by both files) and describe the 5-axis machine (``--kinematics``,
``--rotary-center``, ``--tool-feed``, ``--tool-retract``, ``--singular-angle``,
``--a-branch``). The path is not changed; with either file, the report gains ``tool_poses``
(and ``gcode_5axis``).
"""

from __future__ import annotations

import argparse
import math
import warnings

#: The options of this stage (argparse destinations), to tell whether any was given.
_POSE_OPTIONS = ("standoff", "lead_angle", "tilt_angle")
_MACHINE_OPTIONS = ("kinematics", "rotary_center", "tool_feed", "tool_retract",
                    "singular_angle", "a_branch")


def add_args(p: argparse.ArgumentParser) -> None:
    """The options, in a group of their own."""
    g = p.add_argument_group("tool poses and 5-axis G-code (--poses, --gcode-5axis)")
    g.add_argument("--standoff", type=float, metavar="D",
                   help="tool tip D off the surface along the outward normal (default 0)")
    g.add_argument("--lead-angle", type=float, metavar="DEG",
                   help="lead: the holder leans forward along the travel by DEG (default 0;"
                        " -90 < DEG < 90)")
    g.add_argument("--tilt-angle", type=float, metavar="DEG",
                   help="tilt: the holder leans to the right of the travel by DEG (default 0;"
                        " -90 < DEG < 90)")
    g.add_argument("--kinematics", choices=("ac-table", "tool-vector"),
                   help="5-axis G-code form: ac-table (G1 X Y Z A C, a table-table A/C"
                        " machine; the default) or tool-vector (G1 X Y Z I J K)")
    g.add_argument("--rotary-center", metavar="X,Y,Z",
                   help="where the A and C axes cross, in part coordinates (default 0,0,0)")
    g.add_argument("--tool-feed", type=float, metavar="F",
                   help="5-axis feed, length per minute (default 1000)")
    g.add_argument("--tool-retract", type=float, metavar="D",
                   help="back off D along the tool before and after each piece (default 5)")
    g.add_argument("--singular-angle", type=float, metavar="DEG",
                   help="within DEG of vertical, C is interpolated, not solved (ac-table;"
                        " default 0: only a vertical tool)")
    g.add_argument("--a-branch", choices=("positive", "negative"),
                   help="sign of A at the start (ac-table; default positive)")


def _settings(args: argparse.Namespace):
    from meshmap.cli.options import parse_point
    from meshmap.export.gcode_5axis import FiveAxisSettings
    from meshmap.machine.poses import PoseSettings

    def given(name: str, default: float) -> float:
        value = getattr(args, name, None)
        return default if value is None else value

    pose = PoseSettings(standoff=given("standoff", 0.0), lead_deg=given("lead_angle", 0.0),
                        tilt_deg=given("tilt_angle", 0.0))
    centre = parse_point(getattr(args, "rotary_center", None), "--rotary-center")
    machine = FiveAxisSettings(
        kinematics=getattr(args, "kinematics", None) or "ac-table",
        rotary_center=tuple(centre) if centre else (0.0, 0.0, 0.0),
        feed=given("tool_feed", 1000.0), retract=given("tool_retract", 5.0),
        singular_deg=given("singular_angle", 0.0),
        negative_a=getattr(args, "a_branch", None) == "negative", pose=pose)
    return pose, machine


def options(args: argparse.Namespace) -> dict[str, object]:
    """``{"poses": PoseSettings, "gcode-5axis": FiveAxisSettings}``, checked."""
    pose, machine = _settings(args)
    return {"poses": pose, "gcode-5axis": machine}


def prepare(args: argparse.Namespace, toolpath):
    """The path with ``tool_poses`` (and ``gcode_5axis``) in its report when either file is
    written; the same path otherwise (with a warning for options that then do nothing)."""
    poses_file = getattr(args, "poses", None)
    gcode_file = getattr(args, "gcode_5axis", None)
    _warn_unused(args, _POSE_OPTIONS, poses_file or gcode_file, "--poses or --gcode-5axis")
    _warn_unused(args, _MACHINE_OPTIONS, gcode_file, "--gcode-5axis")
    if not (poses_file or gcode_file):
        return toolpath
    import numpy as np

    from meshmap.machine.poses import tool_poses

    pose, machine = _settings(args)
    poses = tool_poses(toolpath, pose)
    report: dict = {"tool_poses": {**pose.as_dict(),
                                   "x_from_neighbours": int(poses.borrowed.sum())}}
    if gcode_file:
        entry: dict = {"kinematics": machine.kinematics, "feed": machine.feed,
                       "retract": machine.retract}
        if machine.kinematics == "ac-table":
            from meshmap.machine.kinematics import ac_table_inverse

            j = ac_table_inverse(poses.positions, poses.tool_vectors, machine.rotary_center,
                                 along=toolpath.parameter, singular_deg=machine.singular_deg,
                                 negative_a=machine.negative_a)
            a, c = np.degrees(j.a), np.degrees(j.c)
            entry.update({
                "rotary_center": list(machine.rotary_center),
                "singular_angle_deg": machine.singular_deg,
                "A_deg": [float(a.min()), float(a.max())],
                "C_deg": [float(c.min()), float(c.max())],
                "singular_samples": int(j.singular.sum()),
                "max_direction_error_deg": math.degrees(float(j.deviation.max())),
            })
        report["gcode_5axis"] = entry
    return toolpath.with_report(**report)


def _warn_unused(args: argparse.Namespace, names: tuple[str, ...], used: object,
                 files: str) -> None:
    given = ["--" + n.replace("_", "-") for n in names if getattr(args, n, None) is not None]
    if given and not used:
        warnings.warn(f"{', '.join(given)} change nothing without {files}", stacklevel=3)
