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
  meshmap fit panel.stl --mesh -o surface.json  no quadric: the mesh itself, flattened
  meshmap fit blade.stl --mesh --center 0,0,40 --radius 30 --map arap -o surface.json

Formats: PLY (ascii or binary, cloud or mesh), PCD, XYZ/PTS/TXT, CSV, STL, OBJ, OFF. Every
family is fitted with its own constraints on the orthogonal distance, outliers trimmed, and
the type is chosen by the Bayesian information criterion (fit against complexity): a noisy
sphere stays a sphere. When even the best family leaves residuals far above the scan's own
noise (a free-form part), the report says so: use the mesh itself (--surface panel.stl, or
fit --mesh, which writes the mesh surface with its flat map cached beside it). The surface file
works with every --surface option:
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
    p.add_argument("--near", metavar="X,Y,Z",
                   help="a point on the part: with --radius, keep the points within R of it;"
                        " with --cluster, keep the cluster nearest it; with --segments, the"
                        " segment under it")
    from meshmap.cli.options import add_mesh_args

    p.add_argument("--mesh", action="store_true",
                       help="no quadric: flatten the mesh itself (a region of it with --radius)"
                            " and write its surface file; with --map, --center and the mesh"
                            " options below")
    p.add_argument("--map", metavar="NAME",
                   help="with --mesh: auto (least length distortion), lscm, arap, slim,"
                        " harmonic or logmap")
    p.add_argument("--center", metavar="X,Y,Z",
                   help="with --mesh: centre of the region and of the chart (default: the"
                        " mesh's geodesic centre)")
    add_mesh_args(p, whole=True)
    add_scene_args(p)
    _add_segment_args(p)


def add_scene_args(p: argparse.ArgumentParser) -> None:
    """The scene clean-up options (:mod:`meshmap.fitting.scene`); ``--near`` and ``--radius``
    are added with the others."""
    g = p.add_argument_group("scene clean-up before the fit (in this order; none by default)")
    g.add_argument("--crop", metavar="X0,Y0,Z0:X1,Y1,Z1",
                   help="keep the points in this axis-aligned box (corners, X0 < X1, ...)")
    g.add_argument("--remove-planes", action="store_true",
                   help="remove the dominant planes (a table, a bed): each holding at least"
                        " 20%% of the points left, flat within the scan's noise (RANSAC)")
    g.add_argument("--cluster", action="store_true",
                   help="keep one cluster of points (DBSCAN): the one nearest --near, else"
                        " the largest")


def _add_segment_args(p: argparse.ArgumentParser) -> None:
    """``--segments`` and ``--angle`` (:mod:`meshmap.cli.fit_segments`)."""
    from meshmap.cli import fit_segments

    fit_segments.add_args(p)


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
    from meshmap.errors import ParameterError
    from meshmap.fitting.pipeline import check_options
    from meshmap.fitting.rules import resolve

    targets = _targets(args)
    check_options(seed=args.seed)
    if args.type is not None:
        resolve(args.type)
    if not args.mesh:
        given = [o for o in ("map", "center", "unit", "reconstruct")
                 if getattr(args, o) is not None]
        if given:
            raise ParameterError(f"--{given[0]} applies with --mesh only")
    elif args.type is not None:
        raise ParameterError("--mesh flattens the mesh itself; drop --type")
    _check_segments(args)
    scene_options(args)
    return targets


