"""LTLf tasks (issue 25 item 1): the parser and the translation to minimal DFAs.

The specifications that the abstractions are built for (the paper's Introduction, planned on
the transition systems of Definition ``individual:ts`` and realized by Proposition
``discrete:transitions:result``) are stated in LTL over finite traces.  The oracle here is an
independent second version: the semantics of De Giacomo and Vardi (2013) written straight from
the definition (quantifiers over positions), on syntax trees built by the test's own generator
(tuples, not the module's ``Node``), compared with ``DFA.accepts`` on *every* trace up to
length 6 over two propositions and up to length 5 over three.
"""

from __future__ import annotations

import itertools
import subprocess
import sys
from functools import cache

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from symabs.core.errors import ResourceRefusal, SpecError
from symabs.spec.temporal_logic import DFA, MAX_DEPTH, Op, parse_ltl, to_dfa

# -- the independent oracle -------------------------------------------------------------
# A tree is ("p", name) | ("true",) | ("false",) | (op, sub) | (op, left, right) with op in
# ! X N F G & | -> <-> U R.  holds() is the definition, position by position.


def holds(tree: tuple, trace: tuple[frozenset[str], ...], i: int = 0) -> bool:
    """w, i |= tree for a non-empty finite trace w (LTLf, De Giacomo and Vardi 2013)."""

    @cache
    def sat(t: tuple, i: int) -> bool:
        last = len(trace) - 1
        op = t[0]
        if op == "p":
            return t[1] in trace[i]
        if op == "true":
            return True
        if op == "false":
            return False
        if op == "!":
            return not sat(t[1], i)
        if op == "&":
            return sat(t[1], i) and sat(t[2], i)
        if op == "|":
            return sat(t[1], i) or sat(t[2], i)
        if op == "->":
            return (not sat(t[1], i)) or sat(t[2], i)
        if op == "<->":
            return sat(t[1], i) == sat(t[2], i)
        if op == "X":
            return i < last and sat(t[1], i + 1)
        if op == "N":
            return i == last or sat(t[1], i + 1)
        if op == "F":
            return any(sat(t[1], j) for j in range(i, last + 1))
        if op == "G":
            return all(sat(t[1], j) for j in range(i, last + 1))
        if op == "U":
            return any(
                sat(t[2], j) and all(sat(t[1], k) for k in range(i, j)) for j in range(i, last + 1)
            )
        if op == "R":  # psi holds until and including the first phi, or forever
            return all(
                sat(t[2], j) or any(sat(t[1], k) for k in range(i, j)) for j in range(i, last + 1)
            )
        raise AssertionError(op)

    return sat(tree, i)


def text_of(tree: tuple) -> str:
    """Fully parenthesized text of an oracle tree (the test's own printer)."""
    op = tree[0]
    if op == "p":
        return tree[1]
    if op in ("true", "false"):
        return op
    if len(tree) == 2:
        return f"{op}({text_of(tree[1])})"
    return f"({text_of(tree[1])}) {op} ({text_of(tree[2])})"


def all_traces(props: tuple[str, ...], max_len: int):
    letters = [
        frozenset(p for k, p in enumerate(props) if mask >> k & 1)
        for mask in range(1 << len(props))
    ]
    for n in range(1, max_len + 1):
        yield from itertools.product(letters, repeat=n)


def accepted_by_table(dfa: DFA, max_len: int) -> dict[int, np.ndarray]:
    """Every trace of each length run through delta at once, in itertools.product order."""
    k = 1 << len(dfa.propositions)
    out = {}
    for n in range(1, max_len + 1):
        words = np.array(list(itertools.product(range(k), repeat=n)), dtype=np.int64)
        q = np.full(len(words), dfa.initial)
        for col in range(n):
            q = dfa.delta[q, words[:, col]]
        out[n] = np.isin(q, list(dfa.accepting))
    return out


def mask_of(letter: frozenset[str], props: tuple[str, ...]) -> int:
    return sum(1 << k for k, p in enumerate(props) if p in letter)


def check_against_oracle(tree: tuple, props: tuple[str, ...], max_len: int) -> None:
    dfa = to_dfa(parse_ltl(text_of(tree), props))
    table = accepted_by_table(dfa, max_len)
    counters = dict.fromkeys(table, 0)
    for trace in all_traces(props, max_len):
        expected = holds(tree, trace)
        n = len(trace)
        got_table = bool(table[n][counters[n]])
        counters[n] += 1
        assert got_table == expected, (text_of(tree), [sorted(s) for s in trace])
    for trace in itertools.islice(all_traces(props, max_len), 0, None, 97):
        assert dfa.accepts(trace) == holds(tree, trace)  # the method agrees with the table
    assert not dfa.accepts([])  # the empty trace is not an LTLf trace


