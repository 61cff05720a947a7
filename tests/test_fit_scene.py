"""Scene clean-up before a fit (``meshmap.fitting.scene``, ``meshmap fit --remove-planes``,
``--crop``, ``--near`` with ``--radius``, ``--cluster``) and the suggestions of the report.

The part on its table is :func:`meshmap.fitting.synthetic.part_on_table`: a sphere cap of
radius 40 (noise 0.08 per coordinate), the table 60 % of the points, a clamp pressing into the
part, three stray clusters and 1 % uniform outliers, in a random pose. The part's radius and
centre must be recovered to five standard errors of a least-squares sphere fit of 20,000 of
its points (the final pass of the fit uses at most 30,000 points, about 78 % of them the
part's once the table is gone), computed independently from the true normals:
``sigma^2 (J^T J)^-1`` with ``J = [n_i, 1]``.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial import cKDTree

from meshmap.cli.main import main
from meshmap.errors import ParameterError
from meshmap.fitting import fit, sample_cloud, scene
from meshmap.fitting.synthetic import CLAMP, OUTLIER, PART, STRAY, TABLE, part_on_table

SCANS = Path(__file__).resolve().parent.parent / "data" / "scans"
N = 120_000


@pytest.fixture(scope="module")
def table_scene():
    return part_on_table(N, rotation="random", center=(10.0, -5.0, 3.0), seed=1)


def standard_errors(s, m: int = 20_000) -> np.ndarray:
    """Standard errors of (centre x, y, z, R) of a least-squares sphere fit of ``m`` of the
    part's points, from the true normals."""
    p = s.part.points[np.random.default_rng(0).choice(len(s.part.points), m, replace=False)]
    d = p - s.part.center
    J = np.column_stack([d / np.linalg.norm(d, axis=1, keepdims=True), np.ones(len(p))])
    return s.part.sigma * np.sqrt(np.diag(np.linalg.inv(J.T @ J)))


def check_part(s, family, radius, center):
    se = standard_errors(s)
    assert family == "sphere"
    assert abs(radius - s.part.params["R"]) <= 5 * se[3]
    assert np.all(np.abs(np.asarray(center) - s.part.center) <= 5 * se[:3])


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture(scope="module")
def scene_file(table_scene, tmp_path_factory):
    path = tmp_path_factory.mktemp("scene") / "scene.xyz"
    np.savetxt(path, table_scene.points, fmt="%.6f")
    return path


# --- the part on its table ---------------------------------------------------------------
def test_remove_planes_finds_the_table_and_keeps_the_part(table_scene):
    s = table_scene
    step = scene.remove_planes(s.points, seed=0)
    r = step.report
    assert len(r["planes"]) == 1  # the clamp's faces and slices of the cap are not dominant
    plane = r["planes"][0]
    normal = np.asarray(plane["normal"])
    assert abs(np.linalg.norm(normal) - 1) < 1e-12
    assert normal @ s.table_normal > np.cos(1e-3)  # towards the part
    # the points within the threshold of the true table plane, counted independently
    on_true = np.abs(s.points @ s.table_normal - s.table_offset) <= r["threshold"]
    assert abs(r["removed"] - np.count_nonzero(on_true)) <= 1e-3 * N
    assert r["removed"] == np.count_nonzero(~step.keep) == plane["removed"]
    table = s.label == TABLE
    # 3.5 standard deviations: 4.7e-4 of a Gaussian's points are beyond
    assert np.count_nonzero(~step.keep & table) >= (1 - 2e-3) * np.count_nonzero(table)
    part = s.label == PART
    assert np.count_nonzero(~step.keep & part) <= 0.02 * np.count_nonzero(part)
    # the threshold comes from the noise (0.08 per coordinate)
    assert 3.5 * 0.08 * 0.9 < r["threshold"] < 3.5 * 0.08 * 1.2
    assert r["rejected"]["share"] < scene.MIN_SHARE
    json.dumps(r)


def test_the_part_fits_after_remove_planes(table_scene):
    s = table_scene
    step = scene.remove_planes(s.points, seed=0)
    result = fit(s.points[step.keep])
    check_part(s, result.family, result.params["R"], result.surface.center)


