"""Writing a command's outputs and printing its report: the last step of every command."""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Callable, Iterable


def write_and_report(toolpath, targets: list[tuple], args: argparse.Namespace,
                     summarize: Callable[[dict], str] | None = None,
                     inputs: Iterable[str] = ()) -> None:
    """Run the export stages on the path, write every output atomically (never over an
    input), then print the summary, or the JSON report with ``--json``.

    ``summarize`` turns the report into the human summary (:func:`path_summary` by default).
    """
    from meshmap.cli.stages import prepare, writer_options
    from meshmap.export import write_toolpath
    from meshmap.export.json import dumps

    toolpath = prepare(args, toolpath)
    report = toolpath.as_dict()
    report["outputs"] = write_toolpath(toolpath, targets, inputs=inputs,
                                       options=writer_options(args))
    as_json = args.json
    sys.stdout.write(dumps(report) if as_json else (summarize or path_summary)(report))


def num(x: float | None, fmt: str = ".6g") -> str:
    """A number for a summary; ``n/a`` for a missing one (JSON null)."""
    return "n/a" if x is None else format(x, fmt)


def surface_line(r: dict) -> str:
    """``the sphere (R=38.1)`` from a report's surface document; ``the mesh panel.stl`` for a
    mesh."""
    s = r["surface"]
    if s.get("kind") == "mesh":
        return f"the mesh {os.path.basename(s['file'])}"
    params = ", ".join(f"{k}={v:g}" for k, v in s.get("params", {}).items())
    return f"the {s['type']} ({params})" if params else f"the {s['type']}"


def distortion_lines(r: dict) -> list[str]:
    """The summary lines on lengths, angles and areas."""
    d = r["distortion"]
    conf = d["conformal_max"]
    return [
        f"  lengths     scale {num(d['sigma_min'])} .. {num(d['sigma_max'])}  (1 = kept)",
        f"  angles      worst sigma1/sigma2 {conf:.9g}" if conf is not None
        else "  angles      unbounded",
        f"  areas       scale {num(d['area_min'])} .. {num(d['area_max'])}",
    ]


#: The figures of a mesh's flat map in the summary (the JSON report has them all).
SUMMARY_FIGURES = ("length_max", "length_mean", "conformal_max", "area_min", "area_max",
                   "flipped")


def mesh_lines(r: dict) -> list[str]:
    """On a mesh: its repairs, the region flattened and how much the map distorts it."""
    m = r.get("mesh")
    if not m:
        return []
    reg, mp = m["region"], m["map"]
    size = (f"geodesic radius {reg['radius']:.6g}" if reg["radius"] is not None
            else "the whole mesh")
    lines = [f"  mesh        {m['triangles']:,} triangles"
             + (f"; {'; '.join(m['repairs'])}" if m["repairs"] else ", no repairs needed"),
             f"  region      {reg['triangles']:,} triangles, {size} around"
             f" ({', '.join(f'{c:.6g}' for c in reg['center'])})"]
    lines += [f"              {note}" for note in reg["notes"]]
    d = mp["distortion"]
    figures = ", ".join(f"{k} {d[k]:.3g}" for k in SUMMARY_FIGURES if k in d)
    lines.append(f"  flat map    {mp['name']} ({mp['kind']}) over the region: {figures}")
    lines += [f"              {note}" for note in mp["notes"]]
    return lines


def pattern_name(r: dict) -> str:
    """``spiral``, or ``svg drawing 'logo.svg'`` for a design."""
    p = r["pattern"]
    if "pieces" in p and p.get("file"):
        return f"{p['format']} drawing {p['file']!r}"
    return p["name"]


def pieces_line(r: dict) -> list[str]:
    """How many pieces the path has, when more than one."""
    if r.get("pieces", 1) < 2:
        return []
    travel = r["pattern"].get("travel")
    extra = f", {travel:.6g} of travel between them in the plane" if travel else ""
    return [f"  pieces      {r['pieces']} (each after the first starts a break{extra})"]


def outputs_line(r: dict) -> list[str]:
    """The resampling and the G-code job when there are, then ``wrote ...`` when files were
    written."""
    out = []
    if "resampling" in r:
        rs = r["resampling"]
        out.append(f"  resampled   {rs['samples_before']} -> {rs['samples_after']} samples")
    if "gcode" in r:
        g = r["gcode"]
        seconds = int(round(g["time"]))
        out.append(f"  G-code      {g['printer']}, {g['layers']} layer"
                   f"{'s' if g['layers'] > 1 else ''}, printed {g['printed_length']:.6g} mm,"
                   f" filament {g['filament_length']:.6g} mm, about"
                   f" {seconds // 3600}:{seconds // 60 % 60:02d}:{seconds % 60:02d}")
    if r.get("outputs"):
        out.append(f"  wrote       {', '.join(r['outputs'])}")
    return out


def clearance_lines(r: dict) -> list[str]:
    """The nozzle clearance in one line, when it was checked."""
    c = r.get("clearance")
    if not c:
        return []
    nozzle = f"nozzle {c['nozzle_half_angle_deg']:g} deg x {c['nozzle_length']:g}"
    runs = len(c["ranges"])
    found = (f"meets the surface at {c['violations']} samples ({c['local']} local,"
             f" {c['global']} global; {runs} range{'s' if runs != 1 else ''})"
             if c["violations"] else "clear")
    return [f"  clearance   {nozzle}: {found}, worst tilt {c['worst_tilt_deg']:.3g} deg"]


def path_summary(r: dict) -> str:
    """Human-readable summary of a pattern's path report."""
    d = r["distortion"]
    lines = [
        f"{pattern_name(r)} on {surface_line(r)} with the {r['map']} map ({r['map_kind']})",
        f"  samples     {r['samples']}, theta {r['theta'][0]:g} .. {r['theta'][1]:g}",
    ]
    lines += pieces_line(r)
    if r["length_2d"]:
        lines.append(f"  length      {r['length_3d']:.6g} on the surface, {r['length_2d']:.6g}"
                     f" in the plane ({100 * (r['length_3d'] / r['length_2d'] - 1):+.3g}%)")
    lines += distortion_lines(r)
    lines.append(f"  eq. (24)    E_i {d['E_i']:.3g}, E_c {d['E_c']:.3g} (consecutive samples)")
    return "\n".join(lines + mesh_lines(r) + clearance_lines(r) + outputs_line(r)) + "\n"
