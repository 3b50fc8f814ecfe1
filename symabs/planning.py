"""The planning profile zeta_i of Theorem 5.1 and Corollaries 5.3/5.6.

``zeta_i`` scales the planning term k_3 = zeta_i(t) w_i (feedback:ki3:plan);
``Z_i(t) = int_0^t zeta_i`` and the reachable radius is r_i = v_max Z_i(dt)
(distance:r).  Three rules:

* ``"theorem"``: zeta_i = lambda_low (zeta:selection).
* ``"corollary-paper"``: the literal (zeta:selection:2), (xi:dfn):
  xi_i(t) = min{lambda_high - lambda_low, (A^L (dt - t) + A^R_i t) / (dt v_max (1 + t))}.
* ``"corollary"``: the corrected rule (docs/errata.md): the denominator is
  ``1 + L2 t`` and xi_i must be nondecreasing (the proof bounds
  ``int_0^t zeta_i`` by ``t zeta_i(t)``).  When the fraction is nondecreasing
  (A^R_i >= A^L (1 + L2 dt)) it is the paper's formula with ``1 + L2 t``;
  otherwise the constant min{lambda_high - lambda_low, A^R_i/(v_max (1 + L2 dt))}.

All constants are exact surds; interval enclosures use mpmath.iv.
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction

import numpy as np
from mpmath import iv

from .exact import Surd
from .roots import iv_frac, ivdps

__all__ = ["Zeta", "make_zeta"]


def _ivs(x: Surd | Fraction, dps: int):  # noqa: ANN202
    return x.interval(dps) if isinstance(x, Surd) else iv_frac(x)


@dataclass(frozen=True)
class Zeta:
    """zeta_i = lambda_low + xi_i with xi_i = min{cap, phi} (kind "frac") or a constant.

    phi(t) = (a + b t) / (v (1 + L t)).
    """

    rule: str
    lam: Fraction
    cap: Fraction
    vmax: Fraction
    dt: Fraction
    kind: str  # "zero", "const", "frac"
    const: Surd | None = None
    a: Surd | None = None
    b: Surd | None = None
    L: Fraction = Fraction(1)
    increasing: bool = True
    t_cross: Surd | None = None  # where phi meets cap (inside (0, dt)), else None
    cap_from_start: bool = False

    # -- exact ------------------------------------------------------------
    def xi0(self) -> Surd:
        """xi_i(0), exactly."""
        if self.kind == "zero":
            return Surd.of(0, 1)
        if self.kind == "const":
            return self.const  # type: ignore[return-value]
        phi0 = self.a / self.vmax  # type: ignore[operator]
        return phi0 if phi0 <= self.cap else Surd.of(self.cap, phi0.n)

    def is_nondecreasing(self) -> bool:
        return self.kind in ("zero", "const") or self.increasing

    def sup_exact(self) -> Surd:
        """An exact upper bound of zeta_i on [0, dt] (attained: xi_i is monotone)."""
        lam = Surd.of(self.lam, 1)
        if self.kind == "zero":
            return lam
        if self.kind == "const":
            return self.const + self.lam  # type: ignore[operator]
        n = self.a.n  # type: ignore[union-attr]
        capS = Surd.of(self.cap, n)
        if self.cap_from_start:
            return capS + self.lam
        dt = self.dt
        phi0 = self.a / self.vmax  # type: ignore[operator]
        phi1 = (self.a + self.b * dt) / (self.vmax * (1 + self.L * dt))  # type: ignore[operator]
        top = phi0 if phi0 >= phi1 else phi1
        return (top if top <= capS else capS) + self.lam

    # -- intervals ----------------------------------------------------------
    def phi_iv(self, t, dps: int = 30):  # noqa: ANN001, ANN201
        with ivdps(dps):
            a, b = _ivs(self.a, dps), _ivs(self.b, dps)
            return (a + b * t) / (iv_frac(self.vmax) * (1 + iv_frac(self.L) * t))

    def xi_iv(self, t, dps: int = 30):  # noqa: ANN001, ANN201
        """Enclosure of xi_i over the interval t (xi_i is monotone)."""
        with ivdps(dps):
            if self.kind == "zero":
                return iv.mpf(0)
            if self.kind == "const":
                return _ivs(self.const, dps)
            lo, hi = iv.mpf(t.a), iv.mpf(t.b)
            vals = [self._min_cap(self.phi_iv(x, dps), dps) for x in (lo, hi)]
            return iv.mpf([min(v.a for v in vals), max(v.b for v in vals)])

    def _min_cap(self, p, dps):  # noqa: ANN001, ANN202
        c = iv_frac(self.cap)
        return iv.mpf([min(p.a, c.a), min(p.b, c.b)])

    def dxi_iv(self, t, dps: int = 30):  # noqa: ANN001, ANN201
        """Enclosure of the (one-sided) derivatives of xi_i over t."""
        with ivdps(dps):
            if self.kind in ("zero", "const"):
                return iv.mpf(0)
            a, b, L, v = _ivs(self.a, dps), _ivs(self.b, dps), iv_frac(self.L), iv_frac(self.vmax)
            d = (b - a * L) / (v * (1 + L * t) ** 2)
            p = self.phi_iv(t, dps)
            c = iv_frac(self.cap)
            if p.a >= c.b:
                return iv.mpf(0)
            if p.b < c.a:
                return d
            return iv.mpf([min(0, d.a), max(0, d.b)])

    def _Phi(self, t, dps):  # noqa: ANN001, ANN202
        a, b, L, v = _ivs(self.a, dps), _ivs(self.b, dps), iv_frac(self.L), iv_frac(self.vmax)
        return ((b / L) * t + (a - b / L) / L * iv.log(1 + L * t)) / v

    def int_xi_point(self, t, dps: int = 30):  # noqa: ANN001, ANN201
        """Enclosure of int_0^t xi_i at a point (t a thin interval or Fraction)."""
        with ivdps(dps):
            t = iv_frac(t) if isinstance(t, Fraction | int) else t
            if self.kind == "zero":
                return iv.mpf(0)
            if self.kind == "const":
                return _ivs(self.const, dps) * t
            c = iv_frac(self.cap)
            if self.cap_from_start:
                return c * t
            if self.t_cross is None:
                return self._Phi(t, dps)
            tc = self.t_cross.interval(dps)
            cand = []
            if self.increasing:
                if t.a <= tc.b:
                    cand.append(self._Phi(t, dps))
                if t.b >= tc.a:
                    cand.append(self._Phi(tc, dps) + c * (t - tc))
            else:
                if t.a <= tc.b:
                    cand.append(c * t)
                if t.b >= tc.a:
                    cand.append(c * tc + self._Phi(t, dps) - self._Phi(tc, dps))
            return iv.mpf([min(x.a for x in cand), max(x.b for x in cand)])

    def int_xi_iv(self, t, dps: int = 30):  # noqa: ANN001, ANN201
        """Enclosure of int_0^s xi_i for s in the interval t (nondecreasing in s)."""
        with ivdps(dps):
            lo = self.int_xi_point(iv.mpf(t.a), dps)
            hi = self.int_xi_point(iv.mpf(t.b), dps)
            return iv.mpf([lo.a, hi.b])

    def Z_iv(self, t, dps: int = 30):  # noqa: ANN001, ANN201
        """Enclosure of Z_i(s) = int_0^s zeta_i for s in t."""
        with ivdps(dps):
            return iv_frac(self.lam) * t + self.int_xi_iv(t, dps)

    def radius_iv(self, dps: int = 30):  # noqa: ANN201
        """Enclosure of r_i = v_max Z_i(dt) (distance:r)."""
        with ivdps(dps):
            return iv_frac(self.vmax) * self.Z_iv(iv_frac(self.dt), dps)

    def radius_exact(self) -> Fraction | None:
        """r_i exactly when it is rational (rules "theorem" and constant xi)."""
        if self.kind == "zero":
            return self.vmax * self.lam * self.dt
        if self.kind == "const" and self.const is not None and self.const.is_rational():
            return self.vmax * (self.lam + self.const.rational()) * self.dt
        return None

    def radius_lower(self, dps: int = 30) -> Fraction:
        """A rational lower bound of r_i (exact when r_i is rational)."""
        r = self.radius_exact()
        if r is not None:
            return r
        from .roots import frac_of_mpf

        return frac_of_mpf(self.radius_iv(dps).a)

    # -- floats (simulation) -------------------------------------------------
    def zeta_float(self, t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        if self.kind == "zero":
            return np.full_like(t, float(self.lam))
        if self.kind == "const":
            return np.full_like(t, float(self.lam) + float(self.const))  # type: ignore[arg-type]
        phi = (float(self.a) + float(self.b) * t) / (float(self.vmax) * (1 + float(self.L) * t))
        return float(self.lam) + np.minimum(float(self.cap), phi)


def make_zeta(
    rule: str,
    lam: Fraction,
    lam_high: Fraction,
    vmax: Fraction,
    dt: Fraction,
    A_left: Surd | None = None,
    A_right: Surd | None = None,
    L2: Fraction | None = None,
) -> Zeta:
    """Build zeta_i for a rule of :data:`symabs.spec.ZETA_RULES`."""
    cap = Fraction(lam_high) - Fraction(lam)
    base = dict(rule=rule, lam=Fraction(lam), cap=cap, vmax=Fraction(vmax), dt=Fraction(dt))
    if rule == "theorem" or cap == 0:
        return Zeta(kind="zero", **base)
    assert A_left is not None and A_right is not None and L2 is not None
    if A_left.sign() < 0 or A_right.sign() < 0:
        # outside (dmax:interval) Corollary 5.3 does not apply (A^L, A^R_i >= 0 fail):
        # no enlargement, zeta_i = lambda_low; the obligation agent.i.corollary reports it
        return Zeta(kind="zero", **{**base, "rule": rule + " (not applicable: A^L or A^R_i < 0)"})
    a = A_left
    b = (A_right - A_left) / Fraction(dt)
    L = Fraction(1) if rule == "corollary-paper" else Fraction(L2)
    increasing = (b - a * L).sign() >= 0
    if rule == "corollary" and not increasing:
        c = A_right / (Fraction(vmax) * (1 + Fraction(L2) * Fraction(dt)))
        capS = Surd.of(cap, c.n)
        return Zeta(kind="const", const=c if c <= capS else capS, **base)
    v = Fraction(vmax)
    phi0 = a / v
    phi1 = (a + b * Fraction(dt)) / (v * (1 + L * Fraction(dt)))
    capS = Surd.of(cap, a.n)
    t_cross = None
    cap_from_start = False
    if increasing:
        if phi0 >= capS:
            cap_from_start = True
        elif phi1 > capS:
            t_cross = (cap * v - a) / (b - cap * v * L)
    else:
        if phi1 >= capS:
            cap_from_start = True
        elif phi0 > capS:
            t_cross = (cap * v - a) / (b - cap * v * L)
    return Zeta(
        kind="frac",
        a=a,
        b=b,
        L=L,
        increasing=increasing,
        t_cross=t_cross,
        cap_from_start=cap_from_start,
        **base,
    )
