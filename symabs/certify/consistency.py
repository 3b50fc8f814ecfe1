"""Decisions of the control bound (controler:consistency) and of (function:Hm:bound).

The bound itself is :class:`symabs.theory.control_bound.ControlBound`.  For zeta_i = lambda_low it is
linear in t: decided by z3 (sqrt(N_max) as s with s*s = N_max; an encoding written
independently of :class:`~symabs.theory.control_bound.ControlBound` on purpose, as a cross-check)
and, exactly, at the trapezoid endpoints (condition:dmax:vmax:plan).  For the corollary and
optimal profiles it is decided by interval branch-and-bound with a time budget
(:func:`symabs.rigorous.intervals.prove_nonpositive`).

Every obligation lists its premises: the declared constants (``bounds``), the deviation bound
``agent.i.alpha`` it uses, and for (function:Hm:bound) the timing conditions.
"""

from __future__ import annotations

import time
from fractions import Fraction
from typing import TYPE_CHECKING, Any

import z3

from ..core.exact import dec_ceil, dec_floor, frac_of_mpf, fraction_str, iv_frac, ivdps
from ..core.status import Status
from ..rigorous.intervals import prove_nonpositive
from ..theory.bounds import H_interval
from ..theory.profiles import OptimalZeta
from .obligations import Obligation, exact_obligation, margin_str

if TYPE_CHECKING:  # pragma: no cover
    from ..theory.design import Design

__all__ = [
    "theorem_control",
    "corollary_control",
    "optimal_control",
    "hm_obligation",
    "control_premises",
]

BUDGET_S = 2.0


def control_premises(i: str) -> tuple[str, ...]:
    """The premises of agent i's control obligations: the constants and alpha_i."""
    return ("bounds", f"agent.{i}.alpha")


def _z3_q(x: Fraction) -> z3.ArithRef:
    return z3.RealVal(f"{x.numerator}/{x.denominator}")


def _z3_control(D: Design, i: str) -> tuple[Status, dict[str, Any] | None, str]:
    """z3: is there t in [0, dt] where the (linear) control bound exceeds v_max?

    Written independently of :class:`~symabs.theory.control_bound.ControlBound` on purpose."""
    b, d = D.constants, D.parameters
    a = D.agents[i]
    t, s = z3.Reals("t s")
    dt, dm, q = D.dt, D.dmax, _z3_q
    beta = q(dm) * (q(dt) - t) / q(2 * dt) + q(d.lambda_high * b.vmax) * t
    dev = q(dm) * (q(dt) - t) / q(2 * dt) + q(d.lambda_low * b.vmax) * t
    L1, L2 = q(D.bounds.L1), q(D.bounds.L2)
    B = s * L1 * (q(a.cM) * t + beta) + L2 * dev + q(dm / (2 * dt)) + q(d.lambda_low * b.vmax)
    sol = z3.Solver()
    sol.set("timeout", int(BUDGET_S * 1000))
    sol.add(s * s == max(D.nmax, 0), s >= 0, t >= 0, t <= q(dt), B > q(b.vmax))
    r = sol.check()
    if r == z3.unsat:
        return Status.PROVED, None, "z3: no t in [0, dt] with bound > v_max (UNSAT)"
    if r == z3.sat:
        tv = sol.model().eval(t, model_completion=True)
        txt = tv.as_decimal(20) if not z3.is_rational_value(tv) else tv.as_fraction()
        return Status.REFUTED, {"t": str(txt)}, "z3: SAT"
    return Status.UNKNOWN, None, f"z3: {r} (budget {BUDGET_S} s)"


