"""meshmap's fitter beside pyransac3d's RANSAC on the same sphere and cylinder clouds.

What is compared
----------------
For each size (``--sizes``, default 100k and 1M points) two clouds are drawn with
:func:`meshmap.fitting.synthetic.sample_cloud` in a random pose (seeded), with 0.5 % noise
(``sigma`` = 0.005 x the radius per coordinate) and 2 % outliers (uniform in the enlarged
bounding box):

* ``sphere-cap``: a cap of half-width 60 degrees of a sphere of radius 1.5;
* ``cylinder``: half (180 degrees) of a circular cylinder of radius 0.4, as long as its
  diameter.

On each cloud:

* ``pyransac3d``: ``Sphere().fit(points, thresh, maxIteration)`` or ``Cylinder().fit(...)``
  with ``thresh = --thresh-sigmas x sigma`` (2.5) and ``maxIteration = --iterations`` (1000,
  pyransac3d's Sphere default; its Cylinder defaults to 10000). Its cost is iterations x N
  (about 2 s per iteration for a cylinder of 1M points here), so when the requested
  iterations would take longer than ``--budget`` seconds (measured on a few first iterations)
  fewer are run, and the table says how many. Python's ``random`` is seeded before each run.
* ``meshmap (forced)``: ``meshmap.fitting.fit(points, type="sphere" / "cylinder")``;
* ``meshmap (auto)``: ``meshmap.fitting.fit(points)``, the type chosen by the fitter.

Accuracy is measured against the truth: radius relative error; for the sphere, the centre's
offset / radius; for the cylinder the axis angle in degrees and the offset of the fitted axis
line from the true one (at the patch's centre) / radius; and the RMS orthogonal distance to
the **true** surface of the points each method calls inliers, with how many it kept and how
many of those are really outliers. Times are the median of ``--repeat`` (3) runs in this
process (no start-up or file reading on either side).

pyransac3d is not a dependency of meshmap: ``pip install pyransac3d`` to run this.

    python benchmarks/ransac_compare.py [--sizes 1e5,1e6] [--repeat 3] [--budget 60]
"""

from __future__ import annotations

import argparse
import math
import random
import statistics
import sys
import time
import warnings

import numpy as np

from meshmap.fitting.synthetic import Cloud, sample_cloud

CASES = {
    "sphere-cap": {"kind": "sphere", "params": {"R": 1.5}, "coverage": 60},
    "cylinder": {"kind": "cylinder", "params": {"a": 0.4}, "coverage": 180, "length": 0.8},
}
NOISE, OUTLIERS = 0.005, 0.02


def make_cloud(case: str, n: int, seed: int) -> Cloud:
    spec = dict(CASES[case])
    return sample_cloud(spec.pop("kind"), spec.pop("params"), n, noise=NOISE,
                        outliers=OUTLIERS, rotation="random", center=(0.3, -0.2, 1.1),
                        seed=seed, **spec)


def meshmap_fit():
    """``meshmap.fitting.fit`` (the function, wherever the package exports it)."""
    from meshmap import fitting

    f = getattr(fitting, "fit", None)
    if f is None or not callable(f):
        from meshmap.fitting.fit import fit as f  # the submodule, if not re-exported
    return f


# --- truth ---------------------------------------------------------------------------------
def true_distance(cloud: Cloud, pts: np.ndarray) -> np.ndarray:
    """Orthogonal distance of world points to the true sphere or circular cylinder."""
    d = pts - cloud.center
    if cloud.kind == "sphere":
        return np.abs(np.linalg.norm(d, axis=1) - cloud.params["R"])
    ax = cloud.axis
    along = d @ ax
    radial = np.linalg.norm(d - along[:, None] * ax, axis=1)
    return np.abs(radial - cloud.params["a"])


def _angle(u, v) -> float:
    u, v = np.asarray(u, float), np.asarray(v, float)
    c = abs(float(np.dot(u, v))) / (np.linalg.norm(u) * np.linalg.norm(v))
    return math.degrees(math.acos(min(1.0, c)))


