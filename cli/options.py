"""Options the subcommands share, and turning their values into meshmap objects.

Nothing here imports numpy at parser-build time, so ``meshmap --help`` stays instant.
"""

from __future__ import annotations

import argparse
import math
import os

from meshmap.export import WRITERS
from meshmap.limits import MAX_DESIGN_POINTS, MAX_PATH_SAMPLES


def parse_assignments(items: list[str] | None, what: str) -> dict[str, float]:
    """``["R=38.1", "a=2pi"]`` -> ``{"R": 38.1, "a": 6.28...}``; values may use ``pi``."""
    from meshmap.cli.numbers import parse_angle
    from meshmap.errors import ParameterError

    out: dict[str, float] = {}
    for item in items or []:
        name, sep, value = item.partition("=")
        name = name.strip()
        if not sep or not name or not value.strip():
            raise ParameterError(f"{what} must look like NAME=VALUE, got {item!r}")
        if name in out:
            raise ParameterError(f"{what} {name} given twice")
        try:
            out[name] = parse_angle(value)
        except ParameterError:
            raise ParameterError(f"{what} {name}: {value!r} is not a number") from None
    return out


def parse_point(text: str | None, what: str) -> list[float] | None:
    """``"1,2,3"`` -> ``[1.0, 2.0, 3.0]``."""
    if text is None:
        return None
    from meshmap.cli.numbers import parse_angle
    from meshmap.errors import ParameterError

    parts = [p for p in text.replace(" ", ",").split(",") if p]
    if len(parts) != 3:
        raise ParameterError(f"{what} must be x,y,z (three numbers), got {text!r}")
    try:
        return [parse_angle(p) for p in parts]
    except ParameterError:
        raise ParameterError(f"{what} must be x,y,z (three numbers), got {text!r}") from None


# --- surfaces ----------------------------------------------------------------------------
def add_surface_args(
    p: argparse.ArgumentParser,
    param_help: str = "surface parameter, e.g. R=38.1 (repeatable)",
    map_help: str = "auto (least distortion; the default, or a surface file's own map),"
                    " paper, or a map name",
    center_help: str = "chart centre: where flat (0, 0) goes (projected onto the surface)",
) -> None:
    """``--surface``, ``--param``, ``--map``, ``--center`` (help texts per command)."""
    p.add_argument("--surface", required=True, metavar="TYPE|FILE",
                   help="a surface type ('meshmap surfaces' lists them), a surface file"
                        " (written by 'meshmap fit -o' or any --json report), or a mesh"
                        " (.stl, .obj, .ply, .off) or point cloud (with --reconstruct)")
    p.add_argument("--param", action="append", metavar="NAME=VALUE", help=param_help)
    p.add_argument("--map", metavar="NAME", help=map_help + "; on a mesh: auto, lscm, arap,"
                   " slim, harmonic or logmap")
    p.add_argument("--center", metavar="X,Y,Z",
                   help=center_help)
    add_mesh_args(p)


def add_mesh_args(p: argparse.ArgumentParser, whole: bool = False) -> None:
    """``--unit``, ``--reconstruct`` and ``--radius``: how a mesh or scan becomes a surface
    (``whole``: the region defaults to the whole mesh, for ``fit --mesh``)."""
    from meshmap.mesh.formats import RECONSTRUCTIONS

    g = p.add_argument_group("mesh surfaces (--surface FILE.stl, .obj, .ply, .off or a cloud)")
    g.add_argument("--unit", type=float, metavar="SCALE",
                   help="scale of the file's coordinates (default 1; 25.4 for inches to mm)")
    g.add_argument("--reconstruct", choices=RECONSTRUCTIONS,
                   help="mesh a point cloud first (Open3D), normals oriented consistently,"
                        " trimmed to the scanned region")
    g.add_argument("--radius", metavar="R|all",
                   help="geodesic radius of the region to flatten around --center, or all:"
                        " the whole mesh, which must then be a topological disk (default: "
                        + ("all); fit without --mesh, with --near: keep the points within R"
                           " of --near" if whole else "large enough for the path, grown until"
                           " it fits)"))


def is_surface_file(text: str) -> bool:
    """Whether ``--surface`` names a file rather than a surface type."""
    from meshmap.mesh.formats import is_mesh_file

    return (text.lower().endswith(".json") or os.sep in text or "/" in text
            or is_mesh_file(text))


