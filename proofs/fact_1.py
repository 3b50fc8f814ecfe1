"""Fact I (the Gronwall variant of the Appendix): the identity behind it,
lambda(t) + int_a^t lambda(s) mu e^{mu(t-s)} ds = int_a^t e^{mu(t-s)} lambda'(s) ds for
lambda(a) = 0, by sympy on a basis of test functions."""

from __future__ import annotations

from proofs import Claim
from symabs.certify.proofs_support import fact_one_identity
from symabs.core.status import Status


def obligations(quick: bool = True) -> list[Claim]:
    return [
        Claim(
            "Fact I",
            "tildexi:difference:ineq",
            "the integration by parts of Fact I (lambda(a) = 0)",
            "sympy",
            Status.from_fuzzy(fact_one_identity()),
            "on lambda = s-a, (s-a)^2, e^{2s}-e^{2a}, (s-a)e^s",
        )
    ]