def test_cli_remove_planes_fits_the_part(table_scene, scene_file, capsys):
    code, out, err = run(capsys, "fit", scene_file, "--remove-planes", "--json")
    assert code == 0, err
    doc = json.loads(out)
    check_part(table_scene, doc["family"], doc["surface"]["params"]["R"],
               doc["surface"]["center"])
    assert [st["name"] for st in doc["scene"]] == ["remove_planes"]
    assert doc["points"] == doc["scene"][0]["kept"] == N - doc["scene"][0]["removed"]
    code, out, err = run(capsys, "fit", scene_file, "--remove-planes")
    assert code == 0, err
    line = next(x for x in out.splitlines() if x.strip().startswith("planes"))
    assert f"removed {doc['scene'][0]['removed']:,} of {N:,} points" in line
    assert "plane normal" in line


def test_without_remove_planes_the_report_suggests_it(scene_file, capsys):
    code, out, err = run(capsys, "fit", scene_file, "--json")
    assert code == 0, err
    doc = json.loads(out)
    assert doc["inliers"] < scene.SUGGEST_BELOW * doc["points"]
    options = [s["option"] for s in doc["suggest"]]
    assert options[0] == "--remove-planes"
    assert "60." in doc["suggest"][0]["why"]  # the table's share of the points
    assert any(o.startswith("--cluster") for o in options)
    code, out, err = run(capsys, "fit", scene_file)
    assert code == 0, err
    assert "  suggest     --remove-planes: a plane holds" in out


def test_cluster_removes_the_strays_and_the_cli_order(table_scene, scene_file, capsys):
    s = table_scene
    planes = scene.remove_planes(s.points, seed=0)
    q, lab = s.points[planes.keep], s.label[planes.keep]
    step = scene.clusters(q)
    assert np.all(~step.keep[lab >= STRAY])  # every stray cluster point
    assert np.all(step.keep[lab == PART])  # no point of the part
    assert step.report["count"] >= 4 and step.report["kept_by"] == "largest"
    code, out, err = run(capsys, "fit", scene_file, "--remove-planes", "--cluster", "--json")
    assert code == 0, err
    doc = json.loads(out)
    assert [st["name"] for st in doc["scene"]] == ["remove_planes", "cluster"]
    assert doc["scene"][1]["points"] == doc["scene"][0]["kept"]
    assert doc["scene"][1]["removed"] == np.count_nonzero(~step.keep)
    check_part(s, doc["family"], doc["surface"]["params"]["R"], doc["surface"]["center"])
    assert doc["suggest"] == []  # the clamp alone is left: the fit keeps most points


def test_a_curved_part_alone_loses_no_plane():
    cloud = sample_cloud("sphere", {"R": 40.0}, 50_000, coverage=60, noise=0.002, seed=3)
    step = scene.remove_planes(cloud.points)
    assert step.report["planes"] == [] and step.report["removed"] == 0
    # a shallow cap: a plane within the threshold holds it all, yet it is curved
    shallow = sample_cloud("sphere", {"R": 400.0}, 50_000, coverage=4, noise=0.0002, seed=3)
    step = scene.remove_planes(shallow.points, threshold=0.5)
    assert step.report["planes"] == [] and "curved" in step.report["rejected"]["why"]


def test_remove_planes_is_deterministic_and_subsampled(table_scene):
    a = scene.remove_planes(table_scene.points, seed=4, sample=20_000)
    b = scene.remove_planes(table_scene.points, seed=4, sample=20_000)
    assert a.report == b.report and np.array_equal(a.keep, b.keep)
    assert a.report["sample"] == 20_000
    table = table_scene.label == TABLE
    assert np.count_nonzero(~a.keep & table) >= (1 - 2e-3) * np.count_nonzero(table)