def scene_options(args: argparse.Namespace) -> dict:
    """The scene steps' values (:func:`meshmap.fitting.scene.clean` keywords), checked: each
    error one line."""
    from meshmap.cli.options import parse_point
    from meshmap.errors import ParameterError

    segments = bool(getattr(args, "segments", False))
    if args.mesh:
        given = [o for o in ("crop", "remove_planes", "cluster") if getattr(args, o)]
        if args.near is not None and not segments:
            given.append("near")
        if given:
            raise ParameterError(f"--{given[0].replace('_', '-')} cleans a scan before a fit;"
                                 " it does not apply with --mesh")
        return {}
    out: dict = {"planes": args.remove_planes, "cluster": args.cluster}
    if args.crop is not None:
        corners = args.crop.split(":")
        if len(corners) != 2:
            raise ParameterError(f"--crop must be X0,Y0,Z0:X1,Y1,Z1 (two corners), got"
                                 f" {args.crop!r}")
        lo, hi = (parse_point(c, "--crop corner") for c in corners)
        if not all(a < b for a, b in zip(lo, hi)):
            raise ParameterError(f"--crop {args.crop}: the box is empty (each coordinate of"
                                 " the first corner must be below the second's)")
        out["crop_box"] = (lo, hi)
    center = parse_point(args.near, "--near")
    if args.radius is not None:
        if center is None:
            raise ParameterError("--radius without --mesh needs --near (the centre of the"
                                 " ball of points kept)")
        try:
            radius = float(args.radius)
        except ValueError:
            radius = float("nan")
        if not (radius > 0 and radius < float("inf")):
            raise ParameterError(f"--radius must be a length > 0, got {args.radius!r}")
        out["radius"] = radius
    if center is not None:
        if args.radius is None and not args.cluster and not segments:
            raise ParameterError("--near needs --radius (keep a ball of points), --cluster"
                                 " (keep the cluster nearest it) or --segments (the segment"
                                 " under it)")
        out["center"] = center
    return out


def scene_steps(args: argparse.Namespace, points):
    """The (n, 3) points kept by the scene steps asked for, and the steps' reports (a list)."""
    options = scene_options(args)
    if not any(options.get(k) for k in ("planes", "cluster", "crop_box", "radius")):
        return points, []
    from meshmap.fitting.scene import clean

    return clean(points, seed=args.seed, **options)


def scene_lines(r: dict) -> list[str]:
    """One summary line per scene step."""
    lines = []
    for s in r.get("scene", []):
        name = s["name"].replace("remove_", "")
        head = f"  {name:<11} removed {s['removed']:,} of {s['points']:,} points"
        if s["name"] == "crop":
            found = f"box ({_xyz(s['lo'])}) to ({_xyz(s['hi'])})"
        elif s["name"] == "near":
            found = f"ball of radius {num(s['radius'])} about ({_xyz(s['center'])})"
        elif s["name"] == "remove_planes":
            found = "; ".join(
                f"plane normal ({', '.join(f'{c:.4f}' for c in p['normal'])}) offset"
                f" {num(p['offset'])}: {p['removed']:,}" for p in s["planes"]) or "no plane"
            found += f" (within {num(s['threshold'])})"
        else:
            kept = next(c for c in s["clusters"] if c["kept"])
            found = (f"{s['count']} clusters, kept the {s['kept_by']} ({kept['points']:,}"
                     f" points), {s['noise']:,} in none (eps {num(s['eps'])})")
        lines.append(f"{head}: {found}")
    return lines


def suggest_report(result, points, args: argparse.Namespace) -> list[dict]:
    """The clean-up steps the fit suggests (:func:`meshmap.fitting.scene.suggest`)."""
    from meshmap.fitting.scene import suggest

    return suggest(points, result.inliers, result.family, seed=args.seed)


def suggest_lines(r: dict) -> list[str]:
    """One summary line per suggestion."""
    return [f"  suggest     {s['option']}: {s['why']}" for s in r.get("suggest", [])]


def _xyz(v) -> str:
    return ", ".join(f"{c:.6g}" for c in v)


def _check_segments(args: argparse.Namespace) -> None:
    """The options of ``--segments`` (:func:`meshmap.cli.fit_segments.check_args`)."""
    from meshmap.cli import fit_segments

    fit_segments.check_args(args)


