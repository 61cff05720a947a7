"""``meshmap fit`` on million-point binary PLY files, beside the bare numpy floor.

What is compared
----------------
For each size (``--sizes``, default 1M and 5M points) one cloud of every family (``--cases``,
default all of :data:`CASES`) is drawn with :func:`meshmap.fitting.synthetic.sample_cloud` in a
random pose, with 0.5 % noise (of the surface's size) and 2 % outliers, and written as binary
little-endian PLY (float32 x, y, z) to a temporary directory. Each is a partial scan:

* ``sphere-cap``: a cap of half-width 60 degrees of a sphere of radius 1.5;
* ``cylinder``: half (180 degrees) of a circular cylinder of radius 0.4, as long as its
  diameter; ``elliptic-cyl``: 240 degrees of an elliptic one (0.5, 0.3);
* ``ellipsoid``: a whole triaxial ellipsoid (1, 0.7, 0.5); ``ellipsoid-cap``: the half
  (a cap of 90 degrees about its shortest axis) of one of (1, 0.8, 0.6);
* ``paraboloid``: a circular paraboloid patch up to height 1; ``ell-paraboloid``: 270 degrees
  of an elliptic one; ``saddle``: a hyperbolic paraboloid patch;
* ``cone``: a 240-degree sector of a circular cone between z = 0.3 and 1.3;
* ``hyperboloid-1``: 270 degrees of a circular hyperboloid of one sheet; ``hyperboloid-2``:
  one sheet of a hyperboloid of two, from its vertex to three times its height;
* ``torus``: half (180 degrees of longitude) of a torus (1, 0.3);
* ``plane``: a 300-degree sector of a disk.

Two commands are then run on each file, each as its own process:

* ``python -m meshmap fit FILE --json`` (``--type`` with ``--force``);
* ``python benchmarks/floor_fit.py FILE``: the least any fitter must do, in bare numpy:
  parse the header, ``np.fromfile`` with a structured dtype, float64 ``(N, 3)``, the
  ``(N, 10)`` design matrix of eq. (1) and the smallest eigenvector of ``D^T D`` (one plain
  algebraic least-squares quadric, no robustness, pose or type).

How
---
* **Time**: wall time of the whole process (interpreter start and imports included, with
  meshmap's bytecode compiled first as an installed copy has it: :func:`compile_bytecode`), the
  median of ``--repeat`` (3) runs, the two commands interleaved so that both see the same
  machine load; the ratio meshmap / floor is from the same run. Goal: within 3x at 5M points.
* **Memory**: each command is run once more inside a small wrapper interpreter that executes
  it in-process (``runpy``) and reports ``getrusage(RUSAGE_SELF).ru_maxrss`` at exit, with the
  list of modules it had loaded; a second interpreter that only imports those modules gives
  the baseline. "extra" is peak minus baseline, quoted against the raw array ``N * 3 * 8``
  bytes (the float64 points). Goal: meshmap's extra under 3x the raw array.
* **Accuracy**: from meshmap's JSON, against the truth: the type found (it must be the true
  one), the largest relative error of its parameters, the centre's offset (a cylinder's axis
  line's, a plane's along its normal) over the surface's size, the angle of the local z axis
  (and x axis, where the surface is not one of revolution), the RMS over the noise's sigma,
  and inliers found against the true inlier count. For the sphere and the circular cylinder
  the floor's own plain least-squares quadric is read the same way, to show what outliers do
  to it.

Machines here are noisy (two cores): read the ratios, not the absolute times.

    python benchmarks/bench_fit.py [--sizes 1e6,5e6] [--cases sphere-cap,torus] [--repeat 3]
        [--force] [--no-memory] [--keep DIR]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from meshmap.fitting.synthetic import Cloud, sample_cloud

HERE = Path(__file__).resolve().parent
FLOOR = HERE / "floor_fit.py"

#: One partial scan of every family: a cap, a sector or a patch (the region options of
#: sample_cloud), parameters in the fit's standard form (a >= b, a >= b >= c).
CASES = {
    "sphere-cap": {"kind": "sphere", "params": {"R": 1.5}, "coverage": 60},
    "cylinder": {"kind": "cylinder", "params": {"a": 0.4}, "coverage": 180, "length": 0.8},
    "elliptic-cyl": {"kind": "cylinder", "params": {"a": 0.5, "b": 0.3}, "coverage": 240,
                     "length": 1.0},
    "ellipsoid": {"kind": "ellipsoid", "params": {"a": 1.0, "b": 0.7, "c": 0.5}},
    "ellipsoid-cap": {"kind": "ellipsoid", "params": {"a": 1.0, "b": 0.8, "c": 0.6},
                      "coverage": 90},
    "paraboloid": {"kind": "paraboloid", "params": {"a": 0.8}, "coverage": 360},
    "ell-paraboloid": {"kind": "paraboloid", "params": {"a": 1.0, "b": 0.6},
                       "coverage": 270},
    "saddle": {"kind": "hyperbolic-paraboloid", "params": {"a": 1.2, "b": 0.8}},
    "cone": {"kind": "cone", "params": {"a": 0.5}, "coverage": 240},
    "hyperboloid-1": {"kind": "hyperboloid-one-sheet", "params": {"a": 0.5, "c": 0.8},
                      "coverage": 270},
    "hyperboloid-2": {"kind": "hyperboloid-two-sheets", "params": {"a": 0.6, "c": 0.5}},
    "torus": {"kind": "torus", "params": {"c": 1.0, "a": 0.3}, "coverage": 180},
    "plane": {"kind": "plane", "params": {}, "coverage": 300},
}
NOISE, OUTLIERS = 0.005, 0.02

#: This process's own peak RSS in KiB. VmHWM, not ru_maxrss: Linux keeps ru_maxrss across
#: exec, so a child started (by vfork + exec) from a big process would report the parent's.
_PEAK = r"""
import atexit, importlib, json, os, resource, runpy, sys
def _peak_kb():
    try:
        for line in open("/proc/self/status"):
            if line.startswith("VmHWM:"):
                return int(line.split()[1])
    except OSError:
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
"""

#: Runs ``sys.argv[1:]`` in-process (a module with -m, else a script) and writes its peak RSS
#: and loaded modules to the file named by $BENCH_RSS_OUT at exit.
_WRAPPER = _PEAK + r"""
def _report():
    with open(os.environ["BENCH_RSS_OUT"], "w") as fh:
        json.dump({"maxrss_kb": _peak_kb(), "modules": list(sys.modules)}, fh)
