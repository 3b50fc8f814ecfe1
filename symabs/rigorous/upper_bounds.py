"""Exact upper-bound arithmetic for the bound-and-Lipschitz calculus (:mod:`symabs.rigorous.calculus`):
upper bounds as :class:`~fractions.Fraction` or :class:`~symabs.core.exact.Surd` (``a + b sqrt(n)``),
added, multiplied, compared and square-rooted exactly, other square roots bounded from above
by integer ``isqrt`` (never floats), and a size guard: a bound of more than ``2**4096`` is
no bound (None), a rational of more than 2048 bits is rounded *up* to 1024 significant bits.

None means "no bound" throughout, and an exact 0 absorbs it in a product (0 * None = 0).

Examples
--------
The Lipschitz constant of an average of two neighbours, ``sqrt((1/2)^2 + (1/2)^2)``
(Cauchy-Schwarz, as :func:`symabs.rigorous.calculus.certify_bounds` takes ``L1``), stays exact, and
its rational upper bound lies above ``sqrt(2)/2 = 0.70710678...``:

>>> from fractions import Fraction
>>> L1 = _hyp([Fraction(1, 2), Fraction(1, 2)])
>>> L1
0 + 1/2*sqrt(2)
>>> 0.7071067811 < float(_up(L1)) < 0.7071067812, _mul(0, None)
(True, Fraction(0, 1))
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from fractions import Fraction

from mpmath import iv

from ..core.exact import Surd, frac_of_mpf, iv_frac, ivdps

__all__ = ["Num"]

Num = Fraction | Surd
_Mat = tuple[tuple[Fraction, ...], ...]
_Z, _K, _MAX_BITS = Fraction(0), 64, 4096
_PRIMES = [p for p in range(2, 200) if all(p % q for q in range(2, int(p**0.5) + 1))]


def _bits(q: Fraction) -> int:
    return max(q.numerator.bit_length(), q.denominator.bit_length())


def _up(x: Num, lower: bool = False) -> Fraction:
    """A rational upper (or lower) bound of ``x``; ``x`` itself when rational."""
    if isinstance(x, Fraction) or x.b == 0:
        return Fraction(x) if isinstance(x, Fraction) else x.a
    r = math.isqrt(x.n << (2 * _K))  # r/2^K <= sqrt(n) < (r+1)/2^K
    return x.a + x.b * Fraction(r + ((x.b > 0) != lower), 1 << _K)


def _clean(x: Num | int | None) -> Num | None:
    """Normalise; round huge upper bounds up (None beyond the size guard)."""
    if isinstance(x, Surd):
        if x.b != 0 and max(_bits(x.a), _bits(x.b), x.n.bit_length()) <= 2048:
            return x
        x = _up(x)
    if x is None or abs(x) >= 2**_MAX_BITS:
        return None
    x = Fraction(x)
    if _bits(x) > 2048:  # round up to 1024 significant bits
        s = Fraction(2) ** (x.numerator.bit_length() - x.denominator.bit_length() - 1024)
        x = -((-x) // s) * s
    return x


def _add(a: Num | None, b: Num | None) -> Num | None:
    if a is None or b is None:
        return None
    try:
        return _clean(a + b)
    except (ValueError, TypeError):  # two different square roots
        return _clean(_up(a) + _up(b))


def _mul(a: Num | int | None, b: Num | None) -> Num | None:
    """Product of upper bounds; an exact 0 absorbs an unknown (0 * None = 0)."""
    if (a is not None and a == 0) or (b is not None and b == 0):
        return _Z
    if a is None or b is None:
        return None
    if isinstance(a, Surd) and isinstance(b, Surd) and a.a == 0 == b.a and a.n != b.n:
        return _mul(a.b * b.b, _sqrt(a.n * b.n))  # sqrt(m) sqrt(n) = sqrt(mn)
    try:
        return _clean(a * b)
    except (ValueError, TypeError):
        return _clean(_up(Fraction(a) if isinstance(a, int) else a) * _up(b))


def _cmp(a: Num, b: Num) -> int | None:
    """The exact sign of ``a - b``; None for two different square roots."""
    try:
        d = a - b
    except (ValueError, TypeError):
        return None
    return d.sign() if isinstance(d, Surd) else (d > 0) - (d < 0)


def _max(a: Num | None, b: Num | None) -> Num | None:
    if a is None or b is None:
        return None
    c = _cmp(a, b)
    return max(_up(a), _up(b)) if c is None else (a if c >= 0 else b)


def _min(a: Num | None, b: Num | None) -> Num | None:
    """The smaller of two upper bounds (None means no bound)."""
    if a is None or b is None:
        return b if a is None else a
    c = _cmp(a, b)
    return b if (c if c is not None else 2 * (_up(a) > _up(b)) - 1) > 0 else a


def _sqrt(q: Fraction | int) -> Num:
    """``sqrt(q)`` exactly as ``b*sqrt(m)``, or a rational upper bound when ``m`` is large."""
    q = Fraction(q)
    p, d = q.numerator, q.denominator
    m, k = p * d, 1
    if math.isqrt(m) ** 2 == m:
        return Fraction(math.isqrt(m), d)
    for f in _PRIMES:
        while m % (f * f) == 0:
            m, k = m // (f * f), k * f
    if m.bit_length() > 256:
        return Fraction(math.isqrt(p * d << (2 * _K)) + 1, d << _K)
    return Surd(Fraction(0), Fraction(k, d), m)


def _hyp(vals: Sequence[Num | None]) -> Num | None:
    """An exact upper bound of ``sqrt(sum v^2)`` for upper bounds ``v >= 0``."""
    known = [v for v in vals if v is not None]
    if len(known) != len(vals):
        return None
    sq = [v.b * v.b * v.n if isinstance(v, Surd) and v.a == 0 else _up(v) ** 2 for v in known]
    s = sum(sq, _Z)
    return None if _bits(s) > 2 * _MAX_BITS else _clean(_sqrt(s))


def _pow(x: Num | None, p: int) -> Num | None:
    if x is None or _bits(_up(x)) * p > 2 * _MAX_BITS:
        return None
    out: Num | None = Fraction(1)
    for _ in range(p):
        out = _mul(out, x)
    return out


def _exp_up(b: Num | None) -> Fraction | None:
    """A rational upper bound of ``e^b``."""
    if b is None or _up(b) > 10000:
        return None
    with ivdps(30):
        return frac_of_mpf(iv.exp(iv_frac(_up(b))).b)


def _opnorm(A: _Mat) -> Num | None:
    """Exact upper bound of the operator norm: ``sqrt(q)`` if ``A^T A = q I``, else Frobenius."""
    n = len(A[0])
    G = [[sum(r[i] * r[j] for r in A) for j in range(n)] for i in range(n)]
    if len(A) > 1 and all(G[i][j] == G[0][0] * (i == j) for i in range(n) for j in range(n)):
        return _clean(_sqrt(G[0][0]))
    return _hyp([x for r in A for x in r])
