"""Mesh surfaces end to end on the command line: map, place, spline and fit --mesh on meshes
written to files in the formats users have, against the analytic surfaces they approximate."""

from __future__ import annotations

import json
import math
import os

import numpy as np
import pytest
import trimesh

from meshmap.cli.main import main

R = 38.1


def sphere_cap(path, degrees: float = 70.0, subdivisions: int = 6) -> trimesh.Trimesh:
    """The cap of an icosphere of radius R within ``degrees`` of +z, written to ``path``."""
    sphere = trimesh.creation.icosphere(subdivisions=subdivisions, radius=R)
    keep = sphere.vertices[sphere.faces].min(axis=1)[:, 2] > R * math.cos(math.radians(degrees))
    cap = trimesh.Trimesh(sphere.vertices, sphere.faces[keep], process=False)
    cap.remove_unreferenced_vertices()
    cap.export(path)
    return trimesh.load(path, process=False)  # as the file holds it (STL: float32)


def bumps(path, n: int = 80, half: float = 30.0) -> trimesh.Trimesh:
    """A free-form height field (no quadric fits it) over a square, written to ``path``."""
    x, y = np.meshgrid(np.linspace(-half, half, n), np.linspace(-half, half, n), indexing="ij")
    z = 3.0 * np.sin(x / 7.0) * np.cos(y / 9.0) + 0.002 * x * y
    vertices = np.column_stack([x.ravel(), y.ravel(), z.ravel()])
    i, j = np.meshgrid(np.arange(n - 1), np.arange(n - 1), indexing="ij")
    k = (i * n + j).ravel()
    faces = np.concatenate([np.stack([k, k + n, k + n + 1], 1), np.stack([k, k + n + 1, k + 1], 1)])
    trimesh.Trimesh(vertices, faces, process=False).export(path)
    return trimesh.load(path, process=False)


def chordal_error(mesh: trimesh.Trimesh) -> float:
    """Largest distance of a face's points from the sphere of radius R through its corners."""
    a, b, c = (np.linalg.norm(mesh.vertices[mesh.faces[:, i]] - mesh.vertices[mesh.faces[:, j]],
                              axis=1) for i, j in ((0, 1), (1, 2), (2, 0)))
    rho = (a * b * c / (4 * mesh.area_faces)).max()
    return R - math.sqrt(R * R - rho * rho)


def run(capsys, *argv: str) -> dict:
    assert main(list(argv) + ["--json"]) == 0
    return json.loads(capsys.readouterr().out)


def closest_distance(mesh: trimesh.Trimesh, points: np.ndarray) -> np.ndarray:
    """Distances to the mesh by libigl's AABB in float64 (meshmap searches with Open3D)."""
    return np.sqrt(closest(mesh, points)[0])


def closest(mesh: trimesh.Trimesh, points: np.ndarray):
    import igl

    d2, _, foot = igl.point_mesh_squared_distance(
        np.asarray(points, float), np.asarray(mesh.vertices, float),
        np.asarray(mesh.faces, np.int64))
    return d2, foot


@pytest.fixture(scope="module")
def cap_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("cap") / "cap.stl"
    return str(path), sphere_cap(path)


def test_map_on_a_mesh_lies_on_it_and_follows_the_sphere(cap_file, capsys, tmp_path):
    path, cap = cap_file
    csv = tmp_path / "path.csv"
    r = run(capsys, "map", "--surface", path, "--map", "lscm", "--pattern", "spiral",
            "--pattern-param", "alpha=1", "--theta", "0:6pi", "--samples", "400",
            "--csv", str(csv))
    assert r["surface"]["kind"] == "mesh" and r["map"] == "lscm"
    rows = np.loadtxt(csv, delimiter=",", skiprows=1)
    xyz = rows[:, 0:3]
    size = float(np.linalg.norm(np.ptp(cap.vertices, axis=0)))
    # written samples lie on the mesh (to 1e-9 of its size; the CSV keeps 17 digits)
    assert closest_distance(cap, xyz).max() <= 1e-9 * size
    # and on the sphere within the mesh's chordal error: a face's points are at most the
    # sagitta of its circumscribed circle inside the sphere (plus float32's rounding)
    assert np.abs(np.linalg.norm(xyz, axis=1) - R).max() <= chordal_error(cap) + 1e-5
    # the STL has no shared vertices: merging them is a repair the report names
    assert any("merged" in line for line in r["mesh"]["repairs"])


