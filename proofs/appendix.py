"""The Appendix: explicit H_m, (tbar:vs:tstar) and (function:Hm:bound)."""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import sympy as sp
from mpmath import iv

from proofs import Claim
from proofs._util import vanishes
from symabs.core.exact import iv_frac
from symabs.core.status import Status
from symabs.theory.bounds import H_interval
from symabs.theory.formulas import formulas_report
from symabs.theory.times import t_bar, t_star


def induction_step() -> tuple[bool | None, bool | None]:
    """(correct, printed): the step of the proof of (function:Hm:bound),
    int_0^t e^{L2(t-s)} K c^{k-1} M s ds - c^k M t = c^{k-1} M K / L2^2 * g(t), versus the
    printed right-hand side c^{k-1} K L2^2 g(t)."""
    t, s, L2, K, M, c, k = sp.symbols("t s L2 K M c k", positive=True)
    g = sp.exp(L2 * t) - (L2 + c * L2**2 / K) * t - 1
    lhs = sp.integrate(sp.exp(L2 * (t - s)) * K * c ** (k - 1) * M * s, (s, 0, t)) - c**k * M * t
    correct = vanishes(lhs - c ** (k - 1) * M * K / L2**2 * g)
    printed = vanishes(lhs - c ** (k - 1) * K * L2**2 * g)
    return correct, printed


def tbar_identity() -> bool | None:
    """g_cbar(t*) = (1 - cbar) L2^2 t* / K once g_1(t*) = 0, so g_cbar(t*) > 0."""
    t, L2, K, c = sp.symbols("t L2 K c", positive=True)
    g1 = sp.exp(L2 * t) - (L2 + L2**2 / K) * t - 1
    gc = sp.exp(L2 * t) - (L2 + c * L2**2 / K) * t - 1
    return vanishes(gc - g1 - (1 - c) * L2**2 * t / K)


def obligations(quick: bool = True) -> list[Claim]:
    rep = formulas_report(6 if quick else 10)
    correct, printed = induction_step()
    rng = np.random.default_rng(7)
    bad, decided, trials = [], 0, 20 if quick else 200
    for _ in range(trials):
        L1 = Fraction(int(rng.integers(1, 20)), int(rng.integers(1, 10)))
        L2 = Fraction(int(rng.integers(1, 20)), int(rng.integers(1, 10)))
        N = int(rng.integers(1, 6))
        cb = Fraction(int(rng.integers(1, 9)), 10)
        m = int(rng.integers(2, 6))
        ts, tb = t_star(L1, L2, N), t_bar(L1, L2, N, cb)
        if not (0 < tb.lo and tb.hi < ts.lo):
            bad.append(("tbar:vs:tstar", L1, L2, N, cb))
        for u in (Fraction(1, 7), Fraction(1, 2), Fraction(9, 10)):
            tt = tb.lo * u
            K = iv_frac(L1) * iv.sqrt(N)
            H = H_interval(m, tt, K, iv_frac(L2), iv.mpf(1))
            rhs = iv_frac(cb ** (m - 1) * tt)
            if H.b <= rhs.a:
                decided += 1
            elif H.a > rhs.b:
                bad.append(("function:Hm:bound", L1, L2, N, cb, m, tt))
    return [
        Claim(
            "Appendix: explicit H_m",
            "functions:Hkappa",
            f"the printed H_2, H_3 and general-m formulas equal the recursion (m <= "
            f"{len(rep.rows)})",
            "sympy",
            Status.from_fuzzy(rep.ok),
        ),
        Claim(
            "(tbar:vs:tstar)",
            "tbar:vs:tstar",
            "0 < t_bar < t*: g_cbar(t*) = (1 - cbar) L2^2 t*/(L1 sqrt(N_max)) > 0",
            "sympy",
            Status.from_fuzzy(tbar_identity()),
        ),
        Claim(
            "(function:Hm:bound), induction step",
            "function:Hm:bound",
            "H_{k+1} - cbar^k M t <= cbar^(k-1) M L1 sqrt(N_max) / L2^2 * g(t) <= 0 on [0, t_bar]",
            "sympy",
            Status.from_fuzzy(correct),
        ),
        Claim(
            "(function:Hm:bound), induction step as printed",
            "function:Hm:bound",
            "the last line of the proof, cbar^(k-1) L1 sqrt(N_max) L2^2 g(t) (no M, L2^2 instead "
            "of 1/L2^2)",
            "sympy",
            Status.from_fuzzy(printed),
            expected=Status.REFUTED,
        ),
        Claim(
            "(tbar:vs:tstar), (function:Hm:bound) on random parameters",
            "function:Hm:bound",
            "t_bar < t* and H_m(t) <= cbar^(m-1) M t at points of [0, t_bar] (each point by "
            "interval arithmetic; the parameters are sampled, so at most passed)",
            "random",
            Status.from_fuzzy(
                False if bad else (True if decided == 3 * trials else None), sampled=True
            ),
            f"{trials} parameter sets, {decided} point checks decided",
            expected=Status.PASSED,
            counterexample=bad[:1] or None,
        ),
    ]
