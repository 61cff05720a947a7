"""How a placement's goals are combined: met as constraints, or their misses least squares.

The *equations* of a placement are its flat targets (way points, point rims) and its exact
bounds at their global extremes. Two regimes:

==============  ======================================  ========================================
regime          equations                               solutions ranked by
==============  ======================================  ========================================
constrained     equality constraints; the objective     feasible first (every goal met), then
                ``p^T Q p`` is minimised subject to      the objective; infeasible ones by their
                them and to the inequalities            worst miss
least squares   their misses' sum of squares is the     that sum (the objective breaks ties,
                objective (with a tiny ``p^T Q p``)     and misses equal to ``GOAL_MET`` of
                                                        the size are tied)
==============  ======================================  ========================================

``inside`` bounds stay inequality constraints in both (not in the compromise, below); the
other local extremes of an exact bound, and (in the tracked polish) ridge lines, are
inequalities of the constrained regime only.
:func:`meshmap.placement.place` solves an over-determined placement (more equations than the
transform's degrees of freedom) in the least-squares sense, any other constrained; a
constrained solve that meets no goal set falls back to the *compromise*: least squares of
every goal's miss, the inside bounds' too (:class:`Compromise`), finished with every exact
bound's miss counted at whichever extreme is global (:class:`ExactCompromise`).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import TYPE_CHECKING, ClassVar

import numpy as np

from meshmap.tolerances import GOAL_MET, MOVED_LEAST_SQUARES, POLISH_MET

if TYPE_CHECKING:
    from meshmap.placement.problem import Solution


class GoalCombination(ABC):
    """One regime of combining goals (see the module docstring); stateless."""

    #: The regime's name.
    name: ClassVar[str]
    #: Equations are equality constraints (else their misses are minimised).
    equations_constrained: ClassVar[bool]
    #: Inside bounds' misses join the least squares (through slack variables in the polish),
    #: rather than staying inequalities.
    inside_slack: ClassVar[bool] = False
    #: Exact bounds' misses join it through slack variables too (at every local extreme,
    #: rather than at the global one alone).
    exact_slack: ClassVar[bool] = False

    def __repr__(self) -> str:
        return f"<goals combined: {self.name}>"

    def constrains(self, mode: str) -> bool:
        """Whether the polish keeps an extreme goal of ``mode`` (``equal``, ``below``,
        ``reach``) as a constraint (equality at its global extreme, inequalities at the
        others); else its miss is minimised, or (``reach``) left to the ranking."""
        return self.equations_constrained or mode == "below"

    @abstractmethod
    def rank_key(self, sol: Solution, scale: float) -> tuple:
        """Sort key of solutions (the best first) on a surface of size ``scale``."""

    @abstractmethod
    def settled(self, sol: Solution, scale: float) -> bool:
        """Whether the search may stop at ``sol`` rather than refine the next candidate."""

    @abstractmethod
    def round_settled(self, moved: float, sol: Solution, scale: float, step: float,
                      converged: bool = True) -> bool:
        """Whether a polish round that moved ``p`` by ``moved`` (relative) and reached
        ``sol`` ends the polish; ``step`` is the constrained regime's move tolerance and
        ``converged`` whether the round's solver said it converged."""


class Constrained(GoalCombination):
    """Equations met exactly as constraints, the objective least."""

    name = "constrained"
    equations_constrained = True

    def rank_key(self, sol: Solution, scale: float) -> tuple:
        """Feasible first, then the objective; infeasible ones by their worst miss."""
        if sol.violation > GOAL_MET * scale:  # infeasible: the smallest miss first
            return (True, sol.violation, sol.objective)
        return (False, sol.objective, sol.violation)

    def settled(self, sol: Solution, scale: float) -> bool:
        """Every goal is met (the next candidate is refined only while the best misses one)."""
        return sol.violation <= GOAL_MET * scale

    def round_settled(self, moved: float, sol: Solution, scale: float, step: float,
                      converged: bool = True) -> bool:
        """The round converged, barely moved, and every goal is met to ``POLISH_MET``."""
        return converged and moved < step and sol.violation <= POLISH_MET * scale


class LeastSquares(GoalCombination):
    """The equations' misses least in the least-squares sense."""

    name = "least squares"
    equations_constrained = False

    def rank_key(self, sol: Solution, scale: float) -> tuple:
        """The misses' root sum of squares in steps of ``GOAL_MET`` of the size, then the
        objective: compromises whose misses differ by rounding (the same least-squares
        optimum reached from two starts) are told apart by their ``p^T Q p``, not by the
        rounding."""
        with np.errstate(invalid="ignore", over="ignore"):
            step = np.floor(np.sqrt(sol.sse) / (GOAL_MET * scale))
        return (float(step), sol.objective, sol.sse)

    def settled(self, sol: Solution, scale: float) -> bool:
        """Always: the best polished start's refinement is the compromise."""
        return True

    def round_settled(self, moved: float, sol: Solution, scale: float, step: float,
                      converged: bool = True) -> bool:
        """The round barely moved ``p``."""
        return moved < MOVED_LEAST_SQUARES


class Compromise(LeastSquares):
    """Least squares of every goal's miss as :func:`~meshmap.placement.problem.evaluate`
    counts it, an inside bound's (at its global extreme) too: the compromise of goals that
    cannot all be met, ranked by the same sum of squares it minimises. Kept as inequalities,
    inside bounds that no placement keeps (a pattern wider than its band) leave SLSQP with
    incompatible constraints, walking its iteration limit round after round; each inside
    bound gets a slack variable instead, the most its path may pass it by, whose square joins
    the misses (:class:`~meshmap.placement.polish._Tracked`)."""

    name = "compromise"
    inside_slack = True


class ExactCompromise(Compromise):
    """The compromise with every exact bound's miss a slack variable as well: at least the
    miss past the bound at each of its local extremes, and at least the shortfall at its
    touch point. The least sum of squares is then that of the misses as
    :func:`~meshmap.placement.problem.evaluate` counts them, whichever extreme is global;
    :class:`Compromise` counts an exact bound at the one extreme that was global when a round
    began, and as ``p`` moves another can take over (its rounds on Fig. 2 with a similarity
    reach E_cd 0.3575; this one, from there, 0.0914). It is the last refinement of a
    compromise, from the best found (:func:`~meshmap.placement.solver.solve`): run from the
    screened starts, it stopped at local minima of the true sum that the compromise passes."""

    name = "exact compromise"
    exact_slack = True


CONSTRAINED = Constrained()
LEAST_SQUARES = LeastSquares()
COMPROMISE = Compromise()
EXACT_COMPROMISE = ExactCompromise()