atexit.register(_report)
args = sys.argv[1:]
if args[0] == "-m":
    sys.argv = [args[1]] + args[2:]
    runpy.run_module(args[1], run_name="__main__", alter_sys=True)
else:
    sys.argv = args
    sys.path.insert(0, os.path.dirname(os.path.abspath(args[0])))
    runpy.run_path(args[0], run_name="__main__")
"""

#: Imports the modules listed in the file $BENCH_MODULES and prints its peak RSS: the baseline.
_BASELINE = _PEAK + r"""
for name in json.load(open(os.environ["BENCH_MODULES"])):
    if name in sys.modules or name == "__main__" or name.endswith(".__main__"):
        continue
    try:
        importlib.import_module(name)
    except Exception:
        pass
print(_peak_kb())
"""


# --- files ---------------------------------------------------------------------------------
def write_ply(path: Path, points: np.ndarray) -> None:
    """Binary little-endian PLY with float32 vertex x, y, z."""
    header = (
        "ply\nformat binary_little_endian 1.0\ncomment meshmap bench_fit synthetic cloud\n"
        f"element vertex {len(points)}\n"
        "property float x\nproperty float y\nproperty float z\nend_header\n"
    )
    with open(path, "wb") as fh:
        fh.write(header.encode("ascii"))
        np.ascontiguousarray(points, dtype="<f4").tofile(fh)


def make_cloud(case: str, n: int, seed: int) -> Cloud:
    spec = dict(CASES[case])
    return sample_cloud(spec.pop("kind"), spec.pop("params"), n, noise=NOISE,
                        outliers=OUTLIERS, rotation="random", center=(0.3, -0.2, 1.1),
                        seed=seed, **spec)


# --- running -------------------------------------------------------------------------------
def commands(args, path: Path, kind: str) -> dict[str, list[str]]:
    """The argv (after the interpreter) of each tool."""
    fit = ["fit", str(path), "--json"] + (["--type", kind] if args.force else [])
    mm = [args.fit_script, *fit] if args.fit_script else ["-m", "meshmap", *fit]
    return {"meshmap": mm, "floor": [str(FLOOR), str(path)]}


def run(argv: list[str], timeout: float) -> tuple[float, subprocess.CompletedProcess]:
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, *argv], check=False, capture_output=True, text=True,
                          timeout=timeout)
    return time.perf_counter() - t0, proc


def peak_memory(argv: list[str], timeout: float, tmp: Path) -> tuple[int, int] | None:
    """``(peak, baseline)`` RSS in bytes of ``argv`` run in-process, or None if it failed."""
    out = tmp / "rss.json"
    env = {**os.environ, "BENCH_RSS_OUT": str(out)}
    proc = subprocess.run([sys.executable, "-c", _WRAPPER, *argv], check=False, capture_output=True,
                          text=True, timeout=timeout, env=env)
    if proc.returncode != 0 or not out.exists():
        return None
    info = json.loads(out.read_text())
    mods = tmp / "modules.json"
    mods.write_text(json.dumps(info["modules"]))
    base = subprocess.run([sys.executable, "-c", _BASELINE], check=False, capture_output=True,
                          text=True, timeout=timeout,
                          env={**os.environ, "BENCH_MODULES": str(mods)})
    out.unlink()
    return info["maxrss_kb"] * 1024, int(base.stdout.split()[-1]) * 1024


# --- accuracy ------------------------------------------------------------------------------
def _angle(u, v) -> float:
    u, v = np.asarray(u, float), np.asarray(v, float)
    c = abs(np.dot(u, v)) / (np.linalg.norm(u) * np.linalg.norm(v))
    return math.degrees(math.acos(min(1.0, c)))


def _line_offset(point, c0, axis) -> float:
    d = np.asarray(point, float) - c0
    return float(np.linalg.norm(d - np.dot(d, axis) * axis))


def truth_errors(cloud: Cloud, radius: float | list[float] | None, axis, center) -> dict:
    """Errors of a sphere / cylinder estimate against the cloud's truth (the floor's)."""
    r_true = cloud.params["R"] if cloud.kind == "sphere" else cloud.params["a"]
    out: dict = {}
    if radius is not None:
        radii = np.atleast_1d(np.asarray(radius, float))
        out["param_err"] = float(np.max(np.abs(radii - r_true)) / r_true)
        out["param"] = "R" if cloud.kind == "sphere" else "a"
    if center is not None:
        if cloud.kind == "sphere":
            out["center_err"] = float(np.linalg.norm(np.asarray(center) - cloud.center) / r_true)
        elif axis is not None:  # the true patch centre to the fitted axis line
            ax = np.asarray(axis, float) / np.linalg.norm(axis)
            out["center_err"] = _line_offset(cloud.center, np.asarray(center, float), ax) / r_true
    if axis is not None and cloud.kind != "sphere":
        out["axis_deg"] = _angle(axis, cloud.axis)
    return out


#: The families whose centre slides along the axis (the offset of the axis line is compared)
#: and whose centre slides in the surface (the offset along the normal is compared).
_LINE_CENTRE = ("cylinder",)
_PLANE_CENTRE = ("plane",)


def meshmap_errors(cloud: Cloud, doc: dict) -> dict:
    """Errors of ``meshmap fit --json``'s answer against the truth, for every family.

    ``param_err``: the largest relative error of the parameters both have (a circular fit
    writes ``a`` only), with its name; ``center_err``: the offset of the fitted centre from
    the true one (cylinder: of the true centre from the fitted axis line; plane: along the
    normal) over the surface's size; ``axis_deg``: the angle between the local z axes, and
    between the x axes too where the truth is not a surface of revolution (sign ignored);
    ``type_ok``: the fitted type is the true one.
    """
    surface = doc.get("surface", doc)
    p = surface.get("params") or {}
    rot = np.asarray(surface["rotation"], float)
    center = np.asarray(surface["center"], float)
    out: dict = {"type": surface.get("type"), "type_ok": surface.get("type") == cloud.kind,
                 "rms": doc.get("rms"), "inliers": doc.get("inliers")}
    if not out["type_ok"]:
        return out
    errs = {k: abs(p[k] - v) / v for k, v in cloud.params.items() if k in p}
    if errs:
        worst = max(errs, key=errs.get)
        out["param"], out["param_err"] = worst, float(errs[worst])
    scale = cloud.scale
    if cloud.kind in _LINE_CENTRE:
        out["center_err"] = _line_offset(cloud.center, center, rot[:, 2]) / scale
    elif cloud.kind in _PLANE_CENTRE:
        out["center_err"] = abs(float(np.dot(cloud.center - center, rot[:, 2]))) / scale
    else:
        out["center_err"] = float(np.linalg.norm(center - cloud.center)) / scale
    if cloud.kind != "sphere":
        angles = [_angle(rot[:, 2], cloud.rotation[:, 2])]
        circular = "b" not in cloud.params or cloud.params["b"] == cloud.params["a"]
        if cloud.kind == "ellipsoid" or (not circular and cloud.kind != "plane"):
            angles.append(_angle(rot[:, 0], cloud.rotation[:, 0]))
        out["axis_deg"] = max(angles)
    return out


def floor_errors(cloud: Cloud, text: str) -> dict:
    """Radius, centre and axis implied by the floor's quadric ``A..J`` (sphere or cylinder)."""
    try:
        a = np.array([float(w.split("=")[1]) for w in text.split()])
        A, B, C, D, E, F, G, H, I, J = a
    except (IndexError, ValueError):
        return {}
    M = np.array([[A, D, E], [D, B, F], [E, F, C]])
    b = np.array([G, H, I])
    lam, vec = np.linalg.eigh(M)
    if cloud.kind == "sphere":
        c = np.linalg.solve(M, -b)
        k = c @ M @ c - J
        return truth_errors(cloud, math.sqrt(max(k / lam.mean(), 0.0)), None, c)
    order = np.argsort(np.abs(lam))  # the axis: the eigenvalue nearest zero
    axis, big = vec[:, order[0]], order[1:]
    c = -sum(vec[:, i] * (vec[:, i] @ b) / lam[i] for i in big)
    k = c @ M @ c - J
    radii = [math.sqrt(max(k / lam[i], 0.0)) for i in big]
    return truth_errors(cloud, radii, axis, c)


