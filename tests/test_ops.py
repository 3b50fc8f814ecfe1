"""Every analysis of an expression tree covers every :class:`symabs.spec.tree.Op` or
declares its fallback (issue 23 item 4).

The analyses: evaluation (:func:`symabs.spec.evaluation.evaluate_node`, the compiled closures
of ``Expression.evaluate``), the float interval enclosures with jets
(:func:`symabs.rigorous.enclosures.enclose_expression`), the exact rational intervals
(:func:`symabs.rigorous.rational_intervals.evaluate_interval`), the bounds calculus of
(dynamics:bound), (dynamics:bound1), (dynamics:bound2)
(:func:`symabs.rigorous.calculus.certify_bounds`), the symmetry of the field
(:func:`symabs.model.symmetry.equivariant`; fallback ``UNDECIDED_OPS``) and the compiled tape
(:func:`symabs.rigorous.compiled.rk4.program`, fallback ``FALLBACK_OPS``, with the code
generators of :mod:`symabs.rigorous.compiled.tapes` and the interpreter of
:mod:`symabs.rigorous.compiled.kernels` over the opcodes the tape emits).

A corpus holds, per operation, a non-constant expression of agent 1 (neighbour 2, n = 2)
whose tree uses it; each expression is equivariant under the coordinate swap by the
mathematics (checked here numerically, the test's independent oracle), so that the
symmetry analysis proves it exactly when the operation is not a declared fallback.
"""

from __future__ import annotations

import inspect
import re
from fractions import Fraction

import numpy as np
import pytest

from symabs.model.symmetry import UNDECIDED_OPS, SignedPermutation, equivariant
from symabs.rigorous.calculus import certify_bounds
from symabs.rigorous.compiled import kernels, rk4, tapes
from symabs.rigorous.enclosures import enclose_expression
from symabs.rigorous.rational_intervals import evaluate_interval
from symabs.spec.expressions import parse_expression
from symabs.spec.tree import Node, Op

D = "(x2 - x1)"
CORPUS = {
    Op.NUM: f"{D} + [1, 1]",
    Op.POS: D,
    Op.NEG: f"-{D}",
    Op.ADD: f"x2 + {D}",
    Op.SUB: D,
    Op.MUL: f"2*{D}",
    Op.DIV: f"{D}/3",
    Op.POW: f"{D}*norm({D})**2",
    Op.MIN: f"{D}*min(norm({D}), 1)",
    Op.MAX: f"{D}*max(norm({D}), 1)",
    Op.F1: f"{D}*exp(-norm({D}))",
    Op.SAT: f"sat({D}, 3)",
    Op.NORM: f"{D}*norm({D})",
    Op.DOT: f"{D}*dot({D}, {D})",
    Op.COMP: "[x2[1] - x1[1], x2[0] - x1[0]]",
    Op.VEC: "[x2[1] - x1[1], x2[0] - x1[0]]",
}
SWAP = SignedPermutation((1, 0), (1, 1))
P1, P2 = np.array([0.3, -0.7]), np.array([1.9, 0.4])


def _ops(node: Node) -> set[Op]:
    out = {node.op}
    for a in node.args:
        if isinstance(a, Node):
            out |= _ops(a)
    return out


def _expr(op: Op):
    return parse_expression(CORPUS[op], 2, {}, {"1", "2"})


def test_the_corpus_uses_every_op_in_a_non_constant_tree():
    assert set(CORPUS) == set(Op)
    for op, text in CORPUS.items():
        ex = _expr(op)
        assert op in _ops(ex.root), text
        assert not ex.root.const
        assert isinstance(ex.root.op, Op)


@pytest.mark.parametrize("op", list(Op))
def test_the_corpus_is_swap_equivariant_numerically(op):
    ex = _expr(op)
    f = ex.evaluate({"1": P1, "2": P2})
    fq = ex.evaluate({"1": P1[::-1].copy(), "2": P2[::-1].copy()})
    assert np.allclose(fq, f[::-1], rtol=1e-12, atol=0)


@pytest.mark.parametrize("op", list(Op))
def test_evaluation_and_both_interval_analyses_cover_op(op):
    ex = _expr(op)
    value = ex.evaluate({"1": P1, "2": P2})
    assert np.all(np.isfinite(value))
    enc = enclose_expression(ex, {"1": (P1, P1), "2": (P2, P2)})
    assert np.all(enc.lo <= value) and np.all(value <= enc.hi)
    assert set(enc.d) == {"1", "2"}
    exact = evaluate_interval(
        ex, {"1": [Fraction(3, 10), Fraction(-7, 10)], "2": [Fraction(19, 10), Fraction(2, 5)]}
    )
    for iv, v in zip(exact, value, strict=True):
        assert float(iv.a) - 1e-12 <= v <= float(iv.b) + 1e-12  # at 3/10 vs 0.3


#: the rule of rigorous/calculus.py each op of the corpus goes through (its name in ``rules``)
RULE = {
    Op.NUM: "constant",
    Op.POS: "position",
    Op.NEG: "affine",
    Op.ADD: "sum",
    Op.SUB: "sum",
    Op.MUL: "constant-scaling",
    Op.DIV: "division-by-constant",
    Op.POW: "power",
    Op.MIN: "min-max",
    Op.MAX: "min-max",
    Op.F1: "exp",
    Op.SAT: "sat",
    Op.NORM: "norm",
    Op.DOT: "dot",
    Op.COMP: "component",
    Op.VEC: "vector",
}


@pytest.mark.parametrize("op", list(Op))
def test_the_bounds_calculus_covers_op(op):
    cb = certify_bounds(_expr(op), "1", ["2"])
    assert RULE[op] in cb.rules
    for name in ("M", "L1", "L2"):  # each constant certified, or None with its reason
        assert (getattr(cb, name) is None) is (name in cb.reasons), (name, cb.reasons)
    assert cb.upper("M") == (3 if op == Op.SAT else None)  # only sat bounds x2 - x1


@pytest.mark.parametrize("op", list(Op))
def test_symmetry_decides_op_or_declares_it_undecided(op):
    assert UNDECIDED_OPS <= set(Op)
    assert equivariant(_expr(op).root, SWAP) is (op not in UNDECIDED_OPS)


def _program(op: Op):
    return rk4.program([_expr(op)], [{"1": 0, "2": 1}], 2)


@pytest.mark.parametrize("op", list(Op))
def test_the_compiled_tape_emits_op_or_declares_the_numpy_fallback(op):
    prog = _program(op)
    assert (prog is None) is (op in rk4.FALLBACK_OPS)
    if prog is not None:  # the generators mirror every opcode the tape holds
        assert tapes.along_source(prog) and tapes.field_source(prog)


def test_the_kernels_interpret_every_opcode_the_tape_emits():
    emitted = set()
    for op in Op:
        prog = _program(op)
        if prog is not None:
            emitted |= {int(o) for o in prog.op[: len(prog.op) - 6]}
    names = ["CONST", "POS", "ADD", "SUB", "NEG", "MUL", "DIV", "DOT", "NORM", "SAT", "COMP", "VEC"]
    assert emitted == set(range(len(names)))  # the corpus reaches every opcode
    src = inspect.getsource(kernels._jets) + inspect.getsource(kernels._field)
    for code in emitted:
        assert re.search(rf"\b{names[code]}\b", src), names[code]
