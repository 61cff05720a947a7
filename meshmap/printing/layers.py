"""Where the nozzle tip goes: the surface point moved out along +Z or along the normal, one
offset per layer, and the rule that refuses an offset surface that folds.

**Direction.** Along ``z`` every tip is ``point + d e_z``: the surface translated upwards,
which never folds. Along ``normal`` it is ``point + d b`` with ``b = s n``, the unit outward
normal ``n`` turned, for the whole path at once, towards the side the nozzle comes from:
``s = +1`` when the normals of the path point up on average (a dome: ``b`` is the outward
normal), ``s = -1`` when they point down (the inside of a bowl: ``b`` points into the bowl).
Offsets ``d`` are >= 0: layers build away from the surface, towards the nozzle.

**Folds.** The offset surface ``p + d b`` has differential ``(I - d S) dp``, with ``S`` the
shape operator of the surface for the normal ``b`` (``db = -S dp``); it folds where
``1 - d k = 0`` for a principal curvature ``k`` of ``S``, i.e. where the offset reaches the
radius of curvature ``1 / k`` of a surface curving towards ``b`` (a sphere seen from inside
folds at its centre, ``d = R``; seen from outside, ``k = -1/R``, it never folds). The
curvatures are computed at every sample from the chart: the second fundamental form
``II = -J^T [dn/du, dn/dv]`` from central differences of the normals, the first
``I = J^T J``, ``k`` the eigenvalues of ``I^-1 II``.

**Non-smooth surfaces.** A piecewise-linear surface (``Surface.smooth`` False, as a
triangulated one) is flat inside each triangle and has no normal on its edges: its radius of
curvature there is zero. Its offset surfaces along the normal tear across convex edges and
fold across concave ones at any offset, so a nonzero offset along the normal is refused on
it; offsets along ``z`` are exact on any surface.
"""

from __future__ import annotations

import numpy as np

from meshmap.errors import ParameterError
from meshmap.surface import Array, Surface

__all__ = ["build_direction", "check_folds", "principal_curvatures"]

#: Step of the central differences of the normals, relative to the surface's size.
CURVATURE_STEP = 1e-5


def build_direction(normals: Array, along: str) -> tuple[Array, float]:
    """(n, 3) unit directions of the offsets, and the sign ``s`` turning the outward
    normals towards the nozzle (1.0 along ``z``).

    >>> d, s = build_direction(np.array([[0.0, 0.6, -0.8]]), "normal")
    >>> d.tolist(), s
    ([[-0.0, -0.6, 0.8]], -1.0)
    """
    n = np.asarray(normals, dtype=np.float64)
    if along == "z":
        out = np.zeros_like(n)
        out[:, 2] = 1.0
        return out, 1.0
    sign = 1.0 if np.sum(n[:, 2]) >= 0 else -1.0
    return sign * n, sign


