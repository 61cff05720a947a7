"""``meshmap place``: choose the planar transform K so the mapped pattern meets way points and
bounds (the paper's eqs. 23, 25 and 26), then write the path like ``meshmap map``."""

from __future__ import annotations

import argparse

from meshmap.cli.options import (
    add_output_args,
    add_pattern_args,
    add_surface_args,
    output_targets,
    parse_point,
    pattern_from_args,
    pattern_inputs,
    run_on_surface,
    surface_inputs,
)
from meshmap.cli.output import (
    clearance_lines,
    distortion_lines,
    mesh_lines,
    outputs_line,
    pattern_name,
    pieces_line,
    surface_line,
    write_and_report,
)
from meshmap.cli.stages import stage_inputs
from meshmap.limits import MAX_PATH_SAMPLES, MAX_SOLVER_SAMPLES, MAX_STARTS

NAME = "place"
HELP = "place a pattern on a surface: find K through way points and within bounds"
EPILOG = """examples:
  meshmap place --surface cylinder --param a=1 --pattern spiral --pattern-param omega=2 \\
                --theta 0:6pi --bounds z=-1:2 --bounds y=0.5:1
  meshmap place --surface paraboloid --param a=1 --pattern square_spiral \\
                --pattern-param omega=5 --theta 0:4pi \\
                --waypoints data/waypoints/paper-fig3-paraboloid.csv --project-waypoints
  meshmap place --surface sphere --param R=38.1 --pattern spiral \\
                --waypoints data/waypoints/paper-sphere-spiral.csv --project-waypoints \\
                --transform similarity --csv path.csv
  meshmap place --surface cone --param a=1 --pattern spiral \\
                --waypoints data/waypoints/paper-fig4-cone.csv --project-waypoints --json
  meshmap place --surface sphere --param R=38.1 --pattern rose \\
                --waypoints data/waypoints/paper-sphere-rose.csv --project-waypoints \\
                --waypoint-radius 0.5
  meshmap place --surface panel.stl --pattern rose --waypoints picked.csv \
                --project-waypoints --csv path.csv

K = [[M, T], [0, 1]] (the paper's eq. 9) places the pattern in the map's flat coordinates;
meshmap chooses it with the least ||K||^2 (--objective paper, eq. 23) or the
least change of shape (--objective shape) so that the path passes through every way point
(eq. 25, in any order unless --ordered) and its extremes meet the bounds (eq. 26: --bounds-mode
exact, the extremes equal the bounds; inside, the path stays within them). A bound at the
surface's own extreme (y=1 on a unit cylinder) means the path reaches that rim. Each goal's
miss is reported; the verdict is feasible (every goal met to 1e-9 of the surface's size),
infeasible, or over-determined (more equations than K's degrees of freedom: a way point counts
1, an exact bound side 1; affine K has 6, similarity 4, rigid 3). With --waypoint-radius R each
way point is passed within R instead (measured points are never exact): the least objective
for fixed thetas is a cone program, alternated with re-projections from the exact placement.
"""


def add_args(p: argparse.ArgumentParser) -> None:
    """Options of ``meshmap place``."""
    add_surface_args(p)
    add_pattern_args(p, "samples of the written path, evenly spaced along it on the surface,"
                        " plus the pattern's corners and each goal's theta (default 130, 2 to"
                        f" {MAX_PATH_SAMPLES:,})")
    goals = p.add_argument_group("goals")
    goals.add_argument("--waypoints", metavar="FILE",
                       help="x,y,z rows (header optional) the path must pass through")
    goals.add_argument("--bounds", action="append", metavar="AXIS=MIN:MAX",
                       help="bounds on a world coordinate, e.g. z=-1:2; either side may be empty"
                            " (y=0.5:); repeatable, each axis once")
    goals.add_argument("--bounds-mode", choices=("exact", "inside"), default="exact",
                       help="exact (default, the paper): the path's extremes equal the bounds;"
                            " inside: the path stays within them")
    goals.add_argument("--ordered", action="store_true",
                       help="visit the way points in the file's order along theta")
    goals.add_argument("--waypoint-tolerance", type=float, metavar="TOL",
                       help="largest accepted way point offset from the surface"
                            " (default 1e-3 of the surface's size)")
    goals.add_argument("--project-waypoints", action="store_true",
                       help="accept way points farther off than the tolerance (projected onto"
                            " the surface; offsets reported)")
    goals.add_argument("--waypoint-radius", type=float, metavar="R",
                       help="pass each way point within R (a length >= 0: the distance from"
                            " its projection to the nearest point of the path) with the least"
                            " objective, instead of exactly (0: exactly, as without it); affine"
                            " or similarity K, way points without bounds")
    solver = p.add_argument_group("solver")
    solver.add_argument("--transform", choices=("affine", "similarity", "rigid"),
                        default="affine",
                        help="family of K: affine (default, 6 degrees of freedom), similarity"
                             " (keeps the shape, 4) or rigid (shape and size, 3)")
    solver.add_argument("--objective", choices=("paper", "shape"), default="paper",
                        help="paper (default): least ||K||^2; shape: least change of shape")
    solver.add_argument("--seed", type=int, default=0,
                        help="seed of the solver's starts, >= 0 (same seed, same result;"
                             " default 0)")
    solver.add_argument("--starts", type=int, default=32, metavar="N",
                        help="starts of the search (default 32, at most"
                             f" {MAX_STARTS:,}; more find better placements among many local"
                             " optima, at a cost in time)")
    solver.add_argument("--solver-samples", type=int, default=2000, metavar="N",
                        help="samples that bracket the path's extremes (default 2000, 2 to"
                             f" {MAX_SOLVER_SAMPLES:,})")
    add_output_args(p)


