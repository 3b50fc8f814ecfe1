"""Corollary 5.6 (corollary:planning2): Corollary 5.3 under Theorem 5.5 with
A^R = (1 - lambda_low) v - d/(2 dt) - L2 lambda_low v dt - L1 sqrt(N_max) lambda_high v dt.
As printed (xi:dfn) it fails on the paper's own Section 6; corrected it verifies."""

from __future__ import annotations

import dataclasses
from fractions import Fraction

from proofs import Claim, certificate_status
from proofs.corollary_5_3 import SECTION6
from symabs.certify.verify import verify
from symabs.core.status import Status
from symabs.spec.parse import load_spec
from symabs.theory.design import design


def obligations(quick: bool = True) -> list[Claim]:
    spec = load_spec(SECTION6)
    D = design(spec)
    tb = D.bounds
    b, d = spec.bounds, spec.design
    printed = (
        (1 - d.lambda_low) * b.vmax
        - D.dmax / (2 * D.dt)
        - b.L2 * d.lambda_low * b.vmax * D.dt
        - tb.K * (d.lambda_high * b.vmax * D.dt)
    )
    same = tb.A_right(D.dt, D.dmax, Fraction(0)) == printed
    out = [
        Claim(
            "Corollary 5.6: A^R",
            "corollary:planning2",
            "A^R of Corollary 5.6 is A^R_i of Corollary 5.3 with alpha_i = 0",
            "exact",
            Status.from_fuzzy(same),
            f"A^R = {printed}",
        )
    ]
    for rule, expected in (("corollary-paper", Status.REFUTED), ("corollary", Status.PASSED)):
        s = dataclasses.replace(spec, design=dataclasses.replace(spec.design, zeta=rule))
        cert = verify(s)
        st = certificate_status(cert)
        fal = [
            o for o in cert.obligations if o.id.endswith("falsifier") and o.status is Status.REFUTED
        ]
        cex = next((o.counterexample for o in cert.obligations if o.status is Status.REFUTED), None)
        out.append(
            Claim(
                f"Corollary 5.6 ({'as printed' if rule == 'corollary-paper' else 'corrected'})",
                "xi:dfn",
                f"Section 6 (m = 2) with zeta = '{rule}': the control stays <= v_max",
                "interval",
                st,
                f"falsifier refutations on the actual dynamics: {len(fal)}",
                expected=expected,
                counterexample=cex,
            )
        )
    return out
