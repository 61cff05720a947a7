"""``meshmap demo``: the paper's experiment end to end, from a scan to G-code."""

from __future__ import annotations

import argparse
import os

NAME = "demo"
HELP = "the paper's experiment: fit a scan, place the rose and the spiral, write G-code"
EPILOG = """examples:
  meshmap demo                  writes the files into meshmap-demo/
  meshmap demo -o out --json

The demo fits the shipped scan of the paper's 38.1 mm ball (its upper hemisphere), places
the paper's rose and spiral through the paper's way points on the fitted sphere (each way
point projected onto it, its offset reported), and writes for each pattern G-code for the
paper's printer (the lulzbot-taz5 profile of 'meshmap printers'; --printer takes another),
the path as PLY, the tool poses, a picture and a JSON report; report.json gathers it all.
The G-code, pose, picture and nozzle-clearance options of 'meshmap map' apply here too.
"""

#: What is written for each placed pattern: (writer, file name ending).
OUTPUTS = (("gcode", ".gcode"), ("ply", ".ply"), ("poses", "-poses.csv"), ("png", ".png"),
           ("json", ".json"))
#: The printer of the paper's experiment.
PRINTER = "lulzbot-taz5"


def add_args(p: argparse.ArgumentParser) -> None:
    """Options of ``meshmap demo``."""
    p.add_argument("-o", "--output-dir", default="meshmap-demo", metavar="DIR",
                   help="directory for the outputs (created; default meshmap-demo)")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    from meshmap.cli.stages import add_stage_args

    add_stage_args(p)
    p.set_defaults(printer=PRINTER)


def run(args: argparse.Namespace) -> int:
    """Fit, place, check, write all files or none, print what was done."""
    import sys

    from meshmap.cli.stages import prepare, stage_inputs, writer_options
    from meshmap.demo import paper_experiment
    from meshmap.errors import InputError
    from meshmap.export import WRITERS
    from meshmap.export.atomic import AtomicOutputs
    from meshmap.export.json import dumps
    from meshmap.printing.program import build_program

    options = writer_options(args)  # checked before the work
    if os.path.exists(args.output_dir) and not os.path.isdir(args.output_dir):
        raise InputError(f"{args.output_dir} is not a directory")
    experiment = paper_experiment()
    files, paths = [], {}
    report = {"scan": str(experiment.scan), "printer": args.printer,
              "fit": experiment.fit.as_dict()}
    files.append(("hemisphere-fit.json", dumps(report["fit"])))
    for name, placement in experiment.placements.items():
        path = prepare(args, placement.toolpath)
        path = path.with_report(gcode=build_program(path, options["gcode"]).summary())
        for writer, ending in OUTPUTS:
            files.append((name + ending, WRITERS[writer].render(path, options.get(writer))))
        paths[name] = path.as_dict()
    report["paths"] = paths
    files.append(("report.json", dumps(report)))
    created = not os.path.isdir(args.output_dir)
    try:
        os.makedirs(args.output_dir, exist_ok=True)
    except OSError as err:
        raise InputError(f"cannot create {args.output_dir}: {err.strerror}") from None
    try:
        out = AtomicOutputs(inputs=stage_inputs(args))
        for name, content in files:
            out.add(os.path.join(args.output_dir, name), content)
        report["outputs"] = out.commit()
    except BaseException:
        if created:  # a failed demo leaves nothing, not even its folder
            os.rmdir(args.output_dir)
        raise
    sys.stdout.write(dumps(report) if args.json else _summary(report))
    return 0


def _summary(r: dict) -> str:
    """What the demo did, for people."""
    from meshmap.cli.output import clearance_lines, num

    f = r["fit"]
    s = f["surface"]
    centre = ", ".join(f"{c:.3g}" for c in s["center"])
    lines = [f"fitted {f['points']:,} points of {os.path.basename(r['scan'])}: a {f['family']}"
             f" R = {s['params']['R']:.5g} at ({centre}), rms {f['rms']:.3g},"
             f" {f['inliers']:,} inliers"]
    for name, p in r["paths"].items():
        offsets = [w["offset"] for w in p["placement"]["waypoints"]]
        g = p["gcode"]
        lines.append(
            f"{name:7s} through {len(offsets)} way points (projected, offsets up to"
            f" {max(offsets):.3g} mm): ||K||^2 {num(p['placement']['norm2'], '.6g')},"
            f" {p['samples']} samples, {p['length_3d']:.4g} mm on the surface;"
            f" G-code {g['filament_length']:.4g} mm of filament,"
            f" about {g['time']:.0f} s")
        lines += clearance_lines(p)
    lines.append(f"wrote {len(r['outputs'])} files into {os.path.dirname(r['outputs'][0]) or '.'}")
    return "\n".join(lines) + "\n"