# --- report --------------------------------------------------------------------------------
def _fmt(x, spec=".3g", none="-") -> str:
    return none if x is None else format(x, spec)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter,
                                 epilog=__doc__.split("\n\n", 1)[1])
    ap.add_argument("--sizes", default="1e6,5e6", help="comma-separated point counts")
    ap.add_argument("--cases", default=",".join(CASES), help=f"of: {', '.join(CASES)}")
    ap.add_argument("--repeat", type=int, default=3, help="timed runs per command (median)")
    ap.add_argument("--seed", type=int, default=2026)
    ap.add_argument("--force", action="store_true",
                    help="pass --type (the true family) to meshmap fit")
    ap.add_argument("--no-memory", action="store_true", help="skip the peak-RSS runs")
    ap.add_argument("--timeout", type=float, default=900.0, help="seconds per process")
    ap.add_argument("--keep", metavar="DIR", help="write the PLY files here and keep them")
    ap.add_argument("--fit-script", metavar="PATH",
                    help="run this script instead of `python -m meshmap` (same arguments:"
                         " fit FILE --json), e.g. to try the benchmark on a stand-in")
    args = ap.parse_args(argv)
    sizes = [int(float(s)) for s in args.sizes.split(",") if s.strip()]
    cases = [c.strip() for c in args.cases.split(",") if c.strip()]
    for c in cases:
        if c not in CASES:
            ap.error(f"unknown case {c!r} (cases: {', '.join(CASES)})")

    compile_bytecode()
    with tempfile.TemporaryDirectory(prefix="meshmap-bench-fit-") as tmpdir:
        tmp = Path(tmpdir)
        where = Path(args.keep) if args.keep else tmp
        where.mkdir(parents=True, exist_ok=True)
        print(f"python {sys.version.split()[0]}, numpy {np.__version__}, {os.cpu_count()} cpus;"
              f" repeat {args.repeat}; files in {where}")
        rows = []
        for n in sizes:
            for case in cases:
                cloud = make_cloud(case, n, args.seed)
                path = where / f"{case}-{n}.ply"
                write_ply(path, cloud.points)
                del cloud
                rows.append(bench_file(args, case, n, path, tmp))
                if not args.keep:
                    path.unlink()
        print_report(rows, args)
    return 0