def test_the_quadric_and_the_mesh_pipelines_agree(cap_file, capsys, tmp_path):
    """The same pattern placed through the same way points on the sphere (stereographic,
    conformal) and on a fine mesh of it (lscm, conformal), both charts centred at the top:
    two conformal maps of a disk differ by a similarity there, which K absorbs (||K||^2 has
    the same minimiser), so the paths agree within the mesh's chordal error."""
    path, cap = cap_file
    picked = np.array([[9.0, 2.0, R], [-3.0, 8.0, R], [-6.0, -7.0, R]])
    wps = tmp_path / "wps.csv"
    np.savetxt(wps, closest(cap, picked)[1], delimiter=",", header="x,y,z", comments="")
    common = ["--pattern", "spiral", "--theta", "0:6pi", "--samples", "300",
              "--waypoints", str(wps), "--project-waypoints"]
    mesh_csv, sphere_csv = tmp_path / "mesh.csv", tmp_path / "sphere.csv"
    run(capsys, "place", "--surface", path, "--map", "lscm", "--center", f"0,0,{R}",
        *common, "--csv", str(mesh_csv))
    run(capsys, "place", "--surface", "sphere", "--param", f"R={R}", "--map", "stereographic",
        *common, "--csv", str(sphere_csv))
    a = np.loadtxt(mesh_csv, delimiter=",", skiprows=1)[:, 0:3]
    b = np.loadtxt(sphere_csv, delimiter=",", skiprows=1)[:, 0:3]
    # every sample of each path within the chordal error (a few times: the way points moved
    # by it too) of the other path
    gap = np.linalg.norm(a[:, None] - b[None], axis=-1).min(axis=1)
    assert gap.max() <= 4 * chordal_error(cap)


def test_place_on_a_mesh_passes_the_way_points(cap_file, capsys, tmp_path):
    path, cap = cap_file
    size = float(np.linalg.norm(np.ptp(cap.vertices, axis=0)))
    picked = np.array([[10.0, 0, R], [0, 10, R], [-8, -6, R]])
    foot = closest(cap, picked)[1]
    wps = tmp_path / "wps.csv"
    np.savetxt(wps, foot, delimiter=",", header="x,y,z", comments="")
    csv = tmp_path / "path.csv"
    r = run(capsys, "place", "--surface", path, "--pattern", "spiral", "--theta", "0:6pi",
            "--waypoints", str(wps), "--csv", str(csv))
    assert r["placement"]["verdict"] == "feasible"
    for w in r["placement"]["waypoints"]:
        assert w["distance"] <= 1e-9 * size
    xyz = np.loadtxt(csv, delimiter=",", skiprows=1)[:, 0:3]
    assert closest_distance(cap, xyz).max() <= 1e-9 * size


def test_spline_on_a_mesh(cap_file, capsys, tmp_path):
    path, cap = cap_file
    t = np.linspace(0, 1.5 * math.pi, 7)
    pts = np.column_stack([15 * np.cos(t), 15 * np.sin(t), np.zeros_like(t)])
    foot = closest(cap, pts + [0, 0, R])[1]
    src = tmp_path / "points.csv"
    np.savetxt(src, foot, delimiter=",")
    csv = tmp_path / "spline.csv"
    r = run(capsys, "spline", str(src), "--surface", path, "--csv", str(csv))
    xyz = np.loadtxt(csv, delimiter=",", skiprows=1)[:, 0:3]
    size = float(np.linalg.norm(np.ptp(cap.vertices, axis=0)))
    assert closest_distance(cap, xyz).max() <= 1e-9 * size
    assert r["surface"]["kind"] == "mesh"


def test_region_grows_until_the_pattern_fits(tmp_path, capsys):
    path = tmp_path / "bumps.obj"
    bumps(path)
    r = run(capsys, "map", "--surface", str(path), "--center", "0,0,0", "--pattern", "spiral",
            "--theta", "0:6pi", "--pattern-param", "alpha=1.2")
    region = r["mesh"]["region"]
    assert region["radius"] is not None and region["triangles"] < 2 * 79 * 79
    assert all(b > a for a, b in zip(region["radii_tried"], region["radii_tried"][1:]))
    # the flat reach of the pattern (alpha * 6 pi) fits inside the region's radius
    assert region["radius"] >= 1.2 * 6 * math.pi


def test_reported_distortion_matches_the_written_samples(tmp_path, capsys):
    path = tmp_path / "bumps.ply"
    bumps(path)
    csv = tmp_path / "path.csv"
    r = run(capsys, "map", "--surface", str(path), "--map", "arap", "--pattern", "spiral",
            "--theta", "0:6pi", "--samples", "600", "--csv", str(csv))
    rows = np.loadtxt(csv, delimiter=",", skiprows=1)
    uv, xyz = rows[:, 6:8], rows[:, 0:3]
    l3 = np.linalg.norm(np.diff(xyz, axis=0), axis=1).sum()
    l2 = np.linalg.norm(np.diff(uv, axis=0), axis=1).sum()
    assert math.isclose(r["length_3d"], l3, rel_tol=1e-9)
    assert math.isclose(r["length_2d"], l2, rel_tol=1e-9)
    # a nearly isometric map of a gentle height field: lengths within 2%
    assert abs(l3 / l2 - 1) < 0.02