def test_the_cylinder_scene(capsys, tmp_path):
    s = part_on_table(100_000, part="cylinder", rotation="random", seed=2)
    step = scene.remove_planes(s.points)
    q = s.points[step.keep]
    result = fit(q)
    assert result.family == "circular cylinder"
    assert result.params["a"] == pytest.approx(40.0, abs=0.05)  # noise 0.08, 60,000 points
    axis = result.surface.rotation[:, 2]
    assert abs(axis @ s.part.axis) > np.cos(np.radians(0.2))
    assert np.count_nonzero(s.label == CLAMP) > 0 and np.count_nonzero(s.label == OUTLIER) > 0


# --- crop, ball, clusters: the points removed, counted independently -----------------------
LATTICE = np.stack(np.meshgrid(*[np.arange(10.0)] * 3, indexing="ij"), axis=-1).reshape(-1, 3)


def test_crop_removes_the_points_outside_its_box():
    step = scene.crop(LATTICE, [2.5, -1.0, 0.0], [5.5, 9.0, 3.5])
    assert step.report["kept"] == 3 * 10 * 4  # x in 3..5, every y, z in 0..3
    assert step.report["removed"] == 1000 - 120
    with pytest.raises(ParameterError, match="empty"):
        scene.crop(LATTICE, [0, 0, 0], [1, 0, 1])


def test_near_removes_the_points_outside_its_ball():
    center, radius = np.array([4.2, 3.7, 5.1]), 3.3
    step = scene.near(LATTICE, center, radius)
    inside = len(cKDTree(LATTICE).query_ball_point(center, radius))
    assert step.report["kept"] == inside and step.report["removed"] == 1000 - inside
    with pytest.raises(ParameterError, match="radius"):
        scene.near(LATTICE, center, -1.0)


def blobs(seed: int = 0):
    """Three balls of uniform points, 500, 2,000 and 1,200 of them, 10 apart, and 40 outliers
    far from them; their labels."""
    rng = np.random.default_rng(seed)
    centres = np.array([[0.0, 0.0, 0.0], [10.0, 0.0, 0.0], [0.0, 10.0, 0.0]])
    sizes = [500, 2000, 1200]
    parts, labels = [], []
    for k, (c, m) in enumerate(zip(centres, sizes)):
        u = rng.normal(size=(m, 3))
        u *= (rng.random(m) ** (1 / 3) / np.linalg.norm(u, axis=1))[:, None]
        parts.append(c + u)
        labels.append(np.full(m, k))
    far = rng.uniform(-60, 60, (4000, 3))
    far = far[np.min(np.linalg.norm(far[:, None] - centres[None], axis=2), axis=1) > 20][:40]
    p = np.concatenate([*parts, far])
    return p, np.concatenate([*labels, np.full(len(far), -1)])


@pytest.mark.parametrize("sample", [scene.CLUSTER_SAMPLE, 1500])
def test_clusters_keep_the_largest_or_the_nearest(sample):
    p, label = blobs()
    step = scene.clusters(p, sample=sample)  # 1500: labels spread through the voxel grid
    assert np.array_equal(step.keep, label == 1)
    assert step.report["removed"] == len(p) - 2000
    assert step.report["count"] == 3
    step = scene.clusters(p, near=[1.0, 12.0, 0.0], sample=sample)
    assert np.array_equal(step.keep, label == 2)
    assert step.report["kept_by"] == "nearest"


def test_clean_runs_in_order_and_names_the_step_that_leaves_too_few():
    p, _ = blobs()
    kept, reports = scene.clean(p, crop_box=([-2, -2, -2], [12, 12, 2]), center=[10, 0, 0],
                                radius=5.0, cluster=True)
    assert [r["name"] for r in reports] == ["crop", "near", "cluster"]
    assert len(kept) == 2000
    with pytest.raises(ParameterError, match="--crop leaves 0 of"):
        scene.clean(p, crop_box=([100, 100, 100], [101, 101, 101]))


# --- no suggestion on clean clouds -----------------------------------------------------------
@pytest.mark.parametrize("kind, params, region", [
    ("cylinder", {"a": 0.4}, {"coverage": 180, "length": 0.8}),
    ("sphere", {"R": 1.5}, {"coverage": 60}),
])
def test_no_suggestion_on_the_clean_benchmark_clouds(kind, params, region):
    cloud = sample_cloud(kind, params, 100_000, noise=0.005, outliers=0.02,
                         rotation="random", seed=5, **region)
    result = fit(cloud.points)
    assert scene.suggest(cloud.points, result.inliers, result.family) == []


