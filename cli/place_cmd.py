"""``meshmap place``: choose the planar transform K so the mapped pattern meets way points and
bounds (the paper's eqs. 23, 25 and 26), then write the path like ``meshmap map``."""

from __future__ import annotations

import argparse

from meshmap.cli.map_cmd import (
    add_output_args,
    add_pattern_args,
    add_surface_args,
    build_surface,
    outputs,
    write_and_report,
)
from meshmap.cli.options import parse_assignments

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

K = [[M, T], [0, 1]] (the paper's eq. 9) places the pattern in the map's flat coordinates;
meshmap chooses it with the least ||K||^2 (--objective paper, eq. 23) or the
least change of shape (--objective shape) so that the path passes through every way point
(eq. 25, in any order unless --ordered) and its extremes meet the bounds (eq. 26: --bounds-mode
exact, the extremes equal the bounds; inside, the path stays within them). A bound at the
surface's own extreme (y=1 on a unit cylinder) means the path reaches that rim. Each goal's
miss is reported; the verdict is feasible (every goal met to 1e-9 of the surface's size),
infeasible, or over-determined (more equations than K's degrees of freedom: a way point counts
1, an exact bound side 1; affine K has 6, similarity 4, rigid 3).
"""


def add_args(p: argparse.ArgumentParser) -> None:
    """Options of ``meshmap place``."""
    add_surface_args(p)
    add_pattern_args(p, "samples of the written path, evenly spaced along it on the surface,"
                        " plus each goal's theta (default 130)")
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
    solver = p.add_argument_group("solver")
    solver.add_argument("--transform", choices=("affine", "similarity", "rigid"),
                        default="affine",
                        help="family of K: affine (default, 6 degrees of freedom), similarity"
                             " (keeps the shape, 4) or rigid (shape and size, 3)")
    solver.add_argument("--objective", choices=("paper", "shape"), default="paper",
                        help="paper (default): least ||K||^2; shape: least change of shape")
    solver.add_argument("--seed", type=int, default=0,
                        help="seed of the solver's starts (same seed, same result; default 0)")
    solver.add_argument("--starts", type=int, default=32, metavar="N",
                        help="starts of the search (default 32; more find better placements"
                             " among many local optima, at a cost in time)")
    solver.add_argument("--solver-samples", type=int, default=2000, metavar="N",
                        help="samples that bracket the path's extremes (default 2000)")
    add_output_args(p)


def run(args: argparse.Namespace) -> int:
    """Read the goals, place, report, write."""
    from meshmap.cli.numbers import parse_theta_range

    from meshmap.errors import ParameterError
    from meshmap.patterns import make_pattern
    from meshmap.placement import parse_bound, place
    from meshmap.tables import read_points

    targets = outputs(args)
    if args.seed < 0:
        raise ParameterError(f"--seed must be >= 0, got {args.seed}")
    if args.starts < 1:
        raise ParameterError(f"--starts must be >= 1, got {args.starts}")
    if args.solver_samples < 2:
        raise ParameterError(f"--solver-samples must be >= 2, got {args.solver_samples}")
    bounds = [parse_bound(text) for text in args.bounds or []]
    surface = build_surface(args)
    pattern = make_pattern(args.pattern, parse_assignments(args.pattern_param, "--pattern-param"))
    theta = parse_theta_range(args.theta) if args.theta else None
    waypoints = read_points(args.waypoints) if args.waypoints else None
    placement = place(
        pattern, surface, waypoints=waypoints, bounds=bounds, theta_range=theta,
        bounds_mode=args.bounds_mode, transform=args.transform, objective=args.objective,
        ordered=args.ordered, waypoint_tolerance=args.waypoint_tolerance,
        project_waypoints_=args.project_waypoints, samples=args.samples,
        solver_samples=args.solver_samples, seed=args.seed, starts=args.starts,
    )
    write_and_report(placement.path, targets, args.json,
                     extra={"placement": placement.as_dict()}, summarize=summary)
    return 0


def _g(x: float | None, fmt: str = ".6g") -> str:
    return "n/a" if x is None else format(x, fmt)


def summary(r: dict) -> str:
    """Human-readable summary of a placement report."""
    s, pl, d = r["surface"], r["placement"], r["distortion"]
    params = ", ".join(f"{k}={v:g}" for k, v in s["params"].items())
    on = f"the {s['type']} ({params})" if params else f"the {s['type']}"
    lines = [
        (f"{r['pattern']['name']} on {on} with the {r['map']} map: {pl['transform']} K,"
         f" objective {pl['objective']}"),
        (f"  verdict     {pl['verdict']}: {pl['equations']} equations,"
         f" {pl['dof']} degrees of freedom"),
    ]
    for i, row in enumerate(pl["K"]):
        cells = "  ".join(f"{v:>12.6g}" for v in row)
        lines.append(f"  {'K' if i == 0 else '':<10}  [{cells} ]")
    lines += [
        f"  ||K||^2     {pl['norm2']:.6g}",
        f"  E_cd        {pl['E_cd']:.3g}, worst error {pl['max_error']:.3g}",
        f"  solve       {1000 * pl['solve_time']:.0f} ms, {pl['starts']} starts, {pl['method']}",
    ]
    for i, w in enumerate(pl["waypoints"], 1):
        lines.append(f"  way point {i:<2} offset {w['offset']:.3g}, theta {w['theta']:.6g},"
                     f" distance {w['distance']:.3g}")
    for b in pl["bounds"]:
        lines.append(f"  bound {b['axis']} {b['side']}   target {b['target']:.6g}, achieved"
                     f" {b['achieved']:.9g}, error {b['error']:.3g} ({b['kind']}, {b['mode']})")
    conf = d["conformal_max"]
    lines += [
        (f"  path        {r['samples']} samples, theta {r['theta'][0]:g} .. {r['theta'][1]:g},"
         f" length {r['length_3d']:.6g} on the surface"),
        f"  lengths     scale {_g(d['sigma_min'])} .. {_g(d['sigma_max'])}  (1 = kept)",
        f"  angles      worst sigma1/sigma2 {conf:.9g}" if conf is not None
        else "  angles      unbounded",
    ]
    if r.get("outputs"):
        lines.append(f"  wrote       {', '.join(r['outputs'])}")
    return "\n".join(lines) + "\n"
