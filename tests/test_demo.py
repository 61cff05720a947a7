"""``meshmap demo``: the paper's experiment from the shipped scan to G-code."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from gcode_read import read

from meshmap.cli.main import main
from meshmap.demo import DEMO_DATA

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    out = tmp_path_factory.mktemp("demo") / "out"
    assert main(["demo", "-o", str(out), "--json"]) == 0
    return out


def test_demo_writes_every_file_and_one_report(demo):
    names = sorted(p.name for p in demo.iterdir())
    expected = sorted(["hemisphere-fit.json", "report.json"] + [
        f"{n}{e}" for n in ("rose", "spiral")
        for e in (".gcode", ".ply", "-poses.csv", ".png", ".json")])
    assert names == expected
    report = json.loads((demo / "report.json").read_text())
    fit = report["fit"]
    assert fit["family"] == "sphere" and report["printer"] == "lulzbot-taz5"
    assert fit["surface"]["params"]["R"] == pytest.approx(38.1, abs=0.01)  # the scan's truth
    for name in ("rose", "spiral"):
        placement = report["paths"][name]["placement"]
        assert placement["verdict"] == "feasible"
        assert placement["max_error"] < 1e-9  # every projected way point met
        offsets = [w["offset"] for w in placement["waypoints"]]
        assert len(offsets) == 4 and max(offsets) < 1.0  # the paper's points, 0.84 mm off


@pytest.mark.parametrize("name", ["rose", "spiral"])
def test_demo_gcode_prints_on_the_fitted_sphere(demo, name):
    report = json.loads((demo / "report.json").read_text())
    surface = report["fit"]["surface"]
    centre, R = np.array(surface["center"]), surface["params"]["R"]
    g = report["paths"][name]["gcode"]
    origin, offset = np.array(g["origin"]), g["z_offset"]
    moves = read((demo / f"{name}.gcode").read_text())
    tips = moves.end[moves.printing] - origin - [0, 0, offset]  # back on the surface
    np.testing.assert_allclose(np.linalg.norm(tips - centre, axis=1), R, atol=1e-3)
    e, length = moves.e[moves.printing], moves.length[moves.printing]
    np.testing.assert_allclose(e / length, g["e_per_mm"], rtol=0.01)
    assert np.all(np.isfinite(moves.feed[moves.printing]))
    assert np.all(moves.end <= np.array(g["bed"]) + 1e-9) and np.all(moves.end >= -1e-9)


def test_demo_poses_are_unit_quaternions_one_per_sample(demo):
    rows = np.loadtxt(demo / "rose-poses.csv", delimiter=",", skiprows=1)
    samples = json.loads((demo / "rose.json").read_text())["samples"]
    assert rows.shape == (samples, 7)
    np.testing.assert_allclose(np.linalg.norm(rows[:, 3:], axis=1), 1, atol=1e-12)
    assert np.all(np.sum(rows[1:, 3:] * rows[:-1, 3:], axis=1) > 0)


def test_demo_data_ships_the_papers_way_points_unchanged():
    for name in ("paper-sphere-rose.csv", "paper-sphere-spiral.csv"):
        shipped = (DEMO_DATA / name).read_text()
        assert shipped == (ROOT / "data" / "waypoints" / name).read_text()


def test_a_failed_demo_leaves_no_folder(tmp_path, capsys):
    out = tmp_path / "new"
    assert main(["demo", "-o", str(out), "--bed", "10,10,10"]) == 2  # the ball is 76 mm
    assert "meshmap: error:" in capsys.readouterr().err
    assert not out.exists()
