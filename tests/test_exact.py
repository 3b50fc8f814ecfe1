"""Exact numbers Q(sqrt(n)) (Nmax) and the verdict algebra: checked against sympy, an
independent oracle, and by hand."""

from __future__ import annotations

import math
from fractions import Fraction

import pytest
import sympy as sp
from hypothesis import given
from hypothesis import strategies as st

from symabs.core.exact import Surd, dec_ceil, dec_floor
from symabs.core.status import ExitCode, Status, exit_code_for, weakest

q = st.fractions(Fraction(-50), Fraction(50), max_denominator=60)
radicand = st.integers(0, 30)


def _sym(s: Surd) -> sp.Expr:
    return sp.Rational(s.a.numerator, s.a.denominator) + sp.Rational(
        s.b.numerator, s.b.denominator
    ) * sp.sqrt(s.n)


@given(q, q, radicand)
def test_sign_matches_sympy(a, b, n):
    s = Surd(a, b, n)
    e = _sym(s)
    expected = 0 if e == 0 else (1 if e.is_positive else -1)
    assert s.sign() == expected


@given(q, q, q, q, radicand)
def test_comparisons_match_sympy(a, b, c, d, n):
    x, y = Surd(a, b, n), Surd(c, d, n)
    diff = sp.nsimplify(_sym(x) - _sym(y))
    assert (x < y) == bool(diff < 0) and (x <= y) == bool(diff <= 0)
    assert (x == y) == (sp.simplify(diff) == 0)


@given(q, q, radicand)
def test_floor_rational_is_below_and_close(a, b, n):
    s = Surd(a, b, n)
    f = s.floor_rational(1000)
    assert f.denominator <= 1000 or s.is_rational()
    assert sp.Rational(f.numerator, f.denominator) <= _sym(s)
    assert float(s) - float(f) <= 2e-3 + 1e-12


@pytest.mark.slow
@given(q, q, q, q, radicand)
def test_arithmetic_matches_sympy(a, b, c, d, n):
    x, y = Surd(a, b, n), Surd(c, d, n)
    assert sp.simplify(_sym(x * y) - _sym(x) * _sym(y)) == 0
    assert sp.simplify(_sym(x + y) - (_sym(x) + _sym(y))) == 0
    if y.sign() != 0:
        assert sp.simplify(_sym(x / y) - _sym(x) / _sym(y)) == 0


def test_sqrt2_by_hand():
    r2 = Surd(0, 1, 2)
    assert Surd(Fraction(7, 5), 0, 2) < r2 < Surd(Fraction(71, 50), 0, 2)  # 1.4 < 1.414.. < 1.42
    assert (r2 * r2).rational() == 2 and Surd(0, 1, 4).is_rational()  # sqrt(4) folds to 2


@given(st.fractions(Fraction(-(10**6)), Fraction(10**6)), st.integers(1, 25))
def test_decimal_strings_bracket(x, digits):
    lo, hi = Fraction(dec_floor(x, digits)), Fraction(dec_ceil(x, digits))
    assert lo <= x <= hi


def test_weakest_and_exit_codes():
    P, R, U, S = Status.PROVED, Status.REFUTED, Status.UNKNOWN, Status.PASSED
    assert [s.rank for s in (R, U, S, P)] == [0, 1, 2, 3]
    assert weakest(P, S) is S and weakest([P, U], R) is R and weakest() is P
    assert exit_code_for([P, S]) is ExitCode.OK and exit_code_for([P, U]) is ExitCode.UNKNOWN
    assert exit_code_for([U, R]) is ExitCode.REFUTED and int(ExitCode.BAD_INPUT) == 2
    assert Status.from_fuzzy(None) is U and Status.from_fuzzy(False) is R
    assert Status.from_fuzzy(True, sampled=True) is S
    assert math.isclose(float(Surd(1, 1, 2)), 1 + math.sqrt(2))


@given(st.floats(-1e300, 1e300, allow_nan=False, allow_infinity=False))
def test_frac_of_mpf_keeps_the_sign(x):
    """Regression: a review found frac_of_mpf(mpf(-3)) == 3 (man_exp has no sign), which made
    the calculus certify L = 1 for sat(v, cos(2)), a discontinuous function."""
    from mpmath import iv, mpf

    from symabs.core.exact import frac_of_mpf

    assert frac_of_mpf(mpf(x)) == Fraction(x)
    assert frac_of_mpf(iv.mpf(x).a) == Fraction(x)


def test_negative_saturation_radius_is_not_lipschitz():
    from symabs.rigorous.calculus import certify_bounds
    from symabs.spec.expressions import parse_expression

    for text in ("sat(x2 - x1, cos(2))", "sat(x2 - x1, -sin(1))", "sat(x2 - x1, 1 - 2*cos(0))"):
        c = certify_bounds(parse_expression(text, 2, {}, {"1", "2"}), "1", ["2"])
        assert c.L1 is None and c.L2 is None, text
