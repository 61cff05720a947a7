"""Geometric refinement: least squares on the orthogonal distance, for any family.

The residual of a point is its signed orthogonal distance to the posed surface, computed
exactly from the shape's nearest point (closed form or the quadric Lagrange root), so noisy,
partial scans are not biased the way algebraic fits are. Its derivatives are exact without
differentiating the nearest-point solver: with ``x*`` the foot point, ``n`` the unit normal
there and ``G`` the shape's implicit function (unit gradient on the surface), the envelope
theorem gives

* shape parameter ``t``: ``dr/dt = dG/dt (x*)`` at the fixed point ``x*``
  (:func:`shape_columns`: closed in the standard-form coefficients' central differences for
  the quadrics, a central difference of ``G`` for the others);
* rotation ``R = R0 exp([w]x)``: ``dr/dw = n x q`` (``q`` the point in local coordinates);
* translation of the centre by ``R0 tau``: ``dr/dtau = -n``.

Levenberg-Marquardt (:mod:`~meshmap.fitting.lm`) minimises the sum of squares, restarted
once from the solution so the rotation Jacobian is exact at the end. Outliers are handled by
trimming: after each solve the points farther than three robust standard deviations are
dropped and the fit repeated until the inlier set settles. The threshold never drops below a
floor, from the precision the coordinates carry
(:func:`~meshmap.fitting.pipeline.coordinate_precision`), so that on noise-free data the
rounding of the coordinates is not taken for noise to trim.
"""

from __future__ import annotations

import math

import numpy as np

from meshmap.analytic import Shape
from meshmap.errors import ParameterError
from meshmap.fitting import distances
from meshmap.fitting.algebraic import robust_scale
from meshmap.fitting.families import Family, Model
from meshmap.fitting.lm import levenberg_marquardt
from meshmap.numerics import rotate
from meshmap.surfaces import shape_class
from meshmap.surfaces.quadric import QuadricShape

Array = np.ndarray

#: Smallest inlier threshold, relative to the normalised size (1), whatever the precision of
#: the coordinates: float64 noise-free data.
FLOOR = 1e-9


def rotation_matrix(w: Array) -> Array:
    """``exp([w]x)``: the rotation by ``|w|`` about ``w`` (Rodrigues' formula)."""
    t = float(np.linalg.norm(w))
    if t < 1e-300:
        return np.eye(3)
    k = w / t
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + math.sin(t) * K + (1.0 - math.cos(t)) * (K @ K)


def make_shape(family: Family, params: dict[str, float]) -> Shape:
    """The standard-form shape of ``family`` with these parameters."""
    return shape_class(family.kind)(**params)


def signed_distance(shape: Shape, local: Array,
                    exact: bool = True) -> tuple[Array, Array, Array]:
    """Signed orthogonal distances of local points, their foot points and unit normals
    (:meth:`Shape.signed_distance <meshmap.analytic.Shape.signed_distance>`).

    With ``exact=False`` the first-order distance (the scaled implicit value, Sampson's
    distance for quadrics) at the points themselves, and its gradient: no nearest points.
    """
    if not exact:
        value, gradient = shape.implicit_and_gradient(local)
        return value, local, gradient
    return distances.shape_distance(shape, local)  # the shape's own, by faster paths


def residuals(model: Model, q: Array, exact: bool = True) -> Array:
    """Signed orthogonal (or first-order) distances of points ``q`` to ``model``.

    Parameters no surface has (a fit that ran off) give infinite distances.
    """
    try:
        with np.errstate(all="ignore"):
            shape = make_shape(model.family, model.params)
            local = model.to_local(q)
            r, foot, _ = signed_distance(shape, local, exact)
    except (ParameterError, ArithmeticError):
        return np.full(len(q), np.inf)
    if shape.TWO_PARTS:
        # one nappe or sheet is the surface (the one holding most points, as meshmap's charts
        # cover one): points nearest the other are outliers, not evidence for it
        side = foot[:, 2] > 0
        major = np.count_nonzero(side) >= len(side) / 2
        r = np.where(side == major, r, np.inf)
    return r


