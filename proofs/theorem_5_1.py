"""Theorem 5.1 (discretizations:for:planning): dt in (deltat:interval) and d_max in
(dmax:interval) make the discretization well posed with (planning:condition).

Discharged as: the trapezoid structure of the control bound (sympy), the Step 3 inequality
for all parameters (z3, nonlinear real arithmetic), Step 1 (sympy identity), and per-instance
certificates of random designs chosen by the tool (exact / z3 / interval)."""

from __future__ import annotations

import numpy as np

from proofs import Claim
from proofs._trapezoid import sympy_trapezoid, z3_step3
from proofs._util import random_digraph, spec_from
from symabs.certify.proofs_support import step1_solution_identity
from symabs.certify.verify import verify
from symabs.core.status import Status
from symabs.model.neighbors import network, theorem_5_5_applies


def instances(rng: np.random.Generator, want_zero_dev: bool, trials: int) -> tuple[int, list]:
    done, bad = 0, []
    while done < trials:
        n = int(rng.integers(2, 6))
        pred = random_digraph(n, float(rng.uniform(0.2, 0.6)), rng)
        m = int(rng.integers(1, 3))
        rho = int(rng.integers(2, 8))
        spec = spec_from(
            pred,
            m=m,
            rho=rho,
            vmax=f"{rho}/2",
            lam=str(rng.choice(["1/5", "2/5", "1/2"])),
            lam_high=str(rng.choice(["3/5", "4/5", "9/10"])),
            cbar=str(rng.choice(["1/4", "1/2", "3/4"])),
        )
        if theorem_5_5_applies(network(spec), m) != want_zero_dev:
            continue
        cert = verify(spec, samples=4, steps=8)
        done += 1
        if not cert.ok:
            bad.append(
                {
                    "pred": pred,
                    "m": m,
                    "failed": [
                        o.id
                        for o in cert.obligations
                        if o.status not in (Status.PROVED, Status.PASSED)
                    ],
                }
            )
    return done, bad


def obligations(quick: bool = True) -> list[Claim]:
    st, dur = z3_step3(zero_dev=False)
    ok1, det1 = step1_solution_identity()
    n, bad = instances(np.random.default_rng(51), False, 3 if quick else 20)
    return [
        Claim(
            "Theorem 5.1, Step 3 (trapezoid)",
            "condition:dmax:vmax:plan",
            "the control bound is linear in t and <= v_max at t = 0 and t = dt iff d_max is "
            "below the two bounds of (dmax:interval)",
            "sympy",
            Status.from_fuzzy(sympy_trapezoid(False)),
        ),
        Claim(
            "Theorem 5.1, Step 3 (all parameters)",
            "deltat:interval",
            "for all parameters with (zeta:and:lambdas), v < M, (deltat:interval), "
            "(dmax:interval): sup_[0,dt] |k_1 + k_2 + k_3| bound <= v_max",
            "z3",
            st,
            f"nonlinear real arithmetic, {dur * 1000:.0f} ms",
        ),
        Claim(
            "Theorem 5.1, Step 1",
            "xi:in:finalcell",
            "the closed-form solution of "
            "(system:disturbances) under (feedback:ki) starts at x_i0 and ends at x_i'",
            "sympy",
            Status.from_fuzzy(ok1),
            det1,
        ),
        Claim(
            "Theorem 5.1, instances",
            "discretizations:for:planning",
            "random graphs where Theorem 5.1 applies, tool-chosen dt and d_max: every "
            "obligation of symabs verify proved, falsifier passed",
            "random",
            Status.from_fuzzy(not bad, sampled=True),
            f"{n} instances",
            expected=Status.PASSED,
            counterexample=bad[:1] or None,
        ),
    ]