P, Q, R = ("p", "a"), ("p", "b"), ("p", "c")
FIXED = [
    ("F", P),
    ("G", P),
    ("U", P, Q),
    ("R", P, Q),
    ("G", ("->", P, ("F", Q))),
    ("X", P),
    ("N", P),
    ("X", ("G", P)),
    ("N", ("F", P)),
    ("G", ("F", P)),
    ("F", ("G", P)),
    ("&", ("G", ("->", P, ("X", Q))), ("F", P)),
    ("U", ("!", P), ("&", Q, ("N", ("false",)))),
    ("<->", ("F", P), ("G", Q)),
    ("->", ("X", ("X", P)), ("U", Q, ("N", P))),
    ("true",),
    ("false",),
]
FIXED3 = [
    ("&", ("F", P), ("&", ("F", Q), ("G", ("!", R)))),  # reach a and b, always avoid c
    ("U", ("!", R), ("&", P, ("X", ("F", Q)))),  # avoid c until a, then eventually b
    ("G", ("->", P, ("N", ("|", Q, R)))),
    ("R", ("|", P, Q), ("X", R)),
]


@pytest.mark.parametrize("tree", FIXED, ids=text_of)
def test_every_trace_up_to_6_over_2_propositions(tree):
    check_against_oracle(tree, ("a", "b"), 6)


@pytest.mark.parametrize("tree", FIXED3, ids=text_of)
def test_every_trace_up_to_5_over_3_propositions(tree):
    check_against_oracle(tree, ("a", "b", "c"), 5)


def trees(props: tuple[str, ...]):
    leaves = st.sampled_from([("p", p) for p in props] + [("true",), ("false",)])
    unary = st.sampled_from(["!", "X", "N", "F", "G"])
    binary = st.sampled_from(["&", "|", "->", "<->", "U", "R"])
    return st.recursive(
        leaves,
        lambda sub: st.one_of(st.tuples(unary, sub), st.tuples(binary, sub, sub)),
        max_leaves=7,
    )


@given(trees(("a", "b")))
def test_random_formulas_against_the_oracle(tree):
    check_against_oracle(tree, ("a", "b"), 5)


@given(trees(("a", "b")))
def test_negation_complements_on_non_empty_traces(tree):
    props = ("a", "b")
    pos = to_dfa(parse_ltl(text_of(tree), props))
    neg = to_dfa(parse_ltl(f"!({text_of(tree)})", props))
    for trace in all_traces(props, 4):
        assert pos.accepts(trace) != neg.accepts(trace)


# -- minimality and canonical numbering (an independent table-filling check) --------------
def distinguishable_pairs(dfa: DFA) -> set[tuple[int, int]]:
    n, acc = dfa.n_states, dfa.accepting
    marked = {(p, q) for p in range(n) for q in range(n) if (p in acc) != (q in acc)}
    changed = True
    while changed:
        changed = False
        for p in range(n):
            for q in range(n):
                if (p, q) in marked:
                    continue
                if any(
                    (int(dfa.delta[p, c]), int(dfa.delta[q, c])) in marked
                    for c in range(dfa.delta.shape[1])
                ):
                    marked.add((p, q))
                    changed = True
    return marked


@given(trees(("a", "b")))
def test_minimal_reachable_and_complete(tree):
    dfa = to_dfa(parse_ltl(text_of(tree), ("a", "b")))
    n = dfa.n_states
    assert dfa.delta.shape == (n, 4) and dfa.initial == 0
    seen, stack = {0}, [0]
    while stack:
        for t in dfa.delta[stack.pop()].tolist():
            if t not in seen:
                seen.add(t)
                stack.append(t)
    assert seen == set(range(n))
    marked = distinguishable_pairs(dfa)
    assert all((p, q) in marked for p in range(n) for q in range(n) if p != q)
    sinks = [q for q in range(n) if q not in dfa.accepting and (dfa.delta[q] == q).all()]
    assert dfa.trap == (sinks[0] if sinks else None) and len(sinks) <= 1


EQUIVALENT = [
    ("!(a U b)", "!a R !b"),
    ("G a", "!F !a"),
    ("F a", "true U a"),
    ("G a", "false R a"),
    ("a -> b", "!a | b"),
    ("!X a", "N !a"),
    ("WX a", "N a"),
    ("G F a", "F G a"),  # on finite traces both say: a at the last position
    ("G F a", "F(a & N false)"),
    ("a <-> b", "(a -> b) & (b -> a)"),
    ("X true", "!N false"),
]


