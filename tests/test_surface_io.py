"""The surface document: what it holds, old documents, overrides, and one-line errors."""

from __future__ import annotations

import json

import numpy as np
import pytest

from meshmap import load_surface, make_surface, surface_from_dict
from meshmap.errors import InputError, MeshmapError
from meshmap.surface_io import SCHEMA_VERSION


def posed_cone():
    rotation = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    return make_surface("cone", {"a": 0.7}, rotation=rotation, center=[1.0, 2.0, 3.0],
                        chart_center=[0.5, 2.4, 4.0])


def test_the_document_holds_type_params_pose_map_and_chart_origin():
    s = posed_cone()
    doc = s.to_dict()
    assert doc["version"] == SCHEMA_VERSION and doc["kind"] == "analytic"
    assert doc["type"] == "cone" and doc["params"] == {"a": 0.7, "b": 0.7}
    assert doc["map"] == "develop" and doc["map_kind"] == "isometric"
    np.testing.assert_array_equal(s.to_world(np.asarray(doc["chart_origin"])), s.chart_center)


def test_a_report_holding_the_surface_reads_as_the_surface():
    s = posed_cone()
    again = surface_from_dict({"surface": s.to_dict(), "samples": 130})
    uv = np.array([[0.1, 0.2], [-0.3, 0.05]])
    assert np.array_equal(again.point(uv), s.point(uv))


def test_map_and_centre_can_be_overridden():
    s = posed_cone()
    other = surface_from_dict(s.to_dict(), map="paper")
    assert other.map_name == "paper"
    sphere = make_surface("sphere", {"R": 2.0}, chart_center=[1.0, 1.0, 1.0])
    for name in ("equidistant", "auto", "stereographic"):  # another map, the saved centre
        again = surface_from_dict(sphere.to_dict(), map=name)
        np.testing.assert_array_equal(again.chart_center, sphere.chart_center)
    assert surface_from_dict(sphere.to_dict(), map="equidistant").map_name == "equidistant"
    moved = surface_from_dict(s.to_dict(), chart_center=[1.0, 2.6, 4.0])
    near, _ = s.project(np.array([1.0, 2.6, 4.0]))
    np.testing.assert_allclose(moved.chart_center, near, atol=1e-12)


def test_documents_without_a_version_are_read_with_the_default_map():
    """What ``meshmap fit -o`` wrote before the schema had a version."""
    old = {"type": "sphere", "family": "sphere", "params": {"R": 2.0},
           "rotation": np.eye(3).tolist(), "center": [0.0, 0.0, 1.0], "map": "equidistant"}
    s = surface_from_dict(old)
    assert s.map_name == "stereographic"  # the old 'map' field was a report, not a choice
    np.testing.assert_allclose(s.chart_center, [0.0, 0.0, 3.0])


@pytest.mark.parametrize("text,needle", [
    ('{"type": ["sphere"]}', "the surface 'type' must be text, got a JSON array"),
    ('{"params": {"R": 1}}', "has no surface 'type'"),
    ('{"type": "sphere", "params": {"R": 1}, "center": [NaN, 0, 0]}', "'center' must be finite"),
    ('{"type": "sphere", "params": {"R": 1}, "center": [0, 0]}', "'center' must be three numbers"),
    ('{"type": "sphere", "params": {"R": 1}, "rotation": [[1, 0], [0, 1]]}', "3x3 matrix"),
    ('{"type": "sphere", "params": {"R": 1}, "rotation": [[1, 0, 0], [0, 1, 0], [0, 0, -1]]}',
     "proper rotation"),
    ('{"type": "sphere", "params": {"R": "x"}}', "parameter 'R' must be a number"),
    ('{"type": "sphere", "params": [1]}', "'params' must be an object"),
    ('{"type": "sphere", "params": {"R": -1}}', "R must be > 0"),
    ('{"type": "sphear", "params": {"R": 1}}', "unknown surface 'sphear'"),
    ('{"version": 99, "type": "sphere"}', "version 99 is newer"),
    ('{"version": "1", "type": "sphere"}', "'version' must be a whole number"),
    ('{"kind": "nurbs", "type": "sphere"}', "unknown surface kind 'nurbs'"),
    ('{"version": 1, "type": "sphere", "params": {"R": 2}, "map": "stereographic",'
     ' "chart_origin": [0, 0, 5]}', "'chart_origin' is not on the sphere"),
    ('{"version": 1, "type": "sphere", "params": {"R": 2}, "map": 3}', "'map' must be text"),
    ('[1, 2, 3]', "expected a JSON object"),
    ('{"type": ', "not readable JSON"),
    ("[" * 100_000, "nested too deeply"),
])
def test_a_bad_document_is_one_clear_error(tmp_path, text, needle):
    f = tmp_path / "s.json"
    f.write_text(text)
    with pytest.raises(MeshmapError) as err:
        load_surface(f)
    assert needle in str(err.value) and "\n" not in str(err.value)


def test_missing_and_directory_files(tmp_path):
    with pytest.raises(InputError, match="not found"):
        load_surface(tmp_path / "none.json")
    with pytest.raises(InputError, match="directory"):
        load_surface(tmp_path)


def test_a_written_document_round_trips_through_json_text(tmp_path):
    s = posed_cone()
    f = tmp_path / "s.json"
    f.write_text(json.dumps(s.to_dict()))
    again = load_surface(f)
    assert again.to_dict() == s.to_dict()
    np.testing.assert_array_equal(again.chart.center, s.chart.center)


def test_a_rotation_written_to_eight_decimals_is_taken_as_the_nearest_rotation():
    rng = np.random.default_rng(8)
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    q *= np.sign(np.linalg.det(q))
    doc = {"type": "sphere", "params": {"R": 2.0}, "rotation": np.round(q, 8).tolist()}
    with pytest.warns(UserWarning, match="re-orthonormalised"):
        s = surface_from_dict(doc)
    np.testing.assert_allclose(s.rotation @ s.rotation.T, np.eye(3), atol=1e-15)
    np.testing.assert_allclose(s.rotation, q, atol=1e-8)
    exact = make_surface("sphere", {"R": 2.0}, rotation=q)  # exact: kept bit for bit, silently
    np.testing.assert_array_equal(exact.rotation, q)
    doc["rotation"] = np.round(q, 3).tolist()
    with pytest.raises(MeshmapError, match=r"\|R R\^T - I\| is 0\.0"):
        surface_from_dict(doc)


@pytest.mark.parametrize("kind,params,centre", [
    ("sphere", {"R": 2.0}, [0.0, 0.0, 0.0]),
    ("sphere", {"R": 2.0}, [1e-9, 0.0, 0.0]),
    ("torus", {"c": 3.0, "a": 1.0}, [0.0, 0.0, 5.0]),
    ("cylinder", {"a": 1.0}, [0.0, 0.0, 2.0]),
])
def test_a_chart_centre_with_no_unique_nearest_point_is_refused(kind, params, centre):
    with pytest.raises(MeshmapError, match="no unique nearest point"):
        make_surface(kind, params, chart_center=centre)
    # a little off that place, the nearest point is well defined
    make_surface(kind, params, chart_center=np.asarray(centre) + [0.5, 0.0, 0.0])