def theorem_control(D: Design, i: str) -> list[Obligation]:
    """agent.i.control (z3) and agent.i.control.endpoints (exact) for zeta_i = lambda_low."""
    v, lam = D.constants.vmax, D.parameters.lambda_low
    cb = D.control_bound(i)
    t0 = time.perf_counter()
    st, cex, det = _z3_control(D, i)
    dur = time.perf_counter() - t0
    B0, B1 = cb.value(Fraction(0), lam, Fraction(0)), cb.value(D.dt, lam, lam * D.dt)
    margin = v - (B0 if B0 >= B1 else B1)
    tw, Bw = (Fraction(0), B0) if B0 >= B1 else (D.dt, B1)
    wit = {
        "t": fraction_str(tw),
        "bound": margin_str(Bw),
        "v_max": fraction_str(v),
        "excess": margin_str(Bw - v),
    }
    if cex is not None:  # confirmed independently, exactly, at the worse endpoint
        cex = {**wit, "z3_t": cex["t"], "confirmed_exactly": bool(Bw > v)}
    z3_obl = Obligation(
        id=f"agent.{i}.control",
        label="controler:consistency",
        claim=f"agent {i}: sup over [0, dt] of the worst-case |k_1 + k_2 + k_3| along "
        "the Step 1 solution <= v_max",
        verdict=st,
        method="z3",
        margin=margin_str(margin),
        detail=det,
        counterexample=cex,
        agent=i,
        seconds=dur,
        premises=control_premises(i),
        budget=f"{BUDGET_S} s",
    )
    ends = exact_obligation(
        f"agent.{i}.control.endpoints",
        "condition:dmax:vmax:plan",
        f"agent {i}: the linear bound is <= v_max at the trapezoid endpoints t = 0 "
        f"({margin_str(B0)}) and t = dt ({margin_str(B1)})",
        B0 <= v and B1 <= v,
        margin,
        f"exact arithmetic in Q(sqrt({D.nmax}))",
        wit,
        i,
        premises=control_premises(i),
    )
    return [z3_obl, ends]


def _corollary_functions(D: Design, i: str, dps: int = 30):
    """Interval enclosures of D(t) = bound - v_max and D'(t), and the exact sign at points."""
    z = D.agents[i].zeta
    cb = D.control_bound(i)
    lam = D.parameters.lambda_low

    def civ(x):
        return x.interval(dps) if hasattr(x, "interval") else iv_frac(x)

    def Dfun(T):
        with ivdps(dps):
            c = cb.convert(civ)
            return c.excess(T, iv_frac(lam) + z.xi_iv(T, dps), z.Z_iv(T, dps))

    def dDfun(T):
        with ivdps(dps):
            c = cb.convert(civ)
            return c.slope(iv_frac(lam) + z.xi_iv(T, dps), z.dxi_iv(T, dps))

    def exact_at(t: Fraction) -> int | None:
        if t == 0:
            return cb.excess(Fraction(0), z.xi0() + lam, Fraction(0)).sign()
        if not z.constant_xi:
            return None  # Z_i(t) has a logarithm or an exponential: no exact value
        zc = z.xi0() + lam
        return cb.excess(t, zc, zc * t).sign()

    return Dfun, dDfun, exact_at


def corollary_control(D: Design, i: str) -> list[Obligation]:
    """agent.i.control for a non-constant profile (corollary, optimal), by branch-and-bound."""
    t0 = time.perf_counter()
    Dfun, dDfun, exact_at = _corollary_functions(D, i)
    res = prove_nonpositive(Dfun, dDfun, Fraction(0), D.dt, exact_at=exact_at, budget_s=BUDGET_S)
    dur = time.perf_counter() - t0
    z = D.agents[i].zeta
    cex = None
    if res.status is Status.REFUTED:
        from .proofs_support import independent_corollary_value

        assert res.witness is not None and res.witness_value is not None  # refuted: a point
        val = independent_corollary_value(D, i, res.witness)
        cex = {
            "t": fraction_str(res.witness),
            "bound_minus_vmax": [
                dec_floor(res.witness_value[0], 17),
                dec_ceil(res.witness_value[1], 17),
            ],
            "independent_sympy_value": val,
            "confirmed": val is not None and float(val) > 0,
        }
    shape = "nondecreasing" if z.is_nondecreasing() else "decreasing somewhere"
    margin = None
    if res.upper is not None:
        margin = dec_ceil(-res.upper if res.upper < 0 else Fraction(0), 17)
    return [
        Obligation(
            id=f"agent.{i}.control",
            label="controler:consistency",
            claim=f"agent {i}: sup over [0, dt] of the worst-case |k_1 + k_2 + k_3| with zeta rule "
            f"'{z.rule}' <= v_max (the L2 term uses int_0^t zeta, not t zeta(t))",
            verdict=res.status,
            method="interval",
            margin=margin,
            detail=f"branch-and-bound with monotonicity test, {res.boxes} boxes"
            + (f" (budget exhausted: {res.reason})" if res.reason else "")
            + f"; xi_i is {shape}",
            counterexample=cex,
            agent=i,
            seconds=dur,
            premises=control_premises(i),
            budget=f"{BUDGET_S} s, {res.max_boxes} boxes",
        )
    ]