@pytest.mark.parametrize("left,right", EQUIVALENT)
def test_equivalent_formulas_give_identical_canonical_dfas(left, right):
    a, b = to_dfa(parse_ltl(left, ["a", "b"])), to_dfa(parse_ltl(right, ["a", "b"]))
    assert a == b and hash(a) == hash(b)
    assert np.array_equal(a.delta, b.delta)


def test_different_languages_give_different_dfas():
    assert to_dfa(parse_ltl("X a", ["a"])) != to_dfa(parse_ltl("N a", ["a"]))


# -- fixed cases ---------------------------------------------------------------------------
def dfa(text, props=("a", "b")):
    return to_dfa(parse_ltl(text, props))


def test_eventually():
    d = dfa("F a")
    assert d.accepts([{"a"}]) and d.accepts([set(), {"b"}, {"a", "b"}])
    assert not d.accepts([set()]) and not d.accepts([{"b"}, {"b"}])
    assert d.n_states == 2 and d.trap is None  # every prefix can still reach a


def test_always():
    d = dfa("G a")
    assert d.accepts([{"a"}] * 4) and not d.accepts([{"a"}, {"b"}, {"a"}])
    assert d.n_states == 3 and d.trap is not None  # initial, a-so-far (accepting), trap
    assert d.step(d.initial, {"b"}) == d.trap


def test_until():
    d = dfa("a U b")
    assert d.accepts([{"b"}]) and d.accepts([{"a"}, {"a"}, {"b"}])
    assert not d.accepts([{"a"}]) and not d.accepts([set(), {"b"}])
    assert d.delta.tolist() == [[1, 0, 2, 2], [1, 1, 1, 1], [2, 2, 2, 2]]
    assert d.accepting == {2} and d.trap == 1


def test_response_on_finite_traces():
    d = dfa("G(a -> F b)")
    assert d.accepts([set()]) and d.accepts([{"a"}, set(), {"b"}]) and d.accepts([{"a", "b"}])
    assert not d.accepts([{"a"}]) and not d.accepts([{"b"}, {"a"}])  # the last a is unanswered
    assert d.n_states == 3 and d.trap is None


def test_next_and_weak_next_at_the_end_of_a_trace():
    strong, weak = dfa("X a"), dfa("N a")
    assert not strong.accepts([{"a"}]) and weak.accepts([{"a"}])  # no next position
    assert not strong.accepts([{"a"}, set()]) and not weak.accepts([{"a"}, set()])
    assert strong.accepts([set(), {"a"}]) and weak.accepts([set(), {"a"}])
    assert dfa("WX a") == weak
    last = dfa("N false")  # true exactly at the last position
    assert last.accepts([set()]) and not last.accepts([set(), set()])


def test_constants():
    assert dfa("true").n_states == 2 and dfa("true").accepts([set()])
    f = dfa("false")
    assert f.n_states == 1 and f.trap == 0 and not f.accepts([{"a"}])


def test_columns_follow_the_given_proposition_order():
    two = dfa("a U b", ("a", "b"))
    three = dfa("a U b", ("c", "b", "a"))  # bit 0 = c, bit 1 = b, bit 2 = a
    assert three.propositions == ("c", "b", "a") and three.delta.shape == (3, 8)
    for mask in range(8):
        truth = {p for k, p in enumerate(three.propositions) if mask >> k & 1}
        assert three.letter(truth) == mask
        assert np.array_equal(three.delta[:, mask], two.delta[:, two.letter(truth - {"c"})])
    assert dfa("a U b", {"b", "a"}).propositions == ("a", "b")  # a set is sorted


def test_delta_is_read_only_and_int():
    d = dfa("G(a -> F b)")
    assert np.issubdtype(d.delta.dtype, np.integer)
    with pytest.raises(ValueError):
        d.delta[0, 0] = 1


# -- parser: precedence, round trip ----------------------------------------------------------
PRECEDENCE = [
    ("a & b | a", "(a & b) | a"),
    ("a | b & a", "a | (b & a)"),
    ("a -> b -> a", "a -> (b -> a)"),
    ("a <-> b -> a", "a <-> (b -> a)"),
    ("a | b -> a & b", "(a | b) -> (a & b)"),
    ("a U b U a", "a U (b U a)"),
    ("a R b U a", "a R (b U a)"),
    ("F a U b", "(F a) U b"),
    ("a U b & a", "(a U b) & a"),
    ("!a U b", "(!a) U b"),
    ("G a -> F b", "(G a) -> (F b)"),
    ("X X a", "X (X a)"),
    ("!X a", "!(X a)"),
    ("a & b & a", "(a & b) & a"),
]


@pytest.mark.parametrize("text,explicit", PRECEDENCE)
def test_precedence(text, explicit):
    assert parse_ltl(text, ["a", "b"]) == parse_ltl(explicit, ["a", "b"])


