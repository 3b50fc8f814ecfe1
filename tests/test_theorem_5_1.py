"""Theorem 5.1 (discretizations:for:planning): interval membership in exact arithmetic, the
Step 3 inequality for all parameters by z3, instances, and refutations with counterexamples
that an independent exact evaluation confirms."""

from __future__ import annotations

import dataclasses
from fractions import Fraction

from hypothesis import given
from hypothesis import strategies as st

from proofs import run_module
from proofs._util import spec_from
from symabs.certify.verify import verify
from symabs.core.exact import Surd


def test_claims():
    for c in run_module("theorem_5_1"):
        assert c.as_expected, c.to_json()


def _path_spec(**kw):
    return spec_from({0: [1], 1: [2], 2: []}, m=1, rho=10, **kw)  # N_1^2 nonempty: Theorem 5.1


def _without_workspace(spec):
    """The spec without its workspace: verify skips the agent.i.workspace obligations (the
    validated integrations that are most of its time here), which no test below reads."""
    return dataclasses.replace(
        spec, system=dataclasses.replace(spec.system, workspace=None), scenario=None
    )


def test_theorem_5_1_applies_and_verifies():
    cert = verify(_path_spec())
    js = cert.to_json()
    assert js["theorem"] == "5.1" and cert.ok
    ids = {o["id"] for o in js["obligations"]}
    assert {"dt.below_tbar", "tbar.below_tstar", "Hm.bound"} <= ids


def test_dt_too_large_is_refuted_with_exact_counterexample():
    spec = _path_spec(dt="1/2", dmax="1/100")
    cert = verify(spec, falsify=False)
    assert cert.exit_code == 1
    obl = {o.id: o for o in cert.obligations}
    assert obl["dt.interval"].status == "refuted"
    # the control bound must then exceed v_max at t = dt: confirm exactly, independently of z3
    ctl = obl["agent.1.control"]
    assert ctl.status == "refuted" and ctl.counterexample["confirmed_exactly"]
    t = Fraction(ctl.counterexample["t"])
    lam = spec.design.lambda_low
    assert cert.design.control_bound("1").value(t, lam, lam * t) > Surd.of(spec.bounds.vmax, 1)


@given(
    st.fractions(Fraction(1, 50), Fraction(1, 2)), st.fractions(Fraction(1, 1000), Fraction(1, 2))
)
def test_z3_and_exact_endpoint_checks_agree(dt, dmax):
    spec = _without_workspace(_path_spec())
    spec = dataclasses.replace(spec, design=dataclasses.replace(spec.design, dt=dt, dmax=dmax))
    cert = verify(spec, falsify=False)
    obl = {o.id: o for o in cert.obligations}
    for i in spec.agents:
        assert obl[f"agent.{i}.control"].status == obl[f"agent.{i}.control.endpoints"].status


def test_alpha_not_proved_when_dt_beyond_tbar():
    # t_bar(L1 = L2 = N = 1, cbar = 1/2) = 0.7627...: dt = 9/10 breaks dt < t_bar, so the
    # alpha bound of Proposition 3.10, which rests on it, is reported with the premise's status
    cert = verify(_without_workspace(_path_spec(dt="9/10", dmax="1/100")), falsify=False)
    obl = {o.id: o for o in cert.obligations}
    assert obl["dt.below_tbar"].status == "refuted"
    alphas = [
        o for o in cert.obligations if o.id.endswith(".alpha") and o.label == "alpha:property"
    ]
    assert alphas and all(
        o.status == "refuted" and "dt.below_tbar" in o.weakened_by for o in alphas
    )
    assert all(obl[f"agent.{o.agent}.planning"].status == "refuted" for o in alphas)


def test_tube_refuted_when_lambda_low_exceeds_lambda_high():
    spec = _without_workspace(_path_spec())
    spec = dataclasses.replace(
        spec,
        design=dataclasses.replace(
            spec.design, lambda_low=Fraction(7, 10), lambda_high=Fraction(1, 2)
        ),
    )
    cert = verify(spec, falsify=False)
    obl = {o.id: o for o in cert.obligations}
    assert obl["hyp.lambdas"].status == "refuted"
    assert obl["agent.1.tube"].status == "refuted"
    assert obl["agent.1.planning"].status == "refuted"
