"""Parameters of a surface in standard position from points on it (linear least squares).

``meshmap spline points.csv --surface cone`` needs the cone's ``a`` (and ``b``) when the user
does not give them. The points are assumed to lie, approximately, on a surface of the family
in its **standard position** (the forms of :mod:`meshmap.surfaces`); nothing here finds a pose.
Every family's equation is linear in some function of its parameters, so one small
least-squares solve gives them:

==============  ==============================================  ==============================
family          equation solved                                 unknowns
==============  ==============================================  ==============================
plane           ``z = 0``                                       none
sphere          ``R^2 = |p|^2``                                 ``R^2`` (the mean of ``|p|^2``)
cylinder        ``x^2 A + y^2 B = 1``                           ``A = 1/a^2``, ``B = 1/b^2``
cone            ``x^2 A + y^2 B = z^2``                         ``A``, ``B``
paraboloid      ``x^2 A + y^2 B = z``                           ``A``, ``B``
ellipsoid       ``x^2 A + y^2 B + z^2 C = 1``                   ``A``, ``B``, ``C = 1/c^2``
torus           ``x^2 + y^2 + z^2 = 2 rho c + k``               ``c``, ``k = a^2 - c^2``
hyperboloids    ``x^2 A + y^2 B - z^2 C = 1`` (one sheet),      ``A``, ``B``, ``C``
                ``= -1`` (two sheets)
saddle          ``x^2 A - y^2 B = z`` (hyperbolic paraboloid)   ``A``, ``B``
==============  ==============================================  ==============================

with ``rho = sqrt(x^2 + y^2)``. Fixed parameters move to the right-hand side (a torus with a
fixed ``a`` is the one non-linear case: one cubic). The columns are scaled to unit length
before the solve, and a system whose scaled singular values say it determines nothing (too
few points, all at one place or on one line, all with ``y = 0`` for an elliptic ``b``, ...)
raises :class:`~meshmap.errors.ParameterError`, as do results no surface of the family has
(``1/a^2 <= 0``, a torus with ``a >= c``). :func:`estimate_report` adds how far the points are
from the surface found, so nothing wrong passes silently.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np
from numpy.typing import ArrayLike, NDArray

from meshmap.build import make_surface
from meshmap.errors import InputError, ParameterError
from meshmap.surfaces import shape_class

Array = NDArray[np.float64]

__all__ = ["estimate_params", "estimate_report"]

#: Families whose ``b`` defaults to ``a`` (circular when equal).
_RADIAL = ("cylinder", "cone", "paraboloid")
#: Quadric families solved as ``sum_j feature_j / param_j^2 = rhs``: the coordinate axis each
#: parameter goes with (its feature is that coordinate squared).
_AXES = {
    "cylinder": {"a": 0, "b": 1},
    "cone": {"a": 0, "b": 1},
    "paraboloid": {"a": 0, "b": 1},
    "ellipsoid": {"a": 0, "b": 1, "c": 2},
    "hyperboloid-one-sheet": {"a": 0, "b": 1, "c": 2},
    "hyperboloid-two-sheets": {"a": 0, "b": 1, "c": 2},
    "hyperbolic-paraboloid": {"a": 0, "b": 1},
}
#: Parameters whose feature enters the equation with a minus sign (``- z^2 / c^2``).
_NEGATIVE = {
    "hyperboloid-one-sheet": ("c",),
    "hyperboloid-two-sheets": ("c",),
    "hyperbolic-paraboloid": ("b",),
}
#: ``a`` and ``b`` closer than this (relative) are returned as one ``a`` (circular).
CIRCULAR_RTOL = 1e-9
#: Scaled singular values below this fraction of the largest mean the points determine nothing.
_RCOND = 1e-10
#: Coordinates below this fraction of the points' extent count as zero.
_ZERO = 1e-8


def _join(names: list[str]) -> str:
    """``["a", "b", "c"]`` -> ``"a, b and c"``."""
    return names[0] if len(names) == 1 else ", ".join(names[:-1]) + " and " + names[-1]


def _check_points(points: ArrayLike) -> Array:
    try:
        p = np.asarray(points, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError("points must be numbers") from None
    if p.ndim != 2 or p.shape[1] != 3:
        raise InputError(f"expected `points` to have shape (n, 3), got {p.shape}")
    if not np.all(np.isfinite(p)):
        raise InputError("points must be finite (drop the rows with NaN or infinite values)")
    return p


def _check_fixed(kind: str, fixed: Mapping[str, float] | None) -> dict[str, float]:
    cls = shape_class(kind)
    known = [spec.name for spec in cls.PARAMS]
    out: dict[str, float] = {}
    for name, value in dict(fixed or {}).items():
        if name not in known:
            expected = ", ".join(known) or "none"
            raise ParameterError(
                f"{kind}: unknown parameter {name!r} to fix (parameters: {expected})"
            )
        try:
            number = float(value)
        except (TypeError, ValueError):
            raise ParameterError(
                f"{kind}: fixed parameter {name} must be a number, got {value!r}"
            ) from None
        if not (math.isfinite(number) and number > 0):
            raise ParameterError(f"{kind}: fixed parameter {name} must be > 0 (got {number:g})")
        out[name] = number
    return out


def _not_like(kind: str, why: str) -> ParameterError:
    equation = shape_class(kind).equation.split(" (")[0]
    return ParameterError(
        f"the points do not look like a {kind} in standard position ({equation}): {why}"
    )


def _why_degenerate(kind: str, p: Array, extent: float) -> str:
    """Plain words for why ``p`` cannot determine the parameters of ``kind``."""
    if np.max(np.ptp(p, axis=0)) <= 1e-12 * extent:
        return f"all {len(p)} points are at one place"
    s = np.linalg.svd(p - p.mean(axis=0), compute_uv=False)
    if s[1] <= 1e-9 * s[0]:
        return "all points lie on one straight line"
    if kind in _AXES:
        s = np.linalg.svd(p[:, :2], compute_uv=False)
        if s[1] <= 1e-9 * s[0]:
            return "all points lie in one plane through the z axis"
    if kind == "torus":
        rho = np.hypot(p[:, 0], p[:, 1])
        if np.ptp(rho) <= _ZERO * extent:
            return "all points are at the same distance from the z axis"
    return "their positions do not separate the unknowns"


def _solve(kind: str, names: list[str], columns: list[Array], rhs: Array, p: Array) -> Array:
    """Least-squares ``columns @ x = rhs`` with the columns scaled to unit length, checked."""
    n, k = len(p), len(columns)
    if n < k:
        raise ParameterError(
            f"{kind}: estimating {_join(names)} needs at least {k} points, got {n}"
        )
    extent = float(np.max(np.abs(p)))
    matrix = np.column_stack(columns)
    norms = np.linalg.norm(matrix, axis=0)
    reason = None
    if np.any(norms == 0):
        reason = _why_degenerate(kind, p, extent)
    else:
        x, _, rank, sv = np.linalg.lstsq(matrix / norms, rhs, rcond=None)
        if rank < k or sv[-1] < _RCOND * sv[0]:
            reason = _why_degenerate(kind, p, extent)
    if reason is not None:
        raise ParameterError(
            f"{kind}: the points cannot determine {_join(names)}: {reason}; give points"
            " spread over the surface, or fix the parameters you know"
        )
    return x / norms


def _close(x: float, y: float) -> bool:
    return abs(x - y) <= CIRCULAR_RTOL * max(abs(x), abs(y))


def _quadric(kind: str, p: Array, fixed: dict[str, float], extent: float) -> dict[str, float]:
    """Quadric families: ``sum_j coordinate_j^2 / param_j^2 = rhs`` (see the module table)."""
    axes = _AXES[kind]
    sq = p * p
    if kind == "cone":
        base = sq[:, 2].copy()
    elif kind in ("paraboloid", "hyperbolic-paraboloid"):
        base = p[:, 2].copy()
    elif kind == "hyperboloid-two-sheets":
        base = -np.ones(len(p))
    else:
        base = np.ones(len(p))
    sign = {n: -1.0 if n in _NEGATIVE.get(kind, ()) else 1.0 for n in axes}
    free = [name for name in axes if name not in fixed]
    if len(p) < len(free):
        raise ParameterError(
            f"{kind}: estimating {_join(free)} needs at least {len(free)} points,"
            f" got {len(p)}"
        )
    for name in free:
        axis = axes[name]
        if np.max(np.abs(p[:, axis])) <= _ZERO * extent:
            coord = "xyz"[axis]
            raise ParameterError(
                f"{kind}: the points determine nothing about {name}: all have {coord} = 0;"
                f" add points away from {coord} = 0, or fix {name}"
            )

    def fit(groups: list[list[str]], known: dict[str, float]) -> dict[str, float]:
        """Solve for one value per group of equal parameters, the ``known`` ones moved over."""
        if not groups:
            return dict(known)
        rhs = base - sum(
            (sign[n] * sq[:, axes[n]] / v**2 for n, v in known.items()), np.zeros(len(p))
        )
        columns = [sum(sign[n] * sq[:, axes[n]] for n in group) for group in groups]
        labels = [" = ".join(group) for group in groups]
        w = _solve(kind, labels, columns, rhs, p)
        out = dict(known)
        for label, group, wj in zip(labels, groups, w):
            if not wj > 0:
                raise _not_like(kind, f"the least-squares fit gives 1/{label}^2 = {wj:.3g} <= 0")
            out.update({n: 1.0 / math.sqrt(wj) for n in group})
        return out

    params = fit([[n] for n in free], fixed)
    # Axes that agree to CIRCULAR_RTOL are made exactly equal (the surfaces' exact fast paths:
    # circular sections, spheroids): refit with them tied, or set to the fixed one's value.
    if _close(params["a"], params["b"]) and free:
        tied = ["a", "b"]
        if kind == "ellipsoid" and _close(params["c"], params["a"]) and _close(
            params["c"], params["b"]
        ):
            tied.append("c")
        pinned = [n for n in tied if n in fixed]
        known = dict(fixed)
        if pinned:
            known.update({n: fixed[pinned[0]] for n in tied if n not in fixed})
            groups = [[n] for n in free if n not in tied]
        else:
            groups = [tied] + [[n] for n in free if n not in tied]
        params = fit(groups, known)
    if kind in _RADIAL and params["a"] == params["b"]:
        return {"a": params["a"]}
    return {name: params[name] for name in axes}


def _torus(p: Array, fixed: dict[str, float]) -> dict[str, float]:
    rho = np.hypot(p[:, 0], p[:, 1])
    r2 = np.einsum("ij,ij->i", p, p)
    if "c" in fixed and "a" in fixed:
        return {"c": fixed["c"], "a": fixed["a"]}
    if "c" in fixed:
        c = fixed["c"]
        (k,) = _solve("torus", ["a"], [np.ones(len(p))], r2 - 2 * c * rho, p)
    elif "a" in fixed:
        # r2 - a^2 = 2 rho c - c^2: linear in (c, c^2) taken apart (checks that the points
        # determine c), then the exact minimiser over c of the same residual (a cubic).
        q = r2 - fixed["a"] ** 2
        _solve("torus", ["c"], [2 * rho, -np.ones(len(p))], q, p)
        n = len(p)
        cubic = [n, -3 * rho.sum(), 2 * np.dot(rho, rho) + q.sum(), -np.dot(q, rho)]
        roots = np.roots(cubic)
        real = roots[np.abs(roots.imag) <= 1e-9 * np.abs(roots)].real
        real = real[real > 0]
        if not real.size:
            raise _not_like("torus", "no positive c fits the points")
        cost = [np.sum((cc * cc - 2 * rho * cc + q) ** 2) for cc in real]
        c = float(real[int(np.argmin(cost))])
        k = fixed["a"] ** 2 - c * c
    else:
        c, k = _solve("torus", ["c", "a"], [2 * rho, np.ones(len(p))], r2, p)
    if not c > 0:
        raise _not_like("torus", f"the least-squares fit gives c = {c:.3g} <= 0")
    a2 = k + c * c
    if not a2 > 0:
        raise _not_like("torus", f"the least-squares fit gives a^2 = {a2:.3g} <= 0")
    a = math.sqrt(a2)
    if not a < c:
        raise _not_like(
            "torus",
            f"the least-squares fit gives a tube radius a = {a:.4g} >= c = {c:.4g} (the tube"
            " would cross the axis)",
        )
    return {"c": float(c), "a": fixed.get("a", a)}


def estimate_params(
    kind: str, points: ArrayLike, fixed: Mapping[str, float] | None = None
) -> dict[str, float]:
    """Estimate the parameters of a surface in standard position from points on it.

    Parameters
    ----------
    kind : str
        The surface family: plane, cylinder, cone, sphere, ellipsoid, paraboloid, torus.
    points : (n, 3) float
        Points on (or near) the surface, in its standard position (see
        :mod:`meshmap.surfaces`: e.g. the cone's apex at the origin and its axis along z).
    fixed : mapping of str to float, optional
        Parameters known beforehand (e.g. ``{"a": 1.0}``); the others are estimated.

    Returns
    -------
    params : dict of str to float
        The family's parameters, fixed ones included, ready for :func:`meshmap.make_surface`.
        For cylinder, cone and paraboloid, ``b`` is left out when it agrees with ``a`` to
        ``1e-9`` relative (circular: the surfaces take exact fast paths), and ``a`` is then the
        best circular fit. A plane has no parameters: ``{}`` (check the points' offsets with
        :func:`estimate_report`).

    Raises
    ------
    UnknownNameError
        For an unknown family.
    InputError
        When ``points`` is not a finite ``(n, 3)`` array.
    ParameterError
        When the points cannot determine the parameters (too few, all at one place or on one
        line, or all with ``y = 0`` for an elliptic ``b``, ...), when ``fixed`` names unknown
        or non-positive parameters, or when the result is no surface of the family (e.g.
        ``1/a^2 <= 0``, a torus with ``a >= c``): the points do not look like a ``kind`` in
        standard position.

    Examples
    --------
    >>> import numpy as np
    >>> t = np.linspace(0.0, 5.0, 12)
    >>> pts = np.stack([2 * np.cos(t), 2 * np.sin(t), t], axis=-1)  # a helix, radius 2
    >>> {k: round(v, 12) for k, v in estimate_params("cylinder", pts).items()}
    {'a': 2.0}
    >>> {k: round(v, 12) for k, v in estimate_params("cylinder", pts * [1, 0.5, 1]).items()}
    {'a': 2.0, 'b': 1.0}
    """
    cls = shape_class(kind)
    p = _check_points(points)
    given = _check_fixed(kind, fixed)
    if len(p) == 0:
        raise ParameterError(f"{kind}: no points to estimate the parameters from")
    if not cls.PARAMS:
        return {}
    extent = float(np.max(np.abs(p)))
    if kind == "sphere":
        if "R" in given:
            params = given
        elif extent == 0:
            raise _not_like(kind, f"all {len(p)} points are at the centre")
        else:
            params = {"R": math.sqrt(float(np.mean(np.einsum("ij,ij->i", p, p))))}
    elif len(given) < len(cls.PARAMS) and extent == 0:
        raise ParameterError(
            f"{kind}: the points cannot determine the parameters: all {len(p)} are at the origin"
        )
    elif kind == "torus":
        params = _torus(p, given)
    elif kind in _AXES:
        params = _quadric(kind, p, given, extent)
    else:  # pragma: no cover - a family added without an estimator
        raise ParameterError(f"{kind}: estimating its parameters is not supported")
    cls(**params)  # the family's own checks (e.g. fixed values that clash)
    return {name: float(value) for name, value in params.items()}


def estimate_report(
    kind: str, points: ArrayLike, fixed: Mapping[str, float] | None = None
) -> dict:
    """:func:`estimate_params` with how well the surface found fits the points.

    Parameters
    ----------
    kind : str
        The surface family (see :func:`estimate_params`).
    points : (n, 3) float
        Points on (or near) the surface in standard position.
    fixed : mapping of str to float, optional
        Parameters known beforehand.

    Returns
    -------
    report : dict
        ``params`` (dict of str to float), ``rms`` and ``max_offset`` (float: root mean square
        and largest absolute value over the points of the surface's implicit value, a
        first-order distance in the points' length unit) and ``points`` (int: how many).

    Raises
    ------
    UnknownNameError, InputError, ParameterError
        As :func:`estimate_params`.

    Examples
    --------
    >>> import numpy as np
    >>> pts = np.array([[0.0, 0.0, 2.0], [2.0, 0.0, 0.0], [0.0, -2.0, 0.0]])
    >>> r = estimate_report("sphere", pts)
    >>> r["params"], r["rms"], r["points"]
    ({'R': 2.0}, 0.0, 3)
    """
    p = _check_points(points)
    params = estimate_params(kind, p, fixed)
    offsets = make_surface(kind, params).implicit(p)
    return {
        "params": params,
        "rms": float(np.sqrt(np.mean(offsets**2))),
        "max_offset": float(np.max(np.abs(offsets))),
        "points": int(len(p)),
    }
