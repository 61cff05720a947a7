"""Point location and closest point on a mesh surface: 1M queries on a 100k-face mesh.

The mesh is a height field ``z = h(x, y)`` over a 100 x 100 square, its grid's inner vertices
jittered (so that no cell line of the flat index falls on an edge), mapped by its own
``(x, y)``. Timed, each ``--repeat`` times, interleaved, medians printed:

* ``locate``: :meth:`meshmap.mesh.locate.FlatLocator.locate` of random flat points;
* ``evaluate``: :meth:`meshmap.mesh.surface.MeshSurface.evaluate` of the same points (location,
  points, interpolated normals, Jacobians);
* ``open3d search`` and ``igl search``: the two libraries' own calls alone
  (``RaycastingScene.compute_closest_points``, float32, every core;
  ``igl.AABB.squared_distance``, float64), the BVH built beforehand, on points of the mesh;
* ``closest open3d`` and ``closest igl``: :class:`meshmap.mesh.closest.ClosestPoints` with each
  backend (the search and the float64 answer) on the same points;
* ``closest as given``: the Open3D backend answering the queries in the order given
  (``spatial_order=False``), beside ``closest open3d``, which answers these random points in a
  spatial order;
* ``inverse``: :meth:`MeshSurface.inverse <meshmap.mesh.surface.MeshSurface.inverse>` of them
  (closest point, then flat coordinates);
* ``closest open3d 1%`` and ``closest igl 1%``: points off the mesh, moved along the normal by
  up to 1% of the size (the search has more triangles to rule out).

Goal: 1M queries/s or better for location and for closest point. Each case is checked on a
sample of its queries against brute force over every triangle (``--no-check`` skips it).
Open3D uses every core; the figures are wall-clock times, with the process's CPU time beside
them (on a loaded machine the two differ).

    python benchmarks/bench_mesh_queries.py [--faces 100000] [--queries 1000000] [--repeat 3]
"""

from __future__ import annotations

import argparse
import math
import statistics
import time

import numpy as np

from meshmap.mesh.closest import ClosestPoints, closest_on_triangles
from meshmap.mesh.data import Mesh, Parametrization, Region
from meshmap.mesh.surface import MeshSurface

#: Queries checked against brute force per case.
CHECKED = 100


def height(xy: np.ndarray) -> np.ndarray:
    return 5.0 * np.sin(xy[:, 0] / 10) * np.cos(xy[:, 1] / 13) + 0.002 * xy[:, 0] * xy[:, 1]


def height_field(faces: int, seed: int = 0) -> MeshSurface:
    """A jittered grid of about ``faces`` triangles over [-50, 50]^2, as a mesh surface."""
    n = max(2, round(math.sqrt(faces / 2))) + 1
    x = np.linspace(-50, 50, n)
    uu, vv = np.meshgrid(x, x, indexing="ij")
    uv = np.column_stack([uu.ravel(), vv.ravel()])
    inner = np.all(np.abs(uv) < 50 - 1e-9, axis=1)
    rng = np.random.default_rng(seed)
    uv[inner] += rng.uniform(-0.3, 0.3, (int(inner.sum()), 2)) * (x[1] - x[0])
    i, j = np.meshgrid(np.arange(n - 1), np.arange(n - 1), indexing="ij")
    k = (i * n + j).ravel()
    tri = np.concatenate([np.stack([k, k + n, k + n + 1], 1), np.stack([k, k + n + 1, k + 1], 1)])
    xyz = np.column_stack([uv, height(uv)])
    centre = int(np.argmin(np.linalg.norm(uv, axis=1)))
    face = int(np.flatnonzero(np.any(tri == centre, axis=1))[0])
    mesh = Mesh(xyz, tri, source="benchmark height field")
    region = Region(mesh, np.arange(len(xyz)), tri, xyz[centre], face,
                    (tri[face] == centre).astype(float))
    return MeshSurface(region, Parametrization(uv - uv[centre], "xy", "none"), maps=())


def brute_closest(surface: MeshSurface, q: np.ndarray) -> np.ndarray:
    """Distance from each point to the nearest triangle, trying every triangle."""
    a, b, c = (surface.xyz[surface.faces[:, k]] for k in range(3))
    out = np.empty(len(q))
    for i, p in enumerate(q):  # a few points, each against every triangle at once
        near, _ = closest_on_triangles(np.broadcast_to(p, a.shape), a, b, c)
        out[i] = np.min(np.linalg.norm(near - p, axis=1))
    return out


def brute_inside(surface: MeshSurface, uv: np.ndarray) -> np.ndarray:
    """Whether each flat point lies in some flat triangle, trying every triangle."""
    a, b, c = (surface.uv[surface.faces[:, k]] for k in range(3))

    def cross(p, q, r):
        return (q[..., 0] - p[..., 0]) * (r[..., 1] - p[..., 1]) - \
            (q[..., 1] - p[..., 1]) * (r[..., 0] - p[..., 0])

    out = np.empty(len(uv), dtype=bool)
    tol = 1e-12 * surface.size
    for i, p in enumerate(uv):
        signs = [cross(a, b, p), cross(b, c, p), cross(c, a, p)]
        out[i] = bool(np.any(np.all(np.stack(signs) >= -tol, axis=0)))
    return out


