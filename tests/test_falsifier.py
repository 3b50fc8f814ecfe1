"""The invariant: nothing the tool proves is ever contradicted by its own falsifier."""

from __future__ import annotations

from hypothesis import given, settings
from hypothesis import strategies as st

from proofs._util import spec_from
from symabs.certify.verify import verify


@settings(max_examples=8)
@given(
    st.sampled_from([{0: [1], 1: []}, {0: [1], 1: [2], 2: []}, {0: [1, 2], 1: [0], 2: [1]}]),
    st.integers(1, 2),
    st.sampled_from(["1/5", "2/5"]),
    st.sampled_from(["3/5", "9/10"]),
    st.sampled_from(["theorem", "corollary", "corollary-paper"]),
    st.integers(2, 8),
)
def test_proved_control_never_falsified(pred, m, lam, lam_high, zeta, rho):
    spec = spec_from(pred, m=m, lam=lam, lam_high=lam_high, zeta=zeta, rho=rho, vmax=f"{rho}/2")
    cert = verify(spec, samples=8, steps=12)
    obl = {o.id: o for o in cert.obligations}
    for i in spec.agents:
        if obl[f"agent.{i}.control"].status == "proved":
            assert obl[f"agent.{i}.falsifier"].status == "passed", obl[f"agent.{i}.falsifier"]
