"""Outward-rounded interval arithmetic on numpy arrays: the operations, the libm
functions and the norms that :mod:`symabs.rigorous.enclosures` builds its enclosures of
dynamics expressions from (the defect bound of Definition 3.4 in :mod:`symabs.rigorous.integrate`).

Intervals are pairs ``(lo, hi)`` of float arrays of one broadcast shape, enclosing
every real ``x`` with ``lo <= x <= hi``.

Premises
--------
* IEEE 754 binary64, round to nearest: ``+ - * /`` and ``sqrt`` are correctly
  rounded, so the exact result ``x`` lies within half an ulp of the computed ``r``.
  :func:`outward` follows every such operation and moves the ends out by ``e = |r|
  2**-52 + 2**-1022``: ``e`` is at least one ulp (``|r| 2**-52`` is an exact
  power-of-two scaling), rounding ``r - e`` moves it back by at most half an ulp,
  so the end stays beyond ``x``; ``2**-1022`` covers underflow.  (As sound as
  ``np.nextafter`` and about five times faster in numpy.)
* libm (premise L): numpy's ``sin cos tan exp log tanh arctan power`` return, for
  finite arguments and results, values within relative ``2**-42`` (about 2000 ulps)
  plus absolute ``2**-1023`` of the exact ones; their results are widened by
  :data:`LIBM_REL` ``= 2**-40`` relative plus :data:`LIBM_ABS` ``= 2**-1022``
  (glibc documents a few ulps).  Monotone functions are evaluated at the ends,
  sin/cos add the extrema the interval may contain, tan refuses poles.
* NaN or infinity is never a bound: such an end means "no bound" and callers turn
  it into an infinite margin.
"""

from __future__ import annotations

import functools
import math
from fractions import Fraction
from typing import Any

import numpy as np

__all__ = [
    "LIBM_REL",
    "LIBM_ABS",
    "Pair",
    "outward",
    "round_up",
    "enclose_fraction",
    "iadd",
    "isub",
    "ineg",
    "imul",
    "idiv",
    "iabs",
    "isqr",
    "isqrt",
    "norm_upper",
]

LIBM_REL = 2.0**-40
LIBM_ABS = 2.0**-1022
_INF = np.inf
_C, _ETA = 2.0**-52, 2.0**-1022  # a normal eta: subnormal operands are slow
_HALF_PI_HI = math.nextafter(math.pi / 2, math.inf)  # > pi/2

Pair = tuple[Any, Any]


# --------------------------------------------------------------------------- basics
def outward(lo: Any, hi: Any) -> Pair:
    """Widen ``[lo, hi]`` by ``|end| 2**-52 + 2**-1022`` on each side (one to two ulps):
    sound after one correctly rounded operation (module doc).  Infinite ends stay
    infinite or become NaN.

    Examples
    --------
    >>> lo, hi = outward(np.array([1.0]), np.array([1.0]))
    >>> bool(lo[0] < 1.0 < hi[0]), float(hi[0] - 1.0) == 2.0**-52
    (True, True)
    """
    return _widen(lo, -1.0), _widen(hi, 1.0)


def _widen(x: Any, sign: float) -> Any:
    if np.ndim(x) == 0:
        return x + sign * (np.abs(x) * _C + _ETA)
    e = np.abs(x)
    e *= _C
    e += _ETA
    if sign < 0:
        return np.subtract(x, e, out=e)
    return np.add(x, e, out=e)


def round_up(x: Any) -> Any:
    """An upper bound of the exact value of a correctly rounded result ``x``.

    Examples
    --------
    >>> float(round_up(np.float64(1.0))) > 1.0
    True
    """
    return _widen(x, 1.0)


def enclose_fraction(q: Fraction | int | float) -> tuple[float, float]:
    """The tightest float interval containing the rational ``q``.

    Examples
    --------
    >>> lo, hi = enclose_fraction(Fraction(1, 10))
    >>> Fraction(lo) < Fraction(1, 10) < Fraction(hi), enclose_fraction(Fraction(1, 2))
    (True, (0.5, 0.5))
    """
    if type(q) is Fraction:  # the same few constants (steps, cell widths) recur: cached
        return _enclose_exact(q)
    return _enclose_exact.__wrapped__(Fraction(q))


@functools.lru_cache(maxsize=4096)
def _enclose_exact(q: Fraction) -> tuple[float, float]:
    f = float(q)  # correctly rounded
    lo = f if Fraction(f) <= q else math.nextafter(f, -math.inf)
    return lo, f if Fraction(f) >= q else math.nextafter(f, math.inf)


