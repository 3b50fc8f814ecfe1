"""Theorem 5.5 (discretizations:for:planning:zero:dev): with N_i^{m+1} empty for all i,
alpha = 0 and the intervals (deltat:interval2), (dmax:interval2) suffice."""

from __future__ import annotations

import numpy as np

from proofs import Claim
from proofs._trapezoid import sympy_trapezoid, z3_step3
from proofs.theorem_5_1 import instances
from symabs.core.status import Status


def obligations(quick: bool = True) -> list[Claim]:
    st, dur = z3_step3(zero_dev=True)
    n, bad = instances(np.random.default_rng(55), True, 3 if quick else 20)
    return [
        Claim(
            "Theorem 5.5, Step 3 (trapezoid)",
            "dmax:interval2",
            "with alpha = 0 the bound is linear and <= v_max at both ends iff (dmax:interval2)",
            "sympy",
            Status.from_fuzzy(sympy_trapezoid(True)),
        ),
        Claim(
            "Theorem 5.5, Step 3 (all parameters)",
            "deltat:interval2",
            "for all parameters with (deltat:interval2), (dmax:interval2): the bound <= v_max",
            "z3",
            st,
            f"{dur * 1000:.0f} ms",
        ),
        Claim(
            "Theorem 5.5, instances",
            "discretizations:for:planning:zero:dev",
            "random graphs with every N_i^{m+1} empty, tool-chosen dt and d_max: symabs verify "
            "proves every obligation",
            "random",
            Status.from_fuzzy(not bad, sampled=True),
            f"{n} instances",
            expected=Status.PASSED,
            counterexample=bad[:1] or None,
        ),
    ]
