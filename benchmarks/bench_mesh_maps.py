"""Flat maps of a 100k-face mesh: each method of ``meshmap.mesh.parametrize`` beside libigl's
LSCM alone, in the same run.

The mesh is the height field ``z = 0.05 sin(2 x) cos(3 y)`` over ``[-1, 1]^2`` on an
``n x n`` grid (``n = 225``: 100352 faces), the whole grid as the region, centred inside the
face nearest the middle. "igl.lscm alone" is the bare call ``igl.lscm(V, F, pins, values)``
with the pins ``parametrize`` uses (two vertices of the centre face); ``parametrize`` adds the
disk checks, the normalisation (scale, orientation, rotation, centre) and the distortion
measurement. The runs are interleaved (each round times every case once); medians over the
rounds and their ratios to igl.lscm alone are printed, with each map's figures.
Goal: the default pipeline of one method (``lscm``) within 1.5x of igl.lscm alone.

With ``logmap`` among the methods, two bare log maps of the same mesh from the same vertex
are timed too: meshmap's (``meshmap.mesh.logmap.log_map``) and potpourri3d's
(``MeshVectorHeatSolver(V, F).compute_log_map(v, "AffineAdaptive")``, the method it
replaces), with the largest distance between the two maps after the best rotation, in mean
edge lengths.

    python benchmarks/bench_mesh_maps.py [--n 225] [--repeat 3] [--methods lscm,arap,...]
    python benchmarks/bench_mesh_maps.py --helpers [--n 225] [--repeat 5]

``--helpers`` times meshmap's own per-face code (the disk checks, the count of flipped faces,
the per-face Jacobians) beside the libigl functions that do part of the same job.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from meshmap.mesh.data import Mesh, Region

METHODS = ("lscm", "harmonic", "arap", "slim", "logmap", "auto")


def height_field_region(n: int) -> Region:
    """The benchmark's region: the ``n x n`` height field, centred near its middle."""
    x = np.linspace(-1.0, 1.0, n)
    xx, yy = np.meshgrid(x, x, indexing="ij")
    vertices = np.stack([xx.ravel(), yy.ravel(), (0.05 * np.sin(2 * xx) * np.cos(3 * yy)).ravel()],
                        1)
    i, j = np.meshgrid(np.arange(n - 1), np.arange(n - 1), indexing="ij")
    k = (i * n + j).ravel()
    faces = np.concatenate([np.stack([k, k + n, k + n + 1], 1),
                            np.stack([k, k + n + 1, k + 1], 1)]).astype(np.int64)
    centroids = vertices[faces].mean(axis=1)
    face = int(np.argmin(np.linalg.norm(centroids[:, :2], axis=1)))
    bary = np.array([0.2, 0.3, 0.5])
    return Region(Mesh(vertices, faces), np.arange(len(vertices)), faces,
                  bary @ vertices[faces[face]], face, bary)


def igl_lscm_alone(region: Region) -> np.ndarray:
    """The bare libigl call, with parametrize's pins."""
    import igl

    order = np.argsort(-region.center_bary, kind="stable")
    pins = region.faces[region.center_face][order][:2]
    points = region.points
    gap = float(np.linalg.norm(points[pins[0]] - points[pins[1]]))
    uv, _ = igl.lscm(points, region.faces, pins, np.array([[0.0, 0.0], [gap, 0.0]]))
    return uv


def bare_log_maps(region: Region) -> dict:
    """The two bare log maps, on the mesh and from the vertex ``parametrize`` uses."""
    import potpourri3d as pp3d

    from meshmap.mesh.logmap import log_map
    from meshmap.mesh.parametrize import _check_disk, _logmap_input

    points, faces, source, _ = _logmap_input(_check_disk(region))
    return {"log_map alone": lambda: log_map(points, faces, source),
            "pp3d log map": lambda: np.asarray(pp3d.MeshVectorHeatSolver(
                points, faces).compute_log_map(source, "AffineAdaptive"))}


def run(n: int, repeat: int, methods: tuple[str, ...]) -> dict:
    """Times (s) of each case over the rounds, and the last result of each."""
    from meshmap.mesh.parametrize import parametrize

    region = height_field_region(n)
    import igl  # noqa: F401  (imported once, outside the timings)
    import potpourri3d  # noqa: F401

    cases = {"igl.lscm alone": lambda: igl_lscm_alone(region)}
    cases.update({m: (lambda m=m: parametrize(region, m)) for m in methods})
    if "logmap" in methods:
        cases.update(bare_log_maps(region))
    times: dict[str, list[float]] = {name: [] for name in cases}
    results: dict = {}
    for _ in range(repeat):
        for name, case in cases.items():
            start = time.perf_counter()
            results[name] = case()
            times[name].append(time.perf_counter() - start)
    return {"region": region, "times": times, "results": results}


