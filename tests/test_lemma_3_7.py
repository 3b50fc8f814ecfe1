"""Lemma 3.7 (lemma:zero:deviation): estimates equal reference trajectories when the
(m+1)-layers are empty, and differ in general (so the check can fail)."""

from __future__ import annotations

import numpy as np

from proofs import run_module
from proofs._util import reference, spec_from
from symabs.model.neighbors import neighborhood, network, zero_deviation_applies


def test_claim():
    (c,) = run_module("lemma_3_7")
    assert c.as_expected, c.to_json()


def test_path_graph_deviation_is_zero_only_when_lemma_applies():
    # path 3 -> 2 -> 1 (agent 3 is a neighbour of 2, 2 of 1): N_1^2 = {3}
    pred = {0: [1], 1: [2], 2: []}
    xg = {"1": np.array([0.0, 0.0]), "2": np.array([3.0, 0.0]), "3": np.array([6.0, 4.0])}
    spec = spec_from(pred, m=1, rho=5)
    g = network(spec)
    assert not zero_deviation_applies(g, "1", 1)
    c1, _, _ = reference(spec, "1", 1, xg, 0.5, 50)  # agent 2 frozen (Case (ii))
    c2, _, _ = reference(spec, "2", 1, xg, 0.5, 50)  # agent 2 moves
    assert np.abs(c1["2"] - c2["2"]).max() > 1e-3
    spec2 = spec_from(pred, m=2, rho=5)
    assert zero_deviation_applies(network(spec2), "1", 2)
    d1, _, _ = reference(spec2, "1", 2, xg, 0.5, 50)
    d2, _, _ = reference(spec2, "2", 2, xg, 0.5, 50)
    assert np.abs(d1["2"] - d2["2"]).max() < 1e-12


def test_projection_and_consistency_definition_3_3(example22):
    from symabs.model.neighbors import consistent, project

    g = network(example22)
    rng = np.random.default_rng(3)
    full = {a: tuple(rng.integers(0, 5, size=2)) for a in example22.agents}
    for i in example22.agents:
        oi = neighborhood(g, i, 2).order
        li = dict(zip(oi, project(full, oi), strict=True))
        for l in example22.agents[i].neighbors:
            ol = neighborhood(g, l, 2).order
            ll = dict(zip(ol, project(full, ol), strict=True))
            assert consistent(li, ll)  # projections of one configuration are consistent
            common = sorted(set(oi) & set(ol))
            if common:
                bad = dict(ll)
                bad[common[0]] = (99, 99)
                assert not consistent(li, bad)
