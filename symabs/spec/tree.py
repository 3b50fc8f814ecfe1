"""The tree of a parsed dynamics expression (:mod:`symabs.spec.expressions`): the operations
:class:`Op` and the nodes :class:`Node` every analysis walks."""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import StrEnum
from fractions import Fraction
from typing import Any

__all__ = ["Op", "Node"]


class Op(StrEnum):
    """The operation of a :class:`Node`: one member per construct of the language.

    A string enum (``Op.ADD == "add"``), so that a tree's canonical form and its hashes do not
    change with the enum; every analysis of a tree (evaluation
    :func:`symabs.spec.evaluation.evaluate_node`, the
    interval enclosures of :mod:`symabs.rigorous.enclosures`, the exact rational intervals of
    :mod:`symabs.rigorous.rational_intervals`, the bounds calculus of
    :mod:`symabs.rigorous.calculus`, the symmetry of :mod:`symabs.model.symmetry` and the
    compiled tape of :mod:`symabs.rigorous.compiled.rk4`) covers every member or declares its
    fallback (``tests/test_ops.py``).

    Examples
    --------
    >>> from symabs.spec.expressions import parse_expression
    >>> parse_expression("sat(x2 - x1, 3)", 2, {}, {"1", "2"}).root.op
    <Op.SAT: 'sat'>
    >>> Op("add") is Op.ADD
    True
    """

    NUM = "num"  #: a constant: ``args = (float value,)``
    POS = "pos"  #: the position of an agent: ``args = (agent id,)``
    NEG = "neg"
    ADD = "add"
    SUB = "sub"
    MUL = "mul"
    DIV = "div"
    POW = "pow"  #: ``a ** b`` with a constant scalar ``b``
    MIN = "min"
    MAX = "max"
    F1 = "f1"  #: an elementwise function: ``args = (name in FUNCTIONS, operand)``
    SAT = "sat"  #: ``sat(v, r)`` of Section 6
    NORM = "norm"
    DOT = "dot"
    COMP = "comp"  #: a component: ``args = (vector, index)``
    VEC = "vec"  #: a vector of scalars


@dataclass(frozen=True)
class Node:
    """A node of the expression tree.

    ``exact`` is an exact rational enclosure ``(lo, hi)`` of the value of a
    constant scalar node (``lo == hi`` for rationals), or None when unknown;
    ``src`` is the source text of the node.  Neither takes part in equality.
    """

    op: Op
    args: tuple[Any, ...]
    shape: str  # "s" scalar, "v" vector
    const: bool = False
    exact: tuple[Fraction, Fraction] | None = field(default=None, compare=False)
    src: str = field(default="", compare=False)
