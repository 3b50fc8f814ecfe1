"""The numpy evaluator of expression trees (:class:`symabs.spec.tree.Node`): per node the
numpy operation of the language on its operands' values, compiled once into closures
(``Expression.evaluate``) or walked (:func:`evaluate_node`), the same values bit for bit."""

from __future__ import annotations

import operator
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from .tree import Node, Op

__all__ = ["evaluate_node", "UNARY_FUNCTIONS"]

#: The elementwise functions of the language and their numpy implementations.
UNARY_FUNCTIONS = {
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


def _dot(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Sum over the last axis, keeping it (slices are much faster than np.sum for small n)."""
    if u.shape != v.shape:
        u, v = np.broadcast_arrays(u, v)
    n = u.shape[-1]
    if n <= 4:
        out = u[..., 0:1] * v[..., 0:1]
        for k in range(1, n):
            out = out + u[..., k : k + 1] * v[..., k : k + 1]
        return out
    return np.einsum("...i,...i->...", u, v)[..., None]


def evaluate_node(node: Node, pos: Mapping[str, np.ndarray]) -> np.ndarray:
    """The value of ``node`` at the positions ``pos`` (every node computed, nothing cached)."""
    return _compile(node, fold=False)(pos)


# -- the compiled evaluator (Expression.evaluate) -------------------------------------------
_Fn = Callable[[Mapping[str, np.ndarray]], np.ndarray]
_BINARY: dict[Op, Callable[..., Any]] = {
    Op.ADD: operator.add,
    Op.SUB: operator.sub,
    Op.MUL: operator.mul,
    Op.DIV: operator.truediv,
    Op.POW: operator.pow,
    Op.MIN: np.minimum,
    Op.MAX: np.maximum,
    Op.DOT: _dot,
}


def _norm(v: np.ndarray) -> np.ndarray:
    return np.sqrt(_dot(v, v))


_UNARY: dict[Op, Callable[..., Any]] = {
    Op.NEG: np.negative,
    Op.NORM: _norm,
}


def _constant(node: Node) -> np.ndarray | None:
    """The value of a constant node, computed once, when computing it raises no floating-point
    flag at all (so folding it changes no value and no warning); else None."""
    try:
        with np.errstate(all="raise"):
            val = np.asarray(evaluate_node(node, {}))
    except FloatingPointError:
        return None
    val.flags.writeable = False
    return val


def _compile(node: Node, fold: bool = True) -> _Fn:
    """The tree as a chain of closures ``fn(positions)``: per node the numpy operation of the
    language on its operands' values, operands left to right (the tree walk's values bit for
    bit) with no per-node dispatch at run time; with ``fold`` the constant subtrees are
    computed once (:func:`_constant`)."""
    op, a = node.op, node.args
    val = _constant(node) if fold and node.const else None
    if val is not None:
        return lambda pos: val
    if op == Op.NUM:
        return lambda pos: np.array([a[0]])
    if op == Op.POS:
        return lambda pos: np.asarray(pos[a[0]], dtype=float)
    if op in _BINARY:
        f, fa, fb = _BINARY[op], _compile(a[0], fold), _compile(a[1], fold)
        return lambda pos: f(fa(pos), fb(pos))
    if op in _UNARY or op == Op.F1:
        f, fa = _UNARY[op] if op in _UNARY else UNARY_FUNCTIONS[a[0]], _compile(a[-1], fold)
        return lambda pos: f(fa(pos))
    if op == Op.COMP:
        fa, k = _compile(a[0], fold), a[1]
        return lambda pos: fa(pos)[..., k : k + 1]
    if op == Op.VEC:
        fs = [_compile(e, fold) for e in a]
        return lambda pos: np.concatenate(np.broadcast_arrays(*[f(pos) for f in fs]), axis=-1)
    if op == Op.SAT:
        return _compile_sat(a[0], a[1], fold)
    raise AssertionError(op)  # pragma: no cover


def _compile_sat(v_node: Node, r_node: Node, fold: bool) -> _Fn:
    """``sat(v, r) = v * where(nv < r, 1, r / where(nv == 0, 1, nv))``, ``nv = |v|``.  The
    divisor is never 0, so ``r / divisor`` raises the invalid flag only for ``inf / inf``
    and no divide flag: a constant (hence finite) radius needs no errstate.  A folded radius
    of shape (1,) is used as a 0-d array (``nv`` has a last axis: the same shapes)."""
    fv, fr = _compile(v_node, fold), _compile(r_node, fold)
    r0 = _constant(r_node) if fold and r_node.const else None
    if r0 is not None and r0.shape == (1,):
        r0 = r0.reshape(())
        fr = lambda pos: r0  # noqa: E731

    def sat(pos: Mapping[str, np.ndarray]) -> np.ndarray:
        v = fv(pos)
        r = fr(pos)
        nv = np.sqrt(_dot(v, v))
        if r_node.const:
            scale = np.where(nv < r, 1.0, r / np.where(nv == 0, 1.0, nv))
        else:
            with np.errstate(divide="ignore", invalid="ignore"):
                scale = np.where(nv < r, 1.0, r / np.where(nv == 0, 1.0, nv))
        return v * scale

    return sat
