"""Property tests: random parameters, poses and chart centres (hypothesis), every family.

The contract suite checks fixed examples tightly; this one draws sizes over five orders of
magnitude and shapes from nearly round to strongly elongated, with the same tolerances on
the implicit equation (1e-12 of the size), the inverse (1e-10) and the declared kind.
"""

from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from recentred import recentred_surface

from meshmap import singular_values

size = st.floats(0.01, 1000.0)
ratio = st.floats(0.3, 3.0)


@st.composite
def surfaces(draw):
    kind = draw(st.sampled_from(["plane", "cylinder", "cone", "sphere", "ellipsoid",
                                 "paraboloid", "torus"]))
    s = draw(size)
    if kind == "plane":
        params = {}
    elif kind == "sphere":
        params = {"R": s}
    elif kind == "ellipsoid":
        round_ = draw(st.booleans())
        params = {"a": s, "b": s if round_ else s * draw(ratio), "c": s * draw(ratio)}
    elif kind == "torus":
        params = {"c": s, "a": s * draw(st.floats(0.05, 0.9))}
    elif kind == "cone":
        a = draw(st.floats(0.2, 5.0))
        params = {"a": a, "b": a if draw(st.booleans()) else a * draw(ratio)}
    else:
        params = {"a": s, "b": s if draw(st.booleans()) else s * draw(ratio)}
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    rotation = q * np.sign(np.linalg.det(q))
    centre = rng.normal(size=3) * (params.get("R") or params.get("c") or s)
    return kind, params, rotation, centre, rng


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(surfaces())
def test_random_surfaces_keep_the_contract(case):
    kind, params, rotation, centre, rng = case
    surface, uv = recentred_surface(kind, params, rotation, centre, rng)
    pts = surface.point(uv)
    assert np.max(np.abs(surface.implicit(pts))) <= 1e-12 * surface.size + 1e-12 * np.max(
        np.abs(centre))
    back = surface.inverse(pts)
    diff = surface.domain().reduce(back - uv)
    assert np.max(np.abs(diff)) <= 1e-10 * max(1.0, np.max(np.abs(uv)), np.max(np.abs(centre)))
    s1, s2 = singular_values(surface.jacobian(uv))
    if surface.map_kind == "isometric":
        assert np.max(np.abs(s1 - 1)) < 1e-9 and np.max(np.abs(s2 - 1)) < 1e-9
    elif surface.map_kind == "conformal":
        assert np.max(s1 / s2 - 1) < 1e-9