def thickness(model: Model, q: Array) -> Array:
    """Distance through the surface along the normal at the foot points of ``q``.

    A fit can fold around the noise of a flat patch: a pancake spheroid, the two sheets of a
    hyperboloid or the two nappes of a flat cone hug the cloud from both sides and so fit the
    noise better than the plane. Along the normal at a foot point ``x`` (``g(x) = 0``,
    ``w = D x + b``) the quadric is met again at ``t = 2 |w| / |n^T D n|``: that chord is
    the local thickness (infinite where the normal never meets the surface again, and for
    cones and two-sheet hyperboloids, whose other part is not fitted). A torus' is its
    tube's diameter.
    """
    shape = make_shape(model.family, model.params)
    local = model.to_local(q)
    if model.family.kind == "torus":
        return np.full(len(q), 2 * model.params["a"])
    if shape.TWO_PARTS or not isinstance(shape, QuadricShape):
        # the other nappe or sheet is not part of the fitted surface (see residuals)
        return np.full(len(q), np.inf)
    d, b, _ = shape.coefficients_local()
    with np.errstate(all="ignore"):
        foot = distances.shape_distance(shape, local)[1]
        w = d * foot + b
        nw = np.linalg.norm(w, axis=1)
        n = w / nw[:, None]
        curv = np.abs(np.sum(d * n * n, axis=1))
        return np.where(curv > 0, 2 * nw / curv, np.inf)


#: Step of the central differences in the logarithm of a shape parameter.
STEP = 1e-6


def shape_columns(family: Family, params: dict[str, float], points: Array) -> Array:
    """Derivatives of the shape's implicit value at fixed local ``points`` in the logarithm
    of each free parameter (its ties moving with it), (n, k).

    Central differences of :data:`STEP`: of the standard-form coefficients where the implicit
    value is ``g / |grad g|`` (it is a closed form in them,
    :meth:`~meshmap.surfaces.quadric.QuadricShape.implicit_derivatives`), else of the
    implicit values. A parameter whose step leaves the family's range gets zeros.
    """
    shape = make_shape(family, params)
    steps = []
    for name in family.free:
        up, down = dict(params), dict(params)
        for nm in [name, *[t for t, s in family.ties.items() if s == name]]:
            up[nm] = params[nm] * math.exp(STEP)
            down[nm] = params[nm] * math.exp(-STEP)
        try:
            with np.errstate(all="ignore"):
                steps.append((make_shape(family, up), make_shape(family, down)))
        except (ParameterError, ArithmeticError):
            steps.append(None)
    if shape.scaled_quadric:
        change = np.zeros((len(steps), 7))
        for i, pair in enumerate(steps):
            if pair is not None:
                (du, bu, cu), (dd, bd, cd) = (s.coefficients_local() for s in pair)
                change[i] = np.concatenate([du - dd, bu - bd, [cu - cd]]) / (2 * STEP)
        with np.errstate(all="ignore"):
            return shape.implicit_derivatives(points, change[:, :3], change[:, 3:6],
                                              change[:, 6])
    out = np.zeros((len(points), len(steps)))
    for i, pair in enumerate(steps):
        if pair is not None:
            with np.errstate(all="ignore"):
                out[:, i] = (pair[0].implicit(points) - pair[1].implicit(points)) / (2 * STEP)
    return out


