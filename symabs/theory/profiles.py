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

import math
from dataclasses import dataclass
from fractions import Fraction
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

import numpy as np
from mpmath import iv

from ..core.display import one_line
from ..core.exact import Surd, frac_of_mpf, fraction_str, iv_frac, ivdps

if TYPE_CHECKING:
    from .control_bound import ControlBound

__all__ = [
    "Zeta",
    "ConstantZeta",
    "ZeroZeta",
    "FractionZeta",
    "OptimalZeta",
    "make_zeta",
    "optimal_zeta",
]

#: an mpmath interval (``mpmath.iv.mpf``; mpmath has no type information)
Interval = Any


def _ivs(x: Surd | Fraction, dps: int) -> Interval:
    return x.interval(dps) if isinstance(x, Surd) else iv_frac(x)


@runtime_checkable
class Zeta(Protocol):
    """A planning profile zeta_i = lambda_low + xi_i on [0, dt] (zeta:selection,
    zeta:selection:2): what the design, the obligations, the Post rule and the figures use.

    The implementations: :class:`ZeroZeta` (xi_i = 0, Theorem 5.1), :class:`ConstantZeta`
    (a constant xi_i, the corrected corollary when the fraction decreases),
    :class:`FractionZeta` (xi_i = min{cap, phi}, Corollary 5.3) and :class:`OptimalZeta`
    (beyond the paper).  ``constant_xi`` says whether Z_i(t) = (lambda_low + xi_i) t has an
    exact value at every rational t.

    Examples
    --------
    >>> z = make_zeta("theorem", Fraction(1, 2), Fraction(1), Fraction(5), Fraction(1, 10))
    >>> isinstance(z, Zeta), type(z).__name__, z.radius_exact()
    (True, 'ZeroZeta', Fraction(1, 4))
    """

    @property
    def rule(self) -> str: ...
    @property
    def lam(self) -> Fraction: ...
    @property
    def cap(self) -> Fraction: ...
    @property
    def vmax(self) -> Fraction: ...
    @property
    def dt(self) -> Fraction: ...
    @property
    def constant_xi(self) -> bool: ...
    def xi0(self) -> Surd: ...
    def is_nondecreasing(self) -> bool: ...
    def sup_exact(self) -> Surd: ...
    def xi_iv(self, t: Interval, dps: int = 30) -> Interval: ...
    def dxi_iv(self, t: Interval, dps: int = 30) -> Interval: ...
    def Z_iv(self, t: Interval, dps: int = 30) -> Interval: ...
    def radius_iv(self, dps: int = 30) -> Interval: ...
    def radius_exact(self) -> Fraction | None: ...
    def radius_lower(self, dps: int = 30) -> Fraction: ...
    def Z_iv_point(self, t: Fraction) -> tuple[float, float]: ...
    def zeta_iv_point(self, t: Fraction) -> tuple[float, float]: ...
    def zeta_float(self, t: np.ndarray) -> np.ndarray: ...
    def Z_float(self, t: np.ndarray) -> np.ndarray: ...


@dataclass(frozen=True)
class _Profile:
    """What every profile shares: its parameters and the radius r_i = v_max Z_i(dt)
    (distance:r) from the enclosure of Z_i."""

    rule: str
    lam: Fraction
    cap: Fraction
    vmax: Fraction
    dt: Fraction

    def __repr__(self) -> str:
        parts = [f"rule {self.rule}", type(self).__name__, f"lambda_low={fraction_str(self.lam)}"]
        return one_line(
            "Zeta", [*parts, f"cap={fraction_str(self.cap)}", f"dt={fraction_str(self.dt)}"]
        )

    def Z_iv(self, t: Interval, dps: int = 30) -> Interval:  # pragma: no cover - abstract
        raise NotImplementedError

    def xi_iv(self, t: Interval, dps: int = 30) -> Interval:  # pragma: no cover - abstract
        raise NotImplementedError

    def radius_exact(self) -> Fraction | None:
        return None

    def radius_iv(self, dps: int = 30) -> Interval:
        """Enclosure of r_i = v_max Z_i(dt) (distance:r)."""
        with ivdps(dps):
            return iv_frac(self.vmax) * self.Z_iv(iv_frac(self.dt), dps)

    def radius_lower(self, dps: int = 30) -> Fraction:
        """A rational lower bound of r_i (exact when r_i is rational)."""
        r = self.radius_exact()
        if r is not None:
            return r
        return frac_of_mpf(iv.mpf(self.radius_iv(dps).a))

    def Z_iv_point(self, t: Fraction) -> tuple[float, float]:
        """A float enclosure (lo, hi) of Z_i(t) at a rational t (outward)."""
        return _floats(self.Z_iv(iv_frac(Fraction(t))))

    def zeta_iv_point(self, t: Fraction) -> tuple[float, float]:
        """A float enclosure (lo, hi) of zeta_i(t) at a rational t (outward)."""
        with ivdps(30):
            e = iv_frac(self.lam) + self.xi_iv(iv_frac(Fraction(t)))
        return _floats(e)


