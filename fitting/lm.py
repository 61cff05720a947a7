"""Levenberg-Marquardt for the small dense fits of :mod:`~meshmap.fitting.refine`.

Why not ``scipy.optimize.least_squares``: importing ``scipy.optimize`` costs about half a
second per process (it loads scipy.linalg, sparse, special and every solver), as long as the
whole bare-numpy floor of ``benchmarks/bench_fit.py`` at five million points, and a fit
needs only this: a dozen parameters, an analytic Jacobian, a few thousand residuals.

The method is Moré's (1978): steps minimise ``|f + J d|^2 + lam |D d|^2`` with ``D`` the
running maximum of the Jacobian's column norms (scaling invariance, as MINPACK's ``mode=1``
and scipy's ``x_scale="jac"``), solved through the eigenvectors of the scaled normal matrix so
that each new damping costs no refactorisation (the scaling keeps that matrix well
conditioned for these fits: rotations, translations and logarithms of lengths of a
normalised cloud). The damping follows Nielsen's
rule (Madsen, Nielsen & Tingleff, *Methods for non-linear least squares problems*, 2004,
eq. 3.16) on the gain ratio of actual to predicted reduction.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

Array = np.ndarray


@dataclass
class Result:
    """The solution ``x``, its residuals ``fun``, and the function evaluations used."""

    x: Array
    fun: Array
    nfev: int
    converged: bool


def levenberg_marquardt(fun: Callable[[Array], Array], x0: Array,
                        jac: Callable[[Array], Array], *, max_nfev: int = 100,
                        ftol: float = 1e-10, xtol: float = 1e-10,
                        gtol: float = 1e-10) -> Result:
    """Minimise ``|fun(x)|^2`` from ``x0``.

    Parameters
    ----------
    fun : callable
        ``fun(x) -> (m,)`` residuals; finite everywhere it is called (map failures to large
        values).
    x0 : (k,) float
        Start.
    jac : callable
        ``jac(x) -> (m, k)`` Jacobian of ``fun``.
    max_nfev : int
        Most evaluations of ``fun`` (Jacobians not counted, as in MINPACK).
    ftol, xtol, gtol : float
        Stop when an accepted step reduces the sum of squares by less than ``ftol`` of it,
        when the scaled step is below ``xtol`` of the scaled ``x``, or when the cosine
        between the residuals and every scaled Jacobian column is below ``gtol``.

    Returns
    -------
    Result
    """
    x = np.array(x0, dtype=np.float64)
    f = fun(x)
    cost = float(f @ f)
    nfev, converged = 1, cost == 0
    scale = np.zeros(len(x))
    lam, grow = None, 2.0
    while nfev < max_nfev and cost > 0:
        J = jac(x)
        # the scaled products from the unscaled ones (J^T J holds the column norms): no
        # pass over J but the two products
        JtJ, Jtf = J.T @ J, J.T @ f
        scale = np.maximum(scale, np.sqrt(np.maximum(np.diag(JtJ), 0.0)))
        D = np.where(scale > 0, scale, 1.0)
        s2, V = np.linalg.eigh(JtJ / np.outer(D, D))
        s2 = np.maximum(s2, 0.0)
        h = V.T @ (Jtf / D)  # the gradient in the eigenbasis
        if not s2[-1] > 0:  # no parameter moves the residuals
            break
        if np.max(np.abs(V @ h)) <= gtol * np.sqrt(cost):
            converged = True
            break
        if lam is None:
            lam = 1e-3 * float(s2[-1])
        while True:
            u = -h / (s2 + lam)
            step = V @ u
            x_new = x + step / D
            f_new = fun(x_new)
            nfev += 1
            cost_new = float(f_new @ f_new)
            # predicted: |f|^2 - |f + J d|^2
            predicted = -float(s2 @ (u * u) + 2 * (h @ u))
            rho = (cost - cost_new) / predicted if predicted > 0 else -1.0
            if rho > 0:
                break
            if predicted <= ftol * cost:
                # MINPACK's ftol test on the predicted reduction: at the minimum (a restart
                # from the solution) more damping would only shrink a step worth nothing
                return Result(x, f, nfev, True)
            lam *= grow
            grow *= 2.0
            if nfev >= max_nfev:
                return Result(x, f, nfev, False)
        reduction = cost - cost_new
        x, f, cost = x_new, f_new, cost_new
        lam *= max(1.0 / 3.0, 1.0 - (2.0 * rho - 1.0) ** 3)
        grow = 2.0
        if reduction <= ftol * (cost + reduction) or \
                np.linalg.norm(step) <= xtol * (np.linalg.norm(D * x) + xtol):
            converged = True
            break
    return Result(x, f, nfev, converged)
