"""Proposition 3.10 (proposition:neighbor:rt:deviation) and the closed form/series of H_m."""

from __future__ import annotations

from fractions import Fraction

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from proofs import run_module
from symabs.theory.bounds import H_float, H_interval, H_series


def test_claim():
    (c,) = run_module("proposition_3_10")
    assert c.as_expected, c.to_json()


@given(st.integers(1, 8), st.floats(1e-6, 3.0), st.floats(0.1, 3), st.floats(0.1, 3))
def test_series_vs_interval(m, t, K, L2):
    tf = Fraction(t)
    enc = H_interval(m, tf, Fraction(K), Fraction(L2), Fraction(1))
    v = H_series(m, t, K, L2, 1.0)
    assert float(enc.a) * (1 - 1e-12) <= v <= float(enc.b) * (1 + 1e-12)


def test_closed_form_cancellation_avoided():
    # for small L2 t the closed form cancels catastrophically; the evaluator must not
    import sympy as sp

    from symabs.theory.bounds import HSYMS, H_closed_form

    t, L1, L2, N, M = HSYMS
    exact = sp.N(H_closed_form(6).subs({t: sp.Rational(1, 10**4), L1: 1, L2: 1, N: 1, M: 1}), 60)
    v = H_float(6, np.array([1e-4]), 1.0, 1.0, 1.0)[0]
    assert abs(v - float(exact)) / float(exact) < 1e-12
    naive = sum(
        float(c) * 1e-4**j * np.exp(1e-4)
        for j, c in __import__("symabs.theory.bounds", fromlist=["H_coefficients"])
        .H_coefficients(6)[0]
        .items()
    ) + sum(
        float(c) * 1e-4**j
        for j, c in __import__("symabs.theory.bounds", fromlist=["H_coefficients"])
        .H_coefficients(6)[1]
        .items()
    )
    assert abs(naive - float(exact)) / float(exact) > 1e-3  # the closed form does cancel
