"""The smoothest cubic spline within a tolerance of its points (``spline --within``).

A cubic spline in flat coordinates with knots ``t_0 < ... < t_n`` is fixed by its values
``y_i`` and second derivatives ``m_i`` at the knots, tied by the C2 equations and the end
conditions (all linear). On interval ``k`` (``h = t_{k+1} - t_k``, ``a = (t_{k+1} - t) / h``,
``b = 1 - a``)::

    s(t)   = a y_k + b y_{k+1} + h^2 / 6 ((a^3 - a) m_k + (b^3 - b) m_{k+1})
    s''(t) = a m_k + b m_{k+1}

so the spline at any parameter and its second derivative are linear in ``x = (y, m)``. The
bending energy, the integral of ``|J(s) s''|^2`` (the second derivative measured with the
surface's metric ``J^T J``, so that it does not depend on the map's scale), is a sum of
squares of linear functions of ``x`` when ``J`` is frozen at the current curve (Gauss points,
three an interval). Each point's distance to the curve's point at its parameter ``tau_i`` is
``|J_i (s(tau_i) - uv_i)|`` to first order, a second-order cone in ``x``. The program is
solved (:func:`meshmap.convex.solve_within`), each point re-projected to its nearest curve
parameter, the metric refreshed, each cone's radius corrected by the ratio of its first-order
distance to the true 3D one, and solved again, until the energy settles and every point is
within its tolerance of the curve (docs/maths.md, "Splines within a tolerance").
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy import sparse
from scipy.interpolate import CubicSpline

from meshmap.errors import ParameterError
from meshmap.surface import Surface

Array = NDArray[np.float64]

#: Alternations of "solve, re-project, correct the radii" at most ...
MAX_ALTERNATIONS = 10
#: ... then solves with the parameters held, correcting the radii only, at most.
MAX_POLISH = 4
#: The parameters have settled when none moved by more than this fraction of the curve's
#: parameter range in the last alternation.
SETTLED = 1e-7
#: ... or when the bending energy fell by less than this fraction in the last alternation.
SETTLED_ENERGY = 1e-3
#: A cone is active (its point on the tolerance's boundary) when its first-order distance is
#: within this fraction of its radius.
ACTIVE = 1e-5
#: A radius is corrected to slightly under the tolerance times the ratio of the first-order
#: distance to the true one, so that the correction converges from inside.
UNDER = 1e-6
#: Each point's parameter steps this many times the way to its nearest curve point (over-
#: relaxation: the points slide along the curve slowly, and in the benchmark's cases 1.6
#: reached lower energies than 1 in as many solves or fewer; 2 overshot).
OMEGA = 1.6
#: Gauss-Legendre points an interval for the bending energy.
GAUSS = 3
#: The nearest-parameter search: samples a window at each level, and levels (each around the
#: previous level's best: the last step is 5e-7 of the five knot intervals searched).
SEARCH = 33
LEVELS = 5


@dataclass(frozen=True)
class WithinFit:
    """The result of :func:`smoothest_within`.

    Attributes
    ----------
    spline : CubicSpline
        The spline in flat coordinates (periodic for a loop, with the seam drift removed).
    point_t : (n,) float
        Each point's nearest curve parameter.
    deviation : (n,) float
        Each projected point's 3D distance to the curve at ``point_t``.
    active : (n,) bool
        Whether the point's tolerance constrains the curve.
    energy, energy_interpolating : float
        Bending energy of the curve and of the interpolating spline through the points.
    alternations : int
        Convex solves made.
    solver_seconds : float
        Time in the convex solver (cvxpy's build included).
    stopped : str
        Why the alternation stopped early (a later solve failed), or empty.
    """

    spline: CubicSpline
    point_t: Array
    deviation: Array
    active: NDArray[np.bool_]
    energy: float
    energy_interpolating: float
    alternations: int
    solver_seconds: float
    stopped: str


class SplineSpace:
    """Cubic splines with knots ``t`` and given end conditions, linear in ``x = (y, m)``.

    ``x`` holds the values and second derivatives at the knots, coordinate-minor:
    ``x = [y_0u, y_0v, y_1u, ..., m_0u, m_0v, ...]``; a loop's last knot is its first.
    """

    def __init__(self, t: Array, bc: str, periodic: bool) -> None:
        self.t, self.bc, self.periodic = t, bc, periodic
        self.h = np.diff(t)
        self.knots = len(t) - 1 if periodic else len(t)  # distinct knots
        self.size = 4 * self.knots

    def _index(self, k: Array) -> Array:
        """Distinct knot index of knot ``k`` (a loop wraps)."""
        return k % self.knots if self.periodic else k

    def _rows(self, weights_y: list[Array], knots_y: list[Array], weights_m: list[Array],
              knots_m: list[Array], rows: int) -> sparse.csr_matrix:
        """A (2 rows, size) operator: each row ``r`` a combination of knot values and second
        derivatives, applied to u and v alike."""
        r_idx, c_idx, val = [], [], []
        base = np.arange(rows)
        for w, k in zip(weights_y, knots_y):
            r_idx.append(base), c_idx.append(self._index(k)), val.append(w)
        for w, k in zip(weights_m, knots_m):
            r_idx.append(base), c_idx.append(self.knots + self._index(k)), val.append(w)
        r, c, v = (np.concatenate(a) for a in (r_idx, c_idx, val))
        # coordinate-minor: row 2 r + j, column 2 c + j for j = u, v
        rr = np.concatenate([2 * r, 2 * r + 1])
        cc = np.concatenate([2 * c, 2 * c + 1])
        return sparse.csr_matrix((np.concatenate([v, v]), (rr, cc)),
                                 shape=(2 * rows, self.size))

    def interval(self, tau: Array) -> tuple[Array, Array, Array, Array]:
        """Interval index, its length and ``a``, ``b`` of each parameter (a loop's taken
        modulo its period: the spline repeats)."""
        if self.periodic:
            tau = self.t[0] + np.mod(tau - self.t[0], self.t[-1] - self.t[0])
        k = np.clip(np.searchsorted(self.t, tau, side="right") - 1, 0, len(self.t) - 2)
        h = self.h[k]
        a = (self.t[k + 1] - tau) / h
        return k, h, a, 1.0 - a

    def value(self, tau: Array) -> sparse.csr_matrix:
        """(2 len(tau), size): ``s(tau)``, u and v interleaved."""
        k, h, a, b = self.interval(tau)
        return self._rows([a, b], [k, k + 1], [h * h / 6 * (a**3 - a), h * h / 6 * (b**3 - b)],
                          [k, k + 1], len(tau))

    def second(self, tau: Array) -> sparse.csr_matrix:
        """(2 len(tau), size): ``s''(tau)``."""
        k, _, a, b = self.interval(tau)
        return self._rows([], [], [a, b], [k, k + 1], len(tau))

    def equations(self) -> sparse.csr_matrix:
        """C2 continuity and the end conditions, ``C x = 0``."""
        h, n = self.h, len(self.t)
        i = np.arange(0 if self.periodic else 1, self.knots if self.periodic else n - 1)
        hl, hr = h[i - 1], h[i]  # h[-1] is the loop's last interval
        blocks = [self._rows([-6 / hl, 6 / hl + 6 / hr, -6 / hr], [i - 1, i, i + 1],
                             [hl, 2 * (hl + hr), hr], [i - 1, i, i + 1], len(i))]
        if not self.periodic:
            blocks += self._ends(n)
        return sparse.vstack(blocks).tocsr()

    def _ends(self, n: int) -> list[sparse.csr_matrix]:
        """The open spline's end conditions, as scipy's ``CubicSpline`` states them."""
        one = np.ones(1)
        h0, hn = self.h[0], self.h[-1]
        f, last = np.zeros(1, dtype=np.intp), np.full(1, n - 1)
        if self.bc == "natural" or (self.bc == "not-a-knot" and n == 2):  # (a line)
            return [self._rows([], [], [one], [f], 1), self._rows([], [], [one], [last], 1)]
        if self.bc == "clamped":  # s'(t_0) = s'(t_n) = 0
            return [self._rows([-one / h0, one / h0], [f, f + 1], [-h0 / 3 * one, -h0 / 6 * one],
                               [f, f + 1], 1),
                    self._rows([-one / hn, one / hn], [last - 1, last],
                               [hn / 6 * one, hn / 3 * one], [last - 1, last], 1)]
        if n == 3:  # not-a-knot on three points: scipy's parabola
            return [self._rows([], [], [one, -one], [f, f + 1], 1),
                    self._rows([], [], [one, -one], [f + 1, f + 2], 1)]
        h1, hm = self.h[1], self.h[-2]  # the third derivative continuous at t_1 and t_(n-2)
        return [self._rows([], [], [-h1 * one, (h0 + h1) * one, -h0 * one], [f, f + 1, f + 2], 1),
                self._rows([], [], [-hn * one, (hm + hn) * one, -hm * one],
                           [last - 2, last - 1, last], 1)]

    def wrapped(self, delta: Array) -> Array:
        """Differences of parameters (a loop's reduced by its period)."""
        if not self.periodic:
            return delta
        period = self.t[-1] - self.t[0]
        return delta - period * np.round(delta / period)

    def spline(self, x: Array) -> CubicSpline:
        """scipy's spline through the values in ``x`` (the same spline: the second
        derivatives in ``x`` follow from the values)."""
        y = x[: 2 * self.knots].reshape(-1, 2)
        if self.periodic:
            return CubicSpline(self.t, np.vstack([y, y[:1]]), bc_type="periodic", axis=0)
        return CubicSpline(self.t, y, bc_type=self.bc, axis=0)

    def x_of(self, spline: CubicSpline) -> Array:
        """``x`` of a spline of this space."""
        t = self.t[: self.knots]
        return np.concatenate([spline(t).ravel(), spline(t, 2).ravel()])


def gauss_nodes(t: Array, order: int = GAUSS) -> tuple[Array, Array]:
    """Gauss-Legendre parameters and weights of every interval between knots ``t``."""
    g, w = np.polynomial.legendre.leggauss(order)
    h = np.diff(t)
    tau = (t[:-1, None] + (g[None] + 1) / 2 * h[:, None]).ravel()
    return tau, (w[None] / 2 * h[:, None]).ravel()


def bending_energy(surface: Surface, flat, second, t: Array, order: int = 4) -> float:
    """``integral |J(uv(t)) uv''(t)|^2 dt`` over the knots' range (Gauss points)."""
    tau, w = gauss_nodes(t, order)
    jac = surface.jacobian(flat(tau))
    acc = np.einsum("nij,nj->ni", jac, second(tau))
    return float(np.sum(w * np.sum(acc**2, axis=1)))


def nearest_parameters(surface: Surface, flat, targets: Array, start: Array, t: Array,
                       periodic: bool) -> Array:
    """Each target's nearest curve parameter, within two knot intervals of ``start``.

    :data:`LEVELS` levels of :data:`SEARCH` samples, each around the previous level's best.
    """
    span = t[-1] - t[0]
    knots = np.concatenate([t[:-1] - span, t, t[1:] + span]) if periodic else t
    idx = np.searchsorted(knots, start, side="right") - 1
    lo = knots[np.clip(idx - 2, 0, len(knots) - 1)]
    hi = knots[np.clip(idx + 3, 0, len(knots) - 1)]
    f = np.linspace(0.0, 1.0, SEARCH)
    for _ in range(LEVELS):
        cand = lo[:, None] + f[None] * (hi - lo)[:, None]
        pts = surface.point(flat(cand.ravel())).reshape(len(targets), SEARCH, 3)
        best = np.argmin(np.sum((pts - targets[:, None]) ** 2, axis=-1), axis=1)
        step = (hi - lo) / (SEARCH - 1)
        centre = lo + best * step
        lo, hi = centre - step, centre + step
        lo, hi = np.maximum(lo, knots[0]), np.minimum(hi, knots[-1])
    return centre


def smoothest_within(surface: Surface, t: Array, uv: Array, targets: Array, tolerance: Array,
                     bc: str, periodic: bool, drift: Array, slide: bool = True,
                     solver: str | None = None) -> WithinFit:
    """The spline of least bending energy within ``tolerance`` of each target.

    Parameters
    ----------
    surface : Surface
        The chart the flat coordinates belong to.
    t : (n + 1,) or (n,) float
        Knots, from 0 (a loop's first point again at the end).
    uv : (n, 2) float
        Flat coordinates of the points (for a loop, without the repeated first point).
    targets : (n, 3) float
        The projected points.
    tolerance : (n,) float
        Each point's tolerance (>= 0; 0 is passed exactly, at its knot).
    bc, periodic, drift
        End conditions; a loop is periodic, drifting by ``drift`` over its length.
    slide : bool
        Let each point's parameter follow its nearest curve point (the default); False keeps
        the knots' parameters (one convex program, its tolerance to the curve's point at the
        knot). With sliding, a tolerance going to 0 gives a curve through the points at least
        as smooth as the interpolating spline, not necessarily that spline: tolerance 0 itself
        pins each point at its knot.
    solver : str, optional
        cvxpy's name of the cone solver (default :data:`meshmap.convex.SOLVER`; the benchmark
        compares others).

    Returns
    -------
    WithinFit
        The smoothest of the curves found within every tolerance (the interpolating spline
        if no solve gave a better one).

    Raises
    ------
    ParameterError
        When the first convex program fails (the interpolating spline is feasible for it:
        a solver failure); a later one that fails ends the alternation (``stopped`` says
        why).
    """
    n = len(targets)
    data = np.vstack([uv - (t[:n] / t[-1])[:, None] * drift, uv[:1]]) if periodic else uv
    exact = CubicSpline(t, data, bc_type="periodic" if periodic else bc, axis=0)
    program = _Program(surface, SplineSpace(t, bc, periodic), uv, targets, tolerance, drift)
    program.solver = solver
    energy_exact = program.energy(exact)
    tau = t[:n].copy()
    if not np.any(program.free):
        return WithinFit(exact, tau, np.zeros(n), np.zeros(n, dtype=bool), energy_exact,
                         energy_exact, 0, 0.0, "")
    spline, radius = exact, tolerance.copy()
    seconds, solves, last, polish, stopped = 0.0, 0, math.inf, False, ""
    # the smoothest curve within every tolerance so far: the interpolating one to start with
    best = (energy_exact, exact, tau, np.zeros(n), np.zeros(n, dtype=bool))
    while solves < MAX_ALTERNATIONS + (MAX_POLISH if polish else 0):
        try:
            spline, objective, first_order, took = program.solve(spline, tau, radius)
        except ParameterError as exc:
            if solves == 0:  # the interpolating spline is feasible: the solver failed
                raise
            stopped = f"solve {solves + 1} failed ({exc}); the smoothest curve so far is kept"
            break
        seconds, solves = seconds + took, solves + 1
        active = program.free & (first_order >= (1 - ACTIVE) * radius)
        point_t = program.nearest(spline, tau) if slide else tau
        deviation = program.deviation(spline, point_t)
        within = not np.any(deviation > tolerance)
        if within:
            energy = program.energy(spline)
            if energy < best[0]:
                best = (energy, spline, point_t, deviation, active)
        step = program.space.wrapped(point_t - tau)
        moved = float(np.max(np.abs(step)))
        settled = (polish or solves >= MAX_ALTERNATIONS or moved <= SETTLED * program.span
                   or abs(last - objective) <= SETTLED_ENERGY * last < math.inf)
        last = objective
        if settled and within:
            break
        # each radius corrected by the ratio of its first-order distance to the true one at
        # the same parameter; once settled, the parameters are held while the radii converge;
        # before, each steps OMEGA times the way to its nearest point
        true = program.deviation(spline, tau)
        ratio = np.where(true > 0, first_order / np.where(true > 0, true, 1.0), 1.0)
        radius = np.where(program.free, tolerance * np.clip(ratio, 0.5, 2.0) * (1 - UNDER), 0.0)
        if not settled:
            tau = tau + OMEGA * step
            if not program.space.periodic:
                tau = np.clip(tau, program.space.t[0], program.space.t[-1])
        polish = polish or settled
    energy, spline, point_t, deviation, active = best
    if periodic:  # the points' parameters on the loop's one period
        point_t = t[0] + np.mod(point_t - t[0], t[-1] - t[0])
    return WithinFit(spline, point_t, deviation, active, energy, energy_exact, solves, seconds,
                     stopped)


class _Program:
    """The convex program of :func:`smoothest_within` at given point parameters."""

    def __init__(self, surface: Surface, space: SplineSpace, uv: Array, targets: Array,
                 tolerance: Array, drift: Array) -> None:
        self.surface, self.space, self.uv, self.targets = surface, space, uv, targets
        self.free = tolerance > 0
        self.drift, self.length, self.span = drift, space.t[-1], space.t[-1] - space.t[0]
        self.unit = float(np.max(tolerance)) if np.any(self.free) else 1.0
        self.solver: str | None = None
        self.continuity = space.equations()
        self.nodes, self.weights = gauss_nodes(space.t)
        # the tangent plane at each projected point, in an orthonormal frame: |R d| = |J d|
        self.frame = np.linalg.qr(surface.jacobian(uv))[1]

    def flat(self, spline: CubicSpline):
        """The curve ``t -> uv`` of a spline, with a loop's drift."""
        return lambda s: spline(s) + (np.asarray(s) / self.length)[..., None] * self.drift

    def energy(self, spline: CubicSpline) -> float:
        """The bending energy of a spline (:func:`bending_energy`)."""
        return bending_energy(self.surface, self.flat(spline), lambda s: spline(s, 2),
                              self.space.t)

    def deviation(self, spline: CubicSpline, tau: Array) -> Array:
        """Each projected point's 3D distance to the curve at its parameter."""
        return np.linalg.norm(self.surface.point(self.flat(spline)(tau)) - self.targets, axis=1)

    def nearest(self, spline: CubicSpline, tau: Array) -> Array:
        """Each free point's nearest curve parameter (the others stay at their knots)."""
        out = tau.copy()
        f = self.free
        out[f] = nearest_parameters(self.surface, self.flat(spline), self.targets[f], tau[f],
                                    self.space.t, self.space.periodic)
        return out  # a loop's not reduced: ``t / T`` of the drift must follow it

    def solve(self, spline: CubicSpline, tau: Array, radius: Array
              ) -> tuple[CubicSpline, float, Array, float]:
        """Solve with the metric frozen along ``spline`` and the points at ``tau``.

        Returns the spline, the objective, each point's first-order distance and the
        solver's time.
        """
        from meshmap.convex import solve_within

        space, f, unit = self.space, self.free, self.unit
        jac = self.surface.jacobian(self.flat(spline)(self.nodes))
        E = _blocks(jac * np.sqrt(self.weights)[:, None, None]) @ space.second(self.nodes)
        target = (self.uv[f] - (tau[f] / self.length)[:, None] * self.drift).ravel()
        Rb = _blocks(self.frame[f] / unit)
        A, b = Rb @ space.value(tau[f]), Rb @ target
        fixed = ~f
        C = sparse.vstack([self.continuity, space.value(tau[fixed])]).tocsr()
        c = np.concatenate([np.zeros(self.continuity.shape[0]),
                            (self.uv[fixed] - (tau[fixed] / self.length)[:, None]
                             * self.drift).ravel()])
        # each equation in units of its largest coefficient (the C2 rows mix 6 / h and h);
        # the solver's unknowns a step from the current spline, values in units of the
        # tolerance and second derivatives in units of the current ones; the objective in
        # units of the current energy (a noisy interpolant's is many times the solution's)
        rows = 1.0 / np.maximum(abs(C).max(axis=1).toarray().ravel(), 1e-300)
        C, c = sparse.diags(rows) @ C, rows * c
        x0 = space.x_of(spline)
        half = space.size // 2
        m_unit = max(float(np.sqrt(np.mean(x0[half:] ** 2))), unit / self.span**2)
        D = sparse.diags(np.concatenate([np.full(half, unit), np.full(half, m_unit)]))
        norm = max(float(np.sum((E @ x0) ** 2)), 1e-300)
        sol = solve_within((E @ D) / np.sqrt(norm), -(E @ x0) / np.sqrt(norm), A @ D,
                           b - A @ x0, 2, radius[f] / unit, C @ D, c - C @ x0,
                           **({"solver": self.solver} if self.solver else {}))
        first_order = np.zeros(len(tau))
        first_order[f] = sol.residual * unit
        return space.spline(x0 + D @ sol.x), sol.objective * norm, first_order, sol.seconds


def _blocks(mats: Array) -> sparse.csr_matrix:
    """A block-diagonal sparse matrix of the (m, r, 2) blocks, acting on interleaved u, v."""
    m, r, c = mats.shape
    rows = (np.arange(m)[:, None, None] * r + np.arange(r)[None, :, None]).repeat(c, axis=2)
    cols = (np.arange(m)[:, None, None] * c + np.arange(c)[None, None, :]).repeat(r, axis=1)
    return sparse.csr_matrix((mats.ravel(), (rows.ravel(), cols.ravel())), shape=(m * r, m * c))
