"""Lemma 3.9 (lemma:mhatneighbors:empty): if N_i^m is empty (m >= 2) then every l in N_i has
the m+kappa neighbour set inside that of i (neighbor:mset:inclusion), and if moreover i is a
neighbour of l, N_l^{m+1} is empty.  Exhaustive for <= 4 agents, random beyond."""

from __future__ import annotations

import numpy as np

from proofs import Claim
from proofs._util import Pred, all_digraphs, closed, layer, random_digraph


def check(pred: Pred, m: int) -> list[str]:
    bad = []
    for i in pred:
        if layer(pred, i, m):
            continue
        ci = closed(pred, i, m)
        for l in pred[i]:
            for kappa in range(0, 3):
                if not closed(pred, l, m + kappa) <= ci:
                    bad.append(f"(i) i={i} l={l} kappa={kappa}")
            if i in pred[l] and layer(pred, l, m + 1):
                bad.append(f"(ii) i={i} l={l}")
    return bad


def obligations(quick: bool = True) -> list[Claim]:
    bad, count = [], 0
    n_ex = 3 if quick else 4
    for n in range(1, n_ex + 1):
        for pred in all_digraphs(n):
            for m in range(2, n + 2):
                count += 1
                b = check(pred, m)
                if b:
                    bad.append((pred, m, b))
    rng = np.random.default_rng(9)
    rbad = []
    trials = 60 if quick else 400
    for _ in range(trials):
        n = int(rng.integers(2, 9))
        pred = random_digraph(n, float(rng.uniform(0.1, 0.5)), rng)
        m = int(rng.integers(2, 5))
        b = check(pred, m)
        if b:
            rbad.append((pred, m, b))
    return [
        Claim(
            "Lemma 3.9",
            "lemma:mhatneighbors:empty",
            f"(i) and (ii) for every digraph with <= {n_ex} agents, 2 <= m <= n + 1",
            "exhaustive",
            "proved" if not bad else "refuted",
            f"{count} (graph, m) pairs",
            counterexample=bad[:1] or None,
        ),
        Claim(
            "Lemma 3.9, random",
            "neighbor:mset:inclusion",
            "(i) and (ii) on random digraphs with up to 8 agents",
            "random",
            "passed" if not rbad else "refuted",
            f"{trials} graphs",
            expected="passed",
            counterexample=rbad[:1] or None,
        ),
    ]
