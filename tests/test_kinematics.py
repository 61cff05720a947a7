"""5-axis: the table-table A/C machine's joints reproduce the tool through the documented
forward kinematics (checked with SciPy's rotations), move no more than the tool turns, keep C
still through the vertical; the G-code, read back with gcodeparser, holds the same tool."""

from __future__ import annotations

import math

import numpy as np
import pytest
from gcodeparser import parse_gcode_lines
from scipy.spatial.transform import Rotation
from triangulated import triangulated_cylinder

from meshmap import make_pattern, make_surface, map_pattern
from meshmap.export import WRITERS
from meshmap.export.gcode_5axis import FiveAxisSettings
from meshmap.machine.kinematics import ac_table_forward, ac_table_inverse
from meshmap.machine.poses import PoseSettings, tool_poses
from meshmap.patterns import Polyline

SPHERE = make_surface("sphere", {"R": 38.1})
CENTRE = np.array([3.0, -2.0, -10.0])


def _turn(d_first: np.ndarray, d_second: np.ndarray) -> np.ndarray:
    """Angle between consecutive unit vectors."""
    return np.arctan2(np.linalg.norm(np.cross(d_first, d_second), axis=1),
                      np.einsum("ij,ij->i", d_first, d_second))


def _paths():
    yield "sphere spiral", map_pattern(SPHERE, make_pattern("spiral"), (0, 6 * math.pi),
                                       samples=600)
    tilted = make_surface("ellipsoid", {"a": 30.0, "b": 20.0, "c": 12.0},
                          rotation=Rotation.from_euler("xyz", [0.7, -0.4, 0.2]).as_matrix(),
                          center=[5.0, 1.0, -3.0])
    yield "ellipsoid rose", map_pattern(tilted, make_pattern("rose", {"alpha": 8.0}), None,
                                        samples=500)
    yield "torus raster", map_pattern(
        make_surface("torus", {"c": 30.0, "a": 10.0}),
        make_pattern("raster", {"length": 20.0, "spacing": 3.0, "passes": 5}), None,
        samples=400)
    yield "triangulated cylinder", map_pattern(
        triangulated_cylinder(radius=10.0, length=30.0), make_pattern("spiral",
                                                                      {"alpha": 0.5}),
        (0, 6 * math.pi), samples=300)


PATHS = dict(_paths())
POSES = {"plain": PoseSettings(), "leaning": PoseSettings(standoff=1.5, lead_deg=10.0,
                                                          tilt_deg=-6.0)}


def _check_joint_steps(j, vectors):
    """Joint steps against the turn d of the tool vector between samples (outside the
    singular cone): with A of one sign, |dA| <= d (A is the tool's angle from the vertical)
    and sqrt(sin A1 sin A2) |dC| <= pi/2 d (the sphere's metric: cos d = cos A1 cos A2 +
    sin A1 sin A2 cos dC); C never steps by more than a quarter turn plus A."""
    d = _turn(vectors[:-1], vectors[1:])
    da, dc = np.diff(j.a), np.diff(j.c)
    a1, a2 = j.a[:-1], j.a[1:]
    same = np.sign(a1) * np.sign(a2) > 0
    assert np.all(np.abs(da[same]) <= d[same] + 1e-12)
    weight = np.sqrt(np.sin(a1[same]) * np.sin(a2[same]))
    assert np.all(weight * np.abs(dc[same]) <= 0.5 * math.pi * d[same] + 1e-12)
    assert np.all(np.abs(dc) <= 0.5 * math.pi + np.minimum(np.abs(a1), np.abs(a2)) + 1e-12)
    # where A changes sign the tool passes by the vertical: A moves by at most the turn plus
    # twice the smaller angle from the vertical (triangle inequality)
    cross = ~same
    assert np.all(np.abs(da[cross]) <= d[cross] + 2 * np.minimum(np.abs(a1), np.abs(a2))[cross]
                  + 1e-12)


