"""Red team 3 (issue 24 item 6), ``redteam3/repro_hangs_misc.sh``: parsing a template's
expansion was quadratic in the degree (one agent with the documented 1,000 neighbours took
80 s; degrees 0..200 in one network over 90 s): every binary node asked
``ast.get_source_segment``, which splits the whole text again.  The parser now computes the
line offsets once (:meth:`symabs.spec.expressions._Ctx._segment`); the test checks that
the quadratic path is not taken and that the segments equal the library's (an independent
oracle: ``ast.get_source_segment`` itself)."""

from __future__ import annotations

import ast
from fractions import Fraction
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from symabs.spec import expressions
from symabs.spec.network import PLACEHOLDER_SELF, expansion_limit, placeholder_ids
from symabs.spec.parse import load_spec
from symabs.spec.templates import DynamicsTemplate

SPECS = Path(__file__).parent / "specs" / "redteam3"


def _parse(text: str, ids: set[str]):
    return expressions.parse_expression(
        text, 2, {"rho": Fraction(10)}, ids, max_length=max(4000, 20 * len(text))
    )


def test_1000_neighbours_never_split_the_text_per_node(monkeypatch) -> None:
    """The expansion for the documented maximum degree is parsed without a call of
    ``ast.get_source_segment`` (the quadratic path)."""
    calls = []
    real = ast.get_source_segment
    monkeypatch.setattr(ast, "get_source_segment", lambda *a, **k: calls.append(1) or real(*a))
    t = DynamicsTemplate.parse("sat(mean_j(x_j - x_i), rho)")
    d = 1000
    expr = expressions.parse_expression(
        t.canonical(d),
        2,
        {"rho": Fraction(10)},
        {PLACEHOLDER_SELF, *placeholder_ids(d)},
        max_length=expansion_limit(d),
    )
    assert not calls
    assert len(expr.agents) == d + 1


def test_the_star_network_loads(monkeypatch) -> None:
    """``net_star1000.toml``: one agent with 1,000 neighbours (the repro's 84 s parse)."""
    calls = []
    real = ast.get_source_segment
    monkeypatch.setattr(ast, "get_source_segment", lambda *a, **k: calls.append(1) or real(*a))
    spec = load_spec(SPECS / "net_star1000.toml")
    assert int(spec.network.degrees.max()) == 1000
    assert not calls


_TERM = st.sampled_from(["x1", "x2", "[1, 2]", "2*x1", "sat(x2 - x1, rho)", "norm(x1)*x2"])


@st.composite
def _texts(draw):
    terms = draw(st.lists(_TERM, min_size=1, max_size=8))
    ops = draw(st.lists(st.sampled_from([" + ", " - ", "\n + ", " +\n  "]), min_size=7))
    text = terms[0]
    for t, op in zip(terms[1:], ops, strict=False):
        text = f"({text}{op}{t})" if draw(st.booleans()) else f"{text}{op}{t}"
    return text


@settings(max_examples=150, deadline=None)
@given(_texts())
def test_segments_equal_the_librarys(text) -> None:
    """Every node's segment is the one ``ast.get_source_segment`` gives (multi-line too)."""
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except SyntaxError:
        return
    ctx = expressions._Ctx(text, 2, {"rho": Fraction(10)}, {"1", "2"}, {"1", "2"})
    for node in ast.walk(tree):
        if hasattr(node, "lineno"):
            assert ctx._segment(node) == ast.get_source_segment(ctx.src_text, node)


@pytest.mark.parametrize("text", ["x1 + x2", "x1\r\n + x2", "x1 + x2 # é"])
def test_other_texts_take_the_librarys_way(text) -> None:
    ctx = expressions._Ctx(text, 2, {}, {"1", "2"}, {"1", "2"})
    assert (ctx._starts is None) == (not text.isascii() or "\r" in text)
