"""The restricted expression parser: hardening against bad input, exact
constants, and sound translation invariance."""

from __future__ import annotations

from fractions import Fraction as F

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from strategies import exprs

from symabs.core.errors import ExpressionError
from symabs.spec.evaluation import evaluate_node
from symabs.spec.expressions import CONSTANT_ENCLOSURES, MAX_EXPONENT, parse_expression
from symabs.spec.tree import Node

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
    with pytest.raises(ExpressionError) as exc:
        parse(text)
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


# -- the compiled evaluator equals the tree walk bit for bit --------------------------------
# The tree-walking evaluator as it was before Expression.evaluate was compiled (verbatim):
# the reference the compiled closures must reproduce, values, dtype, shape and flags.
def _ref_dot(u, v):
    u, v = np.broadcast_arrays(u, v)
    n = u.shape[-1]
    if n <= 4:
        out = u[..., 0:1] * v[..., 0:1]
        for k in range(1, n):
            out = out + u[..., k : k + 1] * v[..., k : k + 1]
        return out
    return np.einsum("...i,...i->...", u, v)[..., None]


def _ref_eval(node, pos):
    op, a = node.op, node.args
    if op == "num":
        return np.array([a[0]])
    if op == "pos":
        return np.asarray(pos[a[0]], dtype=float)
    if op == "neg":
        return -_ref_eval(a[0], pos)
    if op == "add":
        return _ref_eval(a[0], pos) + _ref_eval(a[1], pos)
    if op == "sub":
        return _ref_eval(a[0], pos) - _ref_eval(a[1], pos)
    if op == "mul":
        return _ref_eval(a[0], pos) * _ref_eval(a[1], pos)
    if op == "div":
        return _ref_eval(a[0], pos) / _ref_eval(a[1], pos)
    if op == "pow":
        return _ref_eval(a[0], pos) ** _ref_eval(a[1], pos)
    if op == "f1":
        return _REF_UNARY[a[0]](_ref_eval(a[1], pos))
    if op == "comp":
        v = _ref_eval(a[0], pos)
        return v[..., a[1] : a[1] + 1]
    if op == "vec":
        parts = np.broadcast_arrays(*[_ref_eval(e, pos) for e in a])
        return np.concatenate(parts, axis=-1)
    if op == "norm":
        v = _ref_eval(a[0], pos)
        return np.sqrt(_ref_dot(v, v))
    if op == "dot":
        return _ref_dot(_ref_eval(a[0], pos), _ref_eval(a[1], pos))
    if op == "sat":
        v = _ref_eval(a[0], pos)
        r = _ref_eval(a[1], pos)
        nv = np.sqrt(_ref_dot(v, v))
        with np.errstate(divide="ignore", invalid="ignore"):
            scale = np.where(nv < r, 1.0, r / np.where(nv == 0, 1.0, nv))
        return v * scale
    if op == "min":
        return np.minimum(_ref_eval(a[0], pos), _ref_eval(a[1], pos))
    if op == "max":
        return np.maximum(_ref_eval(a[0], pos), _ref_eval(a[1], pos))
    raise AssertionError(op)


_REF_UNARY = {
    "sin": np.sin,
    "cos": np.cos,
    "tan": np.tan,
    "exp": np.exp,
    "log": np.log,
    "sqrt": np.sqrt,
    "tanh": np.tanh,
    "atan": np.arctan,
    "abs": np.abs,
}


def _ref_evaluate(ex, positions):
    shape = None
    for arr in positions.values():
        shape = np.shape(arr)[:-1]
        break
    out = _ref_eval(ex.root, positions)
    if ex.root.shape == "s":
        out = np.broadcast_to(out, (*(shape or ()), 1))
        out = np.broadcast_to(out, (*(shape or ()), ex.dimension))
    else:
        out = np.broadcast_to(out, (*(shape or ()), ex.dimension))
    return np.asarray(out, dtype=float)


_CONSTS = ["0", "2.5", "-3", "pi", "e", "rho", "1e-300", "1e300", "0.1", "7"]
_EXPONENTS = ["2", "3", "0.5", "-1", "0", "-2"]
_EDGE = [0.0, -0.0, 1.0, -1.0, np.nan, np.inf, -np.inf, 1e308, -1e308, 5e-324, 1e-300, 10.0]


@st.composite
def _typed(draw, kind, depth, dim):
    """A random well-typed expression text of ``kind`` "s" (scalar) or "v" (vector)."""
    s = lambda: draw(_typed("s", depth - 1, dim))
    v = lambda: draw(_typed("v", depth - 1, dim))
    agent = lambda: draw(st.sampled_from(["x1", "x2", "x3"]))
    f = lambda: draw(st.sampled_from(sorted(_REF_UNARY)))
    if kind == "s":
        leaves = [
            lambda: f"{agent()}[{draw(st.integers(0, dim - 1))}]",
            lambda: draw(st.sampled_from(_CONSTS)),
        ]
        ops = [
            lambda: f"-({s()})",
            lambda: f"({s()}) + ({s()})",
            lambda: f"({s()}) - ({s()})",
            lambda: f"({s()}) * ({s()})",
            lambda: f"({s()}) / ({s()})",
            lambda: f"({s()})**{draw(st.sampled_from(_EXPONENTS))}",
            lambda: f"{f()}({s()})",
            lambda: f"norm({v()})",
            lambda: f"dot({v()}, {v()})",
            lambda: f"dot({s()}, {s()})",
            lambda: f"min({s()}, {s()})",
            lambda: f"max({s()}, {s()})",
            lambda: f"({v()})[{draw(st.integers(0, dim - 1))}]",
        ]
    else:
        vec = lambda: "[" + ", ".join(s() for _ in range(dim)) + "]"
        leaves = [agent, lambda: "[" + ", ".join(["1.5", "-2", "0", "4", "1e-300"][:dim]) + "]"]
        ops = [
            lambda: f"-({v()})",
            lambda: f"({v()}) + ({v()})",
            lambda: f"({v()}) - ({v()})",
            lambda: f"({s()}) * ({v()})",
            lambda: f"({v()}) * ({s()})",
            lambda: f"({v()}) / ({s()})",
            lambda: f"({v()})**{draw(st.sampled_from(_EXPONENTS))}",
            lambda: f"{f()}({v()})",
            lambda: f"sat({v()}, {s()})",
            lambda: f"sat({v()}, {draw(st.sampled_from(_CONSTS))})",
            lambda: f"({v()}) + {draw(st.sampled_from(_CONSTS))}",
            vec,
        ]
    if depth <= 0 or draw(st.integers(0, 3)) == 0:
        return draw(st.sampled_from(leaves))()
    return draw(st.sampled_from(ops))()