def helpers(n: int, repeat: int) -> dict:
    """meshmap's own per-face code beside the libigl functions that do part of the job, on
    the LSCM map of the benchmark's region: median times (s) and results."""
    import igl

    from meshmap.mesh.distortion import face_jacobians, signed_areas
    from meshmap.mesh.parametrize import _check_disk

    region = height_field_region(n)
    points, faces = region.points, region.faces
    uv = igl_lscm_alone(region)
    cases = {
        "disk checks: meshmap (_check_disk)": lambda: _check_disk(region).boundary.size,
        "disk checks: igl.is_edge_manifold + euler_characteristic + boundary_loop_all":
            lambda: (igl.is_edge_manifold(faces)[0], igl.euler_characteristic(faces),
                     len(igl.boundary_loop_all(faces))),
        "flipped faces: meshmap (signed_areas)":
            lambda: int(np.count_nonzero(signed_areas(faces, uv) <= 0)),
        "flipped faces: igl.flipped_triangles": lambda: len(igl.flipped_triangles(uv, faces)),
        "per-face d xyz / d uv: meshmap (face_jacobians)":
            lambda: face_jacobians(points, faces, uv).shape,
        "per-face d uv / d xyz only: igl.grad @ uv": lambda: (igl.grad(points, faces) @ uv).shape,
    }
    times: dict[str, list[float]] = {name: [] for name in cases}
    results: dict = {}
    for _ in range(repeat):
        for name, case in cases.items():
            start = time.perf_counter()
            results[name] = case()
            times[name].append(time.perf_counter() - start)
    return {"times": times, "results": results}


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=225, help="grid side (225: 100352 faces)")
    parser.add_argument("--repeat", type=int, default=3, help="rounds (medians are printed)")
    parser.add_argument("--methods", default=",".join(METHODS),
                        help=f"comma-separated, from {', '.join(METHODS)}")
    parser.add_argument("--helpers", action="store_true",
                        help="time meshmap's own per-face code beside libigl's instead")
    args = parser.parse_args(argv)
    if args.helpers:
        out = helpers(args.n, args.repeat)
        for name, ts in out["times"].items():
            print(f"{name:80s} {statistics.median(ts) * 1e3:8.1f} ms  {out['results'][name]}")
        return
    methods = tuple(m for m in args.methods.split(",") if m)
    out = run(args.n, args.repeat, methods)
    region, times, results = out["region"], out["times"], out["results"]
    print(f"height field {args.n} x {args.n}: {len(region.faces)} faces, "
          f"{len(region.vertices)} vertices; medians of {args.repeat} rounds")
    base = statistics.median(times["igl.lscm alone"])
    print(f"{'case':16s} {'median':>9s} {'ratio':>7s}  runs (s)  | method chosen, length_mean, "
          "length_max, flipped, scale check - 1")
    for name, ts in times.items():
        med = statistics.median(ts)
        line = f"{name:16s} {med:8.3f}s {med / base:6.2f}x  " + " ".join(f"{t:.2f}" for t in ts)
        if name in methods:
            p = results[name]
            d = p.distortion
            line += (f" | {p.method}, {d['length_mean']:.3g}, {d['length_max']:.3g}, "
                     f"{d['flipped']}, {d['scale_check'] - 1:.1e}")
        print(line)
    if "logmap" in methods:
        ours, theirs = (results[k][:, 0] + 1j * results[k][:, 1]
                        for k in ("log_map alone", "pp3d log map"))
        turn = np.sum(theirs * np.conj(ours))
        gap = np.abs(ours * turn / abs(turn) - theirs)
        edges = region.faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
        h = float(np.mean(np.linalg.norm(np.diff(region.points[edges], axis=1)[:, 0], axis=1)))
        print(f"log_map alone against pp3d log map: largest gap {gap.max() / h:.3g} mean edge "
              f"lengths, median {np.median(gap) / h:.3g}")
    for name in methods:
        for note in results[name].notes:
            print(f"  {name}: {note}")


if __name__ == "__main__":
    main()
