"""``meshmap printers``: the printer profiles G-code can be written for."""

from __future__ import annotations

import argparse
import sys

NAME = "printers"
HELP = "list the printer profiles for --printer (or show one in full)"
EPILOG = """examples:
  meshmap printers
  meshmap printers lulzbot-taz5          one profile, its start and end code included
  meshmap printers my-printer.toml --json

A profile file is TOML: the keys it gives replace those of its base (base = "NAME", default
generic-marlin); see docs/gcode.md.
"""


def add_args(p: argparse.ArgumentParser) -> None:
    """Options of ``meshmap printers``."""
    p.add_argument("printer", nargs="?", metavar="NAME|FILE.toml",
                   help="show this profile in full (default: list the built-in ones)")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")


def _line(d: dict) -> str:
    bed = " x ".join(f"{v:g}" for v in d["bed"])
    return (f"bed {bed} mm, nozzle {d['nozzle_diameter']:g}, filament"
            f" {d['filament_diameter']:g}, bead {d['line_width']:g} x {d['layer_height']:g} mm;"
            f" feeds {d['feed']:g} / {d['travel_feed']:g} / {d['z_feed']:g} mm/min;"
            f" {d['extrusion']} E")


def run(args: argparse.Namespace) -> int:
    """Print the profiles, or one in full."""
    from meshmap.export.json import dumps
    from meshmap.printing.profiles import builtin_names, load_profile

    if args.printer:
        d = load_profile(args.printer).as_dict()
        if args.json:
            sys.stdout.write(dumps({"printer": d}))
            return 0
        lines = [f"{d['name']}: {d['description']} ({d['source']})", "  " + _line(d),
                 f"  retract {d['retract']:g} mm at {d['retract_feed']:g} mm/min, travel"
                 f" clearance {d['travel_clearance']:g} mm",
                 "  origin " + ("the bed's centre in X and Y, 0 in Z" if d["origin"] is None
                                else ", ".join(f"{v:g}" for v in d["origin"]))]
        for key in ("start_gcode", "end_gcode"):
            lines.append(f"  {key.replace('_', ' ')}:")
            lines += ["    " + line for line in d[key].strip().splitlines()]
        sys.stdout.write("\n".join(lines) + "\n")
        return 0
    profiles = [load_profile(name).as_dict() for name in builtin_names()]
    if args.json:
        sys.stdout.write(dumps({"printers": profiles}))
        return 0
    w = max(len(d["name"]) for d in profiles)
    lines = []
    for d in profiles:
        lines += [f"{d['name']:<{w}}  {d['description']}", f"{'':<{w}}  {_line(d)}"]
    lines.append("")
    lines.append("Use one with --printer NAME, or a TOML file of your own (--printer FILE.toml);"
                 " 'meshmap printers NAME' shows one in full.")
    sys.stdout.write("\n".join(lines) + "\n")
    return 0
