"""The control bound of the Consistency Condition (controler:consistency), from the primitives.

Along the exact solution of Step 1 of the proof of Theorem 5.1,
``x_i(t) = chi_i(t) + (1 - t/dt)(x_i0 - x_G) + w_i Z_i(t)`` with ``|w_i| <= v_max``, the terms
of (feedback:ki) are bounded by the Lipschitz constants and (disturbance:bounds):

    |k_1| <= L1 sqrt(N_max) (alpha_i(t) + beta(t)) + L2 (d (dt-t)/(2 dt) + v Z_i(t))
    |k_2| <= d / (2 dt),      |k_3| <= v zeta_i(t)

The obligation is ``sup_t (sum) <= v_max`` on [0, dt]: for zeta = lambda_low the sum is linear
in t and is decided by z3 (sqrt(N_max) as s with s*s = N_max) and, independently, exactly at
the trapezoid endpoints; for the corollary profiles by interval branch-and-bound.  The
(function:Hm:bound) obligation behind alpha lives here too.
"""

from __future__ import annotations

import time
from fractions import Fraction
from typing import TYPE_CHECKING, Any

import z3

from .bounds import H_interval
from .exact import Surd, fraction_str
from .intervals import prove_nonpositive
from .obligations import PROVED, REFUTED, UNKNOWN, Obligation, _exact_obl, _s
from .roots import dec_ceil, dec_floor, iv_frac, ivdps

if TYPE_CHECKING:  # pragma: no cover
    from .certificates import Design

__all__ = [
    "control_bound_exact",
    "corollary_D",
    "theorem_control",
    "corollary_control",
    "hm_obligation",
]


def control_bound_exact(D: Design, i: str, t: Fraction) -> Surd:
    """The worst-case magnitude bound of k_1 + k_2 + k_3 at time t for zeta = lambda_low
    (rule "theorem"), exactly in Q(sqrt(N_max)); linear in t."""
    b, d = D.spec.bounds, D.spec.design
    a = D.agents[i]
    tb = D.bounds
    dt, dm = D.dt, D.dmax
    beta = dm * (dt - t) / (2 * dt) + d.lambda_high * b.vmax * t
    dev = dm * (dt - t) / (2 * dt) + d.lambda_low * b.vmax * t
    return tb.K * (a.cM * t + beta) + b.L2 * dev + dm / (2 * dt) + d.lambda_low * b.vmax


def _z3_q(x: Fraction) -> z3.ArithRef:
    return z3.RealVal(f"{x.numerator}/{x.denominator}")


def _z3_control(D: Design, i: str) -> tuple[str, dict[str, Any] | None, str]:
    """z3: is there t in [0, dt] where the (linear) control bound exceeds v_max?"""
    b, d = D.spec.bounds, D.spec.design
    a = D.agents[i]
    t, s = z3.Reals("t s")
    dt, dm = D.dt, D.dmax
    q = _z3_q
    beta = q(dm) * (q(dt) - t) / q(2 * dt) + q(d.lambda_high * b.vmax) * t
    dev = q(dm) * (q(dt) - t) / q(2 * dt) + q(d.lambda_low * b.vmax) * t
    B = (
        s * q(b.L1) * (q(a.cM) * t + beta)
        + q(b.L2) * dev
        + q(dm / (2 * dt))
        + q(d.lambda_low * b.vmax)
    )
    sol = z3.Solver()
    sol.set("timeout", 10000)
    sol.add(s * s == max(D.nmax, 0), s >= 0, t >= 0, t <= q(dt), B > q(b.vmax))
    r = sol.check()
    if r == z3.unsat:
        return PROVED, None, "z3: no t in [0, dt] with bound > v_max (UNSAT)"
    if r == z3.sat:
        mdl = sol.model()
        tv = mdl.eval(t, model_completion=True)
        txt = tv.as_decimal(20) if not z3.is_rational_value(tv) else tv.as_fraction()
        return REFUTED, {"t": str(txt)}, "z3: SAT"
    return UNKNOWN, None, f"z3: {r}"


def theorem_control(D: Design, i: str, out: list[Obligation]) -> None:
    v = D.spec.bounds.vmax
    t0 = time.perf_counter()
    st, cex, det = _z3_control(D, i)
    dur = time.perf_counter() - t0
    B0, B1 = control_bound_exact(D, i, Fraction(0)), control_bound_exact(D, i, D.dt)
    margin = v - (B0 if B0 >= B1 else B1)
    if cex is not None:  # confirm independently, exactly, at the worse endpoint
        tw = Fraction(0) if B0 >= B1 else D.dt
        Bw = control_bound_exact(D, i, tw)
        cex = {
            "t": fraction_str(tw),
            "bound": _s(Bw),
            "v_max": fraction_str(v),
            "excess": _s(Bw - v),
            "z3_t": cex["t"],
            "confirmed_exactly": bool(Bw > v),
        }
    out.append(
        Obligation(
            f"agent.{i}.control",
            "controler:consistency",
            f"agent {i}: sup over [0, dt] of the worst-case |k_1 + k_2 + k_3| along "
            "the Step 1 solution <= v_max",
            st,
            "z3",
            _s(margin),
            det,
            cex,
            i,
            dur,
        )
    )
    t0 = time.perf_counter()
    ok = B0 <= v and B1 <= v
    cx = None
    if not ok:
        tw = Fraction(0) if B0 > v else D.dt
        Bw = control_bound_exact(D, i, tw)
        cx = {
            "t": fraction_str(tw),
            "bound": _s(Bw),
            "v_max": fraction_str(v),
            "excess": _s(Bw - v),
        }
    o = _exact_obl(
        f"agent.{i}.control.endpoints",
        "condition:dmax:vmax:plan",
        f"agent {i}: the linear bound is <= v_max at the trapezoid endpoints t = 0 "
        f"({_s(B0)}) and t = dt ({_s(B1)})",
        ok,
        margin,
        f"exact arithmetic in Q(sqrt({D.nmax}))",
        cx,
        i,
    )
    o.seconds = time.perf_counter() - t0
    out.append(o)


