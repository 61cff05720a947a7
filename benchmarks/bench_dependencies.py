"""Measured reasons for meshmap's dependency choices: its own code beside the library's.

Sections (``--only``): ``qp`` placement's fixed-theta QP, numpy vs cvxpy; ``lm`` meshmap's
Levenberg-Marquardt vs scipy's; ``picture`` meshmap's matplotlib pictures (one depth-sorted
collection, :mod:`meshmap.plot3d`) vs mplot3d's own artists: time, and whether points and paths
behind the surface are hidden; ``readers`` binary PLY by meshmap, trimesh and
Open3D, LZF-compressed PCD by Open3D, python-lzf and plain Python; ``imports`` the import time
of ``meshmap`` commands by package. Both ways run in one process, interleaved: medians of
``--repeat`` runs and ratios (``docs/dependencies.md`` explains them). A missing library is
skipped with a line saying how to install it. ``--keep DIR`` keeps the pictures.

    python benchmarks/bench_dependencies.py [--repeat 3] [--only qp,lm,...] [--points 5e6]
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import re
import statistics
import struct
import subprocess
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
INSTALL = {"open3d": "open3d-cpu (Linux x86-64) or open3d", "lzf": "python-lzf"}
SECTIONS = ("qp", "lm", "picture", "readers", "imports")
#: A child's peak RSS in bytes: VmHWM on Linux, where ru_maxrss starts at the parent's.
PEAK = """import resource, sys
def peak():
    if sys.platform.startswith("linux"):
        return int(open("/proc/self/status").read().split("VmHWM:")[1].split()[0]) * 1024
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss  # bytes on macOS
"""


def have(module: str) -> bool:
    if importlib.util.find_spec(module) is None:
        print(f"  skipped: {module} is not installed (pip install {INSTALL.get(module, module)})")
        return False
    return True


def ms(t: float) -> str:
    return f"{t * 1e3:.3g} ms" if t < 1 else f"{t:.3g} s"


def timed(fns: dict, repeat: int) -> tuple[dict, dict]:
    """Median seconds of each callable (interleaved in every round) and its last result."""
    times: dict = {k: [] for k in fns}
    out: dict = {}
    for _ in range(repeat):
        for k, fn in fns.items():
            t = time.perf_counter()
            out[k] = fn()
            times[k].append(time.perf_counter() - t)
    return {k: statistics.median(v) for k, v in times.items()}, out


def run(cmd: list[str]) -> subprocess.CompletedProcess:
    return subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT, check=False)


def import_times(stmts: dict, repeat: int) -> dict:
    """Median seconds of each ``(before, statement)``'s statement in a fresh interpreter."""
    def once(before: str, stmt: str) -> float:
        got = run([sys.executable, "-c", (f"import time\n{before}\nt = time.perf_counter()\n"
                                          f"{stmt}\nprint(time.perf_counter() - t)")])
        if got.returncode:
            raise RuntimeError(got.stderr.strip().splitlines()[-1])
        return float(got.stdout.split()[-1])
    got: dict = {k: [] for k in stmts}
    for _ in range(repeat):  # interleaved
        for k, (before, stmt) in stmts.items():
            got[k].append(once(before, stmt))
    return {k: statistics.median(v) for k, v in got.items()}


