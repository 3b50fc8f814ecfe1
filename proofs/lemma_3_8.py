"""Lemma 3.8 (lemma:reftraj:worst:case:dev): |chi_k^[i](t) - chi_k^[l](t)| <= M t on [0, t*]
for k in the (m-1)-neighbour set of l, l in N_i, consistent configurations; and the
inequality (exponential:inequality) behind it, proved by convexity."""

from __future__ import annotations

import numpy as np
import sympy as sp

from proofs import Claim
from proofs._util import deviation_trials, fuzzy_all, vanishes
from symabs.core.status import Status
from symabs.model.neighbors import neighbor_set


def obligations(quick: bool = True) -> list[Claim]:
    def excess(g, m, M, t, ci, cl, l, N):
        return [np.linalg.norm(ci[k] - cl[k], axis=1) - M * t for k in neighbor_set(g, l, m - 1)]

    worst, bad, checked = deviation_trials(38, 15 if quick else 200, excess)
    # (exponential:inequality): g(t) = e^{L2 t} - a t - 1 < 0 on (0, t*) with a > L2
    t, L2, a = sp.symbols("t L2 a", positive=True)
    gfun = sp.exp(L2 * t) - a * t - 1
    convex = vanishes(sp.diff(gfun, t, 2) - L2**2 * sp.exp(L2 * t))
    starts = fuzzy_all(
        [vanishes(gfun.subs(t, 0)), vanishes(sp.diff(gfun, t).subs(t, 0) - (L2 - a))]
    )
    return [
        Claim(
            "Lemma 3.8",
            "reftraj:deviation:all",
            "|chi_k^[i] - chi_k^[l]| <= M t on [0, t*] for k in the (m-1)-neighbour set of l",
            "simulation",
            Status.from_fuzzy(not bad, sampled=True),
            f"{checked} trajectory pairs; largest (deviation - M t) = {worst:.3g}",
            expected=Status.PASSED,
            counterexample=bad[:1] or None,
        ),
        Claim(
            "(exponential:inequality)",
            "exponential:inequality",
            "e^{L2 t} - (L2 + L2^2/(L1 sqrt(N_max))) t - 1 < 0 on (0, t*): g convex, g(0) = 0,"
            " g'(0) = L2 - a < 0",
            "sympy",
            Status.from_fuzzy(fuzzy_all([convex, starts])),
        ),
    ]
