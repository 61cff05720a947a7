"""3D files: the GLB scene and the PLY of the surface under the path, read back with trimesh
and plyfile; and every picture and 3D file from map, place and spline on the command line."""

from __future__ import annotations

import io
import math
from pathlib import Path

import numpy as np
import plyfile
import pytest
import trimesh
from test_pictures import decode, path_on

from meshmap import make_pattern, make_surface, map_pattern
from meshmap.cli.main import main
from meshmap.export import WRITERS, glb, ply_surface, writer_for
from meshmap.export.layers import SceneSettings, patch
from meshmap.export.png import SIZE

DATA = Path(__file__).resolve().parent.parent / "data"
#: glTF stores float32: positions agree to this fraction of the scene's size.
F32 = 1e-6


@pytest.fixture(scope="module")
def spiral():
    return map_pattern(make_surface("sphere", {"R": 38.1}), make_pattern("spiral"),
                       (0, 6 * math.pi))


def load_glb(data: bytes) -> trimesh.Scene:
    assert data[:4] == b"glTF"
    return trimesh.load(io.BytesIO(data), file_type="glb", process=False)


def distance_to_polyline(points: np.ndarray, line: np.ndarray) -> np.ndarray:
    """Each point's distance to the nearest segment of ``line`` (brute force)."""
    a, b = line[:-1], line[1:]
    d = b - a
    t = np.clip(np.einsum("pij,ij->pi", points[:, None] - a, d) / np.sum(d * d, axis=1), 0, 1)
    foot = a + t[..., None] * d
    return np.min(np.linalg.norm(points[:, None] - foot, axis=2), axis=1)


# ------------------------------------------------------------------------------------ GLB

def test_glb_holds_the_surface_patch_as_it_is(spiral):
    scene = load_glb(glb.render(spiral))
    assert set(scene.geometry) == {"surface", "path"}
    mesh, surface = patch(spiral), scene.geometry["surface"]
    size = spiral.surface.size
    assert surface.vertices.shape == mesh.vertices.shape
    assert surface.faces.shape == mesh.faces.shape
    np.testing.assert_allclose(surface.vertices, mesh.vertices, atol=F32 * size)
    np.testing.assert_allclose(surface.bounds, [mesh.vertices.min(0), mesh.vertices.max(0)],
                               atol=F32 * size)
    np.testing.assert_allclose(surface.vertex_normals, mesh.normals, atol=1e-6)
    # the faces are wound with the sphere's outward normals (an independent normal: the
    # position's direction from the centre)
    centres = surface.vertices[surface.faces].mean(axis=1)
    assert np.all(np.sum(surface.face_normals * centres, axis=1) > 0)


def test_the_root_node_turns_z_up_into_gltf_y_up(spiral):
    scene = load_glb(glb.render(spiral))
    for name in scene.geometry:
        matrix, geometry = scene.graph[name]
        np.testing.assert_allclose(matrix, glb.Z_UP_TO_Y_UP)
        assert geometry == name
    R = glb.Z_UP_TO_Y_UP[:3, :3]
    np.testing.assert_allclose(R @ R.T, np.eye(3)) and np.linalg.det(R) == pytest.approx(1)
    np.testing.assert_allclose(R @ [0, 0, 1], [0, 1, 0])           # meshmap's up is glTF's


