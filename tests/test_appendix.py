"""The Appendix: H_m formulas (functions:Hkappa), t* and t_bar (time:tstar, time:tbar,
tbar:vs:tstar) and (function:Hm:bound), on fixed and random parameters."""

from __future__ import annotations

import math
from fractions import Fraction

import mpmath
import sympy as sp
from hypothesis import given
from hypothesis import strategies as st
from mpmath import iv

from proofs import run_module
from symabs.core.exact import iv_frac
from symabs.theory.bounds import (
    HSYMS,
    H_appendix,
    H_closed_form,
    H_coefficients,
    H_interval,
    H_recursion,
)
from symabs.theory.formulas import formulas_report
from symabs.theory.times import t_bar, t_star

pos = st.fractions(Fraction(1, 10), 10)


def test_claims():
    for c in run_module("appendix"):
        assert c.as_expected, c.to_json()


def test_appendix_formulas_up_to_m6():
    rep = formulas_report(6)
    assert rep.ok and len(rep.rows) == 6


def test_closed_form_equals_literal_integration():
    for m in (1, 2, 3, 4):
        assert sp.simplify(H_closed_form(m) - H_recursion(m)) == 0


def test_closed_form_m9_vs_appendix():
    assert sp.simplify(H_closed_form(9) - H_appendix(9)) == 0


def test_H_coefficients_known_values():
    """(functions:Hkappa) by hand: H_1 = M t; H_2 = M K (e^{L2 t} - 1 - L2 t)/L2^2;
    H_3 = M K^2 (t e^{L2 t}/L2^2 - 2 e^{L2 t}/L2^3 + 2/L2^3 + t/L2^2), in the basis
    L2^(j-m) t^j e^{L2 t} (E) and L2^(j-m) t^j (P)."""
    assert H_coefficients(1) == ({}, {1: Fraction(1)})
    assert H_coefficients(2) == ({0: Fraction(1)}, {0: Fraction(-1), 1: Fraction(-1)})
    assert H_coefficients(3) == (
        {0: Fraction(-2), 1: Fraction(1)},
        {0: Fraction(2), 1: Fraction(1)},
    )


def test_H_coefficients_m9_taylor_oracle():
    """H_m(t) = M K^(m-1) t^m/m! + O(t^(m+1)) (m - 1 nested integrals of M t with kernel
    e^{L2(t-s)} = 1 + O(t)): with L2 = 1 the Taylor coefficients of the basis sum vanish
    below t^m and equal 1/m! at t^m (t^j e^t contributes 1/(k-j)! to t^k)."""
    m = 9
    E, P = H_coefficients(m)
    assert E[m - 2] == Fraction(1, math.factorial(m - 2))  # the leading t^(m-2) e^{L2 t} term
    for k in range(m + 1):
        c = sum(e / math.factorial(k - j) for j, e in E.items() if j <= k) + P.get(k, 0)
        assert c == (Fraction(1, math.factorial(m)) if k == m else 0), k


def test_tstar_paper_value_width():
    r = t_star(Fraction(1), Fraction(1), 1)
    assert r.lo < Fraction("1.25643120862616967") < r.hi
    assert r.hi - r.lo <= Fraction(1, 10**15)
    r50 = t_star(Fraction(1), Fraction(1), 1, width=1e-50)
    assert r50.hi - r50.lo <= Fraction(1, 10**50)
    assert r.lo <= r50.lo and r50.hi <= r.hi


@given(pos, pos, st.integers(1, 20))
def test_tstar_lambert_cross_check(L1, L2, N):
    r = t_star(L1, L2, N)
    assert float(r.lo) <= r.lambert_w * (1 + 1e-14) and r.lambert_w * (1 - 1e-14) <= float(r.hi)
    # independent: mpmath findroot on the defining equation
    f = lambda t: (
        mpmath.exp(float(L2) * t)
        - (float(L2) + float(L2) ** 2 / (float(L1) * mpmath.sqrt(N))) * t
        - 1
    )
    root = mpmath.findroot(f, r.lambert_w)
    assert abs(float(root) - float(r.lo)) < 1e-9 * max(1, float(r.lo))


@given(pos, pos, st.integers(1, 20), st.fractions(Fraction(1, 100), Fraction(99, 100)))
def test_tbar_below_tstar(L1, L2, N, cbar):
    ts, tb = t_star(L1, L2, N), t_bar(L1, L2, N, cbar)
    assert 0 < tb.lo < tb.hi < ts.lo


@given(
    pos,
    pos,
    st.integers(1, 9),
    st.fractions(Fraction(1, 10), Fraction(9, 10)),
    st.integers(2, 6),
    st.fractions(Fraction(1, 100), Fraction(99, 100)),
)
def test_Hm_bound_random(L1, L2, N, cbar, m, u):
    tb = t_bar(L1, L2, N, cbar)
    t = tb.lo * u
    H = H_interval(m, t, iv_frac(L1) * iv.sqrt(N), iv_frac(L2), iv.mpf(1))
    assert H.b <= iv_frac(cbar ** (m - 1) * t).a


def test_Hm_bound_fails_beyond_tbar():
    L1, L2, N, cbar, m = Fraction(1), Fraction(1), 1, Fraction(1, 2), 2
    tb = t_bar(L1, L2, N, cbar)
    t = tb.hi * 2
    H = H_interval(m, t, iv.mpf(1), iv.mpf(1), iv.mpf(1))
    assert H.a > iv_frac(cbar * t).b


def test_symbols_exposed():
    t, L1, L2, N, M = HSYMS
    assert H_closed_form(1) == M * t
