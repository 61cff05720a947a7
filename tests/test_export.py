"""Writers and output files: the registry, atomic writes with the umask's mode, inputs never
overwritten, and surface files that reproduce a path exactly."""

from __future__ import annotations

import json
import math
import os
import stat

import numpy as np
import pytest

from meshmap import make_pattern, make_surface, map_pattern
from meshmap.cli.main import main
from meshmap.errors import InputError, ParameterError
from meshmap.export import WRITERS, write_toolpath, writer_for
from meshmap.export.atomic import AtomicOutputs


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture
def path():
    return map_pattern(make_surface("sphere", {"R": 38.1}), make_pattern("spiral"),
                       (0, 6 * math.pi))


@pytest.fixture
def umask():
    """Set a umask for the test, restoring the old one after."""
    old = os.umask(0o022)
    yield lambda mask: os.umask(mask)
    os.umask(old)


def test_every_writer_is_in_the_registry_and_found_by_suffix():
    for writer in WRITERS.values():
        for suffix in writer.suffixes:
            if writer.option_only:  # --NAME FILE only: -o never picks it
                try:
                    assert writer_for(f"out{suffix}") is not writer
                except ParameterError:
                    pass
            else:
                assert writer_for(f"out{suffix.upper()}") is writer
    with pytest.raises(ParameterError, match="unknown format"):
        writer_for("out.xyz")


@pytest.mark.parametrize("mask", [0o022, 0o027, 0o077, 0o002])
def test_outputs_get_the_mode_a_plain_open_gives(tmp_path, path, umask, mask):
    umask(mask)
    plain = tmp_path / "plain.txt"
    with open(plain, "w") as fh:
        fh.write("x")
    expected = stat.S_IMODE(plain.stat().st_mode)
    assert expected == 0o666 & ~mask
    written = write_toolpath(path, [(w, tmp_path / f"p-{w.name}{w.suffixes[0]}")
                                    for w in WRITERS.values()])
    for name in written:
        assert stat.S_IMODE(os.stat(name).st_mode) == expected, name


def test_fit_outputs_get_the_umask_mode_too(tmp_path, capsys, umask):
    umask(0o027)
    scan = tmp_path / "cap.xyz"
    rng = np.random.default_rng(3)
    d = rng.normal(size=(400, 3))
    d[:, 2] = np.abs(d[:, 2]) + 1.0
    scan.write_text("\n".join(" ".join(f"{c:.9f}" for c in 5 * p / np.linalg.norm(p))
                              for p in d) + "\n")
    code, _, err = run(capsys, "fit", scan, "-o", tmp_path / "s.json")
    assert code == 0, err
    assert stat.S_IMODE((tmp_path / "s.json").stat().st_mode) == 0o640


def test_an_output_naming_an_input_is_refused_and_the_input_kept(tmp_path, capsys):
    pattern = tmp_path / "p.csv"
    pattern.write_text("u,v\n0,0\n1,0\n1,1\n")
    before = pattern.read_bytes()
    code, _, err = run(capsys, "map", "--surface", "plane", "--pattern", pattern, "-o", pattern)
    assert code == 2 and "it is an input of this job" in err and err.count("\n") == 1
    assert pattern.read_bytes() == before


def test_the_same_output_twice_is_refused_and_nothing_written(tmp_path, capsys):
    target = tmp_path / "sp.csv"
    code, _, err = run(capsys, "map", "--surface", "plane", "--pattern", "rose",
                       "--csv", target, "-o", target)
    assert code == 2 and "named as an output twice" in err
    assert list(tmp_path.iterdir()) == []


def test_an_interrupted_write_leaves_no_file(tmp_path):
    class Interrupting(str):
        def encode(self, *args):  # the moment the text is written
            raise KeyboardInterrupt

    out = AtomicOutputs()
    out.add(tmp_path / "a.csv", "first\n")
    out.add(tmp_path / "b.csv", Interrupting("second\n"))
    with pytest.raises(KeyboardInterrupt):
        out.commit()
    assert list(tmp_path.iterdir()) == []


def test_a_missing_directory_is_one_clear_error(tmp_path):
    with pytest.raises(InputError, match="does not exist"):
        AtomicOutputs().add(tmp_path / "nowhere" / "a.csv", "x")