def test_the_glb_is_gltf_2_as_the_specification_reads(spiral):
    """Read by hand (the binary header, the JSON chunk), not through trimesh's loader."""
    import json
    import struct

    data = glb.render(spiral)
    magic, version, length = struct.unpack("<4sII", data[:12])
    assert (magic, version, length) == (b"glTF", 2, len(data))
    size, kind = struct.unpack("<I4s", data[12:20])
    assert kind == b"JSON"
    doc = json.loads(data[20:20 + size])
    assert doc["asset"]["version"] == "2.0"
    nodes = doc["nodes"]
    (root,) = [nodes[i] for i in doc["scenes"][doc["scene"]]["nodes"]]
    assert root["name"] == "meshmap"
    assert sorted(nodes[i]["name"] for i in root["children"]) == ["path", "surface"]
    matrix = np.array(root["matrix"]).reshape(4, 4).T          # glTF matrices are by columns
    np.testing.assert_allclose(matrix @ [0, 0, 1, 0], [0, 1, 0, 0])   # z up becomes y up
    np.testing.assert_allclose(matrix @ [0, 1, 0, 0], [0, 0, -1, 0])
    materials = {m["name"]: m for m in doc["materials"]}
    assert materials["surface"]["doubleSided"] is True
    mesh = patch(spiral)
    (surface,) = [m for m in doc["meshes"] if m["name"] == "surface"]
    position = doc["accessors"][surface["primitives"][0]["attributes"]["POSITION"]]
    assert position["count"] == len(mesh.vertices)
    np.testing.assert_allclose(position["min"], mesh.vertices.min(axis=0), atol=F32 * 38.1)
    np.testing.assert_allclose(position["max"], mesh.vertices.max(axis=0), atol=F32 * 38.1)
    assert "NORMAL" in surface["primitives"][0]["attributes"]


def test_the_tube_follows_the_path_at_its_radius(spiral):
    width = 0.8
    scene = load_glb(glb.render(spiral, SceneSettings(tube_width=width)))
    tube = scene.geometry["path"]
    r, k, n = width / 2, glb.TUBE_SIDES, len(spiral)
    assert len(tube.vertices) == n * k + 2                     # the rings and two cap centres
    assert tube.is_watertight and tube.is_winding_consistent and tube.volume > 0
    rings = tube.vertices[: n * k].reshape(n, k, 3)
    tol = F32 * spiral.surface.size
    # the axis is the path: each ring centred on its sample, at the radius all round
    np.testing.assert_allclose(rings.mean(axis=1), spiral.points, atol=tol)
    np.testing.assert_allclose(np.linalg.norm(rings - spiral.points[:, None], axis=2), r,
                               atol=tol)
    # and nothing of the tube strays from the polyline by more than the radius
    gap = distance_to_polyline(tube.vertices, spiral.points)
    assert gap.max() <= r + tol and np.median(gap) > 0.95 * r
    # the volume is a prism's round the polyline, to the joins at the turns
    polygon = 0.5 * k * r * r * math.sin(2 * math.pi / k)
    assert tube.volume == pytest.approx(polygon * spiral.length_3d, rel=0.01)


def test_the_default_tube_is_a_hundredth_of_the_scene(spiral):
    scene = load_glb(glb.render(spiral))
    mesh = patch(spiral)
    box = np.vstack([mesh.vertices, spiral.points])
    diagonal = np.linalg.norm(box.max(0) - box.min(0))
    ring = scene.geometry["path"].vertices[: glb.TUBE_SIDES]
    radius = np.linalg.norm(ring - spiral.points[0], axis=1)
    np.testing.assert_allclose(radius, 0.005 * diagonal, rtol=1e-5)


def test_pieces_are_separate_tubes(spiral):
    two = spiral.resampled(spiral.parameter, breaks=(40, 90))
    tube = load_glb(glb.render(two)).geometry["path"]
    assert tube.body_count == 3
    assert all(body.is_watertight for body in tube.split(only_watertight=False))


def test_way_points_are_spheres_on_the_surface():
    from meshmap import place

    surface = make_surface("sphere", {"R": 38.1})
    spiral = make_pattern("spiral")
    aim = map_pattern(surface, spiral, (0, 6 * math.pi), samples=7).points[[2, 5]]
    aim = aim * 1.01                                              # 0.38 mm off: projected
    placement = place(spiral, surface, waypoints=aim, theta_range=(0, 6 * math.pi),
                      project_waypoints_=True)
    width = 0.5
    scene = load_glb(glb.render(placement.toolpath, SceneSettings(tube_width=width)))
    assert {"waypoint 1", "waypoint 2"} <= set(scene.geometry)
    for i, w in enumerate(placement.waypoints, 1):
        ball = scene.geometry[f"waypoint {i}"]
        centre = ball.vertices.mean(axis=0)
        np.testing.assert_allclose(centre, w["projected"], atol=1e-4)
        np.testing.assert_allclose(np.linalg.norm(centre), 38.1, rtol=1e-6)   # on the sphere
        np.testing.assert_allclose(np.linalg.norm(ball.vertices - centre, axis=1),
                                   1.5 * width / 2, rtol=1e-5)


