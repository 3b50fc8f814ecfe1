"""Certified constants of (dynamics:bound), (dynamics:bound1), (dynamics:bound2).

Section 3 assumes, with Euclidean norms and ``x_j`` the stacked neighbour
positions: ``|f_i| <= M`` (dynamics:bound), ``|f_i(x_i, x_j) - f_i(x_i, y_j)|
<= L1 |x_j - y_j|`` (dynamics:bound1) and ``|f_i(x_i, x_j) - f_i(y_i, x_j)|
<= L2 |x_i - y_i|`` (dynamics:bound2).  :func:`certify_bounds` proves such
constants from the tree of :mod:`symabs.spec.expressions` in exact arithmetic
(:class:`~fractions.Fraction`, :class:`~symabs.core.exact.Surd`; other square
roots by rational upper bounds from integer ``isqrt``; never floats).  Each
subexpression gets a bound ``B`` of its norm, a Lipschitz constant ``L_k``
per agent ``k`` (None: unknown, with a reason) and, if affine, its exact
linear part; then ``M = B``, ``L2 = L_i`` and ``L1 = sqrt(sum_j L_j^2)``
(Cauchy-Schwarz).  The rules (see docs/bounds-calculus.md):

* constant: ``B = |c|`` (``Node.exact``; pi, e by rational bounds), ``L = 0``;
  position ``x_k``: ``B = None``, ``L_k = 1``.
* sum: ``B`` and ``L`` add; negation: unchanged; broadcast: a constant scalar
  taken as a vector of R^n has norm ``sqrt(n)|c|``.
* affine: an exactly affine subexpression with block ``A_k`` has
  ``L_k = sqrt(q)`` if ``A_k^T A_k = q I``, else ``min(generic, |A_k|_F)``.
* product, dot, constant-scaling: ``B = B_a B_b``, ``L_k = B_a L_b,k + B_b L_a,k``
  (a term with ``L = 0`` needs no bound).
* division-by-constant: ``0`` outside the enclosure of ``c``: scale by
  ``1/min|c|``; any other division: f may be undefined.
* power: integer ``p >= 2``: ``B^p``, ``L = p B^(p-1) L`` (elementwise,
  ``|v|_2p <= |v|_2``); ``p = 0`` the constant 1; other exponents: undefined.
* sat: ``sat(v, r)``, ``r`` constant with positive enclosure: ``B = min(r, B_v)``,
  ``L = L_v`` (projection onto a ball); else unknown.
* bounded-elementwise: ``sin``, ``tanh`` ``min(sqrt(n), B_v)``, ``cos``
  ``sqrt(n)``; atan: ``min(sqrt(n) pi/2, B_v)``; abs: ``B_v``; all 1-Lipschitz.
  exp: ``B = sqrt(n) e^B_v``, ``L = e^B_v L`` (unknown if ``B_v`` is).  ``sqrt``,
  ``log``, ``tan``: not globally Lipschitz and undefined somewhere.
* norm, component: ``B_v``, ``L_v``; vector ``[a, ...]``: ``sqrt(sum B^2)``,
  ``sqrt(sum L_k^2)``; min-max: maxima of the ``B`` and of the ``L_k``.

A subexpression that may be undefined (NaN) anywhere voids all three bounds.
:func:`search_violations` refutes declared constants; each witness is
confirmed by :func:`evaluate_interval` (mpmath intervals at exact rational
points), never by a float comparison.

The exact upper-bound arithmetic lives in :mod:`symabs.rigorous.upper_bounds` and the interval
evaluation in :mod:`symabs.rigorous.rational_intervals` (its :func:`evaluate_interval` and
:class:`Undefined` are re-exported here, where users import them).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from decimal import Decimal
from fractions import Fraction
from typing import Any

import numpy as np

from ..core.exact import Surd, dec_ceil, dec_floor, frac_of_mpf, ivdps, to_fraction
from ..spec.expressions import CONSTANT_ENCLOSURES, Expression
from ..spec.model import CONSTANT_LABELS
from ..spec.tree import Node, Op
from .rational_intervals import Undefined, _enclose, _ends, evaluate_interval
from .upper_bounds import (
    _K,
    _Z,
    Num,
    _add,
    _clean,
    _cmp,
    _exp_up,
    _hyp,
    _Mat,
    _max,
    _min,
    _mul,
    _opnorm,
    _pow,
    _sqrt,
    _up,
)

__all__ = [
    "CertifiedBounds",
    "certify_bounds",
    "evaluate_interval",
    "search_violations",
    "Undefined",
]

_GUARD = "the bound exceeds 2**4096 (size guard of the exact calculus)"
_PI_HI = CONSTANT_ENCLOSURES["pi"][1]


# -- the calculus -----------------------------------------------------------------------
@dataclass
class _Info:
    dim: int
    B: Num | None
    L: dict[str, Num | None]
    why: dict[str, str] = field(default_factory=dict)  # "B" or agent -> reason of a None
    partial: str = ""  # nonempty: the subexpression may be undefined (NaN) somewhere
    lin: dict[str, _Mat] | None = None  # exact linear part of an affine subexpression
    enc: list[tuple[Fraction, Fraction]] | None = None  # enclosure of a constant


def _scale(A: _Mat, c: Fraction | int) -> _Mat:
    return tuple(tuple(c * x for x in r) for r in A)


def _addm(A: _Mat, B: _Mat, sign: int) -> _Mat:
    return tuple(
        tuple(x + sign * y for x, y in zip(r, q, strict=True)) for r, q in zip(A, B, strict=True)
    )


class _Calc:
    def __init__(self, n: int) -> None:
        self.n, self.rules = n, {}  # type: ignore[var-annotated]

    def use(self, rule: str) -> None:
        self.rules.setdefault(rule, None)

    def walk(self, node: Node) -> _Info:
        return self.const(node) if node.const else getattr(self, "r_" + node.op)(node)

    def combine(self, dim, infos, fB, fL, reason="", own=False):
        """Apply ``fB`` to the bounds, ``fL`` to each agent's constants; a None result
        takes ``reason`` if ``own``, else the reason of a child that is None there."""
        B = fB(*[i.B for i in infos])
        L = {
            k: fL(*[i.L.get(k, _Z) for i in infos])
            for k in dict.fromkeys(k for i in infos for k in i.L)
        }
        out = _Info(dim, B, L, partial=next((i.partial for i in infos if i.partial), ""))
        for key, val in [("B", B), *L.items()]:
            if val is None:
                kids = [i.why.get(key) for i in infos if (i.L.get(key, 0), i.B)[key == "B"] is None]
                out.why[key] = reason if own else next((w for w in kids if w), reason or _GUARD)
        return out

    def unknown(self, node: Node, infos: list[_Info], reason: str, partial: bool) -> _Info:
        out = self.combine(
            1 if node.shape == "s" else self.n, infos, lambda *a: None, lambda *a: None
        )
        out.why = dict.fromkeys(["B", *out.L], reason)
        out.partial = out.partial or (reason if partial else "")
        return out

    def affine(
        self, node: Node, out: _Info, lin: dict[str, _Mat] | None, only: set[str] | None = None
    ) -> _Info:
        """Tighten ``L_k`` by the exact linear part of an affine subexpression.

        ``only``: the keys whose block changed (the others' ``L_k`` are already tight: a
        sum recomputes only its shared agents, so a sum over d neighbours costs O(d)
        operator norms, not O(d^2))."""
        if lin is None:
            return out
        self.use("affine")
        out.lin = lin
        for k in out.L if only is None else [k for k in out.L if k in only]:
            A = lin.get(k)
            zero = A is None or all(x == 0 for r in A for x in r)
            out.L[k] = _Z if zero else _min(out.L[k], _opnorm(A))  # type: ignore[arg-type]
        if out.B is None and any(x != 0 for A in lin.values() for r in A for x in r):
            out.why["B"] = f"{node.src} is affine and non-constant, hence unbounded"
        return out

    def const(self, node: Node) -> _Info:
        self.use("constant")
        enc = _enclose(node)
        B = _hyp([max(abs(lo), abs(hi)) for lo, hi in enc])
        return _Info(len(enc), B, {}, {} if B is not None else {"B": _GUARD}, lin={}, enc=enc)

    def r_pos(self, node: Node) -> _Info:
        self.use("position")
        k, n = node.args[0], self.n
        eye = tuple(tuple(Fraction(int(i == j)) for j in range(n)) for i in range(n))
        why = {"B": f"x{k} is unbounded (positions range over R^{n})"}
        return _Info(n, None, {k: Fraction(1)}, why, lin={k: eye})

    def r_neg(self, node: Node) -> _Info:
        a = self.walk(node.args[0])
        self.use("sum")
        out = self.combine(a.dim, [a], lambda b: b, lambda x: x)
        return self.affine(
            node, out, None if a.lin is None else {k: _scale(A, -1) for k, A in a.lin.items()}
        )

    def r_add(self, node: Node, sign: int = 1) -> _Info:
        a, b = (self.walk(x) for x in node.args)
        self.use("sum")
        dim = max(a.dim, b.dim)
        for i in (a, b):
            if i.dim < dim:  # a constant scalar broadcast to a vector
                self.use("broadcast")
                i.B, i.dim = _mul(i.B, _sqrt(dim)), dim
        out = self.combine(dim, [a, b], _add, _add)
        if a.lin is None or b.lin is None:
            return out
        # a block of one operand only is unchanged (or negated: the same norm), so its L_k,
        # tightened below, stands; only an agent in both operands gets a new block
        lin, shared = dict(a.lin), set(a.lin).intersection(b.lin)
        for k, A in b.lin.items():
            lin[k] = _addm(lin[k], A, sign) if k in shared else A if sign == 1 else _scale(A, -1)
        return self.affine(node, out, lin, only=shared)

    def r_sub(self, node: Node) -> _Info:
        return self.r_add(node, -1)

    def r_mul(self, node: Node) -> _Info:
        x, y = node.args
        a, b = self.walk(x), self.walk(y)
        self.use(
            "dot" if node.op == Op.DOT else "constant-scaling" if x.const or y.const else "product"
        )
        why = (
            f"{node.src}: a product with an unbounded factor is not known to be globally Lipschitz"
        )
        Lk = lambda La, Lb: _add(_mul(a.B, Lb), _mul(b.B, La))  # noqa: E731
        out = self.combine(1 if node.op == Op.DOT else max(a.dim, b.dim), [a, b], _mul, Lk, why)
        c, o = (a, b) if x.const else (b, a)
        if (
            node.op == Op.DOT
            or c.enc is None
            or len(c.enc) > 1
            or c.enc[0][0] != c.enc[0][1]
            or o.lin is None
        ):
            return out
        return self.affine(node, out, {k: _scale(A, c.enc[0][0]) for k, A in o.lin.items()})

    r_dot = r_mul

    def r_div(self, node: Node) -> _Info:
        x, y = node.args
        a = self.walk(x)
        if not y.const:
            why = f"{node.src}: division by the non-constant {y.src} (undefined where it vanishes)"
            return self.unknown(node, [a, self.walk(y)], why, True)
        lo, hi = _enclose(y)[0]
        if lo <= 0 <= hi:
            return self.unknown(node, [a], f"{node.src}: the divisor {y.src} may be 0", True)
        self.use("division-by-constant")
        inv = 1 / min(abs(lo), abs(hi))
        out = self.combine(a.dim, [a], lambda B: _mul(inv, B), lambda L: _mul(inv, L))
        lin = a.lin if lo == hi else None
        return self.affine(
            node, out, None if lin is None else {k: _scale(A, 1 / lo) for k, A in lin.items()}
        )

    def r_pow(self, node: Node) -> _Info:
        x, y = node.args
        a = self.walk(x)
        lo, hi = _enclose(y)[0]
        if lo != hi or lo.denominator != 1 or lo < 0:
            why = f"{node.src}: the exponent {y.src} is not a nonnegative integer (NaN somewhere)"
            return self.unknown(node, [a], why, True)
        self.use("power")
        p = int(lo)
        if p <= 1:
            return a if p == 1 else _Info(a.dim, _sqrt(a.dim), {}, partial=a.partial, lin={})
        c = _mul(p, _pow(a.B, p - 1))
        why = f"{node.src} is not globally Lipschitz (power {p} of an unbounded base)"
        out = self.combine(a.dim, [a], lambda B: _pow(B, p), lambda L: _mul(c, L), why, own=True)
        if a.B is None:
            out.why["B"] = f"{node.src} is unbounded (power {p} of the unbounded {x.src})"
        return out

    def r_f1(self, node: Node) -> _Info:
        fname, x = node.args
        a = self.walk(x)
        if fname in ("sqrt", "log", "tan"):
            why = (
                f"{node.src}: {fname} is not globally Lipschitz and is undefined for some arguments"
            )
            return self.unknown(node, [a], why, True)
        rootn = _sqrt(a.dim)
        if fname == "exp":
            self.use("exp")
            e, why = _exp_up(a.B), f"{node.src}: exp of an unbounded argument"
            return self.combine(
                a.dim, [a], lambda B: _mul(rootn, e), lambda L: _mul(e, L), why, True
            )
        self.use(fname if fname in ("abs", "atan") else "bounded-elementwise")
        cap = {"sin": rootn, "tanh": rootn, "atan": _mul(rootn, _PI_HI / 2)}.get(fname)
        return self.combine(
            a.dim, [a], lambda B: rootn if fname == "cos" else _min(cap, B), lambda L: L
        )

    def r_sat(self, node: Node) -> _Info:
        v, r = node.args
        a = self.walk(v)
        lo, hi = _enclose(r)[0] if r.const else (_Z, _Z)
        if lo <= 0:
            what = "not provably positive" if r.const else "non-constant"
            why = f"{node.src}: the radius {r.src} is {what}"
            return self.unknown(node, [a] if r.const else [a, self.walk(r)], why, False)
        self.use("sat")
        return self.combine(a.dim, [a], lambda B: _min(hi, B), lambda L: L)

    def r_norm(self, node: Node) -> _Info:
        a = self.walk(node.args[0])
        self.use("norm" if node.op == Op.NORM else "component")
        out = self.combine(1, [a], lambda B: B, lambda L: L)
        if node.op == Op.NORM or a.lin is None:
            return out
        return self.affine(node, out, {k: (A[node.args[1]],) for k, A in a.lin.items()})

    r_comp = r_norm

    def r_vec(self, node: Node) -> _Info:
        parts = [self.walk(e) for e in node.args]
        self.use("vector")
        out = self.combine(self.n, parts, lambda *B: _hyp(B), lambda *L: _hyp(L))
        if any(p.lin is None for p in parts):
            return out
        zero = (tuple([_Z] * self.n),)
        lins = [p.lin for p in parts if p.lin is not None]
        keys = dict.fromkeys(k for lin in lins for k in lin)
        return self.affine(node, out, {k: tuple(lin.get(k, zero)[0] for lin in lins) for k in keys})

    def r_min(self, node: Node) -> _Info:
        a, b = (self.walk(x) for x in node.args)
        self.use("min-max")
        return self.combine(1, [a, b], _max, _max)

    r_max = r_min


# -- public result -----------------------------------------------------------------------
@dataclass(frozen=True)
class CertifiedBounds:
    """Certified upper bounds of M (dynamics:bound), L1 (dynamics:bound1), L2 (dynamics:bound2).

    Each value is an exact :class:`~fractions.Fraction` or :class:`~symabs.core.exact.Surd`,
    or None when the calculus cannot bound it (``reasons`` says why); ``rules``
    lists the rules applied.
    """

    M: Num | None
    L1: Num | None
    L2: Num | None
    reasons: dict[str, str] = field(default_factory=dict)
    rules: list[str] = field(default_factory=list)

    def upper(self, name: str) -> Fraction | None:
        """A rational upper bound of the certified constant ``name`` ("M", "L1", "L2")."""
        v = getattr(self, name)
        return None if v is None else _up(v)

    def proves(self, name: str, declared: object) -> bool:
        """True iff the certified ``name`` is ``<= declared``, decided exactly."""
        v, d = getattr(self, name), _declared(declared, name)
        c = None if v is None else _cmp(v, d)
        return v is not None and (c <= 0 if c is not None else _up(v) <= _up(d, lower=True))

    def to_json(self) -> dict[str, Any]:
        """A JSON-ready dict: exact values as strings, decimal upper bounds, labels."""
        out: dict[str, Any] = {"reasons": dict(self.reasons), "rules": list(self.rules)}
        for name, v in (("M", self.M), ("L1", self.L1), ("L2", self.L2)):
            out[name] = None if v is None else str(v)
            out[f"{name}_decimal_upper"] = None if v is None else dec_ceil(_up(v), 17)
            out[f"{name}_label"] = CONSTANT_LABELS[name]
        return out


def _declared(value: object, name: str) -> Num:
    if isinstance(value, Surd):
        return value.a if value.b == 0 else value
    return to_fraction(value, name)


def certify_bounds(expr: Expression, agent: str, neighbors: Sequence[str]) -> CertifiedBounds:
    """Certify M, L1, L2 of (dynamics:bound), (dynamics:bound1), (dynamics:bound2) for f_agent.

    Parameters
    ----------
    expr : Expression
        The dynamics ``f_agent`` (a function of ``x_agent`` and the neighbours).
    agent : str
        The agent ``i``; ``L2`` is the Lipschitz constant in ``x_i``.
    neighbors : sequence of str
        The neighbours ``j``; ``L1 = sqrt(sum_j L_j^2)`` (Cauchy-Schwarz).

    Returns
    -------
    CertifiedBounds
        Exact upper bounds (None with a reason where none is proved).

    Examples
    --------
    >>> from symabs.spec.expressions import parse_expression
    >>> ex = parse_expression("sat(x2 - x1, rho)", 2, {"rho": Fraction(10)}, {"1", "2"})
    >>> b = certify_bounds(ex, "1", ["2"])
    >>> b.M, b.L1, b.L2
    (Fraction(10, 1), Fraction(1, 1), Fraction(1, 1))
    >>> ex = parse_expression("sat((x2 + x4)/2 - x1, 10)", 2, {}, {"1", "2", "4"})
    >>> certify_bounds(ex, "1", ["2", "4"]).L1 == Surd(0, 1, 2) / 2
    True
    >>> certify_bounds(parse_expression("x1**2", 1, {}, {"1"}), "1", []).reasons["L2"]
    'x1**2 is not globally Lipschitz (power 2 of an unbounded base)'
    """
    calc = _Calc(expr.dimension)
    try:
        info = calc.walk(expr.root)
    except Undefined as exc:  # a constant divisor, exponent or radius
        info = _Info(1, None, {}, partial=f"a constant subexpression may be undefined: {exc}")
    nbs = [k for k in dict.fromkeys(neighbors) if k != agent]
    if set(info.L) - {agent, *nbs}:
        extra = min(set(info.L) - {agent, *nbs})
        raise ValueError(f"{expr.text!r} reads x{extra}, neither agent {agent} nor a neighbour")
    if info.partial:
        why = f"f may be undefined (NaN) for some arguments: {info.partial}"
        return CertifiedBounds(
            None, None, None, dict.fromkeys(CONSTANT_LABELS, why), list(calc.rules)
        )
    B = info.B
    if info.dim < expr.dimension:
        calc.use("broadcast")
        B = _mul(B, _sqrt(expr.dimension))
    L1, L2 = _hyp([info.L.get(k, _Z) for k in nbs]), info.L.get(agent, _Z)
    if len(nbs) > 1:
        calc.use("cauchy-schwarz")
    bad = [k for k in nbs if info.L.get(k, _Z) is None] + [""]
    keys = {"M": "B", "L1": bad[0], "L2": agent}
    vals = {"M": _clean(B), "L1": _clean(L1), "L2": _clean(L2)}
    reasons = {n: info.why.get(keys[n], _GUARD) for n, v in vals.items() if v is None}
    return CertifiedBounds(vals["M"], vals["L1"], vals["L2"], reasons, list(calc.rules))


# -- adversarial refutation (dynamics:bound, dynamics:bound1, dynamics:bound2) ----------------
def _rat(x: float) -> tuple[Fraction, str]:
    s = repr(float(x))
    return Fraction(Decimal(s)), s


def _norm_lo(vals: list) -> Fraction:
    """An exact lower bound of the Euclidean norm of a vector of intervals."""
    s = _Z
    for x in vals:
        lo, hi = (frac_of_mpf(e) for e in _ends(x))
        s += _Z if lo <= 0 <= hi else min(abs(lo), abs(hi)) ** 2
    return Fraction(math.isqrt(s.numerator * s.denominator << (2 * _K)), s.denominator << _K)


class _Problem:
    """Variables: the stacked positions Z of agent and neighbours (and a step D for L1/L2)."""

    def __init__(
        self, expr: Expression, blocks: list[str], n: int, clock: Callable[[], float]
    ) -> None:
        self.expr, self.blocks, self.n, self.nz = expr, blocks, n, len(blocks) * n
        self.clock = clock
        self.cols = {"M": slice(0, 0), "L2": slice(0, n), "L1": slice(n, self.nz)}

    def f(self, Z: np.ndarray) -> np.ndarray:
        return self.expr.evaluate(
            {k: Z[..., j * self.n : (j + 1) * self.n] for j, k in enumerate(self.blocks)}
        )

    def value(self, kind: str, X: np.ndarray) -> np.ndarray:
        """``|f|`` (M) or the difference ratio of (dynamics:bound1/2); NaN where undefined."""
        with np.errstate(all="ignore"):
            Z, c = X[:, : self.nz], self.cols[kind]
            f0 = self.f(Z)
            if kind == "M":
                return np.sqrt((f0**2).sum(-1))
            Z2 = Z.copy()
            Z2[:, c] += X[:, self.nz :]
            den = np.sqrt(((Z2[:, c] - Z[:, c]) ** 2).sum(-1))
            num = np.sqrt(((self.f(Z2) - f0) ** 2).sum(-1))
            return np.where(den > 0, num / np.where(den > 0, den, 1.0), 0.0)

    def sample(self, kind: str, rng: np.random.Generator, S: int, scale: float) -> np.ndarray:
        """Random restarts: magnitudes 1e-3..1e3, around 0 and around the workspace scale."""
        mag = 10.0 ** rng.uniform(-3, 3, (S, 1)) * np.where(rng.random((S, 1)) < 0.5, 1, scale)
        Z = (rng.random((S, 1)) < 0.5) * rng.uniform(-scale, scale, (S, self.nz))
        D = rng.standard_normal((S, self.cols[kind].stop - self.cols[kind].start))
        D *= (
            10.0 ** rng.uniform(-6, 3, (S, 1))
            / np.maximum(np.linalg.norm(D, axis=1), 1e-300)[:, None]
        )
        return np.hstack([Z + mag * rng.standard_normal((S, self.nz)), D])

    def search(
        self, kind: str, target: float, rng: np.random.Generator, t_end: float, scale: float
    ) -> list:
        """Candidate witnesses, best first (a point where f is NaN first of all)."""
        now = self.clock()
        t_mid = now + 0.5 * (t_end - now)
        val = lambda X: np.nan_to_num(self.value(kind, X), nan=-np.inf)  # noqa: E731
        pool, vals = self.sample(kind, rng, 0, scale), np.empty(0)
        bad: list[np.ndarray] = []
        while not vals.size or (self.clock() < t_mid and not vals[0] > target * (1 + 1e-6)):
            X = self.sample(kind, rng, 256, scale)
            v = self.value(kind, X)
            bad = bad or list(X[np.isnan(v)][:1])
            pool, vals = np.vstack([pool, X]), np.concatenate([vals, np.nan_to_num(v, nan=-np.inf)])
            top = np.argsort(-vals)[:8]
            pool, vals = pool[top], vals[top]
        for x0 in list(pool[:4]):  # local ascent, then pairs at decreasing separations
            x = _nelder_mead(lambda Y: self.value(kind, Y), x0, t_end, self.clock)
            Xs = np.repeat(x[None], 10 if kind != "M" else 1, 0)
            Xs[:, self.nz :] *= 10.0 ** -np.arange(len(Xs))[:, None]
            pool, vals = np.vstack([pool, Xs]), np.concatenate([vals, val(Xs)])
        ok = np.isfinite(pool).all(1) & (vals > target)
        return bad + list(pool[ok][np.argsort(-vals[ok])][:8])

    def confirm(self, kind: str, X: np.ndarray, declared: Num) -> dict[str, Any] | None:
        """Re-evaluate a witness at exact rational points (its decimal strings) in intervals."""
        c = self.cols[kind]
        Y = X[: self.nz].copy()
        Y[c] += X[self.nz :]
        pts, qts = [_rat(z) for z in X[: self.nz]], [_rat(y) for y in Y]
        n, blocks = self.n, self.blocks

        def named(P: list, i: int) -> dict[str, list[Any]]:
            return {k: [p[i] for p in P[j * n : (j + 1) * n]] for j, k in enumerate(blocks)}

        cx: dict[str, Any] = {
            "bound": kind,
            "label": CONSTANT_LABELS[kind],
            "declared": str(declared),
        }
        cx["points"] = {"x": named(pts, 1)} | ({"y": named(qts, 1)} if kind != "M" else {})
        try:
            f0 = evaluate_interval(self.expr, named(pts, 0))
            f1 = f0 if kind == "M" else evaluate_interval(self.expr, named(qts, 0))
        except Undefined as exc:
            return (
                cx | {"kind": "undefined", "reason": str(exc), "lower_bound": None}
                if exc.certain
                else None
            )
        d2 = sum(((q[0] - p[0]) ** 2 for p, q in zip(pts[c], qts[c], strict=True)), _Z)
        if kind == "M":
            lo = _norm_lo(f0)
        elif d2 == 0:
            return None
        else:
            with ivdps(40):
                lo = _norm_lo([b - a for a, b in zip(f0, f1, strict=True)]) / _up(_sqrt(d2))
        if _cmp(lo, declared) <= 0:  # type: ignore[operator]
            return None
        return cx | {
            "kind": "value" if kind == "M" else "ratio",
            "lower_bound": dec_floor(lo, 20),
            "exceeds": True,
        }


def _nelder_mead(
    fun: Any, x0: np.ndarray, deadline: float, clock: Callable[[], float], iters: int = 400
) -> np.ndarray:
    """Maximise ``fun`` (vectorised over rows; NaN counts as -inf) from ``x0`` until
    ``clock() > deadline``."""
    g = lambda X: -np.nan_to_num(fun(np.atleast_2d(X)), nan=-np.inf)  # noqa: E731
    S = np.vstack([x0, x0 + np.diag(np.where(x0 != 0, 0.1 * np.abs(x0), 0.05))])
    h = g(S)
    for _ in range(iters):
        if clock() > deadline or not np.isfinite(S).all():
            break
        o = np.argsort(h)
        S, h = S[o], h[o]
        c = S[:-1].mean(0)
        xr, xe, xc = 2 * c - S[-1], 3 * c - 2 * S[-1], 0.5 * (c + S[-1])
        hr, he, hc = g(np.vstack([xr, xe, xc]))
        if hr < h[0] and he < hr:
            S[-1], h[-1] = xe, he
        elif hr < h[-2] or hc < h[-1]:
            S[-1], h[-1] = (xr, hr) if hr < h[-2] else (xc, hc)
        else:
            S[1:] = 0.5 * (S[0] + S[1:])
            h[1:] = g(S[1:])
    return S[int(np.argmin(h))]


def search_violations(
    expr: Expression,
    agent: str,
    neighbors: Sequence[str],
    M: object = None,
    L1: object = None,
    L2: object = None,
    *,
    seed: int = 0,
    budget_s: float = 1.0,
    dimension: int | None = None,
    scale: float = 10.0,
    clock: Callable[[], float] = time.process_time,
) -> list[dict[str, Any]]:
    """Adversarially refute declared constants of (dynamics:bound), (dynamics:bound1/2).

    Random restarts (magnitudes 1e-3..1e3 around 0 and within ``scale``), then
    Nelder-Mead on ``|f|`` and on the difference ratios, then pairs at
    decreasing separations.  A candidate is reported only when, at the exact
    rational points of its decimal strings, :func:`evaluate_interval` proves
    ``|f|`` or the ratio strictly above the declared value (exact comparison),
    or proves f undefined (NaN) there.  Floats only propose; they never decide.

    Parameters
    ----------
    expr, agent, neighbors
        The dynamics f_agent, its agent and neighbours.
    M, L1, L2 : number, optional
        The declared constants (None: not checked).
    seed, budget_s : int, float
        Random seed; budget in CPU seconds of this process (respected; a busy machine does
        not shorten the search, docs/spec.md "Time budget").
    dimension : int, optional
        Must equal ``expr.dimension`` when given.
    scale : float
        The workspace scale.
    clock : callable, optional
        The clock the budget is read from (default :func:`time.process_time`); tests inject
        a deterministic one.

    Returns
    -------
    list of dict
        At most one counterexample per bound: ``bound``, ``label``, ``kind``
        ("value", "ratio" or "undefined"), ``points`` (decimal strings),
        ``lower_bound`` (a decimal <= the certified value of ``|f|`` or of the
        ratio) and ``declared``.

    Examples
    --------
    >>> from symabs.spec.expressions import parse_expression
    >>> ex = parse_expression("3*sat(x2 - x1, 10)", 2, {}, {"1", "2"})
    >>> sorted(c["bound"] for c in search_violations(ex, "1", ["2"], 10, 1, 1, budget_s=0.5))
    ['L1', 'L2', 'M']
    """
    t0 = clock()
    if dimension is not None and dimension != expr.dimension:
        raise ValueError(f"dimension {dimension} differs from the expression's {expr.dimension}")
    blocks = [agent] + [k for k in dict.fromkeys(neighbors) if k != agent]
    if expr.agents - set(blocks):
        raise ValueError(f"{expr.text!r} reads x{min(expr.agents - set(blocks))}, not a neighbour")
    declared = {k: _declared(v, k) for k, v in (("M", M), ("L1", L1), ("L2", L2)) if v is not None}
    kinds = [k for k in ("M", "L2", "L1") if k in declared and (k != "L1" or len(blocks) > 1)]
    rng, prob = np.random.default_rng(seed), _Problem(expr, blocks, expr.dimension, clock)
    found: list[dict[str, Any]] = []
    for i, kind in enumerate(kinds):
        end = t0 + budget_s * (i + 1) / len(kinds)
        now = clock()
        t_search = now + 0.75 * max(0.0, end - now)
        cands = prob.search(kind, float(_up(declared[kind])), rng, t_search, scale)
        for j, X in enumerate(cands):  # best first; the first confirmed one is reported
            cx = None if j and clock() > end else prob.confirm(kind, X, declared[kind])
            if cx is not None:
                found.append(cx)
                break
    return found
