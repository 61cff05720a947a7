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


def _close(x: float, y: float) -> bool:
    return abs(x - y) <= CIRCULAR_RTOL * max(abs(x), abs(y))


class Estimator:
    """How one surface type's parameters are estimated from points in standard position.

    Each type's entry in :data:`meshmap.fitting.rules.RULES` holds one; subclasses give
    :meth:`solve` and, where the type has one, a :meth:`reason` particular to it why points
    determine nothing.
    """

    def estimate(self, kind: str, p: Array, fixed: dict[str, float],
                 extent: float) -> dict[str, float]:
        """The parameters of ``kind`` from points ``p`` (``fixed`` ones kept).

        Parameters
        ----------
        kind : str
            The surface type.
        p : (n, 3) float
            Finite points, at least one.
        fixed : dict of str to float
            Checked parameters known beforehand.
        extent : float
            ``max |p|``.

        Returns
        -------
        dict of str to float
        """
        if len(fixed) < len(shape_class(kind).PARAMS) and extent == 0:
            raise ParameterError(
                f"{kind}: the points cannot determine the parameters: all {len(p)} are at the"
                " origin"
            )
        return self.solve(kind, p, fixed, extent)

    def solve(self, kind: str, p: Array, fixed: dict[str, float],
              extent: float) -> dict[str, float]:
        """The least-squares solution (points not all at the origin)."""
        raise NotImplementedError

    def reason(self, p: Array, extent: float) -> str | None:
        """Why ``p`` cannot determine this type's parameters, in plain words, or None."""
        return None

    def _why_degenerate(self, p: Array, extent: float) -> str:
        """Plain words for why ``p`` cannot determine the parameters."""
        if np.max(np.ptp(p, axis=0)) <= 1e-12 * extent:
            return f"all {len(p)} points are at one place"
        s = np.linalg.svd(p - p.mean(axis=0), compute_uv=False)
        if s[1] <= 1e-9 * s[0]:
            return "all points lie on one straight line"
        return self.reason(p, extent) or "their positions do not separate the unknowns"

    def _solve(self, kind: str, names: list[str], columns: list[Array], rhs: Array,
               p: Array) -> Array:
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
            reason = self._why_degenerate(p, extent)
        else:
            x, _, rank, sv = np.linalg.lstsq(matrix / norms, rhs, rcond=None)
            if rank < k or sv[-1] < _RCOND * sv[0]:
                reason = self._why_degenerate(p, extent)
        if reason is not None:
            raise ParameterError(
                f"{kind}: the points cannot determine {_join(names)}: {reason}; give points"
                " spread over the surface, or fix the parameters you know"
            )
        return x / norms


class SphereRadius(Estimator):
    """``R^2 = |p|^2``: ``R`` is the root mean square distance from the centre."""

    def estimate(self, kind: str, p: Array, fixed: dict[str, float],
                 extent: float) -> dict[str, float]:
        """``R`` from the points (see :meth:`Estimator.estimate`)."""
        if "R" in fixed:
            return fixed
        if extent == 0:
            raise _not_like(kind, f"all {len(p)} points are at the centre")
        return {"R": math.sqrt(float(np.mean(np.einsum("ij,ij->i", p, p))))}


class AxisForm(Estimator):
    """Quadrics ``sum_j s_j x_j^2 / param_j^2 = rhs``, solved for the ``1 / param_j^2``.

    The Shape class gives the form: ``AXIS_PARAMS`` (the parameter each coordinate goes with),
    ``NEGATIVE_PARAMS`` (the terms with ``s_j = -1``) and ``axis_form_rhs`` (the right side).

    Parameters
    ----------
    equal_axes : tuple of str
        Semi-axes made exactly equal when they agree to :data:`CIRCULAR_RTOL`: ``a`` and ``b``,
        and any further one that agrees with both (an ellipsoid's ``c``).
    drop_equal_b : bool
        Report ``{"a": ...}`` alone when ``a == b`` (the type's ``b`` defaults to ``a``).
    """

    def __init__(self, equal_axes: tuple[str, ...] = ("a", "b"),
                 drop_equal_b: bool = False) -> None:
        self.equal_axes = equal_axes
        self.drop_equal_b = drop_equal_b

    def reason(self, p: Array, extent: float) -> str | None:
        """Points in one plane through the z axis cannot separate x from y."""
        s = np.linalg.svd(p[:, :2], compute_uv=False)
        if s[1] <= 1e-9 * s[0]:
            return "all points lie in one plane through the z axis"
        return None

    def solve(self, kind: str, p: Array, fixed: dict[str, float],
              extent: float) -> dict[str, float]:
        """Solve for the free ``1 / param^2`` (see the module table)."""
        cls = shape_class(kind)
        axes = {name: k for k, name in enumerate(cls.AXIS_PARAMS) if name is not None}
        sq = p * p
        base = cls.axis_form_rhs(p)
        sign = {n: -1.0 if n in cls.NEGATIVE_PARAMS else 1.0 for n in axes}
        free = [name for name in axes if name not in fixed]
        self._check_spread(kind, p, axes, free, extent)

        def fit(groups: list[list[str]], known: dict[str, float]) -> dict[str, float]:
            """Solve for one value per group of equal parameters, the ``known`` ones moved over."""
            if not groups:
                return dict(known)
            rhs = base - sum(
                (sign[n] * sq[:, axes[n]] / v**2 for n, v in known.items()), np.zeros(len(p))
            )
            columns = [sum(sign[n] * sq[:, axes[n]] for n in group) for group in groups]
            labels = [" = ".join(group) for group in groups]
            w = self._solve(kind, labels, columns, rhs, p)
            out = dict(known)
            for label, group, wj in zip(labels, groups, w):
                if not wj > 0:
                    raise _not_like(kind, f"the least-squares fit gives 1/{label}^2 = {wj:.3g} <= 0")
                out.update({n: 1.0 / math.sqrt(wj) for n in group})
            return out

        params = fit([[n] for n in free], fixed)
        # Axes that agree to CIRCULAR_RTOL are made exactly equal (the surfaces' exact fast
        # paths: circular sections, spheroids): refit with them tied, or set to the fixed one's.
        if _close(params["a"], params["b"]) and free:
            tied = ["a", "b"] + [n for n in self.equal_axes[2:] if _close(params[n], params["a"])
                                 and _close(params[n], params["b"])]
            pinned = [n for n in tied if n in fixed]
            known = dict(fixed)
            if pinned:
                known.update({n: fixed[pinned[0]] for n in tied if n not in fixed})
                groups = [[n] for n in free if n not in tied]
            else:
                groups = [tied] + [[n] for n in free if n not in tied]
            params = fit(groups, known)
        if self.drop_equal_b and params["a"] == params["b"]:
            return {"a": params["a"]}
        return {name: params[name] for name in axes}

    @staticmethod
    def _check_spread(kind: str, p: Array, axes: dict[str, int], free: list[str],
                      extent: float) -> None:
        """Enough points, and off the plane ``x_j = 0`` of every free parameter."""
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


