"""Sympy expressions as text of the restricted language (general:feedback:law).

Dynamics may be written in Python as sympy expressions; they reach the tool only as text of
the restricted language of :mod:`symabs.spec.expressions`, which the one restricted parser then
checks.  :func:`expression_text` walks the sympy tree node by node against a whitelist
(nothing is ``eval``-ed or ``sympify``-ed: a user *string* is returned unchanged, for the
parser to judge) and raises :class:`~symabs.core.errors.ExpressionError` naming the node it
cannot translate:

* ``Symbol`` -- by its name (``x1``, a parameter such as ``rho``, or ``x_i``/``x_j`` in a
  ``[network]`` template); ``Indexed`` ``x1[0]`` -- a component;
* ``Integer``, ``Rational`` -- exactly, as ``(p/q)``; a ``Float`` is refused (its binary value is
  not the decimal it was typed as: write ``Rational(1, 10)``); ``pi``, ``E``;
* ``Add``, ``Mul``, ``Pow`` (``x**(1/2)`` is ``sqrt(x)``, ``x**-1`` is ``1 / x``);
* ``sin cos tan exp log tanh atan Abs Min Max`` and undefined functions named like the language's
  (``Function("sat")(v, r)``, ``norm``, ``dot``, ``sum_j``, ``mean_j``);
* a list, tuple or ``Matrix`` of scalars -- the vector ``[a, b]``.

Examples
--------
>>> import sympy as sp
>>> x1, x2, rho = sp.symbols("x1 x2 rho")
>>> expression_text(sp.tanh(x2 - x1) / 2)
'((-1/2) * tanh((x1 + ((-1) * x2))))'
>>> sat = sp.Function("sat")
>>> expression_text(sat(x2 - x1, rho))
'sat((x2 + ((-1) * x1)), rho)'
>>> expression_text("sat(x2 - x1, rho)")
'sat(x2 - x1, rho)'
"""

from __future__ import annotations

from typing import Any

from ..core.errors import ExpressionError

__all__ = ["expression_text", "is_sympy"]

_MAX_DEPTH = 60  #: the language's nesting limit (symabs.spec.expressions)
_FUNCS = {
    "sin": "sin",
    "cos": "cos",
    "tan": "tan",
    "exp": "exp",
    "log": "log",
    "tanh": "tanh",
    "atan": "atan",
    "Abs": "abs",
}
_NAMED = {"sat", "norm", "dot", "min", "max", "sqrt", "sum_j", "mean_j", *_FUNCS.values()}


def is_sympy(obj: object) -> bool:
    """True for a sympy object (told by its classes' modules; sympy is not imported)."""
    return any(
        str(getattr(c, "__module__", None) or "").split(".", 1)[0] == "sympy"
        for c in type(obj).__mro__
    )


def expression_text(expr: Any) -> str:
    """The restricted-language text of ``expr`` (a string is returned as it is)."""
    if isinstance(expr, str):
        return expr
    return _text(expr, 0)


def _err(node: Any, why: str) -> ExpressionError:
    shown = repr(node)
    if len(shown) > 60:
        shown = shown[:57] + "..."
    return ExpressionError(f"dynamics {shown}: {why} (general:feedback:law)")


def _text(node: Any, depth: int) -> str:
    if depth > _MAX_DEPTH:
        raise _err(node, f"nested more than {_MAX_DEPTH} levels deep")
    if isinstance(node, list | tuple):
        return "[" + ", ".join(_text(x, depth + 1) for x in node) + "]"
    if not is_sympy(node):
        raise _err(node, f"not a sympy expression or a string (a {type(node).__name__})")
    import sympy as sp

    if isinstance(node, sp.MatrixBase):
        return _text(list(node), depth)
    if node.is_Symbol:
        return str(node.name)
    if node.is_Integer:
        return f"({int(node)})" if node < 0 else str(int(node))
    if node.is_Rational:
        return f"({int(node.p)}/{int(node.q)})"
    if node.is_Float:
        raise _err(node, "a sympy Float is not exact; write a Rational (sympy.Rational(1, 10))")
    if node is sp.pi:
        return "pi"
    if node is sp.E:
        return "e"
    if isinstance(node, sp.Indexed):
        if len(node.indices) != 1 or not node.indices[0].is_Integer:
            raise _err(node, "a component needs one integer index, as x1[0]")
        return f"{node.base.label}[{int(node.indices[0])}]"
    args = [_text(a, depth + 1) for a in node.args]
    if node.is_Add:
        return "(" + " + ".join(args) + ")"
    if node.is_Mul:
        return "(" + " * ".join(args) + ")"
    if node.is_Pow:
        return _power(node, args)
    name = type(node).__name__
    if isinstance(node, sp.Min | sp.Max):
        return _nest(name.lower(), args)
    if name in _FUNCS:
        return f"{_FUNCS[name]}({', '.join(args)})"
    if isinstance(node, sp.core.function.AppliedUndef) and str(node.func) in _NAMED:
        return f"{node.func}({', '.join(args)})"
    raise _err(node, f"{name} is not a construct of the restricted language")


def _power(node: Any, args: list[str]) -> str:
    base, expo = args
    q = node.exp
    if q.is_Rational and (q.p, q.q) == (1, 2):
        return f"sqrt({base})"
    if q.is_Integer and int(q) == -1:
        return f"(1 / {base})"
    return f"({base} ** {expo})"


def _nest(op: str, args: list[str]) -> str:
    out = args[0]
    for a in args[1:]:
        out = f"{op}({out}, {a})"
    return out
