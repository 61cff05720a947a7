"""The surface around a path as a triangle mesh (:mod:`meshmap.patch`)."""

from __future__ import annotations

import numpy as np
import pytest

from meshmap import make_pattern, make_surface, map_pattern
from meshmap.errors import ParameterError
from meshmap.patch import MAX_PATCH_RESOLUTION, surface_patch


def _face_normals(patch):
    a, b, c = (patch.vertices[patch.faces[:, k]] for k in range(3))
    n = np.cross(b - a, c - a)
    return n / np.linalg.norm(n, axis=1, keepdims=True)


@pytest.mark.parametrize("kind, params", [("sphere", {"R": 38.1}), ("cylinder", {"a": 5.0}),
                                          ("paraboloid", {"a": 2.0}), ("torus", {"c": 3, "a": 1})])
def test_patch_lies_on_the_surface_and_covers_the_path(kind, params):
    surface = make_surface(kind, params)
    path = map_pattern(surface, make_pattern("spiral", {"alpha": 0.05 * surface.size}),
                       (0, 4 * np.pi), samples=200)
    patch = surface_patch(surface, path.uv, resolution=60)
    np.testing.assert_allclose(surface.implicit(patch.vertices), 0, atol=1e-9 * surface.size**2)
    np.testing.assert_allclose(np.linalg.norm(patch.normals, axis=1), 1, atol=1e-12)
    # the flat box of the path lies inside the patch's flat box
    assert np.all(patch.uv.min(axis=0) <= path.uv.min(axis=0))
    assert np.all(patch.uv.max(axis=0) >= path.uv.max(axis=0))
    # triangles face the way the surface does (the charts here keep orientation, or reverse
    # it everywhere)
    centroid_normals = patch.normals[patch.faces].mean(axis=1)
    agree = np.sum(_face_normals(patch) * centroid_normals, axis=1)
    assert np.all(agree > 0.9) or np.all(agree < -0.9)


def test_cells_outside_the_domain_are_dropped():
    disc = make_surface("sphere", {"R": 1.0}, map="equal-area")  # |uv| < 2
    patch = surface_patch(disc, [[-1.8, -1.8], [1.8, 1.8]], margin=0.5, resolution=40)
    assert np.all(np.hypot(*patch.uv.T) < 2.0) and np.max(np.hypot(*patch.uv.T)) > 1.9
    assert np.all(np.isfinite(patch.vertices))
    assert patch.faces.max() == len(patch.vertices) - 1  # every vertex is used


def test_patch_of_a_triangulated_surface():
    from triangulated import triangulated_cylinder

    surface = triangulated_cylinder()
    patch = surface_patch(surface, [[-0.2, -0.2], [0.2, 0.3]], resolution=20)
    assert len(patch.faces) > 0
    np.testing.assert_allclose(surface.project(patch.vertices)[0], patch.vertices, atol=1e-9)


@pytest.mark.parametrize("resolution", [1, MAX_PATCH_RESOLUTION + 1, 2.5])
def test_resolution_has_limits(resolution):
    with pytest.raises(ParameterError, match="patch resolution"):
        surface_patch(make_surface("plane", {}), [[0, 0], [1, 1]], resolution=resolution)


def test_bad_margin_and_nothing_inside_are_refused():
    plane = make_surface("plane", {})
    with pytest.raises(ParameterError, match="margin"):
        surface_patch(plane, [[0, 0], [1, 1]], margin=float("nan"))
    disc = make_surface("sphere", {"R": 1.0}, map="equal-area")
    with pytest.raises(ParameterError, match="no part"):
        surface_patch(disc, [[5, 5], [6, 6]], margin=0.1)
