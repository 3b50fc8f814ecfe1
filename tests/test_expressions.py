"""The restricted expression parser: hardening against bad input, exact
constants, and sound translation invariance."""

from __future__ import annotations

import time
from fractions import Fraction as F

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from symabs.errors import ExpressionError
from symabs.expressions import (
    CONSTANT_ENCLOSURES,
    MAX_EXPONENT,
    Node,
    parse_expression,
)

AGENTS = {"1", "2", "3", "4"}


def parse(text: str, dim: int = 2, params=None):
    return parse_expression(text, dim, params or {"rho": F(10)}, AGENTS)


# -- Task D: bad input raises ExpressionError naming the expression and the rule -------
@pytest.mark.parametrize(
    "text,fragment",
    [
        ("-" * 3000 + "x1", "nested too deeply"),
        ("-" * 70 + "x1", "nested too deeply"),
        ("sin(" * 100 + "x1" + ")" * 100, "nested too deeply"),
        ("x1[True]", "bool"),
        ("x1[False] * x1", "bool"),
        ("1e400*x1", "1e300"),
        ("-1e400*x1", "1e300"),
        ("1e-400*x1", "1e-300"),
        ("1" + "0" * 301 + "*x1", "1e300"),
        ("1" * 301 + "*x1", "significant digits"),
        ("1." + "1" * 120 + "*x1", "significant digits"),
        ("1e300*1e300*x1", "not finite"),
        ("(x2 - x1)/0", "division by the constant 0"),
        ("(x2 - x1)/0.0", "division by the constant 0"),
        ("x1/(1 - 1)", "division by the constant 0"),
        ("x1/(rho - 10)", "division by the constant 0"),
        ("x1**1e6", f"|p| <= {MAX_EXPONENT}"),
        ("x1**(-100)", f"|p| <= {MAX_EXPONENT}"),
        ("x1**x2[0]", "exponent must be a constant"),
        ("sqrt(-1)*x1", "not finite"),
        ("x1 + \0", "syntax error"),
    ],
)
def test_bad_input_raises_expression_error(text, fragment):
    t0 = time.perf_counter()
    with pytest.raises(ExpressionError) as exc:
        parse(text)
    assert time.perf_counter() - t0 < 2.0
    msg = str(exc.value)
    assert fragment in msg, msg
    assert msg.startswith("dynamics ") and text[:20].replace("\0", "\\x00") in msg


@pytest.mark.parametrize(
    "value,fragment",
    [
        (F(10) ** 400, "1e300"),
        (F(1, 10**400), "1e-300"),
        (float("inf"), "not finite"),
        (True, "not a number"),
    ],
)
def test_bad_parameters_raise_expression_error(value, fragment):
    with pytest.raises(ExpressionError, match="rho") as exc:
        parse("sat(x2 - x1, rho)", params={"rho": value})
    assert fragment in str(exc.value)


def test_limits_are_inclusive():
    parse("1e300*sat(x2 - x1, 1)")
    parse("1e-300*x1")
    parse("x1**64")
    parse("0.000*x1")
    parse("1." + "1" * 99 + "*x1")
    assert parse("-" * 59 + "x1").evaluate({"1": np.array([1.0, 2.0])}).tolist() == [-1.0, -2.0]


TOKENS = [
    "x1",
    "x2",
    "x9",
    "[",
    "]",
    "(",
    ")",
    ",",
    "+",
    "-",
    "*",
    "/",
    "**",
    "0",
    "1e400",
    "2.5",
    "sat",
    "norm",
    "dot",
    "sin",
    "True",
    "pi",
    "rho",
    "[0]",
    "[5]",
    "lambda",
    ".",
    "'a'",
    "=",
    ":",
]


@settings(max_examples=300)
@given(st.lists(st.sampled_from(TOKENS), min_size=1, max_size=14))
def test_fuzzed_input_raises_only_expression_error(tokens):
    text = " ".join(tokens)
    try:
        ex = parse(text)
    except ExpressionError:
        return
    with np.errstate(all="ignore"):
        out = ex.evaluate({k: np.ones((3, 2)) for k in ("1", "2")})
    assert out.shape == (3, 2)


# -- exact constants ---------------------------------------------------------------------
def test_number_nodes_carry_exact_enclosures():
    assert parse("0.1").root.exact == (F(1, 10), F(1, 10))
    assert parse("-2.5").root.exact == (F(-5, 2), F(-5, 2))
    assert parse("rho").root.exact == (F(10), F(10))
    assert parse("0.10000000000000000001").root.exact == (F(10**19 + 1, 10**20),) * 2
    assert parse("1_000").root.exact == (F(1000),) * 2 and parse("0x10").root.exact == (F(16),) * 2
    assert parse("pi").root.exact == CONSTANT_ENCLOSURES["pi"]
    assert parse("(1 + 2)/3 - 1/3").root.exact == (F(2, 3), F(2, 3))
    assert parse("2**10").root.exact == (F(1024), F(1024))
    assert parse("sin(1)").root.exact is None  # not rational: the calculus encloses it


