"""SLIM iterations: meshmap's (``meshmap.mesh.slim.Slim``) beside libigl's ``slim_solve``, in
the same run, from the same starts.

Cases (each start scaled to its least symmetric Dirichlet energy, as ``parametrize`` does):

- ``scan region, from arap``: the 24,997-face region of radius 29.04 mm that a 50 mm spiral
  takes at the centre of the large-scan benchmark's synthetic scan (``bench_mesh_pattern``),
  from its ARAP map: what ``--map auto`` runs there;
- ``height field, from arap`` and ``height field, from lscm``: the 100k-face height field of
  ``bench_mesh_maps``, from its ARAP map and from its LSCM map (the hard case: about 30
  iterations);
- ``height field, from tutte``: the same from Tutte's embedding (far from an isometry: the
  weights change most between iterations).

meshmap's iterations run until the stopping rule of ``parametrize`` (no vertex moves by more
than 1e-6 of the size, at most 100); libigl then runs as many. Timed: precomputation and the
iterations (medians over ``--repeat`` interleaved rounds), and checked: the largest distance
between the two maps after every iteration, over the region's size.

    python benchmarks/bench_mesh_slim.py [--repeat 3] [--n 450] [--grid 225] [--cases scan,...]
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

CASES = ("scan", "arap", "lscm", "tutte")


def _disk_and_start(region, start: str):
    from meshmap.mesh import parametrize as P

    disk = P._check_disk(region)
    uv = P._oriented(disk, {"arap": P._arap, "lscm": P._lscm, "tutte": P._tutte}[start](disk))
    return disk, uv * P._dirichlet_energy(disk, uv)[1]


def _libigl(disk, start, iterations: int) -> tuple[list[np.ndarray], float]:
    import igl

    t0 = time.perf_counter()
    data = igl.slim_precompute(
        np.asfortranarray(disk.points), np.asfortranarray(disk.faces, dtype=np.int32),
        np.asfortranarray(start), igl.MappingEnergyType.SYMMETRIC_DIRICHLET,
        np.zeros(0, dtype=np.int32), np.zeros((0, 2), order="F"), 0.0)
    maps = [np.ascontiguousarray(igl.slim_solve(data, 1)) for _ in range(iterations)]
    return maps, time.perf_counter() - t0


def _meshmap(disk, start) -> tuple[list[np.ndarray], float, list[int]]:
    """meshmap's iterations under ``parametrize``'s own stopping rule, each map kept."""
    from meshmap.mesh.parametrize import SLIM_MAX, STEP_TOL, _until_still
    from meshmap.mesh.slim import Slim

    t0 = time.perf_counter()
    slim = Slim(disk.points, disk.faces, disk.frames)
    maps: list[np.ndarray] = []

    def step(uv: np.ndarray) -> np.ndarray:
        maps.append(slim.step(uv))
        return maps[-1]

    _until_still(step, start, SLIM_MAX, STEP_TOL * disk.size)
    return maps, time.perf_counter() - t0, slim.cg_steps


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--n", type=int, default=450, help="the scan's vertices along each side")
    ap.add_argument("--grid", type=int, default=225, help="the height field's grid")
    ap.add_argument("--cases", default=",".join(CASES), help="of " + ", ".join(CASES))
    args = ap.parse_args()
    wanted = args.cases.split(",")

    from bench_mesh_maps import height_field_region
    from bench_mesh_pattern import scan

    from meshmap.mesh.build import load_mesh
    from meshmap.mesh.region import select_region

    setups = []
    if "scan" in wanted:
        with tempfile.TemporaryDirectory() as tmp:
            path = os.path.join(tmp, "scan.ply")
            scan(args.n, path)
            region = select_region(load_mesh(path), center=(0.0, 0.0, 0.0), radius=29.04)
        setups.append(("scan region, from arap", *_disk_and_start(region, "arap")))
    field = height_field_region(args.grid)
    for start in ("arap", "lscm", "tutte"):
        if start in wanted:
            setups.append((f"height field, from {start}", *_disk_and_start(field, start)))

    print(f"{'case':26s} {'faces':>7s} {'its':>4s} {'meshmap':>9s} {'libigl':>9s} "
          f"{'ratio':>6s} {'max diff/size':>14s}  conjugate-gradient steps")
    for name, disk, start in setups:
        ours, theirs, worst, steps = [], [], 0.0, []
        for _ in range(args.repeat):
            maps, t_ours, steps = _meshmap(disk, start)
            ref, t_theirs = _libigl(disk, start, len(maps))
            ours.append(t_ours)
            theirs.append(t_theirs)
            worst = max(worst, max(float(np.max(np.abs(a - b))) for a, b in zip(maps, ref)))
        a, b = statistics.median(ours), statistics.median(theirs)
        shown = steps if len(steps) <= 8 else [*steps[:6], "...", steps[-1]]
        print(f"{name:26s} {len(disk.faces):7d} {len(maps):4d} {a:8.3f}s {b:8.3f}s "
              f"{a / b:6.2f} {worst / disk.size:14.2e}  {shown}")


if __name__ == "__main__":
    main()