def test_collisions_are_a_red_tube_over_their_range(spiral):
    t = spiral.parameter
    report = {"ranges": [{"start": float(t[30]), "end": float(t[50]), "kind": "local",
                          "samples": 21}], "violations": 21}
    scene = load_glb(glb.render(spiral.with_report(clearance=report)))
    red = scene.geometry["collisions"]
    assert red.body_count == 1
    colour = red.visual.material.baseColorFactor
    assert colour[0] > 200 and colour[1] < 50 and colour[2] < 50
    rings = red.vertices[: 21 * glb.TUBE_SIDES].reshape(21, glb.TUBE_SIDES, 3)
    np.testing.assert_allclose(rings.mean(axis=1), spiral.points[30:51], atol=1e-4)
    assert "collisions" not in load_glb(glb.render(spiral)).geometry


# ------------------------------------------------------------------------------ PLY surface

def test_the_surface_ply_reads_back_exactly_with_plyfile(spiral):
    data = ply_surface.render(spiral)
    ply = plyfile.PlyData.read(io.BytesIO(data))
    assert ply.text is False and ply.byte_order == "<"
    vertex, face = ply["vertex"], ply["face"]
    assert [p.name for p in vertex.properties] == ["x", "y", "z", "nx", "ny", "nz", "u", "v"]
    mesh = patch(spiral)
    xyz = np.column_stack([vertex["x"], vertex["y"], vertex["z"]])
    normals = np.column_stack([vertex["nx"], vertex["ny"], vertex["nz"]])
    np.testing.assert_array_equal(xyz, mesh.vertices)            # every bit kept
    np.testing.assert_array_equal(normals, mesh.normals)
    np.testing.assert_array_equal(np.column_stack([vertex["u"], vertex["v"]]), mesh.uv)
    faces = np.vstack(face["vertex_indices"])
    assert len(faces) == len(mesh.faces)
    # independent of the chart: the vertices on the sphere, the normals radial, the faces
    # wound with them
    np.testing.assert_allclose(np.linalg.norm(xyz, axis=1), 38.1, rtol=1e-12)
    np.testing.assert_allclose(normals, xyz / 38.1, atol=1e-12)
    a, b, c = (xyz[faces[:, k]] for k in range(3))
    assert np.all(np.sum(np.cross(b - a, c - a) * (a + b + c), axis=1) > 0)
    # and the flat coordinates are the chart's: the surface maps them to the vertices
    np.testing.assert_allclose(spiral.surface.point(mesh.uv), xyz, atol=1e-12 * 38.1)


@pytest.mark.parametrize("kind, params", [("paraboloid", {"a": 1.0}), ("cone", {"a": 1.0})])
def test_faces_are_wound_with_the_normals_where_the_chart_turns_them(kind, params):
    surface = make_surface(kind, params)  # these charts reverse the orientation
    path = map_pattern(surface, make_pattern("spiral", {"alpha": 0.02}), (0, 4 * math.pi))
    ply = plyfile.PlyData.read(io.BytesIO(ply_surface.render(path)))
    xyz = np.column_stack([ply["vertex"][c] for c in "xyz"])
    normals = np.column_stack([ply["vertex"][c] for c in ("nx", "ny", "nz")])
    # the normals are square to the surface: along the implicit function's gradient
    h = 1e-6
    grad = np.column_stack([(surface.implicit(xyz + h * e) - surface.implicit(xyz - h * e))
                            / (2 * h) for e in np.eye(3)])
    grad /= np.linalg.norm(grad, axis=1, keepdims=True)
    np.testing.assert_allclose(np.abs(np.sum(grad * normals, axis=1)), 1.0, atol=1e-6)
    faces = np.vstack(ply["face"]["vertex_indices"])
    a, b, c = (xyz[faces[:, k]] for k in range(3))
    wound = np.cross(b - a, c - a)
    assert np.all(np.sum(wound * normals[faces].sum(axis=1), axis=1) > 0)
    surface_glb = load_glb(glb.render(path)).geometry["surface"]
    assert np.all(np.sum(surface_glb.face_normals * surface_glb.vertex_normals[
        surface_glb.faces].sum(axis=1), axis=1) > 0)


