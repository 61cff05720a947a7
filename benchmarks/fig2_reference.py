"""Reference global optimum of the paper's Fig. 2 placement problem, by dense search.

The problem
-----------
The spiral ``r(theta) = alpha theta [cos(omega theta), sin(omega theta)]``, ``theta`` in
``[0, theta_end]`` (Fig. 2: ``alpha = 1``, ``omega = 2``, ``theta_end = 6 pi``), is placed by
``K = [[M, T], [0, 0, 1]]``, ``uv = M r + T``, on the unit cylinder through the chart
``[cos v, sin v, u]`` (meshmap's ``make_surface("cylinder", {"a": 1.0})``). Choose the six
numbers of ``M`` and ``T`` minimising ``||K||_F^2`` (the constant ``K[2, 2] = 1`` included)
such that along the path ``max z = 2``, ``min z = -1``, ``max y = 1``, ``min y = 0.5``.

How it is solved
----------------
The rows of ``K`` act separately: row 1, ``(m1, t1)``, gives ``u = z``; row 2, ``(m2, t2)``,
gives ``v`` with ``y = sin v``; and ``||K||_F^2 = (|m1|^2 + t1^2) + (|m2|^2 + t2^2) + 1``. So
each row is its own problem:

* row ``u``: the range of ``z`` along the path must be exactly ``[-1, 2]``;
* row ``v``: the (connected) range of ``v`` must lie inside ``[pi/6, 5 pi/6] + 2 pi k`` (so
  ``y >= 0.5``), contain ``pi/2 + 2 pi k`` (``max y = 1``) and touch an end (``min y = 0.5``).
  The candidates are the narrowest such ranges, ``[pi/6, pi/2]`` and
  ``[pi/2, 5 pi/6]`` (``+ 2 pi k``, ``k`` in ``{-1, 0, 1}``). Wider admissible ranges,
  ``[pi/6, c]`` or ``[c, 5 pi/6]`` with ``c`` between, are checked too on the phi grid
  (:func:`row_v_wide_grid`); they never win here (the cost grows with the width whenever the
  shift ``t`` has the sign of the range's low end, see there).

For a row written as ``m = s (cos phi, sin phi)``, ``s > 0``, the projection of the path is
``p(theta) = (cos phi, sin phi) . r(theta) = alpha theta cos(omega theta - phi)``, with
support values ``h(phi) = max_theta p`` and ``g(phi) = min_theta p = -h(phi + pi)``. The
row's range is ``[s g + t, s h + t]``; for a target range ``[low, low + width]``:
``s = width / (h - g)``, ``t = low - s g`` and the row's cost is ``s^2 + t^2``. It is minimised
over ``phi`` in ``[0, 2 pi)`` on a dense grid, then refined with a bounded scalar search
(:func:`scipy.optimize.minimize_scalar`, ``method="bounded"``) around the best few grid minima.

``h`` is computed accurately (:func:`support`): dense ``theta`` sampling, then every sampled
interior local maximum is polished by a safeguarded Newton iteration on the analytic
derivative ``p'(theta) = alpha (cos x - omega theta sin x)``, ``x = omega theta - phi``,
inside its sampling bracket; the endpoints are candidates too. ``h`` is the largest candidate,
exact to rounding (about 1e-14 relative).

The optimum is then checked with meshmap itself (:func:`verify`): the pattern from
:func:`meshmap.patterns.make_pattern`, mapped with the surface's ``point``.

    python benchmarks/fig2_reference.py
"""

from __future__ import annotations

import math
import sys

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import minimize_scalar

Array = NDArray[np.float64]

#: Bounds of the Fig. 2 problem.
Z_MAX, Z_MIN, Y_MAX, Y_MIN = 2.0, -1.0, 1.0, 0.5

#: Width of the narrowest admissible ``v`` range (``[pi/6, pi/2]`` or ``[pi/2, 5 pi/6]``).
V_WIDTH = math.pi / 3


def _candidates_v() -> list[tuple[float, float, int]]:
    """The ``v`` targets: ``(low, width, k)`` for ``[pi/6, pi/2]``, ``[pi/2, 5pi/6]``
    shifted by ``2 pi k``, ``k`` in ``{-1, 0, 1}``."""
    out = []
    for k in (-1, 0, 1):
        for low in (math.pi / 6, math.pi / 2):
            out.append((low + 2 * math.pi * k, V_WIDTH, k))
    return out