@pytest.mark.parametrize("pose", list(POSES))
@pytest.mark.parametrize("name", list(PATHS))
def test_joints_reproduce_the_tool_through_the_forward_kinematics(name, pose):
    path = PATHS[name]
    poses = tool_poses(path, POSES[pose])
    tips, vectors = poses.positions, poses.tool_vectors
    j = ac_table_inverse(tips, vectors, CENTRE, along=path.parameter)
    back_tips, back_vectors = ac_table_forward(j.xyz, j.a, j.c, CENTRE)
    scale = 1.0 + np.max(np.abs(tips - CENTRE))
    np.testing.assert_allclose(back_tips, tips, rtol=0, atol=1e-9 * scale)
    np.testing.assert_allclose(back_vectors, vectors, rtol=0, atol=1e-9)
    # independently: the table turned by R_x(A) R_z(C) (SciPy's intrinsic X then Z) points
    # the tool vector up the spindle and carries the tip to the machine position
    table = Rotation.from_euler("XZ", np.column_stack([j.a, j.c]))
    np.testing.assert_allclose(table.apply(vectors), np.tile([0, 0, 1.0], (len(path), 1)),
                               rtol=0, atol=1e-9)
    np.testing.assert_allclose(table.apply(tips - CENTRE) + CENTRE, j.xyz, rtol=0,
                               atol=1e-9 * scale)
    assert np.max(j.deviation) <= 1e-9
    _check_joint_steps(j, vectors)


def test_a_spiral_over_the_top_of_a_sphere_turns_c_with_the_spiral_and_never_spins():
    """The tool starts vertical at the pole (C undetermined): C is held there, then follows
    the spiral round the pole, step for step; A grows with the distance from the pole."""
    path = PATHS["sphere spiral"]
    vectors = path.normals
    j = ac_table_inverse(path.points, vectors, along=path.parameter)
    assert j.singular[0] and j.singular.sum() == 1
    assert j.c[0] == j.c[1]
    # t = (sin A sin C, sin A cos C, cos A): C = 90 deg - the azimuth of the point
    azimuth = np.unwrap(np.arctan2(path.points[1:, 1], path.points[1:, 0]))
    np.testing.assert_allclose(np.diff(j.c[1:]), -np.diff(azimuth), rtol=0, atol=1e-9)
    assert np.ptp(j.c) == pytest.approx(np.ptp(azimuth), abs=1e-9)  # about 3 turns
    assert np.ptp(j.c) > 5.5 * math.pi
    polar = np.arccos(np.clip(path.points[:, 2] / 38.1, -1, 1))
    np.testing.assert_allclose(np.abs(j.a), polar, rtol=0, atol=1e-9)
    assert np.all(j.a >= 0)
    _check_joint_steps(j, vectors)


def _through_the_pole(offset: float, samples: int = 201):
    line = Polyline([[-20.0, offset], [20.0, offset]])
    return map_pattern(SPHERE, line, None, samples=samples)


def test_a_pass_through_the_vertical_keeps_c_and_changes_the_sign_of_a():
    path = _through_the_pole(0.0)
    j = ac_table_inverse(path.points, path.normals, along=path.parameter)
    assert j.singular.sum() == 1  # the pole, exactly sampled
    np.testing.assert_allclose(j.c, j.c[0], rtol=0, atol=1e-12)
    assert j.a[0] < 0 < j.a[-1] or j.a[-1] < 0 < j.a[0]
    # the tool turns on a great circle through the vertical: A moves exactly as much
    d = _turn(path.normals[:-1], path.normals[1:])
    np.testing.assert_allclose(np.abs(np.diff(j.a)), d, rtol=0, atol=1e-9)
    back = ac_table_forward(j.xyz, j.a, j.c)[1]
    np.testing.assert_allclose(back, path.normals, rtol=0, atol=1e-9)


