"""G-code for a 3-axis printer (Marlin dialect: Klipper, RepRapFirmware and Prusa firmware
accept these words too).

The file: a header of ``;`` comments describing the job (the surface, the map, the pattern or
the points, K, the distortion, the settings, the estimated length, filament and time);
``G21`` (millimetres), ``G90`` (absolute positions), ``M83`` or ``M82`` (relative or
absolute E); the start code (heating, homing: only from the printer profile or
``--start-gcode``); the modes again, in case the start code changed them, and ``G92 E0``;
then for every layer and every piece of the path a travel (retract, lift, across, lower,
prime) and ``G1 X Y Z E`` moves whose E is proportional to each move's 3D length; a
retreat above the part and the end code.

Travels use ``G0`` with their own feed; printing moves ``G1`` after a ``G1 F`` line that sets
the printing feed. Positions and feeds have ``decimals`` decimals, E two more (a 0.1 mm move
extrudes a few thousandths of a millimetre of filament); E is computed from the written
positions, and each E of a relative job is the difference of the rounded running total, so
rounding never accumulates. The geometry is :mod:`meshmap.printing.program`'s.
"""

from __future__ import annotations

import json

import numpy as np

from meshmap.printing.program import Program, build_program
from meshmap.printing.settings import GcodeSettings
from meshmap.toolpath import Toolpath

__all__ = ["render"]

#: Rows formatted by one ``%`` operation (bounds the memory of the Python floats).
_CHUNK = 50_000


def render(toolpath: Toolpath, settings: GcodeSettings | None = None) -> str:
    """The G-code of ``toolpath`` printed with ``settings`` (default: the generic Marlin
    printer's, :func:`meshmap.printing.settings.gcode_settings`).

    Raises
    ------
    ParameterError
        The job leaves the machine's volume, folds an offset surface, or is over the limits
        (see :func:`meshmap.printing.program.build_program`).
    """
    if settings is None:
        from meshmap.printing.settings import gcode_settings

        settings = gcode_settings()
    program = build_program(toolpath, settings)
    return "".join(_Writer(program).text(toolpath))


