"""``--poses`` and ``--gcode-5axis`` on the command line: every path command takes them and
their settings, the report says what was done, ``-o FILE.csv`` stays the path's CSV."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from gcodeparser import parse_gcode_lines
from scipy.spatial.transform import Rotation
from triangulated import triangulated_plane

from meshmap import make_pattern, map_pattern
from meshmap.cli.main import main
from meshmap.export import WRITERS, write_toolpath, writer_for
from meshmap.export.gcode_5axis import FiveAxisSettings
from meshmap.machine.kinematics import ac_table_forward
from meshmap.machine.poses import PoseSettings

SPHERE = ["--surface", "sphere", "--param", "R=38.1"]
POINTS = [[38.1 * math.sin(t) * math.cos(2 * t), 38.1 * math.sin(t) * math.sin(2 * t),
           38.1 * math.cos(t)] for t in (0.2, 0.4, 0.6, 0.8)]
SETTINGS = ["--standoff", "0.5", "--lead-angle", "10", "--tilt-angle", "-5",
            "--rotary-center", "0,0,-20", "--tool-feed", "800", "--tool-retract", "3",
            "--singular-angle", "0.5"]


def _commands(tmp_path):
    points = tmp_path / "points.csv"
    points.write_text("x,y,z\n" + "\n".join(",".join(f"{v:.12f}" for v in p) for p in POINTS))
    return {
        "map": ["map", *SPHERE, "--pattern", "spiral", "--samples", "80"],
        "place": ["place", *SPHERE, "--pattern", "spiral", "--waypoints", str(points),
                  "--project-waypoints", "--transform", "similarity", "--samples", "80"],
        "spline": ["spline", str(points), *SPHERE, "--project", "--samples", "80"],
    }


@pytest.mark.parametrize("command", ["map", "place", "spline"])
def test_every_path_command_writes_poses_and_5axis_gcode(command, tmp_path, capsys):
    argv = _commands(tmp_path)[command]
    poses, gcode, report = tmp_path / "t.csv", tmp_path / "t.nc", tmp_path / "r.json"
    code = main([*argv, *SETTINGS, "--poses", str(poses), "--gcode-5axis", str(gcode),
                 "-o", str(report)])
    err = capsys.readouterr().err
    assert code == 0, err
    assert "warning" not in err
    doc = json.loads(report.read_text())
    assert doc["tool_poses"] == {"standoff": 0.5, "lead_deg": 10.0, "tilt_deg": -5.0,
                                 "x_from_neighbours": 0}
    g5 = doc["gcode_5axis"]
    assert g5["kinematics"] == "ac-table" and g5["rotary_center"] == [0.0, 0.0, -20.0]
    assert g5["feed"] == 800.0 and g5["retract"] == 3.0 and g5["singular_angle_deg"] == 0.5
    rows = np.loadtxt(poses, delimiter=",", skiprows=1)
    assert rows.shape == (doc["samples"], 7)
    assert np.all(np.einsum("ij,ij->i", rows[1:, 3:], rows[:-1, 3:]) > 0)
    # the tool vector of each pose (its -z axis) leans 10 deg forward from the normal's plane
    z = Rotation.from_quat(rows[:, 3:]).as_matrix()[:, :, 2]
    radial = rows[:, :3] / np.linalg.norm(rows[:, :3], axis=1, keepdims=True)
    np.testing.assert_allclose(np.degrees(np.arccos(np.einsum("ij,ij->i", -z, radial))),
                               np.degrees(np.arccos(math.cos(math.radians(10))
                                                    * math.cos(math.radians(5)))), atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(rows[:, :3] - 0.5 * radial, axis=1), 38.1,
                               atol=1e-9)
    # the G-code's joints put the tool tip on the same points (4 decimals)
    moves = [line.params for line in parse_gcode_lines(gcode.read_text())
             if line.command == ("G", 1)][:-1]
    assert len(moves) == doc["samples"] and moves[0]["F"] == 800.0
    tips, _ = ac_table_forward([[m["X"], m["Y"], m["Z"]] for m in moves],
                               np.radians([m["A"] for m in moves]),
                               np.radians([m["C"] for m in moves]), [0, 0, -20])
    np.testing.assert_allclose(tips, rows[:, :3], atol=1e-3)
    a = [m["A"] for m in moves]
    assert doc["gcode_5axis"]["A_deg"] == pytest.approx([min(a), max(a)], abs=1e-4)


def test_o_csv_stays_the_path_and_poses_take_json_from_their_ending(tmp_path, capsys):
    argv = _commands(tmp_path)["map"]
    path_csv, poses_json = tmp_path / "path.csv", tmp_path / "poses.JSON"
    assert main([*argv, "-o", str(path_csv), "--poses", str(poses_json)]) == 0
    assert path_csv.read_text().startswith("x,y,z,nx,ny,nz,u,v,theta\n")
    doc = json.loads(poses_json.read_text())
    assert doc["columns"] == ["x", "y", "z", "qx", "qy", "qz", "qw"] and len(doc["poses"]) == 80
    assert writer_for("a.csv") is WRITERS["csv"] and writer_for("a.json") is WRITERS["json"]
    # the 5-axis G-code is --gcode-5axis only: -o does not know its ending
    assert main([*argv, "-o", str(tmp_path / "g.nc")]) == 2
    assert "unknown format" in capsys.readouterr().err


def test_options_without_their_file_warn(tmp_path, capsys):
    argv = _commands(tmp_path)["map"]
    assert main([*argv, "--lead-angle", "5", "--kinematics", "tool-vector"]) == 0
    err = capsys.readouterr().err
    assert "--lead-angle change nothing without --poses or --gcode-5axis" in err
    assert "--kinematics change nothing without --gcode-5axis" in err
    assert main([*argv, "--rotary-center", "1,2,3", "--poses", str(tmp_path / "p.csv")]) == 0
    err = capsys.readouterr().err
    assert "--rotary-center change nothing without --gcode-5axis" in err
    assert "--standoff" not in err


def test_tool_vector_gcode_from_the_command_line(tmp_path, capsys):
    argv = _commands(tmp_path)["map"]
    gcode = tmp_path / "v.ngc"
    assert main([*argv, "--gcode-5axis", str(gcode), "--kinematics", "tool-vector",
                 "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["gcode_5axis"] == {"kinematics": "tool-vector", "feed": 1000.0, "retract": 5.0}
    moves = [line.params for line in parse_gcode_lines(gcode.read_text())
             if line.command == ("G", 1)][:-1]
    ijk = np.array([[m["I"], m["J"], m["K"]] for m in moves])
    xyz = np.array([[m["X"], m["Y"], m["Z"]] for m in moves])
    np.testing.assert_allclose(ijk, xyz / 38.1, atol=1e-5)  # the outward normal


def test_the_piecewise_linear_surface_takes_both_writers(tmp_path):
    plane = triangulated_plane()
    path = map_pattern(plane, make_pattern("rose", {"alpha": 1.5}), None, samples=120)
    pose = PoseSettings(standoff=0.2, lead_deg=20.0)
    written = write_toolpath(path, [(WRITERS["poses"], tmp_path / "p.csv"),
                                    (WRITERS["gcode-5axis"], tmp_path / "g.nc")],
                             options={"poses": pose,
                                      "gcode-5axis": FiveAxisSettings(pose=pose,
                                                                      singular_deg=0.1)})
    assert len(written) == 2
    rows = np.loadtxt(tmp_path / "p.csv", delimiter=",", skiprows=1)
    np.testing.assert_allclose(rows[:, 2], 0.5 + 0.2, atol=1e-12)
    z = Rotation.from_quat(rows[:, 3:]).as_matrix()[:, :, 2]
    # the plane's normal is +z: the tool leans 20 deg from straight down, forward
    np.testing.assert_allclose(z[:, 2], -math.cos(math.radians(20)), atol=1e-12)
    forward = np.einsum("ij,ij->i", -z, path.tangents)
    np.testing.assert_allclose(forward, math.sin(math.radians(20)), atol=1e-9)
    moves = [line.params for line in parse_gcode_lines((tmp_path / "g.nc").read_text())
             if line.command == ("G", 1)][:-1]
    tips, vectors = ac_table_forward([[m["X"], m["Y"], m["Z"]] for m in moves],
                                     np.radians([m["A"] for m in moves]),
                                     np.radians([m["C"] for m in moves]))
    np.testing.assert_allclose(tips, rows[:, :3], atol=1e-3)
    np.testing.assert_allclose(vectors, -z, atol=1e-5)
