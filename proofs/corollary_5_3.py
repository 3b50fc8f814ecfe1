"""Corollary 5.3 (corollary:planning): the enlarged planning profile zeta_i = lambda_low + xi_i.

* A^L, A^R_i >= 0 under (dmax:interval) (sympy identities).
* As printed, (xi:dfn) -- denominator ``1 + t``, any monotonicity -- is refuted: on the
  Section 6 system with m = 1 (Theorem 5.1 applies) the worst-case control exceeds v_max,
  confirmed independently and by the falsifier on the actual dynamics.
* Corrected (docs/errata.md): denominator ``1 + L2 t`` and xi_i nondecreasing; then on the
  unsaturated piece D(t) = L2 v (int_0^t xi - t xi(t)) whose derivative is -L2 v t xi'(t) <= 0
  (sympy), and instances verify."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import sympy as sp

from proofs import Claim, certificate_status
from proofs._util import fuzzy_all, vanishes
from symabs.certify.verify import verify
from symabs.core.status import Status
from symabs.spec.parse import load_spec

SECTION6 = Path(__file__).resolve().parent.parent / "examples" / "paper_section6.toml"


def a_nonnegative() -> bool | None:
    lam, lh, v, M, K, L2, c, dt, d = sp.symbols("lam lh v M K L2 c dt d", positive=True)
    Q = K * (c * M + lh * v) + lam * L2 * v
    AL = (1 - lam) * v - K * d / 2 - d / (2 * dt) - L2 * d / 2
    AR = (1 - lam) * v - d / (2 * dt) - L2 * lam * v * dt - K * (c * M + lh * v) * dt
    left = 2 * (1 - lam) * v * dt / (1 + (K + L2) * dt)
    right = 2 * (1 - lam) * v * dt - 2 * Q * dt**2
    return fuzzy_all(
        [
            vanishes(AL - (1 + (K + L2) * dt) / (2 * dt) * (left - d)),
            vanishes(AR - (right - d) / (2 * dt)),
        ]
    )


def unsaturated_identity() -> bool | None:
    """With xi = A(t)/(v (1 + L2 t)), A linear with A(0) = a, the control bound minus v_max is
    L2 v (int_0^t xi - t xi(t)), and its derivative is -L2 v t xi'(t)."""
    t, s, a, b, v, L2 = sp.symbols("t s a b v L2", positive=True)
    A = a + b * t
    xi = A / (v * (1 + L2 * t))
    I = sp.integrate(xi.subs(t, s), (s, 0, t))
    # B0(t) + v xi + L2 v int xi - v, with v - B0(t) = A(t)
    D = -A + v * xi + L2 * v * I
    return fuzzy_all(
        [vanishes(D - L2 * v * (I - t * xi)), vanishes(sp.diff(I - t * xi, t) + t * sp.diff(xi, t))]
    )


def section6_m1(rule: str):
    spec = load_spec(SECTION6)
    spec = dataclasses.replace(
        spec, design=dataclasses.replace(spec.design, m=1, dt=None, dmax=None, zeta=rule)
    )
    return verify(spec, samples=16, steps=16)


def obligations(quick: bool = True) -> list[Claim]:
    out = [
        Claim(
            "Corollary 5.3: A^L, A^R_i >= 0",
            "ALeft",
            "(dmax:interval) gives A^L >= 0 and A^R_i >= 0",
            "sympy",
            Status.from_fuzzy(a_nonnegative()),
        )
    ]
    cert = section6_m1("corollary-paper")
    ctl = [o for o in cert.obligations if o.id.endswith(".control") and o.status is Status.REFUTED]
    fal = [
        o for o in cert.obligations if o.id.endswith(".falsifier") and o.status is Status.REFUTED
    ]
    st = Status.REFUTED if ctl else (Status.PROVED if cert.ok else Status.UNKNOWN)
    out.append(
        Claim(
            "Corollary 5.3 as printed",
            "xi:dfn",
            "with xi_i of (xi:dfn) (denominator 1 + t) the control stays <= v_max "
            "(Section 6 system, m = 1, Theorem 5.1)",
            "interval",
            st,
            f"{len(ctl)} agents refuted by the bound, {len(fal)} by the falsifier",
            expected=Status.REFUTED,
            counterexample=(ctl[0].counterexample if ctl else None),
        )
    )
    out.append(
        Claim(
            "Corollary 5.3 corrected, unsaturated piece",
            "condition:dmax:vmax:plan:cor:a",
            "D(t) = L2 v (int_0^t xi - t xi(t)) and D' = -L2 v t xi'(t)",
            "sympy",
            Status.from_fuzzy(unsaturated_identity()),
        )
    )
    cert2 = section6_m1("corollary")
    out.append(
        Claim(
            "Corollary 5.3 corrected, Section 6 m = 1",
            "corollary:planning",
            "with the corrected xi_i every obligation is proved and the falsifier passes",
            "interval",
            certificate_status(cert2),
            f"r_i = {[a['r'] for a in cert2.to_json()['agents'].values()]}; the status is the "
            "weakest of the certificate's obligations (the falsifier can only pass)",
            expected=Status.PASSED,
        )
    )
    return out