def iadd(a: Pair, b: Pair) -> Pair:
    """``a + b`` rounded outward.

    Examples
    --------
    >>> lo, hi = iadd((np.array(0.1), np.array(0.1)), (np.array(0.2), np.array(0.2)))
    >>> bool(lo < 0.30000000000000004 <= hi)
    True
    """
    return outward(a[0] + b[0], a[1] + b[1])


def isub(a: Pair, b: Pair) -> Pair:
    """``a - b`` rounded outward.

    Examples
    --------
    >>> bool(isub((np.array(1.0),) * 2, (np.array(0.5), np.array(2.0)))[0] < -1.0)
    True
    """
    return outward(a[0] - b[1], a[1] - b[0])


def ineg(a: Pair) -> Pair:
    """``-a`` (exact)."""
    return -a[1], -a[0]


def imul(a: Pair, b: Pair) -> Pair:
    """``a * b`` rounded outward (NaN if some endpoint product is ``0 * inf``).

    Examples
    --------
    >>> imul((np.array(-1.0), np.array(2.0)), (np.array(3.0), np.array(4.0)))[1] >= 8.0
    np.True_
    """
    p1, p2, p3, p4 = a[0] * b[0], a[0] * b[1], a[1] * b[0], a[1] * b[1]
    lo = np.minimum(np.minimum(p1, p2), np.minimum(p3, p4))
    hi = np.maximum(np.maximum(p1, p2), np.maximum(p3, p4))
    return outward(lo, hi)


def idiv(a: Pair, b: Pair) -> Pair:
    """``a / b`` rounded outward; ``[-inf, inf]`` where ``b`` may be 0.

    Examples
    --------
    >>> idiv((np.array(1.0), np.array(1.0)), (np.array(-1.0), np.array(1.0)))
    (array(-inf), array(inf))
    """
    with np.errstate(divide="ignore", invalid="ignore"):
        q1, q2, q3, q4 = a[0] / b[0], a[0] / b[1], a[1] / b[0], a[1] / b[1]
    lo = np.minimum(np.minimum(q1, q2), np.minimum(q3, q4))
    hi = np.maximum(np.maximum(q1, q2), np.maximum(q3, q4))
    lo, hi = outward(lo, hi)
    zero = (b[0] <= 0) & (b[1] >= 0)
    return np.where(zero, -_INF, lo), np.where(zero, _INF, hi)


def iabs(a: Pair) -> Pair:
    """``|a|`` (exact)."""
    lo = np.where(a[0] >= 0, a[0], np.where(a[1] <= 0, -a[1], 0.0))
    hi = np.maximum(np.abs(a[0]), np.abs(a[1]))
    return np.where(np.isnan(a[0] + a[1]), np.nan, lo), hi


def isqr(a: Pair) -> Pair:
    """``a**2`` rounded outward, with a nonnegative lower end."""
    m = iabs(a)
    lo, hi = outward(m[0] * m[0], m[1] * m[1])
    return np.maximum(lo, 0.0), hi


def isqrt(a: Pair) -> Pair:
    """``sqrt(a)`` rounded outward; NaN where ``a`` may be negative (outside the domain)."""
    bad = a[0] < 0
    with np.errstate(invalid="ignore"):
        lo, hi = outward(np.sqrt(np.where(bad, 0.0, a[0])), np.sqrt(a[1]))
    lo = np.maximum(lo, 0.0)
    return np.where(bad, np.nan, lo), np.where(bad, np.nan, hi)


def _clip(a: Pair, lo: float, hi: float) -> Pair:
    """Intersect with ``[lo, hi]`` when the exact values are known to lie there (NaN kept)."""
    return np.maximum(a[0], lo), np.minimum(a[1], hi)


def _libm(lo: Any, hi: Any) -> Pair:
    """Widen libm results by premise L (module doc)."""
    with np.errstate(invalid="ignore", over="ignore"):
        lo = lo - (np.abs(lo) * LIBM_REL + LIBM_ABS)
        hi = hi + (np.abs(hi) * LIBM_REL + LIBM_ABS)
    return outward(lo, hi)


def _sum_up(x: Any, axis: int) -> Any:
    """Upper bound of the sum of nonnegative ``x`` along ``axis`` (rounded up after each add)."""
    x = np.moveaxis(x, axis, 0)
    acc = x[0]
    for k in range(1, x.shape[0]):
        acc = round_up(acc + x[k])
    return acc