def test_the_singular_cone_smooths_c_near_the_vertical_within_its_angle():
    path = _through_the_pole(0.05)  # passes 0.075 deg from the vertical
    sharp = ac_table_inverse(path.points, path.normals, along=path.parameter)
    smooth = ac_table_inverse(path.points, path.normals, along=path.parameter, singular_deg=1.0)
    # without the cone C must turn half a turn in a few samples (the kinematics demand it)...
    assert np.max(np.abs(np.diff(sharp.c))) > math.radians(30)
    assert np.max(sharp.deviation) <= 1e-9
    # ...with it, C is interpolated through the cone and the tool is off by at most 1 deg
    assert smooth.singular.sum() > 2
    assert np.max(np.abs(np.diff(smooth.c))) < math.radians(5)
    assert np.max(smooth.deviation) <= math.radians(1.0) + 1e-12
    assert np.max(smooth.deviation[~smooth.singular]) <= 1e-9
    back_tips, _ = ac_table_forward(smooth.xyz, smooth.a, smooth.c)
    np.testing.assert_allclose(back_tips, path.points, rtol=0, atol=1e-9 * 40)


def test_c_is_unwrapped_and_the_branch_can_start_negative():
    path = PATHS["sphere spiral"]
    j = ac_table_inverse(path.points, path.normals, along=path.parameter)
    assert np.ptp(j.c) > 4 * math.pi  # three turns round the pole: no wrap to +-180
    neg = ac_table_inverse(path.points, path.normals, along=path.parameter, negative_a=True)
    np.testing.assert_allclose(neg.a, -j.a, atol=1e-12)
    np.testing.assert_allclose(np.cos(neg.c - j.c), -1.0, atol=1e-12)
    np.testing.assert_allclose(ac_table_forward(neg.xyz, neg.a, neg.c)[1], path.normals,
                               atol=1e-9)


def test_a_tool_vertical_throughout_holds_c_at_zero():
    plane = map_pattern(make_surface("plane", {}), make_pattern("rose"), None, samples=50)
    j = ac_table_inverse(plane.points, plane.normals)
    assert j.singular.all() and np.all(j.c == 0) and np.all(np.abs(j.a) < 1e-12)


# --- the G-code, read back with an independent parser -------------------------------------
def _moves(text: str):
    """(command, words) of every move, parsed by gcodeparser."""
    return [(f"{line.command[0]}{line.command[1]}", line.params)
            for line in parse_gcode_lines(text) if line.command[0] == "G"
            and line.command[1] in (0, 1)]


@pytest.mark.parametrize("kinematics", ["ac-table", "tool-vector"])
@pytest.mark.parametrize("name", ["ellipsoid rose", "triangulated cylinder"])
def test_gcode_reads_back_to_the_tool_on_the_surface(name, kinematics):
    path = PATHS[name]
    pose = PoseSettings(standoff=0.5, lead_deg=8.0, tilt_deg=3.0)
    settings = FiveAxisSettings(kinematics=kinematics, rotary_center=tuple(CENTRE), feed=1500.0,
                                retract=4.0, pose=pose)
    text = WRITERS["gcode-5axis"].render(path, settings)
    assert "nan" not in text.lower() and "inf" not in text.lower()
    moves = _moves(text)
    g1 = [w for cmd, w in moves if cmd == "G1"]
    assert len(g1) == len(path) + 1  # every sample, then the last retract
    assert g1[0]["F"] == 1500.0 and all("F" not in w for w in g1[1:])
    samples = g1[:-1]
    poses = tool_poses(path, pose)
    xyz = np.array([[w["X"], w["Y"], w["Z"]] for w in samples])
    if kinematics == "ac-table":
        a = np.radians([w["A"] for w in samples])
        c = np.radians([w["C"] for w in samples])
        tips, vectors = ac_table_forward(xyz, a, c, CENTRE)
        assert np.max(np.abs(np.diff(np.degrees(c)))) < 180
    else:
        tips = xyz
        vectors = np.array([[w["I"], w["J"], w["K"]] for w in samples])
        np.testing.assert_allclose(np.linalg.norm(vectors, axis=1), 1.0, atol=2e-6)
    # the printed numbers have 4 decimals (mm, degrees) and 6 (tool vectors)
    np.testing.assert_allclose(tips, poses.positions, rtol=0, atol=1e-3)
    np.testing.assert_allclose(vectors, poses.tool_vectors, rtol=0, atol=1e-5)
    # on the surface, standoff off it along the normal
    _, dist = path.surface.project(tips - 0.5 * path.normals)
    assert np.max(dist) <= 1e-3
    # the start: rapids to 4 above the first sample along its tool vector
    first_rapid = [w for cmd, w in moves[:3] if cmd == "G0"][-1]
    above = poses.positions[0] + 4.0 * poses.tool_vectors[0]
    if kinematics == "ac-table":
        j0 = ac_table_inverse(above[None], poses.tool_vectors[:1], CENTRE)
        np.testing.assert_allclose([first_rapid[k] for k in "XYZ"], j0.xyz[0], atol=1e-3)
    else:
        np.testing.assert_allclose([first_rapid[k] for k in "XYZ"], above, atol=1e-3)


