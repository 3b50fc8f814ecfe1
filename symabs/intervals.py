"""Certified sign checks of a function of one variable by interval branch-and-bound.

:func:`prove_nonpositive` decides ``D(t) <= 0 for all t in [lo, hi]`` from
interval enclosures of D and of its derivative D' (mpmath.iv, directed
rounding).  A subinterval is discharged when the enclosure of D is <= 0, or
when D is monotone on it (enclosure of D' of one sign) and D is <= 0 at the
end where it is largest -- so a function that touches 0 at a point whose
value is known exactly (``exact_at``) is still provable.  A point where the
enclosure of D is > 0 refutes the claim.  Otherwise the answer is unknown.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from fractions import Fraction

from mpmath import iv

from .roots import frac_of_mpf, iv_frac, ivdps

__all__ = ["SignResult", "prove_nonpositive"]


@dataclass(frozen=True)
class SignResult:
    status: str  # "proved" | "refuted" | "unknown"
    upper: Fraction | None  # a proved upper bound of max D (when proved)
    witness: Fraction | None  # a point with D > 0 (when refuted)
    witness_value: tuple[Fraction, Fraction] | None
    boxes: int


def prove_nonpositive(
    D: Callable[[object], object],
    dD: Callable[[object], object] | None,
    lo: Fraction,
    hi: Fraction,
    *,
    exact_at: Callable[[Fraction], int | None] | None = None,
    max_boxes: int = 4000,
    dps: int = 30,
) -> SignResult:
    """Prove ``D(t) <= 0`` on ``[lo, hi]`` or find ``t`` with ``D(t) > 0``.

    ``D`` and ``dD`` take an mpmath interval and return an enclosure;
    ``exact_at(t)`` may return the exact sign of D at a rational point (or None).
    """
    with ivdps(dps):
        stack = [(Fraction(lo), Fraction(hi))]
        boxes = 0
        upper = None

        def point_ub(t: Fraction) -> Fraction | None:
            """An upper bound of D(t) when it is <= 0, else None."""
            if exact_at is not None:
                s = exact_at(t)
                if s is not None:
                    return Fraction(0) if s <= 0 else None
            e = D(iv_frac(t)).b
            return frac_of_mpf(e) if e <= 0 else None

        while stack:
            a, b = stack.pop()
            boxes += 1
            if boxes > max_boxes:
                return SignResult("unknown", None, None, None, boxes)
            box = iv.mpf([iv_frac(a).a, iv_frac(b).b])
            E = D(box)
            if E.b <= 0:
                u = frac_of_mpf(E.b)
                upper = u if upper is None else max(upper, u)
                continue
            for p in (a, (a + b) / 2, b):
                Ep = D(iv_frac(p))
                if Ep.a > 0:
                    return SignResult(
                        "refuted", None, p, (frac_of_mpf(Ep.a), frac_of_mpf(Ep.b)), boxes
                    )
            if dD is not None:
                dE = dD(box)
                end = a if dE.b <= 0 else (b if dE.a >= 0 else None)
                if end is not None:
                    u = point_ub(end)
                    if u is not None:
                        upper = u if upper is None else max(upper, u)
                        continue
            m = (a + b) / 2
            stack.append((m, b))
            stack.append((a, m))
        return SignResult("proved", upper, None, None, boxes)
