"""The worst-case control magnitude of the Consistency Condition (controler:consistency).

Along the exact solution of Step 1 of the proof of Theorem 5.1,
``x_i(t) = chi_i(t) + (1 - t/dt)(x_i0 - x_G) + w_i Z_i(t)`` with ``|w_i| <= v_max`` and
``Z_i(t) = int_0^t zeta_i``, the three terms of (feedback:ki) are bounded by the Lipschitz
constants (dynamics:bound1), (dynamics:bound2) and the disturbance tube (disturbance:bounds):

====================  =====================================================================
term                  bound at time t
====================  =====================================================================
``k1_neighbours``     L1 sqrt(N_max) (alpha_i(t) + beta(t)),  alpha_i(t) = c_i M t (alpha:dfn)
``k1_self``           L2 (d_max (dt - t)/(2 dt) + v_max Z_i(t))
``k2``                d_max / (2 dt)                                       (ki2:bound)
``k3``                v_max zeta_i(t)                                      (ki3:bound:plan)
====================  =====================================================================

and (controler:consistency) holds when their sum stays ``<= v_max`` on [0, dt].  This is
the one place the bound is written: :class:`ControlBound` works with any number type that
supports ``+ - * /`` -- exact :class:`~symabs.core.exact.Surd` and Fractions (decisions),
``mpmath.iv`` intervals (branch-and-bound), numpy arrays (figures, the falsifier's report) and
sympy symbols (derivations).  The z3 encoding in :mod:`symabs.certify.consistency` and
``independent_corollary_value`` in :mod:`symabs.certify.proofs_support` are written independently on
purpose, as cross-checks.

Examples
--------
Section 6 (K = L1 sqrt(N_max) = 1, alpha = 0, dt = 3/14, d_max = 9/14, v_max = 5,
lambda_low = 2/5, lambda_high = 9/10): with zeta_i = lambda_low the bound is linear in t,
29/7 = 4.14... at t = 0 and 137/28 = 4.89... at t = dt, both <= v_max = 5.

>>> from fractions import Fraction as F
>>> cb = ControlBound(K=F(1), L2=F(1), cM=F(0), dt=F(3, 14), dmax=F(9, 14), vmax=F(5),
...                   lam_high=F(9, 10))
>>> lam = F(2, 5)
>>> cb.value(F(0), lam, F(0)), cb.value(F(3, 14), lam, lam * F(3, 14))
(Fraction(29, 7), Fraction(137, 28))
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, fields
from typing import Any

from .bounds import beta

__all__ = ["ControlBound", "TERMS"]

TERMS = ("k1_neighbours", "k1_self", "k2", "k3")


@dataclass(frozen=True)
class ControlBound:
    """The worst-case |k_1 + k_2 + k_3| of (controler:consistency) for one agent.

    Parameters
    ----------
    K : L1 sqrt(N_max), the Lipschitz factor of the neighbour deviation (dynamics:bound1).
    L2 : the Lipschitz constant in the agent's own state (dynamics:bound2).
    cM : the slope c_i M of alpha_i(t) = c_i M t (alpha:dfn); 0 under Lemma 3.7.
    dt, dmax, vmax, lam_high : time step, cell diameter, input bound, lambda_high.
    """

    K: Any
    L2: Any
    cM: Any
    dt: Any
    dmax: Any
    vmax: Any
    lam_high: Any

    def convert(self, f: Callable[[Any], Any]) -> ControlBound:
        """The same bound with every constant mapped by ``f`` (e.g. to intervals or floats)."""
        return ControlBound(**{x.name: f(getattr(self, x.name)) for x in fields(self)})

    def shrink(self, t: Any) -> Any:
        """d_max (dt - t) / (2 dt): the bound on (1 - t/dt)|x_i0 - x_G| (reference:points)."""
        return self.dmax * (self.dt - t) / (2 * self.dt)

    def terms(self, t: Any, zeta_t: Any, Z_t: Any) -> dict[str, Any]:
        """The four named terms at time t, given zeta_i(t) and Z_i(t) = int_0^t zeta_i."""
        return {
            "k1_neighbours": self.K
            * (self.cM * t + beta(t, self.dt, self.dmax, self.lam_high, self.vmax)),
            "k1_self": self.L2 * (self.shrink(t) + self.vmax * Z_t),
            "k2": self.dmax / (2 * self.dt),
            "k3": self.vmax * zeta_t,
        }

    def value(self, t: Any, zeta_t: Any, Z_t: Any) -> Any:
        """The sum of :meth:`terms`: the worst-case control magnitude at time t."""
        a, b, c, d = self.terms(t, zeta_t, Z_t).values()
        return a + b + c + d

    def excess(self, t: Any, zeta_t: Any, Z_t: Any) -> Any:
        """``value - v_max``; (controler:consistency) is ``excess <= 0`` on [0, dt]."""
        return self.value(t, zeta_t, Z_t) - self.vmax

    def slope(self, zeta_t: Any, dzeta_t: Any) -> Any:
        """d/dt of :meth:`value` where zeta_i is differentiable (Z_i' = zeta_i)."""
        half = self.dmax / (2 * self.dt)
        return (
            self.K * (self.cM - half + self.lam_high * self.vmax)
            + self.L2 * (-half + self.vmax * zeta_t)
            + self.vmax * dzeta_t
        )

    def affine_part(self) -> tuple[Any, Any]:
        """``(a0, a1)`` with value(t) = a0 + a1 t + L2 v_max Z_i(t) + v_max zeta_i(t)."""
        a0 = self.K * self.dmax / 2 + self.L2 * self.dmax / 2 + self.dmax / (2 * self.dt)
        half = self.dmax / (2 * self.dt)
        a1 = self.K * (self.cM - half + self.lam_high * self.vmax) - self.L2 * half
        return a0, a1