@pytest.mark.parametrize("kinematics", ["ac-table", "tool-vector"])
def test_gcode_retracts_and_travels_between_pieces(kinematics):
    base = PATHS["sphere spiral"]
    path = base.resampled(base.parameter, breaks=(100, 350, 351))
    settings = FiveAxisSettings(kinematics=kinematics, retract=2.0)
    moves = _moves(WRITERS["gcode-5axis"].render(path, settings))
    kinds = [cmd for cmd, _ in moves]
    start = 2 if kinematics == "ac-table" else 1
    assert kinds[:start] == ["G0"] * start
    body = kinds[start:]
    # samples, and before each piece but the first a retract (G1) and a rapid (G0)
    expected = (["G1"] * 100 + ["G1", "G0"] + ["G1"] * 250 + ["G1", "G0"] + ["G1"]
                + ["G1", "G0"] + ["G1"] * (len(path) - 351) + ["G1"])
    assert body == expected
    poses = tool_poses(path)
    words = [w for _, w in moves[start:]]
    retract = words[100]
    rapid = words[101]
    if kinematics == "ac-table":
        tip, _ = ac_table_forward([[retract[k] for k in "XYZ"]], [math.radians(retract["A"])],
                                    [math.radians(retract["C"])])
        np.testing.assert_allclose(tip[0], poses.positions[99] + 2.0 * poses.tool_vectors[99],
                                   atol=1e-3)
        tip, _ = ac_table_forward([[rapid[k] for k in "XYZ"]], [math.radians(rapid["A"])],
                                    [math.radians(rapid["C"])])
        np.testing.assert_allclose(tip[0], poses.positions[100] + 2.0 * poses.tool_vectors[100],
                                   atol=1e-3)
    else:
        np.testing.assert_allclose([retract[k] for k in "XYZ"],
                                   poses.positions[99] + 2.0 * poses.tool_vectors[99], atol=1e-3)
        np.testing.assert_allclose([rapid[k] for k in "XYZ"],
                                   poses.positions[100] + 2.0 * poses.tool_vectors[100],
                                   atol=1e-3)


def test_the_gcode_header_is_comments_and_says_the_machine():
    text = WRITERS["gcode-5axis"].render(PATHS["torus raster"],
                                         FiveAxisSettings(rotary_center=(1.0, 2.0, 3.0)))
    head = text.split("G21 G90 G94\n")[0].splitlines()
    assert head and all(line.startswith("(") and line.endswith(")")
                        and line.count("(") == 1 and line.count(")") == 1 for line in head)
    assert "X1 Y2 Z3" in text and "ac-table" in text
    assert [line for line in parse_gcode_lines("\n".join(head)) if line.command[0] == "G"] == []