def norm_upper(lo: Any, hi: Any) -> Any:
    """Upper bound of the Euclidean norm over the last axis of every vector in the box.

    Examples
    --------
    >>> float(norm_upper(np.array([3.0, -4.0]), np.array([3.0, 4.0]))) >= 5.0
    True
    """
    m = np.maximum(np.abs(lo), np.abs(hi))
    sq = round_up(m * m)
    return round_up(np.sqrt(_sum_up(sq, -1)))


def _isum(a: Pair, axis: int = -1) -> Pair:
    """Sum over ``axis`` (-1 or -2, kept with length 1), rounded outward after each add."""

    def part(k: int) -> tuple:
        return (Ellipsis, slice(k, k + 1)) + (slice(None),) * (-1 - axis)

    lo, hi = a[0][part(0)], a[1][part(0)]
    for k in range(1, np.shape(a[0])[axis]):
        lo, hi = outward(lo + a[0][part(k)], hi + a[1][part(k)])
    return lo, hi


# --------------------------------------------------------------------------- functions
def _periodic_hits(lo: Any, hi: Any, phase: float, period: float) -> Any:
    """Conservatively: may [lo, hi] contain phase + k * period for an integer k?"""
    with np.errstate(invalid="ignore", over="ignore"):
        qa = (lo - phase) / period
        qb = (hi - phase) / period
        slack = 1e-9 + 1e-12 * np.maximum(np.abs(qa), np.abs(qb))
        hit = np.floor(qb + slack) >= np.ceil(qa - slack)
    return hit | ~np.isfinite(qa) | ~np.isfinite(qb)


def _isin(a: Pair, cos: bool = False) -> Pair:
    f = np.cos if cos else np.sin
    lo, hi = _libm(np.minimum(f(a[0]), f(a[1])), np.maximum(f(a[0]), f(a[1])))
    top = _periodic_hits(a[0], a[1], 0.0 if cos else math.pi / 2, 2 * math.pi)
    bot = _periodic_hits(a[0], a[1], math.pi if cos else -math.pi / 2, 2 * math.pi)
    hi = np.where(top, 1.0, np.minimum(hi, 1.0))
    lo = np.where(bot, -1.0, np.maximum(lo, -1.0))
    nan = np.isnan(a[0] + a[1]) | np.isinf(a[0]) | np.isinf(a[1])
    return np.where(nan, np.nan, lo), np.where(nan, np.nan, hi)


def _itan(a: Pair) -> Pair:
    with np.errstate(invalid="ignore"):
        lo, hi = _libm(np.tan(a[0]), np.tan(a[1]))
    pole = _periodic_hits(a[0], a[1], math.pi / 2, math.pi)
    return np.where(pole, np.nan, lo), np.where(pole, np.nan, hi)


def _imono(f: Any, a: Pair, lo_clip: float = -_INF, hi_clip: float = _INF) -> Pair:
    """A nondecreasing libm function on an interval."""
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        lo, hi = _libm(f(a[0]), f(a[1]))
    return np.maximum(lo, lo_clip), np.minimum(hi, hi_clip)


def _ilog(a: Pair) -> Pair:
    bad = a[0] <= 0
    lo, hi = _imono(np.log, (np.where(bad, 1.0, a[0]), a[1]))
    return np.where(bad, np.nan, lo), np.where(bad, np.nan, hi)


def _ipow_int(a: Pair, k: int) -> Pair:
    """``a**k`` for an integer k (libm power on monotone pieces)."""
    if k == 0:
        return np.ones_like(a[0]), np.ones_like(a[1])
    if k < 0:
        p = _ipow_int(a, -k)
        return idiv((np.float64(1.0), np.float64(1.0)), p)
    base = iabs(a) if k % 2 == 0 else a
    with np.errstate(over="ignore", invalid="ignore"):
        return _libm(np.power(base[0], float(k)), np.power(base[1], float(k)))


def _ipow(a: Pair, b: Pair) -> Pair:
    """``a**b``: integer thin exponents on all of R, otherwise bases >= 0 only."""
    blo, bhi = float(np.min(b[0])), float(np.max(b[1]))
    if blo == bhi and blo.is_integer() and abs(blo) < 2**31:
        return _ipow_int(a, int(blo))
    bad = (a[0] < 0) | ((a[0] <= 0) & (blo <= 0))
    x0 = np.where(bad, 1.0, a[0])
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        c = [np.power(x, e) for x in (x0, a[1]) for e in (blo, bhi)]
    lo, hi = _libm(np.minimum.reduce(c), np.maximum.reduce(c))
    lo = np.maximum(lo, 0.0)
    return np.where(bad, np.nan, lo), np.where(bad, np.nan, hi)
