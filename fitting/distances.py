"""Exact orthogonal distances to the quadrics without a closed form, fast.

The nearest point of ``p`` on ``x^T diag(d) x + 2 b.x + c = 0`` is ``x(mu) = (p - mu b) /
(1 + mu d)`` at the root of ``g(x(mu)) = 0``; on the interval where every ``1 + mu d_i > 0``
that root is unique and is the global minimiser of the distance
(:func:`meshmap.numerics.quadric_nearest`), and the signed distance is ``mu |w|``, ``w =
D x + b`` (as ``p - x = mu w``). :func:`meshmap.numerics.quadric_nearest` brackets the root
from ``mu = 0`` to 1e-15 and compacts its active set at every step; here, for the millions of
points of a fit's final pass:

* Newton's method starts from the first Newton step, ``mu = g / (2 |w|^2)`` at ``p``: the
  first-order (Sampson) distance along the normal, within ``O(kappa r^2)`` of the root for a
  point at distance ``r`` near the surface, and Halley's method (cubic) follows, so that
  two steps reach rounding;
* the arithmetic is written out by coordinate on 1-D columns (no ``(n, 3)`` temporaries or
  reductions over a last axis of length 3), on the whole chunk for :data:`FULL_STEPS` steps,
  then on the few points left (outliers far from the surface) for up to :data:`MORE_STEPS`;
* a root is **accepted** only when the last step moved the distance by at most
  :data:`TOLERANCE` of ``size + |r|`` and every ``1 + mu d_i`` is at least :data:`MARGIN`
  (inside the interval of the unique root, away from its poles, where ``x(mu)`` loses
  digits). Every other point (a point near an axis, a ridge or a focal point, the centre of
  an ellipsoid, a root that did not converge) gets the shape's own exact solver
  (:meth:`Shape.signed_distance <meshmap.analytic.Shape.signed_distance>`, with its
  polishing of tied nearest points).

An accepted root satisfies the Lagrange conditions ``p - x = mu w`` exactly by construction and
``g(x) = 0`` to the tolerance, inside the interval of uniqueness: it is the same nearest point
the shape's solver finds. Measured against that solver (``tests/test_fit_distances.py``, every
family, points near and far, on axes and ridges): the distances agree to 1e-12 of the size.
"""

from __future__ import annotations

import math

import numpy as np

from meshmap.analytic import Shape
from meshmap.surfaces.quadric import QuadricShape

Array = np.ndarray

#: Halley steps on every point of a chunk, then on the points not yet accepted.
FULL_STEPS = 2
MORE_STEPS = 8
#: A root is accepted when its last step moved the distance by at most this times
#: ``size + |r|``: Halley's method converges cubically, so the error left after that step
#: is of the order of the cube (measured: below 1e-15 of the size).
TOLERANCE = 1e-9
#: ... and every ``1 + mu d_i`` is at least this (away from the poles of ``x(mu)``).
MARGIN = 0.02


def iterative(shape: Shape) -> bool:
    """Whether the shape's exact distance is an iterative root (this module's fast path): the
    quadrics other than the plane, the sphere and the circular cylinder and cone, which have
    closed forms."""
    if not isinstance(shape, QuadricShape):
        return False
    if shape.name in ("cylinder", "cone"):
        return not shape.circular
    return type(shape).signed_distance is Shape.signed_distance


def _evaluate(cols: tuple[Array, Array, Array], d: Array, b: Array, c: float,
              mu: Array | None) -> tuple[Array, Array, Array, Array, Array]:
    """``g``, ``S``, ``T``, ``U`` and ``|w|^2`` at ``mu`` (None: 0), with ``g' = -2 S``,
    ``g'' = 6 T`` and ``d|w|^2 / dmu = -2 U``: ``S = sum w_i^2 / (1 + mu d_i)``, ``T = sum
    d_i w_i^2 / (1 + mu d_i)^2``, ``U = sum d_i w_i^2 / (1 + mu d_i)`` (``dx_i / dmu = -w_i /
    (1 + mu d_i)``, ``dw_i / dmu = d_i dx_i``)."""
    n = len(cols[0])
    g = np.full(n, float(c))
    s = np.zeros(n)
    t = np.zeros(n)
    u = np.zeros(n)
    ww = np.zeros(n)
    for i in range(3):
        if d[i] == 0 and b[i] == 0:
            continue
        xi = cols[i] if (b[i] == 0 or mu is None) else cols[i] - mu * b[i]
        inv = None if (d[i] == 0 or mu is None) else 1.0 / (1.0 + mu * d[i])
        if inv is not None:
            xi = xi * inv
        wi = d[i] * xi + b[i] if b[i] != 0 else d[i] * xi
        g += (wi + b[i]) * xi if b[i] != 0 else wi * xi
        q = wi * wi
        ww += q
        si = q if inv is None else q * inv
        s += si
        if d[i] != 0:
            dsi = d[i] * si
            u += dsi
            t += dsi if inv is None else dsi * inv
    return g, s, t, u, ww


