"""Corollary 5.6 (corollary:planning2) on the paper's Section 6."""

from __future__ import annotations

import dataclasses

from proofs import run_module
from symabs.certify.verify import verify


def test_claims():
    for c in run_module("corollary_5_6"):
        assert c.as_expected, c.to_json()


def test_falsifier_breaks_printed_rule_on_actual_dynamics(section6):
    s = dataclasses.replace(
        section6, design=dataclasses.replace(section6.design, zeta="corollary-paper")
    )
    cert = verify(s, samples=16, steps=16)
    fal = [o for o in cert.obligations if o.id == "agent.1.falsifier"][0]
    assert fal.status == "refuted" and fal.counterexample["max_abs_v"] > 5