def run(args: argparse.Namespace) -> int:
    """Read, fit, write, report."""
    import numpy as np

    from meshmap.cli.progress import Progress
    from meshmap.export.atomic import AtomicOutputs
    from meshmap.export.json import dumps
    from meshmap.fitting import fit, load_points

    targets = check_args(args)
    if args.mesh:
        return run_mesh(args, targets)
    if args.segments:
        from meshmap.cli import fit_segments

        return fit_segments.run(args, targets)
    bar = Progress()
    try:
        is_mesh = _has_faces(args.scan)
        mesh = mesh_triangles(args.scan) if is_mesh else None
        fitted_on = "points"
        if mesh is None:  # a cloud, or a mesh too large to sample: its points as they are
            points = load_points(args.scan, seed=args.seed, min_points=0,
                                 progress=lambda d, t: bar("reading", d, t))
        else:  # a mesh is fitted by samples of its faces, not its vertices (one read of it)
            from meshmap.fitting.segments import fit_face_samples, sample_faces

            vertices, faces = mesh
            points = sample_faces(vertices, faces, face_sample_count(len(vertices)),
                                  np.random.default_rng(args.seed))
            fitted_on, sampled = "face samples", len(points)
        points, scene = scene_steps(args, points)
        if mesh is not None and not scene:
            used = vertices[np.unique(faces)]
            result, fitted_on = fit_face_samples(points, used, seed=args.seed, type=args.type,
                                                 progress=bar)
            if fitted_on == "vertices":  # the fit's inliers and RMS are the vertices'
                points = used
        else:
            result = fit(points, type=args.type, seed=args.seed, progress=bar)
        report = result.as_dict()
        report["scan"] = args.scan
        report["fitted_on"] = fitted_on
        if mesh is not None:
            report["mesh_faces"] = {"vertices": len(mesh[0]), "faces": len(mesh[1]),
                                    "samples": sampled}
        report["scene"] = scene
        report["suggest"] = suggest_report(result, points, args)
        report["quadric"] = serves_report(result, points, args, is_mesh)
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
        *mesh_fit_lines(r),
        *scene_lines(r),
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
    lines += ambiguity_lines(r)
    q = r.get("quadric")
    if q and not q["serves"]:
        lines.append(f"  no quadric serves this scan: {q['advice']}")
    lines += suggest_lines(r)
    for path in r.get("outputs", []):
        lines.append(f"  wrote       {path}")
    return "\n".join(lines) + "\n"


def mesh_fit_lines(r: dict) -> list[str]:
    """How a mesh was fitted: by samples of its faces, refined on its vertices or not."""
    m = r.get("mesh_faces")
    if not m:
        return []
    head = (f"  fitted on   {m['samples']:,} samples of its {m['faces']:,} faces, by area (not on"
            f" its {m['vertices']:,} vertices)")
    if r["fitted_on"] == "vertices":
        return [head, "  refined     on the vertices, which fit closer (the facets are chords of"
                      " the surface)"]
    return [head]


def ambiguity_lines(r: dict) -> list[str]:
    """The report's line when the data do not tell the family from a rival
    (:mod:`meshmap.fitting.ambiguity`), with what would decide; none when the choice is
    clear."""
    a = r.get("ambiguity")
    if not a:
        return []
    return [(f"  ambiguous   {a['why']}; to decide: a larger patch, face samples of a mesh, or"
             f" --type with the family it is (e.g. --type {_type_name(a['between'][1])})")]


def _type_name(label: str) -> str:
    """The ``--type`` name that fits the family ``label`` (``circular cylinder`` ->
    ``circular-cylinder``, ``ellipsoid`` -> ``triaxial-ellipsoid``, ``sphere``)."""
    from meshmap.fitting.rules import FAMILY_NAMES

    names = [name for name, fam in FAMILY_NAMES.items() if fam.label == label]
    return names[0] if names else "-".join(label.split())


def serves_report(result, points, args: argparse.Namespace, is_mesh: bool) -> dict:
    """Whether the fitted quadric serves the scan (:func:`meshmap.fitting.noise.quadric_serves`),
    with the advice to use the mesh itself when it does not."""
    import numpy as np

    from meshmap.fitting.noise import local_noise, quadric_serves
    from meshmap.numerics import extent

    size = float(np.linalg.norm(extent(points)))
    out = quadric_serves(result.rms, local_noise(points, seed=args.seed), size)
    ratio = f"{out['ratio']:.3g} times" if out["ratio"] is not None else "above"
    cloud = "" if is_mesh else " --reconstruct poisson"
    out["advice"] = (
        f"the best family ({result.family}) leaves an RMS distance of {result.rms:.3g}, {ratio}"
        f" the scan's local noise ({out['local_noise']:.3g}); use the mesh itself:"
        f" meshmap map --surface {args.scan}{cloud} ..., or meshmap fit {args.scan} --mesh"
        f"{cloud} -o surface.json") if not out["serves"] else ""
    return out


