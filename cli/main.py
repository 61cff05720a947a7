"""Entry point of the ``meshmap`` command.

Each subcommand module has ``NAME``, ``HELP``, ``EPILOG``, ``add_args(parser)`` and
``run(args) -> int``. Heavy imports happen inside ``run`` so ``meshmap --help`` is instant.
Errors the user can fix print one line, ``meshmap: error: ...``, and exit with code 2.
"""

from __future__ import annotations

import argparse
import re
import sys
import warnings

from meshmap import __version__
from meshmap.cli import (
    demo,
    fit_cmd,
    map_cmd,
    place_cmd,
    printers_cmd,
    spline_cmd,
    surfaces_cmd,
)

COMMANDS = (fit_cmd, map_cmd, place_cmd, spline_cmd, surfaces_cmd, printers_cmd, demo)

EPILOG = """examples:
  meshmap demo                                  spiral on the paper's 38.1 mm hemisphere
  meshmap surfaces                              surfaces, their parameters and maps
  meshmap fit scan.ply -o surface.json          what surface a scan is, and where
  meshmap map --surface sphere --param R=38.1 --pattern spiral --theta 0:6pi \\
              --csv path.csv --ply path.ply
  meshmap map --surface cone --param a=1 --map develop --pattern rose \\
              --pattern-param alpha=0.5 --json
  meshmap place --surface sphere --param R=38.1 --pattern spiral --transform similarity \\
              --waypoints data/waypoints/paper-sphere-spiral.csv --project-waypoints
  meshmap spline points.csv --surface cone --csv path.csv
"""


class _Parser(argparse.ArgumentParser):
    """argparse, with errors on one line in meshmap's format, and values that begin with a
    minus sign taken as values (``--theta -pi:pi``, ``--center -20,0,30``), not options."""

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        # argparse takes "-10:50" for an option (only plain negative numbers are values);
        # no meshmap option begins with a digit, a dot or pi
        self._negative_number_matcher = re.compile(r"^-(\d|\.\d|pi|tau|\u03c0)")

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"meshmap: error: {message} (see '{self.prog} --help')\n")


def build_parser() -> argparse.ArgumentParser:
    """The full argument parser (cheap: no numerical imports)."""
    parser = _Parser(
        prog="meshmap",
        description="Lay 2D patterns onto curved 3D surfaces with the least distortion.",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"meshmap {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    for module in COMMANDS:
        p = sub.add_parser(
            module.NAME,
            help=module.HELP,
            description=module.HELP,
            epilog=module.EPILOG,
            formatter_class=argparse.RawDescriptionHelpFormatter,
        )
        module.add_args(p)
        p.add_argument("--debug", action="store_true", help="show tracebacks on errors")
        p.set_defaults(func=module.run)
    return parser


def _warn_one_line(message, category, filename, lineno, file=None, line=None) -> None:
    print(f"meshmap: warning: {message}", file=sys.stderr)


def main(argv: list[str] | None = None) -> int:
    """Run the ``meshmap`` command; returns the exit code."""
    args = build_parser().parse_args(argv)
    from meshmap.errors import MeshmapError

    warnings.showwarning = _warn_one_line
    try:
        return int(args.func(args) or 0)
    except MeshmapError as err:
        if args.debug:
            raise
        print(f"meshmap: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("meshmap: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
