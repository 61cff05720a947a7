"""A 50 mm pattern on a 400k-face scan: the region that follows the pattern, beside the whole.

The scan is a synthetic free-form disk (a height field of 450 x 450 vertices, 403,202
triangles, 200 mm across, with 0.02 mm of noise), written as a binary PLY and read back as a
user's file would be. Timed, each the median of ``--repeat`` runs in the same process:

- ``region``: what ``meshmap map --surface scan.ply --pattern spiral`` does: read the mesh,
  choose a geodesic disk around the centre just large enough for the 50 mm spiral (grown until
  it fits), flatten it with ``--map`` (default ``arap``), map the pattern;
- ``whole``: flattening the whole mesh with the same map (the baseline: what the job would
  cost without the region), after the same read;
- ``region, auto``: the region job with ``--map auto`` (the command's default: every method
  runs on the region and the least length distortion is kept).

The first is checked: every sample of the path lies on the mesh (to 1e-9 of its size) and the
path's flat length equals its length on the surface within 2%, for both maps. Goal: the job
under 2 s.

    python benchmarks/bench_mesh_pattern.py [--n 450] [--repeat 3] [--map arap]
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time

import numpy as np


def scan(n: int, path: str) -> None:
    """Write the synthetic scan to ``path`` (binary PLY)."""
    import trimesh

    half = 100.0
    rng = np.random.default_rng(7)
    x, y = np.meshgrid(np.linspace(-half, half, n), np.linspace(-half, half, n), indexing="ij")
    z = 6.0 * np.sin(x / 23.0) * np.cos(y / 31.0) + 0.0008 * x * y + rng.normal(0, 0.02, x.shape)
    i, j = np.meshgrid(np.arange(n - 1), np.arange(n - 1), indexing="ij")
    k = (i * n + j).ravel()
    faces = np.concatenate([np.stack([k, k + n, k + n + 1], 1),
                            np.stack([k, k + n + 1, k + 1], 1)])
    vertices = np.column_stack([x.ravel(), y.ravel(), z.ravel()])
    trimesh.Trimesh(vertices, faces, process=False).export(path)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=450, help="vertices along each side")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--map", default="arap")
    args = ap.parse_args()

    from meshmap.mapping import map_pattern
    from meshmap.mesh.build import flat_reach, load_mesh, mesh_surface, on_region
    from meshmap.patterns import make_pattern

    pattern = make_pattern("spiral", {"alpha": 25.0 / (6 * np.pi)})  # 50 mm across
    theta = (0.0, 6 * np.pi)
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "scan.ply")
        scan(args.n, path)
        region_times, auto_times, whole_times, read_times = [], [], [], []
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            mesh = load_mesh(path)
            t1 = time.perf_counter()
            grown = on_region(mesh, lambda s: map_pattern(s, pattern, theta, samples=2000),
                              map=args.map, center=(0.0, 0.0, 0.0),
                              reach=flat_reach(pattern, theta))
            t2 = time.perf_counter()
            region_times.append(t2 - t0)
            read_times.append(t1 - t0)
            mesh_surface(mesh, map=args.map)
            t3 = time.perf_counter()
            whole_times.append(t3 - t2)
            auto = on_region(load_mesh(path),
                             lambda s: map_pattern(s, pattern, theta, samples=2000),
                             map="auto", center=(0.0, 0.0, 0.0), reach=flat_reach(pattern, theta))
            auto_times.append(time.perf_counter() - t3)
        faces = len(mesh.faces)
        surface = grown.surface
        print(f"scan: {faces:,} triangles; region: {len(surface.region.faces):,} triangles,"
              f" radius {surface.region.radius:.4g} mm after {len(grown.radii)} round(s)")
        for name, job in ((args.map, grown), ("auto", auto)):
            path_, surface = job.result, job.surface
            _, dist = surface.project(path_.points)
            ratio = float(np.linalg.norm(np.diff(path_.points, axis=0), axis=1).sum()
                          / np.linalg.norm(np.diff(path_.uv, axis=0), axis=1).sum())
            print(f"check, {name} (kept {surface.map_name}): largest distance of a sample from"
                  f" the mesh {dist.max() / surface.size:.2e} of its size (goal <= 1e-9);"
                  f" length on the surface / flat {ratio:.5f}")
            assert dist.max() <= 1e-9 * surface.size and abs(ratio - 1) <= 0.02
        reg, whole, read, reg_auto = (statistics.median(t) for t in (
            region_times, whole_times, read_times, auto_times))
        print(f"read the PLY        {read:8.3f} s")
        print(f"region + map {args.map:<6} {reg:8.3f} s  (read included; goal < 2 s)")
        print(f"region + map auto   {reg_auto:8.3f} s  (read included; goal < 2 s)  runs "
              + " ".join(f"{t:.2f}" for t in auto_times))
        print(f"whole mesh {args.map:<8} {whole:8.3f} s  (baseline, after the read)")
        print(f"ratio region / whole {reg / whole:.3f} ({args.map}), {reg_auto / whole:.3f} (auto)")


if __name__ == "__main__":
    main()