@dataclass(frozen=True)
class ConstantZeta(_Profile):
    """zeta_i = lambda_low + xi with a constant xi >= 0 (an exact surd): Z_i(t) =
    (lambda_low + xi) t exactly."""

    xi: Surd = Surd(Fraction(0), Fraction(0), 1)

    @property
    def constant_xi(self) -> bool:
        return True

    def xi0(self) -> Surd:
        """xi_i(0), exactly."""
        return self.xi

    def is_nondecreasing(self) -> bool:
        return True

    def sup_exact(self) -> Surd:
        """An exact upper bound of zeta_i on [0, dt] (attained: zeta_i is constant)."""
        return self.xi + self.lam

    def xi_iv(self, t: Interval, dps: int = 30) -> Interval:
        with ivdps(dps):
            return _ivs(self.xi, dps)

    def dxi_iv(self, t: Interval, dps: int = 30) -> Interval:
        return iv.mpf(0)

    def Z_iv(self, t: Interval, dps: int = 30) -> Interval:
        """Enclosure of Z_i(s) = (lambda_low + xi) s for s in t."""
        with ivdps(dps):
            return iv_frac(self.lam) * t + _ivs(self.xi, dps) * t

    def radius_exact(self) -> Fraction | None:
        """r_i = v_max (lambda_low + xi) dt exactly when xi is rational."""
        if not self.xi.is_rational():
            return None
        return self.vmax * (self.lam + self.xi.rational()) * self.dt

    def zeta_float(self, t: np.ndarray) -> np.ndarray:
        return np.full_like(np.asarray(t, dtype=float), float(self.lam) + float(self.xi))

    def Z_float(self, t: np.ndarray) -> np.ndarray:
        """Z_i(t) in floats (for simulation and figures; not a decision)."""
        t = np.asarray(t, dtype=float)
        return self.zeta_float(t) * t


@dataclass(frozen=True)
class ZeroZeta(ConstantZeta):
    """zeta_i = lambda_low (zeta:selection): xi_i = 0, the profile of Theorem 5.1 (and of a
    rule that does not apply or is infeasible: ``rule`` says which)."""

    def __post_init__(self) -> None:
        if self.xi != 0:
            raise ValueError(f"ZeroZeta has xi = 0, not {self.xi}")