def errors(cloud: Cloud, radius, center, axis, inlier_mask) -> dict:
    """The accuracy columns for one estimate (any of radius/center/axis may be None)."""
    r_true = cloud.params["R"] if cloud.kind == "sphere" else cloud.params["a"]
    out: dict = {}
    if radius is not None:
        out["radius_err"] = float(np.max(np.abs(np.atleast_1d(radius) - r_true)) / r_true)
    if center is not None:
        c = np.asarray(center, float)
        if cloud.kind == "sphere":
            out["center_err"] = float(np.linalg.norm(c - cloud.center)) / r_true
        elif axis is not None:
            ax = np.asarray(axis, float) / np.linalg.norm(axis)
            d = cloud.center - c  # the true patch centre to the fitted axis line
            out["center_err"] = float(np.linalg.norm(d - np.dot(d, ax) * ax)) / r_true
    if axis is not None and cloud.kind != "sphere":
        out["axis_deg"] = _angle(axis, cloud.axis)
    if inlier_mask is not None:
        kept = np.asarray(inlier_mask, bool)
        out["kept"] = int(kept.sum())
        out["false"] = int(np.count_nonzero(kept & ~cloud.inlier))
        if kept.any():
            d = true_distance(cloud, cloud.points[kept])
            out["true_rms"] = float(np.sqrt(np.mean(d * d)))
    return out


# --- the contenders ------------------------------------------------------------------------
def run_pyransac(cloud: Cloud, args, repeat: int) -> dict:
    import pyransac3d as pyrsc

    shape = pyrsc.Sphere if cloud.kind == "sphere" else pyrsc.Cylinder
    thresh = args.thresh_sigmas * cloud.sigma
    pts = cloud.points
    # probe the cost of one iteration, then keep the run within the budget
    random.seed(args.seed)
    t0 = time.perf_counter()
    shape().fit(pts, thresh=thresh, maxIteration=3)
    per_iter = (time.perf_counter() - t0) / 3
    iters = max(1, min(args.iterations, int(args.budget / per_iter)))
    times, result = [], None
    for _ in range(repeat):
        random.seed(args.seed)
        np.random.seed(args.seed)
        t0 = time.perf_counter()
        res = shape().fit(pts, thresh=thresh, maxIteration=iters)
        times.append(time.perf_counter() - t0)
        result = result or res
    mask = np.zeros(len(pts), bool)
    mask[np.asarray(result.inliers, dtype=np.intp)] = True
    if cloud.kind == "sphere":
        acc = errors(cloud, result.radius, result.center, None, mask)
    else:
        acc = errors(cloud, result.radius, result.center, result.axis, mask)
    acc.update(time=statistics.median(times), iterations=iters, per_iter=per_iter,
               type=cloud.kind)
    return acc


def run_meshmap(cloud: Cloud, forced: bool, repeat: int) -> dict:
    fit = meshmap_fit()
    times, result = [], None
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        for _ in range(repeat):
            t0 = time.perf_counter()
            res = fit(cloud.points, type=cloud.kind if forced else None)
            times.append(time.perf_counter() - t0)
            result = result or res
    s = result.surface
    p = result.params
    radius = axis = None
    if result.type == "sphere":
        radius = p["R"]
    elif result.type == "cylinder":
        radius = [p["a"], p.get("b", p["a"])]
        axis = s.rotation[:, 2]
    elif result.type == "ellipsoid":
        radius = [p["a"], p["b"], p["c"]]
    center = s.center if result.type in ("sphere", "cylinder", "ellipsoid") else None
    if cloud.kind == "cylinder" and axis is None:
        center = None
    acc = errors(cloud, radius, center, axis, getattr(result, "inliers", None))
    acc.update(time=statistics.median(times), type=result.type, rms=result.rms)
    if caught:
        kinds = sorted({w.category.__name__ for w in caught})
        acc["note"] = f"{len(caught) // repeat} warnings per fit ({', '.join(kinds)})"
    return acc


