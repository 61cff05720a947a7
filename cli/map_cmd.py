"""``meshmap map``: lay a pattern onto a surface and write the path."""

from __future__ import annotations

import argparse

from meshmap.cli.options import (
    add_output_args,
    add_pattern_args,
    add_surface_args,
    output_targets,
    pattern_from_args,
    pattern_inputs,
    run_on_surface,
    surface_inputs,
)
from meshmap.cli.output import write_and_report
from meshmap.cli.stages import stage_inputs

NAME = "map"
HELP = "map a 2D pattern onto a surface and write the path (CSV, PLY, JSON, PNG, G-code)"
EPILOG = """examples:
  meshmap map --surface sphere --param R=38.1 --pattern spiral --theta 0:6pi --csv path.csv
  meshmap map --surface cylinder --param a=2 --pattern raster \\
              --pattern-param length=8 --pattern-param spacing=0.5 --ply path.ply
  meshmap map --surface torus --param c=3 --param a=1 --map paper --pattern rose --json
  meshmap map --surface sphere --param R=38.1 --center 20,0,30 --pattern my_polyline.csv
  meshmap map --surface surface.json --pattern spiral -o path.csv
  meshmap map --surface panel.stl --center 0,0,12 --pattern spiral --map arap --csv path.csv
  meshmap map --surface sphere --param R=38.1 --pattern spiral --printer lulzbot-taz5 \\
              --layers 3 --max-deviation 0.01 --gcode spiral.gcode
  meshmap map --surface sphere --param R=38.1 --pattern data/patterns/leaf.svg \\
              --design-origin center --csv leaf.csv

Flat coordinates (u, v) are in the surface's length unit and centred on the chart centre
(--center, projected onto the surface; each surface has a natural default). `meshmap
surfaces` lists the surfaces, their parameters and maps. An SVG or G-code pattern is read in
mm, each stroke a piece of the path (travels between them are breaks, not drawn). On a mesh
the region around --center is flattened by a discrete map (--map auto: the least length
distortion of lscm, arap, slim and harmonic) and grown until the path fits.
"""


def add_args(p: argparse.ArgumentParser) -> None:
    """Options of ``meshmap map``."""
    add_surface_args(p)
    add_pattern_args(p)
    add_output_args(p)


def run(args: argparse.Namespace) -> int:
    """Map, report, write."""
    from meshmap.mapping import map_pattern

    inputs = surface_inputs(args) + pattern_inputs(args) + stage_inputs(args)
    targets = output_targets(args, inputs)
    pattern, theta = pattern_from_args(args)
    from meshmap.mesh.build import flat_reach

    path, mesh = run_on_surface(
        args, lambda surface: map_pattern(surface, pattern, theta, samples=args.samples),
        reach=flat_reach(pattern, theta))
    write_and_report(path if mesh is None else path.with_report(mesh=mesh), targets, args,
                     inputs=inputs)
    return 0
