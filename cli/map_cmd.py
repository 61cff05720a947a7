"""``meshmap map``: lay a pattern onto an analytic surface and write the path."""

from __future__ import annotations

import argparse
import sys

from meshmap.cli.options import parse_assignments, parse_point

NAME = "map"
HELP = "map a 2D pattern onto a surface and write the path (CSV, PLY, JSON)"
EPILOG = """examples:
  meshmap map --surface sphere --param R=38.1 --pattern spiral --theta 0:6pi --csv path.csv
  meshmap map --surface cylinder --param a=2 --pattern raster \\
              --pattern-param length=8 --pattern-param spacing=0.5 --ply path.ply
  meshmap map --surface torus --param c=3 --param a=1 --map paper --pattern rose --json
  meshmap map --surface sphere --param R=38.1 --center 20,0,30 --pattern my_polyline.csv

Flat coordinates (u, v) are in the surface's length unit and centred on the chart centre
(--center, projected onto the surface; each surface has a natural default). `meshmap
surfaces` lists the surfaces, their parameters and maps.
"""


def add_args(p: argparse.ArgumentParser) -> None:
    """Options of ``meshmap map``."""
    add_surface_args(p)
    add_pattern_args(p)
    add_output_args(p)


def add_pattern_args(
    p: argparse.ArgumentParser,
    samples_help: str = "samples, evenly spaced along the path on the surface (default 130)",
) -> None:
    """``--pattern``, ``--pattern-param``, ``--theta``, ``--samples``."""
    p.add_argument("--pattern", required=True, metavar="NAME|FILE",
                   help="spiral, square_spiral, boustrophedon, raster, rose, or a CSV of u,v")
    p.add_argument("--pattern-param", action="append", metavar="NAME=VALUE",
                   help="pattern parameter, e.g. alpha=1, omega=2 (repeatable)")
    p.add_argument("--theta", metavar="START:END",
                   help="parameter range, e.g. 0:6pi (default: the pattern's own)")
    p.add_argument("--samples", type=int, default=130, help=samples_help)


def add_surface_args(
    p: argparse.ArgumentParser,
    param_help: str = "surface parameter, e.g. R=38.1 (repeatable)",
    map_help: str = "auto (least distortion, default), paper, or a map name",
    center_help: str = "chart centre: where flat (0, 0) goes (projected onto the surface)",
) -> None:
    """``--surface``, ``--param``, ``--map``, ``--center`` (help texts per command)."""
    p.add_argument("--surface", required=True, metavar="KIND|FILE.json",
                   help="plane, cylinder, cone, sphere, ellipsoid, paraboloid, torus, or a"
                        " surface JSON (type, params, rotation, center)")
    p.add_argument("--param", action="append", metavar="NAME=VALUE", help=param_help)
    p.add_argument("--map", default="auto", metavar="NAME", help=map_help)
    p.add_argument("--center", metavar="X,Y,Z", help=center_help)


def add_output_args(p: argparse.ArgumentParser) -> None:
    """``--csv``, ``--ply``, ``-o``, ``--json``."""
    p.add_argument("--csv", metavar="FILE", help="write x,y,z,nx,ny,nz,u,v,theta")
    p.add_argument("--ply", metavar="FILE", help="write the path as PLY (vertices, normals, edges)")
    p.add_argument("-o", "--output", action="append", metavar="FILE",
                   help="write FILE, format from its extension (.csv, .ply, .json); repeatable")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")


def build_surface(args: argparse.Namespace):
    """The surface the options describe."""
    from meshmap.build import surface_from_option

    return surface_from_option(
        args.surface,
        parse_assignments(args.param, "--param"),
        map=args.map,
        chart_center=parse_point(args.center, "--center"),
    )


def outputs(args: argparse.Namespace) -> list[tuple[str, str]]:
    """(format, path) pairs from --csv, --ply and -o."""
    out = []
    if args.csv:
        out.append(("csv", args.csv))
    if args.ply:
        out.append(("ply", args.ply))
    return out + [output_format(path, ("csv", "ply", "json")) for path in args.output or []]


def output_format(path: str, formats: tuple[str, ...]) -> tuple[str, str]:
    """``(format, path)`` for ``-o path``, the format from its extension, or an error."""
    from meshmap.errors import ParameterError

    ext = path.rsplit(".", 1)[-1].lower() if "." in path else ""
    if ext not in formats:
        known = ", ".join(f".{f}" for f in formats[:-1]) + f" or .{formats[-1]}"
        raise ParameterError(f"-o {path}: unknown format (use {known})")
    return ext, path


def run(args: argparse.Namespace) -> int:
    """Map, report, write."""
    from meshmap.cli.numbers import parse_theta_range

    from meshmap.mapping import map_pattern
    from meshmap.patterns import make_pattern

    targets = outputs(args)
    surface = build_surface(args)
    pattern = make_pattern(args.pattern, parse_assignments(args.pattern_param, "--pattern-param"))
    theta = parse_theta_range(args.theta) if args.theta else None
    path = map_pattern(surface, pattern, theta, samples=args.samples)
    write_and_report(path, targets, args.json)
    return 0


def write_outputs(targets: list[tuple[str, str]], render: dict) -> list[str]:
    """Render each (format, path) target and write them all or none; the paths written."""
    from meshmap.export import AtomicOutputs

    out = AtomicOutputs()
    for fmt, target in targets:
        out.add(target, render[fmt]())
    return out.commit()


def write_and_report(path, targets: list[tuple[str, str]], as_json: bool,
                     extra: dict | None = None, summarize=None) -> None:
    """Write every output atomically, then print the summary or JSON.

    ``extra`` adds entries to the path's report (``place`` adds its ``placement``);
    ``summarize`` turns the report into the human summary (``summary`` by default).
    """
    from meshmap.export import dumps, path_csv, path_ply, path_report

    report = path_report(path)
    report.update(extra or {})
    render = {"csv": lambda: path_csv(path), "ply": lambda: path_ply(path),
              "json": lambda: dumps(report)}
    report["outputs"] = write_outputs(targets, render)
    if as_json:
        sys.stdout.write(dumps(report))
    else:
        sys.stdout.write((summarize or summary)(report))


def summary(r: dict) -> str:
    """Human-readable summary of a path report."""
    s = r["surface"]
    params = ", ".join(f"{k}={v:g}" for k, v in s["params"].items())
    d = r["distortion"]
    conf = d["conformal_max"]
    lines = [
        f"{r['pattern']['name']} on the {s['type']} ({params}) with the {r['map']} map ({r['map_kind']})",
        f"  samples     {r['samples']}, theta {r['theta'][0]:g} .. {r['theta'][1]:g}",
        f"  length      {r['length_3d']:.6g} on the surface, {r['length_2d']:.6g} in the plane"
        f" ({100 * (r['length_3d'] / r['length_2d'] - 1):+.3g}%)" if r["length_2d"] else "",
        f"  lengths     scale {d['sigma_min']:.6g} .. {d['sigma_max']:.6g}  (1 = kept)",
        f"  angles      worst sigma1/sigma2 {conf:.9g}" if conf is not None else "  angles      unbounded",
        f"  areas       scale {d['area_min']:.6g} .. {d['area_max']:.6g}",
        f"  eq. (24)    E_i {d['E_i']:.3g}, E_c {d['E_c']:.3g} (consecutive samples)",
    ]
    if r.get("outputs"):
        lines.append(f"  wrote       {', '.join(r['outputs'])}")
    return "\n".join(line for line in lines if line) + "\n"
