"""The hypotheses of Theorems 5.1/5.5 on a spec's numbers, as one list (:data:`HYPOTHESES`):
what the spec check (:meth:`symabs.spec.model.Spec.check_hypotheses`), the design
(:func:`symabs.theory.design.design`) and verify's ``hyp.*`` obligations
(:mod:`symabs.certify.verify`) decide, each with its paper label."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

from ..core.errors import HypothesisViolation
from ..core.exact import fraction_str

__all__ = ["HYPOTHESES", "SECTION_CONTENTS", "Hypothesis", "hypothesis"]


@dataclass(frozen=True)
class Hypothesis:
    """A hypothesis of the paper on the spec's numbers (see the module).

    ``reads`` names the values it needs (``vmax, M, lambda_low, lambda_high, cbar, m, dt,
    dmax``); when one is None (omitted, to be chosen or certified) the hypothesis is not
    decided there.  ``holds`` and ``margin`` take those values, exactly (Fractions); ``field``
    is the spec field an input error names.

    Examples
    --------
    >>> h = next(h for h in HYPOTHESES if h.id == "hyp.lambdas")
    >>> h.decide({"lambda_low": Fraction(2, 5), "lambda_high": Fraction(1)})
    (False, Fraction(0, 1))
    """

    id: str
    label: str
    statement: str
    reads: tuple[str, ...]
    holds: Callable[..., bool]
    margin: Callable[..., Fraction]
    blame: Callable[..., str]  #: the field to name when it fails (``design.lambda_high``)
    requirement: str  #: the sentence of the message, "Theorem 5.1 requires ..."

    def values(self, values: Mapping[str, Any]) -> tuple[Any, ...] | None:
        """The values the hypothesis reads, or None when one of them is missing."""
        got = tuple(values.get(k) for k in self.reads)
        return None if any(v is None for v in got) else got

    def decide(self, values: Mapping[str, Any]) -> tuple[bool, Fraction] | None:
        """``(holds, margin)`` exactly, or None when a value it reads is missing."""
        got = self.values(values)
        if got is None:
            return None
        return bool(self.holds(*got)), Fraction(self.margin(*got))

    def violation(self, values: Mapping[str, Any]) -> HypothesisViolation | None:
        """The input error naming field, value and label when it fails, else None."""
        got = self.values(values)
        if got is None or self.holds(*got):
            return None
        shown = ", ".join(f"{k}={fraction_str(v)}" for k, v in zip(self.reads, got, strict=True))
        return HypothesisViolation(
            f"{self.requirement} ({self.label}); got {shown}",
            label=self.label,
            field=self.blame(*got),
        )


#: The hypotheses of Theorems 5.1/5.5 on the spec's numbers, in the order they are checked.
HYPOTHESES: tuple[Hypothesis, ...] = (
    Hypothesis(
        "hyp.vmax_lt_M",
        "input:bound",
        "v_max < M",
        ("vmax", "M"),
        lambda v, M: v < M,
        lambda v, M: M - v,
        lambda v, M: "bounds.vmax",
        "the paper requires v_max < M",
    ),
    Hypothesis(
        "hyp.lambdas",
        "zeta:and:lambdas",
        "0 <= lambda_low <= lambda_high < 1",
        ("lambda_low", "lambda_high"),
        lambda lo, hi: 0 <= lo <= hi < 1,
        lambda lo, hi: 1 - hi,
        lambda lo, hi: "design.lambda_high" if not hi < 1 else "design.lambda_low",
        "Theorem 5.1 requires 0 <= lambda_low <= lambda_high < 1",
    ),
    Hypothesis(
        "hyp.cbar",
        "time:tbar",
        "0 < cbar < 1",
        ("cbar",),
        lambda c: 0 < c < 1,
        lambda c: min(c, 1 - c),
        lambda c: "design.cbar",
        "Theorem 5.1 requires cbar in (0, 1)",
    ),
    Hypothesis(
        "hyp.m",
        "mneighbor:set:ordering",
        "m >= 1",
        ("m",),
        lambda m: m >= 1,
        lambda m: Fraction(m),
        lambda m: "design.m",
        "the degree of decentralization requires m >= 1",
    ),
    Hypothesis(
        "hyp.dt",
        "deltat:interval",
        "dt > 0",
        ("dt",),
        lambda dt: dt > 0,
        lambda dt: dt,
        lambda dt: "design.dt",
        "Theorem 5.1 requires dt > 0",
    ),
    Hypothesis(
        "hyp.dmax",
        "dmax:interval",
        "d_max > 0",
        ("dmax",),
        lambda d: d > 0,
        lambda d: d,
        lambda d: "design.dmax",
        "Theorem 5.1 requires dmax > 0",
    ),
)


def hypothesis(hid: str) -> Hypothesis:
    """The hypothesis of :data:`HYPOTHESES` with id ``hid`` (e.g. ``"hyp.cbar"``)."""
    return next(h for h in HYPOTHESES if h.id == hid)


#: What a section holds, named by paper labels (the message of a missing section,
#: :meth:`symabs.spec.model.Spec.require`).
SECTION_CONTENTS = {
    "bounds": " (the constants M of (dynamics:bound), L1 and L2 of (dynamics:bound1) and "
    "(dynamics:bound2), and vmax of (input:bound))",
    "design": " (m, lambda_low, lambda_high and zeta of the design, Section 5)",
}