def compile_bytecode() -> None:
    """Compile meshmap's modules to bytecode first, as ``pip install`` does.

    An editable install, or a machine with ``PYTHONDONTWRITEBYTECODE`` set (as here), would
    otherwise recompile every module in every timed process (0.1-0.2 s), which no installed
    copy does. Python reads bytecode that exists whatever that variable says.
    """
    import compileall
    import importlib

    for name in ("meshmap", "meshmap.fitting", "meshmap.cli"):
        for folder in importlib.import_module(name).__path__:
            compileall.compile_dir(folder, quiet=1)


def bench_file(args, case: str, n: int, path: Path, tmp: Path) -> dict:
    cloud = make_cloud(case, 16, args.seed)  # the truth only (same seed: same pose)
    cmds = commands(args, path, CASES[case]["kind"])
    times: dict[str, list[float]] = {"meshmap": [], "floor": []}
    out: dict[str, subprocess.CompletedProcess] = {}
    failed: dict[str, str] = {}
    print(f"  {case} {n:,} points: {path.stat().st_size / 2**20:.0f} MiB ...", flush=True)
    for _ in range(args.repeat):
        for tool in ("floor", "meshmap"):
            if tool in failed:
                continue
            try:
                dt, proc = run(cmds[tool], args.timeout)
            except subprocess.TimeoutExpired:
                failed[tool] = f"timed out after {args.timeout:g} s"
                continue
            if proc.returncode != 0:
                tail = (proc.stderr.strip() or proc.stdout.strip()).splitlines()[-3:]
                failed[tool] = f"exit {proc.returncode}: " + " | ".join(tail)
                continue
            times[tool].append(dt)
            out.setdefault(tool, proc)
    row = {"case": case, "n": n, "raw": n * 3 * 8, "failed": failed, "times": times}
    if "meshmap" in out:
        try:
            row["meshmap_acc"] = meshmap_errors(cloud, json.loads(out["meshmap"].stdout))
        except (ValueError, KeyError, TypeError) as err:
            failed["meshmap"] = f"unreadable --json output ({err})"
    if "floor" in out and cloud.kind in ("sphere", "cylinder") and cloud.params.get(
            "b", cloud.params.get("a")) == cloud.params.get("a"):
        row["floor_acc"] = floor_errors(cloud, out["floor"].stdout)
    row["n_inliers"] = n - round(OUTLIERS * n)
    row["sigma"] = cloud.sigma
    if not args.no_memory:
        for tool in ("floor", "meshmap"):
            if tool not in failed:
                row[f"{tool}_mem"] = peak_memory(cmds[tool], args.timeout, tmp)
    return row