# --- report --------------------------------------------------------------------------------
def _fmt(x, spec) -> str:
    return "-" if x is None else format(x, spec)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter,
                                 epilog=__doc__.split("\n\n", 1)[1])
    ap.add_argument("--sizes", default="1e5,1e6", help="comma-separated point counts")
    ap.add_argument("--cases", default=",".join(CASES), help=f"of: {', '.join(CASES)}")
    ap.add_argument("--repeat", type=int, default=3, help="timed runs per method (median)")
    ap.add_argument("--iterations", type=int, default=1000,
                    help="pyransac3d maxIteration (cut down to fit --budget)")
    ap.add_argument("--budget", type=float, default=60.0,
                    help="seconds one pyransac3d fit may take (sets fewer iterations)")
    ap.add_argument("--thresh-sigmas", type=float, default=2.5,
                    help="pyransac3d inlier threshold in noise sigmas")
    ap.add_argument("--seed", type=int, default=2026)
    ap.add_argument("--no-auto", action="store_true", help="skip meshmap's unforced fit")
    args = ap.parse_args(argv)
    try:
        import pyransac3d  # noqa: F401
    except ImportError:
        print("pyransac3d is not installed (it is not a meshmap dependency):\n"
              "    pip install pyransac3d\nthen run this again.", file=sys.stderr)
        return 2
    sizes = [int(float(s)) for s in args.sizes.split(",") if s.strip()]
    cases = [c.strip() for c in args.cases.split(",") if c.strip()]
    for c in cases:
        if c not in CASES:
            ap.error(f"unknown case {c!r} (cases: {', '.join(CASES)})")

    rows = []
    for n in sizes:
        for case in cases:
            cloud = make_cloud(case, n, args.seed)
            print(f"  {case} {n:,} points (sigma {cloud.sigma:.4g}) ...", flush=True)
            methods = [("pyransac3d", run_pyransac, (cloud, args, args.repeat)),
                       ("meshmap forced", run_meshmap, (cloud, True, args.repeat))]
            if not args.no_auto:
                methods.append(("meshmap auto", run_meshmap, (cloud, False, args.repeat)))
            for name, go, go_args in methods:
                try:
                    acc = go(*go_args)
                except Exception as err:  # noqa: BLE001 - report and go on
                    acc = {"error": f"{type(err).__name__}: {err}"}
                rows.append((case, n, name, acc, cloud.n_inliers))
            del cloud

    print()
    print(f"Median of {args.repeat} runs; errors against the truth; true rms = RMS distance to"
          " the TRUE surface of the points each method calls inliers")
    head = (f"{'cloud':<10} {'points':>9} {'method':<15} {'type':<9} {'time s':>7} "
            f"{'radius err':>10} {'centre err':>10} {'axis deg':>8} {'true rms':>9} "
            f"{'kept':>9} {'false':>6}  notes")
    print(head)
    print("-" * len(head))
    for case, n, name, acc, n_in in rows:
        if "error" in acc:
            print(f"{case:<10} {n:>9,} {name:<15} failed: {acc['error']}")
            continue
        note = acc.get("note", "")
        if "iterations" in acc:
            note = f"{acc['iterations']} it, {acc['per_iter'] * 1e3:.0f} ms/it"
            if acc["iterations"] < args.iterations:
                note += f" (cut from {args.iterations}: ~{acc['per_iter'] * args.iterations:.0f} s)"
        kept = acc.get("kept")
        kept_s = "-" if kept is None else f"{kept / n_in:.4f}x"
        print(f"{case:<10} {n:>9,} {name:<15} {acc.get('type', '-'):<9} "
              f"{_fmt(acc.get('time'), '.2f'):>7} {_fmt(acc.get('radius_err'), '.2e'):>10} "
              f"{_fmt(acc.get('center_err'), '.2e'):>10} {_fmt(acc.get('axis_deg'), '.3f'):>8} "
              f"{_fmt(acc.get('true_rms'), '.3g'):>9} {kept_s:>9} {acc.get('false', '-'):>6}"
              f"  {note}")
    print(f"(kept = inliers / true inlier count; false = outliers among them; noise sigma"
          f" {NOISE:g} x radius per coordinate, so an ideal true rms is about that sigma;"
          f" pyransac3d thresh = {args.thresh_sigmas:g} sigma)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