def _lm(model: Model, q: Array, max_nfev: int, exact: bool) -> tuple[Model, float]:
    fam = model.family
    names = fam.free
    rot_mask = np.array(fam.rotation_free)
    tr_mask = np.array(fam.translation_free)
    k, nr = len(names), int(rot_mask.sum())
    R0, c0 = model.rotation, model.center
    theta0 = np.concatenate([np.log([model.params[n] for n in names]),
                             np.zeros(nr + int(tr_mask.sum()))])
    cache: dict = {}
    big = np.full(len(q), 1e3)

    def unpack(theta: Array):
        with np.errstate(over="ignore"):
            params = fam.full_params(dict(zip(names, np.exp(theta[:k]))))
        w = np.zeros(3)
        w[rot_mask] = theta[k:k + nr]
        tau = np.zeros(3)
        tau[tr_mask] = theta[k + nr:]
        R = R0 @ rotation_matrix(w) if nr else R0
        return params, R, c0 + R0 @ tau

    def evaluate(theta: Array):
        key = theta.tobytes()
        if key not in cache:
            cache.clear()
            params, R, c = unpack(theta)
            local = rotate(R.T, q - c)
            try:
                with np.errstate(all="ignore"):
                    shape = make_shape(fam, params)
                    r, foot, n = signed_distance(shape, local, exact)
            except (ParameterError, ArithmeticError):
                cache[key] = None
                return None
            cache[key] = (params, local, foot, n, r)
        return cache[key]

    def fun(theta: Array) -> Array:
        got = evaluate(theta)
        if got is None:
            return big
        r = got[4]
        return np.where(np.isfinite(r), r, 1e3)

    def jac(theta: Array) -> Array:
        got = evaluate(theta)
        if got is None:
            return np.eye(len(q), len(theta))
        params, local, foot, n, _ = got
        shape_part = shape_columns(fam, params, foot)
        J = np.empty((len(q), len(theta)))
        J[:, :k] = shape_part
        col = k
        for i in range(3):  # (n x q)_i, the rotation's columns
            if rot_mask[i]:
                j, m = (i + 1) % 3, (i + 2) % 3
                J[:, col] = n[:, j] * local[:, m] - n[:, m] * local[:, j]
                col += 1
        for i in range(3):
            if tr_mask[i]:
                J[:, col] = -n[:, i]
                col += 1
        return np.where(np.isfinite(J), J, 0.0)

    if len(theta0) == 0 or len(q) < len(theta0):
        return model, float(np.sqrt(np.mean(fun(theta0) ** 2)))
    sol = levenberg_marquardt(fun, theta0, jac, max_nfev=max_nfev)
    params, R, c = unpack(sol.x)
    out = Model(fam, params, R, c)
    return out, float(np.sqrt(np.mean(sol.fun ** 2)))


def refine(model: Model, q: Array, max_nfev: int = 40, exact: bool = True) -> Model:
    """Least-squares distance fit of ``model`` to the points ``q`` (no trimming).

    ``exact=False`` fits the first-order distance instead (no nearest points: fast, and
    exact for noise-free data; biased by about sigma^2 x curvature with noise).
    """
    for _ in range(2 if exact else 1):  # the restart makes the rotation Jacobian exact
        model, _ = _lm(model, q, max_nfev, exact)
    return model


def inlier_threshold(r: Array, floor: float = FLOOR) -> float:
    """Three robust standard deviations of the finite residuals ``r``, at least ``floor``."""
    return max(3.0 * robust_scale(r[np.isfinite(r)]), floor)


def refine_trimmed(model: Model, q: Array, start_mask: Array | None = None,
                   rounds: int = 5, max_nfev: int = 40, exact: bool = True,
                   floor: float = FLOOR) -> tuple[Model, Array, Array]:
    """Alternate orthogonal-distance fits and trimming at three robust standard deviations.

    Parameters
    ----------
    model : Model
        The start.
    q : (n, 3) float
        Normalised points.
    start_mask : (n,) bool, optional
        The first inliers (default: those of ``model``).
    rounds : int
        Most fit-and-trim rounds.
    max_nfev : int
        Evaluations of each Levenberg-Marquardt solve.
    exact : bool
        Orthogonal distances (True) or first-order ones.
    floor : float
        Smallest threshold (normalised units): the precision of the coordinates, below which
        distances are rounding, not noise (:data:`FLOOR` at least).

    Returns
    -------
    model : Model
    residuals : (n,) float
        Signed distances of all of ``q``.
    inliers : (n,) bool
    """
    floor = max(floor, FLOOR)
    r = residuals(model, q, exact)
    if start_mask is None:  # the current model's inliers
        mask = np.abs(r) <= inlier_threshold(r, floor)
    else:
        mask = start_mask.copy()
    for _ in range(rounds):
        if np.count_nonzero(mask) <= model.family.dof + 1:
            break
        model = refine(model, q[mask], max_nfev, exact)
        r = residuals(model, q, exact)
        tau = inlier_threshold(r, floor)
        new = np.abs(r) <= tau
        if np.array_equal(new, mask):
            break
        mask = new
    return model, r, mask
