"""Rigorous enclosures of a dynamics expression (:mod:`symabs.spec.expressions`) at exact rational
points, in mpmath interval arithmetic (directed rounding): what confirms a counterexample of
:func:`symabs.rigorous.calculus.search_violations` and encloses the constants of the calculus, never a
float comparison.  NaN and infinity are never values: where f is or may be undefined or
infinite, :class:`Undefined` is raised, saying whether that is certain.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from fractions import Fraction
from typing import Any

import mpmath
from mpmath import iv

from ..core.exact import frac_of_mpf, iv_frac, ivdps
from ..spec.expressions import Expression
from ..spec.tree import Node, Op

__all__ = ["evaluate_interval", "Undefined"]


class Undefined(ArithmeticError):
    """f is (``certain``) or may be undefined or infinite at the point (NaN/inf in floats)."""

    def __init__(self, message: str, certain: bool) -> None:
        super().__init__(message)
        self.certain = certain


def _ends(x: Any) -> tuple[mpmath.mpf, mpmath.mpf]:
    a, b = x._mpi_
    return mpmath.mp.make_mpf(a), mpmath.mp.make_mpf(b)


def _hull(*xs: Any) -> Any:
    ends = [_ends(x) for x in xs]
    return iv.mpf([min(e[0] for e in ends), max(e[1] for e in ends)])


def _finite(x: Any, what: str) -> Any:
    if not all(mpmath.isfinite(e) for e in _ends(x)):
        raise Undefined(f"{what} is infinite or undefined", False)
    return x


def evaluate_interval(
    expr: Expression, positions: Mapping[str, Sequence[Fraction | int | str]], dps: int = 40
) -> list[Any]:
    """Enclose ``f(positions)`` at exact rational points in mpmath interval arithmetic.

    Parameters
    ----------
    expr : Expression
        The dynamics.
    positions : dict
        Agent id -> exact coordinates (Fractions, ints or decimal strings).
    dps : int
        Working precision in decimal digits (directed rounding keeps it rigorous).

    Returns
    -------
    list of mpmath intervals
        One rigorous enclosure per component (a scalar is broadcast).

    Raises
    ------
    Undefined
        When f is or may be undefined or infinite there (sqrt of a negative,
        division by 0, a pole of tan, ...); ``certain`` tells which.  NaN and
        infinity are never values.

    Examples
    --------
    >>> from symabs.spec.expressions import parse_expression
    >>> ex = parse_expression("sat(x2 - x1, 10)", 2, {}, {"1", "2"})
    >>> [str(v) for v in evaluate_interval(ex, {"1": [0, 0], "2": [30, 40]})]
    ['[6.0, 6.0]', '[8.0, 8.0]']
    """
    with ivdps(dps):
        pos = {k: [iv_frac(Fraction(q)) for q in v] for k, v in positions.items()}
        out = _ieval(expr.root, pos)
        out = out * expr.dimension if len(out) < expr.dimension else out
        return [_finite(x, repr(expr.text)) for x in out]


def _bc(u: list, v: list) -> list[tuple[Any, Any]]:
    return list(zip(u * (len(v) // len(u) or 1), v * (len(u) // len(v) or 1), strict=True))


def _ieval(node: Node, pos: dict[str, list]) -> list:
    op, a = node.op, node.args
    if op == Op.NUM:
        lo, hi = node.exact or (Fraction(a[0]), Fraction(a[0]))
        return [_hull(iv_frac(lo), iv_frac(hi))]
    if op == Op.POS:
        return list(pos[a[0]])
    if op == Op.NEG:
        return [-x for x in _ieval(a[0], pos)]
    if op in (Op.ADD, Op.SUB, Op.MUL, Op.DOT):
        pairs = _bc(_ieval(a[0], pos), _ieval(a[1], pos))
        out = [x + y if op == Op.ADD else x - y if op == Op.SUB else x * y for x, y in pairs]
        return [sum(out[1:], out[0])] if op == Op.DOT else out
    if op == Op.DIV:
        (d,) = _ieval(a[1], pos)
        lo, hi = _ends(d)
        if lo <= 0 <= hi:
            raise Undefined(f"{node.src}: division by {a[1].src}, which is (or may be) 0", lo == hi)
        return [x / d for x in _ieval(a[0], pos)]
    if op == Op.POW:
        return [_ipow(node, x) for x in _ieval(a[0], pos)]
    if op == Op.F1:
        return [_if1(node, a[0], x) for x in _ieval(a[1], pos)]
    if op in (Op.COMP, Op.VEC):
        return [_ieval(a[0], pos)[a[1]]] if op == Op.COMP else [_ieval(e, pos)[0] for e in a]
    if op == Op.NORM:
        return [_inorm(_ieval(a[0], pos))]
    if op == Op.SAT:
        return _isat(node, _ieval(a[0], pos), _ieval(a[1], pos)[0])
    (xa, xb), (ya, yb) = (_ends(_ieval(e, pos)[0]) for e in a)
    f = min if op == Op.MIN else max
    return [iv.mpf([f(xa, ya), f(xb, yb)])]


def _inorm(v: list) -> Any:
    return iv.sqrt(sum((x**2 for x in v[1:]), v[0] ** 2))


def _ipow(node: Node, x: Any) -> Any:
    lo, hi = _enclose(node.args[1])[0]
    xa, xb = _ends(x)
    if lo == hi and lo.denominator == 1:
        if lo < 0 and xa <= 0 <= xb:
            raise Undefined(f"{node.src}: 0 to a negative power", xa == xb)
        return x ** int(lo)
    if xa <= 0:
        raise Undefined(f"{node.src}: a non-integer power of a non-positive base", xb < 0)
    return _finite(iv.exp(_hull(iv_frac(lo), iv_frac(hi)) * iv.log(x)), node.src)


def _if1(node: Node, fname: str, x: Any) -> Any:
    xa, xb = _ends(x)
    if fname in ("sqrt", "log") and (xa < 0 or (fname == "log" and xa <= 0)):
        certain = xb < 0 or (fname == "log" and xb <= 0)
        raise Undefined(f"{node.src}: {fname} of a negative number", certain)
    if fname in ("atan", "abs"):
        return iv.atan2(x, 1) if fname == "atan" else abs(x)
    if fname == "tanh":  # increasing: tanh(t) = 1 - 2/(exp(2t) + 1) at both ends
        lo, hi = (1 - 2 / (iv.exp(2 * iv.mpf(e)) + 1) for e in (xa, xb))
        return iv.mpf([max(_ends(lo)[0], mpmath.mpf(-1)), min(_ends(hi)[1], mpmath.mpf(1))])
    return _finite(getattr(iv, fname)(x), node.src)


def _isat(node: Node, v: list, r: Any) -> list:
    nv = _inorm(v)
    (na, nb), (ra, rb) = _ends(nv), _ends(r)
    if nb < ra:  # certainly |v| < r
        return v
    if na <= 0:
        raise Undefined(f"{node.src}: sat near 0 with a radius that is not positive", False)
    scaled = [r * x / nv for x in v]
    if na >= rb:  # certainly |v| >= r
        return scaled
    return [_hull(x, y) for x, y in zip(v, scaled, strict=True)]  # one of the two branches


def _enclose(node: Node) -> list[tuple[Fraction, Fraction]]:
    """Exact rational enclosure of a constant node, one pair per component."""
    if node.exact is not None:
        return [node.exact]
    with ivdps(40):
        return [(frac_of_mpf(v.a), frac_of_mpf(v.b)) for v in _ieval(node, {})]