def principal_curvatures(surface: Surface, uv: Array, step: float | None = None) -> Array:
    """(n, 2) principal curvatures (smaller first) of a smooth surface at flat points ``uv``,
    for the outward normal (negative where the surface curves away from it, as a sphere's
    outside: ``-1/R``).

    Central differences of the normals over ``step`` (default :data:`CURVATURE_STEP` of the
    surface's size) in each flat coordinate; one-sided where a neighbour leaves the chart's
    domain; NaN where neither side is in it.

    >>> from meshmap import make_surface
    >>> k = principal_curvatures(make_surface("sphere", {"R": 2.0}), np.array([[0.3, -0.2]]))
    >>> bool(np.allclose(k, -0.5, atol=1e-8))
    True
    """
    uv = np.asarray(uv, dtype=np.float64).reshape(-1, 2)
    h = CURVATURE_STEP * surface.size if step is None else step
    _, n0, jac = surface.evaluate(uv)
    derivs = []
    for axis in (0, 1):
        e = np.zeros(2)
        e[axis] = h
        plus, minus = _normals_at(surface, uv + e), _normals_at(surface, uv - e)
        central = (plus - minus) / (2 * h)
        forward, backward = (plus - n0) / h, (n0 - minus) / h
        ok_p, ok_m = np.isfinite(plus).all(1), np.isfinite(minus).all(1)
        d = np.where((ok_p & ok_m)[:, None], central,
                     np.where(ok_p[:, None], forward, backward))
        derivs.append(d)
    dn = np.stack(derivs, axis=-1)  # (n, 3, 2)
    second = -np.einsum("nki,nkj->nij", jac, dn)
    second = 0.5 * (second + np.swapaxes(second, 1, 2))
    first = np.einsum("nki,nkj->nij", jac, jac)
    det_first = first[:, 0, 0] * first[:, 1, 1] - first[:, 0, 1] ** 2
    # I^-1 II, a 2x2 matrix whose eigenvalues are real (self-adjoint for I)
    trace = (first[:, 1, 1] * second[:, 0, 0] - 2 * first[:, 0, 1] * second[:, 0, 1]
             + first[:, 0, 0] * second[:, 1, 1]) / det_first
    det = (second[:, 0, 0] * second[:, 1, 1] - second[:, 0, 1] ** 2) / det_first
    root = np.sqrt(np.maximum(trace ** 2 / 4 - det, 0.0))
    return np.column_stack([trace / 2 - root, trace / 2 + root])


def _normals_at(surface: Surface, uv: Array) -> Array:
    """Normals at ``uv``; NaN outside the chart's domain."""
    out = np.full((len(uv), 3), np.nan)
    inside = surface.contains(uv)
    if np.any(inside):
        out[inside] = surface.evaluate(uv[inside])[1]
    return out


def check_folds(surface: Surface, uv: Array, points: Array, sign: float,
                offsets: list[float]) -> float:
    """Refuse offsets along the normal that reach a radius of curvature of the surface.

    Parameters
    ----------
    surface : Surface
    uv, points : (n, 2), (n, 3) float
        The samples, in flat and world coordinates.
    sign : float
        ``s`` of :func:`build_direction`: the offsets go along ``s n``.
    offsets : list of float
        The offsets of the layers, in order (>= 0).

    Returns
    -------
    float
        The smallest radius of curvature towards the offsets along the path (inf where the
        surface curves away everywhere).

    Raises
    ------
    ParameterError
        An offset at or beyond the radius of curvature at some sample (naming the layer, the
        sample and the radius), or a nonzero offset on a surface that is not smooth.
    """
    largest = max(offsets)
    if not surface.smooth:
        if largest > 0:
            raise ParameterError(
                f"the {surface.label} is not smooth: its normal jumps across its edges, so"
                " offset surfaces along it tear and fold there at any offset; use"
                " --offset-along z, or --z-offset 0 with one layer")
        return 0.0
    kappa = sign * principal_curvatures(surface, uv)
    towards = np.max(kappa, axis=1)  # the curvature towards the offsets, the larger one
    if not np.all(np.isfinite(towards)):
        i = int(np.argmin(np.isfinite(towards)))
        raise ParameterError(f"cannot tell the surface's curvature at sample {i}: it is at the"
                             " edge of the map's domain")
    radius = np.divide(1.0, towards, out=np.full_like(towards, np.inf), where=towards > 0)
    nearest = float(np.min(radius))
    if largest >= nearest:
        layer = next(k for k, d in enumerate(offsets) if d >= nearest)
        d = offsets[layer]
        i = int(np.argmax(d >= radius))
        where = ", ".join(f"{c:.6g}" for c in points[i])
        raise ParameterError(
            f"layer {layer + 1}'s offset {d:.6g} along the normal reaches the surface's"
            f" radius of curvature {radius[i]:.6g} at sample {i} ({where}): the offset"
            " surface folds there; use fewer layers, a thinner --layer-height, or"
            " --offset-along z")
    return nearest
