"""Review finding 2: valid LTLf must not overflow the recursion limit.

Long chains of ``&`` and ``|`` are one flat n-ary node (parsed without recursion), and the
depth limit :data:`symabs.spec.temporal_logic.MAX_DEPTH` counts nesting levels (one per open
parenthesis, prefix operator or pending binary operator), as its message says."""

from __future__ import annotations

import pytest

from symabs.core.errors import SpecError
from symabs.spec.temporal_logic import MAX_DEPTH, Op, parse_ltl, to_dfa


def test_a_900_term_disjunction_is_one_node_and_translates():
    f = parse_ltl("F(" + "|".join(["g"] * 900) + ")", ["g"])
    assert f.node.op is Op.EVENTUALLY and len(f.node.args[0].args) == 900
    assert f == parse_ltl(str(f), ["g"]) and len(repr(f)) <= 200 and "\n" not in repr(f)
    assert len(repr(f.node)) > 900 * 10  # the tree's repr is complete
    d = to_dfa(f)
    assert d == to_dfa(parse_ltl("F g", ["g"]))  # g | g | ... | g is g


def test_a_500_term_conjunction_translates():
    d = to_dfa(parse_ltl("&".join(["a"] * 500), ["a"]))
    assert d == to_dfa(parse_ltl("a", ["a"])) and d.n_states == 3


@pytest.mark.parametrize("n", [300, 400, 600])
def test_long_chains_compare_print_and_repr(n):
    text = "&".join(("a", "X b", "(a|b)")[k % 3] for k in range(n))
    f = parse_ltl(text, ["a", "b"])
    assert f == parse_ltl(text, ["a", "b"]) and parse_ltl(str(f), ["a", "b"]) == f
    assert repr(f).startswith("Formula(") and len(f.node.args) == n


def test_parentheses_of_the_same_junction_are_flattened():
    assert parse_ltl("(a & b) & (a & (b & a))", ["a", "b"]).node.args == (
        parse_ltl("a & b & a & b & a", ["a", "b"]).node.args
    )


def test_the_limit_counts_nesting_levels():
    ok = "(" * MAX_DEPTH + "a" + ")" * MAX_DEPTH
    assert str(parse_ltl(ok, ["a"])) == "a"
    assert str(parse_ltl("(" * 20 + "F a" + ")" * 20, ["a"])) == "F a"
    assert str(parse_ltl("!" * MAX_DEPTH + "a", ["a"])).count("!") == MAX_DEPTH
    deep = "(" * (MAX_DEPTH + 1) + "a" + ")" * (MAX_DEPTH + 1)
    with pytest.raises(SpecError, match=f"more than {MAX_DEPTH} levels"):
        parse_ltl(deep, ["a"])
    with pytest.raises(SpecError, match="nests too deeply"):
        parse_ltl("!" * (MAX_DEPTH + 1) + "a", ["a"])


def test_a_maximally_deep_formula_translates_prints_and_compares():
    text = "".join("G (a | " if k % 2 else "F (b & " for k in range(MAX_DEPTH // 3))
    text += "a" + ")" * (MAX_DEPTH // 3)
    f = parse_ltl(text, ["a", "b"])
    assert parse_ltl(str(f), ["a", "b"]) == f and repr(f)
    assert to_dfa(f).n_states >= 2
