"""The geometric refinement's derivatives (meshmap.fitting.refine) against finite differences.

Independent reference: Richardson-extrapolated central differences of the shapes' own
:meth:`implicit` and of the residuals the Levenberg-Marquardt solve is handed (steps 1e-3
and 5e-4: truncation about 1e-12, rounding about 1e-13). Tolerances: 1e-8 of ``1 + |J|``,
where the coefficient differences of :func:`shape_columns` are measured at about 6e-11 and
the implicit values' own differences (what the Jacobian used before) at about 8e-10.
"""

from __future__ import annotations

import numpy as np
import pytest

from meshmap.fitting import refine
from meshmap.fitting.families import Model
from meshmap.fitting.rules import FAMILIES
from meshmap.surfaces import SURFACES

TOL = 1e-8


def _richardson(f, x: np.ndarray, h: float = 5e-4) -> np.ndarray:
    """(m, k) derivatives of ``f: (k,) -> (m,)`` at ``x``, from steps ``h`` and ``2 h``."""
    cols = []
    for i in range(len(x)):
        def cd(step):
            e = np.zeros(len(x))
            e[i] = step
            return (f(x + e) - f(x - e)) / (2 * step)
        cols.append((4 * cd(h) - cd(2 * h)) / 3)
    return np.column_stack(cols) if cols else np.zeros((len(f(x)), 0))


def _reference(f, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The derivatives and the rows where ``f`` is smooth at the steps' scale: where the
    extrapolation from steps four times larger agrees (a point near a kink, a torus' core
    circle or a cone's apex, is left out)."""
    want = _richardson(f, x)
    smooth = np.all(np.abs(want - _richardson(f, x, 2e-3)) < 1e-7, axis=1)
    assert np.count_nonzero(smooth) > 0.9 * len(smooth)
    return want, smooth


def _params(fam, rng) -> dict[str, float]:
    if fam.kind == "torus":  # the tube inside its ring
        return {"a": float(rng.uniform(0.3, 0.5)), "c": float(rng.uniform(1.0, 1.5))}
    return fam.full_params({k: float(rng.uniform(0.6, 1.8)) for k in fam.free})


@pytest.mark.parametrize("fam", FAMILIES, ids=[f.label for f in FAMILIES])
def test_shape_columns_are_the_derivatives_in_log_parameters(fam):
    rng = np.random.default_rng(7)
    params = _params(fam, rng)
    points = rng.normal(size=(3000, 3))
    points[:50] = 0.0  # the centre: w = 0 where b = 0, the value g there
    got = refine.shape_columns(fam, params, points)

    def implicit(logs):
        moved = fam.full_params({k: float(np.exp(v)) for k, v in zip(fam.free, logs)})
        return refine.make_shape(fam, moved).implicit(points)

    want, smooth = _reference(implicit, np.log([params[k] for k in fam.free]))
    assert got.shape == (len(points), len(fam.free))
    err = np.abs(got - want)[smooth] / (1 + np.abs(want[smooth]))
    assert np.max(err, initial=0.0) < TOL


@pytest.mark.parametrize("name, params", [(n, p) for n, cls in SURFACES.items()
                                          for p in cls.EXAMPLES])
def test_implicit_and_gradient_are_the_two_methods(name, params):
    shape = SURFACES[name](**params)
    points = np.random.default_rng(3).normal(scale=shape.size, size=(500, 3))
    value, gradient = shape.implicit_and_gradient(points)
    assert np.array_equal(value, shape.implicit(points), equal_nan=True)
    assert np.array_equal(gradient, shape.gradient(points), equal_nan=True)


def _captured(fam, exact: bool, rng):
    """The residual function, Jacobian and start a refinement hands its solver."""
    params = _params(fam, rng)
    angle = rng.normal(size=3)
    rotation = refine.rotation_matrix(angle)
    center = rng.normal(size=3) * 0.1
    shape = refine.make_shape(fam, params)
    # points near the posed surface (where a refinement works), in the world frame
    local = shape.nearest(rng.uniform(-1.5, 1.5, size=(400, 3)))
    local += rng.normal(scale=0.02, size=local.shape)
    q = local @ rotation.T + center
    seen = {}

    def solver(fun, x0, jac, **kw):
        seen.update(fun=fun, jac=jac, x0=np.array(x0))
        raise StopIteration

    model = Model(fam, params, rotation, center)
    original = refine.levenberg_marquardt
    refine.levenberg_marquardt = solver
    try:
        with pytest.raises(StopIteration):
            refine._lm(model, q, 10, exact)
    finally:
        refine.levenberg_marquardt = original
    return seen["fun"], seen["jac"], seen["x0"]


@pytest.mark.parametrize("exact", [False, True], ids=["first-order", "orthogonal"])
@pytest.mark.parametrize("fam", FAMILIES, ids=[f.label for f in FAMILIES])
def test_the_refinement_jacobian_is_the_residuals_derivative(fam, exact):
    """At the start (no rotation or translation yet), where the rotation columns ``n x q``
    are exact: every column, shape, rotation and translation, against the residuals'
    differences."""
    rng = np.random.default_rng(11)
    fun, jac, x0 = _captured(fam, exact, rng)
    got = jac(x0)
    want, smooth = _reference(fun, x0)
    err = np.abs(got - want)[smooth] / (1 + np.abs(want[smooth]))
    assert np.max(err) < TOL
