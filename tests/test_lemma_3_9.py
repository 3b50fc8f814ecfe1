"""Lemma 3.9 (lemma:mhatneighbors:empty) on random digraphs (hypothesis)."""

from __future__ import annotations

from hypothesis import given
from hypothesis import strategies as st
from strategies import digraphs

from proofs import run_module
from proofs.lemma_3_9 import check


@given(digraphs(), st.integers(2, 5))
def test_inclusions(pred, m):
    assert check(pred, m) == []


def test_claims():
    for c in run_module("lemma_3_9"):
        assert c.as_expected, c.to_json()
