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

import time
from collections.abc import Callable
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

from mpmath import iv

from ..core.exact import frac_of_mpf, iv_frac, ivdps
from ..core.status import Status

__all__ = ["SignResult", "prove_nonpositive"]


@dataclass(frozen=True)
class SignResult:
    """Outcome of :func:`prove_nonpositive`.

    ``upper`` is a proved upper bound of max D when proved (the best found so far when the
    budget ran out); ``witness`` a point with D > 0 when refuted; ``reason`` says why the
    answer is unknown (budget exhausted, NaN)."""

    status: Status
    upper: Fraction | None
    witness: Fraction | None
    witness_value: tuple[Fraction, Fraction] | None
    boxes: int
    max_boxes: int = 0
    reason: str = ""


def prove_nonpositive(
    D: Callable[[Any], Any],
    dD: Callable[[Any], Any] | None,
    lo: Fraction,
    hi: Fraction,
    *,
    exact_at: Callable[[Fraction], int | None] | None = None,
    max_boxes: int = 4000,
    dps: int = 30,
    budget_s: float | None = None,
    clock: Callable[[], float] = time.process_time,
) -> SignResult:
    """Prove ``D(t) <= 0`` on ``[lo, hi]`` or find ``t`` with ``D(t) > 0``.

    ``D`` and ``dD`` take an mpmath interval and return an enclosure;
    ``exact_at(t)`` may return the exact sign of D at a rational point (or None).  The search
    stops with ``unknown`` after ``max_boxes`` subintervals or ``budget_s`` seconds of
    ``clock`` (default :func:`time.process_time`, CPU seconds; tests inject a deterministic
    one); an enclosure containing NaN never discharges a subinterval.
    """
    with ivdps(dps):
        stack = [(Fraction(lo), Fraction(hi))]
        boxes = 0
        upper = None
        start = clock()

        def unknown(reason: str) -> SignResult:
            return SignResult(Status.UNKNOWN, upper, None, None, boxes, max_boxes, reason)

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
                return unknown(f"more than {max_boxes} subintervals")
            if budget_s is not None and clock() - start > budget_s:
                return unknown(f"time budget of {budget_s} s")
            box = iv.mpf([iv_frac(a).a, iv_frac(b).b])
            E = D(box)
            if _nan(E):
                return unknown("NaN in an enclosure")
            if E.b <= 0:
                u = frac_of_mpf(E.b)
                upper = u if upper is None else max(upper, u)
                continue
            for p in (a, (a + b) / 2, b):
                Ep = D(iv_frac(p))
                if not _nan(Ep) and Ep.a > 0:
                    return SignResult(
                        Status.REFUTED,
                        None,
                        p,
                        (frac_of_mpf(Ep.a), frac_of_mpf(Ep.b)),
                        boxes,
                        max_boxes,
                    )
            if dD is not None:
                dE = dD(box)
                end = None if _nan(dE) else a if dE.b <= 0 else (b if dE.a >= 0 else None)
                if end is not None:
                    ub = point_ub(end)
                    if ub is not None:
                        upper = ub if upper is None else max(upper, ub)
                        continue
            m = (a + b) / 2
            stack.append((m, b))
            stack.append((a, m))
        return SignResult(Status.PROVED, upper, None, None, boxes, max_boxes)


def _nan(e) -> bool:
    """True when an mpmath interval has a NaN endpoint (inf endpoints decide nothing either)."""
    import math

    return not (math.isfinite(float(e.a)) and math.isfinite(float(e.b)))
