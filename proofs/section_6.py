"""Section 6: the example, its printed formulas and its parameter choice."""

from __future__ import annotations

import dataclasses
from fractions import Fraction as F
from pathlib import Path

import sympy as sp

from proofs import Claim
from symabs.bounds import TheoremBounds
from symabs.certificates import verify
from symabs.neighbors import network, theorem_5_5_applies
from symabs.spec import load_spec

SECTION6 = Path(__file__).resolve().parent.parent / "examples" / "paper_section6.toml"


def printed_formulas() -> bool:
    """With N_max = 1, L1 = L2 = 1, v = rho/2, lambda_high = 1: dt < (1-l)/(1+l), the two d_max
    bounds, and at dt = (1-l)/(2(1+l)) the bound (1-l)^2 rho / (4(1+l))."""
    lam, rho, dt = sp.symbols("lam rho dt", positive=True)
    v, K, L2, lh = rho / 2, 1, 1, 1
    Q = K * lh * v + lam * L2 * v
    ok = sp.simplify((1 - lam) * v / Q - (1 - lam) / (1 + lam)) == 0
    left = 2 * (1 - lam) * v * dt / (1 + (K + L2) * dt)
    right = 2 * (1 - lam) * v * dt - 2 * Q * dt**2
    ok &= sp.simplify(left - (1 - lam) * dt * rho / (1 + 2 * dt)) == 0
    ok &= sp.simplify(right - ((1 - lam) * dt - (1 + lam) * dt**2) * rho) == 0
    d0 = (1 - lam) / (2 * (1 + lam))
    ok &= sp.simplify(right.subs(dt, d0) - (1 - lam) ** 2 * rho / (4 * (1 + lam))) == 0
    ok &= sp.simplify(left.subs(dt, d0) - (1 - lam) ** 2 * rho / 4) == 0
    return bool(ok)


def obligations(quick: bool = True) -> list[Claim]:
    spec = load_spec(SECTION6)
    applies = theorem_5_5_applies(network(spec), 2)
    tb = TheoremBounds.build(F(10), F(1), F(1), F(5), 1, 2, F(2, 5), F(1), None, zero_dev=True)
    nums = tb.dt_cap == F(3, 7) and tb.dmax_sup(F(3, 14)) == F(9, 14)
    paper = dataclasses.replace(spec, design=dataclasses.replace(spec.design, lambda_high=F(1)))
    cp = verify(paper, falsify=False)
    lam_obl = next(o for o in cp.obligations if o.id == "hyp.lambdas")
    cert = verify(spec)
    return [
        Claim(
            "Section 6: Theorem 5.5 applies for m = 2",
            "discretizations:for:planning:zero:dev",
            "N_i^3 is empty for every agent of Section 6",
            "exact",
            "proved" if applies else "refuted",
        ),
        Claim(
            "Section 6: printed formulas",
            "deltat:interval2",
            "dt < (1-l)/(1+l), d_max <= min{(1-l) dt rho/(1+2dt), ((1-l)dt-(1+l)dt^2) rho}, and "
            "(1-l)^2 rho/(4(1+l)) at dt = (1-l)/(2(1+l))",
            "sympy",
            "proved" if printed_formulas() else "refuted",
        ),
        Claim(
            "Section 6: dt = 3/14, d_max = 9/14",
            "dmax:interval2",
            "with lambda_low = 2/5, rho = 10 (and the paper's lambda_high = 1): sup dt = 3/7, "
            "sup d_max(3/14) = 9/14",
            "exact",
            "proved" if nums else "refuted",
        ),
        Claim(
            "Section 6: lambda_high = 1",
            "zeta:and:lambdas",
            "the paper's choice lambda_high = 1 satisfies 0 <= lambda_low <= lambda_high < 1",
            "exact",
            lam_obl.status,
            lam_obl.margin or "",
            expected="refuted",
            counterexample=lam_obl.counterexample,
        ),
        Claim(
            "Section 6 with lambda_high = 9/10",
            "discretizations:for:planning:zero:dev",
            "examples/paper_section6.toml: symabs verify proves every obligation",
            "exact",
            "proved" if cert.ok else "refuted",
            f"{cert.to_json()['summary']}",
        ),
    ]
