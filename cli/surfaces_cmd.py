"""``meshmap surfaces``: every surface, its parameters, its maps and each map's kind."""

from __future__ import annotations

import argparse
import sys

NAME = "surfaces"
HELP = "list the surfaces, their parameters, their maps and each map's kind"
EPILOG = """examples:
  meshmap surfaces
  meshmap surfaces --json
"""


def add_args(p: argparse.ArgumentParser) -> None:
    """Options of ``meshmap surfaces``."""
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")


def catalogue() -> list[dict]:
    """JSON-ready description of every surface family and its maps."""
    from meshmap import SURFACES

    out = []
    for name, cls in SURFACES.items():
        maps = []
        for map_name, chart in cls.CHARTS.items():
            maps.append({
                "name": map_name,
                "kind": chart.kind,
                "source": chart.source,
                "description": chart.description,
            })
        out.append({
            "type": name,
            "equation": cls.equation,
            "params": [
                {"name": p.name, "description": p.description, "default_from": p.default_from}
                for p in cls.PARAMS
            ],
            "maps": maps,
        })
    return out


def run(args: argparse.Namespace) -> int:
    """Print the catalogue."""
    from meshmap.export.json import dumps

    cat = catalogue()
    if args.json:
        sys.stdout.write(dumps({"surfaces": cat}))
        return 0
    lines = []
    w = max(len(s["type"]) for s in cat)
    for s in cat:
        params = ", ".join(
            p["name"] + (f" (default {p['default_from']})" if p["default_from"] else "")
            for p in s["params"]
        ) or "none"
        lines.append(f"{s['type']:<{w}} {s['equation']}")
        lines.append(f"{'':<{w}} parameters: {params}")
        for m in s["maps"]:
            lines.append(f"{'':<13}{m['name']:<17}{m['kind']:<11}{m['description']}")
        lines.append("")
    lines.append("Kinds are for general parameters; some maps become exact in special cases")
    lines.append("(e.g. the paper's cylinder map is isometric only for a = 1). auto picks the")
    lines.append("strongest kind available: isometric > conformal > equiareal > none.")
    sys.stdout.write("\n".join(lines) + "\n")
    return 0
