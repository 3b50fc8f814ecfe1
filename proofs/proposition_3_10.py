"""Proposition 3.10 (proposition:neighbor:rt:deviation): |chi_l^[i](t) - chi_l^[l](t)| <= H_m(t)
on [0, t*], with H_m of (functions:Hkappa), on random instances."""

from __future__ import annotations

from fractions import Fraction

import numpy as np

from proofs import Claim
from proofs._util import random_instance, reference
from symabs.bounds import H_float
from symabs.neighbors import n_max, network
from symabs.roots import t_star


def obligations(quick: bool = True) -> list[Claim]:
    rng = np.random.default_rng(310)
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
                H = H_float(m, t, np.sqrt(N), 1.0, M)
                dev = np.linalg.norm(ci[l] - cl[l], axis=1) - H
                checked += 1
                worst = max(worst, float(dev.max()))
                if dev.max() > e1 + e2:
                    bad.append({"pred": pred, "m": m, "i": i, "l": l, "excess": float(dev.max())})
    return [
        Claim(
            "Proposition 3.10",
            "neighbor:rt:deviation",
            "|chi_l^[i](t) - chi_l^[l](t)| <= H_m(t) on [0, t*]",
            "simulation",
            "passed" if not bad else "refuted",
            f"{checked} pairs; largest (deviation - H_m) = {worst:.3g}",
            expected="passed",
            counterexample=bad[:1] or None,
        )
    ]