def _roots(cols: tuple[Array, Array, Array], d: Array, b: Array, c: float, size: float,
           steps: int, mu: Array | None = None) -> tuple[Array, Array, Array]:
    """Halley's method on ``mu`` for the points ``cols`` (x, y, z columns), from ``mu`` or
    the first-order start: ``(mu, |w|, ok)``, ``ok`` where the root is accepted (module
    doc)."""
    with np.errstate(all="ignore"):
        if mu is None:
            g, s, _, _, ww = _evaluate(cols, d, b, c, None)
            mu = g / (2.0 * s)  # Newton's first step from mu = 0: the first-order distance
        moved = np.full(len(mu), np.inf)
        step = np.zeros(len(mu))
        for _ in range(steps):
            g, s, t, u, ww = _evaluate(cols, d, b, c, mu)
            step = g / (2.0 * s)  # Newton's step, then Halley's correction of it
            factor = 1.0 - 1.5 * step * t / s
            step = np.where(factor > 0.5, step / factor, step)
            mu = mu + step
            moved = np.abs(step) * np.sqrt(ww)
            if not np.any(moved > TOLERANCE * size):  # NaN (a point on an axis) is not
                break  # waited for: it goes to the shape's solver
        # |w| at the new mu, to second order in the last step
        nw = np.sqrt(np.maximum(ww - 2.0 * step * u, 0.0))
        ok = moved <= TOLERANCE * (size + np.abs(mu) * nw)
        for i in range(3):
            if d[i] != 0:
                ok &= 1.0 + mu * d[i] >= MARGIN
    return mu, nw, ok


def _solve(cols: tuple[Array, Array, Array], d: Array, b: Array, c: float,
           size: float) -> tuple[Array, Array, Array]:
    """``(mu, |w|, ok)`` for every point: :data:`FULL_STEPS` on all, more on those left."""
    mu, nw, ok = _roots(cols, d, b, c, size, FULL_STEPS)
    left = np.flatnonzero(~ok)
    if len(left):
        got = _roots(tuple(col[left] for col in cols), d, b, c, size, MORE_STEPS, mu[left])
        mu[left], nw[left], ok[left] = got
    return mu, nw, ok


def _columns(local: Array) -> tuple[Array, Array, Array]:
    cols = np.ascontiguousarray(np.asarray(local, dtype=np.float64).reshape(-1, 3).T)
    return cols[0], cols[1], cols[2]


def distances(shape: QuadricShape, cols: tuple[Array, Array, Array],
              defer: bool = False) -> Array | tuple[Array, Array]:
    """Signed orthogonal distances of local points given as x, y, z columns (sign of
    :meth:`~meshmap.analytic.Shape.implicit`: positive outside).

    With ``defer`` the points the fast roots do not accept are left to the caller:
    ``(r, rejected)``, ``r`` undefined at the indices ``rejected`` (one call of the shape's
    solver for all the chunks of a pass costs far less than one per chunk: its iterations
    are Python loops whatever the number of points).
    """
    d, b, c = shape.coefficients_local()
    size = float(shape.size)
    mu, nw, ok = _solve(cols, d, b, c, size)
    with np.errstate(all="ignore"):
        r = mu * nw
    bad = np.flatnonzero(~ok)
    if defer:
        return r, bad
    if len(bad):
        local = np.column_stack([col[bad] for col in cols])
        r[bad] = shape.signed_distance(local)[0]
    return r


def signed_distance(shape: QuadricShape, local: Array) -> tuple[Array, Array, Array]:
    """Signed orthogonal distances, nearest points and unit normals of (n, 3) local points:
    :meth:`Shape.signed_distance <meshmap.analytic.Shape.signed_distance>` by the fast path
    (module doc), for a shape where :func:`iterative` holds."""
    cols = _columns(local)
    d, b, c = shape.coefficients_local()
    size = float(shape.size)
    mu, _, ok = _solve(cols, d, b, c, size)
    foot = np.empty((len(mu), 3))
    normal = np.empty((len(mu), 3))
    with np.errstate(all="ignore"):
        for i in range(3):
            xi = cols[i] - mu * b[i] if b[i] != 0 else cols[i]
            foot[:, i] = xi / (1.0 + mu * d[i]) if d[i] != 0 else xi
            normal[:, i] = d[i] * foot[:, i] + b[i]
        nw = np.sqrt(normal[:, 0] ** 2 + normal[:, 1] ** 2 + normal[:, 2] ** 2)
        normal /= nw[:, None]
        r = mu * nw
    bad = np.flatnonzero(~ok)
    if len(bad):
        r[bad], foot[bad], normal[bad] = shape.signed_distance(np.column_stack(
            [col[bad] for col in cols]))
    return r, foot, normal


