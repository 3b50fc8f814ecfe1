"""Corollary 5.3 (corollary:planning): as printed refuted (with a confirmed counterexample),
corrected proved; the corrected xi_i is nondecreasing and below lambda_high - lambda_low."""

from __future__ import annotations

import numpy as np

from proofs import run_module
from proofs.corollary_5_3 import section6_m1


def test_claims():
    for c in run_module("corollary_5_3"):
        assert c.as_expected, c.to_json()


def test_printed_rule_counterexample_confirmed():
    cert = section6_m1("corollary-paper")
    bad = [o for o in cert.obligations if o.id.endswith(".control") and o.status == "refuted"]
    assert bad and all(o.counterexample["confirmed"] for o in bad)


def test_corrected_profile_shape():
    cert = section6_m1("corollary")
    for a in cert.design.agents.values():
        z = a.zeta
        t = np.linspace(0, float(z.dt), 200)
        xi = z.zeta_float(t) - float(z.lam)
        assert np.all(np.diff(xi) >= -1e-12) and xi.max() <= float(z.cap) + 1e-12
        assert float(a.zeta.radius_lower()) >= float(z.lam * z.vmax * z.dt)  # (distance:r)