def test_fit_says_no_quadric_serves_a_free_form_part(tmp_path, capsys):
    path = tmp_path / "bumps.stl"
    bumps(path)
    r = run(capsys, "fit", str(path))
    assert r["quadric"]["serves"] is False
    assert "--mesh" in r["quadric"]["advice"]
    assert main(["fit", str(path)]) == 0
    assert "no quadric serves" in capsys.readouterr().out


def test_fit_says_a_quadric_serves_a_noisy_sphere(tmp_path, capsys):
    rng = np.random.default_rng(5)
    d = rng.normal(size=(20000, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    d = d[d[:, 2] > 0.3]
    cloud = tmp_path / "cap.xyz"
    np.savetxt(cloud, d * (R + rng.normal(0, 0.05, (len(d), 1))))
    r = run(capsys, "fit", str(cloud))
    assert r["quadric"]["serves"] is True
    assert 0.04 < r["quadric"]["local_noise"] < 0.06


def test_fit_mesh_writes_a_surface_file_and_its_cache_that_map_reuses(tmp_path, capsys):
    path = tmp_path / "bumps.off"
    bumps(path, n=40)
    out = tmp_path / "surface.json"
    r = run(capsys, "fit", str(path), "--mesh", "--map", "arap", "-o", str(out))
    assert os.path.exists(out) and os.path.exists(tmp_path / "surface.uv.npz")
    doc = json.loads(out.read_text())["surface"]
    assert doc["kind"] == "mesh" and doc["map"] == "arap" and len(doc["sha256"]) == 64
    first = run(capsys, "map", "--surface", str(out), "--pattern", "rose", "--csv",
                str(tmp_path / "a.csv"))
    assert any("read from" in n for n in first["mesh"]["map"]["notes"])
    # the same samples as on the mesh flattened afresh with the same region and map
    again = run(capsys, "map", "--surface", str(path), "--radius", "all", "--map", "arap",
                "--pattern", "rose", "--csv", str(tmp_path / "b.csv"))
    a = np.loadtxt(tmp_path / "a.csv", delimiter=",", skiprows=1)
    b = np.loadtxt(tmp_path / "b.csv", delimiter=",", skiprows=1)
    np.testing.assert_allclose(a, b, rtol=0, atol=1e-9 * 60)
    assert r["mesh"]["map"]["name"] == again["mesh"]["map"]["name"] == "arap"


def test_a_changed_mesh_is_noticed(tmp_path, capsys):
    path = tmp_path / "bumps.obj"
    bumps(path, n=30)
    out = tmp_path / "surface.json"
    run(capsys, "fit", str(path), "--mesh", "-o", str(out))
    bumps(path, n=31)
    assert main(["map", "--surface", str(out), "--pattern", "spiral"]) == 2
    assert "has changed since" in capsys.readouterr().err


@pytest.mark.parametrize("argv, message", [
    (["--surface", "sphere", "--param", "R=2", "--radius", "3"], "applies to a mesh"),
    (["--surface", "{mesh}", "--radius", "-1"], "--radius must be a length > 0"),
    (["--surface", "{mesh}", "--unit", "0"], "--unit must be a finite number > 0"),
    (["--surface", "{mesh}", "--map", "tutte"], "tutte"),
    (["--surface", "{cloud}"], "--reconstruct"),
])
def test_bad_mesh_options_are_one_line_errors(tmp_path, capsys, argv, message):
    mesh = tmp_path / "bumps.obj"
    bumps(mesh, n=20)
    cloud = tmp_path / "cloud.xyz"
    np.savetxt(cloud, np.random.default_rng(0).normal(size=(100, 3)))
    argv = [a.format(mesh=mesh, cloud=cloud) for a in argv]
    out = tmp_path / "out.csv"
    assert main(["map", *argv, "--pattern", "spiral", "--csv", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("meshmap: error:") and message in err and err.count("\n") == 1
    assert not out.exists()


def test_bounds_on_a_mesh_are_met_on_the_written_path(capsys, tmp_path):
    """Bounds on a piecewise-linear chart: the path's extremes, inside triangles or at edge
    crossings, equal the bounds on the samples written (the extremes are among them)."""
    panel = os.path.join(os.path.dirname(__file__), "..", "data", "meshes", "panel.ply")
    csv = tmp_path / "path.csv"
    r = run(capsys, "place", "--surface", panel, "--center", "0,0,12", "--radius", "45",
            "--map", "arap", "--pattern", "spiral", "--theta", "0:6pi", "--bounds",
            "x=-20:25", "--bounds", "y=-15:", "--starts", "8", "--csv", str(csv))
    assert r["placement"]["verdict"] == "feasible"
    xyz = np.loadtxt(csv, delimiter=",", skiprows=1)[:, 0:3]
    size = math.hypot(120.0, 80.0)  # the panel's diagonal (data/README.md)
    assert abs(xyz[:, 0].min() + 20) <= 1e-9 * size
    assert abs(xyz[:, 0].max() - 25) <= 1e-9 * size
    assert abs(xyz[:, 1].min() + 15) <= 1e-9 * size