def run(faces: int = 100_000, queries: int = 1_000_000, repeat: int = 3, check: bool = True,
        seed: int = 1) -> list[dict]:
    """Time every case; return one row per case (what, queries, seconds, CPU seconds,
    queries per second, whether its check passed)."""
    surface = height_field(faces)
    rng = np.random.default_rng(seed)
    (u0, u1), (v0, v1) = surface.domain().u, surface.domain().v
    uv = np.column_stack([rng.uniform(u0, u1, queries), rng.uniform(v0, v1, queries)])
    on, n, _ = surface.evaluate(uv)
    near = on + rng.uniform(-0.01, 0.01, (queries, 1)) * surface.size * n
    backends = {name: ClosestPoints(surface.xyz, surface.faces, name) for name in ("open3d", "igl")}
    backends["as given"] = ClosestPoints(surface.xyz, surface.faces, spatial_order=False)
    for closest in backends.values():  # the BVHs are built before the timing
        closest.query(near[:10])

    cases = {
        "locate": lambda: surface._locator.locate(uv),
        "evaluate": lambda: surface.evaluate(uv),
        "open3d search": lambda: backends["open3d"]._search(on),
        "igl search": lambda: backends["igl"]._search(on),
        "closest open3d": lambda: backends["open3d"].query(on),
        "closest igl": lambda: backends["igl"].query(on),
        "closest as given": lambda: backends["as given"].query(on),
        "inverse": lambda: surface.inverse(on),
        "closest open3d 1%": lambda: backends["open3d"].query(near),
        "closest igl 1%": lambda: backends["igl"].query(near),
    }
    wall: dict[str, list[float]] = {name: [] for name in cases}
    cpu: dict[str, list[float]] = {name: [] for name in cases}
    results: dict[str, object] = {}
    for _ in range(repeat):
        for name, case in cases.items():
            t0, c0 = time.perf_counter(), time.process_time()
            results[name] = case()
            wall[name].append(time.perf_counter() - t0)
            cpu[name].append(time.process_time() - c0)

    checked = {name: True for name in cases}
    if check:
        pick = rng.choice(queries, size=min(CHECKED, queries), replace=False)
        tol = 1e-9 * surface.size
        truth = {"on": brute_closest(surface, on[pick]), "near": brute_closest(surface, near[pick])}
        for name in ("closest open3d", "closest igl", "closest as given", "closest open3d 1%",
                     "closest igl 1%"):
            expected = truth["near" if name.endswith("1%") else "on"]
            checked[name] = bool(np.max(np.abs(results[name].distance[pick] - expected)) <= tol)
        for name in ("open3d search", "igl search"):
            face = results[name][pick]
            a, b, c = (surface.xyz[surface.faces[face, k]] for k in range(3))
            q, _ = closest_on_triangles(on[pick], a, b, c)
            # the search alone (float32 for Open3D): its triangle is nearest to 1e-6
            checked[name] = bool(np.max(np.linalg.norm(q - on[pick], axis=1) - truth["on"])
                                 <= 1e-6 * surface.size)
        back = surface.point(results["inverse"][pick])
        checked["inverse"] = bool(np.max(np.linalg.norm(back - on[pick], axis=1)) <= tol)
        where = results["locate"]
        inside = brute_inside(surface, uv[pick])
        corners = surface.uv[surface.faces[where.face[pick]]]
        again = np.einsum("nk,nkj->nj", where.bary[pick], corners)
        checked["locate"] = bool(np.array_equal(where.inside[pick], inside)
                                 and np.max(np.abs(again - uv[pick])) <= 1e-12 * surface.size
                                 and np.all(where.bary[pick] >= -1e-9))
        points, normals, _ = results["evaluate"]
        checked["evaluate"] = bool(np.max(brute_closest(surface, points[pick])) <= tol
                                   and np.allclose(np.linalg.norm(normals[pick], axis=1), 1.0))
    rows = []
    for name in cases:
        seconds = statistics.median(wall[name])
        rows.append({"what": name, "queries": queries, "seconds": seconds,
                     "cpu_seconds": statistics.median(cpu[name]),
                     "per_second": queries / seconds if seconds > 0 else math.inf,
                     "checked": checked[name]})
    return rows


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--faces", type=int, default=100_000)
    ap.add_argument("--queries", type=int, default=1_000_000)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--no-check", action="store_true", help="skip the brute-force checks")
    args = ap.parse_args(argv)
    faces = len(height_field(args.faces).faces)
    print(f"mesh: {faces:,} triangles; {args.queries:,} queries; median of {args.repeat}")
    rows = run(args.faces, args.queries, args.repeat, check=not args.no_check)
    print(f"{'case':18s} {'wall s':>8s} {'CPU s':>8s} {'queries/s':>12s}  goal 1M/s  check")
    for r in rows:
        goal = "met" if r["per_second"] >= 1e6 else "not met"
        ok = "ok" if r["checked"] else "FAILED"
        if args.no_check:
            ok = "-"
        print(f"{r['what']:18s} {r['seconds']:8.3f} {r['cpu_seconds']:8.3f}"
              f" {r['per_second']:12,.0f}  {goal:9s}  {ok}")
    by = {r["what"]: r for r in rows}
    for o3d, igl in (("open3d search", "igl search"), ("closest open3d", "closest igl"),
                     ("closest open3d 1%", "closest igl 1%"),
                     ("closest as given", "closest open3d")):
        a, b = by[o3d], by[igl]
        print(f"{igl} / {o3d}: time {b['seconds'] / a['seconds']:.2f}x,"
              f" CPU time {b['cpu_seconds'] / a['cpu_seconds']:.2f}x")
    return 0 if all(r["checked"] for r in rows) else 1


if __name__ == "__main__":
    raise SystemExit(main())
