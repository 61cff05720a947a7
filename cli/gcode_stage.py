"""Export stage: the G-code settings (printer profile, bead, feeds, offsets, layers), checked
before the work, and the job checked against the machine before anything is written."""

from __future__ import annotations

import argparse

#: Options that override a profile key, by key (the option is ``--`` + the key with hyphens).
PROFILE_OPTIONS = {
    "nozzle_diameter": "the nozzle's diameter, mm",
    "filament_diameter": "the filament's diameter, mm (e.g. 1.75, or 2.85 for '3 mm')",
    "line_width": "the bead's width, mm",
    "layer_height": "the bead's height, and the step between layers, mm",
    "feed": "printing feed, mm/min",
    "travel_feed": "horizontal travel feed, mm/min",
    "z_feed": "vertical travel feed (lifts, descents), mm/min",
    "retract": "filament pulled back before each travel and pushed again after it, mm"
               " (0: none)",
    "retract_feed": "retraction feed, mm/min",
    "travel_clearance": "how far above the highest surface point under a travel the nozzle"
                        " passes, mm",
}


def add_args(p: argparse.ArgumentParser) -> None:
    """The "G-code" argument group."""
    from meshmap.limits import MAX_GCODE_MOVES
    from meshmap.printing.settings import MAX_DECIMALS, MAX_LAYERS

    g = p.add_argument_group(
        "G-code (for --gcode FILE or -o FILE.gcode; 'meshmap printers' lists the profiles;"
        " every value defaults to the printer's)")
    g.add_argument("--printer", metavar="NAME|FILE.toml", default="generic-marlin",
                   help="a printer profile: generic-marlin (default), lulzbot-taz5, or a TOML"
                        " file of your own")
    g.add_argument("--extrusion", choices=("absolute", "relative"),
                   help="E values relative (M83, the profiles' default) or absolute (M82)")
    g.add_argument("--start-gcode", metavar="FILE",
                   help="code before the job (heating, homing) instead of the profile's")
    g.add_argument("--end-gcode", metavar="FILE",
                   help="code after the job instead of the profile's")
    g.add_argument("--bed", metavar="X,Y,Z", help="the machine's volume, mm, from 0 on each axis")
    g.add_argument("--origin", metavar="X,Y,Z",
                   help="machine coordinates of the model's origin (default: the bed's centre"
                        " in X and Y, 0 in Z)")
    for key, text in PROFILE_OPTIONS.items():
        unit = "MM/MIN" if text.endswith("mm/min") else "MM"
        g.add_argument("--" + key.replace("_", "-"), type=float, metavar=unit, help=text)
    g.add_argument("--e-per-mm", type=float, metavar="E",
                   help="filament per mm of path (default: line width x layer height over the"
                        " filament's cross-section)")
    g.add_argument("--z-offset", type=float, metavar="MM",
                   help="the nozzle tip's distance from the surface in the first layer"
                        " (default one layer height)")
    g.add_argument("--offset-along", choices=("z", "normal"), default="z",
                   help="offset the tip along +Z (default) or along the surface normal"
                        " (turned towards the nozzle)")
    g.add_argument("--layers", type=int, default=1, metavar="N",
                   help=f"print the path N times, each a layer height further out (default 1,"
                        f" at most {MAX_LAYERS:,}; samples x layers at most"
                        f" {MAX_GCODE_MOVES:,})")
    g.add_argument("--decimals", type=int, default=4, metavar="N",
                   help=f"decimals of positions and feeds (default 4, 1 to {MAX_DECIMALS}; E"
                        " takes two more)")


def _read_code(path: str, option: str) -> str:
    """The text of a start or end code file, at most :data:`MAX_CODE_BYTES`."""
    from meshmap.printing.profiles import MAX_CODE_BYTES
    from meshmap.tables import _read_text

    return _read_text(path, f"{option} {path}", max_bytes=MAX_CODE_BYTES)


def options(args: argparse.Namespace) -> dict:
    """``{"gcode": GcodeSettings}`` from the options, checked."""
    from meshmap.cli.options import parse_point
    from meshmap.printing.settings import gcode_settings

    overrides = {key: getattr(args, key, None) for key in PROFILE_OPTIONS}
    overrides["extrusion"] = getattr(args, "extrusion", None)
    overrides["bed"] = parse_point(getattr(args, "bed", None), "--bed")
    sources = {}
    for key in ("start_gcode", "end_gcode"):
        path = getattr(args, key, None)
        if path is not None:
            overrides[key] = _read_code(path, "--" + key.replace("_", "-"))
            sources[key] = path
    settings = gcode_settings(
        getattr(args, "printer", None) or "generic-marlin", overrides=overrides,
        origin=parse_point(getattr(args, "origin", None), "--origin"),
        e_per_mm=getattr(args, "e_per_mm", None), z_offset=getattr(args, "z_offset", None),
        offset_along=getattr(args, "offset_along", None) or "z",
        layers=getattr(args, "layers", 1), decimals=getattr(args, "decimals", 4),
        start_source=sources.get("start_gcode"), end_source=sources.get("end_gcode"))
    return {"gcode": settings}


def inputs(args: argparse.Namespace) -> list[str]:
    """The files the G-code options read: a profile file, the start and end code."""
    from meshmap.printing.profiles import is_profile_file

    printer = getattr(args, "printer", None)
    out = [printer] if printer and is_profile_file(printer) else []
    return out + [f for f in (getattr(args, "start_gcode", None),
                              getattr(args, "end_gcode", None)) if f]


def wants_gcode(args: argparse.Namespace) -> bool:
    """Whether the command writes G-code (``--gcode FILE`` or ``-o FILE.gcode``)."""
    from meshmap.export import WRITERS

    suffixes = WRITERS["gcode"].suffixes
    return bool(getattr(args, "gcode", None)) or any(
        str(o).lower().endswith(suffixes) for o in getattr(args, "output", None) or [])


def prepare(args: argparse.Namespace, toolpath):
    """When G-code is written: the job checked (the machine's volume, folding offsets, the
    limits) and its account added to the report as ``gcode``; else the same path."""
    if not wants_gcode(args):
        return toolpath
    from meshmap.printing.program import build_program

    program = build_program(toolpath, options(args)["gcode"])
    return toolpath.with_report(gcode=program.summary())
