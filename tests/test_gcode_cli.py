"""G-code from the command line: map, place and spline write it with the same options,
printer profiles (built in, a file of one's own, overrides), start and end code files as
inputs, ``meshmap printers``."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from gcode_read import read
from meshmap.cli.main import main

DATA = Path(__file__).resolve().parent.parent / "data"
SPHERE = ["--surface", "sphere", "--param", "R=38.1"]


def run(argv, capsys):
    code = main(argv)
    out, err = capsys.readouterr()
    assert code == 0, err
    return out


@pytest.mark.parametrize("command", [
    ["map", *SPHERE, "--pattern", "spiral"],
    ["place", *SPHERE, "--pattern", "spiral", "--transform", "similarity", "--waypoints",
     str(DATA / "waypoints" / "paper-sphere-spiral.csv"), "--project-waypoints"],
    ["spline", str(DATA / "waypoints" / "paper-sphere-spiral.csv"), *SPHERE, "--project"],
], ids=["map", "place", "spline"])
def test_every_path_command_writes_gcode_on_the_surface(command, tmp_path, capsys):
    out = tmp_path / "job.gcode"
    summary = run([*command, "--printer", "lulzbot-taz5", "--layers", "2", "-o", str(out)],
                  capsys)
    assert "G-code      lulzbot-taz5, 2 layers" in summary
    m = read(out.read_text())
    tips = m.end[m.printing] - [149.0, 137.5, 0.0]
    d = np.linalg.norm(tips[:, :2], axis=1)
    height = np.sqrt(38.1 ** 2 - d ** 2)
    for k, dk in enumerate(np.split(tips[:, 2] - height, 2)):
        np.testing.assert_allclose(dk, 0.25 * (k + 1), atol=1e-3)


def test_the_json_report_gives_the_job(tmp_path, capsys):
    out = run(["map", *SPHERE, "--pattern", "spiral", "--gcode", str(tmp_path / "a.gco"),
               "--json", "--feed", "600", "--extrusion", "absolute"], capsys)
    g = json.loads(out)["gcode"]
    assert g["feed"] == 600 and g["extrusion"] == "absolute" and g["layers"] == 1
    assert g["filament_length"] == pytest.approx(g["printed_length"] * g["e_per_mm"])
    assert g["e_per_mm"] == pytest.approx(0.45 * 0.2 / (np.pi * 1.75 ** 2 / 4))
    assert g["time"] > g["printed_length"] / 600 * 60
    assert "\nM82 ; absolute E\n" in (tmp_path / "a.gco").read_text()
    # no G-code asked: no account of it
    assert "gcode" not in json.loads(run(["map", *SPHERE, "--pattern", "spiral", "--json"],
                                         capsys))


def test_a_profile_file_of_ones_own_and_overrides(tmp_path, capsys):
    profile = tmp_path / "mine.toml"
    profile.write_text('base = "lulzbot-taz5"\nname = "my-taz"\nfilament_diameter = 2.9\n'
                       'bed = [300.0, 300.0, 300.0]\norigin = [100.0, 120.0, 5.0]\n'
                       'start_gcode = "G28 ; mine"\n')
    start = tmp_path / "start.gcode"
    start.write_text("M117 hello\r\nG28\r\n")
    out = tmp_path / "a.gcode"
    report = json.loads(run(["map", *SPHERE, "--pattern", "spiral", "--printer", str(profile),
                             "--start-gcode", str(start), "--line-width", "0.6",
                             "--gcode", str(out), "--json"], capsys))["gcode"]
    assert report["printer"] == "my-taz" and report["filament_diameter"] == 2.9
    assert report["nozzle_diameter"] == 0.35 and report["line_width"] == 0.6  # base, option
    assert report["origin"] == [100.0, 120.0, 5.0]
    assert report["start_gcode"] == str(start)
    text = out.read_text()
    assert "\nM117 hello\nG28\n" in text and "; mine" not in text
    m = read(text)
    tips = m.end[m.printing] - [100.0, 120.0, 5.0]
    assert np.all(np.abs(np.linalg.norm(tips, axis=1) - 38.1) < 0.26)
    ratio = m.e[m.printing] / m.length[m.printing]
    np.testing.assert_allclose(ratio, 0.6 * 0.25 / (np.pi * 2.9 ** 2 / 4), rtol=0.01)
    # --e-per-mm replaces the bead's
    run(["map", *SPHERE, "--pattern", "spiral", "--e-per-mm", "0.05", "--gcode", str(out)],
        capsys)
    m = read(out.read_text())
    np.testing.assert_allclose(m.e[m.printing] / m.length[m.printing], 0.05, rtol=0.01)


def test_printers_lists_and_shows_the_profiles(capsys):
    out = run(["printers"], capsys)
    assert "generic-marlin" in out and "lulzbot-taz5" in out
    listed = json.loads(run(["printers", "--json"], capsys))["printers"]
    taz = {p["name"]: p for p in listed}["lulzbot-taz5"]
    assert taz["filament_diameter"] == 2.85 and taz["bed"] == [298.0, 275.0, 250.0]
    shown = run(["printers", "lulzbot-taz5"], capsys)
    assert "start gcode:" in shown and "G28" in shown


def test_the_summary_and_help_name_the_gcode_options(capsys):
    with pytest.raises(SystemExit):
        main(["map", "--help"])
    text = capsys.readouterr().out
    for option in ("--gcode", "--printer", "--layers", "--offset-along", "--max-deviation",
                   "10,000,000"):
        assert option in text