class TorusRadii(Estimator):
    """``x^2 + y^2 + z^2 = 2 rho c + k`` with ``k = a^2 - c^2`` (a cubic when ``a`` is fixed)."""

    def reason(self, p: Array, extent: float) -> str | None:
        """Points all at one distance from the axis cannot separate ``c`` from ``a``."""
        rho = np.hypot(p[:, 0], p[:, 1])
        if np.ptp(rho) <= _ZERO * extent:
            return "all points are at the same distance from the z axis"
        return None

    def solve(self, kind: str, p: Array, fixed: dict[str, float],
              extent: float) -> dict[str, float]:
        """``c`` and ``a`` from the points (see the module table)."""
        rho = np.hypot(p[:, 0], p[:, 1])
        r2 = np.einsum("ij,ij->i", p, p)
        if "c" in fixed and "a" in fixed:
            return {"c": fixed["c"], "a": fixed["a"]}
        if "c" in fixed:
            c = fixed["c"]
            (k,) = self._solve(kind, ["a"], [np.ones(len(p))], r2 - 2 * c * rho, p)
        elif "a" in fixed:
            c = self._c_for_fixed_a(kind, p, rho, r2 - fixed["a"] ** 2)
            k = fixed["a"] ** 2 - c * c
        else:
            c, k = self._solve(kind, ["c", "a"], [2 * rho, np.ones(len(p))], r2, p)
        if not c > 0:
            raise _not_like(kind, f"the least-squares fit gives c = {c:.3g} <= 0")
        a2 = k + c * c
        if not a2 > 0:
            raise _not_like(kind, f"the least-squares fit gives a^2 = {a2:.3g} <= 0")
        a = math.sqrt(a2)
        if not a < c:
            raise _not_like(
                kind,
                f"the least-squares fit gives a tube radius a = {a:.4g} >= c = {c:.4g} (the"
                " tube would cross the axis)",
            )
        return {"c": float(c), "a": fixed.get("a", a)}

    def _c_for_fixed_a(self, kind: str, p: Array, rho: Array, q: Array) -> float:
        """``c`` minimising ``sum (c^2 - 2 rho c + q)^2``, ``q = |p|^2 - a^2``."""
        # linear in (c, c^2) taken apart first: checks that the points determine c
        self._solve(kind, ["c"], [2 * rho, -np.ones(len(p))], q, p)
        n = len(p)
        cubic = [n, -3 * rho.sum(), 2 * np.dot(rho, rho) + q.sum(), -np.dot(q, rho)]
        roots = np.roots(cubic)
        real = roots[np.abs(roots.imag) <= 1e-9 * np.abs(roots)].real
        real = real[real > 0]
        if not real.size:
            raise _not_like(kind, "no positive c fits the points")
        cost = [np.sum((cc * cc - 2 * rho * cc + q) ** 2) for cc in real]
        return float(real[int(np.argmin(cost))])


def estimate_params(
    kind: str, points: ArrayLike, fixed: Mapping[str, float] | None = None
) -> dict[str, float]:
    """Estimate the parameters of a surface in standard position from points on it.

    Parameters
    ----------
    kind : str
        The surface family, a type of :mod:`meshmap.surfaces` (``meshmap surfaces`` lists them).
    points : (n, 3) float
        Points on (or near) the surface, in its standard position (see
        :mod:`meshmap.surfaces`: e.g. the cone's apex at the origin and its axis along z).
    fixed : mapping of str to float, optional
        Parameters known beforehand (e.g. ``{"a": 1.0}``); the others are estimated.

    Returns
    -------
    params : dict of str to float
        The family's parameters, fixed ones included, ready for :func:`meshmap.make_surface`.
        For the families whose estimator says so (:class:`AxisForm` ``drop_equal_b``: the
        cylinder, cone and paraboloid), ``b`` is left out when it agrees with ``a`` to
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
    estimator = _estimator(kind)
    if estimator is None:  # pragma: no cover - a family added without an estimator
        raise ParameterError(f"{kind}: estimating its parameters is not supported")
    params = estimator.estimate(kind, p, given, float(np.max(np.abs(p))))
    cls(**params)  # the family's own checks (e.g. fixed values that clash)
    return {name: float(value) for name, value in params.items()}


def _estimator(kind: str) -> Estimator | None:
    """The estimator of a surface type's fitting entry (None without one)."""
    from meshmap.fitting.rules import RULES  # the entries refer to this module's estimators

    rules = RULES.get(kind)
    return None if rules is None else rules.estimator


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