def optimal_control(D: Design, i: str) -> list[Obligation]:
    """agent.i.control for zeta = "optimal" (:class:`symabs.theory.profiles.OptimalZeta`).

    On an unsaturated piece zeta = Z' with Z' + L2 Z = (v - eta - a0 - a1 t)/v, so the bound
    a0 + a1 t + L2 v Z + v Z' equals v - eta identically (exact algebra: the ODE is the
    definition of the profile).  On the saturated piece zeta = lambda_high and Z is affine, so
    the bound is affine in t and is checked at the piece's ends (interval arithmetic).  The
    profile stays in [lambda_low, lambda_high] (zeta:and:lambdas) by construction (monotone,
    checked at both ends when it is built)."""
    t0 = time.perf_counter()
    z = D.agents[i].zeta
    assert isinstance(z, OptimalZeta)
    cb = D.control_bound(i)
    with ivdps(30):
        tc = z.switch_time_iv()
        ends = [iv_frac(Fraction(0)), iv_frac(D.dt)]
        if tc is not None and tc.a < iv_frac(D.dt).b:
            ends.append(tc)
        worst = None
        for T in ends:
            zeta_t, Z_t = z.zeta_and_Z_iv(T)
            c = cb.convert(lambda x: x.interval(30) if hasattr(x, "interval") else iv_frac(x))
            e = c.excess(T, zeta_t, Z_t)
            worst = e if worst is None or e.b > worst.b else worst
    assert worst is not None  # ends holds t = 0 and t = dt
    ok = worst.b < 0
    st = Status.PROVED if ok else (Status.REFUTED if worst.a > 0 else Status.UNKNOWN)
    return [
        Obligation(
            id=f"agent.{i}.control",
            label="controler:consistency",
            claim=f"agent {i}: sup over [0, dt] of the worst-case |k_1 + k_2 + k_3| with the optimal "
            "profile <= v_max",
            verdict=st,
            method="exact+interval",
            margin=dec_ceil(-frac_of_mpf(worst.b), 17) if ok else None,
            detail="unsaturated pieces: bound = v_max - eta identically (the profile's ODE); saturated "
            f"piece: affine, checked at its ends; largest excess in [{float(worst.a):.6g}, "
            f"{float(worst.b):.6g}]",
            counterexample=None if st is not Status.REFUTED else {"excess": str(worst)},
            agent=i,
            seconds=time.perf_counter() - t0,
            premises=control_premises(i),
        )
    ]


def hm_obligation(D: Design) -> Obligation:
    """(function:Hm:bound): H_m(t) <= cbar^(m-1) M t on [0, dt], by branch-and-bound."""
    d = D.parameters
    m = d.m
    prem = ("bounds", "tbar.below_tstar", "dt.below_tbar")
    if m == 1:
        return Obligation(
            id="Hm.bound",
            label="function:Hm:bound",
            claim="H_1(t) = M t <= M t",
            verdict=Status.PROVED,
            method="exact",
            margin="0",
            detail="H_1 is M t",
            premises=prem,
        )
    t0 = time.perf_counter()
    assert d.cbar is not None  # m > 1 under Theorem 5.1 needs cbar (design checks it)
    cm1 = d.cbar ** (m - 1)
    K, L2, M = D.bounds.K, D.bounds.L2, D.bounds.M

    def Dfun(T):
        return H_interval(m, T, K.interval(30), iv_frac(L2), iv_frac(M)) - iv_frac(cm1 * M) * T

    def dDfun(T):
        Ki = K.interval(30)
        return (
            Ki * H_interval(m - 1, T, Ki, iv_frac(L2), iv_frac(M))
            + iv_frac(L2) * H_interval(m, T, Ki, iv_frac(L2), iv_frac(M))
            - iv_frac(cm1 * M)
        )

    res = prove_nonpositive(
        Dfun,
        dDfun,
        Fraction(0),
        D.dt,
        exact_at=lambda t: 0 if t == 0 else None,
        budget_s=BUDGET_S,
    )
    margin = None
    if res.upper is not None:
        margin = dec_ceil(-res.upper, 17) if res.upper < 0 else "0"
    return Obligation(
        id="Hm.bound",
        label="function:Hm:bound",
        claim=f"H_{m}(t) <= cbar^{m - 1} M t on [0, dt] (dt < t_bar), so alpha = cbar^(m-1) "
        "M t satisfies (alpha:property) via (neighbor:rt:deviation)",
        verdict=res.status,
        method="interval",
        margin=margin,
        detail=f"series enclosure of H_m, branch-and-bound, {res.boxes} boxes"
        + (f" (budget exhausted: {res.reason})" if res.reason else ""),
        counterexample=None if res.witness is None else {"t": fraction_str(res.witness)},
        seconds=time.perf_counter() - t0,
        premises=prem,
        budget=f"{BUDGET_S} s, {res.max_boxes} boxes",
    )