def _closed_form(shape: Shape, cols: tuple[Array, Array, Array]) -> Array | None:
    """The closed-form signed distances of the plane, sphere, circular cylinder and cone and
    torus from x, y, z columns (what their ``signed_distance`` computes, to rounding), or
    None for the other shapes."""
    x, y, z = cols
    name, p = shape.name, shape.params
    if name == "plane":
        return z.copy()
    if name == "sphere":
        return np.sqrt(x * x + y * y + z * z) - p["R"]
    if name == "torus":
        rho = np.sqrt(x * x + y * y) - p["c"]
        return np.sqrt(rho * rho + z * z) - p["a"]
    if name in ("cylinder", "cone") and shape.circular:
        rho = np.sqrt(x * x + y * y)
        if name == "cylinder":
            return rho - p["a"]
        alpha = math.atan(p["a"])
        return rho * math.cos(alpha) - np.abs(z) * math.sin(alpha)
    return None


def column_distances(shape: Shape, cols: tuple[Array, Array, Array],
                     defer: bool = False) -> Array | tuple[Array, Array]:
    """Signed orthogonal distances of local points given as x, y, z columns, for any shape:
    a closed form, the fast roots (:func:`distances`, whose ``defer`` this passes on: then
    ``(r, rejected)``) or the shape's own :meth:`~meshmap.analytic.Shape.signed_distance`."""
    if iterative(shape):
        return distances(shape, cols, defer)
    r = _closed_form(shape, cols)
    if r is None:
        r = shape.signed_distance(np.column_stack(cols))[0]
    return (r, np.zeros(0, dtype=np.intp)) if defer else r


def _closed_form_full(shape: Shape, local: Array) -> tuple[Array, Array, Array] | None:
    """Distances, nearest points and unit normals of (n, 3) local points by the closed forms
    of the circular cone, sphere, circular cylinder and torus, written by columns (what their
    ``signed_distance`` computes, to rounding); None for other shapes, and for any set of
    points holding one on an axis (or the torus' centre circle), which the shape's own code
    treats specially."""
    name, p = shape.name, shape.params
    if name not in ("sphere", "torus") and not (
            name in ("cylinder", "cone") and shape.circular):
        return None
    x, y, z = _columns(local)
    rho = np.sqrt(x * x + y * y)
    if not np.all(rho > 0):
        return None
    cx, cy = x / rho, y / rho
    foot = np.empty((len(x), 3))
    normal = np.empty((len(x), 3))
    if name == "cone":  # the generator on the side of z: (sin a, +-cos a) in (rho, z)
        alpha = math.atan(p["a"])
        sa, ca = math.sin(alpha), math.cos(alpha)
        up = z >= 0
        t = rho * sa + np.abs(z) * ca
        foot[:, 0], foot[:, 1] = t * sa * cx, t * sa * cy
        foot[:, 2] = np.where(up, t * ca, -t * ca)
        normal[:, 0], normal[:, 1] = ca * cx, ca * cy
        normal[:, 2] = np.where(up, -sa, sa)
        r = rho * ca - np.abs(z) * sa
    elif name == "cylinder":
        normal[:, 0], normal[:, 1], normal[:, 2] = cx, cy, 0.0
        foot[:, 0], foot[:, 1], foot[:, 2] = p["a"] * cx, p["a"] * cy, z
        r = rho - p["a"]
    elif name == "sphere":
        dist = np.sqrt(rho * rho + z * z)
        normal[:, 0], normal[:, 1], normal[:, 2] = x / dist, y / dist, z / dist
        foot[:] = p["R"] * normal
        r = dist - p["R"]
    else:  # torus: from the nearest point of the centre circle, a towards p
        dr = rho - p["c"]
        dist = np.sqrt(dr * dr + z * z)
        if not np.all(dist > 0):
            return None
        t, s = dr / dist, z / dist
        normal[:, 0], normal[:, 1], normal[:, 2] = t * cx, t * cy, s
        ring = p["c"] + p["a"] * t
        foot[:, 0], foot[:, 1], foot[:, 2] = ring * cx, ring * cy, p["a"] * s
        r = dist - p["a"]
    return r, foot, normal


def shape_distance(shape: Shape, local: Array) -> tuple[Array, Array, Array]:
    """:meth:`Shape.signed_distance <meshmap.analytic.Shape.signed_distance>` of (n, 3) local
    points (distances, nearest points, unit normals), by the fast paths of this module where
    they apply: the roots of :func:`signed_distance`, the closed forms by columns."""
    if iterative(shape):
        return signed_distance(shape, local)
    got = _closed_form_full(shape, local)
    return shape.signed_distance(local) if got is None else got
