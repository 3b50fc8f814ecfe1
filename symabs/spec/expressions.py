"""The restricted expression language of dynamics f_i (general:feedback:law).

A dynamics string is parsed with :func:`ast.parse` (parsing only: nothing is
ever evaluated by Python) and walked against a whitelist of node types and
names.  Anything else -- attributes, keyword arguments, comprehensions,
lambdas, unknown names such as ``__import__`` -- is rejected with an
:class:`~symabs.core.errors.ExpressionError` before anything runs.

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

Limits
------
Each violation raises :class:`~symabs.core.errors.ExpressionError` naming the
expression and the rule it breaks:

* at most 4000 characters and 60 levels of nesting ("nested too deeply",
  also when Python's own parser runs out of recursion or memory);
* constants (literals, parameters, constant subexpressions) are finite:
  ``|c| <= 1e300``, ``c = 0`` or ``|c| >= 1e-300``, at most 100 significant
  digits; literals are read exactly from the source text (``0.1`` is 1/10);
* component indices are integer constants (not bools) in ``range(dimension)``;
* no division by a constant equal to 0; constant exponents satisfy
  ``|p| <= 64``.

Every number node carries an exact rational enclosure ``Node.exact`` (``pi``
and ``e`` by 35-digit rational bounds); see :mod:`symabs.rigorous.calculus`, which
certifies the constants of (dynamics:bound), (dynamics:bound1) and
(dynamics:bound2) from the tree.
"""

from __future__ import annotations

import ast
import math
import operator
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from decimal import Decimal, InvalidOperation
from fractions import Fraction
from typing import Any

import numpy as np

from ..core.display import one_line
from ..core.errors import ExpressionError

__all__ = [
    "evaluate_node",
    "Expression",
    "Node",
    "parse_expression",
    "FUNCTIONS",
    "CONSTANTS",
    "CONSTANT_ENCLOSURES",
    "MAX_CONSTANT",
    "MAX_DIGITS",
    "MAX_EXPONENT",
]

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
#: Rational enclosures lo < c < hi of the named constants (35 digits).
CONSTANT_ENCLOSURES = {
    "pi": (
        Fraction("3.14159265358979323846264338327950288"),
        Fraction("3.14159265358979323846264338327950289"),
    ),
    "e": (
        Fraction("2.71828182845904523536028747135266249"),
        Fraction("2.71828182845904523536028747135266250"),
    ),
}
MAX_CONSTANT = Fraction(10) ** 300  #: constants satisfy |c| <= MAX_CONSTANT
MAX_DIGITS = 100  #: significant digits of a literal
MAX_EXPONENT = 64  #: constant exponents satisfy |p| <= MAX_EXPONENT
_MIN_CONSTANT = 1 / MAX_CONSTANT
_MAX_BITS = 4096  # size guard of exact constant folding
_MAX_LEN = 4000
_MAX_DEPTH = 60


