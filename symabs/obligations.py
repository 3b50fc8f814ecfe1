"""Obligations: one checked claim each, three-valued (Definition 3.14, Theorems 5.1/5.5).

``proved`` / ``refuted`` (with a counterexample) / ``unknown``; the falsifier adds ``passed``
(it can only refute).
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction
from typing import Any

from .exact import Surd, fraction_str
from .roots import dec_ceil, dec_floor, frac_of_mpf

__all__ = ["Obligation", "PROVED", "REFUTED", "UNKNOWN", "PASSED"]

PROVED, REFUTED, UNKNOWN, PASSED = "proved", "refuted", "unknown", "passed"


@dataclass
class Obligation:
    """One checked claim."""

    id: str
    label: str
    claim: str
    status: str
    method: str
    margin: str | None = None
    detail: str = ""
    counterexample: dict[str, Any] | None = None
    agent: str | None = None
    seconds: float = 0.0

    def to_json(self) -> dict[str, Any]:
        return {
            "id": self.id,
            "label": self.label,
            "claim": self.claim,
            "status": self.status,
            "method": self.method,
            "margin": self.margin,
            "detail": self.detail,
            "counterexample": self.counterexample,
            "agent": self.agent,
            "ms": round(self.seconds * 1000, 3),
        }


def _s(x: Surd | Fraction, digits: int = 17) -> str:
    if isinstance(x, Fraction):
        return fraction_str(x)
    if x.is_rational():
        return fraction_str(x.rational())
    return dec_floor(Fraction(float(x)), digits)


def _enc(x: Surd, digits: int = 20) -> list[str]:
    e = x.interval(40)
    return [dec_floor(frac_of_mpf(e.a), digits), dec_ceil(frac_of_mpf(e.b), digits)]


def _exact_obl(
    oid: str,
    label: str,
    claim: str,
    ok: bool,
    margin: Surd | Fraction | None = None,
    detail: str = "",
    cex: dict[str, Any] | None = None,
    agent: str | None = None,
) -> Obligation:
    return Obligation(
        oid,
        label,
        claim,
        PROVED if ok else REFUTED,
        "exact",
        None if margin is None else _s(margin),
        detail,
        None if ok else (cex or {}),
        agent,
    )
