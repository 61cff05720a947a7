"""Property tests: random parameters, poses and chart centres (hypothesis), every family.

The contract suite checks fixed examples tightly; this one draws sizes over five orders of
magnitude and, through each family's own ``random_params``, shapes from nearly round to
strongly elongated, with the same tolerances on the implicit equation (1e-12 of the size),
the inverse (1e-10) and the declared kind.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from recentred import recentred_surface

from meshmap import singular_values
from meshmap.surfaces import SURFACES

size = st.floats(0.01, 1000.0)


class _Draws:
    """``uniform(lo, hi)`` from hypothesis: what each Shape's ``random_params`` calls."""

    def __init__(self, draw) -> None:
        self._draw = draw

    def uniform(self, lo: float, hi: float) -> float:
        return self._draw(st.floats(lo, hi))


@st.composite
def surfaces(draw, kind: str):
    s = draw(size)
    params = SURFACES[kind].random_params(s, _Draws(draw))
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    rotation = q * np.sign(np.linalg.det(q))
    centre = rng.normal(size=3) * (params.get("R") or params.get("c") or s)
    return kind, params, rotation, centre, rng


def test_every_family_draws_its_parameters():
    """Each registered family says how to draw random parameters (all of them positive)."""
    rng = np.random.default_rng(0)
    for kind, cls in SURFACES.items():
        params = cls.random_params(2.0, rng)
        assert all(v > 0 for v in params.values()), kind
        cls(**params)  # a surface of the family


@pytest.mark.parametrize("kind", list(SURFACES))
@settings(max_examples=22, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data())
def test_random_surfaces_keep_the_contract(kind, data):
    kind, params, rotation, centre, rng = data.draw(surfaces(kind))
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