def is_mesh_input(args: argparse.Namespace) -> bool:
    """Whether ``--surface`` names a mesh or point cloud (not a surface document)."""
    from meshmap.mesh.formats import is_mesh_file

    return is_mesh_file(args.surface) and not args.surface.lower().endswith(".json")


def _check_mesh_args(args: argparse.Namespace) -> float | str | None:
    """The region radius (a number, ``all`` or None), the mesh options checked against the
    surface they are given with."""
    from meshmap.errors import ParameterError

    mesh = is_mesh_input(args)
    for option in ("unit", "reconstruct", "radius"):
        if getattr(args, option, None) is not None and not mesh:
            raise ParameterError(f"--{option} applies to a mesh or point cloud given as"
                                 f" --surface, not to {args.surface!r}")
    return mesh_radius(args.radius)


def mesh_radius(text: str | None) -> float | str | None:
    """``--radius``: a length > 0, ``all``, or None when not given."""
    from meshmap.errors import ParameterError

    if text is None or text == "all":
        return text
    try:
        radius = float(text)
    except ValueError:
        radius = math.nan
    if not (math.isfinite(radius) and radius > 0):
        raise ParameterError(f"--radius must be a length > 0 or 'all', got {text!r}")
    return radius


def run_on_surface(args: argparse.Namespace, job, *, params: dict[str, float] | None = None,
                   reach=None, center=None):
    """``job(surface)`` on the surface the options describe; returns ``(result, extra)``.

    On a mesh (``--surface part.stl``) the job runs on a region that holds its path
    (:func:`meshmap.mesh.build.on_region`): ``reach`` says how far from the centre the path
    goes (a length; None: the whole mesh), ``center()`` gives the default centre (the way
    points' or points' centroid; the mesh's geodesic centre when None). ``extra`` is the
    report's ``mesh`` entry (repairs, region, the map's distortion over it) for a mesh
    surface, None for others.
    """
    radius = _check_mesh_args(args)
    if not is_mesh_input(args):
        surface = surface_from_args(args, params)
        from meshmap.mesh.surface import MeshSurface

        extra = (mesh_report(surface, (surface.region.radius,))
                 if isinstance(surface, MeshSurface) else None)  # read from its surface file
        return job(surface), extra
    from meshmap.errors import ParameterError
    from meshmap.mesh.build import load_mesh, on_region

    if params or args.param:
        raise ParameterError("a mesh carries its own shape; drop --param")
    mesh = load_mesh(args.surface, unit=1.0 if args.unit is None else args.unit,
                     reconstruct=args.reconstruct)
    chart_center = parse_point(args.center, "--center")
    if chart_center is None and center is not None:
        chart_center = center()
    fixed = None if radius == "all" else radius
    grown = on_region(mesh, job, map=args.map or "auto", center=chart_center, radius=fixed,
                      reach=None if radius is not None or reach is None else reach)
    return grown.result, mesh_report(grown.surface, grown.radii)


def mesh_report(surface, radii) -> dict:
    """The report's ``mesh`` entry: what reading, selecting and flattening did (``radii``:
    the region radii tried, the last the one used)."""
    region, param = surface.region, surface.param
    return {
        "file": region.mesh.source,
        "triangles": len(region.mesh.faces),
        "repairs": list(region.mesh.repairs),
        "region": {"triangles": len(region.faces), "radius": region.radius,
                   "center": region.center.tolist(), "radii_tried": list(radii),
                   "notes": list(region.notes)},
        "map": {"name": param.method, "kind": param.kind, "notes": list(param.notes),
                "distortion": param.distortion},
    }


def surface_from_args(args: argparse.Namespace, params: dict[str, float] | None = None):
    """The surface ``--surface``, ``--param``, ``--map`` and ``--center`` describe.

    ``params`` replaces ``--param`` (``spline`` estimates the parameters it is not given).
    """
    from meshmap.errors import ParameterError

    if params is None:
        params = parse_assignments(args.param, "--param")
    center = parse_point(args.center, "--center")
    if is_surface_file(args.surface):
        if params:
            raise ParameterError("a surface file carries its own parameters; drop --param")
        from meshmap.surface_io import load_surface

        return load_surface(args.surface, map=args.map, chart_center=center)
    from meshmap.build import make_surface

    return make_surface(args.surface, params, map=args.map or "auto", chart_center=center)


def surface_inputs(args: argparse.Namespace) -> list[str]:
    """The surface file among the inputs, if ``--surface`` names one."""
    return [args.surface] if is_surface_file(args.surface) else []


