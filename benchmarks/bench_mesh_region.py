"""Choosing the region of a 400k-face mesh, beside reading the mesh; and the geodesic solvers.

Part 1, region: two meshes of about 400,000 faces are written to files (a height field of
448 x 448 cells, 200 x 200 long, bumps 8 high, as binary STL, the way a scan arrives; an
icosphere of radius 50 subdivided 7 times, 327,680 faces, as binary PLY). Timed, medians of
``--repeat`` runs, each on a fresh copy of the mesh (nothing kept from the run before):

* ``read_mesh`` of the file: the baseline (an STL's 1.2 million corners are merged);
* ``select_region`` of a geodesic disk of radius 30 (a 50-long pattern and a margin) around a
  point, the first call on the mesh;
* the same centre again, radius 36 (a region grown by a fifth: the distances are reused);
* a disk of radius 80, first call;
* the whole height field, which is a disk, about its geodesic centre (found by 4 to 8 fast
  marching solves over the whole mesh).

Part 2, solvers (``--no-solvers`` to skip): geodesic distances from the middle of a sphere
patch of 100,352 faces (a 224 x 224 grid on a cube face, projected onto a sphere of radius 50;
every cell cut the same way, so half of them along their long diagonal, into triangles of up
to 105 degrees) by meshmap (:class:`meshmap.mesh.geodesic.Distances`: edges flipped towards
Delaunay, then potpourri3d's fast marching), potpourri3d's fast marching on the faces as
given, potpourri3d's heat method, libigl's heat geodesics and libigl's exact geodesics (to
the vertices within 20 only: it is slow), each against the exact distance on the sphere;
times are medians of ``--repeat`` runs, errors in mean edge lengths.

    python benchmarks/bench_mesh_region.py [--repeat 3] [--no-solvers] [--keep DIR]
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np


def _median_time(work, repeat: int) -> tuple[float, object]:
    times, out = [], None
    for _ in range(repeat):
        t = time.perf_counter()
        out = work()
        times.append(time.perf_counter() - t)
    return statistics.median(times), out


def height_field(n: int = 448, size: float = 200.0):
    t = np.linspace(-size / 2, size / 2, n + 1)
    u, v = np.meshgrid(t, t, indexing="ij")
    z = 8 * np.sin(u / 23) * np.cos(v / 31) + 0.002 * u * v
    vertices = np.stack([u.ravel(), v.ravel(), z.ravel()], 1)
    k = np.arange(n * (n + 1)).reshape(n, n + 1)[:, :n].ravel()
    faces = np.concatenate([np.stack([k, k + n + 1, k + n + 2], 1),
                            np.stack([k, k + n + 2, k + 1], 1)])
    return vertices, faces


def fresh(mesh):
    """The same mesh as a new object: nothing computed for it is kept."""
    return dataclasses.replace(mesh)


def bench_region(repeat: int, folder: Path) -> None:
    import trimesh

    from meshmap.mesh.io import read_mesh
    from meshmap.mesh.region import select_region

    v, f = height_field()
    stl = folder / "field.stl"
    trimesh.Trimesh(v, f, process=False).export(stl)
    s = trimesh.creation.icosphere(7, radius=50.0)
    ply = folder / "sphere.ply"
    s.export(ply)
    cases = [("height field, STL", stl, [10.0, -5.0, 20.0]),
             ("icosphere, PLY", ply, [10.0, -5.0, 60.0])]
    print(f"{'mesh':<20} {'faces':>8} {'read':>8} {'r = 30':>8} {'r = 36 again':>13}"
          f" {'r = 80':>8} {'whole':>8}   region faces (30, 80)")
    for name, path, centre in cases:
        t_read, mesh = _median_time(lambda p=path: read_mesh(p), repeat)
        t30, r30 = _median_time(lambda m=mesh, c=centre: select_region(fresh(m), c, 30.0),
                                repeat)

        def again(m=mesh, c=centre):
            m = fresh(m)
            select_region(m, c, 30.0)
            t = time.perf_counter()
            select_region(m, c, 36.0)
            return time.perf_counter() - t

        t36 = statistics.median(again() for _ in range(repeat))
        t80, r80 = _median_time(lambda m=mesh, c=centre: select_region(fresh(m), c, 80.0),
                                repeat)
        if name.startswith("height"):
            t_whole, whole = _median_time(lambda m=mesh: select_region(fresh(m)), repeat)
            shown = f"{t_whole:8.3f}"
        else:
            shown = f"{'closed':>8}"
        print(f"{name:<20} {len(mesh.faces):>8,} {t_read:8.3f} {t30:8.3f} {t36:13.3f}"
              f" {t80:8.3f} {shown}   {len(r30.faces):,}, {len(r80.faces):,}")
        if name.startswith("height"):
            print(f"{'':<20} whole: {whole.notes[-1]}")
    print("seconds, medians of", repeat, "runs; each region call on a fresh copy of the mesh")


def sphere_patch(n: int = 224, radius: float = 50.0):
    t = np.linspace(-0.6, 0.6, n + 1)
    u, w = np.meshgrid(t, t, indexing="ij")
    p = np.stack([u.ravel(), w.ravel(), np.ones(u.size)], 1)
    vertices = radius * p / np.linalg.norm(p, axis=1, keepdims=True)
    k = np.arange(n * (n + 1)).reshape(n, n + 1)[:, :n].ravel()
    faces = np.concatenate([np.stack([k, k + n + 1, k + n + 2], 1),
                            np.stack([k, k + n + 2, k + 1], 1)])
    return vertices, faces


def bench_solvers(repeat: int) -> None:
    import igl
    import potpourri3d as pp3d

    from meshmap.mesh.geodesic import Distances

    v, f = sphere_patch()
    radius = 50.0
    src = int(np.argmin(np.linalg.norm(v - [0, 0, radius], axis=1)))
    exact = radius * np.arccos(np.clip(v @ v[src] / radius ** 2, -1, 1))
    edge = float(np.mean(np.linalg.norm(v[f[:, 0]] - v[f[:, 1]], axis=1)))
    face = int(np.flatnonzero((f == src).any(axis=1))[0])
    bary = (f[face] == src).astype(float)
    near = np.flatnonzero(exact <= 20.0)

    def fmm():
        s = pp3d.MeshFastMarchingDistanceSolver(v, f)
        return np.asarray(s.compute_distance([[(face, list(bary))]]))

    def meshmap_fmm():
        return Distances(v, f)(face, bary)

    def pp_heat():
        return pp3d.MeshHeatMethodDistanceSolver(v, f).compute_distance(src)

    def igl_heat():
        data = igl.HeatGeodesicsData()
        igl.heat_geodesics_precompute(v, f, data)
        return igl.heat_geodesics_solve(data, np.array([src], dtype=np.int64))

    def igl_exact():
        return igl.exact_geodesic(v, f, np.array([src], dtype=np.int64),
                                  np.array([], dtype=np.int64), near.astype(np.int64),
                                  np.array([], dtype=np.int64))

    print(f"\ngeodesic distances on a sphere patch of {len(f):,} faces, mean edge {edge:.3g}")
    print(f"{'solver':<36} {'seconds':>8} {'max error':>10} {'mean error':>11}  (edges)")
    for name, work, where in (("meshmap: flips, then fast marching", meshmap_fmm, slice(None)),
                              ("potpourri3d fast marching", fmm, slice(None)),
                              ("potpourri3d heat method", pp_heat, slice(None)),
                              ("libigl heat geodesics", igl_heat, slice(None)),
                              ("libigl exact, vertices within 20", igl_exact, near)):
        t, d = _median_time(work, 1 if name.startswith("libigl exact") else repeat)
        d = np.asarray(d)
        err = np.abs(d - exact[where]) / edge
        print(f"{name:<36} {t:8.3f} {err.max():10.3f} {err.mean():11.4f}")
    print(f"(libigl exact: one run; {len(near):,} of {len(v):,} vertices)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--no-solvers", dest="solvers", action="store_false")
    parser.add_argument("--keep", type=Path, help="write the meshes here and keep them")
    args = parser.parse_args()
    if args.keep:
        args.keep.mkdir(parents=True, exist_ok=True)
        bench_region(args.repeat, args.keep)
    else:
        with tempfile.TemporaryDirectory() as folder:
            bench_region(args.repeat, Path(folder))
    if args.solvers:
        bench_solvers(args.repeat)


if __name__ == "__main__":
    main()