_SHAPES = [(), (1,), (3,), (4, 3), (4, 1)]  # leading shapes, mutually broadcastable


@st.composite
def _case(draw):
    dim = draw(st.sampled_from([1, 2, 3, 5]))
    text = draw(_typed("v", 4, dim))
    try:
        ex = parse_expression(text, dim, {"rho": F(10)}, {"1", "2", "3"})
    except ExpressionError:
        ex = None
    elements = st.one_of(
        st.sampled_from(_EDGE), st.floats(allow_nan=True, allow_infinity=True), st.floats(-20, 20)
    )
    pos = {}
    for k in draw(st.permutations(["1", "2", "3"])):
        shape = (*draw(st.sampled_from(_SHAPES)), dim)
        flat = draw(st.lists(elements, min_size=int(np.prod(shape)), max_size=int(np.prod(shape))))
        pos[k] = np.array(flat, dtype=float).reshape(shape)
    return text, ex, pos


def _outcome(fn, ex, pos, mode):
    """``fn(ex, pos)`` under ``np.errstate(all=mode)``: the array's bytes, shape, dtype and
    writeability and the warnings' messages in order, or the exception raised."""
    import warnings

    try:
        with np.errstate(all=mode), warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            out = fn(ex, pos)
    except (FloatingPointError, ValueError) as exc:
        return type(exc).__name__, str(exc)
    said = [str(w.message) for w in caught]
    return out.tobytes(), out.shape, out.dtype, out.flags.writeable, type(out), said


@pytest.mark.slow
@settings(max_examples=400)
@given(_case())
def test_compiled_evaluation_is_bit_for_bit_the_tree_walk(case):
    """Random typed expressions (every operation and function, constant and variable sat radii,
    dimensions 1-5 including einsum's n > 4) on positions with NaN, +-inf, +-0, subnormals and
    huge values, of broadcastable shapes: the same bytes, shape, dtype and flags as the tree
    walk, the same floating-point exception (or none) under ``errstate(all="raise")`` and the
    same warnings under ``"warn"``."""
    text, ex, pos = case
    if ex is None:
        return
    for mode in ("ignore", "raise", "warn"):
        new = _outcome(lambda e, p: e.evaluate(p), ex, pos, mode)
        assert new == _outcome(_ref_evaluate, ex, pos, mode), (text, mode)
        walk = _outcome(
            lambda e, p: evaluate_node(e.root, p), ex, pos, mode
        )  # unfolded, as in parsing
        assert walk == _outcome(lambda e, p: _ref_eval(e.root, p), ex, pos, mode), (text, mode)
        # the second call uses the cached closures
        assert _outcome(lambda e, p: e.evaluate(p), ex, pos, mode) == new


@pytest.mark.parametrize(
    "text",
    [
        "sat(x2 - x1, rho)",
        "sat(x2 - x1, norm(x3))",
        "x1",
        "0",
        "[1, 2]",
        "norm(x1)*x2",
        "dot(x1, x2)*[1, 0] + min(x1[0], 1e300*1e-300)*[0, 1]",
        "sat(x1, 1e-300*1e-300 + 1)",
        "max(x1[1], -1)*tanh(x2)",
    ],
)
def test_compiled_evaluation_on_edge_positions(text):
    ex = parse(text)
    vals = np.array(_EDGE)
    grid = np.stack(np.meshgrid(vals, vals), axis=-1).reshape(-1, 2)
    pos = {"1": grid, "2": grid[::-1].copy(), "3": np.roll(grid, 3, axis=0)}
    for mode in ("ignore", "raise", "warn"):
        assert _outcome(lambda e, p: e.evaluate(p), ex, pos, mode) == _outcome(
            _ref_evaluate, ex, pos, mode
        ), (text, mode)
    with pytest.raises(ValueError, match="read-only"):
        ex.evaluate(pos)[...] = 0  # as np.broadcast_to's view: never writes into positions


def test_compiled_expression_pickles_without_its_closures():
    import copy
    import pickle

    ex = parse("sat(x2 - x1, rho)")
    pos = {"1": np.zeros(2), "2": np.array([30.0, 40.0])}
    before = ex.evaluate(pos).tolist()
    back = pickle.loads(pickle.dumps(ex))
    assert back == ex and "_compiled" not in back.__dict__
    assert back.evaluate(pos).tolist() == before == copy.deepcopy(ex).evaluate(pos).tolist()
