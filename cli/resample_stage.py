"""Export stage: resample the path to a chord tolerance and a longest segment, for every
writer (CSV, PLY, G-code, ...)."""

from __future__ import annotations

import argparse

from meshmap.limits import MAX_PATH_SAMPLES


def add_args(p: argparse.ArgumentParser) -> None:
    """``--max-deviation``, ``--max-segment``."""
    g = p.add_argument_group("resampling (every output gets the resampled path)")
    g.add_argument("--max-deviation", type=float, metavar="TOL",
                   help="add samples until the path on the surface stays within TOL of every"
                        " chord between samples (in the surface's length unit)")
    g.add_argument("--max-segment", type=float, metavar="L",
                   help="add samples until no chord between samples is longer than L"
                        f" (the samples made: at most {MAX_PATH_SAMPLES:,})")


def _values(args: argparse.Namespace) -> tuple[float | None, float | None]:
    import math

    from meshmap.errors import ParameterError

    out = []
    for option in ("max_deviation", "max_segment"):
        value = getattr(args, option, None)
        if value is not None and not (math.isfinite(value) and value > 0):
            raise ParameterError(f"--{option.replace('_', '-')} must be a length > 0, got"
                                 f" {value!r}")
        out.append(value)
    return out[0], out[1]


def options(args: argparse.Namespace) -> dict:
    """No writer settings; the values are checked here, before the work."""
    _values(args)
    return {}


def prepare(args: argparse.Namespace, toolpath):
    """The path resampled to the tolerances given (the same path without them)."""
    from meshmap.resample import resample

    max_deviation, max_segment = _values(args)
    return resample(toolpath, max_deviation=max_deviation, max_segment=max_segment)
