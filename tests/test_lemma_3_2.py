"""Lemma 3.2 (lemma:mneighbor:contains:mmin1) (i)-(iii) as hypothesis properties over random
digraphs, with the layers of symabs.model.neighbors checked against the definition, and the
vectorised all-agents layers against the per-agent ones."""

from __future__ import annotations

import numpy as np
from hypothesis import given
from hypothesis import strategies as st
from strategies import digraphs

from proofs import run_module
from proofs._util import closed, layer
from proofs.lemma_3_2 import check
from symabs.model.neighbors import all_layers, neighborhood, network, ordering


def _g(pred):
    return network({str(i): [str(j) for j in nbs] for i, nbs in pred.items()})


@given(digraphs(), st.integers(1, 5))
def test_parts_i_ii_iii(pred, m):
    assert check(pred, m) == []


@given(digraphs(), st.integers(1, 5))
def test_layers_match_definition(pred, m):
    g = _g(pred)
    for i in pred:
        nb = neighborhood(g, str(i), m)
        for k in range(m + 1):
            assert {int(a) for a in nb.layers[k]} == layer(pred, i, k)
        assert {int(a) for a in nb.next_layer} == layer(pred, i, m + 1)
        assert set(map(int, nb.order)) == closed(pred, i, m)


@given(digraphs(), st.integers(1, 4))
def test_order_satisfies_definition_2_1(pred, m):
    g = _g(pred)
    for i in pred:
        order = ordering(g, str(i), m)
        dist = [next(k for k in range(m + 1) if int(a) in layer(pred, i, k)) for a in order]
        assert dist == sorted(dist) and order[0] == str(i)
        assert len(set(order)) == len(order)


@given(digraphs(max_agents=10), st.integers(1, 4))
def test_vectorised_layers(pred, m):
    n = len(pred)
    indptr = np.concatenate([[0], np.cumsum([len(pred[i]) for i in range(n)])])
    indices = np.array([j for i in range(n) for j in pred[i]], dtype=np.int64)
    al = all_layers(n, indptr, indices, m)
    for i in range(n):
        for k in range(m + 1):
            assert set(al.layer(i, k).tolist()) == layer(pred, i, k)


def test_exhaustive_and_random_claims():
    for c in run_module("lemma_3_2"):
        assert c.as_expected, c.to_json()
