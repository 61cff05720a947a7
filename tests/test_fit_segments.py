"""``meshmap fit --segments``: the smooth regions of CAD meshes and clouds, each fitted.

The CAD models are the trimesh project's (tests/data/cad, MIT licence, README there). Their
designed radii are drawing values: 7/32 in = 0.21875 in, 0.133 in, and in mm 0.133 x 25.4 =
3.3782 and 7/32 x 25.4 = 5.55625; ``featuretype.STL``'s third hole, 0.194718 in, is the value
its own vertex rings give to six digits (a least-squares circle: 0.19471799); ``cylinder.stl``
has r = 1 with exact vertices. Every radius is checked to 1e-6 relative.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import trimesh

from meshmap.cli.main import main
from meshmap.fitting.segments import mesh_regions, segment_cloud, segment_mesh
from meshmap.mesh.io import read_mesh
from meshmap.surface_io import load_surface

CAD = Path(__file__).resolve().parent / "data" / "cad"
REL = 1e-6


@pytest.fixture(scope="module")
def featuretype():
    mesh = read_mesh(CAD / "featuretype.STL")
    return mesh, segment_mesh(mesh.vertices, mesh.faces)


@pytest.fixture(scope="module")
def plate():
    mesh = read_mesh(CAD / "plate_holes.STL")
    return mesh, segment_mesh(mesh.vertices, mesh.faces)


def _cylinders(found) -> list:
    return [s for s in found.segments if s.fit is not None and s.fit.type == "cylinder"]


def _matching(found, centre, radius, tol: float = 1e-3):
    """The cylinder segments whose axis passes within ``tol`` of ``centre`` with a radius
    within 1 % of ``radius``."""
    out = []
    for s in _cylinders(found):
        c, axis = s.fit.surface.center, s.fit.surface.rotation[:, 2]
        off = np.asarray(centre) - c
        if np.linalg.norm(off - (off @ axis) * axis) < tol \
                and abs(s.fit.params["a"] / radius - 1) < 0.01:
            out.append(s)
    return out


# featuretype.STL (inches): 8 counterbored holes along y = +-1 (bore 0.21875 over 0.133), one
# cross hole along y; x and z of the axes read off the drawing's layout
_FT_X = (-2.247, -1.122, 0.003, 1.128)
FT_HOLES = ([((x, y, 0.875), 0.21875) for x in _FT_X for y in (-1.0, 1.0)]
            + [((x, y, 0.375), 0.133) for x in _FT_X for y in (-1.0, 1.0)]
            + [((-0.5595, 0.0, 0.5), 0.194718)])


@pytest.mark.parametrize("centre, radius", FT_HOLES)
def test_featuretype_hole_radius(featuretype, centre, radius):
    _, found = featuretype
    got = _matching(found, centre, radius)
    assert len(got) == 1, [s.as_dict() for s in _cylinders(found)]
    seg = got[0]
    assert seg.fit.family == "circular cylinder"
    assert seg.fitted_on == "vertices"
    assert abs(seg.fit.params["a"] / radius - 1) < REL, seg.fit.params


def test_featuretype_has_exactly_its_holes(featuretype):
    """Every cylinder segment of r under 0.25 is one of the 17 designed holes."""
    _, found = featuretype
    small = [s for s in _cylinders(found) if s.fit.params["a"] < 0.25]
    assert len(small) == len(FT_HOLES)


# plate_holes.STL (mm): 4 counterbored/countersunk holes near the corners and one stepped hole
# at the middle (3.3782 below, 5.55625 above)
PLATE_HOLES = [((39.8982, 47.7742, 4.59), 3.3782), ((163.3018, 47.7742, 4.59), 3.3782),
               ((39.8982, 257.0258, 4.59), 3.3782),
               pytest.param((163.3018, 257.0258, 4.59), 3.3782, marks=pytest.mark.xfail(
                   strict=True, reason="float32 vertices: at y = 257 mm float32's spacing is"
                   " 3.05e-5 mm, 9e-6 of r, and the hole has 24 distinct vertex positions;"
                   " its least-squares radius is 3.3781958 (-1.25e-6 relative)")),
               ((101.6, 154.4807, 3.175), 3.3782), ((101.6, 154.4807, 9.525), 5.55625)]


@pytest.mark.parametrize("centre, radius", PLATE_HOLES)
def test_plate_hole_radius(plate, centre, radius):
    _, found = plate
    got = _matching(found, centre, radius)
    assert len(got) == 1
    assert got[0].fitted_on == "vertices"
    assert abs(got[0].fit.params["a"] / radius - 1) < REL, got[0].fit.params


def test_plate_countersinks_are_cones(plate):
    _, found = plate
    cones = [s for s in found.segments if s.fit is not None and s.fit.type == "cone"]
    assert len(cones) == 4
    assert all(abs(s.fit.surface.rotation[2, 2]) > 1 - 1e-9 for s in cones)


def test_cylinder_stl_exact():
    """64 facets of r = 1, h = 8: the wall and two caps, areas known in closed form."""
    mesh = read_mesh(CAD / "cylinder.stl")
    found = segment_mesh(mesh.vertices, mesh.faces)
    assert len(found.segments) == 3
    wall, *caps = found.segments
    assert wall.fit.family == "circular cylinder"
    assert abs(wall.fit.params["a"] - 1) < REL
    # the file's float32 coordinates carry 6e-8 relative: the areas to 1e-7
    assert wall.area == pytest.approx(64 * 2 * math.sin(math.pi / 64) * 8, rel=1e-7)
    for cap in caps:
        assert cap.fit.family == "plane"
        assert cap.area == pytest.approx(32 * math.sin(2 * math.pi / 64), rel=1e-7)


def _trimesh_regions(path: Path, angle: float) -> np.ndarray:
    """Region areas by trimesh alone: its vertex merging, face adjacency, dihedral angles and
    connected components, largest first."""
    loaded = trimesh.load(path, process=True)  # merges vertices to 8 digits
    # normals from the triangles (the file's own facet normals, which trimesh keeps, are the
    # exporter's and not always the triangles')
    tm = trimesh.Trimesh(loaded.vertices, loaded.faces, process=False)
    adj = tm.face_adjacency[tm.face_adjacency_angles < math.radians(angle)]
    groups = trimesh.graph.connected_components(adj, nodes=np.arange(len(tm.faces)),
                                                min_len=1, engine="scipy")
    return np.sort([tm.area_faces[g].sum() for g in groups])[::-1]


@pytest.mark.parametrize("name", ["featuretype.STL", "plate_holes.STL", "cylinder.stl"])
@pytest.mark.parametrize("angle", [10.0, 30.0])
def test_regions_match_trimesh(name, angle):
    mesh = read_mesh(CAD / name)
    labels = mesh_regions(mesh.vertices, mesh.faces, angle)
    area = trimesh.Trimesh(mesh.vertices, mesh.faces, process=False).area_faces
    ours = np.bincount(labels, area)
    theirs = _trimesh_regions(CAD / name, angle)
    assert len(ours) == len(theirs)
    assert np.all(np.diff(ours) <= 0)  # largest first
    np.testing.assert_allclose(ours, theirs, rtol=1e-9)


def test_angle_splits_coarse_cylinder():
    """The 64-facet wall (5.6 degrees between facets) is one region above 5.6 degrees and 64
    below it."""
    mesh = read_mesh(CAD / "cylinder.stl")
    assert mesh_regions(mesh.vertices, mesh.faces, 6.0).max() + 1 == 3
    assert mesh_regions(mesh.vertices, mesh.faces, 5.0).max() + 1 == 64 + 2


# --- the command ------------------------------------------------------------------------
def _run(argv, capsys) -> str:
    assert main(argv) == 0
    return capsys.readouterr().out


def test_cli_near_picks_the_hole_and_writes_it(tmp_path, capsys):
    """A point on the wall of the corner hole r = 3.3782 at (39.8982, 47.7742), between its
    rings (z = 0 and 9.1791)."""
    out = tmp_path / "s.json"
    report = json.loads(_run(["fit", str(CAD / "plate_holes.STL"), "--segments", "--near",
                              f"{39.8982 + 3.3782},47.7742,2", "-o", str(out), "--json"],
                             capsys))
    seg = report["segments"][report["near"]["segment"]]
    assert seg["family"] == "circular cylinder"
    assert abs(seg["params"]["a"] / 3.3782 - 1) < REL
    assert np.hypot(seg["center"][0] - 39.8982, seg["center"][1] - 47.7742) < 1e-3
    assert report["near"]["distance"] < 1e-3
    surface = load_surface(out)
    assert surface.shape.name == "cylinder"
    assert abs(surface.shape.params["a"] / 3.3782 - 1) < REL
    assert json.loads(out.read_text())["segment"]["index"] == seg["index"]


def test_cli_near_plate_hole(tmp_path, capsys):
    out = tmp_path / "s.json"
    text = _run(["fit", str(CAD / "plate_holes.STL"), "--segments", "--near",
                 f"{101.6 + 5.55625},154.4807,11", "-o", str(out)], capsys)
    assert "near" in text and f"wrote       {out}" in text
    assert abs(load_surface(out).shape.params["a"] / 5.55625 - 1) < REL


def test_cli_table_lists_every_segment(capsys):
    report = json.loads(_run(["fit", str(CAD / "cylinder.stl"), "--segments", "--json"],
                             capsys))
    assert [s["index"] for s in report["segments"]] == [0, 1, 2]
    assert report["faces"] == 416
    text = _run(["fit", str(CAD / "cylinder.stl"), "--segments"], capsys)
    assert "3 segments" in text and "circular cylinder" in text and "a = 0.99999" in text


# --- clouds -----------------------------------------------------------------------------
def _cylinder_on_floor(n: int, noise: float, seed: int = 3):
    """Half a cylinder (r = 10, axis z, 0 <= z <= 20) standing on a floor (z = 0, the square
    of side 30 outside the cylinder): points and which surface each is on."""
    rng = np.random.default_rng(seed)
    t = rng.uniform(-np.pi / 2, np.pi / 2, n)
    wall = np.c_[10 * np.cos(t), 10 * np.sin(t), rng.uniform(0, 20, n)]
    xy = rng.uniform(-15, 15, (3 * n, 2))
    floor = np.c_[xy[np.hypot(*xy.T) > 10][:n], np.zeros(n)]
    pts = np.vstack([wall, floor]) + rng.normal(0, noise, (2 * n, 3))
    return pts, np.r_[np.zeros(n, int), np.ones(n, int)]


@pytest.mark.parametrize("noise", [0.0, 0.01])
def test_cloud_cylinder_and_plane(noise):
    pts, truth = _cylinder_on_floor(8000, noise)
    found = segment_cloud(pts)
    fitted = [s for s in found.segments if s.fit is not None]
    assert len(fitted) == 2
    kinds = {s.fit.type: s for s in fitted}
    assert set(kinds) == {"cylinder", "plane"}
    assert kinds["cylinder"].fit.params["a"] == pytest.approx(10, rel=1e-3 + noise)
    for kind, which in (("cylinder", 0), ("plane", 1)):
        mine = set(kinds[kind].points.tolist())
        true = set(np.flatnonzero(truth == which).tolist())
        assert len(mine & true) >= 0.97 * len(true)
        assert len(mine - true) <= 0.01 * len(true)


def test_cli_cloud_near(tmp_path, capsys):
    pts, _ = _cylinder_on_floor(4000, 0.0)
    scan = tmp_path / "scene.xyz"
    np.savetxt(scan, pts)
    out = tmp_path / "s.json"
    report = json.loads(_run(["fit", str(scan), "--segments", "--near", "10,0,10", "-o",
                              str(out), "--json"], capsys))
    assert report["kind"] == "cloud" and len(report["segments"]) >= 2
    assert "nearest_point" in report["near"]
    surface = load_surface(out)
    assert surface.shape.name == "cylinder"
    assert surface.shape.params["a"] == pytest.approx(10, rel=1e-6)


def _three_surfaces(n: int, noise: float, seed: int = 0):
    """A floor (z = 0), half a cylinder standing on it (r = 10) and a sphere cap (R = 8,
    centre 4 below the floor: it meets the floor at 60 degrees); which surface each point is
    on (0 wall, 1 cap, 2 floor)."""
    rng = np.random.default_rng(seed)
    m = n // 3
    t = rng.uniform(-np.pi / 2, np.pi / 2, m)
    wall = np.c_[10 * np.cos(t), 10 * np.sin(t), rng.uniform(0, 20, m)]
    v = rng.normal(size=(5 * m, 3))  # a quarter of the sphere is above the floor
    cap = np.array([-20.0, 0, -4]) + 8 * v / np.linalg.norm(v, axis=1)[:, None]
    cap = cap[cap[:, 2] > 0][:m]
    xy = rng.uniform([-35, -15], [15, 15], (4 * m, 2))
    keep = (np.hypot(*xy.T) > 10) & (np.hypot(xy[:, 0] + 20, xy[:, 1]) > math.sqrt(48))
    floor = np.c_[xy[keep][:m], np.zeros(m)]
    pts = np.vstack([wall, cap, floor]) + rng.normal(0, noise, (3 * m, 3))
    return pts, np.repeat([0, 1, 2], m)


@pytest.mark.parametrize("noise", [0.0, 0.01])
def test_cloud_three_surfaces(noise):
    pts, truth = _three_surfaces(30000, noise)
    found = segment_cloud(pts)
    fitted = [s for s in found.segments if s.fit is not None]
    assert sorted(s.fit.type for s in fitted) == ["cylinder", "plane", "sphere"]
    for kind, which in (("cylinder", 0), ("sphere", 1), ("plane", 2)):
        seg = next(s for s in fitted if s.fit.type == kind)
        mine = set(seg.points.tolist())
        true = set(np.flatnonzero(truth == which).tolist())
        assert len(mine & true) >= 0.97 * len(true)
        assert len(mine - true) <= 0.01 * len(true)
    sphere = next(s for s in fitted if s.fit.type == "sphere")
    assert sphere.fit.params["R"] == pytest.approx(8, rel=1e-3 + noise)