@dataclass(frozen=True)
class Node:
    """A node of the expression tree.

    ``exact`` is an exact rational enclosure ``(lo, hi)`` of the value of a
    constant scalar node (``lo == hi`` for rationals), or None when unknown;
    ``src`` is the source text of the node.  Neither takes part in equality.
    """

    op: str
    args: tuple[Any, ...]
    shape: str  # "s" scalar, "v" vector
    const: bool = False
    exact: tuple[Fraction, Fraction] | None = field(default=None, compare=False)
    src: str = field(default="", compare=False)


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
        True when ``f(x + c) = f(x)`` for every common shift ``c`` of all
        positions, decided exactly from the tree (never by sampling): every
        affine subexpression carries its exact rational shift matrix ``S``
        (``f(x + c) = f(x) + S c``); a non-affine construct (sat, norm, sin,
        products, ...) is invariant only when all its arguments are.  The
        root is invariant iff its ``S`` is exactly zero.
    """

    text: str
    root: Node
    dimension: int
    agents: frozenset[str] = field(default_factory=frozenset)
    translation_invariant: bool = False

    def __repr__(self) -> str:
        return one_line("Expression", [repr(self.text), f"n={self.dimension}"])

    def evaluate(self, positions: dict[str, np.ndarray]) -> np.ndarray:
        """Evaluate on arrays ``positions[id]`` of shape ``(..., dimension)``.

        Returns a read-only array of shape ``(..., dimension)``.  The tree is compiled on the
        first call into closures (:func:`_compile`, kept with the expression, not pickled):
        the numpy operations of the tree walk in its order, the same values bit for bit.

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
        cached = self.__dict__.get("_compiled")
        if cached is None or cached[0] is not self.root:
            cached = self.__dict__["_compiled"] = (self.root, _compile(self.root))
        out = cached[1](positions)
        full = (*(shape or ()), self.dimension)
        if (
            type(out) is np.ndarray
            and out.shape == full
            and out.dtype == np.float64
            and (self.root.shape == "v" or self.dimension == 1)
        ):  # what np.broadcast_to would return: a read-only view of ``out``
            out = out.view()
            out.flags.writeable = False
            return out
        if self.root.shape == "s":
            out = np.broadcast_to(out, (*(shape or ()), 1))
            out = np.broadcast_to(out, (*(shape or ()), self.dimension))
        else:
            out = np.broadcast_to(out, (*(shape or ()), self.dimension))
        return np.asarray(out, dtype=float)

    def __getstate__(self) -> dict[str, Any]:
        """The fields only: the compiled evaluator (closures) is rebuilt on demand."""
        state = dict(self.__dict__)
        state.pop("_compiled", None)
        return state

    @property
    def is_zero(self) -> bool:
        return self.root.op == "num" and self.root.args[0] == 0


def _err(text: str, msg: str) -> ExpressionError:
    if len(text) > 80:
        text = text[:60] + "..."
    return ExpressionError(f"dynamics {text!r}: {msg}")


