"""Lemma 3.2 (lemma:mneighbor:contains:mmin1), parts (i)-(iii): exhaustively on every
digraph with at most 4 agents, and on random digraphs; the layers are computed from the
definition (shortest path lengths) and compared with symabs.model.neighbors."""

from __future__ import annotations

from proofs import Claim
from proofs._util import Pred, closed, exhaustive, layer, random_graphs
from symabs.core.status import Status
from symabs.model.neighbors import neighborhood, network


def check(pred: Pred, m: int) -> list[str]:
    """The violated parts of Lemma 3.2 for (pred, m), empty if none."""
    bad = []
    for i in pred:
        ci = closed(pred, i, m)
        ci1 = closed(pred, i, m + 1)
        if any(not closed(pred, l, m - 1) <= ci for l in pred[i]):
            bad.append(f"(i) i={i}")
        if any(not set(pred[l]) <= ci1 for l in ci):
            bad.append(f"(ii) i={i}")
        if not layer(pred, i, m + 1) and any(not set(pred[l]) <= ci for l in ci):
            bad.append(f"(iii) i={i}")
    return bad


def matches_symabs(pred: Pred, m: int) -> bool:
    g = network({str(i + 1): [str(j + 1) for j in nbs] for i, nbs in pred.items()})
    for i in pred:
        nb = neighborhood(g, str(i + 1), m)
        for k in range(m + 1):
            if {int(a) - 1 for a in nb.layers[k]} != layer(pred, i, k):
                return False
    return True


def obligations(quick: bool = True) -> list[Claim]:
    n_ex = 3 if quick else 4
    bad, count = exhaustive(check, n_ex, lambda n: range(1, n + 1))
    rbad, mism = [], []
    trials = 60 if quick else 400
    for pred, m in random_graphs(2, trials, 1, 5):
        b = check(pred, m)
        if b:
            rbad.append((pred, m, b))
        if not matches_symabs(pred, m):
            mism.append((pred, m))
    return [
        Claim(
            "Lemma 3.2 (i)-(iii)",
            "lemma:mneighbor:contains:mmin1",
            f"(i)-(iii) for every digraph with <= {n_ex} agents and every m <= n",
            "exhaustive",
            Status.from_fuzzy(not bad),
            f"{count} (graph, m) pairs",
            counterexample=bad[:1] or None,
        ),
        Claim(
            "Lemma 3.2 (i)-(iii), random",
            "lemma:mneighbor:contains:mmin1",
            "(i)-(iii) on random digraphs with up to 8 agents",
            "random",
            Status.from_fuzzy(not rbad, sampled=True),
            f"{trials} random graphs",
            expected=Status.PASSED,
            counterexample=rbad[:1] or None,
        ),
        Claim(
            "Section 2 layers",
            "mneighbor:set:ordering",
            "symabs.model.neighbors computes N_i^k as defined (shortest paths) in the order of "
            "Definition 2.1",
            "random",
            Status.from_fuzzy(not mism, sampled=True),
            f"{trials} random graphs",
            expected=Status.PASSED,
            counterexample=mism[:1] or None,
        ),
    ]
