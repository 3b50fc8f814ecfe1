"""Lemma 3.8 (lemma:reftraj:worst:case:dev) and (exponential:inequality)."""

from __future__ import annotations

from fractions import Fraction

from hypothesis import given
from hypothesis import strategies as st

from proofs import run_module
from symabs.theory.times import g_sign, t_star


def test_claims():
    for c in run_module("lemma_3_8"):
        assert c.as_expected, c.to_json()


@given(
    st.fractions(Fraction(1, 10), 10),
    st.fractions(Fraction(1, 10), 10),
    st.integers(1, 9),
    st.fractions(Fraction(1, 100), Fraction(99, 100)),
)
def test_exponential_inequality_inside_and_outside(L1, L2, N, u):
    ts = t_star(L1, L2, N)
    inside, _ = g_sign(ts.lo * u, L1, L2, N, Fraction(1))
    outside, _ = g_sign(ts.hi * (1 + u), L1, L2, N, Fraction(1))
    assert inside == -1 and outside == 1
