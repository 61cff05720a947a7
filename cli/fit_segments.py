"""``meshmap fit SCAN --segments``: every smooth region of a mesh or scan, fitted; ``--near``
picks one and ``-o`` writes its surface document.

The regions and their fits are :mod:`meshmap.fitting.segments`'; this module reads the scan
(a mesh file with :func:`meshmap.mesh.build.load_mesh`, its repairs and refusals; a cloud with
:func:`meshmap.fitting.load_points`), checks the options, prints the table and writes.
"""

from __future__ import annotations

import argparse
import sys

from meshmap.cli.output import num


def add_args(p: argparse.ArgumentParser) -> None:
    """``--segments`` and ``--angle`` (``--near`` is ``fit``'s own option)."""
    p.add_argument("--segments", action="store_true",
                   help="split the part into smooth regions (mesh: faces joined across edges"
                        " under --angle; cloud: region growing on normals) and fit each;"
                        " with --near and -o, write the segment under a point")
    p.add_argument("--angle", metavar="DEG",
                   help="with --segments: largest angle between the normals of joined faces"
                        " or neighbouring points, over 0 and under 180 degrees (default 30:"
                        " a cylinder of 13 or more facets stays one region)")


def check_args(args: argparse.Namespace) -> None:
    """The options of ``--segments``, each error one line, before the scan is read."""
    from meshmap.errors import ParameterError
    from meshmap.fitting.segments import check_angle

    if not args.segments:
        # (--near without --segments, --radius or --cluster: meshmap.cli.fit_cmd.scene_options)
        if args.angle is not None:
            raise ParameterError("--angle applies with --segments only")
        return
    if args.mesh:
        raise ParameterError("--segments fits each smooth region; --mesh flattens the whole"
                             " mesh: give one of them")
    if args.type is not None:
        raise ParameterError("--segments chooses each segment's type; drop --type")
    if args.png:
        raise ParameterError("--segments writes the segment's surface file (.json) only")
    if any(not path.lower().endswith(".json") for path in args.output or []):
        raise ParameterError("--segments writes the segment's surface file (.json) only")
    if args.angle is not None:
        check_angle(args.angle)


def run(args: argparse.Namespace, targets: list[tuple[str, str]]) -> int:
    """Read, split, fit every segment, pick the one under ``--near``, write, report."""
    from meshmap.cli.fit_cmd import _has_faces
    from meshmap.cli.options import parse_point
    from meshmap.cli.progress import Progress
    from meshmap.errors import ParameterError
    from meshmap.export.atomic import AtomicOutputs
    from meshmap.export.json import dumps
    from meshmap.fitting import segments as seg

    near = parse_point(args.near, "--near")
    bar = Progress()
    try:
        if _has_faces(args.scan):
            from meshmap.mesh.build import load_mesh

            cleaning = [o for o in ("crop", "remove_planes", "cluster", "radius")
                        if getattr(args, o)]
            if cleaning:
                raise ParameterError(f"--{cleaning[0].replace('_', '-')} cleans a point cloud;"
                                     " a mesh's segments are its faces' regions")

            mesh = load_mesh(args.scan)
            vertices, faces = mesh.vertices, mesh.faces
            angle = seg.MESH_ANGLE if args.angle is None else seg.check_angle(args.angle)
            found = seg.segment_mesh(vertices, faces, angle=angle, seed=args.seed,
                                     progress=bar)
            repairs = list(mesh.repairs)
        else:
            from meshmap.cli.fit_cmd import scene_steps
            from meshmap.fitting import load_points

            vertices, faces, repairs = load_points(args.scan, min_points=0), None, []
            vertices, scene = scene_steps(args, vertices)
            angle = seg.CLOUD_ANGLE if args.angle is None else seg.check_angle(args.angle)
            found = seg.segment_cloud(vertices, angle=angle, seed=args.seed, progress=bar)
    finally:
        bar.close()
    report: dict = {"scan": args.scan, "kind": found.kind, "angle": found.angle,
                    "repairs": repairs, "scene": [] if faces is not None else scene,
                    "segments": found.as_list()}
    if found.kind == "mesh":
        report["faces"] = len(faces)
    else:
        report["points"] = len(vertices)
        report["unassigned"] = int((found.labels < 0).sum())
    chosen = None
    if near is not None:
        chosen, dist, which = seg.nearest_segment(found, near, vertices, faces)
        report["near"] = {"point": near, "segment": chosen.index,
                          "face" if faces is not None else "nearest_point": which,
                          "distance": dist}
    elif len(found.segments) == 1:
        chosen = found.segments[0]
    if targets and chosen is None:
        raise ParameterError(f"-o writes one segment's surface and {args.scan} has"
                             f" {len(found.segments)}: give --near X,Y,Z to pick one")
    if targets and chosen.fit is None:
        raise ParameterError(f"segment {chosen.index} was not fitted ({chosen.skipped});"
                             " pick another with --near")
    out = AtomicOutputs(inputs=[args.scan])
    for _, path in targets:
        doc = chosen.fit.as_dict()
        doc["scan"] = args.scan
        doc["segment"] = chosen.as_dict()
        out.add(path, dumps(doc))
    report["outputs"] = out.commit()
    sys.stdout.write(dumps(report) if args.json else summary(report))
    return 0


def _params(s: dict) -> str:
    if s["params"] is None:
        return "-"
    return ", ".join(f"{k} = {v:.9g}" for k, v in s["params"].items()) or "-"


def _vec(v: list[float] | None, fmt: str) -> str:
    return "-" if v is None else "(" + ", ".join(format(c, fmt) for c in v) + ")"


def summary(r: dict) -> str:
    """The segments as a table, then the one ``--near`` picked and the files written."""
    segs = r["segments"]
    mesh = r["kind"] == "mesh"
    what = (f"{r['faces']:,} faces" if mesh else
            f"{r['points']:,} points ({r['unassigned']:,} in no segment)")
    plural = "" if len(segs) == 1 else "s"
    lines = [f"{r['scan']}: {what}, {len(segs)} segment{plural} (normals joined under"
             f" {r['angle']:g} degrees)"]
    from meshmap.cli.fit_cmd import scene_lines

    lines += scene_lines(r)
    size = "area" if mesh else "points"
    lines.append(f"  {'#':>4}  {'family':<34} {size:>11} {'faces' if mesh else '':>6}"
                 f"  {'rms':>9}  params / centre / axis")
    picked = r.get("near", {}).get("segment")
    for s in segs:
        mark = "*" if s["index"] == picked else " "
        amount = num(s["area"], ".5g") if mesh else f"{s['points']:,}"
        family = s["family"] or "(not fitted)"
        lines.append(f" {mark}{s['index']:>4}  {family:<34} {amount:>11}"
                     f" {s['faces'] if mesh else '':>6}  {num(s['rms'], '.2e'):>9}  "
                     + (_params(s) if s["family"] else s["skipped"]))
        if s["family"]:
            lines.append(f"  {'':>4}  {'':<34} {'':>11} {'':>6}  {'':>9}  centre"
                         f" {_vec(s['center'], '.6g')}  axis {_vec(s['axis'], '.6f')}")
    if "near" in r:
        n = r["near"]
        by = f"face {n['face']}" if "face" in n else f"point {n['nearest_point']}"
        lines.append(f"  near        {_vec(n['point'], 'g')}: segment {n['segment']}"
                     f" ({by} at distance {n['distance']:.3g})")
    for path in r.get("outputs", []):
        lines.append(f"  wrote       {path}")
    return "\n".join(lines) + "\n"
