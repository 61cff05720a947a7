"""The nozzle clearance on the command line: map, place and spline take the options, report
``clearance`` in the JSON and one summary line, warn in one line, and refuse with
--strict-clearance, writing nothing."""

from __future__ import annotations

import json
import math
import os

import numpy as np
import pytest

from meshmap.cli.main import main

NOZZLE = ("--nozzle-half-angle", "30", "--nozzle-length", "10", "--clearance-resolution", "60")
KEYS = {"nozzle_half_angle_deg", "nozzle_length", "violations", "worst_tilt_deg", "ranges",
        "local", "global"}


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def bowl_circle(tmp_path):
    """A circle 45 degrees up the inside of a sphere of radius 10, in the stereographic chart
    centred at the bottom (flat radius 2 R tan(22.5 deg))."""
    rho = 20 * math.tan(math.radians(22.5))
    t = np.linspace(0, 2 * np.pi, 120)
    path = tmp_path / "circle.csv"
    np.savetxt(path, np.column_stack([rho * np.cos(t), rho * np.sin(t)]), delimiter=",",
               header="u,v", comments="")
    return ["--surface", "sphere", "--param", "R=10", "--center", "0,0,-10", "--pattern", path]


def test_map_reports_the_bowl_rim_and_warns_in_one_line(tmp_path, capsys):
    code, out, err = run(capsys, "map", *bowl_circle(tmp_path), *NOZZLE, "--json")
    assert code == 0, err
    r = json.loads(out)
    c = r["clearance"]
    assert set(c) == KEYS
    assert c["violations"] == c["global"] == r["samples"] and c["local"] == 0
    assert c["ranges"] == [{"start": r["theta"][0], "end": r["theta"][1], "kind": "global",
                            "samples": r["samples"]}]
    assert c["nozzle_half_angle_deg"] == 30 and c["nozzle_length"] == 10
    assert r["clearance_check"]["covered"] and r["clearance_check"]["resolution"] == 60
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("meshmap: warning: the nozzle"), err
    assert f"{r['samples']} of {r['samples']} samples" in lines[0]
    # the human summary says it in one line
    code, out, _ = run(capsys, "map", *bowl_circle(tmp_path), *NOZZLE)
    assert code == 0
    line = [s for s in out.splitlines() if s.strip().startswith("clearance")]
    assert len(line) == 1 and f"{r['samples']} samples (0 local, {r['samples']} global" in line[0]


def test_strict_clearance_refuses_and_writes_nothing(tmp_path, capsys):
    csv, ply = tmp_path / "out.csv", tmp_path / "out.ply"
    code, out, err = run(capsys, "map", *bowl_circle(tmp_path), *NOZZLE, "--strict-clearance",
                         "--csv", csv, "--ply", ply)
    assert code == 2 and out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("meshmap: error: the nozzle"), err
    assert "--strict-clearance" in lines[0]
    assert sorted(os.listdir(tmp_path)) == ["circle.csv"]
    # a clear path passes the strict check and is written
    code, out, err = run(capsys, "map", "--surface", "sphere", "--param", "R=38.1",
                         "--pattern", "spiral", *NOZZLE, "--strict-clearance", "--csv", csv)
    assert code == 0 and err == "" and csv.exists()
    assert "clear, worst tilt" in out


def test_place_and_spline_take_the_options(tmp_path, capsys):
    code, out, err = run(capsys, "place", "--surface", "plane", "--pattern", "spiral",
                         "--bounds", "x=-10:12", "--theta", "0:4pi", "--solver-samples", "400",
                         *NOZZLE, "--json")
    assert code == 0, err
    c = json.loads(out)["clearance"]
    assert set(c) == KEYS and c["violations"] == 0 and c["worst_tilt_deg"] == 0
    code, out, _ = run(capsys, "place", "--surface", "plane", "--pattern", "spiral",
                       "--bounds", "x=-10:12", "--theta", "0:4pi", "--solver-samples", "400",
                       *NOZZLE)
    assert code == 0 and "clearance   nozzle 30 deg x 10: clear" in out
    # a spline up the side of an upright cylinder: every sample local
    z = np.linspace(0, 6, 5)
    ang = np.linspace(0, 1, 5)
    points = tmp_path / "points.csv"
    np.savetxt(points, np.column_stack([10 * np.cos(ang), 10 * np.sin(ang), z]),
               delimiter=",", header="x,y,z", comments="")
    argv = ["spline", points, "--surface", "cylinder", "--param", "a=10", *NOZZLE]
    code, out, err = run(capsys, *argv, "--json")
    assert code == 0
    r = json.loads(out)
    assert r["clearance"]["local"] == r["clearance"]["violations"] == r["samples"]
    assert r["clearance"]["ranges"][0]["start"] == r["t"][0]
    assert err.startswith("meshmap: warning: the nozzle") and "(see 'clearance'" in err
    code, out, _ = run(capsys, *argv)
    assert code == 0 and f"{r['samples']} samples ({r['samples']} local, 0 global" in out


def test_without_the_options_there_is_no_clearance(capsys):
    code, out, _ = run(capsys, "map", "--surface", "plane", "--pattern", "spiral", "--json")
    assert code == 0 and "clearance" not in json.loads(out)


@pytest.mark.parametrize("command", ["map", "place", "spline", "demo"])
def test_every_path_command_lists_the_options(command, capsys):
    with pytest.raises(SystemExit):
        main([command, "--help"])
    out = capsys.readouterr().out
    assert "nozzle clearance:" in out
    for option in ("--nozzle-half-angle", "--nozzle-length", "--clearance-resolution",
                   "--strict-clearance"):
        assert option in out
