"""Proposition 3.10 (proposition:neighbor:rt:deviation): |chi_l^[i](t) - chi_l^[l](t)| <= H_m(t)
on [0, t*], with H_m of (functions:Hkappa), on random instances."""

from __future__ import annotations

import numpy as np

from proofs import Claim
from proofs._util import deviation_trials
from symabs.core.status import Status
from symabs.theory.bounds import H_float


def obligations(quick: bool = True) -> list[Claim]:
    def excess(g, m, M, t, ci, cl, l, N):
        return [np.linalg.norm(ci[l] - cl[l], axis=1) - H_float(m, t, np.sqrt(N), 1.0, M)]

    worst, bad, checked = deviation_trials(310, 15 if quick else 200, excess)
    return [
        Claim(
            "Proposition 3.10",
            "neighbor:rt:deviation",
            "|chi_l^[i](t) - chi_l^[l](t)| <= H_m(t) on [0, t*]",
            "simulation",
            Status.from_fuzzy(not bad, sampled=True),
            f"{checked} pairs; largest (deviation - H_m) = {worst:.3g}",
            expected=Status.PASSED,
            counterexample=bad[:1] or None,
        )
    ]
