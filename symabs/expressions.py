"""The restricted expression language of dynamics f_i (general:feedback:law).

A dynamics string is parsed with :func:`ast.parse` (parsing only: nothing is
ever evaluated by Python) and walked against a whitelist of node types and
names.  Anything else -- attributes, keyword arguments, comprehensions,
lambdas, unknown names such as ``__import__`` -- is rejected with an
:class:`~symabs.errors.ExpressionError` before anything runs.

The language
------------
* ``x<id>``: the position of agent ``<id>`` (a vector of R^dimension);
  ``x1[0]`` is a component.  ``[a, b]`` builds a vector from scalars.
* numbers (ints and decimals, read exactly), spec parameters, ``pi``, ``e``.
* ``+ - * / **`` with vector arithmetic (vector +- vector, scalar * vector,
  vector / scalar); ``**`` needs a constant scalar exponent.
* ``sat(v, r)`` -- the saturation of Section 6, ``v`` if ``|v| < r`` and
  ``r v/|v|`` otherwise; ``norm(v)``, ``dot(u, v)``; elementwise ``sin cos
  tan exp log sqrt tanh atan abs``; scalar ``min(a, b)``, ``max(a, b)``.

Compiled expressions evaluate vectorised on numpy arrays of shape
``(..., dimension)`` per agent.
"""

from __future__ import annotations

import ast
import math
from dataclasses import dataclass, field
from decimal import Decimal
from fractions import Fraction
from typing import Any

import numpy as np

from .errors import ExpressionError

__all__ = ["Expression", "parse_expression", "FUNCTIONS", "CONSTANTS"]

