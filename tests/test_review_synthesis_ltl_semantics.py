"""Review finding 1: an ``ltl`` task is scored by the class of its DFA's language.

The old scoring "reach an accepting DFA state" counted ``G band`` as won as soon as the
initial cell was in band.  Now (symabs.synthesis.objectives, the paper's Introduction: plans
that "guarantee satisfaction of the high level specifications" on the transition systems of
Definition ``individual:ts``): co-safe -> reach, safety -> stay accepting forever, neither ->
co-Buchi (every prefix from some step on satisfies the formula).

The games are tiny chains (the agent must move one cell left or right each step, no
members, leaving the chain loses); every expected winning set is derived by hand in the
test's comments, not by the library."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from symabs.spec.tasks import Objective, ObjectiveKind, Region
from symabs.spec.temporal_logic import Language, parse_ltl, to_dfa
from symabs.synthesis.fixed_points import solve
from symabs.synthesis.objectives import Acceptance, compile_objective, ltl_acceptance


class Chain:
    """Cells 0 .. n-1; from cell c the successors c-1 and c+1 (n: off the chain, losing)."""

    def __init__(self, n: int) -> None:
        self.n_states = n
        self.successors = np.array([[c - 1 if c > 0 else n, c + 1] for c in range(n)])

    def eroded(self, W: np.ndarray) -> np.ndarray:
        return np.concatenate([W, [False]])


def winning_cells(text: str, n: int, regions: dict[str, set[int]]) -> set[int]:
    """The cells of the chain from which the ``ltl`` task is won (initial automaton state)."""
    names = {
        k: Region(k, "cells", cells=tuple((c,) for c in sorted(v))) for k, v in regions.items()
    }
    aut = compile_objective(Objective(ObjectiveKind.LTL, "tasks.1.ltl", ltl=text), names)
    src = [p.removesuffix(".meets") for p in aut.propositions]  # !R reads R.meets: same cells
    labels = np.array([sum(1 << k for k, p in enumerate(src) if c in regions[p]) for c in range(n)])
    sol = solve(Chain(n), labels, np.ones(n, bool), aut.delta, aut.accepting_mask(), aut.acceptance)
    assert sol.complete
    return set(np.flatnonzero(sol.win[aut.initial]).tolist())


@pytest.mark.parametrize(
    "text, language",
    [
        ("F a", Language.CO_SAFE),
        ("a U b", Language.CO_SAFE),
        ("X a", Language.CO_SAFE),
        ("G a", Language.SAFETY),
        ("N a", Language.SAFETY),
        ("a R b", Language.SAFETY),
        ("G(a -> N b)", Language.SAFETY),
        ("G(a -> X b)", Language.NEITHER),  # a at the end fails, a b after it recovers
        ("a", Language.BOTH),
        ("true", Language.BOTH),
        ("false", Language.BOTH),
        ("F a & G !b", Language.NEITHER),
        ("G(a -> F b)", Language.NEITHER),
        ("X G a", Language.NEITHER),
    ],
)
def test_the_language_classes(text, language):
    assert to_dfa(parse_ltl(text, ["a", "b"])).language is language


def test_the_acceptance_of_each_class():
    assert ltl_acceptance(Language.CO_SAFE) is Acceptance.REACH
    assert ltl_acceptance(Language.BOTH) is Acceptance.REACH
    assert ltl_acceptance(Language.SAFETY) is Acceptance.SAFE
    assert ltl_acceptance(Language.NEITHER) is Acceptance.CO_BUCHI


def test_always_band_of_one_cell_is_lost_everywhere():
    # The agent must leave cell 1 at once, so no run stays in band = {1}; the old scoring
    # (reach an accepting state) won from cell 1.
    assert winning_cells("G band", 4, {"band": {1}}) == set()


def test_always_band_of_two_cells_is_won_inside_it():
    # 1 -> 2 -> 1 -> ... stays in band = {1, 2}; from 0 or 3 the first label is outside.
    assert winning_cells("G band", 4, {"band": {1, 2}}) == {1, 2}
    assert winning_cells("G band", 4, {"band": {1, 2}}) == winning_cells(
        "G band & G band", 4, {"band": {1, 2}}
    )


def test_eventually_is_reach():
    # F t, t = {3}: every cell of the chain walks right to 3.
    assert winning_cells("F t", 4, {"t": {3}}) == {0, 1, 2, 3}


def test_reach_and_always_avoid_is_co_buchi():
    # F t & G !a on 0..4, t = {2}, a = {0}: walk to 2, then bounce 2 <-> 3 forever; from 0
    # the first label is in a.
    assert winning_cells("F t & G !a", 5, {"t": {2}, "a": {0}}) == {1, 2, 3, 4}
    # a = {1, 3} surrounds t = {2}: from 2 the next cell is in a, from 4 or 0 the path to 2
    # crosses a; the old scoring won from 2 (accepting at once).
    assert winning_cells("F t & G !a", 5, {"t": {2}, "a": {1, 3}}) == set()


def test_next_always_is_co_buchi():
    # X G a: from the second configuration on, always in a.  a = {1, 2}: 0 -> 1 -> 2 -> 1..,
    # 3 -> 2 -> 1 ..; a = {1}: no run stays in one cell (the old scoring won from 0 and 2).
    assert winning_cells("X G a", 4, {"a": {1, 2}}) == {0, 1, 2, 3}
    assert winning_cells("X G a", 4, {"a": {1}}) == set()


# -- the classification against a brute-force oracle over words ----------------------------
_ATOMS = st.sampled_from(["a", "b", "true", "false", "!a"])


def _formulas():
    return st.recursive(
        _ATOMS,
        lambda sub: st.one_of(
            st.builds(lambda op, f: f"{op}({f})", st.sampled_from(["F", "G", "X", "N", "!"]), sub),
            st.builds(
                lambda op, f, g: f"({f}) {op} ({g})",
                st.sampled_from(["&", "|", "U", "R", "->"]),
                sub,
                sub,
            ),
        ),
        max_leaves=4,
    )


@settings(max_examples=150, deadline=None)
@given(_formulas())
def test_the_classes_against_words(text):
    """Co-safe: every one-letter extension of an accepted word is accepted; safety: every
    one-letter extension of a rejected non-empty word is rejected.  Words up to the number
    of states reach every reachable state, so checking them decides the class."""
    d = to_dfa(parse_ltl(text, ["a", "b"]))
    assume(d.n_states <= 5)
    letters = [set(), {"a"}, {"b"}, {"a", "b"}]
    co_safe = safety = True
    for n in range(1, d.n_states + 1):
        for word in itertools.product(letters, repeat=n):
            here = d.accepts(list(word))
            for x in letters:
                there = d.accepts([*word, x])
                co_safe &= not (here and not there)
                safety &= not (not here and there)
    want = {
        (True, True): Language.BOTH,
        (True, False): Language.CO_SAFE,
        (False, True): Language.SAFETY,
        (False, False): Language.NEITHER,
    }[co_safe, safety]
    assert d.language is want, text