def test_tree_shape():
    f = parse_ltl("F a U b", ["a", "b"])
    assert f.node.op is Op.UNTIL and f.node.args[0].op is Op.EVENTUALLY
    assert f.used == {"a", "b"} and f.text == "F a U b"


@given(trees(("a", "b", "c")))
def test_round_trip(tree):
    f = parse_ltl(text_of(tree), ("a", "b", "c"))
    assert parse_ltl(str(f), ("a", "b", "c")) == f


# -- bad input ----------------------------------------------------------------------------
BAD = [
    ("", "empty"),
    ("   ", "empty"),
    ("F", "ends where an operand"),
    ("a &", "ends where an operand"),
    ("(a", "expected ')'"),
    ("a)", "expected an operator or the end, found ')'"),
    ("a b", "found 'b' at column 3"),
    ("Fa", "write 'F a'"),
    ("a $ b", "unexpected character '$' at column 3"),
    ("a <- b", "unexpected character '<'"),
    ("a = b", "unexpected character '='"),
    ("wall", "unknown proposition 'wall' at column 1"),
    ("a U", "ends where an operand"),
    ("U a", "found 'U'"),
    ("true false", "found 'false'"),
    ("__import__('os')", 'unexpected character "\'" at column 12'),
    ("a && b", "found '&' at column 4"),
    ("(" * (MAX_DEPTH + 5) + "a" + ")" * (MAX_DEPTH + 5), "nests too deeply"),
    ("!" * 5000 + "a", "at most 4000 characters"),
    ("!" * 500 + "a", "nests too deeply"),
    ("a U " * 200 + "a", "nests too deeply"),
]


@pytest.mark.parametrize("text,fragment", BAD)
def test_bad_formulas(text, fragment):
    with pytest.raises(SpecError) as err:
        parse_ltl(text, ["a", "b"])
    assert err.value.field == "ltl" and fragment in str(err.value)
    assert err.value.value == text or len(text) > 1000


@pytest.mark.parametrize(
    "props,fragment",
    [
        (["a", "F"], "reserved word 'F'"),
        (["a", "true"], "reserved word 'true'"),
        (["a-b"], "a proposition is a name"),
        (["a", "a"], "listed twice"),
        ("ab", "not one string"),
        ([f"p{k}" for k in range(21)], "at most 20"),
        ([3], "a proposition is a name"),
    ],
)
def test_bad_propositions(props, fragment):
    with pytest.raises(SpecError) as err:
        parse_ltl("true", props)
    assert err.value.field == "ltl" and fragment in str(err.value)


def test_bad_text_type():
    with pytest.raises(SpecError, match="a formula is a string"):
        parse_ltl(None, ["a"])  # type: ignore[arg-type]


def test_bad_letters():
    d = dfa("F a")
    with pytest.raises(SpecError, match="not a proposition of this automaton"):
        d.step(0, {"c"})
    with pytest.raises(SpecError, match="not one string"):
        d.accepts(["a"])
    with pytest.raises(SpecError, match="states are 0..1"):
        d.step(2, set())


def test_bad_dfa():
    with pytest.raises(SpecError, match="shape"):
        DFA(("a",), 1, 0, frozenset(), np.zeros((1, 3), dtype=int))
    with pytest.raises(SpecError, match="states are"):
        DFA(("a",), 1, 0, frozenset(), np.ones((1, 2), dtype=int))
    with pytest.raises(SpecError, match="accepting"):
        DFA(("a",), 1, 0, frozenset({1}), np.zeros((1, 2), dtype=int))


def test_refusals():
    with pytest.raises(ResourceRefusal, match="more than 5 states"):
        to_dfa(parse_ltl("F(a & X X X X X b)", ["a", "b"]), max_states=5)
    many = [f"p{k}" for k in range(13)]
    with pytest.raises(ResourceRefusal, match="13 propositions"):
        to_dfa(parse_ltl(" & ".join(f"F {p}" for p in many), many))


def test_minimal_size_of_a_counting_formula():
    # F(a & X^k b): until it is met, the DFA must remember the a-bits of the last k letters
    # (two different histories are told apart by a b at the offset where they differ):
    # 2**k states, plus the accepting sink.
    sizes = [dfa("F(a & " + "X " * k + "b)").n_states for k in range(7)]
    assert sizes == [2**k + 1 for k in range(7)]


def test_no_sympy_or_z3():
    code = (
        "import sys, symabs.spec.temporal_logic as t; "
        "t.to_dfa(t.parse_ltl('G(a -> F b)', ['a', 'b'])); "
        "assert 'sympy' not in sys.modules and 'z3' not in sys.modules, sorted(sys.modules)"
    )
    subprocess.run([sys.executable, "-c", code], check=True)
