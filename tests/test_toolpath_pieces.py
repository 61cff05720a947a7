"""A toolpath in several pieces, and a toolpath evaluated at other parameters."""

from __future__ import annotations

import numpy as np
import pytest

from meshmap import make_pattern, make_surface, map_pattern
from meshmap.export import WRITERS


def _path():
    sphere = make_surface("sphere", {"R": 10.0})
    return map_pattern(sphere, make_pattern("spiral", {"alpha": 0.3}), samples=60)


def test_breaks_split_the_path_into_pieces_and_their_moves_are_not_drawn():
    path = _path()
    n = len(path)
    two = path.resampled(path.parameter, breaks=(20,))
    assert [(p.start, p.stop) for p in two.pieces] == [(0, 20), (20, n)]
    assert not two.drawn[19] and two.drawn.sum() == n - 2
    jump = np.linalg.norm(path.points[20] - path.points[19])
    assert two.length_3d == pytest.approx(path.length_3d - jump, rel=1e-12)
    assert two.as_dict()["pieces"] == 2 and path.as_dict()["pieces"] == 1


@pytest.mark.parametrize("breaks", [(0,), (60,), (5, 3), (4, 4)])
def test_breaks_must_be_sorted_indices_inside_the_samples(breaks):
    path = _path()
    with pytest.raises(ValueError, match="breaks"):
        path.resampled(path.parameter, breaks=breaks)


def test_resampled_path_lies_on_the_curve_it_came_from():
    path = _path()
    t = np.linspace(path.parameter[0], path.parameter[-1], 1001)
    fine = path.resampled(t)
    np.testing.assert_allclose(np.linalg.norm(fine.points, axis=1), 10.0, rtol=1e-12)
    # the old samples are among the new ones where their parameters are
    again = path.resampled(path.parameter)
    np.testing.assert_allclose(again.points, path.points, atol=1e-12)
    np.testing.assert_allclose(again.tangents, path.tangents, atol=1e-9)
    assert fine.length_3d > path.length_3d  # a finer polyline is longer, never shorter


def test_a_path_without_a_curve_cannot_be_resampled():
    import dataclasses

    bare = dataclasses.replace(_path(), curve=None)
    with pytest.raises(ValueError, match="no curve"):
        bare.resampled(bare.parameter)


def test_writers_take_options_only_when_given(tmp_path):
    path = _path()
    assert WRITERS["csv"].render(path) == WRITERS["csv"].render(path, None)


def test_ply_has_no_edge_and_csv_numbers_the_pieces():
    path = _path()
    two = path.resampled(path.parameter, breaks=(20,))
    ply = WRITERS["ply"].render(two)
    assert "element edge 58\n" in ply and "\n19 20\n" not in ply and "\n18 19\n" in ply
    csv = WRITERS["csv"].render(two).splitlines()
    assert csv[0].endswith(",theta,piece")
    assert [row.rsplit(",", 1)[1] for row in csv[1:]] == ["0"] * 20 + ["1"] * 40
    assert "piece" not in WRITERS["csv"].render(path).splitlines()[0]
