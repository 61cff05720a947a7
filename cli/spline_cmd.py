"""``meshmap spline``: a smooth path on a surface through measured 3D points."""

from __future__ import annotations

import argparse
import sys

from meshmap.cli.map_cmd import add_output_args, add_surface_args, outputs, write_outputs
from meshmap.cli.options import parse_assignments, parse_point

NAME = "spline"
HELP = "fit a cubic spline on a surface through 3D points (CSV x,y,z) and write the path"
EPILOG = """examples:
  meshmap spline points.csv --surface cone                 parameters estimated from the points
  meshmap spline points.csv --surface cone --param a=1 --csv path.csv --ply path.ply
  meshmap spline loop.csv --surface cylinder --param a=20 --closed --spacing 0.5 --json
  meshmap spline probes.csv --surface surface.json --project --knots centripetal

The points are projected onto the surface (each offset is reported; offsets above --tolerance
are refused unless --project), back-projected to flat coordinates in a chart that keeps them
clear of seams and singular points, interpolated by a cubic spline in (u, v) and mapped back:
the path lies on the surface and passes through the (projected) points, which are among the
samples. Without --param, the family's parameters are estimated from the points, with the
surface in standard position.
"""


def add_args(p: argparse.ArgumentParser) -> None:
    """Options of ``meshmap spline``."""
    p.add_argument("points", metavar="POINTS.csv", help="x,y,z rows (header optional)")
    add_surface_args(
        p,
        param_help="surface parameter (repeatable); those not given are estimated",
        map_help="map whose flat coordinates carry the spline (default auto)",
        center_help="chart centre (default: where the points stay clearest of the chart's"
                    " singular points)",
    )
    p.add_argument("--knots", choices=("chord", "centripetal"), default="chord",
                   help="spline parameter: chord length (default) or centripetal")
    p.add_argument("--bc", choices=("not-a-knot", "natural", "clamped"), default=None,
                   help="end conditions of an open spline (default not-a-knot)")
    p.add_argument("--closed", action="store_true", help="close the path (periodic spline)")
    group = p.add_mutually_exclusive_group()
    group.add_argument("--samples", type=int, help="total samples (default 20 per interval)")
    group.add_argument("--spacing", type=float,
                       help="largest distance between samples, measured on the surface")
    p.add_argument("--tolerance", type=float,
                   help="largest accepted offset of a point from the surface"
                        " (default 1e-3 of the points' extent)")
    p.add_argument("--project", action="store_true",
                   help="accept points farther than --tolerance (projected; offsets reported)")
    add_output_args(p)


def run(args: argparse.Namespace) -> int:
    """Read, (estimate,) fit, report, write."""
    from meshmap.build import surface_from_option
    from meshmap.errors import ParameterError
    from meshmap.tables import read_points
    from meshmap.spline import fit_spline

    if args.closed and args.bc:
        raise ParameterError("--closed makes a periodic spline; --bc does not apply")
    targets = outputs(args)
    points = read_points(args.points)
    params = parse_assignments(args.param, "--param")
    estimated = None
    if not args.surface.lower().endswith(".json"):
        from meshmap.surfaces import shape_class

        specs = shape_class(args.surface).PARAMS
        missing = [p.name for p in specs if p.name not in params and p.default_from is None]
        if missing or not params:  # estimate what was not given, keeping what was
            from meshmap.fitting.standard import estimate_report

            estimated = estimate_report(args.surface, points, fixed=params or None)
            params = estimated["params"]
    surface = surface_from_option(args.surface, params, map=args.map,
                                  chart_center=parse_point(args.center, "--center"))
    path = fit_spline(surface, points, knots=args.knots, bc=args.bc or "not-a-knot",
                      closed=args.closed, samples=args.samples, spacing=args.spacing,
                      tolerance=args.tolerance, project=args.project,
                      keep_chart=args.center is not None)
    write_and_report(path, targets, args.json, estimated)
    return 0


def spline_report(path, estimated: dict | None) -> dict:
    """The JSON report of a spline path."""
    surface = path.surface.describe()
    report = {
        "surface": {k: surface[k] for k in ("type", "params", "rotation", "center")},
        "params_estimated": estimated is not None,
        "map": path.surface.map_name,
        "map_kind": path.surface.map_kind,
        "chart": path.chart_note,
        "chart_center": surface["chart_center"],
        "knots": path.knots,
        "bc": path.bc,
        "closed": path.closed,
        "points": [
            {"input": p.tolist(), "projected": q.tolist(), "offset": float(d), "t": float(t)}
            for p, q, d, t in zip(path.input_points, path.projected, path.offsets, path.knot_t)
        ],
        "max_offset": float(path.offsets.max()),
        "length_3d": path.length_3d,
        "max_turn_deg": path.max_turn_deg,
        "samples": int(len(path.t)),
    }
    if estimated is not None:
        report["estimate"] = {"rms": estimated["rms"], "max_offset": estimated["max_offset"]}
    return report


def write_and_report(path, targets, as_json: bool, estimated: dict | None) -> None:
    """Write every output atomically, then print the summary or JSON."""
    from meshmap.export import dumps, path_columns, polyline_ply, table_csv

    report = spline_report(path, estimated)
    render = {
        "csv": lambda: table_csv(path_columns(path.points, path.normals, path.uv, path.t, "t")),
        "ply": lambda: polyline_ply(path.points, path.normals,
                                    f"meshmap spline on the {report['surface']['type']}"),
        "json": lambda: dumps(report),
    }
    report["outputs"] = write_outputs(targets, render)
    if as_json:
        sys.stdout.write(dumps(report))
        return
    s = report["surface"]
    params = ", ".join(f"{k}={v:g}" for k, v in s["params"].items())
    lines = [
        f"spline through {len(report['points'])} points on the {s['type']} ({params}"
        f"{', estimated from the points' if estimated else ''})",
        f"  chart       {report['chart']}",
        f"  points      largest offset from the surface {report['max_offset']:.3g}",
        f"  path        {report['samples']} samples, length {report['length_3d']:.6g},"
        f" sharpest turn {report['max_turn_deg']:.3g} deg"
        f" ({report['bc']}{', closed' if report['closed'] else ''}, {report['knots']} knots)",
    ]
    if estimated:
        lines.append(f"  estimate    rms distance of the points {estimated['rms']:.3g}")
    if report["outputs"]:
        lines.append(f"  wrote       {', '.join(report['outputs'])}")
    sys.stdout.write("\n".join(lines) + "\n")
