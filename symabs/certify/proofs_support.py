"""Symbolic facts shared by :mod:`symabs.certify.verify` and ``proofs/``.

* :func:`step1_solution_identity` -- Step 1 of the proof of Theorem 5.1 as a
  sympy identity: with k_1 cancelling f_i(x_i, d_j), the solution of
  (system:disturbances) is ``x_i(t) = chi_i(t) + (1 - t/dt)(x_i0 - x_G) + w_i Z(t)``
  with ``Z' = zeta_i``, ``Z(0) = 0``; it starts at x_i0 and ends at x_i'
  for w_i = (x_i' - chi_i(dt))/Z(dt) (xi:in:finalcell).
* :func:`independent_corollary_value` -- the corollary control bound minus
  v_max at a point, by high-precision quadrature of ``int_0^t zeta_i``
  (independent of the closed-form integral used by the prover).
"""

from __future__ import annotations

from fractions import Fraction
from functools import lru_cache
from typing import TYPE_CHECKING

import mpmath
import sympy as sp

from ..theory.profiles import ConstantZeta, FractionZeta

if TYPE_CHECKING:  # pragma: no cover
    from ..theory.design import Design

__all__ = ["step1_solution_identity", "independent_corollary_value", "fact_one_identity"]


@lru_cache(maxsize=1)
def step1_solution_identity() -> tuple[bool | None, str]:
    t, dt = sp.symbols("t dt", positive=True)
    x0, xG, xp, fx = sp.symbols("x0 x_G x_prime f_x")  # one component; f_x = f_i(x_i, d_j)
    chi, Z, zeta = sp.Function("chi"), sp.Function("Z"), sp.Function("zeta")
    w = (xp - chi(dt)) / Z(dt)
    x = chi(t) + (1 - t / dt) * (x0 - xG) + w * Z(t)
    # (system:disturbances) with (feedback:ki): f + [f(chi, chi_j) - f] + (xG - x0)/dt + zeta w
    rhs = fx + (sp.Derivative(chi(t), t) - fx) + (xG - x0) / dt + zeta(t) * w
    ode = (sp.diff(x, t) - rhs).subs(sp.Derivative(Z(t), t), zeta(t))
    start = sp.expand(x.subs(t, 0).subs({chi(0): xG, Z(0): 0}) - x0)
    end = sp.cancel(sp.together(x.subs(t, dt) - xp))
    # None (undecided, a claim's *unknown*) when sympy does not reduce a side to 0
    ok = True if sp.expand(ode) == 0 and start == 0 and end == 0 else None
    return ok, (
        "sympy: d/dt x_i - (f_i + k_1 + k_2 + k_3) = 0, x_i(0) = x_i0, "
        "x_i(dt) = x_i' (Step 1 of the proof of Theorem 5.1)"
    )


@lru_cache(maxsize=1)
def fact_one_identity() -> bool | None:
    """Fact I's integration by parts for an arbitrary C^1 function lambda with lambda(a) = 0:
    F(t) = lambda(t) + int_a^t lambda mu e^{mu(t-s)} ds - int_a^t e^{mu(t-s)} lambda'(s) ds
    satisfies F(a) = 0 and F' = mu F (sympy, Leibniz rule), hence F = 0.  None (undecided)
    when sympy does not reduce both to 0: the functions are arbitrary, so nothing refutes."""
    t, s, a, mu = sp.symbols("t s a mu", positive=True)
    lam = sp.Function("lam")
    F = (
        lam(t)
        + sp.Integral(lam(s) * mu * sp.exp(mu * (t - s)), (s, a, t))
        - sp.Integral(sp.exp(mu * (t - s)) * sp.diff(lam(s), s), (s, a, t))
    )
    ode = sp.simplify(sp.diff(F, t) - mu * F)
    start = sp.simplify(F.subs(t, a).doit()).subs(lam(a), 0)
    return True if ode == 0 and start == 0 else None


def independent_corollary_value(D: Design, i: str, t: Fraction) -> str | None:
    """Bound(t) - v_max for agent i at a rational t, by 40-digit quadrature."""
    b, d = D.constants, D.parameters
    z = D.agents[i].zeta
    with mpmath.workdps(40):
        q = lambda x: mpmath.mpf(Fraction(x).numerator) / Fraction(x).denominator  # noqa: E731
        K = q(D.bounds.L1) * mpmath.sqrt(max(D.nmax, 0))  # the design's (certified) constants
        v, dt, dm, L2 = q(b.vmax), q(D.dt), q(D.dmax), q(D.bounds.L2)
        lam, cap = q(z.lam), q(z.cap)

        def xi(s):
            if isinstance(z, ConstantZeta):  # also ZeroZeta: xi = 0
                return mpmath.mpf(float(z.xi)) if not z.xi.is_rational() else q(z.xi.rational())
            assert isinstance(z, FractionZeta)
            a_ = q(z.a.a) + q(z.a.b) * mpmath.sqrt(z.a.n)
            b_ = q(z.b.a) + q(z.b.b) * mpmath.sqrt(z.b.n)
            return min(cap, (a_ + b_ * s) / (v * (1 + q(z.L) * s)))

        T = q(t)
        pts = [0, T]
        if isinstance(z, FractionZeta) and z.t_cross is not None:
            tc = q(z.t_cross.a) + q(z.t_cross.b) * mpmath.sqrt(z.t_cross.n)
            if 0 < tc < T:
                pts = [0, tc, T]
        integral = mpmath.quad(xi, pts) if T > 0 else mpmath.mpf(0)
        shrink = dm * (dt - T) / (2 * dt)
        beta = shrink + q(d.lambda_high) * v * T
        Z = lam * T + integral
        val = (
            K * (q(D.agents[i].cM) * T + beta)
            + L2 * (shrink + v * Z)
            + dm / (2 * dt)
            + v * (lam + xi(T))
            - v
        )
        return mpmath.nstr(val, 25)