@pytest.mark.parametrize("name", ["sphere-cap.xyz", "cylinder-partial.ply"])
def test_no_suggestion_on_the_sample_scans(name, capsys):
    code, out, err = run(capsys, "fit", SCANS / name, "--json")
    assert code == 0, err
    doc = json.loads(out)
    assert doc["suggest"] == [] and doc["scene"] == []


def test_cli_crop_and_ball_report(capsys):
    code, out, err = run(capsys, "fit", SCANS / "sphere-cap.xyz", "--crop",
                         "-100,-100,40:100,100,56", "--near", "0,0,0", "--radius", "57",
                         "--json")
    assert code == 0, err
    doc = json.loads(out)
    p = np.loadtxt(SCANS / "sphere-cap.xyz")[:, :3]
    in_box = p[p[:, 2] <= 56]  # x, y and the lower z bound hold for every point
    in_ball = len(cKDTree(in_box).query_ball_point([0, 0, 0], 57))
    assert [s["name"] for s in doc["scene"]] == ["crop", "near"]
    assert 0 < doc["scene"][0]["removed"] == len(p) - len(in_box)
    assert 0 < doc["scene"][1]["removed"] == len(in_box) - in_ball
    assert doc["points"] == in_ball
    code, out, err = run(capsys, "fit", SCANS / "sphere-cap.xyz", "--crop",
                         "-100,-100,40:100,100,56", "--near", "0,0,0", "--radius", "57")
    assert "  crop        removed" in out and "  near        removed" in out


def test_suggest_does_no_work_when_the_fit_keeps_most_points(monkeypatch):
    def boom(*args, **kwargs):
        raise AssertionError("searched a clean fit")

    monkeypatch.setattr(scene, "plane_threshold", boom)
    monkeypatch.setattr(scene, "cluster_labels", boom)
    p = np.random.default_rng(0).normal(size=(1000, 3))
    inliers = np.arange(1000) >= 150  # 85%: the threshold itself is clean
    assert scene.suggest(p, inliers) == []
    with pytest.raises(AssertionError, match="searched"):
        scene.suggest(p, np.arange(1000) >= 151)


def test_a_second_object_apart_suggests_cluster_and_a_ball(tmp_path, capsys):
    cap = sample_cloud("sphere", {"R": 40.0}, 30_000, coverage=60, noise=0.002, seed=6)
    other = sample_cloud("cylinder", {"a": 10.0}, 10_000, coverage=360, noise=0.002, seed=7,
                         center=(150.0, 0.0, 0.0))
    p = np.concatenate([cap.points, other.points])
    path = tmp_path / "two.xyz"
    np.savetxt(path, p, fmt="%.6f")
    code, out, err = run(capsys, "fit", path, "--json")
    assert code == 0, err
    doc = json.loads(out)
    options = [s["option"] for s in doc["suggest"]]
    assert "--remove-planes" not in options
    assert options[0].startswith("--cluster")
    ball = next(o for o in options if "--radius" in o).split()
    centre, radius = np.array(ball[1].split(","), float), float(ball[3])
    # the ball about the cap holds the cap and nothing of the cylinder 150 away
    assert np.all(np.linalg.norm(cap.points - centre, axis=1) <= radius)
    assert np.all(np.linalg.norm(other.points - centre, axis=1) > radius)
    code, out, err = run(capsys, "fit", path, "--cluster", "--near", "0,0,40", "--json")
    assert code == 0, err
    doc = json.loads(out)
    assert doc["family"] == "sphere" and doc["points"] == 30_000
    assert doc["scene"][0]["kept_by"] == "nearest" and doc["suggest"] == []
    png = tmp_path / "fit.png"
    code, out, err = run(capsys, "fit", path, "--cluster", "--png", png)
    assert code == 0, err
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
