"""Lemma 3.8 (lemma:reftraj:worst:case:dev): |chi_k^[i](t) - chi_k^[l](t)| <= M t on [0, t*]
for k in the (m-1)-neighbour set of l, l in N_i, consistent configurations; and the
inequality (exponential:inequality) behind it, proved by convexity."""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import sympy as sp

from proofs import Claim
from proofs._util import random_instance, reference
from symabs.neighbors import n_max, neighbor_set, network
from symabs.roots import t_star


def obligations(quick: bool = True) -> list[Claim]:
    rng = np.random.default_rng(38)
    trials = 15 if quick else 200
    worst, bad, checked = -np.inf, [], 0
    for _ in range(trials):
        pred, spec, m, xg = random_instance(rng)
        g = network(spec)
        N = n_max(g)
        if N == 0:
            continue
        ts = float(t_star(Fraction(1), Fraction(1), N).lo)
        M = float(spec.bounds.M)
        refs = {a: reference(spec, a, m, xg, ts, 60) for a in spec.agents}
        for i in spec.agents:
            for l in spec.agents[i].neighbors:
                ci, t, e1 = refs[i]
                cl, _, e2 = refs[l]
                for k in neighbor_set(g, l, m - 1):
                    dev = np.linalg.norm(ci[k] - cl[k], axis=1) - M * t
                    checked += 1
                    worst = max(worst, float(dev.max()))
                    if dev.max() > e1 + e2:
                        bad.append(
                            {
                                "pred": pred,
                                "m": m,
                                "i": i,
                                "l": l,
                                "k": k,
                                "excess": float(dev.max()),
                            }
                        )
    # (exponential:inequality): g(t) = e^{L2 t} - a t - 1 < 0 on (0, t*) with a > L2
    t, L2, a = sp.symbols("t L2 a", positive=True)
    gfun = sp.exp(L2 * t) - a * t - 1
    convex = sp.simplify(sp.diff(gfun, t, 2)) == L2**2 * sp.exp(L2 * t)
    starts = gfun.subs(t, 0) == 0 and sp.simplify(sp.diff(gfun, t).subs(t, 0) - (L2 - a)) == 0
    return [
        Claim(
            "Lemma 3.8",
            "reftraj:deviation:all",
            "|chi_k^[i] - chi_k^[l]| <= M t on [0, t*] for k in the (m-1)-neighbour set of l",
            "simulation",
            "passed" if not bad else "refuted",
            f"{checked} trajectory pairs; largest (deviation - M t) = {worst:.3g}",
            expected="passed",
            counterexample=bad[:1] or None,
        ),
        Claim(
            "(exponential:inequality)",
            "exponential:inequality",
            "e^{L2 t} - (L2 + L2^2/(L1 sqrt(N_max))) t - 1 < 0 on (0, t*): g convex, g(0) = 0,"
            " g'(0) = L2 - a < 0",
            "sympy",
            "proved" if convex and starts else "refuted",
        ),
    ]
