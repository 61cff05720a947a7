"""The whole ``meshmap place`` run of the paper's Fig. 2, as a process, beside a baseline.

Times ``python -c "... main(['place', ...])"`` (the interpreter's start, every import, the
solve and the report: what a user waits for), interleaved with the same command on another
checkout (``PYTHONPATH=CHECKOUT``) when ``--baseline`` is given; medians of ``--repeat`` runs.
Also says whether the run imported ``scipy.optimize``. Goal: under 0.6 s.

    python benchmarks/place_cli.py [--baseline /tmp/place-baseline] [--repeat 7]
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time

FIG2 = ("place --surface cylinder --param a=1 --pattern spiral --pattern-param omega=2"
        " --theta 0:6pi --bounds z=-1:2 --bounds y=0.5:1")
CODE = ("import sys; from meshmap.cli.main import main; code = main({argv!r});"
        " print('scipy.optimize' in sys.modules, file=sys.stderr); sys.exit(code)")


def run_once(pythonpath: str | None) -> tuple[float, bool]:
    """Seconds of one whole run, and whether it imported scipy.optimize."""
    env = dict(os.environ)
    if pythonpath:
        env["PYTHONPATH"] = pythonpath
    t0 = time.perf_counter()
    done = subprocess.run([sys.executable, "-c", CODE.format(argv=FIG2.split())], env=env,
                          cwd=tempfile.gettempdir(), capture_output=True, text=True, check=True)
    seconds = time.perf_counter() - t0
    return seconds, done.stderr.strip().splitlines()[-1] == "True"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--baseline", metavar="CHECKOUT", help="another checkout of meshmap")
    ap.add_argument("--repeat", type=int, default=7)
    args = ap.parse_args(argv)
    ours, theirs = [], []
    for _ in range(args.repeat):
        ours.append(run_once(None))
        if args.baseline:
            theirs.append(run_once(os.path.abspath(args.baseline)))
    print(f"meshmap {FIG2}: whole run, median of {args.repeat}")
    print(f"{'version':10s} {'seconds':>8s}  scipy.optimize imported")
    rows = [("this", ours)] + ([("baseline", theirs)] if theirs else [])
    for name, runs in rows:
        print(f"{name:10s} {statistics.median(t for t, _ in runs):8.3f}  "
              f"{'yes' if any(s for _, s in runs) else 'no'}")
    if theirs:
        now = statistics.median(t for t, _ in ours)
        print(f"ratio {now / statistics.median(t for t, _ in theirs):.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