def corollary_D(D: Design, i: str, dps: int = 30):  # noqa: ANN201
    """(D, D', exact sign at 0) of D(t) = bound(t) - v_max for a zeta rule of Corollary 5.3."""
    b, d = D.spec.bounds, D.spec.design
    a = D.agents[i]
    z = a.zeta
    K = D.bounds.K

    def Dfun(T):  # noqa: ANN001, ANN202
        with ivdps(dps):
            Ki, dt, dm = K.interval(dps), iv_frac(D.dt), iv_frac(D.dmax)
            v, L2 = iv_frac(b.vmax), iv_frac(b.L2)
            shrink = dm * (dt - T) / (2 * dt)
            beta = shrink + iv_frac(d.lambda_high) * v * T
            return (
                Ki * (iv_frac(a.cM) * T + beta)
                + L2 * (shrink + v * z.Z_iv(T, dps))
                + dm / (2 * dt)
                + v * (iv_frac(d.lambda_low) + z.xi_iv(T, dps))
                - v
            )

    def dDfun(T):  # noqa: ANN001, ANN202
        with ivdps(dps):
            Ki, dt, dm = K.interval(dps), iv_frac(D.dt), iv_frac(D.dmax)
            v, L2 = iv_frac(b.vmax), iv_frac(b.L2)
            return (
                Ki * (iv_frac(a.cM) - dm / (2 * dt) + iv_frac(d.lambda_high) * v)
                + L2 * (-dm / (2 * dt) + v * (iv_frac(d.lambda_low) + z.xi_iv(T, dps)))
                + v * z.dxi_iv(T, dps)
            )

    def exact_at(t: Fraction) -> int | None:
        dm, dt, v = D.dmax, D.dt, b.vmax
        if t == 0:
            val = K * (dm / 2) + b.L2 * dm / 2 + dm / (2 * dt) + v * d.lambda_low + z.xi0() * v - v
            return val.sign()
        if z.kind not in ("zero", "const"):
            return None  # Z_i(t) has a logarithm: no exact value
        xc = z.xi0()
        shrink = dm * (dt - t) / (2 * dt)
        val = (
            K * (a.cM * t + shrink + d.lambda_high * v * t)
            + b.L2 * (shrink + v * (xc + d.lambda_low) * t)
            + dm / (2 * dt)
            + v * (d.lambda_low + xc)
            - v
        )
        return val.sign()

    return Dfun, dDfun, exact_at


def corollary_control(D: Design, i: str, out: list[Obligation]) -> None:
    t0 = time.perf_counter()
    Dfun, dDfun, exact_at = corollary_D(D, i)
    res = prove_nonpositive(Dfun, dDfun, Fraction(0), D.dt, exact_at=exact_at)
    dur = time.perf_counter() - t0
    z = D.agents[i].zeta
    cex = None
    if res.status == REFUTED:
        from .proofs_support import independent_corollary_value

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
    out.append(
        Obligation(
            f"agent.{i}.control",
            "controler:consistency",
            f"agent {i}: sup over [0, dt] of the worst-case |k_1 + k_2 + k_3| with zeta rule "
            f"'{z.rule}' <= v_max (the L2 term uses int_0^t zeta, not t zeta(t))",
            res.status,
            "interval",
            None
            if res.upper is None
            else dec_ceil(-res.upper if res.upper < 0 else Fraction(0), 17),
            f"branch-and-bound with monotonicity test, {res.boxes} boxes; xi_i is {shape}",
            cex,
            i,
            dur,
        )
    )


def hm_obligation(D: Design) -> Obligation:
    b, d = D.spec.bounds, D.spec.design
    m = d.m
    t0 = time.perf_counter()
    cm1 = d.cbar ** (m - 1)
    if m == 1:
        return Obligation(
            "Hm.bound",
            "function:Hm:bound",
            "H_1(t) = M t <= M t",
            PROVED,
            "exact",
            "0",
            "H_1 is M t",
            seconds=0.0,
        )
    K = D.bounds.K

    def Dfun(T):  # noqa: ANN001, ANN202
        return (
            H_interval(m, T, K.interval(30), iv_frac(b.L2), iv_frac(b.M)) - iv_frac(cm1 * b.M) * T
        )

    def dDfun(T):  # noqa: ANN001, ANN202
        Ki = K.interval(30)
        return (
            Ki * H_interval(m - 1, T, Ki, iv_frac(b.L2), iv_frac(b.M))
            + iv_frac(b.L2) * H_interval(m, T, Ki, iv_frac(b.L2), iv_frac(b.M))
            - iv_frac(cm1 * b.M)
        )

    res = prove_nonpositive(
        Dfun, dDfun, Fraction(0), D.dt, exact_at=lambda t: 0 if t == 0 else None
    )
    return Obligation(
        "Hm.bound",
        "function:Hm:bound",
        f"H_{m}(t) <= cbar^{m - 1} M t on [0, dt] (dt < t_bar), so alpha = cbar^(m-1) "
        "M t satisfies (alpha:property) via (neighbor:rt:deviation)",
        res.status,
        "interval",
        None if res.upper is None else dec_ceil(-res.upper, 17) if res.upper < 0 else "0",
        f"series enclosure of H_m, branch-and-bound, {res.boxes} boxes",
        None if res.witness is None else {"t": fraction_str(res.witness)},
        seconds=time.perf_counter() - t0,
    )
