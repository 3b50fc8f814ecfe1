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
from dataclasses import dataclass, field
from decimal import Decimal, InvalidOperation
from fractions import Fraction
from typing import Any

import numpy as np

from ..core.display import one_line
from ..core.errors import ExpressionError
from .evaluation import UNARY_FUNCTIONS, _compile, evaluate_node
from .tree import Node, Op

__all__ = [
    "Expression",
    "parse_expression",
    "FUNCTIONS",
    "CONSTANTS",
    "CONSTANT_ENCLOSURES",
    "MAX_CONSTANT",
    "MAX_DIGITS",
    "MAX_EXPONENT",
]

FUNCTIONS = frozenset(UNARY_FUNCTIONS) | {"sat", "norm", "dot", "min", "max"}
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
        return self.root.op == Op.NUM and self.root.args[0] == 0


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
    def __init__(
        self,
        text: str,
        dimension: int,
        parameters: dict[str, Fraction],
        allowed: frozenset[str],
        all_agents: set[str] | frozenset[str] | None,
    ) -> None:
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
        return Node(Op.NUM, (float(q),), "s", True, exact=(q, q), src=src)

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
            return Node(Op.NUM, (float(CONSTANTS[ident]),), "s", True, exact=(lo, hi), src=ident)
        if ident.startswith("x") and len(ident) > 1:
            aid = ident[1:]
            if aid in self.allowed:
                self.used.add(aid)
                return Node(Op.POS, (aid,), "v", src=ident)
            if self.all is not None and aid in self.all:
                raise self.err(
                    f"reads x{aid}, but agent {aid} is not a neighbour; f_i may depend only "
                    "on x_i and its neighbours (general:feedback:law)"
                )
        if ident in FUNCTIONS:
            raise self.err(f"function {ident!r} used as a value")
        raise self.err(f"unknown name {ident!r}")

    def mk(self, op: Op, args: tuple[Any, ...], shape: str, const: bool, src: str) -> Node:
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
                if a.op == Op.NUM:
                    lo, hi = a.exact  # type: ignore[misc]
                    return Node(
                        Op.NUM, (-a.args[0],), "s", True, exact=(-hi, -lo), src=self.seg(node)
                    )
                return self.mk(Op.NEG, (a,), a.shape, a.const, self.seg(node))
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
            return self.mk(Op.VEC, tuple(elts), "v", all(e.const for e in elts), self.seg(node))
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
        return self.mk(Op.COMP, (base, idx.value), "s", base.const, self.seg(node))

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
                Op.ADD if isinstance(node.op, ast.Add) else Op.SUB, (a, b), shape, const, src
            )
        if isinstance(node.op, ast.Mult):
            if a.shape == "v" and b.shape == "v":
                raise self.err("vector * vector is not defined; use dot(u, v)")
            shape = "v" if "v" in (a.shape, b.shape) else "s"
            return self.mk(Op.MUL, (a, b), shape, const, src)
        if isinstance(node.op, ast.Div):
            if b.shape == "v":
                raise self.err("division by a vector")
            if b.const:
                with np.errstate(all="ignore"):
                    zero = bool(np.any(evaluate_node(b, {}) == 0))
                if b.exact == (0, 0) or zero:
                    raise self.err(f"division by the constant 0 (the divisor {b.src} equals 0)")
            return self.mk(Op.DIV, (a, b), a.shape, const, src)
        if isinstance(node.op, ast.Pow):
            if not (b.const and b.shape == "s"):
                raise self.err("exponent must be a constant scalar")
            p = b.exact if b.exact is not None else (Fraction(float(evaluate_node(b, {})[0])),) * 2
            if max(abs(p[0]), abs(p[1])) > MAX_EXPONENT:
                raise self.err(
                    f"exponent {b.src} is outside the allowed range |p| <= {MAX_EXPONENT}"
                )
            return self.mk(Op.POW, (a, b), a.shape, const, src)
        raise self.err(f"operator {type(node.op).__name__} is not allowed")

    def call(self, fname: str, args: list[Node], const: bool, src: str) -> Node:
        def need(k: int) -> None:
            if len(args) != k:
                raise self.err(f"{fname} takes {k} argument(s), got {len(args)}")

        if fname in UNARY_FUNCTIONS:
            need(1)
            return self.mk(Op.F1, (fname, args[0]), args[0].shape, const, src)
        if fname == "sat":
            need(2)
            if args[1].shape != "s":
                raise self.err("sat(v, r) needs a scalar radius r")
            return self.mk(Op.SAT, (args[0], args[1]), args[0].shape, const, src)
        if fname == "norm":
            need(1)
            return self.mk(Op.NORM, (args[0],), "s", const, src)
        if fname == "dot":
            need(2)
            if args[0].shape != args[1].shape:
                raise self.err("dot of a scalar and a vector")
            return self.mk(Op.DOT, (args[0], args[1]), "s", const, src)
        need(2)
        if "v" in (args[0].shape, args[1].shape):
            raise self.err(f"{fname} takes scalars")
        return self.mk(Op(fname), (args[0], args[1]), "s", const, src)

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
    if node.op == Op.VEC:
        vals = [_points(e) for e in node.args]
        return None if any(v is None for v in vals) else [v[0] for v in vals]  # type: ignore[index]
    return None


