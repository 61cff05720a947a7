"""Tool poses: frames along the normals and the travel, lead and tilt, standoff, continuous
quaternions; checked against SciPy's rotations, on smooth and piecewise-linear surfaces."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from triangulated import triangulated_cylinder

from meshmap import make_pattern, make_surface, map_pattern
from meshmap.errors import ParameterError
from meshmap.export import WRITERS
from meshmap.machine.poses import PoseSettings, frame_quaternions, tool_frames, tool_poses


def _paths():
    """Paths on a sphere, a torus turned in space, a saddle and a triangulated cylinder."""
    yield "sphere spiral", map_pattern(make_surface("sphere", {"R": 38.1}),
                                       make_pattern("spiral"), (0, 6 * math.pi), samples=400)
    torus = make_surface("torus", {"c": 3.0, "a": 1.0})
    yield "torus rose", map_pattern(torus, make_pattern("rose", {"alpha": 0.8}), None,
                                    samples=300)
    yield "saddle raster", map_pattern(
        make_surface("hyperbolic-paraboloid", {"a": 1.0, "b": 1.5}),
        make_pattern("raster", {"length": 1.5, "spacing": 0.3, "passes": 4}), None,
        samples=200)
    yield "triangulated cylinder", map_pattern(
        triangulated_cylinder(), make_pattern("spiral", {"alpha": 0.05}), (0, 6 * math.pi),
        samples=250)


PATHS = dict(_paths())


@pytest.mark.parametrize("name", list(PATHS))
def test_frames_follow_the_inward_normal_and_the_travel(name):
    path = PATHS[name]
    poses = tool_poses(path)
    np.testing.assert_allclose(poses.axes, -path.normals, rtol=0, atol=1e-9)
    # the x-axis is the unit tangent, projected normal to the axis (the tangents of a path on
    # the surface are already tangent to it)
    t = path.tangents - np.einsum("ij,ij->i", path.tangents, path.normals)[:, None] * path.normals
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    np.testing.assert_allclose(poses.frames[:, :, 0], t, rtol=0, atol=1e-9)
    np.testing.assert_allclose(poses.frames[:, :, 0], path.tangents, rtol=0, atol=1e-9)
    np.testing.assert_allclose(poses.frames[:, :, 1], np.cross(poses.axes, t), rtol=0,
                               atol=1e-9)
    np.testing.assert_allclose(poses.positions, path.points, rtol=0, atol=0)
    assert not poses.borrowed.any()


@pytest.mark.parametrize("name", list(PATHS))
def test_quaternions_are_unit_continuous_and_give_the_frames_back(name):
    path = PATHS[name]
    poses = tool_poses(path, PoseSettings(lead_deg=12.0, tilt_deg=-7.0))
    q = poses.quaternions
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, rtol=0, atol=1e-12)
    assert np.all(np.einsum("ij,ij->i", q[1:], q[:-1]) > 0)
    assert q[0, 3] >= 0
    # SciPy reads (x, y, z, w) and gives the matrices back
    np.testing.assert_allclose(Rotation.from_quat(q).as_matrix(), poses.frames, rtol=0,
                               atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(poses.frames), 1.0, rtol=0, atol=1e-12)


def test_quaternions_agree_with_scipy_up_to_sign_for_random_rotations():
    rng = np.random.default_rng(3)
    rotations = Rotation.random(5000, random_state=rng)
    mine = frame_quaternions(rotations.as_matrix())
    theirs = rotations.as_quat()
    dots = np.abs(np.einsum("ij,ij->i", mine, theirs))
    np.testing.assert_allclose(dots, 1.0, rtol=0, atol=1e-12)
    # the half turns, where w is 0 and Shepperd's choice of the largest term matters
    half = Rotation.from_rotvec(np.pi * np.eye(3))
    np.testing.assert_allclose(Rotation.from_quat(frame_quaternions(half.as_matrix()))
                               .as_matrix(), half.as_matrix(), atol=1e-12)


def test_a_sign_flip_is_undone():
    """Rotations about a half turn, whose quaternions with w >= 0 change sign, come out with
    positive dot products."""
    angles = np.linspace(-0.2, 0.2, 41) + math.pi  # about a half turn: w changes sign
    rotations = Rotation.from_rotvec(angles[:, None] * np.array([0.0, 0.0, 1.0]))
    raw = rotations.as_quat()
    raw *= np.where(raw[:, 3] < 0, -1.0, 1.0)[:, None]  # each with w >= 0: the signs flip
    assert np.any(np.einsum("ij,ij->i", raw[1:], raw[:-1]) < 0)
    q = frame_quaternions(rotations.as_matrix())
    assert np.all(np.einsum("ij,ij->i", q[1:], q[:-1]) > 0)


@pytest.mark.parametrize("lead, tilt", [(15.0, 0.0), (0.0, -20.0), (30.0, 45.0), (-10.0, 5.0)])
def test_lead_and_tilt_turn_the_frame_about_its_own_axes(lead, tilt):
    path = PATHS["torus rose"]
    plain = tool_poses(path).frames
    poses = tool_poses(path, PoseSettings(standoff=0.25, lead_deg=lead, tilt_deg=tilt))
    # SciPy's intrinsic rotations: about y by -lead, then about the new x by tilt
    turn = Rotation.from_euler("YX", [-math.radians(lead), math.radians(tilt)]).as_matrix()
    np.testing.assert_allclose(poses.frames, plain @ turn, rtol=0, atol=1e-12)
    # the tool vector (tip to holder) from the documented formula
    lam, tau = math.radians(lead), math.radians(tilt)
    x, y, n = plain[:, :, 0], plain[:, :, 1], path.normals
    a = math.sin(lam) * math.cos(tau) * x + math.sin(tau) * y + math.cos(lam) * math.cos(tau) * n
    np.testing.assert_allclose(poses.tool_vectors, a, rtol=0, atol=1e-12)
    # positive lead leans the holder forward (along the travel), positive tilt to the right
    travel = np.einsum("ij,ij->i", poses.tool_vectors, path.tangents)
    right = np.einsum("ij,ij->i", poses.tool_vectors, y)
    assert np.all(np.sign(travel) == np.sign(lead)) or lead == 0
    assert np.all(np.sign(right) == np.sign(tilt)) or tilt == 0
    np.testing.assert_allclose(np.degrees(np.arcsin(np.clip(right, -1, 1))), tilt, atol=1e-9)
    # the tip stays where the standoff puts it
    np.testing.assert_allclose(poses.positions, path.points + 0.25 * path.normals, atol=1e-12)


def test_tangents_that_vanish_or_lie_along_the_normal_borrow_a_neighbour():
    rng = np.random.default_rng(7)
    n = 12
    normals = np.tile([0.0, 0.0, 1.0], (n, 1)) + 0.05 * rng.normal(size=(n, 3))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    tangents = np.cross(normals, [0.0, 1.0, 0.0])
    tangents[[0, 1, 5, 6]] = 0.0  # a path at rest
    tangents[9] = 3.0 * normals[9]  # along the normal
    frames, borrowed = tool_frames(normals, tangents)
    assert borrowed.tolist() == [i in (0, 1, 5, 6, 9) for i in range(n)]
    np.testing.assert_allclose(np.einsum("nki,nkj->nij", frames, frames),
                               np.broadcast_to(np.eye(3), (n, 3, 3)), atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(frames), 1.0, atol=1e-12)
    np.testing.assert_allclose(frames[:, :, 2], -normals, atol=1e-15)

    def along(i, j):  # x at i is x at j, projected normal to the axis at i
        x = frames[j, :, 0] - frames[j, :, 0] @ normals[i] * normals[i]
        np.testing.assert_allclose(frames[i, :, 0], x / np.linalg.norm(x), atol=1e-12)

    along(0, 2), along(1, 2), along(5, 4), along(6, 4), along(9, 8)
    # no tangent at all: some perpendicular, still a proper frame
    frames, borrowed = tool_frames(normals, np.zeros_like(normals))
    assert borrowed.all()
    np.testing.assert_allclose(np.linalg.det(frames), 1.0, atol=1e-12)


def test_quaternions_stay_continuous_across_the_pieces_of_a_path():
    path = PATHS["sphere spiral"]
    rng = np.random.default_rng(11)
    breaks = tuple(sorted(rng.choice(np.arange(1, len(path)), 25, replace=False).tolist()))
    pieces = path.resampled(path.parameter, breaks=breaks)
    # the pieces run in turn forwards and backwards: a new piece may start anywhere
    order = np.concatenate([np.arange(len(path))[s][::(-1) ** k]
                            for k, s in enumerate(pieces.pieces)])
    jumbled = dataclasses.replace(pieces, points=path.points[order], normals=path.normals[order],
                                  tangents=path.tangents[order])
    for p in (pieces, jumbled):
        q = tool_poses(p).quaternions
        assert np.all(np.einsum("ij,ij->i", q[1:], q[:-1]) > 0)
    csv = WRITERS["poses"].render(pieces, None, "poses.csv").splitlines()
    assert csv[0] == "x,y,z,qx,qy,qz,qw,piece"
    assert [int(row.rsplit(",", 1)[1]) for row in csv[1:]] == np.repeat(
        np.arange(len(breaks) + 1), np.diff([0, *breaks, len(path)])).tolist()


def test_the_poses_file_reads_back_as_csv_and_as_json(tmp_path):
    path = PATHS["saddle raster"]
    settings = PoseSettings(standoff=-0.1, lead_deg=5.0)
    expected = tool_poses(path, settings)
    csv = np.loadtxt(WRITERS["poses"].render(path, settings, "p.CSV").splitlines(),
                     delimiter=",", skiprows=1)
    doc = json.loads(WRITERS["poses"].render(path, settings, tmp_path / "p.json"))
    assert doc["columns"] == ["x", "y", "z", "qx", "qy", "qz", "qw"]
    assert doc["standoff"] == -0.1 and doc["lead_deg"] == 5.0 and doc["breaks"] == []
    for rows in (csv, np.array(doc["poses"])):
        assert rows.shape == (len(path), 7)
        np.testing.assert_array_equal(rows[:, :3], expected.positions)  # full precision
        np.testing.assert_allclose(Rotation.from_quat(rows[:, 3:]).as_matrix(), expected.frames,
                                   atol=1e-12)


@pytest.mark.parametrize("kwargs, match", [
    ({"lead_deg": 90.0}, "--lead-angle"), ({"tilt_deg": -90.0}, "--tilt-angle"),
    ({"standoff": math.nan}, "--standoff"), ({"lead_deg": math.inf}, "--lead-angle"),
])
def test_settings_refuse_bad_values(kwargs, match):
    with pytest.raises(ParameterError, match=match):
        PoseSettings(**kwargs)
