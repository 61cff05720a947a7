"""``meshmap fit``: which surface a scan is, where it sits, and which map to use."""

from __future__ import annotations

import argparse
import sys

from meshmap.cli.output import num

NAME = "fit"
HELP = "fit a surface to a scan (point cloud or mesh): type, parameters, pose and map"
EPILOG = """examples:
  meshmap fit scan.ply                          type, parameters, pose, RMS, map
  meshmap fit scan.ply -o surface.json          save it for --surface of other commands
  meshmap fit part.stl --type cylinder --json   force a type; one JSON object
  meshmap fit part.stl --type elliptic-cylinder force one family of a type
  meshmap fit cap.xyz --png fit.png             picture: the cloud coloured by residual

Formats: PLY (ascii or binary, cloud or mesh), PCD, XYZ/PTS/TXT, CSV, STL, OBJ, OFF. Every
family is fitted with its own constraints on the orthogonal distance, outliers trimmed, and
the type is chosen by the Bayesian information criterion (fit against complexity): a noisy
sphere stays a sphere. The surface file works with every --surface option:
  meshmap map --surface surface.json --pattern spiral --csv path.csv
"""


class _TypeOption(argparse.Action):
    """``--type TYPE``: stores the name; its help lists the types and families ``meshmap fit``
    takes.

    The lists come from the surface registry, which loads numpy, so they are looked up only
    when the help is shown: ``help`` is a template whose ``{types}`` and ``{families}`` are
    filled in on reading. It is set after the option is added, as Python 3.14 expands help
    texts when an option is added.
    """

    template: str | None = None

    @property
    def help(self) -> str | None:  # type: ignore[override]
        """The help text, the types filled in (None until a template is set)."""
        if self.template is None:
            return None
        from meshmap.fitting.rules import fittable_families, fittable_types

        return self.template.format(types=", ".join(fittable_types()),
                                    families=", ".join(fittable_families()))

    @help.setter
    def help(self, value: str | None) -> None:
        self.template = value

    def __call__(self, parser: argparse.ArgumentParser, namespace: argparse.Namespace,
                 values: str, option_string: str | None = None) -> None:
        setattr(namespace, self.dest, values)


def add_args(p: argparse.ArgumentParser) -> None:
    """Options of ``meshmap fit``."""
    p.add_argument("scan", metavar="SCAN", help="point cloud or mesh file")
    option = p.add_argument("--type", metavar="TYPE", action=_TypeOption)
    option.help = ("force a surface type ({types}; its families compete) or one family"
                   " ({families})")
    p.add_argument("-o", "--output", action="append", metavar="FILE",
                   help="write FILE: .json (the fit, usable as --surface) or .png (picture);"
                        " repeatable")
    p.add_argument("--png", metavar="FILE", help="write a picture of the fit")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.add_argument("--seed", type=int, default=0,
                   help="seed of the subsampling, >= 0 (same seed, same result; default 0)")


def _targets(args: argparse.Namespace) -> list[tuple[str, str]]:
    """``(format, path)`` for ``--png`` and each ``-o`` (``.json`` or ``.png``), checked before
    any work is done: none is the scan, none is named twice, each directory exists."""
    from meshmap.errors import ParameterError
    from meshmap.export.atomic import AtomicOutputs

    out = [("png", args.png)] if args.png else []
    for path in args.output or []:
        ext = path.rsplit(".", 1)[-1].lower() if "." in path else ""
        if ext not in ("json", "png"):
            raise ParameterError(f"-o {path}: unknown format (use .json or .png)")
        out.append((ext, path))
    AtomicOutputs(inputs=[args.scan]).check([path for _, path in out])
    return out


def check_args(args: argparse.Namespace) -> list[tuple[str, str]]:
    """Every option checked before the scan is read (each error one line): the outputs
    (:func:`_targets`, returned), the seed and the type or family."""
    from meshmap.fitting.pipeline import check_options
    from meshmap.fitting.rules import resolve

    targets = _targets(args)
    check_options(seed=args.seed)
    if args.type is not None:
        resolve(args.type)
    return targets


def run(args: argparse.Namespace) -> int:
    """Read, fit, write, report."""
    from meshmap.cli.progress import Progress
    from meshmap.export.atomic import AtomicOutputs
    from meshmap.export.json import dumps
    from meshmap.fitting import fit, load_points

    targets = check_args(args)
    bar = Progress()
    try:
        points = load_points(args.scan, seed=args.seed,
                             progress=lambda d, t: bar("reading", d, t))
        result = fit(points, type=args.type, seed=args.seed, progress=bar)
        report = result.as_dict()
        report["scan"] = args.scan
        out = AtomicOutputs(inputs=[args.scan])
        for fmt, path in targets:
            if fmt == "json":
                out.add(path, dumps(report))
            else:
                from meshmap.fitting.picture import fit_picture

                bar("picture", 0, 1)
                out.add(path, fit_picture(result, points, seed=args.seed))
        report["outputs"] = out.commit()
    finally:
        bar.close()
    sys.stdout.write(dumps(report) if args.json else summary(report))
    return 0


def summary(r: dict) -> str:
    """Human-readable report of a fit."""
    s = r["surface"]
    params = ", ".join(f"{k} = {v:.6g}" for k, v in s["params"].items()) or "none"
    axis = [row[2] for row in s["rotation"]]
    share = 100.0 * r["inliers"] / r["points"] if r["points"] else 0.0
    lines = [
        f"{r['scan']}: {r['points']:,} points",
        f"  type        {r['family']} ({s['type']})",
        f"  params      {params}",
        f"  center      ({', '.join(f'{c:.6g}' for c in s['center'])})",
        f"  local z     ({', '.join(f'{c:.6f}' for c in axis)})",
        f"  rms         {num(r['rms'])} (orthogonal distance of the inliers)",
        (f"  inliers     {r['inliers']:,} of {r['points']:,} ({share:.1f}%),"
         f" within {num(r['inlier_threshold'])}"),
        f"  map         {s['map']} ({s['map_kind']})",
    ]
    others = [c for c in r["candidates"][1:] if c["score"] is not None][:4]
    if others:
        lines.append("  runners-up  (score = BIC; higher is worse)")
        for c in others:
            lines.append(f"    {c['family']:<36} +{c['delta_score']:<10.1f}"
                         f" rms {num(c['rms'])}")
    for path in r.get("outputs", []):
        lines.append(f"  wrote       {path}")
    return "\n".join(lines) + "\n"