def parse_expression(
    text: str,
    dimension: int,
    parameters: dict[str, Fraction],
    allowed_agents: set[str] | frozenset[str],
    *,
    all_agents: set[str] | frozenset[str] | None = None,
    max_length: int | None = None,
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
    max_length : int, optional
        Characters allowed (default 4000; the expansions of a ``[network]`` template, which
        grow with the number of neighbours, get more: :mod:`symabs.spec.network`).

    Raises
    ------
    ExpressionError
        On any construct or name outside the whitelist.

    Examples
    --------
    >>> parse_expression("__import__('os').system('echo hi')", 2, {}, {"1"})
    Traceback (most recent call last):
    ...
    symabs.core.errors.ExpressionError: dynamics "__import__('os').system('echo hi')": attribute ...
    >>> parse_expression("(x2 - x1)/0", 2, {}, {"1", "2"})
    Traceback (most recent call last):
    ...
    symabs.core.errors.ExpressionError: dynamics '(x2 - x1)/0': division by the constant 0 ...
    >>> parse_expression("sat([x1[1] - x1[0], 0], 10)", 2, {}, {"1"}).translation_invariant
    False
    """
    if not isinstance(text, str):
        raise ExpressionError(f"dynamics must be a string; got {text!r}")
    limit = _MAX_LEN if max_length is None else int(max_length)
    if len(text) > limit:
        raise _err(text[:40] + "...", f"longer than {limit} characters")
    deep = f"nested too deeply (at most {_MAX_DEPTH} levels)"
    try:
        tree = ast.parse(text.strip() or "", mode="eval")
    except SyntaxError as exc:
        raise _err(text, f"syntax error ({exc.msg})") from None
    except (RecursionError, MemoryError):
        raise _err(text, deep) from None
    except ValueError as exc:  # e.g. null bytes
        raise _err(text, f"syntax error ({exc})") from None
    ctx = _Ctx(text, dimension, parameters, frozenset(allowed_agents), all_agents)
    try:
        root = ctx.walk(tree.body, 0)
        inv = ctx.invariance(root)
    except (RecursionError, MemoryError):
        raise _err(text, deep) from None
    if root.shape == "s" and not root.const and dimension > 1:
        raise _err(text, f"is a scalar but agents live in R^{dimension} (dimension mismatch)")
    return Expression(
        text=text,
        root=root,
        dimension=dimension,
        agents=frozenset(ctx.used),
        translation_invariant=inv,
    )


class _Ctx:
    def __init__(self, text, dimension, parameters, allowed, all_agents):
        self.text = text
        self.src_text = text.strip()
        plain = self.src_text.isascii() and not any(c in self.src_text for c in "\r\f\v")
        self._starts: list[int] | None = None
        if plain:  # offsets of the lines (ASCII: byte offsets are character offsets)
            self._starts = [0] + [k + 1 for k, c in enumerate(self.src_text) if c == "\n"]
        self.n = dimension
        self.params = parameters
        self.allowed = allowed
        self.all = all_agents
        self.used: set[str] = set()

    def err(self, msg: str) -> ExpressionError:
        return _err(self.text, msg)

    def seg(self, node: ast.AST) -> str:
        return self._segment(node) or ast.unparse(node)

    def _segment(self, node: ast.AST) -> str | None:
        """``ast.get_source_segment(self.src_text, node)`` in time linear in the segment: for
        ASCII text whose only line break is ``\n`` the line offsets are computed once
        (get_source_segment splits the whole text on every call: quadratic in an expansion
        of many neighbours, issue 24); any other text takes the library's way."""
        if self._starts is None:
            return ast.get_source_segment(self.src_text, node)
        end_line, end_col = getattr(node, "end_lineno", None), getattr(node, "end_col_offset", None)
        if end_line is None or end_col is None:
            return None
        start = self._starts[getattr(node, "lineno") - 1] + getattr(node, "col_offset")  # noqa: B009
        return self.src_text[start : self._starts[end_line - 1] + end_col]

    # -- constants ---------------------------------------------------------
    def check_const(self, q: Fraction, what: str) -> Fraction:
        """Enforce the documented magnitude of constants: 0 or 1e-300 <= |c| <= 1e300."""
        if q.numerator.bit_length() > _MAX_BITS or q.denominator.bit_length() > _MAX_BITS:
            raise self.err(f"constant {what} has too many digits (at most {MAX_DIGITS})")
        if abs(q) > MAX_CONSTANT:
            raise self.err(f"constant {what} is too large: constants must satisfy |c| <= 1e300")
        if q != 0 and abs(q) < _MIN_CONSTANT:
            raise self.err(f"constant {what} is too small: nonzero constants need |c| >= 1e-300")
        return q

    def number(self, q: Fraction, src: str) -> Node:
        return Node("num", (float(q),), "s", True, exact=(q, q), src=src)

    def literal(self, node: ast.Constant) -> Node:
        v = node.value
        if isinstance(v, bool) or not isinstance(v, int | float):
            raise self.err(f"constant {v!r} is not a number")
        seg = self.seg(node)
        text = seg if len(seg) <= 40 else seg[:37] + "..."
        if isinstance(v, float) and not math.isfinite(v):
            raise self.err(f"constant {text} is not finite: constants must satisfy |c| <= 1e300")
        try:
            d = Decimal(seg)
        except (InvalidOperation, ValueError):  # hex, octal or binary integer literal
            d = Decimal(v) if isinstance(v, int) else Decimal(repr(v))
        if not d.is_finite():  # pragma: no cover - excluded by the float check
            raise self.err(f"constant {text} is not finite")
        digits = "".join(map(str, d.as_tuple().digits)).strip("0")
        if len(digits) > MAX_DIGITS:
            raise self.err(f"constant {text} has more than {MAX_DIGITS} significant digits")
        if d != 0 and not -300 <= d.adjusted() <= 300:
            raise self.err(f"constant {text} is outside 1e-300 <= |c| <= 1e300")
        q = Fraction(d) if d != 0 else Fraction(0)
        return self.number(self.check_const(q, text), seg)

    def name(self, node: ast.Name) -> Node:
        ident = node.id
        if ident in self.params:
            p = self.params[ident]
            if isinstance(p, bool) or not isinstance(p, int | float | Fraction | Decimal):
                raise self.err(f"parameter {ident} = {p!r} is not a number")
            if isinstance(p, float):
                if not math.isfinite(p):
                    raise self.err(f"parameter {ident} = {p!r} is not finite")
                p = Decimal(repr(p))
            return self.number(self.check_const(Fraction(p), f"{ident} = {p}"), ident)
        if ident in CONSTANTS:
            lo, hi = CONSTANT_ENCLOSURES[ident]
            return Node("num", (float(CONSTANTS[ident]),), "s", True, exact=(lo, hi), src=ident)
        if ident.startswith("x") and len(ident) > 1:
            aid = ident[1:]
            if aid in self.allowed:
                self.used.add(aid)
                return Node("pos", (aid,), "v", src=ident)
            if self.all is not None and aid in self.all:
                raise self.err(
                    f"reads x{aid}, but agent {aid} is not a neighbour; f_i may depend only "
                    "on x_i and its neighbours (general:feedback:law)"
                )
        if ident in FUNCTIONS:
            raise self.err(f"function {ident!r} used as a value")
        raise self.err(f"unknown name {ident!r}")

    def mk(self, op: str, args: tuple[Any, ...], shape: str, const: bool, src: str) -> Node:
        """Build a node; a constant one gets its exact enclosure and must be finite."""
        exact = _fold(op, args) if const and shape == "s" else None
        node = Node(op, args, shape, const, exact=exact, src=src)
        if const:
            with np.errstate(all="ignore"):
                val = evaluate_node(node, {})
            if not np.all(np.isfinite(val)):
                raise self.err(f"constant subexpression {src} is not finite ({val.tolist()})")
        return node

    def walk(self, node: ast.AST, depth: int) -> Node:
        if depth > _MAX_DEPTH:
            raise self.err(f"nested too deeply (at most {_MAX_DEPTH} levels)")
        d = depth + 1
        if isinstance(node, ast.Constant):
            return self.literal(node)
        if isinstance(node, ast.Name):
            return self.name(node)
        if isinstance(node, ast.UnaryOp):
            if isinstance(node.op, ast.USub | ast.UAdd):
                a = self.walk(node.operand, d)
                if isinstance(node.op, ast.UAdd):
                    return a
                if a.op == "num":
                    lo, hi = a.exact  # type: ignore[misc]
                    return Node(
                        "num", (-a.args[0],), "s", True, exact=(-hi, -lo), src=self.seg(node)
                    )
                return self.mk("neg", (a,), a.shape, a.const, self.seg(node))
            raise self.err("only unary + and - are allowed")
        if isinstance(node, ast.BinOp):
            return self.binop(node, d)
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
            return self.call(fname, args, const, self.seg(node))
        if isinstance(node, ast.Subscript):
            return self.subscript(node, d)
        if isinstance(node, ast.List):
            elts = [self.walk(e, d) for e in node.elts]
            if len(elts) != self.n:
                raise self.err(f"vector literal has {len(elts)} entries, dimension is {self.n}")
            if any(e.shape != "s" for e in elts):
                raise self.err("vector literal entries must be scalars")
            return self.mk("vec", tuple(elts), "v", all(e.const for e in elts), self.seg(node))
        if isinstance(node, ast.Attribute):
            raise self.err("attribute access is not allowed")
        raise self.err(f"construct {type(node).__name__} is not allowed")

    def subscript(self, node: ast.Subscript, d: int) -> Node:
        base = self.walk(node.value, d)
        idx = node.slice
        if not (isinstance(idx, ast.Constant) and isinstance(idx.value, int)):
            raise self.err("component index must be an integer constant, e.g. x1[0]")
        if isinstance(idx.value, bool):
            raise self.err(f"component index {idx.value!r} is a bool, not an integer constant")
        if base.shape != "v":
            raise self.err("indexing a scalar")
        if not 0 <= idx.value < self.n:
            raise self.err(f"component {idx.value} out of range for dimension {self.n}")
        return self.mk("comp", (base, idx.value), "s", base.const, self.seg(node))

    def binop(self, node: ast.BinOp, d: int) -> Node:
        a, b = self.walk(node.left, d), self.walk(node.right, d)
        const, src = a.const and b.const, self.seg(node)
        if isinstance(node.op, ast.Add | ast.Sub):
            if (
                a.shape != b.shape
                and not (a.const and a.shape == "s")
                and not (b.const and b.shape == "s")
            ):
                raise self.err("adding a scalar to a vector (dimension mismatch)")
            shape = "v" if "v" in (a.shape, b.shape) else "s"
            return self.mk(
                "add" if isinstance(node.op, ast.Add) else "sub", (a, b), shape, const, src
            )
        if isinstance(node.op, ast.Mult):
            if a.shape == "v" and b.shape == "v":
                raise self.err("vector * vector is not defined; use dot(u, v)")
            shape = "v" if "v" in (a.shape, b.shape) else "s"
            return self.mk("mul", (a, b), shape, const, src)
        if isinstance(node.op, ast.Div):
            if b.shape == "v":
                raise self.err("division by a vector")
            if b.const:
                with np.errstate(all="ignore"):
                    zero = bool(np.any(evaluate_node(b, {}) == 0))
                if b.exact == (0, 0) or zero:
                    raise self.err(f"division by the constant 0 (the divisor {b.src} equals 0)")
            return self.mk("div", (a, b), a.shape, const, src)
        if isinstance(node.op, ast.Pow):
            if not (b.const and b.shape == "s"):
                raise self.err("exponent must be a constant scalar")
            p = b.exact if b.exact is not None else (Fraction(float(evaluate_node(b, {})[0])),) * 2
            if max(abs(p[0]), abs(p[1])) > MAX_EXPONENT:
                raise self.err(
                    f"exponent {b.src} is outside the allowed range |p| <= {MAX_EXPONENT}"
                )
            return self.mk("pow", (a, b), a.shape, const, src)
        raise self.err(f"operator {type(node.op).__name__} is not allowed")

    def call(self, fname: str, args: list[Node], const: bool, src: str) -> Node:
        def need(k: int) -> None:
            if len(args) != k:
                raise self.err(f"{fname} takes {k} argument(s), got {len(args)}")

        if fname in _UNARY_FUNCS:
            need(1)
            return self.mk("f1", (fname, args[0]), args[0].shape, const, src)
        if fname == "sat":
            need(2)
            if args[1].shape != "s":
                raise self.err("sat(v, r) needs a scalar radius r")
            return self.mk("sat", (args[0], args[1]), args[0].shape, const, src)
        if fname == "norm":
            need(1)
            return self.mk("norm", (args[0],), "s", const, src)
        if fname == "dot":
            need(2)
            if args[0].shape != args[1].shape:
                raise self.err("dot of a scalar and a vector")
            return self.mk("dot", (args[0], args[1]), "s", const, src)
        need(2)
        if "v" in (args[0].shape, args[1].shape):
            raise self.err(f"{fname} takes scalars")
        return self.mk(fname, (args[0], args[1]), "s", const, src)

    # -- translation invariance (exact shift matrices) ----------------------
    def invariance(self, root: Node) -> bool:
        """True iff ``f(x + c) = f(x)`` is proved for every common shift ``c``.

        :func:`_shift` returns the exact matrix ``S`` with ``f(x + c) = f(x) + S c``
        (None when the dependence on ``c`` is not known); invariance is ``S == 0``.
        """
        S = _shift(root, self.n)
        return S is not None and _is_zero(S)


_Rows = tuple[tuple[Fraction, ...], ...]


def _is_zero(S: _Rows) -> bool:
    return all(x == 0 for row in S for x in row)


def _points(node: Node) -> list[Fraction] | None:
    """The exact rational value(s) of a constant node, when known exactly."""
    if node.exact is not None and node.exact[0] == node.exact[1]:
        return [node.exact[0]]
    if node.op == "vec":
        vals = [_points(e) for e in node.args]
        return None if any(v is None for v in vals) else [v[0] for v in vals]  # type: ignore[index]
    return None


def _shift(node: Node, n: int) -> _Rows | None:
    """Exact ``S`` with ``node(x + c) = node(x) + S c`` for every common shift c, or None."""
    zero = tuple((Fraction(0),) * n for _ in range(1 if node.shape == "s" else n))
    op, a = node.op, node.args
    if node.const:
        return zero
    if op == "pos":
        return tuple(tuple(Fraction(int(i == j)) for j in range(n)) for i in range(n))
    if op == "neg":
        S = _shift(a[0], n)
        return None if S is None else tuple(tuple(-x for x in r) for r in S)
    if op in ("add", "sub"):
        Sa, Sb = _shift(a[0], n), _shift(a[1], n)
        if Sa is None or Sb is None:
            return None
        if len(Sa) != len(Sb):  # a constant scalar broadcast to a vector
            Sa, Sb = (Sa, zero) if len(Sa) > len(Sb) else (zero, Sb)
        sg = 1 if op == "add" else -1
        return tuple(
            tuple(x + sg * y for x, y in zip(r, q, strict=True))
            for r, q in zip(Sa, Sb, strict=True)
        )
    if op in ("mul", "div") and (a[1].const or (op == "mul" and a[0].const)):
        c, o = (a[0], a[1]) if op == "mul" and a[0].const else (a[1], a[0])
        So = _shift(o, n)
        if So is None:
            return None
        if _is_zero(So):
            return zero
        k = _points(c)
        if k is None or (op == "div" and k[0] == 0):
            return None
        if op == "div":
            return tuple(tuple(x / k[0] for x in r) for r in So)
        if len(k) == 1:
            return tuple(tuple(k[0] * x for x in r) for r in So)
        return tuple(tuple(ki * x for x in So[0]) for ki in k)
    if op == "comp":
        S = _shift(a[0], n)
        return None if S is None else (S[a[1]],)
    if op == "vec":
        parts = [_shift(e, n) for e in a]
        return None if any(p is None for p in parts) else tuple(p[0] for p in parts)  # type: ignore[index]
    # non-affine constructs: invariant iff every argument is
    for child in a:
        if isinstance(child, Node):
            S = _shift(child, n)
            if S is None or not _is_zero(S):
                return None
    return zero


_FOLDABLE = frozenset({"neg", "add", "sub", "mul", "div", "pow", "min", "max"})


def _fold(op: str, args: tuple[Any, ...]) -> tuple[Fraction, Fraction] | None:
    """Exact rational interval arithmetic on constant scalar nodes (None: not rational)."""
    if op == "f1":
        if args[0] != "abs" or args[1].exact is None:
            return None
        lo, hi = args[1].exact
        return (Fraction(0) if lo <= 0 <= hi else min(abs(lo), abs(hi)), max(abs(lo), abs(hi)))
    es = [x.exact for x in args if isinstance(x, Node)]
    if any(e is None for e in es) or op not in _FOLDABLE:
        return None
    if op == "neg":
        return (-es[0][1], -es[0][0])
    (a, b), (c, d) = es[0], es[1]
    if op == "add":
        out = (a + c, b + d)
    elif op == "sub":
        out = (a - d, b - c)
    elif op in ("min", "max"):
        f = min if op == "min" else max
        out = (f(a, c), f(b, d))
    elif op == "mul" or (op == "div" and not c <= 0 <= d):
        if op == "div":
            c, d = 1 / d, 1 / c
        ps = [a * c, a * d, b * c, b * d]
        out = (min(ps), max(ps))
    elif op == "pow" and a == b and c == d and c.denominator == 1 and (a != 0 or c >= 0):
        if abs(c) * max(a.numerator.bit_length(), a.denominator.bit_length()) > _MAX_BITS:
            return None
        out = (a**c.numerator, a**c.numerator)  # type: ignore[assignment]
    else:
        return None
    if any(max(q.numerator.bit_length(), q.denominator.bit_length()) > _MAX_BITS for q in out):
        return None
    return out  # type: ignore[return-value]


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
_BINARY: dict[str, Callable[..., Any]] = {
    "add": operator.add,
    "sub": operator.sub,
    "mul": operator.mul,
    "div": operator.truediv,
    "pow": operator.pow,
    "min": np.minimum,
    "max": np.maximum,
    "dot": _dot,
}
_UNARY: dict[str, Callable[..., Any]] = {"neg": operator.neg, "norm": lambda v: np.sqrt(_dot(v, v))}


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
    if op == "num":
        return lambda pos: np.array([a[0]])
    if op == "pos":
        return lambda pos: np.asarray(pos[a[0]], dtype=float)
    if op in _BINARY:
        f, fa, fb = _BINARY[op], _compile(a[0], fold), _compile(a[1], fold)
        return lambda pos: f(fa(pos), fb(pos))
    if op in _UNARY or op == "f1":
        f, fa = _UNARY[op] if op in _UNARY else _UNARY_FUNCS[a[0]], _compile(a[-1], fold)
        return lambda pos: f(fa(pos))
    if op == "comp":
        fa, k = _compile(a[0], fold), a[1]
        return lambda pos: fa(pos)[..., k : k + 1]
    if op == "vec":
        fs = [_compile(e, fold) for e in a]
        return lambda pos: np.concatenate(np.broadcast_arrays(*[f(pos) for f in fs]), axis=-1)
    if op == "sat":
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