def support(
    phi: ArrayLike,
    omega: float = 2.0,
    alpha: float = 1.0,
    theta_end: float = 6 * math.pi,
    n_theta: int = 20000,
    refine: bool = True,
    chunk: int = 4_000_000,
) -> Array:
    """Support function ``h(phi) = max_theta alpha theta cos(omega theta - phi)``.

    Parameters
    ----------
    phi : array_like of float
        Directions (radians), any shape.
    omega, alpha : float
        Spiral parameters (``alpha > 0``).
    theta_end : float
        ``theta`` runs over ``[0, theta_end]``.
    n_theta : int
        Number of evenly spaced ``theta`` samples (endpoints included).
    refine : bool
        Polish every sampled interior local maximum with a safeguarded Newton iteration on
        the analytic derivative (exact ``h``). When False, ``h`` is the maximum over the
        samples only: the exact value for the *sampled* problem (what a solver on
        ``linspace(0, theta_end, n_theta)`` sees).
    chunk : int
        Largest number of ``(phi, theta)`` pairs evaluated at once (memory bound).

    Returns
    -------
    ndarray
        ``h`` with the shape of ``phi``.
    """
    phi_arr = np.asarray(phi, dtype=np.float64)
    flat = phi_arr.ravel()
    theta = np.linspace(0.0, theta_end, n_theta)
    wt = omega * theta
    out = np.empty(flat.size)
    rows_per = max(1, chunk // n_theta)
    for start in range(0, flat.size, rows_per):
        ph = flat[start:start + rows_per]
        p = alpha * theta * np.cos(wt[None, :] - ph[:, None])  # (c, n)
        best = p.max(axis=1)  # samples (endpoints included) are candidates
        if refine and n_theta >= 3:
            mid = p[:, 1:-1]
            peak = (mid >= p[:, :-2]) & (mid >= p[:, 2:])
            r, c = np.nonzero(peak)
            c = c + 1
            vals = _polish_max(theta[c - 1], theta[c], theta[c + 1], ph[r], omega, alpha)
            np.maximum.at(best, r, vals)
        out[start:start + rows_per] = best
    return out.reshape(phi_arr.shape)


def _polish_max(
    a: Array, x: Array, b: Array, phi: Array, omega: float, alpha: float, iters: int = 60
) -> Array:
    """Values at the local maxima of ``p = alpha theta cos(omega theta - phi)`` bracketed by
    ``[a, b]`` (vectorised safeguarded Newton on ``p'``, bisection when a step leaves the
    bracket or the curvature is not negative).

    Returns ``p`` at the polished points, or the sampled value ``p(x)`` where the bracket
    holds no sign change of ``p'`` (then the returned value is still attained on the path, so
    it is a valid lower bound of ``h``; it does not happen at the resolutions used here).
    """

    def dp(t: Array) -> Array:
        u = omega * t - phi
        return alpha * (np.cos(u) - omega * t * np.sin(u))

    def d2p(t: Array) -> Array:
        u = omega * t - phi
        return -alpha * omega * (2.0 * np.sin(u) + omega * t * np.cos(u))

    a, b, x = a.copy(), b.copy(), x.copy()
    x0 = x.copy()
    ok = (dp(a) >= 0) & (dp(b) <= 0)
    for _ in range(iters):
        f = dp(x)
        left = f > 0  # the maximum lies to the right of x
        a = np.where(left, x, a)
        b = np.where(left, b, x)
        curv = d2p(x)
        with np.errstate(divide="ignore", invalid="ignore"):
            step = np.where(curv < 0, f / curv, np.nan)
        new = x - step
        bad = ~np.isfinite(new) | (new <= a) | (new >= b)
        new = np.where(bad, 0.5 * (a + b), new)
        done = np.all(np.abs(new - x) <= 4e-16 * np.maximum(1.0, np.abs(x)))
        x = new
        if done:
            break
    x = np.where(ok, x, x0)  # no sign change of p' in the bracket: keep the sample
    return alpha * x * np.cos(omega * x - phi)


def row_cost(h: ArrayLike, g: ArrayLike, width: float, low: float) -> tuple[Array, Array, Array]:
    """Cost of one row of ``K`` whose range along the path is ``[low, low + width]``.

    Parameters
    ----------
    h, g : array_like of float
        Support values ``max p`` and ``min p`` of the direction(s).
    width, low : float
        The target range.

    Returns
    -------
    cost, s, t : ndarray
        ``s = width / (h - g)``, ``t = low - s g``, ``cost = s^2 + t^2``.
    """
    h, g = np.asarray(h, dtype=np.float64), np.asarray(g, dtype=np.float64)
    s = width / (h - g)
    t = low - s * g
    return s * s + t * t, s, t


def row_v_wide_grid(h: Array, g: Array) -> float:
    """Smallest row-``v`` cost over *all* admissible ``v`` ranges, on the phi grid.

    The admissible ranges are ``[pi/6, c]`` (low end fixed) and ``[c, 5 pi/6]`` (high end
    fixed), ``c`` in ``[pi/2, 5 pi/6]`` resp. ``[pi/6, pi/2]``, ``+ 2 pi k`` with ``k`` in
    ``{-1, 0, 1}``. For a fixed ``phi`` the cost is a quadratic in the width ``W`` (``s`` and
    ``t`` are linear in it), minimised in closed form and clipped to ``[pi/3, 2 pi/3]``.

    Parameters
    ----------
    h, g : ndarray
        Support values on the phi grid.

    Returns
    -------
    float
        The grid minimum; compare with the refined narrow-range optimum.
    """
    d = h - g
    best = math.inf
    for k in (-1, 0, 1):
        off = 2 * math.pi * k
        # low end fixed: s = W/d, t = L - W g/d
        L = math.pi / 6 + off
        qa, qb = (1 + g * g) / d**2, -2 * L * g / d
        w = np.clip(-qb / (2 * qa), V_WIDTH, 2 * V_WIDTH)
        best = min(best, float(np.min((w / d) ** 2 + (L - w * g / d) ** 2)))
        # high end fixed: s = W/d, t = H - W h/d
        H = 5 * math.pi / 6 + off
        qa, qb = (1 + h * h) / d**2, -2 * H * h / d
        w = np.clip(-qb / (2 * qa), V_WIDTH, 2 * V_WIDTH)
        best = min(best, float(np.min((w / d) ** 2 + (H - w * h / d) ** 2)))
    return best


def optimise_row(
    h_grid: Array,
    g_grid: Array,
    width: float,
    low: float,
    omega: float,
    alpha: float,
    theta_end: float,
    n_theta: int = 20000,
    refine_theta: bool = True,
    n_best: int = 6,
    xatol: float = 1e-13,
) -> dict:
    """Minimise one row's cost over the direction ``phi``.

    Parameters
    ----------
    h_grid, g_grid : ndarray
        Support values on the grid ``phi_j = 2 pi j / n``.
    width, low : float
        Target range ``[low, low + width]``.
    omega, alpha, theta_end, n_theta, refine_theta
        Passed to :func:`support` for the refinement's evaluations.
    n_best : int
        How many of the best grid local minima are refined.
    xatol : float
        Absolute ``phi`` tolerance of the bounded refinement.

    Returns
    -------
    dict
        ``phi``, ``s``, ``t``, ``cost`` and ``m`` (the row's linear part, ``(2,)``).
    """
    n = h_grid.size
    dphi = 2 * math.pi / n
    cost, _, _ = row_cost(h_grid, g_grid, width, low)
    is_min = (cost <= np.roll(cost, 1)) & (cost <= np.roll(cost, -1))
    idx = np.flatnonzero(is_min)
    idx = idx[np.argsort(cost[idx])][:n_best]

    def f(ph: float) -> float:
        h = support(ph, omega, alpha, theta_end, n_theta, refine_theta)
        g = -support(ph + math.pi, omega, alpha, theta_end, n_theta, refine_theta)
        return float(row_cost(h, g, width, low)[0])

    best_phi, best_cost = float(idx[0] * dphi), f(float(idx[0] * dphi))
    for j in idx:
        res = minimize_scalar(
            f, bounds=((j - 1) * dphi, (j + 1) * dphi), method="bounded",
            options={"xatol": xatol, "maxiter": 500},
        )
        for ph, c in ((float(res.x), float(res.fun)), (j * dphi, f(j * dphi))):
            if c < best_cost:
                best_phi, best_cost = ph, c
    h = float(support(best_phi, omega, alpha, theta_end, n_theta, refine_theta))
    g = float(-support(best_phi + math.pi, omega, alpha, theta_end, n_theta, refine_theta))
    c, s, t = (float(v) for v in row_cost(h, g, width, low))
    m = s * np.array([math.cos(best_phi), math.sin(best_phi)])
    return {"phi": best_phi % (2 * math.pi), "s": s, "t": t, "cost": c, "m": m, "h": h, "g": g}


def fig2_global(
    omega: float = 2.0,
    alpha: float = 1.0,
    theta_end: float = 6 * math.pi,
    *,
    n_phi: int = 20000,
    n_theta: int = 20000,
    samples: int | None = None,
) -> dict:
    """Global optimum of the Fig. 2 problem by dense search over each row's direction.

    Parameters
    ----------
    omega, alpha : float
        Spiral parameters (Fig. 2: ``omega = 2``, ``alpha = 1``; the benchmark also uses
        ``omega = 1``).
    theta_end : float
        ``theta`` runs over ``[0, theta_end]``.
    n_phi : int
        Size of the direction grid (even, so that ``g(phi) = -h(phi + pi)`` is read off the
        same grid).
    n_theta : int
        ``theta`` samples used by :func:`support` before polishing.
    samples : int, optional
        Solve the *sampled* problem instead: the bounds enforced only on
        ``linspace(0, theta_end, samples)`` (what a solver on samples sees; its optimum is
        slightly different from the continuous one). Default: the continuous problem.

    Returns
    -------
    dict
        ``K`` (3x3), ``norm2`` (``||K||_F^2``, the 1 of ``K[2, 2]`` included), ``row_u`` and
        ``row_v`` (the rows' costs ``|m|^2 + t^2``), plus ``phi_u``, ``phi_v`` (directions of
        the rows), ``v_range`` (the chosen ``v`` range), ``row_v_wide_grid`` (see
        :func:`row_v_wide_grid`) and ``det_M``.

    Notes
    -----
    The rows are optimised independently, and for ``omega`` 1 and 2 both land on the *same*
    direction ``phi`` (a kink of ``g(phi)``, where the path's minimum along ``phi`` switches
    between the endpoint ``theta_end`` and an interior turn). So the optimal ``M`` has rank 1
    (``det M = 0``): the pattern collapses onto a segment in the flat ``(u, v)`` plane,
    and :func:`meshmap.mapping.check_K` refuses it. It is the infimum over non-singular
    ``K`` too (approached, not attained).
    """
    if n_phi % 2:
        raise ValueError("n_phi must be even")
    if samples is None:
        nt, refine = n_theta, True
    else:
        nt, refine = int(samples), False
    phis = 2 * math.pi * np.arange(n_phi) / n_phi
    h_grid = support(phis, omega, alpha, theta_end, nt, refine)
    g_grid = -np.roll(h_grid, -(n_phi // 2))  # g(phi) = -h(phi + pi)

    row_u = optimise_row(h_grid, g_grid, Z_MAX - Z_MIN, Z_MIN, omega, alpha, theta_end, nt,
                         refine)
    best_v, v_range = None, None
    for low, width, _k in _candidates_v():
        grid_min = float(np.min(row_cost(h_grid, g_grid, width, low)[0]))
        if best_v is not None and grid_min > best_v["cost"] + 1e-3:
            continue  # hopeless: a grid minimum cannot improve by this much on refinement
        r = optimise_row(h_grid, g_grid, width, low, omega, alpha, theta_end, nt, refine)
        if best_v is None or r["cost"] < best_v["cost"]:
            best_v, v_range = r, (low, low + width)
    K = np.array([[*row_u["m"], row_u["t"]], [*best_v["m"], best_v["t"]], [0.0, 0.0, 1.0]])
    return {
        "K": K,
        "norm2": float(np.sum(K * K)),
        "row_u": row_u["cost"],
        "row_v": best_v["cost"],
        "phi_u": row_u["phi"],
        "phi_v": best_v["phi"],
        "v_range": v_range,
        "row_v_wide_grid": row_v_wide_grid(h_grid, g_grid),
        "det_M": float(np.linalg.det(K[:2, :2])),
    }


def verify(
    K: ArrayLike, omega: float = 2.0, alpha: float = 1.0, theta_end: float = 6 * math.pi,
    samples: int = 200000,
) -> dict:
    """Check a placement with meshmap: the path's extreme ``z`` and ``y`` against the bounds.

    Parameters
    ----------
    K : (3, 3) array_like
        The placement.
    omega, alpha, theta_end : float
        The spiral and its range.
    samples : int
        Evenly spaced ``theta`` samples.

    Returns
    -------
    dict
        ``sampled``: ``max z - 2``, ``min z + 1``, ``max y - 1``, ``min y - 0.5`` on the
        samples (the sampled extremes of a smooth path fall short of the true ones by up to
        about ``|z''| dtheta^2 / 8``); ``polished``: the same with each sampled extreme
        polished by :func:`scipy.optimize.brentq` on meshmap's path derivative
        (:class:`meshmap.mapping.PlacedCurve`); ``max_abs_sampled``, ``max_abs_polished``.
    """
    from scipy.optimize import brentq

    from meshmap import make_surface
    from meshmap.mapping import PlacedCurve
    from meshmap.patterns import make_pattern

    # not meshmap.mapping.check_K: the optimum has a singular M (see fig2_global), which
    # check_K refuses; the chart does not care
    k = np.asarray(K, dtype=np.float64)
    if k.shape != (3, 3) or not np.allclose(k[2], [0.0, 0.0, 1.0]):
        raise ValueError("K must be 3x3 with last row [0, 0, 1]")
    surf = make_surface("cylinder", {"a": 1.0})
    pat = make_pattern("spiral", {"alpha": alpha, "omega": omega})
    theta = np.linspace(0.0, theta_end, samples)
    uv = pat(theta) @ k[:2, :2].T + k[:2, 2]
    pts = surf.point(uv)
    z, y = pts[:, 2], pts[:, 1]
    sampled = {"max z - 2": z.max() - Z_MAX, "min z + 1": z.min() - Z_MIN,
               "max y - 1": y.max() - Y_MAX, "min y - 0.5": y.min() - Y_MIN}

    curve = PlacedCurve(pat, surf, k)

    def polish(values: Array, comp: int, sign: float) -> float:
        """Extreme (sign=+1 max, -1 min) of one coordinate, polished around each sample
        within 1e-6 of the sampled extreme."""
        v = sign * values
        best = v.max()
        out = best
        for i in np.flatnonzero(v >= best - 1e-6):
            if i in (0, samples - 1):
                continue
            a, b = theta[i - 1], theta[i + 1]

            def d(t: float) -> float:
                return float(sign * curve.derivative(np.array([t]))[0, comp])

            if d(a) > 0 > d(b):
                t = brentq(d, a, b, xtol=1e-15, rtol=4 * np.finfo(float).eps)
                out = max(out, float(sign * curve(np.array([t]))[0, comp]))
        return sign * out

    polished = {"max z - 2": polish(z, 2, 1.0) - Z_MAX, "min z + 1": polish(z, 2, -1.0) - Z_MIN,
                "max y - 1": polish(y, 1, 1.0) - Y_MAX, "min y - 0.5": polish(y, 1, -1.0) - Y_MIN}
    return {
        "sampled": sampled,
        "polished": polished,
        "max_abs_sampled": max(abs(v) for v in sampled.values()),
        "max_abs_polished": max(abs(v) for v in polished.values()),
    }


def main() -> int:
    """Print the optimum for omega = 1 and 2 and its meshmap check."""
    np.set_printoptions(precision=10, suppress=False)
    for omega in (1.0, 2.0):
        res = fig2_global(omega)
        chk = verify(res["K"], omega)
        print(f"omega = {omega:g}, alpha = 1, theta in [0, 6 pi]")
        print(f"  norm2 = {res['norm2']:.10f}  (row u {res['row_u']:.10f},"
              f" row v {res['row_v']:.10f}, + 1)")
        print(f"  phi_u = {res['phi_u']:.12f}, phi_v = {res['phi_v']:.12f},"
              f" v range = [{res['v_range'][0]:.6f}, {res['v_range'][1]:.6f}],"
              f" det M = {res['det_M']:.6g}")
        print(f"  wider v ranges, grid minimum of row v: {res['row_v_wide_grid']:.10f}")
        print("  K =")
        for row in res["K"]:
            print("    [" + ", ".join(f"{x: .12f}" for x in row) + "]")
        print("  meshmap check, 200000 samples:  "
              + ", ".join(f"{k} = {v:.2e}" for k, v in chk["sampled"].items()))
        print("  meshmap check, extremes polished: "
              + ", ".join(f"{k} = {v:.2e}" for k, v in chk["polished"].items()))
        samp = fig2_global(omega, samples=2000)
        print(f"  sampled problem (2000 samples): norm2 = {samp['norm2']:.10f}"
              f" (rel. diff. {samp['norm2'] / res['norm2'] - 1:+.2e})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