_UNARY_FUNCS = {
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
FUNCTIONS = frozenset(_UNARY_FUNCS) | {"sat", "norm", "dot", "min", "max"}
CONSTANTS = {"pi": Fraction(math.pi), "e": Fraction(math.e)}
_MAX_LEN = 4000
_MAX_DEPTH = 60


@dataclass(frozen=True)
class Node:
    op: str
    args: tuple[Any, ...]
    shape: str  # "s" scalar, "v" vector
    const: bool = False


@dataclass
class Expression:
    """A parsed, type-checked dynamics expression.

    Attributes
    ----------
    text : str
        The source text.
    agents : frozenset of str
        The agent ids whose positions the expression reads.
    translation_invariant : bool
        True when positions enter only through differences (coefficients
        summing to zero), so that ``f(x + c) = f(x)`` for every shift ``c``;
        decided structurally, never by sampling.
    """

    text: str
    root: Node
    dimension: int
    agents: frozenset[str] = field(default_factory=frozenset)
    translation_invariant: bool = False

    def evaluate(self, positions: dict[str, np.ndarray]) -> np.ndarray:
        """Evaluate on arrays ``positions[id]`` of shape ``(..., dimension)``.

        Returns an array of shape ``(..., dimension)``.

        Examples
        --------
        >>> ex = parse_expression("sat(x2 - x1, rho)", 2, {"rho": Fraction(10)}, {"1", "2"})
        >>> ex.evaluate({"1": np.array([0.0, 0.0]), "2": np.array([30.0, 40.0])}).tolist()
        [6.0, 8.0]
        """
        shape = None
        for arr in positions.values():
            shape = np.shape(arr)[:-1]
            break
        out = _eval(self.root, positions)
        if self.root.shape == "s":
            out = np.broadcast_to(out, (*(shape or ()), 1))
            out = np.broadcast_to(out, (*(shape or ()), self.dimension))
        else:
            out = np.broadcast_to(out, (*(shape or ()), self.dimension))
        return np.asarray(out, dtype=float)

    @property
    def is_zero(self) -> bool:
        return self.root.op == "num" and self.root.args[0] == 0


def _err(text: str, msg: str) -> ExpressionError:
    return ExpressionError(f"dynamics {text!r}: {msg}")


def parse_expression(
    text: str,
    dimension: int,
    parameters: dict[str, Fraction],
    allowed_agents: set[str] | frozenset[str],
    *,
    all_agents: set[str] | frozenset[str] | None = None,
) -> Expression:
    """Parse ``text`` with the restricted parser.

    Parameters
    ----------
    text : str
        The expression.
    dimension : int
        The dimension n of the agents' positions.
    parameters : dict
        Named constants of the spec.
    allowed_agents : set of str
        The agents the expression may read: the agent and its neighbours, as
        (general:feedback:law) makes f_i a function of x_i and x_j only.
    all_agents : set of str, optional
        Every agent of the spec, for a clearer message on a non-neighbour.

    Raises
    ------
    ExpressionError
        On any construct or name outside the whitelist.

    Examples
    --------
    >>> parse_expression("__import__('os').system('echo hi')", 2, {}, {"1"})
    Traceback (most recent call last):
    ...
    symabs.errors.ExpressionError: dynamics "__import__('os').system('echo hi')": attribute ...
    """
    if not isinstance(text, str):
        raise ExpressionError(f"dynamics must be a string; got {text!r}")
    if len(text) > _MAX_LEN:
        raise _err(text[:40] + "...", f"longer than {_MAX_LEN} characters")
    try:
        tree = ast.parse(text.strip() or "", mode="eval")
    except SyntaxError as exc:
        raise _err(text, f"syntax error ({exc.msg})") from None
    ctx = _Ctx(text, dimension, parameters, frozenset(allowed_agents), all_agents)
    root = ctx.walk(tree.body, 0)
    if root.shape == "s" and not root.const and dimension > 1:
        raise _err(text, f"is a scalar but agents live in R^{dimension} (dimension mismatch)")
    inv = ctx.invariance(tree.body)
    return Expression(
        text=text,
        root=root,
        dimension=dimension,
        agents=frozenset(ctx.used),
        translation_invariant=inv == 0,
    )


class _Ctx:
    def __init__(self, text, dimension, parameters, allowed, all_agents):  # noqa: ANN001
        self.text = text
        self.n = dimension
        self.params = parameters
        self.allowed = allowed
        self.all = all_agents
        self.used: set[str] = set()

    def err(self, msg: str) -> ExpressionError:
        return _err(self.text, msg)

    def name(self, node: ast.Name) -> Node:
        ident = node.id
        if ident in self.params:
            return Node("num", (float(self.params[ident]),), "s", True)
        if ident in CONSTANTS:
            return Node("num", (float(CONSTANTS[ident]),), "s", True)
        if ident.startswith("x") and len(ident) > 1:
            aid = ident[1:]
            if aid in self.allowed:
                self.used.add(aid)
                return Node("pos", (aid,), "v")
            if self.all is not None and aid in self.all:
                raise self.err(
                    f"reads x{aid}, but agent {aid} is not a neighbour; f_i may depend only "
                    "on x_i and its neighbours (general:feedback:law)"
                )
        if ident in FUNCTIONS:
            raise self.err(f"function {ident!r} used as a value")
        raise self.err(f"unknown name {ident!r}")

    def walk(self, node: ast.AST, depth: int) -> Node:  # noqa: C901
        if depth > _MAX_DEPTH:
            raise self.err("nested too deeply")
        d = depth + 1
        if isinstance(node, ast.Constant):
            v = node.value
            if isinstance(v, bool) or not isinstance(v, int | float):
                raise self.err(f"constant {v!r} is not a number")
            return Node("num", (float(Fraction(Decimal(repr(v)))),), "s", True)
        if isinstance(node, ast.Name):
            return self.name(node)
        if isinstance(node, ast.UnaryOp):
            if isinstance(node.op, ast.USub | ast.UAdd):
                a = self.walk(node.operand, d)
                if isinstance(node.op, ast.UAdd):
                    return a
                if a.op == "num":
                    return Node("num", (-a.args[0],), "s", True)
                return Node("neg", (a,), a.shape, a.const)
            raise self.err("only unary + and - are allowed")
        if isinstance(node, ast.BinOp):
            a, b = self.walk(node.left, d), self.walk(node.right, d)
            const = a.const and b.const
            if isinstance(node.op, ast.Add | ast.Sub):
                if (
                    a.shape != b.shape
                    and not (a.const and a.shape == "s")
                    and not (b.const and b.shape == "s")
                ):
                    raise self.err("adding a scalar to a vector (dimension mismatch)")
                shape = "v" if "v" in (a.shape, b.shape) else "s"
                return Node("add" if isinstance(node.op, ast.Add) else "sub", (a, b), shape, const)
            if isinstance(node.op, ast.Mult):
                if a.shape == "v" and b.shape == "v":
                    raise self.err("vector * vector is not defined; use dot(u, v)")
                shape = "v" if "v" in (a.shape, b.shape) else "s"
                return Node("mul", (a, b), shape, const)
            if isinstance(node.op, ast.Div):
                if b.shape == "v":
                    raise self.err("division by a vector")
                return Node("div", (a, b), a.shape, const)
            if isinstance(node.op, ast.Pow):
                if not (b.const and b.shape == "s"):
                    raise self.err("exponent must be a constant scalar")
                return Node("pow", (a, b), a.shape, const)
            raise self.err(f"operator {type(node.op).__name__} is not allowed")
        if isinstance(node, ast.Call):
            if not isinstance(node.func, ast.Name):
                if isinstance(node.func, ast.Attribute):
                    raise self.err("attribute access is not allowed")
                raise self.err("only calls of whitelisted functions are allowed")
            fname = node.func.id
            if fname not in FUNCTIONS:
                raise self.err(f"unknown function {fname!r}")
            if node.keywords:
                raise self.err("keyword arguments are not allowed")
            args = [self.walk(a, d) for a in node.args]
            const = all(a.const for a in args)
            return self.call(fname, args, const)
        if isinstance(node, ast.Subscript):
            base = self.walk(node.value, d)
            idx = node.slice
            if not (isinstance(idx, ast.Constant) and isinstance(idx.value, int)):
                raise self.err("component index must be an integer constant, e.g. x1[0]")
            if base.shape != "v":
                raise self.err("indexing a scalar")
            if not 0 <= idx.value < self.n:
                raise self.err(f"component {idx.value} out of range for dimension {self.n}")
            return Node("comp", (base, idx.value), "s", base.const)
        if isinstance(node, ast.List):
            elts = [self.walk(e, d) for e in node.elts]
            if len(elts) != self.n:
                raise self.err(f"vector literal has {len(elts)} entries, dimension is {self.n}")
            if any(e.shape != "s" for e in elts):
                raise self.err("vector literal entries must be scalars")
            return Node("vec", tuple(elts), "v", all(e.const for e in elts))
        if isinstance(node, ast.Attribute):
            raise self.err("attribute access is not allowed")
        raise self.err(f"construct {type(node).__name__} is not allowed")

    def call(self, fname: str, args: list[Node], const: bool) -> Node:
        def need(k: int) -> None:
            if len(args) != k:
                raise self.err(f"{fname} takes {k} argument(s), got {len(args)}")

        if fname in _UNARY_FUNCS:
            need(1)
            return Node("f1", (fname, args[0]), args[0].shape, const)
        if fname == "sat":
            need(2)
            if args[1].shape != "s":
                raise self.err("sat(v, r) needs a scalar radius r")
            return Node("sat", (args[0], args[1]), args[0].shape, const)
        if fname == "norm":
            need(1)
            return Node("norm", (args[0],), "s", const)
        if fname == "dot":
            need(2)
            if args[0].shape != args[1].shape:
                raise self.err("dot of a scalar and a vector")
            return Node("dot", (args[0], args[1]), "s", const)
        need(2)
        if "v" in (args[0].shape, args[1].shape):
            raise self.err(f"{fname} takes scalars")
        return Node(fname, (args[0], args[1]), "s", const)

    # -- structural translation invariance -------------------------------
    def invariance(self, node: ast.AST) -> float | None:
        """Sum of the position coefficients of an affine expression, 0 when the
        expression depends on positions only through differences, None when a
        position enters non-affinely with a nonzero coefficient sum."""
        r = self._inv(node)
        return r

    def _inv(self, node: ast.AST):  # noqa: ANN202, C901
        if isinstance(node, ast.Constant):
            return 0.0
        if isinstance(node, ast.Name):
            return 1.0 if (node.id.startswith("x") and node.id[1:] in self.used) else 0.0
        if isinstance(node, ast.UnaryOp):
            r = self._inv(node.operand)
            return None if r is None else -r
        if isinstance(node, ast.BinOp):
            a, b = self._inv(node.left), self._inv(node.right)
            if a is None or b is None:
                return None
            if isinstance(node.op, ast.Add):
                return a + b
            if isinstance(node.op, ast.Sub):
                return a - b
            ca = self._is_const(node.left)
            cb = self._is_const(node.right)
            if isinstance(node.op, ast.Mult) and (ca or cb):
                k = self._const_value(node.left if ca else node.right)
                return (b if ca else a) * k
            if isinstance(node.op, ast.Div) and cb:
                return a / self._const_value(node.right)
            return 0.0 if (a == 0 and b == 0) else None
        if isinstance(node, ast.Subscript):
            return self._inv(node.value)
        if isinstance(node, ast.List):
            vals = [self._inv(e) for e in node.elts]
            if any(v is None for v in vals):
                return None
            return 0.0 if all(v == 0 for v in vals) else None
        if isinstance(node, ast.Call):
            vals = [self._inv(a) for a in node.args]
            return 0.0 if all(v == 0 for v in vals) else None
        return None

    def _is_const(self, node: ast.AST) -> bool:
        return all(
            not (isinstance(n, ast.Name) and n.id.startswith("x") and n.id[1:] in self.used)
            for n in ast.walk(node)
        )

    def _const_value(self, node: ast.AST) -> float:
        n = self.walk(node, 0)
        return float(_eval(n, {}).reshape(-1)[0])


def _dot(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Sum over the last axis, keeping it (slices are much faster than np.sum for small n)."""
    u, v = np.broadcast_arrays(u, v)
    n = u.shape[-1]
    if n <= 4:
        out = u[..., 0:1] * v[..., 0:1]
        for k in range(1, n):
            out = out + u[..., k : k + 1] * v[..., k : k + 1]
        return out
    return np.einsum("...i,...i->...", u, v)[..., None]


def _eval(node: Node, pos: dict[str, np.ndarray]) -> np.ndarray:  # noqa: C901
    op, a = node.op, node.args
    if op == "num":
        return np.array([a[0]])
    if op == "pos":
        return np.asarray(pos[a[0]], dtype=float)
    if op == "neg":
        return -_eval(a[0], pos)
    if op == "add":
        return _eval(a[0], pos) + _eval(a[1], pos)
    if op == "sub":
        return _eval(a[0], pos) - _eval(a[1], pos)
    if op == "mul":
        return _eval(a[0], pos) * _eval(a[1], pos)
    if op == "div":
        return _eval(a[0], pos) / _eval(a[1], pos)
    if op == "pow":
        return _eval(a[0], pos) ** _eval(a[1], pos)
    if op == "f1":
        return _UNARY_FUNCS[a[0]](_eval(a[1], pos))
    if op == "comp":
        v = _eval(a[0], pos)
        return v[..., a[1] : a[1] + 1]
    if op == "vec":
        parts = np.broadcast_arrays(*[_eval(e, pos) for e in a])
        return np.concatenate(parts, axis=-1)
    if op == "norm":
        v = _eval(a[0], pos)
        return np.sqrt(_dot(v, v))
    if op == "dot":
        return _dot(_eval(a[0], pos), _eval(a[1], pos))
    if op == "sat":
        v = _eval(a[0], pos)
        r = _eval(a[1], pos)
        nv = np.sqrt(_dot(v, v))
        with np.errstate(divide="ignore", invalid="ignore"):
            scale = np.where(nv < r, 1.0, r / np.where(nv == 0, 1.0, nv))
        return v * scale
    if op == "min":
        return np.minimum(_eval(a[0], pos), _eval(a[1], pos))
    if op == "max":
        return np.maximum(_eval(a[0], pos), _eval(a[1], pos))
    raise AssertionError(op)  # pragma: no cover