def bench_qp(args, tmp: Path) -> None:
    print("\n== 1. placement: the fixed-theta QP, min p^T Q p subject to B p = y ==")
    from meshmap import make_surface
    from meshmap.patterns import make_pattern
    from meshmap.placement import targets as T
    from meshmap.placement import transforms
    from meshmap.placement.problem import FlatTarget, Problem

    tr = transforms.transform_family("affine") if hasattr(transforms, "transform_family") \
        else transforms.Transform("affine")  # (the form of meshmap 0.1)
    pattern, y = make_pattern("spiral", {}), np.array([[0.3, 0.5], [-0.8, 1.2]])
    problems = {objective: Problem(
        pattern=pattern, surface=make_surface("cylinder", {"a": 1.0}), transform=tr,
        Q=tr.objective(objective)[0], q0=tr.objective(objective)[1], goals=[],
        theta_range=pattern.default_theta, targets=[FlatTarget(t) for t in y])
        for objective in ("paper", "shape")}
    axis = problems["paper"].theta[:: max(1, len(problems["paper"].theta) // T.PAIR_GRID)]
    grid = np.stack([a.ravel() for a in np.meshgrid(axis, axis, indexing="ij")], axis=1)
    pick = np.random.default_rng(0).choice(len(grid), args.qp_solves, replace=False)
    print(f"  affine K, 2 way points on a spiral: the dense start's {len(grid)} theta pairs in"
          f" one batched call, and {args.qp_solves} of them one call each")
    cp = None
    if have("cvxpy"):
        cost = import_times({"c": ("import numpy, scipy.optimize", "import cvxpy")}, args.repeat)
        print(f"  import cvxpy after numpy and scipy.optimize (which `meshmap place` loads):"
              f" {ms(cost['c'])}")
        import cvxpy as cp
    for objective, pr in problems.items():
        Qi = np.linalg.inv(pr.Q)
        t, out = timed({
            "batched": lambda pr=pr, Qi=Qi: T._least_p(pr, Qi, grid, y),
            "single": lambda pr=pr, Qi=Qi: [T._least_p(pr, Qi, grid[i:i + 1], y) for i in pick]},
            args.repeat)
        batched, single = t["batched"] / len(grid), t["single"] / len(pick)
        p_all, F_all, _ = out["batched"]
        print(f"  objective {objective!r}: numpy {ms(batched)} a QP batched, {ms(single)} one at"
              " a time")
        if cp is None:
            continue
        x, Bp, yp = cp.Variable(6), cp.Parameter((4, 6)), cp.Parameter(4)
        prob = cp.Problem(cp.Minimize(cp.quad_form(x, cp.psd_wrap(pr.Q))), [Bp @ x == yp])
        yp.value = y.ravel()
        B = tr.basis(pattern(grid)).reshape(len(grid), 4, 6)
        ok = [i for i in pick if np.isfinite(F_all[i])]
        for solver in [s for s in ("CLARABEL", "OSQP") if s in cp.installed_solvers()]:
            times, errs, ferrs = [], [], []
            for i in [ok[0], *ok]:  # the first solve compiles the parametrised problem
                Bp.value = B[i]
                t0 = time.perf_counter()
                prob.solve(solver=solver)
                times.append(time.perf_counter() - t0)
                errs.append(np.max(np.abs(x.value - p_all[i])) / np.max(np.abs(p_all[i]))
                            if x.value is not None else np.inf)
                ferrs.append(abs(prob.value - F_all[i]) / abs(F_all[i]))
            per = statistics.median(times[1:])
            print(f"    cvxpy + {solver}: {ms(per)} a QP (the first, compiling, {ms(times[0])}):"
                  f" {per / single:.0f}x numpy one at a time, {per / batched:.0f}x batched;"
                  f" |p - p_numpy| / |p| median {np.median(errs):.0e}, max {np.max(errs):.0e};"
                  f" objective max {np.max(ferrs):.0e}")


def bench_lm(args, tmp: Path) -> None:
    print("\n== 2. fitting: meshmap's Levenberg-Marquardt vs scipy.optimize.least_squares ==")
    if not have("scipy"):
        return
    imp = import_times({"alone": ("import numpy", "import scipy.optimize"),
                        "spatial": ("import numpy, scipy.spatial", "import scipy.optimize")},
                       args.repeat)
    print(f"  import scipy.optimize after numpy: {ms(imp['alone'])}; after numpy and"
          f" scipy.spatial (which `meshmap fit --png` loads): {ms(imp['spatial'])}")
    from scipy.optimize import least_squares

    from meshmap.fitting import fit, refine, sample_cloud
    from meshmap.fitting.lm import Result, levenberg_marquardt

    def scipy_lm(fun, x0, jac, *, max_nfev=100, ftol=1e-10, xtol=1e-10, gtol=1e-10):
        r = least_squares(fun, x0, jac=jac, method="lm", x_scale="jac", max_nfev=max_nfev,
                          ftol=ftol, xtol=xtol, gtol=gtol)
        return Result(r.x, r.fun, r.nfev, bool(r.status > 0))

    calls = []

    def recording(fun, x0, jac, **kw):
        calls.append((fun, np.array(x0), jac, kw, levenberg_marquardt(fun, x0, jac, **kw)))
        return calls[-1][-1]

    def fit_with(lm):
        refine.levenberg_marquardt = lm
        return fit(cloud.points)

    cloud = sample_cloud("cylinder", {"a": 0.4}, args.fit_points, coverage=180, noise=0.005,
                         outliers=0.02, rotation="random", seed=1)
    try:
        base, alt = fit_with(recording), fit_with(scipy_lm)
        t, _ = timed({"meshmap": lambda: fit_with(levenberg_marquardt),
                      "scipy": lambda: fit_with(scipy_lm)}, args.repeat)
    finally:
        refine.levenberg_marquardt = levenberg_marquardt
    sizes, unknowns = [len(c[0](c[1])) for c in calls], [len(c[1]) for c in calls]
    print(f"  a {args.fit_points}-point half cylinder (0.5 % noise, 2 % outliers): {len(calls)}"
          f" LM solves of {min(sizes)} to {max(sizes)} residuals, {min(unknowns)} to"
          f" {max(unknowns)} unknowns, analytic Jacobians")
    tc, out = timed({"meshmap": lambda: [levenberg_marquardt(*c[:3], **c[3]) for c in calls],
                     "scipy": lambda: [scipy_lm(*c[:3], **c[3]) for c in calls]}, args.repeat)
    both = [abs(a.fun @ a.fun - b.fun @ b.fun) / max(b.fun @ b.fun, 1e-300)
            for a, b in zip(out["meshmap"], out["scipy"], strict=True)
            if a.converged and b.converged]
    print(f"  the {len(calls)} solves replayed: meshmap {ms(tc['meshmap'])}, scipy"
          f" {ms(tc['scipy'])} (scipy / meshmap {tc['scipy'] / tc['meshmap']:.2f}); sum of"
          f" squares where both converged ({len(both)}): max rel. diff {max(both):.0e}; the"
          f" other {len(calls) - len(both)} stop at max_nfev")
    rel = max(abs(base.params[k] - alt.params[k]) / abs(alt.params[k]) for k in base.params)
    print(f"  whole fit: meshmap {ms(t['meshmap'])}, with scipy's LM {ms(t['scipy'])} (scipy /"
          f" meshmap {t['scipy'] / t['meshmap']:.2f}); {base.family!r} / {alt.family!r}, params"
          f" max rel. diff {rel:.0e}, rms {base.rms:.6g} / {alt.rms:.6g}, inliers"
          f" {base.inlier_count} / {alt.inlier_count}")


def _grid_faces(rows: int, cols: int) -> np.ndarray:
    """Two triangles for each cell of a rows x cols grid of vertices (row-major)."""
    index = np.arange(rows * cols).reshape(rows, cols)
    a, b = index[:-1, :-1].ravel(), index[:-1, 1:].ravel()
    c, d = index[1:, 1:].ravel(), index[1:, :-1].ravel()
    return np.concatenate([np.column_stack([a, b, c]), np.column_stack([a, c, d])])


HUES = {"blue": lambda im: (im[..., 2] - im[..., 0] > 0.4) & (im[..., 2] - im[..., 1] > 0.3),
        "orange": lambda im: (im[..., 0] - im[..., 2] > 0.4) & (im[..., 1] - im[..., 2] > 0.1)}


def _inside(mask: np.ndarray, k: int = 3) -> np.ndarray:
    """The mask shrunk by ``k`` pixels (thin lines vanish)."""
    out = mask.copy()
    for dy in range(-k, k + 1):
        for dx in range(-k, k + 1):
            out &= np.roll(mask, (dy, dx), axis=(0, 1))
    return out


def _occlusion(name: str, t: float, render) -> str:
    """One line: how much of the blue (hidden) and orange (visible) overlays shows, over the
    surface (more than 3 px inside its outline) and in all, beside the overlays drawn alone."""
    img, bare, plain = render(), render(overlay_only=True), render(surface_only=True)
    over = _inside(np.max(plain, axis=-1) < 0.9)   # the surface, not the panes or grid lines
    n = {hue: (int(np.sum(f(img) & over)), int(np.sum(f(img))), int(np.sum(f(bare))))
         for hue, f in HUES.items()}
    return (f"    {name:16s} {ms(t):>8s}: blue over the surface {n['blue'][0]:6d} (in all"
            f" {n['blue'][1]}, drawn alone {n['blue'][2]}), orange {n['orange'][0]:6d} (in all"
            f" {n['orange'][1]}, alone {n['orange'][2]})")


def bench_picture(args, tmp: Path) -> None:
    print("\n== 3. pictures: matplotlib, one depth-sorted collection (meshmap.plot3d) vs"
          " mplot3d's artists ==")
    if not have("matplotlib"):
        return
    from meshmap import make_pattern, make_surface, map_pattern
    from meshmap.export import png as path_png
    from meshmap.fitting import fit, sample_cloud
    from meshmap.fitting.picture import fit_picture
    from meshmap.plot3d import Scene, new_figure

    imp = import_times({"numpy": ("", "import numpy"),
                        "mpl": ("import numpy", ("import matplotlib.figure, mpl_toolkits.mplot3d,"
                                                 " matplotlib.backends.backend_agg"))},
                       args.repeat)
    print(f"  import after numpy: matplotlib + mplot3d + Agg {ms(imp['mpl'])} (numpy itself"
          f" {ms(imp['numpy'])})")
    pts = sample_cloud("sphere", {"R": 1.0}, args.picture_points, noise=0.003, seed=2).points
    f = fit(pts, type="sphere")
    R, c = f.params["R"], f.surface.center
    AZ, EL = 30.0, 20.0
    u, v = np.meshgrid(np.linspace(0, 2 * np.pi, 260), np.linspace(0, np.pi, 130))
    unit = np.stack([np.cos(u) * np.sin(v), np.sin(u) * np.sin(v), np.cos(v)], axis=-1)
    grid = c + R * unit
    faces = _grid_faces(*grid.shape[:2])
    a, e = np.radians(AZ), np.radians(EL)
    eye = np.array([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)])
    depth = (pts - c) @ eye / R
    hide = (depth < 0) | (depth > 0.8)  # the back half, which the surface hides, and a cap
    FRONT, BACK = np.array([1.0, 0.55, 0.0]), np.array([0.0, 0.2, 1.0])
    colours = np.where((depth > 0)[:, None], FRONT, BACK)[hide]
    GREY = (0.80, 0.80, 0.84)

    def canvas(fig) -> np.ndarray:
        fig.canvas.draw()
        return np.asarray(fig.canvas.buffer_rgba())[..., :3] / 255.0

    def ball_scene(overlay_only: bool = False, surface_only: bool = False) -> np.ndarray:
        scene = Scene(AZ, EL)
        scene.mesh(grid.reshape(-1, 3), faces, (1.0, 1.0, 1.0, 0.0) if overlay_only else GREY)
        if not surface_only:
            scene.dots(pts[hide], colours, size=3.5, lift=f.threshold, sides=3)
        fig = new_figure(960, 720)
        scene.draw(fig.add_subplot(projection="3d"))
        return canvas(fig)

    def ball_mplot3d(overlay_only: bool = False, surface_only: bool = False) -> np.ndarray:
        fig = new_figure(960, 720)
        ax = fig.add_subplot(projection="3d")
        if not overlay_only:
            ax.plot_surface(*np.moveaxis(grid, -1, 0), color=GREY, rcount=100, ccount=100,
                            linewidth=0)
        if not surface_only:  # s: dots as wide as the scene's (3.5 px)
            ax.scatter(*pts[hide].T, c=colours, s=(3.5 * 0.72) ** 2, depthshade=False)
        ax.view_init(elev=EL, azim=AZ)
        ax.set_box_aspect((1, 1, 1))
        return canvas(fig)

    print(f"  a ball scanned all round ({len(pts)} points, 0.3 % noise), fitted as a sphere,"
          f" drawn 960 x 720 over {grid.shape[0]} x {grid.shape[1]} surface samples")
    t, _ = timed({"fit --png": lambda: fit_picture(f, pts)}, args.repeat)
    print(f"  fit --png (meshmap.fitting.picture: {len(pts)} points coloured by residual):"
          f" {ms(t['fit --png'])}")
    print(f"  hidden points: the back half of the cloud (blue) and a cap facing the viewer"
          f" (orange), {np.count_nonzero(hide)} points; correct: no blue over the surface")
    keep = Path(args.keep) if args.keep else tmp
    keep.mkdir(parents=True, exist_ok=True)
    renderers = {"plot3d.Scene": ball_scene, "mplot3d artists": ball_mplot3d}
    t, out = timed(renderers, args.repeat)
    for name, render in renderers.items():
        _save_rgb(keep / f"hidden-{name.split()[0]}.png", out[name])
        print(_occlusion(name, t[name], render))

    # a path round a cylinder: its back half must be hidden by the cylinder
    a_cyl = 5.0
    s_ = np.linspace(0, 1, 2000)
    helix = np.column_stack([a_cyl * np.cos(4 * np.pi * s_), a_cyl * np.sin(4 * np.pi * s_),
                             -8 + 16 * s_])
    behind = helix[:, :2] @ eye[:2] < 0  # the axis is z: depth is the horizontal part
    seg_colour = np.where((behind[:-1] | behind[1:])[:, None], BACK, FRONT)
    tu, tz = np.meshgrid(np.linspace(0, 2 * np.pi, 180), np.linspace(-9, 9, 60))
    band = np.stack([a_cyl * np.cos(tu), a_cyl * np.sin(tu), tz], axis=-1)
    band_faces = _grid_faces(*band.shape[:2])

    def helix_scene(overlay_only: bool = False, surface_only: bool = False) -> np.ndarray:
        scene = Scene(AZ, EL)
        scene.mesh(band.reshape(-1, 3), band_faces, (1.0, 1.0, 1.0, 0.0) if overlay_only
                   else GREY)
        if not surface_only:
            scene.polyline(helix, seg_colour, width=2.2)
        fig = new_figure(960, 720)
        scene.draw(fig.add_subplot(projection="3d"))
        return canvas(fig)

    def helix_mplot3d(overlay_only: bool = False, surface_only: bool = False) -> np.ndarray:
        from mpl_toolkits.mplot3d.art3d import Line3DCollection

        fig = new_figure(960, 720)
        ax = fig.add_subplot(projection="3d")
        if not overlay_only:
            ax.plot_surface(*np.moveaxis(band, -1, 0), color=GREY, rcount=60, ccount=180,
                            linewidth=0)
        if not surface_only:
            ax.add_collection3d(Line3DCollection(np.stack([helix[:-1], helix[1:]], axis=1),
                                                 colors=seg_colour, linewidths=2.2))
        ax.set_xlim(-9, 9), ax.set_ylim(-9, 9), ax.set_zlim(-9, 9)
        ax.view_init(elev=EL, azim=AZ)
        ax.set_box_aspect((1, 1, 1))
        return canvas(fig)

    print("  hidden path: a helix twice round a cylinder, its back half blue, its front half"
          " orange; correct: no blue over the surface, all the orange")
    renderers = {"plot3d.Scene": helix_scene, "mplot3d artists": helix_mplot3d}
    t, out = timed(renderers, args.repeat)
    for name, render in renderers.items():
        _save_rgb(keep / f"helix-{name.split()[0]}.png", out[name])
        print(_occlusion(name, t[name], render))

    sphere = make_surface("sphere", {"R": 38.1})
    spiral = map_pattern(sphere, make_pattern("spiral"), (0, 6 * np.pi))
    t, out = timed({"png": lambda: path_png.render(spiral)}, args.repeat)
    (keep / "path.png").write_bytes(out["png"])
    print(f"  map --png (a spiral on a sphere, three panels, {path_png.SIZE[0]} x"
          f" {path_png.SIZE[1]}): {ms(t['png'])}, {len(out['png']) / 1e3:.0f} kB")
    print(f"  pictures: {keep}{os.sep}hidden-*.png, helix-*.png, path.png" +
          ("" if args.keep else " (removed at exit: pass --keep DIR)"))


def _save_rgb(path: Path, img: np.ndarray) -> None:
    from matplotlib.image import imsave

    imsave(path, np.clip(img, 0, 1))


def _py_lzf(src: bytes, limit: int) -> bytes:
    """LZF decoding in plain Python, up to ``limit`` bytes out."""
    out, i = bytearray(), 0
    while i < len(src) and len(out) < limit:
        ctrl, i = src[i], i + 1
        if ctrl < 32:  # a literal run of ctrl + 1 bytes
            out += src[i:i + ctrl + 1]
            i += ctrl + 1
            continue
        length, i = (ctrl >> 5, i) if ctrl >> 5 < 7 else (7 + src[i], i + 1)
        ref, i = len(out) - ((ctrl & 31) << 8) - src[i] - 1, i + 1
        for k in range(length + 2):  # a back reference may overlap its own output
            out.append(out[ref + k])
    return bytes(out)


def _lzf_pcd(path: Path) -> np.ndarray:
    """x, y, z of a binary_compressed PCD with python-lzf and NumPy (the decompressed data
    holds each field's column in turn)."""
    import lzf

    data = path.read_bytes()
    end = data.index(b"\n", data.index(b"DATA binary_compressed")) + 1
    head = {ln.split()[0]: ln.split()[1:] for ln in data[:end].decode().splitlines() if ln.strip()}
    n, (packed, size) = int(head["POINTS"][0]), struct.unpack_from("<II", data, end)
    raw, out, offset = lzf.decompress(data[end + 8:end + 8 + packed], size), np.empty((n, 3)), 0
    for name, nbytes, kind in zip(head["FIELDS"], head["SIZE"], head["TYPE"], strict=True):
        dtype = np.dtype("<" + {"F": "f", "I": "i", "U": "u"}[kind] + nbytes)
        if name in ("x", "y", "z"):
            out[:, "xyz".index(name)] = np.frombuffer(raw, dtype, n, offset)
        offset += dtype.itemsize * n
    return out


def bench_readers(args, tmp: Path) -> None:
    n = int(float(args.points))
    print(f"\n== 4. reading scans: {n} points ==")
    from meshmap.fitting import load_points

    cols = 2500  # an organised scan: rows across a half cylinder
    u, v = np.meshgrid(np.linspace(0, np.pi, cols), np.linspace(0, 2, -(-n // cols)))
    xyz = np.stack([np.cos(u), np.sin(u), v], axis=-1).reshape(-1, 3)[:n].astype(np.float32)
    truth = xyz.astype(np.float64)
    props = [("x", "<f4", "float"), ("y", "<f4", "float"), ("z", "<f4", "float"),
             ("red", "u1", "uchar"), ("green", "u1", "uchar"), ("blue", "u1", "uchar")]
    data = np.zeros(n, [(name, code) for name, code, _ in props])
    data["x"], data["y"], data["z"] = xyz.T
    ply = tmp / "scan.ply"
    with open(ply, "wb") as fh:
        fh.write(f"ply\nformat binary_little_endian 1.0\nelement vertex {n}\n".encode()
                 + "".join(f"property {kind} {name}\n" for name, _, kind in props).encode()
                 + b"end_header\n")
        data.tofile(fh)
    del data
    print(f"  binary PLY, float32 x y z + uchar colours, {ply.stat().st_size / 1e6:.0f} MB")
    fns = {"meshmap": lambda: load_points(ply)}
    child = {"meshmap": "from meshmap.fitting import load_points\np = load_points(path)"}
    if have("trimesh"):
        import trimesh

        fns["trimesh"] = lambda: np.asarray(trimesh.load(str(ply), process=False).vertices, float)
        child["trimesh"] = "import trimesh\np = trimesh.load(path, process=False)"
    o3d = None
    if have("open3d"):
        from meshmap._open3d import open3d

        o3d = open3d()
        fns["open3d"] = lambda: np.asarray(o3d.io.read_point_cloud(str(ply)).points)
        child["open3d"] = ("from meshmap._open3d import open3d\no3d = open3d()\n"
                           "p = o3d.io.read_point_cloud(path)")
    t, out = timed(fns, args.repeat)
    imp = import_times({k: ("import numpy", c.rsplit("\n", 1)[0]) for k, c in child.items()},
                       args.repeat)
    for k, code in child.items():
        setup, read = code.rsplit("\n", 1)
        code = f"{PEAK}{setup}\npath = {str(ply)!r}\nbase = peak()\n{read}\nprint(peak() - base)"
        got = run([sys.executable, "-c", code])
        mem = f"{float(got.stdout.split()[-1]) / 2**20:.0f} MiB" if got.returncode == 0 else "?"
        print(f"    {k:8s} {ms(t[k]):>8s} ({t[k] / t['meshmap']:4.1f}x meshmap), peak memory"
              f" +{mem:>8s} (the result: {truth.nbytes / 2**20:.0f} MiB), same points:"
              f" {np.array_equal(out[k], truth)}; import after numpy {ms(imp[k])}")
    bad, obj = tmp / "bad.pcd", tmp / "unused.obj"  # why meshmap reads these formats itself
    bad.write_text("VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 3\n"
                   "HEIGHT 1\nPOINTS 3\nDATA ascii\n1 2 3\n4 abc 6\n")  # a bad cell, a row short
    obj.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 5 5 5\nf 1 2 3\n")  # v 4 in no face
    checks = [("ASCII PCD, 'abc' in a cell and a row short", bad, "open3d",
               lambda p: np.asarray(o3d.io.read_point_cloud(str(p)).points)),
              ("OBJ, a vertex in no face", obj, "trimesh",
               lambda p: np.asarray(trimesh.load(p, process=False, force="mesh").vertices))]
    for what, path, lib, read in checks:
        got = []
        for fn in [lambda p: load_points(p, min_points=0)] + ([read] if lib in fns else []):
            try:
                got.append(str(fn(path).round(3).tolist()))
            except Exception as err:  # noqa: BLE001 - whatever the reader raises, shown
                got.append(f"{type(err).__name__}: " + re.sub(r"^scan '[^']*'", "scan", str(err)))
        print(f"  {what}: meshmap {got[0]}" + (f"; {lib} {got[1]}" if len(got) > 1 else ""))
    if o3d is None:
        return
    pcd = tmp / "scan.pcd"
    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(truth))
    o3d.io.write_point_cloud(str(pcd), cloud, write_ascii=False, compressed=True)
    print(f"  binary_compressed (LZF) PCD written by Open3D, {pcd.stat().st_size / 1e6:.0f} MB")
    fns = {"meshmap (Open3D)": lambda: load_points(pcd)}
    if have("lzf"):
        fns["python-lzf + NumPy"] = lambda: _lzf_pcd(pcd)
    t, out = timed(fns, args.repeat)
    for k in fns:
        print(f"    {k:19s} {ms(t[k]):>8s} ({t[k] / t['meshmap (Open3D)']:.2f}x), same points:"
              f" {np.array_equal(out[k], truth)}")
    raw = pcd.read_bytes()
    end = raw.index(b"\n", raw.index(b"DATA")) + 1
    packed, size = struct.unpack_from("<II", raw, end)
    t0 = time.perf_counter()
    part = _py_lzf(raw[end + 8:end + 8 + packed], 2 << 20)
    rate = len(part) / (time.perf_counter() - t0)
    print(f"    plain-Python LZF    {rate / 1e6:.2g} MB/s out (the first {len(part) / 1e6:.0f}"
          f" MB): {size / rate:.0f} s for this file")


def _by_package(stderr: str) -> tuple[float, Counter]:
    """Total import seconds and self time by top-level package from ``-X importtime``."""
    groups: Counter = Counter()
    for m in re.finditer(r"import time:\s+(\d+) \|\s+\d+ \| *(\S+)", stderr):
        root = m.group(2).split(".")[0]
        if "meshmap" in root:  # (an editable install's finder too)
            root = "meshmap"
        elif root in sys.stdlib_module_names or root.startswith("_"):
            root = "stdlib"
        groups[root] += int(m.group(1)) / 1e6
    return sum(groups.values()), groups


def bench_imports(args, tmp: Path) -> None:
    print("\n== 5. import cost of meshmap commands (fresh processes, -X importtime) ==")
    scans, wps = ROOT / "data" / "scans", ROOT / "data" / "waypoints"
    sphere = ["--surface", "sphere", "--param", "R=38.1", "--pattern", "spiral"]
    commands = {
        "python -c pass": None,
        "meshmap --help": ["--help"],
        "meshmap map": ["map", *sphere, "--theta", "0:6pi", "--json"],
        "meshmap map --png": ["map", *sphere, "--theta", "0:6pi", "--png", str(tmp / "map.png")],
        "meshmap fit .xyz": ["fit", str(scans / "sphere-cap.xyz"), "--json"],
        "meshmap fit .stl": ["fit", str(scans / "pin-coarse.stl"), "--json"],
        "meshmap fit --png": ["fit", str(scans / "cylinder-partial.ply"), "--png",
                              str(tmp / "fit.png")],
        "meshmap place": ["place", *sphere, "--transform", "similarity", "--waypoints",
                          str(wps / "paper-sphere-spiral.csv"), "--project-waypoints", "--json"],
    }

    def argv(rest, *flags):
        return [sys.executable, *flags, *(["-m", "meshmap", *rest] if rest else ["-c", "pass"])]

    runs: dict = {k: [] for k in commands}

    def once(name, rest):
        got = run(argv(rest, "-X", "importtime"))
        runs[name].append(_by_package(got.stderr))
        return got

    t, got = timed({k: (lambda k=k, a=a: once(k, a)) for k, a in commands.items()}, args.repeat)
    for name in commands:
        if got[name].returncode:
            print(f"  {name:18s} failed: {(got[name].stderr.strip().splitlines() or ['?'])[-1]}")
            continue
        total, groups = sorted(runs[name], key=lambda tg: tg[0])[len(runs[name]) // 2]  # median
        top = ", ".join(f"{k} {ms(s)}" for k, s in groups.most_common(5) if s >= 0.005)
        print(f"  {name:18s} {ms(t[name]):>8s} wall, imports {ms(total):>8s}: {top}")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeat", type=int, default=3, help="runs per measurement (median)")
    ap.add_argument("--only", default=",".join(SECTIONS), help="sections, comma-separated")
    ap.add_argument("--points", default="5e6", help="points of the scan files read")
    ap.add_argument("--fit-points", type=int, default=100_000, help="points of the LM fit")
    ap.add_argument("--picture-points", type=int, default=30_000)
    ap.add_argument("--qp-solves", type=int, default=200, help="QPs solved one at a time")
    ap.add_argument("--keep", metavar="DIR", help="write the pictures to DIR")
    args = ap.parse_args()
    only = [s.strip() for s in args.only.split(",") if s.strip()]
    if set(only) - set(SECTIONS):
        ap.error(f"sections are {', '.join(SECTIONS)}")
    print(f"python {sys.version.split()[0]}, numpy {np.__version__}, {os.cpu_count()} CPUs;"
          f" medians of {args.repeat} runs, the compared ways interleaved")
    with tempfile.TemporaryDirectory(prefix="meshmap-bench-") as tmp:
        for name in only:
            try:
                globals()[f"bench_{name}"](args, Path(tmp))
            except Exception as err:  # noqa: BLE001 - one section failing leaves the others
                print(f"  section {name} failed: {type(err).__name__}: {err}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
