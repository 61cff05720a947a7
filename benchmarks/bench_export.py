"""Export of a 1M-sample path, beside writing the same numbers with ``numpy.savetxt``.

Each section renders one format of a path of ``--n`` samples (a spiral on the paper's
38.1 mm sphere) with meshmap's writer, and writes the numbers that format holds with
``numpy.savetxt`` into memory, in the same run, interleaved; medians of ``--repeat`` runs and
their ratio are printed. Goal: each writer within 2x of ``savetxt``.

* ``gcode``: ``meshmap.export.gcode.render`` on the generic Marlin printer (everything it does
  is timed: the moves, the surface patch and the travel heights, the checks, the header, the
  text), against ``savetxt`` of the same ``X Y Z E`` table with the same formats.

A new format is one more entry of :data:`SECTIONS`: a name and a function that gives the
writer's call and the table the baseline writes.

    python benchmarks/bench_export.py [--n 1000000] [--repeat 5] [--sections gcode]
"""

from __future__ import annotations

import argparse
import io
import math
import statistics
import time
from collections.abc import Callable

import numpy as np

from meshmap import make_pattern, make_surface, map_pattern


def _path(n: int):
    sphere = make_surface("sphere", {"R": 38.1})
    pattern = make_pattern("spiral", {"alpha": 1.0})
    return map_pattern(sphere, pattern, (0, 6 * math.pi), samples=n)


def gcode_section(path) -> tuple[Callable[[], str], np.ndarray, str]:
    """The G-code writer, and the ``X Y Z E`` numbers of its printing moves."""
    from meshmap.export.gcode import render
    from meshmap.printing.settings import gcode_settings

    settings = gcode_settings()
    tips = np.round(path.points + np.asarray(settings.origin) + [0, 0, settings.z_offset], 4)
    e = np.linalg.norm(np.diff(tips, axis=0), axis=1) * settings.e_per_mm
    table = np.column_stack([tips[1:], e])
    return (lambda: render(path, settings)), table, "G1 X%.4f Y%.4f Z%.4f E%.6f"


#: name -> function of the path giving (the writer's call, the baseline's table, its format)
SECTIONS: dict[str, Callable] = {"gcode": gcode_section}


def _savetxt(table: np.ndarray, fmt: str) -> str:
    buf = io.StringIO()
    np.savetxt(buf, table, fmt=fmt)
    return buf.getvalue()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=1_000_000, help="samples of the path")
    parser.add_argument("--repeat", type=int, default=5, help="runs of each (median)")
    parser.add_argument("--sections", nargs="+", choices=list(SECTIONS), default=list(SECTIONS))
    args = parser.parse_args()
    path = _path(args.n)
    print(f"export of a {len(path):,}-sample path, median of {args.repeat} runs")
    print(f"{'format':<10}{'meshmap s':>11}{'savetxt s':>11}{'ratio':>8}  {'MB':>6}  goal <= 2")
    for name in args.sections:
        writer, table, fmt = SECTIONS[name](path)
        ours, base = [], []
        for _ in range(args.repeat):  # interleaved, so that both see the same machine
            t = time.perf_counter()
            text = writer()
            ours.append(time.perf_counter() - t)
            t = time.perf_counter()
            _savetxt(table, fmt)
            base.append(time.perf_counter() - t)
        a, b = statistics.median(ours), statistics.median(base)
        ratio = a / b
        print(f"{name:<10}{a:>11.3f}{b:>11.3f}{ratio:>8.2f}  {len(text) / 1e6:>6.1f}"
              f"  {'ok' if ratio <= 2 else 'MISSED'}")


if __name__ == "__main__":
    main()
