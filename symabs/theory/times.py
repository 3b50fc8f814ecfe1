"""Certified enclosures of t* (time:tstar) and t_bar (time:tbar).

Both are the positive root of ``g(t) = exp(L2 t) - a t - 1`` with
``a = L2 + c L2^2 / (L1 sqrt(N_max))`` (c = 1 for t*, c = cbar for t_bar).
g is convex, g(0) = 0 and g'(0) = L2 - a < 0, so g has exactly one positive
root and is negative before it: two points ``0 < lo < hi`` with ``g(lo) < 0 <
g(hi)``, each sign proved with mpmath interval arithmetic (directed
rounding), enclose it.  The candidate comes from the Lambert-W closed form
``t = (u - 1)/a`` with ``u = -(a/L2) W_{-1}(-(L2/a) exp(-L2/a))``.

Examples
--------
>>> from fractions import Fraction as F
>>> r = t_star(F(1), F(1), 1)
>>> r.lo < 1.25643120862616967 < r.hi, float(r.hi - r.lo) <= 1e-15
(True, True)
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction
from typing import Any

import mpmath
from mpmath import iv, mp

from ..core.errors import HypothesisViolation
from ..core.exact import dec_ceil, dec_floor, frac_of_mpf, iv_frac, ivdps

__all__ = [
    "Enclosure",
    "t_star",
    "t_bar",
    "g_function",
    "g_sign",
]


@dataclass(frozen=True)
class Enclosure:
    """A certified enclosure ``lo < value < hi`` of a root.

    ``lo`` and ``hi`` are exact binary rationals (as :class:`Fraction`), the
    signs ``g(lo) < 0 < g(hi)`` having been proved in interval arithmetic.
    """

    name: str
    label: str
    lo: Fraction
    hi: Fraction
    lambert_w: float
    method: str = "interval"

    @property
    def width(self) -> Fraction:
        return self.hi - self.lo

    def to_json(self, digits: int = 20) -> list[str]:
        return [dec_floor(self.lo, digits), dec_ceil(self.hi, digits)]

    def __float__(self) -> float:
        return float((self.lo + self.hi) / 2)


def _a(L1: Fraction, L2: Fraction, nmax: int, c: Fraction):
    return iv_frac(L2) + iv_frac(c) * iv_frac(L2) ** 2 / (iv_frac(L1) * iv.sqrt(iv.mpf(nmax)))


def g_function(t: Fraction, L1: Fraction, L2: Fraction, nmax: int, c: Fraction, dps: int = 30):
    """Interval enclosure of g(t) = exp(L2 t) - a t - 1 at a rational t."""
    with ivdps(dps):
        ti = iv_frac(t)
        return iv.exp(iv_frac(L2) * ti) - _a(L1, L2, nmax, c) * ti - 1


def g_sign(
    t: Fraction, L1: Fraction, L2: Fraction, nmax: int, c: Fraction, max_dps: int = 400
) -> tuple[int | None, Any]:
    """The sign of g(t), proved by interval arithmetic at increasing precision.

    Returns ``(sign, enclosure)`` with sign -1, +1, or None when undecided even
    at ``max_dps`` digits (g(t) = 0 exactly can only be undecided).
    """
    dps = 30
    enc = None
    while dps <= max_dps:
        enc = g_function(t, L1, L2, nmax, c, dps)
        if enc.b < 0:
            return -1, enc
        if enc.a > 0:
            return 1, enc
        dps *= 2
    return None, enc


def _lambert(L1: Fraction, L2: Fraction, nmax: int, c: Fraction, dps: int) -> mpmath.mpf:
    with mp.workdps(dps + 10):
        L2m = mp.mpf(L2.numerator) / L2.denominator
        L1m = mp.mpf(L1.numerator) / L1.denominator
        cm = mp.mpf(c.numerator) / c.denominator
        a = L2m + cm * L2m**2 / (L1m * mp.sqrt(nmax))
        z = -(L2m / a) * mp.exp(-L2m / a)
        u = -(a / L2m) * mp.lambertw(z, -1).real
        return (u - 1) / a


def _root(
    name: str, label: str, L1: Fraction, L2: Fraction, nmax: int, c: Fraction, width: float
) -> Enclosure:
    L1, L2, c = Fraction(L1), Fraction(L2), Fraction(c)
    if nmax < 1:
        raise HypothesisViolation(
            f"({label}) needs N_max >= 1 (Nmax); got N_max={nmax}", label=label
        )
    if not (L1 > 0 and L2 > 0):
        raise HypothesisViolation(
            f"({label}) needs L1 > 0 and L2 > 0 (dynamics:bound1, dynamics:bound2); got "
            f"L1={L1}, L2={L2}",
            label=label,
            field="bounds.L1" if not L1 > 0 else "bounds.L2",
        )
    digits = max(20, int(-mpmath.log10(width)) + 15) + _cancellation_digits(L1, L2, nmax, c)
    t0 = _lambert(L1, L2, nmax, c, digits)
    with mp.workdps(digits + 10):
        lw = float(t0)
        delta = mp.mpf(width) / 4
        for _ in range(60):
            lo = frac_of_mpf(mp.mpf(t0 - delta))
            hi = frac_of_mpf(mp.mpf(t0 + delta))
            if lo <= 0:
                lo = frac_of_mpf(mp.mpf(t0) / 2)
            s_lo, _ = g_sign(lo, L1, L2, nmax, c, max_dps=4 * digits)
            s_hi, _ = g_sign(hi, L1, L2, nmax, c, max_dps=4 * digits)
            if s_lo == -1 and s_hi == 1 and hi - lo <= Fraction(width):
                return Enclosure(name, label, lo, hi, lw)
            # candidate not good enough: refine by interval bisection between safe points
            delta = delta / 2
            digits += 10
            mp.dps = digits + 10
            t0 = _lambert(L1, L2, nmax, c, digits)
    from ..spec.model import (
        budget_refusal,  # pragma: no cover - not reached for numbers in the limits
    )

    raise budget_refusal(  # pragma: no cover
        "bounds.L2",
        f"L1 = {float(L1):.3g}, L2 = {float(L2):.3g}, N_max = {nmax}",
        f"certifying {name} ({label}) by interval arithmetic",
        digits + 10,
        digits,
        "digits",
        hint="the constants are too far apart",
    )


def _cancellation_digits(L1: Fraction, L2: Fraction, nmax: int, c: Fraction) -> int:
    """Extra digits for the Lambert-W candidate near the branch point: with q = c L2 /
    (L1 sqrt(N_max)), the argument -(L2/a) exp(-L2/a) is within about q^2 of -1/e, so about
    2 log10(1/q) digits cancel (L2 = 1e-300 next to L1 = 1 needs some 600 more)."""
    with mp.workdps(30):
        q = (
            (mp.mpf(c.numerator) / c.denominator)
            * (mp.mpf(L2.numerator) / L2.denominator)
            / ((mp.mpf(L1.numerator) / L1.denominator) * mp.sqrt(nmax))
        )
        r = q / (1 + q)
        return int(-2 * mp.log10(r)) + 10 if r < mp.mpf("1e-5") else 0


def t_star(L1: Fraction, L2: Fraction, nmax: int, width: float = 1e-15) -> Enclosure:
    """Certified enclosure of t* (time:tstar), the positive root of
    exp(L2 t) - (L2 + L2^2/(L1 sqrt(N_max))) t - 1."""
    return _root("t_star", "time:tstar", L1, L2, nmax, Fraction(1), width)


def t_bar(L1: Fraction, L2: Fraction, nmax: int, cbar: Fraction, width: float = 1e-15) -> Enclosure:
    """Certified enclosure of t_bar (time:tbar) for ``0 < cbar < 1``."""
    if not 0 < Fraction(cbar) < 1:
        raise HypothesisViolation(
            f"(time:tbar) requires cbar in (0, 1); got cbar={cbar}",
            label="time:tbar",
            field="design.cbar",
        )
    return _root("t_bar", "time:tbar", L1, L2, nmax, Fraction(cbar), width)
