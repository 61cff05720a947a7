"""``meshmap spline``: a smooth path on a surface through measured 3D points."""

from __future__ import annotations

import argparse

from meshmap.cli.options import (
    add_output_args,
    add_surface_args,
    is_surface_file,
    output_targets,
    parse_assignments,
    parse_point,
    run_on_surface,
    surface_inputs,
)
from meshmap.cli.output import (
    clearance_lines,
    mesh_lines,
    outputs_line,
    surface_line,
    write_and_report,
)
from meshmap.cli.stages import stage_inputs
from meshmap.limits import MAX_PATH_SAMPLES

NAME = "spline"
HELP = "fit a cubic spline on a surface through 3D points (CSV x,y,z) and write the path"
EPILOG = """examples:
  meshmap spline points.csv --surface cone                 parameters estimated from the points
  meshmap spline points.csv --surface cone --param a=1 --csv path.csv --ply path.ply
  meshmap spline loop.csv --surface cylinder --param a=20 --closed --spacing 0.5 --json
  meshmap spline probes.csv --surface surface.json --project --knots centripetal
  meshmap spline probes.csv --surface blade.stl --project --csv path.csv
  meshmap spline probes.csv --surface cylinder --project --within 0.1 --json

The points are projected onto the surface (each offset is reported; offsets above --tolerance
are refused unless --project), back-projected to flat coordinates in a chart that keeps them
clear of seams and singular points, interpolated by a cubic spline in (u, v) and mapped back:
the path lies on the surface and passes through the (projected) points, which are among the
samples. Without --param, the family's parameters are estimated from the points, with the
surface in standard position.

With --within TOL (or --within-file, one tolerance a point) the path need not pass through
the points: it is the spline of least bending energy whose nearest point to each projected
point is within TOL of it (3D distance, on the surface), solved as a convex program (cvxpy
with Clarabel); each point's deviation, the constraints that are active, and the bending
energy and sharpest turn beside the interpolating spline's are reported. TOL = 0 is the
interpolating spline.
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
    group.add_argument("--samples", type=int,
                       help="total samples (default 20 per interval; at most"
                            f" {MAX_PATH_SAMPLES:,})")
    group.add_argument("--spacing", type=float,
                       help="largest distance between samples, measured on the surface (the"
                            f" samples it makes at most {MAX_PATH_SAMPLES:,})")
    p.add_argument("--tolerance", type=float,
                   help="largest accepted offset of a point from the surface"
                        " (default 1e-3 of the points' extent)")
    p.add_argument("--project", action="store_true",
                   help="accept points farther than --tolerance (projected; offsets reported)")
    within = p.add_mutually_exclusive_group()
    within.add_argument("--within", type=float, metavar="TOL",
                        help="the smoothest path within this distance of every projected point"
                             " (instead of through them; 0: through them)")
    within.add_argument("--within-file", metavar="FILE",
                        help="like --within, one tolerance a point: a column (header optional:"
                             " within), a row for each row of POINTS.csv")
    add_output_args(p)


def run(args: argparse.Namespace) -> int:
    """Read, (estimate,) fit, report, write."""
    from meshmap.errors import ParameterError
    from meshmap.spline import fit_spline
    from meshmap.tables import read_points

    if args.closed and args.bc:
        raise ParameterError("--closed makes a periodic spline; --bc does not apply")
    inputs = [args.points, *surface_inputs(args), *stage_inputs(args),
              *([args.within_file] if args.within_file else [])]
    targets = output_targets(args, inputs)
    if args.within_file:
        points, within = read_within(args.points, args.within_file)
    else:
        points, within = read_points(args.points), args.within
    params = parse_assignments(args.param, "--param")
    estimated = None
    if not is_surface_file(args.surface):
        from meshmap.surfaces import shape_class

        specs = shape_class(args.surface).PARAMS
        missing = [p.name for p in specs if p.name not in params and p.default_from is None]
        if missing or not params:  # estimate what was not given, keeping what was
            from meshmap.fitting.standard import estimate_report

            estimated = estimate_report(args.surface, points, fixed=params or None)
            params = estimated["params"]
    from meshmap.mesh.build import points_reach

    def job(surface):
        return fit_spline(surface, points, knots=args.knots, bc=args.bc or "not-a-knot",
                          closed=args.closed, samples=args.samples, spacing=args.spacing,
                          tolerance=args.tolerance, project=args.project,
                          keep_chart=args.center is not None, within=within)

    centre = points.mean(axis=0)
    given = parse_point(args.center, "--center")
    path, mesh = run_on_surface(args, job, params=params, center=lambda: centre,
                                reach=points_reach(points, centre if given is None else given))
    extra: dict = {"params_estimated": estimated is not None}
    if mesh is not None:
        extra["mesh"] = mesh
    if estimated is not None:
        extra["estimate"] = {"rms": estimated["rms"], "max_offset": estimated["max_offset"]}
    write_and_report(path.with_report(**extra), targets, args, summarize=summary,
                     inputs=inputs)
    return 0


def read_within(points_file: str, within_file: str):
    """The finite points of the points file (as ``read_points`` reads them) and each one's
    tolerance, from a file of one a row (a row dropped for NaN drops its tolerance too)."""
    import numpy as np

    from meshmap.errors import InputError
    from meshmap.tables import drop_nonfinite, load_table

    table = load_table(points_file, ("x", "y", "z"), what="points file", min_rows=1)
    tol = load_table(within_file, ("within",), what="tolerance file").values[:, 0]
    if len(tol) != len(table.values):
        raise InputError(f"tolerance file {within_file!r} holds {len(tol)} rows for the"
                         f" {len(table.values)} rows of the points file")
    points = drop_nonfinite(table.values, table.label, table.where, min_rows=1, stacklevel=3)
    return points, tol[np.all(np.isfinite(table.values), axis=1)]


def summary(r: dict) -> str:
    """Human-readable summary of a spline report."""
    estimated = r.get("estimate")
    lines = [
        f"spline {'within' if r.get('within') else 'through'} {len(r['points'])} points on"
        f" {surface_line(r)}"
        f"{', parameters estimated from the points' if estimated else ''}",
        f"  chart       {r['chart']}",
        f"  points      largest offset from the surface {r['max_offset']:.3g}",
        f"  path        {r['samples']} samples, length {r['length_3d']:.6g},"
        f" sharpest turn {r['max_turn_deg']:.3g} deg"
        f" ({r['bc']}{', closed' if r['closed'] else ''}, {r['knots']} knots)",
    ]
    if estimated:
        lines.append(f"  estimate    rms distance of the points {estimated['rms']:.3g}")
    lines += within_lines(r)
    return "\n".join(lines + mesh_lines(r) + clearance_lines(r) + outputs_line(r)) + "\n"


def within_lines(r: dict) -> list[str]:
    """The summary of a spline within a tolerance (none for an interpolating one)."""
    w = r.get("within")
    if not w:
        return []
    tol = [p["within"] for p in r["points"]]
    lo, hi = min(tol), max(tol)
    tol_text = f"{hi:.3g}" if lo == hi else f"{lo:.3g} to {hi:.3g}"
    return [
        f"  within      tolerance {tol_text}: largest deviation {w['max_deviation']:.3g},"
        f" {w['active']} of {len(tol)} points on their tolerance (active)",
        f"  smoother    bending energy {w['bending_energy']:.4g}, the interpolating spline's"
        f" {w['bending_energy_interpolating']:.4g} ({w['smoother']:.3g}x);"
        f" sharpest turn {w['max_turn_deg']:.3g} deg, the interpolating spline's"
        f" {w['max_turn_deg_interpolating']:.3g} deg",
        f"  solver      {w['solver']} through cvxpy, {w['alternations']} solves,"
        f" {w['solver_seconds']:.2f} s",
    ]