def run(args: argparse.Namespace) -> int:
    """Read the goals, place, report, write."""
    from meshmap.placement import parse_bound, place, transform_family
    from meshmap.placement.within import check_radius
    from meshmap.tables import read_points

    inputs = surface_inputs(args) + pattern_inputs(args) + ([args.waypoints] if args.waypoints
                                                            else []) + stage_inputs(args)
    targets = output_targets(args, inputs)
    bounds = [parse_bound(text) for text in args.bounds or []]
    pattern, theta = pattern_from_args(args)
    waypoints = read_points(args.waypoints) if args.waypoints else None
    check_radius(args.waypoint_radius, waypoints is not None, bool(bounds),
                 transform_family(args.transform))

    def job(surface):
        return place(
            pattern, surface, waypoints=waypoints, bounds=bounds, theta_range=theta,
            bounds_mode=args.bounds_mode, transform=args.transform, objective=args.objective,
            ordered=args.ordered, waypoint_tolerance=args.waypoint_tolerance,
            project_waypoints_=args.project_waypoints, samples=args.samples,
            solver_samples=args.solver_samples, seed=args.seed, starts=args.starts,
            waypoint_radius=args.waypoint_radius,
        )

    from meshmap.mesh.build import flat_reach, points_reach

    centre = None if waypoints is None else waypoints.mean(axis=0)
    given = parse_point(args.center, "--center")
    reach = (flat_reach(pattern, theta) if waypoints is None
             else points_reach(waypoints, centre if given is None else given))
    placement, mesh = run_on_surface(args, job, reach=reach,
                                     center=None if centre is None else lambda: centre)
    path = placement.toolpath
    write_and_report(path if mesh is None else path.with_report(mesh=mesh), targets, args,
                     summarize=summary, inputs=inputs)
    return 0


def summary(r: dict) -> str:
    """Human-readable summary of a placement report."""
    pl = r["placement"]
    lines = [
        (f"{pattern_name(r)} on {surface_line(r)} with the {r['map']} map:"
         f" {pl['transform']} K, objective {pl['objective']}"),
        (f"  verdict     {pl['verdict']}: {pl['equations']} equations,"
         f" {pl['dof']} degrees of freedom"),
    ]
    conflicts = (pl.get("optimality") or {}).get("infeasible")
    if conflicts:
        lines.append(f"  why         {conflicts}")
    for i, row in enumerate(pl["K"]):
        cells = "  ".join(f"{v:>12.6g}" for v in row)
        lines.append(f"  {'K' if i == 0 else '':<10}  [{cells} ]")
    lines += [
        f"  ||K||^2     {pl['norm2']:.6g}",
        f"  E_cd        {pl['E_cd']:.3g}, worst error {pl['max_error']:.3g}",
        f"  solve       {1000 * pl['solve_time']:.0f} ms, {pl['starts']} starts, {pl['method']}",
        f"  optimality  {optimality_words(pl.get('optimality'))}",
    ]
    for i, w in enumerate(pl["waypoints"], 1):
        within = "" if "radius" not in w else (
            f" of radius {w['radius']:.6g} ({'active' if w['active'] else 'inactive'})")
        lines.append(f"  way point {i:<2} offset {w['offset']:.3g}, theta {w['theta']:.6g},"
                     f" distance {w['distance']:.6g}{within}")
    if pl.get("exact"):
        exact = pl["exact"]["norm2"]
        lines.append(f"  exact       ||K||^2 {exact:.6g} through every way point; within"
                     f" {pl['waypoint_radius']:.6g}: {pl['norm2']:.6g}"
                     f" ({100 * (pl['norm2'] - exact) / exact:+.3g}%),"
                     f" {pl['within']['rounds']} cone programs")
    for b in pl["bounds"]:
        lines.append(f"  bound {b['axis']} {b['side']}   target {b['target']:.6g}, achieved"
                     f" {b['achieved']:.9g}, error {b['error']:.3g} ({b['kind']}, {b['mode']})")
    lines.append(f"  path        {r['samples']} samples, theta {r['theta'][0]:g} .."
                 f" {r['theta'][1]:g}, length {r['length_3d']:.6g} on the surface")
    lines += pieces_line(r)
    lines += distortion_lines(r)[:2]
    return "\n".join(lines + mesh_lines(r) + clearance_lines(r) + outputs_line(r)) + "\n"


def optimality_words(opt: dict | None) -> str:
    """The placement's certificate in words (``placement.optimality``)."""
    if not opt:
        return "best found (not certified)"
    inactive = "; the bounds are inactive at it" if opt.get("bounds") else ""
    if opt.get("status") == "certified":
        return (f"certified global optimum at resolution {opt['resolution']:.3g} in theta"
                f" ({opt['local_minima']} distinct local minima found){inactive}")
    return f"best found, not proven global: {opt.get('why', 'no certificate')}{inactive}"
