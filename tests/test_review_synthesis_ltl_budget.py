"""Review findings 3 and 5: the LTLf translation's budgets and the DFA's one-line repr.

3: the exploration reads, per state, only the letters of the propositions the state's
obligations mention (``F p0 & ... & F p{n-1}`` has 2**n states; a state with k pending
propositions is expanded on 2**k letters, not 2**n), has a time budget refused with an
estimate, and ``max_states`` is validated.  5: ``repr(dfa)`` is one line of at most 200
characters (issue 26 item 2).  The oracle of the F-conjunction is written here: its minimal
DFA remembers the set of propositions seen (2**n states), accepting when all are."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from symabs.core.errors import ResourceRefusal, SpecError
from symabs.spec.temporal_logic import parse_ltl, to_dfa


def conjunction(n: int):
    props = [f"p{i}" for i in range(n)]
    return parse_ltl(" & ".join(f"F {p}" for p in props), props)


@pytest.mark.parametrize("n", [1, 3, 5, 8])
def test_the_eventually_conjunction_remembers_the_seen_set(n):
    d = to_dfa(conjunction(n))
    assert d.n_states == 2**n and len(d.accepting) == 1
    rng = np.random.default_rng(n)
    for _ in range(200):  # the oracle: accepted iff every proposition occurs somewhere
        length = int(rng.integers(1, 6))
        word = rng.integers(0, 1 << n, size=length)
        seen = int(np.bitwise_or.reduce(word))
        trace = [{f"p{i}" for i in range(n) if w >> i & 1} for w in word.tolist()]
        assert d.accepts(trace) == (seen == (1 << n) - 1)


@pytest.mark.slow
def test_ten_propositions_translate():
    # 8.3 s at n = 9 and 28.5 s at n = 10 before (2**n letters per state); the time is
    # measured in benchmarks, here only the result.
    d = to_dfa(conjunction(10))
    assert d.n_states == 1024 and d.delta.shape == (1024, 1024)


def test_the_time_budget_refuses_with_an_estimate():
    with pytest.raises(ResourceRefusal, match="above the budget") as err:
        to_dfa(conjunction(11), max_seconds=1e-9)
    assert err.value.seconds is not None and err.value.seconds > 0
    assert err.value.limit_s == 1e-9 and "states" in str(err.value)


@pytest.mark.parametrize("bad", [-1, 0, 1.5, True, "10", None, math.inf])
def test_max_states_is_validated(bad):
    with pytest.raises(SpecError, match="positive integer") as err:
        to_dfa(parse_ltl("F a", ["a"]), max_states=bad)
    assert err.value.field == "max_states"


@pytest.mark.parametrize("bad", [-1, 0, math.nan, math.inf, True, "1"])
def test_max_seconds_is_validated(bad):
    with pytest.raises(SpecError, match="positive finite") as err:
        to_dfa(parse_ltl("F a", ["a"]), max_seconds=bad)
    assert err.value.field == "max_seconds"


def test_no_time_budget():
    assert to_dfa(parse_ltl("a U b", ["a", "b"]), max_seconds=None).n_states == 3


def test_letters_outside_a_state_are_spread_correctly():
    # X^3 a over 4 propositions, every trace of length 4 against the definition.
    props = ["a", "b", "c", "d"]
    d = to_dfa(parse_ltl("X X X a & G(b -> N c)", props))
    letters = range(16)
    for word in itertools.product(letters, repeat=4):
        trace = [{p for k, p in enumerate(props) if w >> k & 1} for w in word]
        want = "a" in trace[3] and all(
            "b" not in trace[i] or i == 3 or "c" in trace[i + 1] for i in range(4)
        )
        assert d.accepts(trace) == want


@pytest.mark.parametrize("n", [1, 6, 12])
def test_repr_is_one_short_line(n):
    props = [f"proposition_with_a_long_name_{i}" for i in range(n)]
    d = to_dfa(parse_ltl(" | ".join(f"X {p}" for p in props), props))
    text = repr(d)
    assert "\n" not in text and len(text) <= 200, text
    assert text.startswith("DFA(") and f"n_states={d.n_states}" in text
    assert f"{d.delta.shape[0]}x{d.delta.shape[1]}" in text
