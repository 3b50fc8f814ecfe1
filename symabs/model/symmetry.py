"""Symmetries of the dynamics: signed permutations of the coordinates under which a field is
equivariant, decided exactly from the expression tree (never by sampling).

A signed permutation ``Q`` of R^n, ``(Q x)_k = s_k x_{p_k}``, is orthogonal and maps the
integer lattice to itself.  A dynamics expression ``f`` is *Q-equivariant* when
``f(Q x_1, ..., Q x_A) = Q f(x_1, ..., x_A)`` for all positions.  For a translation-invariant
reference IVP (Definition 3.4, reference:trajectories) whose moving members are all
Q-equivariant, the exact solutions satisfy ``chi(Q X0) = Q chi(X0)`` (uniqueness of the
solution of the IVP: ``Q chi(t)`` solves the IVP from ``Q X0``), and with translation
invariance this holds about any point.  On a grid whose cell sides agree on the coordinates
``Q`` permutes, the offset pattern of a configuration maps to the pattern ``Q p``, so the
endpoint offset of ``p`` is ``Q^T`` that of ``Q p`` exactly, with the same proven margin
(``Q`` is an isometry and a float signed permutation is exact).  The engine integrates one
pattern per orbit (:class:`symabs.engine.pattern_table.PatternTable`).

The rule (:func:`equivariant`) gives each node a type under ``Q``: an *invariant* scalar
(``g(Q x) = g(x)``) or an *equivariant* vector (``g(Q x) = Q g(x)``), or fails:

* positions are equivariant; constant scalars invariant; a constant vector is equivariant
  iff ``Q v = v`` exactly (a scalar added to a vector is the constant vector ``c 1``);
* ``+ -`` of two equivariant vectors or two invariant scalars keep the type; an invariant
  scalar times (or divided into) an equivariant vector is equivariant;
* ``sat(v, r)`` with ``v`` equivariant and ``r`` invariant is equivariant
  (``|Q v| = |v|``); ``norm(v)`` of an equivariant vector and ``dot(u, v)`` of two are
  invariant;
* elementwise functions of an equivariant vector are equivariant when ``Q`` has no sign
  change, or when the function is odd (sin, tan, tanh, atan);
* every scalar function (min, max, sin, ``**`` ...) of invariant scalars is invariant;
* anything else -- a component ``x1[0]``, a vector literal ``[a, b]``, a power of a vector,
  a product with a non-invariant scalar -- fails (sound, not complete).

Examples
--------
>>> from symabs.spec.expressions import parse_expression
>>> ex = parse_expression("sat(x2 - x1, 10)", 2, {}, {"1", "2"})
>>> [equivariant(ex.root, q) for q in signed_permutations(2)].count(True)
8
>>> ex = parse_expression("x2 - x1 + [1, 0]", 2, {}, {"1", "2"})
>>> [str(q) for q in signed_permutations(2) if equivariant(ex.root, q)]
['(+x0, +x1)', '(+x0, -x1)']
"""

from __future__ import annotations

import functools
import itertools
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

import numpy as np

from ..spec.tree import Node, Op

__all__ = [
    "SignedPermutation",
    "signed_permutations",
    "equivariant",
    "symmetry_group",
    "MAX_DIMENSION",
    "UNDECIDED_OPS",
]

#: The operations whose equivariance is not decided (a tree using one on a non-constant
#: operand is never proved equivariant: the sound fallback, fewer symmetries, no wrong one).
UNDECIDED_OPS = frozenset({Op.COMP, Op.VEC})

#: Dimensions up to which every signed permutation is tried (2^n n! of them: 48 for n = 3);
#: above it only the identity: for n = 4 the 384 candidates and the closure check of the
#: accepted set (up to 147,456 compositions) cost about half a second per agent.  The engine
#: also drops a group whose representatives' keys would cost more than the integrations
#: saved (:func:`symabs.engine.offset_patterns.pattern_seconds`).
MAX_DIMENSION = 3
_ODD = frozenset({"sin", "tan", "tanh", "atan"})


@dataclass(frozen=True)
class SignedPermutation:
    """``(Q x)_k = signs[k] * x[perm[k]]``."""

    perm: tuple[int, ...]
    signs: tuple[int, ...]

    def __str__(self) -> str:
        return (
            "("
            + ", ".join(
                f"{'+' if s > 0 else '-'}x{p}" for p, s in zip(self.perm, self.signs, strict=True)
            )
            + ")"
        )

    @property
    def is_identity(self) -> bool:
        return self.perm == tuple(range(len(self.perm))) and all(s > 0 for s in self.signs)

    @property
    def flips(self) -> bool:
        return any(s < 0 for s in self.signs)

    def apply(self, x: Any) -> Any:
        """Q x on the last axis (exact for floats and integers)."""
        x = np.asarray(x)
        return x[..., list(self.perm)] * np.array(self.signs, dtype=x.dtype)

    def apply_transpose(self, y: Any) -> Any:
        """Q^T y = Q^{-1} y on the last axis."""
        y = np.asarray(y)
        out = np.empty_like(y)
        out[..., list(self.perm)] = y * np.array(self.signs, dtype=y.dtype)
        return out

    def compose(self, other: SignedPermutation) -> SignedPermutation:
        """``self o other``: x -> self(other(x))."""
        perm = tuple(other.perm[p] for p in self.perm)
        signs = tuple(s * other.signs[p] for s, p in zip(self.signs, self.perm, strict=True))
        return SignedPermutation(perm, signs)

    def fixes(self, v: Sequence[Fraction]) -> bool:
        """Q v == v exactly."""
        return all(
            s * v[p] == v[k] for k, (p, s) in enumerate(zip(self.perm, self.signs, strict=True))
        )


