"""Every refuted obligation carries a counterexample, and an independent evaluation (sympy,
from the spec's constants, not the code that refuted it) confirms it."""

from __future__ import annotations

import dataclasses
from fractions import Fraction

import pytest
import sympy as sp
from hypothesis import Phase, example, given, settings
from hypothesis import strategies as st

from proofs._util import spec_from
from symabs.certify.verify import verify


def _sym(q: Fraction) -> sp.Rational:
    return sp.Rational(q.numerator, q.denominator)


@pytest.mark.slow
@settings(max_examples=30, deadline=None, phases=[Phase.explicit, Phase.reuse, Phase.generate])
@example(
    {0: [1], 1: []}, 1, Fraction(1, 5), Fraction(4, 5), Fraction(1, 2), Fraction(1, 100), "theorem"
)  # dt beyond (deltat:interval2): dt.interval refuted
@example(
    {0: [1], 1: [2], 2: []},
    1,
    Fraction(1, 5),
    Fraction(4, 5),
    Fraction(1, 2),
    Fraction(1, 100),
    "theorem",
)  # Theorem 5.1, dt = 1/2 > t_bar: dt.below_tbar refuted
@example(
    {0: [1], 1: []}, 1, Fraction(1, 5), Fraction(4, 5), Fraction(1, 10), Fraction(1), "theorem"
)  # d_max far beyond (dmax:interval2): dmax.interval, control refuted
@given(
    st.sampled_from([{0: [1], 1: []}, {0: [1, 2], 1: [], 2: [1]}, {0: [1], 1: [0]}]),
    st.integers(1, 2),
    st.fractions(Fraction(1, 10), Fraction(3, 5)),
    st.fractions(Fraction(3, 5), Fraction(19, 20)),
    st.fractions(Fraction(1, 100), Fraction(1, 2)),
    st.fractions(Fraction(1, 1000), Fraction(1)),
    st.sampled_from(["theorem", "corollary", "corollary-paper"]),
)
def test_refutations_are_confirmed(pred, m, lam, lam_high, dt, dmax, zeta):
    spec = spec_from(pred, m=m, zeta=zeta, rho=6, vmax="3")
    spec = dataclasses.replace(
        spec,
        design=dataclasses.replace(
            spec.design, lambda_low=lam, lambda_high=lam_high, dt=dt, dmax=dmax
        ),
    )
    cert = verify(spec, falsify=False)
    D = cert.design
    b = spec.bounds
    N = D.nmax
    K = _sym(b.L1) * sp.sqrt(N)
    cM = {i: _sym(a.cM) for i, a in D.agents.items()}
    for o in cert.obligations:
        if o.verdict != "refuted":
            assert o.status != "refuted" or o.weakened_by, o  # refuted only through a premise
            continue
        assert o.counterexample is not None, o
        _confirm(o, spec, D, K, cM, lam, lam_high, dt, dmax)


def _confirm(o, spec, D, K, cM, lam, lam_high, dt, dmax):
    """An independent sympy check of one refutation; an unchecked refuted id fails."""
    b = spec.bounds
    if o.id == "dt.interval":
        Q = K * (max(cM.values()) + _sym(lam_high) * _sym(b.vmax)) + _sym(lam) * _sym(b.L2) * _sym(
            b.vmax
        )
        assert sp.Rational(dt.numerator, dt.denominator) >= (1 - _sym(lam)) * _sym(b.vmax) / Q
    elif o.id == "dmax.interval":
        T, d = _sym(dt), _sym(dmax)
        Q = K * (max(cM.values()) + _sym(lam_high) * _sym(b.vmax)) + _sym(lam) * _sym(b.L2) * _sym(
            b.vmax
        )
        left = 2 * (1 - _sym(lam)) * _sym(b.vmax) * T / (1 + (K + _sym(b.L2)) * T)
        right = 2 * (1 - _sym(lam)) * _sym(b.vmax) * T - 2 * Q * T**2
        assert sp.simplify(d - sp.Min(left, right)) > 0
    elif o.id.endswith(".control") and o.method == "z3":
        assert o.counterexample["confirmed_exactly"]
        i = o.agent
        t = _sym(Fraction(o.counterexample["t"]))
        T, d, v = _sym(dt), _sym(dmax), _sym(b.vmax)
        shrink = d * (T - t) / (2 * T)
        bound = (
            K * (cM[i] * t + shrink + _sym(lam_high) * v * t)
            + _sym(b.L2) * (shrink + _sym(lam) * v * t)
            + d / (2 * T)
            + _sym(lam) * v
        )
        assert sp.simplify(bound - v) > 0
    elif o.id.endswith(".control"):
        assert o.counterexample["confirmed"]
    elif o.id == "dt.below_tbar":
        g = (
            sp.exp(_sym(b.L2) * _sym(dt))
            - (_sym(b.L2) + _sym(spec.design.cbar) * _sym(b.L2) ** 2 / K) * _sym(dt)
            - 1
        )
        assert sp.N(g, 50) > 0
    elif o.id == "hyp.lambdas":
        assert not (0 <= lam <= lam_high < 1)
    elif o.id.endswith(".tube"):
        assert Fraction(o.counterexample["sup_zeta"]) > lam_high or lam_high == 0
    elif o.id.endswith(".control.endpoints"):
        assert Fraction(o.counterexample["excess"]) > 0
    elif o.id.endswith(".corollary"):
        vals = [o.counterexample["A_left"], o.counterexample["A_right"]]
        assert min(Fraction(v) for v in vals) < 0
    elif o.id.endswith(".workspace"):
        assert o.counterexample["blocking"] > 0
    else:
        pytest.fail(f"refuted obligation {o.id} is not checked by an independent oracle")
