"""``meshmap fit --segments`` on CAD meshes and on a million-point scene, beside a plain fit.

For each CAD model of ``tests/data/cad`` (the trimesh project's, MIT) and a synthetic scene
(a floor, half a cylinder standing on it, a sphere cap meeting it at 60 degrees; 0.01 noise;
a binary PLY of ``--n`` points), the command ``meshmap fit FILE --segments`` is timed beside
``meshmap fit FILE`` (the baseline: one surface for the whole file), interleaved, medians of
``--repeat`` runs, in-process (the imports are paid once, before timing). Each run reads the
file. The segments found are printed once.

    python benchmarks/bench_segments.py [--n 1000000] [--repeat 3]
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import math
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from meshmap.cli.main import main

ROOT = Path(__file__).resolve().parent.parent
CAD = ROOT / "tests" / "data" / "cad"


def scene(n: int, noise: float = 0.01, seed: int = 0) -> np.ndarray:
    """A floor, half a cylinder (r = 10) and a sphere cap (R = 8), n points in all."""
    rng = np.random.default_rng(seed)
    m = n // 3
    t = rng.uniform(-np.pi / 2, np.pi / 2, m)
    wall = np.c_[10 * np.cos(t), 10 * np.sin(t), rng.uniform(0, 20, m)]
    v = rng.normal(size=(5 * m, 3))
    cap = np.array([-20.0, 0, -4]) + 8 * v / np.linalg.norm(v, axis=1)[:, None]
    cap = cap[cap[:, 2] > 0][:m]
    xy = rng.uniform([-35, -15], [15, 15], (4 * (n - 2 * m), 2))
    keep = (np.hypot(*xy.T) > 10) & (np.hypot(xy[:, 0] + 20, xy[:, 1]) > math.sqrt(48))
    floor = np.c_[xy[keep][:n - 2 * m], np.zeros(n - 2 * m)]
    p = np.vstack([wall, cap, floor]) + rng.normal(0, noise, (n, 3))
    return p[rng.permutation(n)]


def write_ply(path: Path, p: np.ndarray) -> None:
    head = ("ply\nformat binary_little_endian 1.0\n"
            f"element vertex {len(p)}\nproperty double x\nproperty double y\n"
            "property double z\nend_header\n").encode()
    path.write_bytes(head + np.ascontiguousarray(p, dtype="<f8").tobytes())


def run(argv: list[str]) -> tuple[float, str]:
    out = io.StringIO()
    t = time.perf_counter()
    with contextlib.redirect_stdout(out):
        assert main(argv) == 0
    return time.perf_counter() - t, out.getvalue()


def bench(path: Path, repeat: int) -> None:
    base, seg = [], []
    report = None
    for _ in range(repeat):
        base.append(run(["fit", str(path)])[0])
        t, text = run(["fit", str(path), "--segments", "--json"])
        seg.append(t)
        report = json.loads(text)
    segs = report["segments"]
    fitted = [s for s in segs if s["family"]]
    kinds: dict[str, int] = {}
    for s in fitted:
        kinds[s["family"]] = kinds.get(s["family"], 0) + 1
    b, s = statistics.median(base), statistics.median(seg)
    print(f"{path.name}: {len(segs)} segments ({len(fitted)} fitted:"
          f" {', '.join(f'{v} {k}' for k, v in sorted(kinds.items()))})")
    print(f"  fit            {b:8.3f} s  (baseline)")
    print(f"  fit --segments {s:8.3f} s  ratio {s / b:.1f}")


def main_() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=1_000_000, help="points of the scene")
    ap.add_argument("--repeat", type=int, default=3)
    a = ap.parse_args()
    run(["fit", str(CAD / "cylinder.stl"), "--segments"])  # imports, once
    for name in ("cylinder.stl", "plate_holes.STL", "featuretype.STL"):
        bench(CAD / name, a.repeat)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / f"scene-{a.n}.ply"
        write_ply(path, scene(a.n))
        bench(path, a.repeat)


if __name__ == "__main__":
    main_()