@pytest.mark.parametrize("surface_args", [
    ["--surface", "sphere", "--param", "R=38.1"],
    ["--surface", "cone", "--param", "a=1", "--center", "0.6,0.2,0.7"],
    ["--surface", "torus", "--param", "c=3", "--param", "a=1", "--map", "paper"],
    ["--surface", "paraboloid", "--param", "a=1", "--param", "b=2"],
])
def test_a_json_report_reproduces_the_samples_exactly(tmp_path, capsys, surface_args):
    """``map --json > r.json`` then ``map --surface r.json``: the same CSV, byte for byte."""
    pattern = ["--pattern", "spiral", "--pattern-param", "alpha=0.02", "--theta", "0:4pi"]
    code, out, err = run(capsys, "map", *surface_args, *pattern, "--json",
                         "--csv", tmp_path / "a.csv")
    assert code == 0, err
    (tmp_path / "r.json").write_text(out)
    code, _, err = run(capsys, "map", "--surface", tmp_path / "r.json", *pattern,
                       "--csv", tmp_path / "b.csv")
    assert code == 0, err
    assert (tmp_path / "a.csv").read_bytes() == (tmp_path / "b.csv").read_bytes()


def test_a_fitted_surface_file_feeds_map_place_and_spline(tmp_path, capsys):
    """fit -o s.json, then every command takes --surface s.json."""
    from pathlib import Path

    scan = Path(__file__).resolve().parent.parent / "data" / "scans" / "sphere-cap.xyz"
    surface = tmp_path / "s.json"
    code, out, err = run(capsys, "fit", scan, "-o", surface, "--json")
    assert code == 0, err
    fitted = json.loads(out)["surface"]
    code, out, err = run(capsys, "map", "--surface", surface, "--pattern", "spiral", "--json")
    assert code == 0, err
    path = json.loads(out)
    assert path["surface"] == fitted
    centre = np.asarray(path["chart_center"])
    # way points: three points of a small spiral around the chart centre, on the surface
    s = make_surface(fitted["type"], fitted["params"], rotation=fitted["rotation"],
                     center=fitted["center"])
    way = s.point(np.array([[0.0, 0.0], [2.0, 1.0], [-1.0, 3.0]]) + s.inverse(centre))
    wp = tmp_path / "w.csv"
    wp.write_text("x,y,z\n" + "\n".join(",".join(f"{c:.17g}" for c in p) for p in way) + "\n")
    code, out, err = run(capsys, "place", "--surface", surface, "--pattern", "spiral",
                         "--waypoints", wp, "--json")
    assert code == 0, err
    assert json.loads(out)["placement"]["verdict"] == "feasible"
    code, out, err = run(capsys, "spline", wp, "--surface", surface, "--json")
    assert code == 0, err
    assert json.loads(out)["max_offset"] <= 1e-9


def test_an_output_that_is_a_symbolic_link_is_written_through(tmp_path, path):
    """The file the link points to gets the path; the link stays a link."""
    real = tmp_path / "real.csv"
    real.write_text("old\n")
    link = tmp_path / "link.csv"
    link.symlink_to(real)
    assert write_toolpath(path, [(WRITERS["csv"], link)]) == [str(link)]
    assert link.is_symlink() and os.readlink(link) == str(real)
    assert real.read_text().startswith("x,y,z,nx,ny,nz,u,v,theta\n")
    dangling = tmp_path / "dangling.csv"
    dangling.symlink_to(tmp_path / "new.csv")
    write_toolpath(path, [(WRITERS["csv"], dangling)])
    assert dangling.is_symlink() and (tmp_path / "new.csv").is_file()


def test_a_link_to_an_input_is_refused(tmp_path, capsys):
    pattern = tmp_path / "p.csv"
    pattern.write_text("u,v\n0,0\n1,0\n")
    (tmp_path / "out.csv").symlink_to(pattern)
    code, _, err = run(capsys, "map", "--surface", "plane", "--pattern", pattern,
                       "-o", tmp_path / "out.csv")
    assert code == 2 and "it is an input of this job" in err
    assert pattern.read_text() == "u,v\n0,0\n1,0\n"


def test_atomic_outputs_write_bytes_and_text(tmp_path):
    png = b"\x89PNG\r\n\x1a\n" + bytes(range(256))
    with AtomicOutputs() as out:
        out.add(tmp_path / "a.png", png)
        out.add(tmp_path / "a.csv", "x\n1\n")
    assert (tmp_path / "a.png").read_bytes() == png
    assert (tmp_path / "a.csv").read_text() == "x\n1\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.csv", "a.png"]
