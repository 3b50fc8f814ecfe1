"""Lemma 3.9 (lemma:mhatneighbors:empty): if N_i^m is empty (m >= 2) then every l in N_i has
the m+kappa neighbour set inside that of i (neighbor:mset:inclusion), and if moreover i is a
neighbour of l, N_l^{m+1} is empty.  Exhaustive for <= 4 agents, random beyond."""

from __future__ import annotations

from proofs import Claim
from proofs._util import Pred, closed, exhaustive, layer, random_graphs
from symabs.core.status import Status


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
    n_ex = 3 if quick else 4
    bad, count = exhaustive(check, n_ex, lambda n: range(2, n + 2))
    trials = 60 if quick else 400
    rbad = [(p, m, b) for p, m in random_graphs(9, trials, 2, 5) if (b := check(p, m))]
    return [
        Claim(
            "Lemma 3.9",
            "lemma:mhatneighbors:empty",
            f"(i) and (ii) for every digraph with <= {n_ex} agents, 2 <= m <= n + 1",
            "exhaustive",
            Status.from_fuzzy(not bad),
            f"{count} (graph, m) pairs",
            counterexample=bad[:1] or None,
        ),
        Claim(
            "Lemma 3.9, random",
            "neighbor:mset:inclusion",
            "(i) and (ii) on random digraphs with up to 8 agents",
            "random",
            Status.from_fuzzy(not rbad, sampled=True),
            f"{trials} graphs",
            expected=Status.PASSED,
            counterexample=rbad[:1] or None,
        ),
    ]
