"""The planning profiles zeta_i as classes behind the :class:`symabs.theory.profiles.Zeta`
protocol (zeta:selection, zeta:selection:2, xi:dfn; issue 23 item 4).

Which class a rule gives, and the values each class computes, against an independent
oracle written here: the closed forms of (distance:r) for constant profiles and a
midpoint-rule integral of xi_i = min{cap, phi} for the fraction.
"""

from __future__ import annotations

from fractions import Fraction as F

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from symabs.core.exact import Surd, frac_of_mpf, iv_frac
from symabs.theory.profiles import (
    ConstantZeta,
    FractionZeta,
    OptimalZeta,
    ZeroZeta,
    Zeta,
    make_zeta,
)

LAM, LAM_H, V, DT, L2 = F(1, 2), F(1), F(5), F(1, 10), F(2)


def _rule(rule, AL, AR):
    return make_zeta(rule, LAM, LAM_H, V, DT, Surd.of(AL, 1), Surd.of(AR, 1), L2)


def test_the_theorem_rule_is_the_zero_profile_with_the_exact_radius():
    z = make_zeta("theorem", LAM, LAM_H, V, DT)
    assert type(z) is ZeroZeta and isinstance(z, Zeta) and z.constant_xi
    assert z.radius_exact() == V * LAM * DT == F(1, 4)  # r_i = v_max lambda_low dt
    assert z.xi0() == 0 and z.sup_exact() == LAM and z.is_nondecreasing()


def test_no_enlargement_when_the_cap_is_zero_or_a_constant_is_negative():
    assert type(make_zeta("corollary", LAM, LAM, V, DT)) is ZeroZeta
    z = _rule("corollary", F(-1), F(1))
    assert type(z) is ZeroZeta and "not applicable" in z.rule


def test_zero_zeta_rejects_a_nonzero_xi():
    with pytest.raises(ValueError, match="xi = 0"):
        ZeroZeta("theorem", LAM, F(1, 2), V, DT, xi=Surd.of(F(1, 3), 1))


def test_a_decreasing_fraction_gives_the_corrected_constant():
    # A^R < A^L (1 + L2 dt): phi decreases, the corrected rule takes the constant
    # min{cap, A^R/(v (1 + L2 dt))} (docs/errata.md)
    AL, AR = F(3), F(1)
    z = _rule("corollary", AL, AR)
    assert type(z) is ConstantZeta and z.constant_xi
    c = min(LAM_H - LAM, AR / (V * (1 + L2 * DT)))
    assert z.xi == c
    assert z.radius_exact() == V * (LAM + c) * DT
    lo, hi = z.Z_iv_point(DT)
    assert lo <= float((LAM + c) * DT) <= hi


def _oracle_int_xi(AL, AR, L, t, n=20000):
    """int_0^t min{cap, (a + b s)/(v (1 + L s))} ds by the midpoint rule (the oracle)."""
    a, b = float(AL), float(AR - AL) / float(DT)
    s = (np.arange(n) + 0.5) * float(t) / n
    phi = (a + b * s) / (float(V) * (1 + float(L) * s))
    return float(np.minimum(float(LAM_H - LAM), phi).sum() * float(t) / n)


@settings(max_examples=25, deadline=None)
@given(
    st.fractions(F(0), F(4), max_denominator=50),
    st.fractions(F(0), F(12), max_denominator=50),
    st.sampled_from(["corollary", "corollary-paper"]),
)
def test_the_fraction_profile_integrates_like_the_oracle(AL, AR, rule):
    z = _rule(rule, AL, AR)
    L = F(1) if rule == "corollary-paper" else L2
    if isinstance(z, ConstantZeta):  # the corrected rule, decreasing phi
        assert rule == "corollary" and AR - AL < AL * L * DT
        return
    assert type(z) is FractionZeta and not z.constant_xi
    assert z.is_nondecreasing() is (AR - AL >= AL * L * DT)
    Z = z.Z_iv(iv_frac(DT))
    want = float(LAM * DT) + _oracle_int_xi(AL, AR, L, DT)
    assert float(Z.a) - 1e-6 <= want <= float(Z.b) + 1e-6
    assert z.radius_exact() is None
    assert z.radius_lower() <= frac_of_mpf(Z.b) * V  # (distance:r): r_i = v_max Z_i(dt)


def test_every_profile_class_satisfies_the_protocol():
    for cls in (ZeroZeta, ConstantZeta, FractionZeta, OptimalZeta):
        for name in ("constant_xi", "xi0", "sup_exact", "Z_iv", "radius_lower", "Z_float"):
            assert hasattr(cls, name), (cls, name)