@dataclass(frozen=True)
class FractionZeta(_Profile):
    """zeta_i = lambda_low + xi_i, xi_i = min{cap, phi}, phi(t) = (a + b t)/(v (1 + L t))
    (zeta:selection:2, xi:dfn; L = L2 in the corrected rule, docs/errata.md).

    ``t_cross`` is where phi meets cap inside (0, dt) (else None); ``cap_from_start``: xi_i
    is the cap on all of [0, dt].
    """

    a: Surd = Surd(Fraction(0), Fraction(0), 1)
    b: Surd = Surd(Fraction(0), Fraction(0), 1)
    L: Fraction = Fraction(1)
    increasing: bool = True
    t_cross: Surd | None = None
    cap_from_start: bool = False

    @property
    def constant_xi(self) -> bool:
        return False

    # -- exact ------------------------------------------------------------
    def xi0(self) -> Surd:
        """xi_i(0), exactly."""
        phi0 = self.a / self.vmax
        return phi0 if phi0 <= self.cap else Surd.of(self.cap, phi0.n)

    def is_nondecreasing(self) -> bool:
        return self.increasing

    def sup_exact(self) -> Surd:
        """An exact upper bound of zeta_i on [0, dt] (attained: xi_i is monotone)."""
        capS = Surd.of(self.cap, self.a.n)
        if self.cap_from_start:
            return capS + self.lam
        dt = self.dt
        phi0 = self.a / self.vmax
        phi1 = (self.a + self.b * dt) / (self.vmax * (1 + self.L * dt))
        top = phi0 if phi0 >= phi1 else phi1
        return (top if top <= capS else capS) + self.lam

    # -- intervals ----------------------------------------------------------
    def phi_iv(self, t: Interval, dps: int = 30) -> Interval:
        with ivdps(dps):
            a, b = _ivs(self.a, dps), _ivs(self.b, dps)
            return (a + b * t) / (iv_frac(self.vmax) * (1 + iv_frac(self.L) * t))

    def xi_iv(self, t: Interval, dps: int = 30) -> Interval:
        """Enclosure of xi_i over the interval t (xi_i is monotone)."""
        with ivdps(dps):
            lo, hi = iv.mpf(t.a), iv.mpf(t.b)
            vals = [self._min_cap(self.phi_iv(x, dps)) for x in (lo, hi)]
            return iv.mpf([min(v.a for v in vals), max(v.b for v in vals)])

    def _min_cap(self, p: Interval) -> Interval:
        c = iv_frac(self.cap)
        return iv.mpf([min(p.a, c.a), min(p.b, c.b)])

    def dxi_iv(self, t: Interval, dps: int = 30) -> Interval:
        """Enclosure of the (one-sided) derivatives of xi_i over t."""
        with ivdps(dps):
            a, b, L, v = _ivs(self.a, dps), _ivs(self.b, dps), iv_frac(self.L), iv_frac(self.vmax)
            d = (b - a * L) / (v * (1 + L * t) ** 2)
            p = self.phi_iv(t, dps)
            c = iv_frac(self.cap)
            if p.a >= c.b:
                return iv.mpf(0)
            if p.b < c.a:
                return d
            return iv.mpf([min(0, d.a), max(0, d.b)])

    def _Phi(self, t: Interval, dps: int) -> Interval:
        a, b, L, v = _ivs(self.a, dps), _ivs(self.b, dps), iv_frac(self.L), iv_frac(self.vmax)
        return ((b / L) * t + (a - b / L) / L * iv.log(1 + L * t)) / v

    def int_xi_point(self, t: Interval | Fraction | int, dps: int = 30) -> Interval:
        """Enclosure of int_0^t xi_i at a point (t a thin interval or Fraction)."""
        with ivdps(dps):
            t = iv_frac(Fraction(t)) if isinstance(t, Fraction | int) else t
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

    def int_xi_iv(self, t: Interval, dps: int = 30) -> Interval:
        """Enclosure of int_0^s xi_i for s in the interval t (nondecreasing in s)."""
        with ivdps(dps):
            lo = self.int_xi_point(iv.mpf(t.a), dps)
            hi = self.int_xi_point(iv.mpf(t.b), dps)
            return iv.mpf([lo.a, hi.b])

    def Z_iv(self, t: Interval, dps: int = 30) -> Interval:
        """Enclosure of Z_i(s) = int_0^s zeta_i for s in t."""
        with ivdps(dps):
            return iv_frac(self.lam) * t + self.int_xi_iv(t, dps)

    # -- floats (simulation) -------------------------------------------------
    def zeta_float(self, t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        phi = (float(self.a) + float(self.b) * t) / (float(self.vmax) * (1 + float(self.L) * t))
        return float(self.lam) + np.minimum(float(self.cap), phi)

    def Z_float(self, t: np.ndarray) -> np.ndarray:
        """Z_i(t) = int_0^t zeta_i in floats (for simulation and figures; not a decision)."""
        t = np.asarray(t, dtype=float)
        out = np.empty_like(t)
        for k, tk in enumerate(t.ravel()):
            out.flat[k] = float(self.Z_iv(iv_frac(Fraction(tk))).mid)
        return out


def _floats(e: Interval) -> tuple[float, float]:
    """Outward float endpoints of an mpmath interval."""
    lo, hi = frac_of_mpf(iv.mpf(e.a)), frac_of_mpf(iv.mpf(e.b))
    flo, fhi = float(lo), float(hi)
    if Fraction(flo) > lo:
        flo = math.nextafter(flo, -math.inf)
    if Fraction(fhi) < hi:
        fhi = math.nextafter(fhi, math.inf)
    return flo, fhi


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
    """Build zeta_i for a rule of :data:`symabs.spec.model.ZETA_RULES`."""
    cap = Fraction(lam_high) - Fraction(lam)
    lam, vmax, dt = Fraction(lam), Fraction(vmax), Fraction(dt)
    if rule == "theorem" or cap == 0:
        return ZeroZeta(rule, lam, cap, vmax, dt)
    assert A_left is not None and A_right is not None and L2 is not None
    if A_left.sign() < 0 or A_right.sign() < 0:
        # outside (dmax:interval) Corollary 5.3 does not apply (A^L, A^R_i >= 0 fail):
        # no enlargement, zeta_i = lambda_low; the obligation agent.i.corollary reports it
        return ZeroZeta(rule + " (not applicable: A^L or A^R_i < 0)", lam, cap, vmax, dt)
    a = A_left
    b = (A_right - A_left) / dt
    L = Fraction(1) if rule == "corollary-paper" else Fraction(L2)
    increasing = (b - a * L).sign() >= 0
    if rule == "corollary" and not increasing:
        c = A_right / (vmax * (1 + Fraction(L2) * dt))
        capS = Surd.of(cap, c.n)
        return ConstantZeta(rule, lam, cap, vmax, dt, xi=c if c <= capS else capS)
    phi0 = a / vmax
    phi1 = (a + b * dt) / (vmax * (1 + L * dt))
    capS = Surd.of(cap, a.n)
    t_cross = None
    cap_from_start = False
    if increasing:
        if phi0 >= capS:
            cap_from_start = True
        elif phi1 > capS:
            t_cross = (cap * vmax - a) / (b - cap * vmax * L)
    else:
        if phi1 >= capS:
            cap_from_start = True
        elif phi0 > capS:
            t_cross = (cap * vmax - a) / (b - cap * vmax * L)
    return FractionZeta(
        rule,
        lam,
        cap,
        vmax,
        dt,
        a=a,
        b=b,
        L=L,
        increasing=increasing,
        t_cross=t_cross,
        cap_from_start=cap_from_start,
    )


@dataclass(frozen=True)
class OptimalZeta(_Profile):
    """zeta = "optimal": the largest planning profile the control bound allows (beyond the
    paper).

    The worst-case control (controler:consistency) is ``a0 + a1 t + L2 v Z(t) + v zeta(t)``
    with Z = int_0^t zeta (:meth:`symabs.theory.control_bound.ControlBound.affine_part`).  The greedy
    profile ``zeta(t) = min{lambda_high, (v - eta - a0 - a1 t)/v - L2 Z(t)}`` keeps it at most
    ``v - eta``; by the comparison theorem for Z' <= phi(t, Z) (phi decreasing in Z) every
    admissible profile has a smaller Z(t), so r_i = v Z(dt) (distance:r) is the largest
    possible up to the safety margin eta = v/1000 that lets interval arithmetic prove the
    bound.  On each piece zeta solves zeta' = -a1/v - L2 zeta (unsaturated) or is
    lambda_high (saturated); zeta is monotone with at most one switch at ``t_c``.

    ``start_sat`` says whether the profile starts saturated; ``p`` = (v - eta - a0)/v is the
    unsaturated value at 0 and ``zinf`` = -a1/(L2 v) the fixed point of the unsaturated ODE.
    """

    L2: Fraction
    p: Surd
    zinf: Surd
    start_sat: bool

    @property
    def constant_xi(self) -> bool:
        return False

    # -- structure -----------------------------------------------------------
    @property
    def lam_high(self) -> Fraction:
        return self.lam + self.cap

    def switch_time_iv(self, dps: int = 30) -> Interval | None:
        """Enclosure of the switching time t_c (may lie beyond dt), or None."""
        with ivdps(dps):
            lh, L2 = iv_frac(self.lam_high), iv_frac(self.L2)
            p, zinf = self.p.interval(dps), self.zinf.interval(dps)
            if self.start_sat:
                if not self.zinf < self.lam_high:
                    return None
                return (p - lh) / (iv_frac(self.L2) * (lh - zinf))  # Z = lh t piece ends
            if not self.zinf > self.lam_high or not self.p < self.lam_high:
                return None
            return -iv.log((lh - zinf) / (p - zinf)) / L2

    def is_nondecreasing(self) -> bool:
        return (not self.start_sat) and not (self.zinf < self.p)

    def zeta_and_Z_iv(self, t: Interval, dps: int = 30) -> tuple[Interval, Interval]:
        """Enclosures of zeta(t) and Z(t) at a point (thin interval) t."""
        with ivdps(dps):
            lh, L2 = iv_frac(self.lam_high), iv_frac(self.L2)
            p, zinf = self.p.interval(dps), self.zinf.interval(dps)
            tc = self.switch_time_iv(dps)
            tc = iv.mpf(10) ** 9 if tc is None else tc

            def unsat(t1: Interval, z1: Interval, Z1: Interval) -> tuple[Interval, Interval]:
                e = iv.exp(-L2 * (t - t1))
                return zinf + (z1 - zinf) * e, Z1 + zinf * (t - t1) + (z1 - zinf) * (1 - e) / L2

            if self.start_sat:
                first = (lh, lh * t)
                second = unsat(tc, lh, lh * tc)
            else:
                first = unsat(iv.mpf(0), p, iv.mpf(0))
                Zc = zinf * tc + (p - zinf) * (1 - iv.exp(-L2 * tc)) / L2
                second = (lh, Zc + lh * (t - tc))
            if t.b < tc.a:
                return first
            if t.a > tc.b:
                return second
            return (
                iv.mpf([min(first[0].a, second[0].a), max(first[0].b, second[0].b)]),
                iv.mpf([min(first[1].a, second[1].a), max(first[1].b, second[1].b)]),
            )

    # -- the interface of Zeta --------------------------------------------------
    def xi0(self) -> Surd:
        return Surd.of(self.cap, self.p.n) if self.start_sat else self.p - self.lam

    def sup_exact(self) -> Surd:
        """An exact upper bound of zeta on [0, dt]: p if it only decreases, else lambda_high."""
        if not self.start_sat and self.zinf <= self.p:
            return self.p
        return Surd.of(self.lam_high, self.p.n)

    def xi_iv(self, t: Interval, dps: int = 30) -> Interval:
        with ivdps(dps):
            vals = [self.zeta_and_Z_iv(iv.mpf(x), dps)[0] for x in (t.a, t.b)]
            lo, hi = min(v.a for v in vals), max(v.b for v in vals)
            return iv.mpf([lo, hi]) - iv_frac(self.lam)

    def dxi_iv(self, t: Interval, dps: int = 30) -> Interval:
        with ivdps(dps):
            z = self.xi_iv(t, dps) + iv_frac(self.lam)
            d = -iv_frac(self.L2) * (z - self.zinf.interval(dps))
            return iv.mpf([min(0, d.a), max(0, d.b)])

    def Z_iv(self, t: Interval, dps: int = 30) -> Interval:
        with ivdps(dps):
            lo = self.zeta_and_Z_iv(iv.mpf(t.a), dps)[1]
            hi = self.zeta_and_Z_iv(iv.mpf(t.b), dps)[1]
            return iv.mpf([lo.a, hi.b])

    def zeta_iv_point(self, t: Fraction) -> tuple[float, float]:
        return _floats(self.zeta_and_Z_iv(iv_frac(Fraction(t)))[0])

    def zeta_float(self, t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        out = np.empty_like(t)
        for k, tk in enumerate(t.ravel()):
            out.flat[k] = float(self.zeta_and_Z_iv(iv_frac(Fraction(tk)))[0].mid)
        return out

    def Z_float(self, t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        out = np.empty_like(t)
        for k, tk in enumerate(t.ravel()):
            out.flat[k] = float(self.zeta_and_Z_iv(iv_frac(Fraction(tk)))[1].mid)
        return out


def optimal_zeta(cb: ControlBound, lam: Fraction, lam_high: Fraction, L2: Fraction) -> Zeta:
    """The greedy profile of :class:`OptimalZeta` for the exact control bound ``cb``, or the
    constant lambda_low (rule ``"optimal (infeasible ...)"``) when the greedy profile would
    leave [lambda_low, lambda_high] (zeta:and:lambdas)."""
    v, dt = Fraction(cb.vmax), Fraction(cb.dt)
    a0, a1 = cb.affine_part()
    n = a0.n if isinstance(a0, Surd) else 1
    a0, a1 = Surd.of(a0, n), Surd.of(a1, n)
    eta = v / 1000
    p = (v - eta - a0) / v
    zinf = -a1 / (Fraction(L2) * v)
    lam, cap = Fraction(lam), Fraction(lam_high) - Fraction(lam)
    z = OptimalZeta("optimal", lam, cap, v, dt, Fraction(L2), p, zinf, p >= lam_high)
    with ivdps(30):
        ends = [z.zeta_and_Z_iv(iv_frac(x))[0] for x in (Fraction(0), dt)]
    if any(e.a < iv_frac(Fraction(lam)).b for e in ends) or not Fraction(lam_high) > 0:
        return ZeroZeta("optimal (infeasible: zeta_i = lambda_low)", lam, cap, v, dt)
    return z