#: A mesh of at most this many faces is fitted by area-weighted samples of its faces (a larger
#: one, a scan, by its vertices, which are dense and even there) ...
MAX_SAMPLED_FACES = 2_000_000
#: ... this many samples at least, or one a vertex up to ``MAX_FACE_SAMPLES``.
MIN_FACE_SAMPLES = 20_000
MAX_FACE_SAMPLES = 1_000_000


def face_sample_count(vertices: int) -> int:
    """The samples of a mesh's faces a fit takes."""
    return min(max(MIN_FACE_SAMPLES, vertices), MAX_FACE_SAMPLES)


def mesh_triangles(path: str):
    """A mesh file's vertices and triangles when its fit samples its faces, else None (a
    mesh of more than ``MAX_SAMPLED_FACES`` faces)."""
    import numpy as np

    from meshmap.mesh.io import read_triangles
    from meshmap.numerics import finite_rows

    vertices, faces = read_triangles(path, f"scan {path!r}")
    ok = finite_rows(vertices)
    if ok is not None and not ok.all():
        import warnings

        keep = ok[faces].all(axis=1)
        bad = int(np.count_nonzero(~ok))
        warnings.warn(f"scan {path!r}: dropped {bad} vertex(es) with NaN or infinite values and"
                      f" the {int(np.count_nonzero(~keep))} face(s) using them (the first is"
                      f" vertex {int(np.flatnonzero(~ok)[0])})", stacklevel=2)
        faces = faces[keep]
    vertices, index = np.unique(vertices, axis=0, return_inverse=True)  # an STL's corners
    faces = index.reshape(-1)[faces]
    if not 0 < len(faces) <= MAX_SAMPLED_FACES:
        return None
    return vertices, faces


def _has_faces(path: str) -> bool:
    """Whether a scan file is a mesh: an STL, or an OBJ, OFF or PLY that holds faces (one
    of only vertices is a point cloud)."""
    import re

    from meshmap.fitting.readers._common import _check_file

    label = f"scan {path!r}"
    _check_file(path, label)  # what the readers say of a missing file or a directory
    lower = path.lower()
    if lower.endswith(".stl"):
        return True
    if lower.endswith(".off"):
        from meshmap.fitting.readers.meshes import _off_counts

        return _off_counts(path, label)[1] > 0
    if lower.endswith(".obj"):
        from meshmap.fitting.readers.meshes import _OBJ_F
        from meshmap.tables import _read_text

        return _OBJ_F.search(_read_text(path, label)) is not None
    if not lower.endswith(".ply"):
        return False
    with open(path, "rb") as fh:
        head = fh.read(4096)
    return re.search(rb"element face [1-9]", head) is not None


def run_mesh(args: argparse.Namespace, targets: list[tuple[str, str]]) -> int:
    """``fit --mesh``: read the mesh (or reconstruct the cloud), flatten its region, write the
    surface file and the cached flat map beside it."""
    from meshmap.cli.options import mesh_radius, mesh_report, parse_point
    from meshmap.errors import ParameterError
    from meshmap.export.atomic import AtomicOutputs
    from meshmap.export.json import dumps
    from meshmap.mesh.build import load_mesh, mesh_surface
    from meshmap.mesh.document import cache_bytes, cache_path

    if any(fmt == "png" for fmt, _ in targets):
        raise ParameterError("fit --mesh writes the surface file (.json) only")
    radius = mesh_radius(args.radius)
    mesh = load_mesh(args.scan, unit=1.0 if args.unit is None else args.unit,
                     reconstruct=args.reconstruct)
    surface = mesh_surface(mesh, map=args.map or "auto",
                           center=parse_point(args.center, "--center"),
                           radius=None if radius == "all" else radius)
    report = {"surface": surface.to_dict(), "scan": args.scan,
              "mesh": mesh_report(surface, (radius,))}
    out = AtomicOutputs(inputs=[args.scan])
    for _, path in targets:
        out.add(path, dumps(report))
        out.add(cache_path(path), cache_bytes(surface))
    report["outputs"] = out.commit()
    if args.json:
        sys.stdout.write(dumps(report))
    else:
        from meshmap.cli.output import mesh_lines

        lines = [f"{args.scan}: flattened by the {surface.map_name} map"
                 f" ({surface.map_kind})", *mesh_lines(report)]
        lines += [f"  wrote       {path}" for path in report["outputs"]]
        sys.stdout.write("\n".join(lines) + "\n")
    return 0
