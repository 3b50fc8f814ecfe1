"""Theorem 5.5 (discretizations:for:planning:zero:dev)."""

from __future__ import annotations

from fractions import Fraction

import pytest

from proofs import run_module
from symabs.model.neighbors import network, theorem_5_5_applies


@pytest.mark.slow
def test_claims():
    for c in run_module("theorem_5_5"):
        assert c.as_expected, c.to_json()


def test_section6_applies_for_m2_not_m1(section6, section6_design):
    g = network(section6)
    assert theorem_5_5_applies(g, 2) and not theorem_5_5_applies(g, 1)
    tb = section6_design.bounds
    assert tb.theorem == "5.5" and tb.tbar is None
    assert tb.dt_cap == Fraction(6, 13)  # (1 - 2/5) 5 / (9/10 * 5 + 2/5 * 5)
