"""Export stage: nozzle clearance for 3-axis printing (:mod:`meshmap.clearance`).

With ``--nozzle-half-angle`` the path's report gets ``clearance`` (where a vertical nozzle's
cone meets the surface) and ``clearance_check`` (how finely that was checked); collisions are
warned about in one line, or refused with ``--strict-clearance``.
"""

from __future__ import annotations

import argparse
import math
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from meshmap.toolpath import Toolpath

#: meshmap.clearance's defaults, written here because importing it loads numpy, which
#: ``meshmap --help`` must not (a test checks they agree).
DEFAULT_RESOLUTION = 300
MAX_RESOLUTION = 2000


def add_args(p: argparse.ArgumentParser) -> None:
    """The "nozzle clearance" options."""
    g = p.add_argument_group(
        "nozzle clearance",
        "where a vertical nozzle (a cone, tip down, at each sample) meets the surface:"
        " locally (the surface tilts more than 90 - DEG degrees) or globally (another part"
        " of the surface, e.g. the rim of a bowl, enters the cone); see docs/clearance.md")
    g.add_argument("--nozzle-half-angle", type=float, metavar="DEG",
                   help="the nozzle cone's half angle, 0 to 90 degrees (both excluded);"
                        " turns the check on")
    g.add_argument("--nozzle-length", type=float, metavar="L",
                   help="the cone's length above the tip, in the surface's unit (> 0;"
                        " needed with --nozzle-half-angle)")
    g.add_argument("--clearance-resolution", type=int, metavar="N",
                   help="cells along the larger side of the surface mesh the check uses"
                        f" (default {DEFAULT_RESOLUTION}, 8 to {MAX_RESOLUTION:,}); finer"
                        " finds shallower intrusions")
    g.add_argument("--strict-clearance", action="store_true",
                   help="refuse (exit 2, nothing written) when the nozzle meets the surface")


def options(args: argparse.Namespace) -> dict:
    """Check the clearance options before the work; no writer takes settings from them."""
    from meshmap.errors import ParameterError

    angle = getattr(args, "nozzle_half_angle", None)
    if angle is None:
        for name, given in (("--nozzle-length", args.nozzle_length is not None),
                            ("--clearance-resolution", args.clearance_resolution is not None),
                            ("--strict-clearance", args.strict_clearance)):
            if given:
                raise ParameterError(f"{name} needs --nozzle-half-angle (the nozzle's cone)")
        return {}
    if args.nozzle_length is None:
        raise ParameterError("--nozzle-half-angle needs --nozzle-length (the cone's length"
                             " above the tip)")
    if not (math.isfinite(angle) and 0 < angle < 90):
        raise ParameterError(f"--nozzle-half-angle must be between 0 and 90 degrees (both"
                             f" excluded), got {angle:g}")
    if not (math.isfinite(args.nozzle_length) and args.nozzle_length > 0):
        raise ParameterError(f"--nozzle-length must be a length > 0, got {args.nozzle_length:g}")
    if args.clearance_resolution is not None:
        from meshmap.limits import check_count

        check_count(args.clearance_resolution, "--clearance-resolution", minimum=8,
                    limit=MAX_RESOLUTION)
    return {}


def prepare(args: argparse.Namespace, toolpath: Toolpath) -> Toolpath:
    """The path with its clearance report (the same path without --nozzle-half-angle)."""
    if getattr(args, "nozzle_half_angle", None) is None:
        return toolpath
    import warnings

    from meshmap.clearance import check_clearance
    from meshmap.errors import ParameterError

    options(args)
    found = check_clearance(toolpath, args.nozzle_half_angle, args.nozzle_length,
                            resolution=args.clearance_resolution or DEFAULT_RESOLUTION)
    report = found.as_dict()
    if report["violations"]:
        message = describe(report, len(toolpath), toolpath.parameter_name)
        if args.strict_clearance:
            raise ParameterError(f"{message}; refused (--strict-clearance)")
        warnings.warn(f"{message} (see 'clearance' in --json)", stacklevel=2)
    if not found.covered:
        warnings.warn("the clearance check's surface mesh stops within the nozzle's reach"
                      f" (margin {found.margin:.3g}): surface beyond it is not checked",
                      stacklevel=2)
    return toolpath.with_report(clearance=report, clearance_check=found.check_dict())


def describe(report: dict, samples: int, parameter: str = "theta") -> str:
    """``the nozzle (30 deg, length 10) meets the surface at 12 of 130 samples ...``: one
    line on a ``clearance`` report with violations."""
    first = report["ranges"][0]
    return (f"the nozzle ({report['nozzle_half_angle_deg']:g} deg, length"
            f" {report['nozzle_length']:g}) meets the surface at {report['violations']}"
            f" of {samples} samples ({report['local']} local, {report['global']} global), first at"
            f" {parameter} {first['start']:.6g} .. {first['end']:.6g} ({first['kind']})")
