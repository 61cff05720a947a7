"""``meshmap demo``: the paper's experiment, a spiral on the 38.1 mm hemisphere."""

from __future__ import annotations

import argparse
import os

NAME = "demo"
HELP = "map a spiral onto the paper's 38.1 mm hemisphere and write CSV and PLY"
EPILOG = """examples:
  meshmap demo                  writes meshmap-demo/spiral-hemisphere.{csv,ply}
  meshmap demo -o out --json
"""


def add_args(p: argparse.ArgumentParser) -> None:
    """Options of ``meshmap demo``."""
    p.add_argument("-o", "--output-dir", default="meshmap-demo", metavar="DIR",
                   help="directory for the outputs (created; default meshmap-demo)")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    from meshmap.cli.stages import add_stage_args

    add_stage_args(p)


def run(args: argparse.Namespace) -> int:
    """Spiral (alpha = 1 mm, omega = 1, theta 0..6pi, 130 samples) on the top of R = 38.1 mm."""
    import math

    from meshmap import make_pattern, make_surface, map_pattern
    from meshmap.cli.output import write_and_report
    from meshmap.errors import InputError
    from meshmap.export import WRITERS

    surface = make_surface("sphere", {"R": 38.1})  # stereographic, unit scale at the top
    pattern = make_pattern("spiral", {"alpha": 1.0, "omega": 1.0})
    path = map_pattern(surface, pattern, (0.0, 6 * math.pi), samples=130)
    try:
        os.makedirs(args.output_dir, exist_ok=True)
    except OSError as err:
        raise InputError(f"cannot create {args.output_dir}: {err.strerror}") from None
    base = os.path.join(args.output_dir, "spiral-hemisphere")
    write_and_report(path, [(WRITERS["csv"], base + ".csv"), (WRITERS["ply"], base + ".ply")],
                     args)
    return 0