def signed_permutations(n: int) -> list[SignedPermutation]:
    """Every signed permutation of R^n (identity first), or only the identity when
    n > :data:`MAX_DIMENSION`."""
    return list(_signed_permutations(n))


@functools.lru_cache(maxsize=8)
def _signed_permutations(n: int) -> tuple[SignedPermutation, ...]:
    ident = SignedPermutation(tuple(range(n)), (1,) * n)
    if n > MAX_DIMENSION:
        return (ident,)
    out = [
        SignedPermutation(tuple(p), tuple(s))
        for p in itertools.permutations(range(n))
        for s in itertools.product((1, -1), repeat=n)
    ]
    out.remove(ident)
    return (ident, *out)


def _const_vector(node: Node, n: int) -> list[Fraction] | None:
    """Exact components of a constant node as a vector of R^n (a scalar broadcast)."""
    if node.shape == "s":
        if node.exact is not None and node.exact[0] == node.exact[1]:
            return [node.exact[0]] * n
        return None
    if node.op == Op.VEC:
        vals = []
        for e in node.args:
            if e.exact is None or e.exact[0] != e.exact[1]:
                return None
            vals.append(e.exact[0])
        return vals
    return None


_Memo = dict[int, str | None]


def _kind(node: Node, q: SignedPermutation, memo: _Memo | None = None) -> str | None:
    """ "inv" (invariant scalar), "eq" (equivariant vector) or None (not decided); each node
    once (``memo``: shared subtrees are not walked again)."""
    memo = {} if memo is None else memo
    key = id(node)
    if key not in memo:
        memo[key] = _kind_of(node, q, memo)
    return memo[key]


def _kind_of(node: Node, q: SignedPermutation, memo: _Memo) -> str | None:
    op, a = node.op, node.args
    n = len(q.perm)
    if node.const:
        if node.shape == "s":
            return "inv"
        v = _const_vector(node, n)
        return "eq" if v is not None and q.fixes(v) else None
    if op == Op.POS:
        return "eq"
    if op == Op.NEG:
        return _kind(a[0], q, memo)
    kids = [_kind(x, q, memo) if isinstance(x, Node) else None for x in a]
    if op in (Op.ADD, Op.SUB):
        ka, kb = kids
        if a[0].shape != a[1].shape:  # a constant scalar broadcast to a vector
            c = a[0] if a[0].shape == "s" else a[1]
            v = _const_vector(c, n)
            ok = v is not None and q.fixes(v)
            other = kb if c is a[0] else ka
            return "eq" if ok and other == "eq" else None
        return ka if ka == kb and ka is not None else None
    if op in (Op.MUL, Op.DIV):
        ka, kb = kids
        if node.shape == "s":
            return "inv" if ka == kb == "inv" else None
        scalar, vector = (ka, kb) if a[0].shape == "s" else (kb, ka)
        return "eq" if scalar == "inv" and vector == "eq" else None
    if op == Op.SAT:
        kv, kr = kids
        if kr != "inv":
            return None
        return kv if kv is not None else None
    if op in (Op.NORM, Op.DOT):
        return "inv" if all(k in ("inv", "eq") for k in kids) and kids[0] == kids[-1] else None
    if op == Op.F1:
        kx = kids[1]
        if a[1].shape == "s":
            return "inv" if kx == "inv" else None
        return "eq" if kx == "eq" and (not q.flips or a[0] in _ODD) else None
    if op == Op.POW:
        return "inv" if node.shape == "s" and kids[0] == "inv" else None
    if op in (Op.MIN, Op.MAX):
        return "inv" if kids == ["inv", "inv"] else None
    assert op in UNDECIDED_OPS, op
    return None


def equivariant(root: Node, q: SignedPermutation) -> bool:
    """True when ``f(Q x) = Q f(x)`` is proved for the expression ``root`` (always for the
    identity)."""
    return q.is_identity or (root.shape == "v" and _kind(root, q) == "eq")


def _is_group(qs: list[SignedPermutation]) -> bool:
    return _closed(tuple(qs))


@functools.lru_cache(maxsize=256)
def _closed(qs: tuple[SignedPermutation, ...]) -> bool:
    """The set ``qs`` is closed under composition (a finite set of signed permutations
    closed under composition is a group); remembered per set: the agents of a network
    accept the same few sets (a 1,000-agent ring composed 64,000 pairs, 0.2 s)."""
    have = set(qs)
    return all(a.compose(b) in have for a in qs for b in qs)


def symmetry_group(
    roots: Iterable[Node],
    n: int,
    h: Sequence[Fraction] | None = None,
    counts: Sequence[int] | None = None,
) -> list[SignedPermutation]:
    """The signed permutations (identity first) under which every expression of ``roots``
    is equivariant and, with a grid, which permute only coordinates of equal cell side
    ``h`` and equal cell count.  The accepted set is used only when it is a group (the
    engine takes one pattern per orbit); otherwise only the identity is returned.

    Examples
    --------
    >>> from symabs.spec.expressions import parse_expression
    >>> ex = parse_expression("sat(x2 - x1, 10)", 2, {}, {"1", "2"})
    >>> len(symmetry_group([ex.root], 2, (Fraction(1, 2), Fraction(1, 2)), (4, 4)))
    8
    >>> len(symmetry_group([ex.root], 2, (Fraction(1, 2), Fraction(1, 3)), (4, 6)))
    4
    """
    roots = list(roots)
    out = []
    for q in signed_permutations(n):
        if h is not None and any(h[p] != h[k] for k, p in enumerate(q.perm)):
            continue
        if counts is not None and any(counts[p] != counts[k] for k, p in enumerate(q.perm)):
            continue
        if all(equivariant(r, q) for r in roots):
            out.append(q)
    return out if _is_group(out) else out[:1]