def _shift(node: Node, n: int) -> _Rows | None:
    """Exact ``S`` with ``node(x + c) = node(x) + S c`` for every common shift c, or None."""
    zero = tuple((Fraction(0),) * n for _ in range(1 if node.shape == "s" else n))
    op, a = node.op, node.args
    if node.const:
        return zero
    if op == Op.POS:
        return tuple(tuple(Fraction(int(i == j)) for j in range(n)) for i in range(n))
    if op == Op.NEG:
        S = _shift(a[0], n)
        return None if S is None else tuple(tuple(-x for x in r) for r in S)
    if op in (Op.ADD, Op.SUB):
        Sa, Sb = _shift(a[0], n), _shift(a[1], n)
        if Sa is None or Sb is None:
            return None
        if len(Sa) != len(Sb):  # a constant scalar broadcast to a vector
            Sa, Sb = (Sa, zero) if len(Sa) > len(Sb) else (zero, Sb)
        sg = 1 if op == Op.ADD else -1
        return tuple(
            tuple(x + sg * y for x, y in zip(r, q, strict=True))
            for r, q in zip(Sa, Sb, strict=True)
        )
    if op in (Op.MUL, Op.DIV) and (a[1].const or (op == Op.MUL and a[0].const)):
        c, o = (a[0], a[1]) if op == Op.MUL and a[0].const else (a[1], a[0])
        So = _shift(o, n)
        if So is None:
            return None
        if _is_zero(So):
            return zero
        k = _points(c)
        if k is None or (op == Op.DIV and k[0] == 0):
            return None
        if op == Op.DIV:
            return tuple(tuple(x / k[0] for x in r) for r in So)
        if len(k) == 1:
            return tuple(tuple(k[0] * x for x in r) for r in So)
        return tuple(tuple(ki * x for x in So[0]) for ki in k)
    if op == Op.COMP:
        S = _shift(a[0], n)
        return None if S is None else (S[a[1]],)
    if op == Op.VEC:
        parts = [_shift(e, n) for e in a]
        return None if any(p is None for p in parts) else tuple(p[0] for p in parts)  # type: ignore[index]
    # non-affine constructs: invariant iff every argument is
    for child in a:
        if isinstance(child, Node):
            S = _shift(child, n)
            if S is None or not _is_zero(S):
                return None
    return zero


_FOLDABLE = frozenset({Op.NEG, Op.ADD, Op.SUB, Op.MUL, Op.DIV, Op.POW, Op.MIN, Op.MAX})


def _fold(op: Op, args: tuple[Any, ...]) -> tuple[Fraction, Fraction] | None:
    """Exact rational interval arithmetic on constant scalar nodes (None: not rational)."""
    if op == Op.F1:
        if args[0] != "abs" or args[1].exact is None:
            return None
        lo, hi = args[1].exact
        return (Fraction(0) if lo <= 0 <= hi else min(abs(lo), abs(hi)), max(abs(lo), abs(hi)))
    es = [x.exact for x in args if isinstance(x, Node) and x.exact is not None]
    if len(es) != sum(isinstance(x, Node) for x in args) or op not in _FOLDABLE:
        return None
    if op == Op.NEG:
        return (-es[0][1], -es[0][0])
    (a, b), (c, d) = es[0], es[1]
    if op == Op.ADD:
        out = (a + c, b + d)
    elif op == Op.SUB:
        out = (a - d, b - c)
    elif op in (Op.MIN, Op.MAX):
        f = min if op == Op.MIN else max
        out = (f(a, c), f(b, d))
    elif op == Op.MUL or (op == Op.DIV and not c <= 0 <= d):
        if op == Op.DIV:
            c, d = 1 / d, 1 / c
        ps = [a * c, a * d, b * c, b * d]
        out = (min(ps), max(ps))
    elif op == Op.POW and a == b and c == d and c.denominator == 1 and (a != 0 or c >= 0):
        if abs(c) * max(a.numerator.bit_length(), a.denominator.bit_length()) > _MAX_BITS:
            return None
        p = Fraction(a**c.numerator)
        out = (p, p)
    else:
        return None
    if any(max(q.numerator.bit_length(), q.denominator.bit_length()) > _MAX_BITS for q in out):
        return None
    return out