def test_the_surface_ply_reads_back_with_trimesh(spiral):
    data = ply_surface.render(spiral)
    mesh = trimesh.load(io.BytesIO(data), file_type="ply", process=False)
    expected = patch(spiral)
    np.testing.assert_array_equal(mesh.vertices, expected.vertices)
    np.testing.assert_allclose(mesh.vertex_normals, expected.normals, atol=1e-12)
    assert len(mesh.faces) == len(expected.faces) and mesh.is_winding_consistent
    raw = mesh.metadata["_ply_raw"]["vertex"]["data"]
    np.testing.assert_array_equal(np.column_stack([raw["u"], raw["v"]]), expected.uv)


def test_the_patch_follows_its_settings(spiral):
    coarse = plyfile.PlyData.read(io.BytesIO(ply_surface.render(
        spiral, SceneSettings(resolution=10, margin=0.0))))
    uv = np.column_stack([coarse["vertex"]["u"], coarse["vertex"]["v"]])
    assert coarse["vertex"].count <= 11 * 11
    np.testing.assert_allclose(uv.min(axis=0), spiral.uv.min(axis=0), atol=1e-12)


def test_the_surface_of_a_triangulated_surface():
    from triangulated import triangulated_cylinder

    path = path_on(triangulated_cylinder())
    settings = SceneSettings(resolution=20)
    ply = plyfile.PlyData.read(io.BytesIO(ply_surface.render(path, settings)))
    xyz = np.column_stack([ply["vertex"][c] for c in "xyz"])
    np.testing.assert_allclose(path.surface.project(xyz)[0], xyz, atol=1e-9)
    scene = load_glb(glb.render(path, settings))
    assert len(scene.geometry["surface"].vertices) == ply["vertex"].count


def test_dot_surface_dot_ply_is_the_surface_and_dot_ply_the_path():
    assert writer_for("a.surface.ply") is WRITERS["ply_surface"]
    assert writer_for("A.SURFACE.PLY") is WRITERS["ply_surface"]
    assert writer_for("a.ply") is WRITERS["ply"]
    assert writer_for("a.glb") is WRITERS["glb"]


# --------------------------------------------------------------------------- the commands

@pytest.mark.parametrize("command", ["map", "place", "spline"])
def test_every_command_writes_the_pictures_and_3d_files(command, tmp_path, capsys):
    sphere = ["--surface", "sphere", "--param", "R=38.1"]
    argv = {
        "map": ["map", *sphere, "--pattern", "rose", "--pattern-param", "alpha=10"],
        "place": ["place", *sphere, "--pattern", "spiral", "--waypoints",
                  DATA / "waypoints" / "paper-sphere-spiral.csv", "--project-waypoints",
                  "--transform", "similarity", "--starts", "4"],
        "spline": ["spline", DATA / "waypoints" / "paper-sphere-spiral.csv", *sphere,
                   "--project"],
    }[command]
    out = {name: tmp_path / f"out{suffix}" for name, suffix in
           [("png", ".png"), ("glb", ".glb"), ("ply", ".surface.ply")]}
    code = main([str(a) for a in argv] + ["--png", str(out["png"]), "--glb", str(out["glb"]),
                                           "-o", str(out["ply"]), "--patch-resolution", "40",
                                           "--tube-width", "0.4"])
    assert code == 0, capsys.readouterr()
    assert decode(out["png"].read_bytes()).shape == (SIZE[1], SIZE[0], 3)
    scene = load_glb(out["glb"].read_bytes())
    ply = plyfile.PlyData.read(str(out["ply"]))
    assert len(scene.geometry["surface"].vertices) == ply["vertex"].count > 100
    np.testing.assert_allclose(
        np.linalg.norm(np.column_stack([ply["vertex"][c] for c in "xyz"]), axis=1), 38.1,
        rtol=1e-12)
    if command != "map":  # the way points, or the spline's points
        assert "waypoint 1" in scene.geometry
