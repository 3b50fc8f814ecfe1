"""Lemma 3.7 (lemma:zero:deviation): if N_i^{m+1} and N_l^{m+1} are empty for l in N_i,
the estimate chi_l^[i] equals the reference trajectory chi_l^[l] for consistent
configurations.  Checked on random graphs, dynamics and configurations by integrating both
initial value problems of Definition 3.4 independently."""

from __future__ import annotations

import numpy as np

from proofs import Claim
from proofs._util import random_instance, reference
from symabs.core.status import Status
from symabs.model.neighbors import neighborhood, network


def obligations(quick: bool = True) -> list[Claim]:
    rng = np.random.default_rng(37)
    trials = 15 if quick else 200
    worst, checked, bad = 0.0, 0, []
    for _ in range(trials):
        pred, spec, m, xg = random_instance(rng)
        g = network(spec)
        refs = {a: reference(spec, a, m, xg, 0.5, 40) for a in spec.agents}
        for i in spec.agents:
            if neighborhood(g, i, m).case != "i":
                continue
            for l in spec.agents[i].neighbors:
                if neighborhood(g, l, m).case != "i":
                    continue
                ci, cl = refs[i][0], refs[l][0]
                d = float(np.abs(ci[l] - cl[l]).max())
                worst = max(worst, d)
                checked += 1
                if d > 1e-9:
                    bad.append({"pred": pred, "m": m, "i": i, "l": l, "deviation": d})
    return [
        Claim(
            "Lemma 3.7",
            "lemma:zero:deviation",
            "chi_l^[i] = chi_l^[l] when N_i^{m+1} = N_l^{m+1} = {} (consistent configurations)",
            "simulation",
            Status.from_fuzzy(not bad, sampled=True),
            f"{checked} (i, l) pairs on {trials} random instances; largest deviation {worst:.2e}",
            expected=Status.PASSED,
            counterexample=bad[:1] or None,
        )
    ]