class _Writer:
    """Formats a :class:`Program`, keeping the running E total."""

    def __init__(self, program: Program) -> None:
        self.program = program
        s = program.settings
        self.prof = s.profile
        self.d = s.decimals
        self.de = s.decimals + 2
        self.scale = 10 ** self.de
        self.relative = self.prof.extrusion == "relative"
        self.total = 0.0  # filament pushed so far, exact
        self.written = 0  # filament written so far, in units of 10^-de mm

    def f(self, x: float) -> str:
        """A position or a feed, with the job's decimals (never ``-0``)."""
        return f"{float(np.round(x, self.d)) + 0.0:.{self.d}f}"

    def text(self, toolpath: Toolpath) -> list[str]:
        """The file, in pieces."""
        p, prog, f = self.prof, self.program, self.f
        out = [header(toolpath, prog)]
        e_mode = "M83 ; relative E" if self.relative else "M82 ; absolute E"
        modes = f"G90 ; absolute positions\n{e_mode}\n"
        out.append("G21 ; millimetres\n" + modes)
        out.append(f"; start code ({prog.settings.start_source})\n")
        out.append(_code(p.start_gcode))
        out.append("; end of the start code\n" + modes + "G92 E0\n")
        start, end = prog.ends()
        first = start[0]
        out.append(f"G0 Z{f(prog.safe_z)} F{f(p.z_feed)} ; above the part\n"
                   f"G0 X{f(first[0])} Y{f(first[1])} F{f(p.travel_feed)}\n"
                   f"G0 Z{f(first[2])} F{f(p.z_feed)}\n")
        count = 0
        layers = len(prog.offsets)
        for layer in range(layers):
            tips = np.round(prog.tips(layer), self.d) + 0.0
            along = "+Z" if prog.settings.offset_along == "z" else "the normal"
            out.append(f"; layer {layer + 1} of {layers}, {f(prog.offsets[layer])} mm from the"
                       f" surface along {along}\n")
            for run in prog.runs:
                if count:
                    out.append(self._travel(start[count], prog.travel_z[count - 1]))
                out.append(f"G1 F{f(p.feed)}\n")
                out.extend(self._moves(tips[run]))
                count += 1
        out.append("; the end\n" + self._retract(-1)
                   + f"G0 Z{f(prog.safe_z)} F{f(p.z_feed)} ; above the part\n")
        out.append(f"; end code ({prog.settings.end_source})\n")
        out.append(_code(p.end_gcode))
        return out

    def _retract(self, sign: int) -> str:
        """``G1 E`` pulling the filament back (sign -1) or pushing it again (+1)."""
        p = self.prof
        if p.retract <= 0:
            return ""
        amount = int(round(p.retract * self.scale))
        if self.relative:
            value = sign * amount
        else:
            value = self.written - amount if sign < 0 else self.written
        return f"G1 E{value / self.scale:.{self.de}f} F{self.f(p.retract_feed)}\n"

    def _travel(self, b: np.ndarray, z: float) -> str:
        """Retract, lift to ``z``, cross to above ``b``, lower onto it, prime."""
        p, f = self.prof, self.f
        return (self._retract(-1)
                + f"G0 Z{f(z)} F{f(p.z_feed)} ; travel\n"
                + f"G0 X{f(b[0])} Y{f(b[1])} F{f(p.travel_feed)}\n"
                + f"G0 Z{f(b[2])} F{f(p.z_feed)}\n"
                + self._retract(+1))

    def _moves(self, rows: np.ndarray) -> list[str]:
        """``G1 X Y Z E`` from the run's first tip to each of the others."""
        length = np.linalg.norm(np.diff(rows, axis=0), axis=1)
        running = self.total + np.cumsum(length * self.program.settings.e_per_mm)
        units = np.rint(running * self.scale).astype(np.int64)
        if self.relative:
            e = np.diff(units, prepend=self.written)
        else:
            e = units
        self.total, self.written = float(running[-1]), int(units[-1])
        table = np.column_stack([rows[1:], e / self.scale])
        line = f"G1 X%.{self.d}f Y%.{self.d}f Z%.{self.d}f E%.{self.de}f\n"
        return [(line * len(chunk)) % tuple(chunk.ravel().tolist())
                for chunk in np.array_split(table, max(1, -(-len(table) // _CHUNK)))]


def _code(text: str) -> str:
    """Start or end code, one command a line, ending with a newline."""
    lines = [line.rstrip() for line in text.replace("\r\n", "\n").replace("\r", "\n").split("\n")]
    body = "\n".join(line for line in lines if line)
    return body + "\n" if body else ""


def _json(x: object) -> str:
    from meshmap.export.json import _clean

    return json.dumps(_clean(x), separators=(", ", ": "))


def header(toolpath: Toolpath, program: Program) -> str:
    """The ``;`` comments describing the job."""
    from meshmap import __version__

    r = toolpath.as_dict()
    g = program.summary()
    s, p = program.settings, program.settings.profile
    d = r["distortion"]
    lines = [
        f"G-code by meshmap {__version__}: a path on a surface for a 3-axis printer"
        " (Marlin dialect)",
        f"path: {r['name']}, {r['samples']} samples in {r['pieces']}"
        f" piece{'s' if r['pieces'] > 1 else ''},"
        f" {r['parameter']} {r[r['parameter']][0]:.6g} .. {r[r['parameter']][1]:.6g},"
        f" length {r['length_3d']:.6g} mm on the surface",
        f"surface: {toolpath.surface.label}, {r['map']} map ({r['map_kind']}):"
        f" {_json(r['surface'])}",
    ]
    if "pattern" in r:
        lines.append(f"pattern: {_json(r['pattern'])}")
    if "K" in r:
        lines.append(f"K: {_json(r['K'])}")
    if "points" in r:
        lines.append(f"points: {len(r['points'])}, largest offset from the surface"
                     f" {r.get('max_offset', float('nan')):.3g} mm")
    if "placement" in r:
        pl = r["placement"]
        lines.append(f"placement: {pl['verdict']}, {pl['transform']} K, objective"
                     f" {pl['objective']}, worst miss {pl['max_error']:.3g}")
    if "resampling" in r:
        lines.append(f"resampling: {_json(r['resampling'])}")
    lines += [
        f"distortion: lengths {_num(d['sigma_min'])} .. {_num(d['sigma_max'])}, worst"
        f" sigma1/sigma2 {_num(d['conformal_max'])}, areas {_num(d['area_min'])} .."
        f" {_num(d['area_max'])}",
        f"printer: {p.name} ({p.source}): bed {p.bed[0]:g} x {p.bed[1]:g} x {p.bed[2]:g} mm,"
        f" nozzle {p.nozzle_diameter:g} mm, filament {p.filament_diameter:g} mm",
        f"bead: {p.line_width:g} x {p.layer_height:g} mm, E per mm {s.e_per_mm:.6g}"
        f" ({g['e_per_mm_from']}), {p.extrusion} E",
        f"feeds: print {p.feed:g}, travel {p.travel_feed:g}, z {p.z_feed:g} mm/min;"
        f" retract {p.retract:g} mm at {p.retract_feed:g} mm/min",
        f"layers: {s.layers}, offsets {g['offsets'][0]:.6g} .. {g['offsets'][1]:.6g} mm along"
        f" {'+Z' if s.offset_along == 'z' else 'the normal'}; origin {_json(list(s.origin))};"
        f" travels {g['travels']} at {p.travel_clearance:g} mm above the surface",
        f"estimated: printed {g['printed_length']:.6g} mm, travel {g['travel_length']:.6g} mm,"
        f" filament {g['filament_length']:.6g} mm ({g['filament_volume']:.6g} mm^3), time"
        f" {_clock(g['time'])} (at the feeds, without acceleration)",
    ]
    return "".join("; " + " ".join(line.splitlines()) + "\n" for line in lines)


def _num(x: float | None) -> str:
    return "n/a" if x is None else f"{x:.6g}"


def _clock(seconds: float) -> str:
    s = int(round(seconds))
    return f"{s // 3600}:{s // 60 % 60:02d}:{s % 60:02d}"