# --- patterns ----------------------------------------------------------------------------
def add_pattern_args(
    p: argparse.ArgumentParser,
    samples_help: str = "samples, evenly spaced along the path on the surface, plus the"
                        f" pattern's corners (default 130, 2 to {MAX_PATH_SAMPLES:,})",
) -> None:
    """``--pattern``, ``--pattern-param``, ``--theta``, ``--samples``, and for designs
    ``--chord-tolerance`` and ``--design-origin``."""
    p.add_argument("--pattern", required=True, metavar="NAME|FILE",
                   help="spiral, square_spiral, boustrophedon, raster, rose, a CSV of u,v, or a"
                        " design: an SVG drawing (.svg) or a planar G-code file (.gcode, .gco,"
                        " .g), in mm, each stroke a piece of the path")
    p.add_argument("--pattern-param", action="append", metavar="NAME=VALUE",
                   help="pattern parameter, e.g. alpha=1, omega=2 (repeatable)")
    p.add_argument("--theta", metavar="START:END",
                   help="parameter range, e.g. 0:6pi or -pi:pi (default: the pattern's own)")
    p.add_argument("--samples", type=int, default=130, help=samples_help)
    p.add_argument("--chord-tolerance", type=float, metavar="MM",
                   help="for an SVG or G-code pattern: the largest distance between its curves"
                        " (Beziers, arcs) and the chords that replace them (default 0.01 mm;"
                        f" a design may take at most {MAX_DESIGN_POINTS:,} points)")
    p.add_argument("--design-origin", choices=("file", "center"),
                   help="for an SVG or G-code pattern: its coordinates as in the file (the"
                        " default), or moved so that its box is centred on flat (0, 0)")


def pattern_from_args(args: argparse.Namespace):
    """The pattern and theta range ``--pattern``, ``--pattern-param`` and ``--theta`` give."""
    from meshmap.cli.numbers import parse_theta_range
    from meshmap.designs import is_design
    from meshmap.errors import ParameterError
    from meshmap.patterns import make_pattern

    if not is_design(args.pattern):
        for option in ("chord_tolerance", "design_origin"):
            if getattr(args, option) is not None:
                raise ParameterError(f"--{option.replace('_', '-')} applies to SVG and G-code"
                                     f" patterns only (.svg, .gcode, .gco, .g), not to"
                                     f" {args.pattern!r}")

    pattern = make_pattern(args.pattern, parse_assignments(args.pattern_param, "--pattern-param"),
                           chord_tolerance=args.chord_tolerance, origin=args.design_origin)
    theta = parse_theta_range(args.theta) if args.theta else None
    return pattern, theta


def pattern_inputs(args: argparse.Namespace) -> list[str]:
    """The pattern file among the inputs, if ``--pattern`` names an existing file."""
    return [args.pattern] if os.path.isfile(args.pattern) else []


# --- outputs -----------------------------------------------------------------------------
def add_output_args(p: argparse.ArgumentParser) -> None:
    """``--FORMAT FILE`` for every writer, ``-o FILE`` and ``--json``."""
    for writer in WRITERS.values():
        if writer.name != "json":
            p.add_argument(f"--{writer.name.replace('_', '-')}", dest=writer.dest, metavar="FILE",
                           help=f"write {writer.help}")
    suffixes = ", ".join(s for w in WRITERS.values() if not w.option_only for s in w.suffixes)
    p.add_argument("-o", "--output", action="append", metavar="FILE",
                   help=f"write FILE, the format from its ending ({suffixes}); repeatable")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    from meshmap.cli.stages import add_stage_args

    add_stage_args(p)


def output_targets(args: argparse.Namespace, inputs: list[str]) -> list[tuple]:
    """``(writer, path)`` for every ``--FORMAT FILE`` and ``-o FILE``, in that order, checked
    before any work is done: none names one of ``inputs``, none is named twice, each
    directory exists; the export stages' settings are checked too
    (:func:`meshmap.cli.stages.writer_options`)."""
    from meshmap.cli.stages import writer_options
    from meshmap.export import writer_for
    from meshmap.export.atomic import AtomicOutputs

    out = [(w, getattr(args, w.dest)) for w in WRITERS.values()
           if w.name != "json" and getattr(args, w.dest, None)]
    out += [(writer_for(path), path) for path in args.output or []]
    AtomicOutputs(inputs=inputs).check([path for _, path in out])
    writer_options(args)
    return out
