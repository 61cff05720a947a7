"""``place`` with its warnings silenced (flattened patterns, over-determined goals), for tests
that check the placement itself (the warnings have tests of their own), and a record of the
refinements a placement runs."""

from __future__ import annotations

import warnings
from dataclasses import dataclass

from meshmap.placement import place


def place_quietly(*args, **kwargs):
    """:func:`meshmap.placement.place`, warnings ignored."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return place(*args, **kwargs)


@dataclass
class Refinement:
    """One call of the solver's ``refine``: the problem (its goals' combination says the
    regime), the solution it started from, the rounds asked for (empty: the default) and
    what it returned."""

    problem: object
    start: object
    rounds: tuple
    result: object


def record_refinements(monkeypatch) -> list[Refinement]:
    """Every ``refine`` the solver runs from now on (until ``monkeypatch.undo()``), in order."""
    from meshmap.placement import solver

    seen: list[Refinement] = []
    refine = solver.refine

    def spy(problem, start, *rounds):
        out = refine(problem, start, *rounds)
        seen.append(Refinement(problem, start, rounds, out))
        return out

    monkeypatch.setattr(solver, "refine", spy)
    return seen