def print_report(rows: list[dict], args) -> None:
    mib = 2**20
    print()
    print(f"Wall time (median of {args.repeat}; process start and imports included) and peak"
          " memory")
    print(f"{'cloud':<14} {'points':>9} {'tool':<8} {'wall s':>7} {'ratio':>6}  "
          f"{'peak MiB':>8} {'base MiB':>8} {'extra MiB':>9} {'extra/raw':>9}")
    for r in rows:
        floor_t = statistics.median(r["times"]["floor"]) if r["times"]["floor"] else None
        for tool in ("floor", "meshmap"):
            t = statistics.median(r["times"][tool]) if r["times"][tool] else None
            ratio = t / floor_t if (t and floor_t) else None
            mem = r.get(f"{tool}_mem")
            peak = base = extra = rel = None
            if mem:
                peak, base = mem[0] / mib, mem[1] / mib
                extra = peak - base
                rel = (mem[0] - mem[1]) / r["raw"]
            print(f"{r['case']:<14} {r['n']:>9,} {tool:<8} {_fmt(t, '.2f'):>7} "
                  f"{_fmt(ratio, '.2f'):>6}  {_fmt(peak, '.0f'):>8} {_fmt(base, '.0f'):>8} "
                  f"{_fmt(extra, '.0f'):>9} {_fmt(rel, '.2f'):>9}")
    raw = ", ".join(f"{n:,} -> {n * 24 / mib:.0f} MiB" for n in sorted({r["n"] for r in rows}))
    print(f"(raw array N*3*8: {raw}; goals at 5M: meshmap ratio <= 3, meshmap extra/raw < 3)")

    print()
    print("Accuracy against the truth (param: the largest relative error of a parameter;"
          " centre: offset / size; axis: z, and x where not of revolution)")
    print(f"{'cloud':<14} {'points':>9} {'tool':<8} {'type':<30} {'param err':>12} "
          f"{'centre err':>10} {'axis deg':>8} {'rms/sigma':>9} {'inliers':>9}")
    for r in rows:
        for tool in ("floor", "meshmap"):
            acc = r.get(f"{tool}_acc")
            if acc is None:
                continue
            if tool == "meshmap":
                typ = f"{acc.get('type')} ({'ok' if acc.get('type_ok') else 'WRONG'})"
            else:
                typ = "quadric"
            inl = acc.get("inliers")
            inl_s = "-" if inl is None else f"{inl / r['n_inliers']:.4f}x"
            perr = acc.get("param_err")
            perr_s = "-" if perr is None else f"{acc['param']} {perr:.2e}"
            rms = acc.get("rms")
            rel = rms / r["sigma"] if (rms is not None and r.get("sigma")) else None
            print(f"{r['case']:<14} {r['n']:>9,} {tool:<8} {typ:<30} {perr_s:>12} "
                  f"{_fmt(acc.get('center_err'), '.2e'):>10} "
                  f"{_fmt(acc.get('axis_deg'), '.3f'):>8} {_fmt(rel, '.4f'):>9} "
                  f"{inl_s:>9}")
    print(f"(noise sigma = {NOISE:g} x the surface's size per coordinate; rms/sigma: meshmap's"
          " RMS over sigma (trimming at 3 robust sigmas gives about 0.99); 'inliers' is"
          " meshmap's count / the true inlier count; floor (sphere and circular cylinder"
          " only) = plain least squares over all points, outliers included)")
    notes = [(r, tool, why) for r in rows for tool, why in r["failed"].items()]
    if notes:
        print()
        for r, tool, why in notes:
            hint = ""
            if tool == "meshmap":
                hint = " (is `meshmap fit` built? try --fit-script to use a stand-in)"
            print(f"NOTE: {tool} failed on {r['case']} {r['n']:,}: {why}{hint}")


if __name__ == "__main__":
    sys.exit(main())
