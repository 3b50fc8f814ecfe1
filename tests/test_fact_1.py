"""Fact I of the Appendix."""

from proofs import run_module


def test_claim():
    (c,) = run_module("fact_1")
    assert c.as_expected, c.to_json()