def test_node_layout_and_equality_unchanged():
    ex = parse("sat(x2 - x1, rho)")
    sat = ex.root
    assert sat.op == "sat" and sat.args[0].op == "sub" and sat.args[1].args == (10.0,)
    assert Node("num", (1.0,), "s", True) == Node(
        "num", (1.0,), "s", True, exact=(F(1), F(1)), src="1"
    )
    out = ex.evaluate({"1": np.zeros(2), "2": np.array([30.0, 40.0])})
    assert out.tolist() == [6.0, 8.0]


# -- Task C: translation invariance --------------------------------------------------------
@pytest.mark.parametrize(
    "text",
    [
        "sat(x2 - x1, rho)",
        "sat((x2 + x4)/2 - x1, rho)",
        "0",
        "[9, 0] + 0*x2",
        "[x1[0] - x2[0], x1[1] - x2[1]]",
        "norm(x2 - x1) * sat(x2 - x1, 1)",
        "(x2 - x1)/2 + [1, 1]",
        "pi*(x2 - x1)",
        "sat([x2[1] - x1[1], x3[0] - x1[0]], 2)",
        "tanh(x2 - x1)*dot(x2 - x1, x3 - x1)",
    ],
)
def test_invariant_expressions_stay_invariant(text):
    assert parse(text).translation_invariant


@pytest.mark.parametrize(
    "text",
    [
        "sat([x1[1] - x1[0], 0], 10)",  # a common shift (c0, c1) adds c1 - c0
        "sat([x2[0] - x1[1], 0], 10)",
        "x1",
        "sat(x1, 1)",
        "sat(x2 - x1, 1) + 0*sqrt(x1)",  # NaN for negative x1: not a shift-free function
        "[x1[0] + x2[0], 0]",
        "norm(x1)*sat(x2 - x1, 1)",
        "2*x2 - x1",
    ],
)
def test_non_invariant_expressions_are_classified_so(text):
    assert not parse(text).translation_invariant


def test_known_counterexample_really_is_not_invariant():
    ex = parse("sat([x1[1] - x1[0], 0], 10)")
    x = {"1": np.array([1.0, 2.0])}
    shifted = {"1": x["1"] + np.array([0.0, 3.0])}
    assert ex.evaluate(x).tolist() != ex.evaluate(shifted).tolist()


@st.composite
def exprs(draw, depth=3):  # noqa: ANN001, ANN201
    leaves = [
        "x1",
        "x2",
        "x3",
        "(x2 - x1)",
        "[x1[1], x1[0]]",
        "[x1[1] - x1[0], 0]",
        "[x2[0] - x1[0], x2[1] - x1[1]]",
        "[x1[0] - x3[0], x2[1]]",
        "[1, 2]",
        "(x3 - x2)",
        "[x2[1] - x1[1], x3[0] - x2[0]]",
    ]
    if depth == 0:
        return draw(st.sampled_from(leaves))
    v = lambda: draw(exprs(depth - 1))  # noqa: E731
    c = draw(st.sampled_from(["2", "0.5", "-1", "0", "pi", "1/3"]))
    return draw(
        st.sampled_from(
            [
                lambda: f"sat({v()}, 3)",
                lambda: f"tanh({v()})",
                lambda: f"({v()}) + ({v()})",
                lambda: f"({v()}) - ({v()})",
                lambda: f"{c}*({v()})",
                lambda: f"({v()})/3",
                lambda: f"norm({v()})*sat({v()}, 1)",
                lambda: f"[({v()})[0], ({v()})[1] - ({v()})[0]]",
                lambda: f"dot({v()}, {v()})*[1, 0]",
                lambda: f"abs({v()})",
                lambda: f"({v()})**2",
            ]
        )
    )()


@settings(max_examples=150)
@given(exprs(), st.integers(0, 2**32 - 1))
def test_invariance_holds_on_shifted_evaluations(text, seed):
    ex = parse_expression(text, 2, {}, {"1", "2", "3"})
    if not ex.translation_invariant:
        return
    rng = np.random.default_rng(seed)
    X = {k: rng.uniform(-5, 5, (64, 2)) for k in ("1", "2", "3")}
    c = rng.uniform(-5, 5, (64, 2))
    with np.errstate(all="ignore"):
        f0 = ex.evaluate(X)
        f1 = ex.evaluate({k: v + c for k, v in X.items()})
    assert np.allclose(f0, f1, rtol=1e-6, atol=1e-6), text
