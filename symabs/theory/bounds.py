"""Closed-form bounds of Sections 3-5 and the Appendix.

* H_m of (functions:Hkappa) in closed form for any m, built termwise in the
  basis ``t^j exp(L2 t)``, ``t^j`` (no symbolic integration), with the
  Appendix formulas, a recursion by ``sympy.integrate`` for validation, and a
  numerically stable, certified evaluation by the all-positive series
  ``H_m(t) = M K^(m-1) sum_n L2^n (m-2+n)! t^(m+n) / ((m-2)! n! (m+n)!)``,
  ``K = L1 sqrt(N_max)``.
* The dt and d_max intervals of Theorems 5.1 and 5.5 (deltat:interval,
  dmax:interval, deltat:interval2, dmax:interval2) as exact numbers of
  Q(sqrt(N_max)), beta (beta:dfn), alpha (alpha:dfn), r_i (distance:r) and the
  constants A^L, A^R_i of Corollaries 5.3/5.6 (ALeft, ARight).

Examples
--------
The Appendix formula of H_2 (functions:Hkappa):

>>> import sympy as sp
>>> t, L1, L2, N, M = HSYMS
>>> sp.simplify(H_closed_form(2) - H_appendix(2))
0

Section 6 with the paper's lambda_high = 1 gives dt < (1 - 2/5)/(1 + 2/5) = 3/7
(deltat:interval2) and, at dt = 3/14, d_max <= 9/14:

>>> from fractions import Fraction as F
>>> tb = TheoremBounds.build(F(10), F(1), F(1), F(5), 1, 2, F(2, 5), F(1), None, zero_dev=True)
>>> tb.dt_cap, tb.dmax_sup(F(3, 14))
(3/7, 9/14)
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction
from functools import cache
from typing import Any, overload

import numpy as np
from mpmath import iv

from ..core.display import one_line
from ..core.exact import Surd, fraction_str, iv_frac, ivdps
from .times import Enclosure, t_bar, t_star

__all__ = [
    "HSYMS",
    "H_coefficients",
    "H_closed_form",
    "H_appendix",
    "H_recursion",
    "H_series",
    "H_interval",
    "H_float",
    "TheoremBounds",
    "Constants",
    "beta",
    "alpha_coefficient",
]


def _sympy():  # sympy is imported lazily: verify does not need it
    import sympy

    return sympy


def _make_syms() -> tuple:
    sp = _sympy()
    return tuple(sp.symbols("t L1 L2 N_max M", positive=True))


class _LazySyms:
    """``HSYMS = (t, L1, L2, N_max, M)``, the positive sympy symbols of the H_m formulas."""

    _v: tuple | None = None

    def __iter__(self):
        if _LazySyms._v is None:
            _LazySyms._v = _make_syms()
        return iter(_LazySyms._v)

    def __getitem__(self, k):
        return tuple(self)[k]


HSYMS = _LazySyms()


@cache
def H_coefficients(m: int) -> tuple[dict[int, Fraction], dict[int, Fraction]]:
    """Coefficients of H_m / (M K^(m-1)) in the basis (functions:Hkappa).

    Returns ``(E, P)`` with ``H_m(t) = M K^(m-1) [sum_j E[j] L2^(j-m) t^j e^(L2 t)
    + sum_j P[j] L2^(j-m) t^j]``; by homogeneity the L2 power of a t^j term is
    j - m.  Built by applying the operator of (functions:Hkappa) termwise:
    ``int_0^t e^(L2(t-s)) s^j e^(L2 s) ds = t^(j+1) e^(L2 t)/(j+1)`` and
    ``int_0^t e^(L2(t-s)) s^j ds = j!/L2^(j+1) (e^(L2 t) - sum_k (L2 t)^k/k!)``.
    """
    if m < 1:
        from ..core.errors import HypothesisViolation

        raise HypothesisViolation(
            f"H_m is defined for m >= 1 (functions:Hkappa); got m={m}",
            label="functions:Hkappa",
            field="design.m",
        )
    if m == 1:
        return {}, {1: Fraction(1)}
    E0, P0 = H_coefficients(m - 1)
    E: dict[int, Fraction] = {}
    P: dict[int, Fraction] = {}
    for j, c in E0.items():
        E[j + 1] = E.get(j + 1, Fraction(0)) + c / (j + 1)
    for j, c in P0.items():
        fj = math.factorial(j)
        E[0] = E.get(0, Fraction(0)) + c * fj
        for k in range(j + 1):
            P[k] = P.get(k, Fraction(0)) - c * Fraction(fj, math.factorial(k))
    E = {j: c for j, c in E.items() if c}
    P = {j: c for j, c in P.items() if c}
    return E, P


def H_closed_form(m: int):
    """H_m(t) as a sympy expression in ``HSYMS`` (functions:Hkappa)."""
    sp = _sympy()
    _t, _L1, _L2, _N, _M = HSYMS
    E, P = H_coefficients(m)
    K = _L1 * sp.sqrt(_N)
    ex = sp.exp(_L2 * _t)
    s = sum(
        (
            sp.Rational(c.numerator, c.denominator) * _L2 ** (j - m) * _t**j * ex
            for j, c in E.items()
        ),
        sp.Integer(0),
    ) + sum(
        (sp.Rational(c.numerator, c.denominator) * _L2 ** (j - m) * _t**j for j, c in P.items()),
        sp.Integer(0),
    )
    return _M * K ** (m - 1) * s


def H_appendix(m: int):
    """The formula printed in the Appendix for H_m (m = 1, 2, 3 and general m >= 4)."""
    sp = _sympy()
    t, L1, L2, N, M = HSYMS
    R = L1 / L2 * sp.sqrt(N)
    e = sp.exp(L2 * t)
    if m == 1:
        return M * t
    if m == 2:
        return R * M * (e / L2 - t - 1 / L2)
    if m == 3:
        return R**2 * M * (e * t - 2 / L2 * e + t + 2 / L2)
    bracket = L2 ** (m - 3) * t ** (m - 2) / sp.factorial(m - 2) + sum(
        (-1) ** j * (j + 1) * L2 ** (m - 3 - j) * t ** (m - 2 - j) / sp.factorial(m - 2 - j)
        for j in range(1, m - 1)
    )
    return R ** (m - 1) * M * (e * bracket + (-1) ** (m - 1) * (t + (m - 1) / L2))


def H_recursion(m: int):
    """H_m by literal symbolic integration of (functions:Hkappa) (slow; for validation)."""
    sp = _sympy()
    t, L1, L2, N, M = HSYMS
    s = sp.Symbol("s", positive=True)
    H = M * t
    for _ in range(m - 1):
        H = sp.integrate(sp.exp(L2 * (t - s)) * L1 * sp.sqrt(N) * H.subs(t, s), (s, 0, t))
        H = sp.expand(sp.simplify(H))
    return H


def H_series(m: int, t: float, K: float, L2: float, M: float, tol: float = 1e-17) -> float:
    """Float value of H_m(t) by the all-positive series (stable for small L2 t)."""
    if m == 1:
        return M * t
    total = 0.0
    term = M * K ** (m - 1) * t**m / math.factorial(m)  # n = 0
    n = 0
    while True:
        total += term
        r = L2 * t * (m - 1 + n) / ((n + 1) * (m + n + 1))
        term *= r
        n += 1
        if term <= tol * total and r < 0.5:
            return total


def H_interval(m: int, t, K, L2, M, dps: int = 30):
    """Rigorous interval enclosure of H_m(t) for interval (or rational) arguments.

    Partial sums of the positive series bound from below; the geometric tail
    ``term_n r_n / (1 - r_n)`` (the ratios r_n decrease in n) from above.
    Arguments are mpmath intervals or Fractions; nonnegative t.
    """
    with ivdps(dps):

        def cv(x):
            return iv_frac(x) if isinstance(x, Fraction | int) else x

        t, K, L2, M = cv(t), cv(K), cv(L2), cv(M)
        if m == 1:
            return M * t
        term = M * K ** (m - 1) * t**m / math.factorial(m)
        total = iv.mpf(0)
        n = 0
        eps = iv.mpf(10) ** (-dps)
        while True:
            total += term
            r = L2 * t * (m - 1 + n) / ((n + 1) * (m + n + 1))
            term = term * r
            n += 1
            if r.b < 0.5 and (term.b <= eps * total.a or n > 4000):
                tail = term / (1 - r.b)
                return total + iv.mpf([0, tail.b])


def H_float(m: int, t: np.ndarray, K: float, L2: float, M: float) -> np.ndarray:
    """Vectorised float H_m(t): the series for L2 t <= 1, the closed form beyond."""
    t = np.asarray(t, dtype=float)
    out = np.empty_like(t)
    small = L2 * t <= 1.0
    for idx in np.flatnonzero(small.ravel()):
        out.flat[idx] = H_series(m, float(t.flat[idx]), K, L2, M)
    if (~small).any():
        E, P = H_coefficients(m)
        tt = t[~small]
        ex = np.exp(L2 * tt)
        s = sum(float(c) * L2 ** (j - m) * tt**j * ex for j, c in E.items()) + sum(
            float(c) * L2 ** (j - m) * tt**j for j, c in P.items()
        )
        out[~small] = M * K ** (m - 1) * s
    return out


def alpha_coefficient(cbar: Fraction | None, m: int, M: Fraction, zero_dev: bool) -> Fraction:
    """The slope c M of alpha(t) = c M t (alpha:dfn), c = cbar^(m-1); 0 under Lemma 3.7."""
    if zero_dev:
        return Fraction(0)
    if cbar is None:
        from ..core.errors import HypothesisViolation

        raise HypothesisViolation(
            "(alpha:dfn) needs cbar (time:tbar) where Theorem 5.1 applies; design.cbar is missing",
            label="alpha:dfn",
            field="design.cbar",
        )
    return Fraction(cbar) ** (m - 1) * M


@overload
def beta(
    t: Fraction, dt: Fraction, dmax: Fraction, lam_high: Fraction, vmax: Fraction
) -> Fraction: ...
@overload
def beta(t: np.ndarray, dt: float, dmax: float, lam_high: float, vmax: float) -> np.ndarray: ...
def beta(t: Any, dt: Any, dmax: Any, lam_high: Any, vmax: Any) -> Any:
    """beta(t) = dmax (dt - t)/(2 dt) + lambda_high v_max t (beta:dfn): exact on Fractions,
    elementwise on floats and arrays (the falsifier's sampled times)."""
    return dmax * (dt - t) / (2 * dt) + lam_high * vmax * t


@dataclass(frozen=True)
class Constants:
    """The constants M, L1, L2, v_max the design uses, with where each comes from.

    ``source[k]`` is ``"declared"`` (from ``[bounds]``, checked by the ``bounds.*``
    obligations) or ``"certified"`` (omitted in the spec and derived by the calculus of
    :mod:`symabs.rigorous.calculus`); ``certified`` holds the calculus's per-agent results;
    ``unchecked`` counts the dynamics a time budget left without one (then no certified
    maximum is reported)."""

    M: Fraction
    L1: Fraction
    L2: Fraction
    vmax: Fraction
    source: dict[str, str]
    certified: dict[str, Any]
    unchecked: int = 0

    def __repr__(self) -> str:
        shown = [
            f"{k}={fraction_str(getattr(self, k))} ({self.source.get(k, '?')})"
            for k in ("M", "vmax")
        ]
        return one_line("Constants", shown)

    @staticmethod
    def given(M: Fraction, L1: Fraction, L2: Fraction, vmax: Fraction) -> Constants:
        """Constants given as numbers (all declared, nothing certified)."""
        src = {"M": "declared", "L1": "declared", "L2": "declared"}
        return Constants(M, L1, L2, vmax, src, {})

    def certified_max(self, key: str) -> Fraction | None:
        """The largest certified value of ``key`` over the agents (None if one is unknown)."""
        vals = [getattr(c, key) for c in self.certified.values()]
        if self.unchecked or not vals or any(v is None for v in vals):
            return None
        return max(_upper_rational(v) for v in vals)

    def to_json(self) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for k in ("M", "L1", "L2"):
            c = self.certified_max(k)
            out[k] = {
                "value": fraction_str(getattr(self, k)),
                "source": self.source[k],
                "certified": None if c is None else fraction_str(c),
            }
        out["vmax"] = {"value": fraction_str(self.vmax), "source": "declared"}
        return out


def _upper_rational(v: Any) -> Fraction:
    """A rational upper bound of a certified constant (Fraction or Surd), exactly checked."""
    if isinstance(v, Fraction):
        return v
    if isinstance(v, Surd):
        if v.is_rational():
            return v.rational()
        return -((-v).floor_rational(10**12))
    return Fraction(v)


@dataclass(frozen=True)
class TheoremBounds:
    """Exact admissible intervals of Theorem 5.1 or 5.5.

    Attributes
    ----------
    theorem : "5.1" or "5.5"
    K : L1 sqrt(N_max) as an exact surd
    cM : the slope c M of alpha (alpha:dfn), 0 for Theorem 5.5
    Q : K (cM + lambda_high v) + lambda_low L2 v, the slope that limits dt
    dt_cap : (1 - lambda_low) v / Q, the second bound of (deltat:interval); None when Q = 0
    tstar, tbar : certified enclosures (tbar only for Theorem 5.1)
    constants : the M, L1, L2, v_max the intervals are built from (:class:`Constants`, their
        one holder; ``M``, ``L1``, ``L2``, ``vmax`` read them)
    """

    theorem: str
    constants: Constants
    nmax: int
    m: int
    lam_low: Fraction
    lam_high: Fraction
    cbar: Fraction | None
    K: Surd
    cM: Fraction
    Q: Surd
    dt_cap: Surd | None
    tstar: Enclosure | None
    tbar: Enclosure | None

    @property
    def M(self) -> Fraction:
        return self.constants.M

    @property
    def L1(self) -> Fraction:
        return self.constants.L1

    @property
    def L2(self) -> Fraction:
        return self.constants.L2

    @property
    def vmax(self) -> Fraction:
        return self.constants.vmax

    def __repr__(self) -> str:
        cap = "none" if self.dt_cap is None else f"{float(self.dt_cap):.6g}"
        parts = [f"theorem {self.theorem}", f"m={self.m}", f"N_max={self.nmax}", f"dt < {cap}"]
        return one_line("TheoremBounds", parts)

    @staticmethod
    def build(
        M: Fraction,
        L1: Fraction,
        L2: Fraction,
        vmax: Fraction,
        nmax: int,
        m: int,
        lam_low: Fraction,
        lam_high: Fraction,
        cbar: Fraction | None,
        *,
        zero_dev: bool,
        width: float = 1e-15,
    ) -> TheoremBounds:
        """:meth:`of` for constants given as numbers (taken as declared)."""
        c = Constants.given(Fraction(M), Fraction(L1), Fraction(L2), Fraction(vmax))
        return TheoremBounds.of(c, nmax, m, lam_low, lam_high, cbar, zero_dev=zero_dev, width=width)

    @staticmethod
    def of(
        constants: Constants,
        nmax: int,
        m: int,
        lam_low: Fraction,
        lam_high: Fraction,
        cbar: Fraction | None,
        *,
        zero_dev: bool,
        width: float = 1e-15,
    ) -> TheoremBounds:
        """The intervals of Theorem 5.5 (``zero_dev``) or 5.1 for the design's constants."""
        M, L1, L2, vmax = constants.M, constants.L1, constants.L2, constants.vmax
        n = max(nmax, 1)
        K = Surd(Fraction(0), Fraction(L1), n) if nmax >= 1 else Surd.of(0, 1)
        theorem = "5.5" if zero_dev else "5.1"
        cM = Fraction(0) if zero_dev else alpha_coefficient(cbar, m, M, False)
        Q = K * (cM + lam_high * vmax) + lam_low * L2 * vmax
        # Q = 0 (lambda_low = 0 without coupling): (deltat:interval2) gives no bound on dt
        dt_cap = None if Q.sign() == 0 else Surd.of((1 - lam_low) * vmax, K.n) / Q
        ts = t_star(L1, L2, nmax, width) if nmax >= 1 else None
        tb = None
        if not zero_dev and nmax >= 1:
            if cbar is None:  # design() refuses this case with the hypothesis named
                raise ValueError("Theorem 5.1 needs cbar (time:tbar)")
            tb = t_bar(L1, L2, nmax, cbar, width)
        return TheoremBounds(
            theorem,
            constants,
            nmax,
            m,
            Fraction(lam_low),
            Fraction(lam_high),
            cbar,
            K,
            cM,
            Q,
            dt_cap,
            ts,
            tb,
        )

    # -- (dmax:interval) / (dmax:interval2) ------------------------------
    def dmax_bound_left(self, dt: Fraction | Surd) -> Surd:
        """2(1-lambda_low) v dt / (1 + (K + L2) dt): the t = 0 end of the trapezoid."""
        return Surd.of(2 * (1 - self.lam_low) * self.vmax * dt, self.K.n) / (
            1 + (self.K + self.L2) * dt
        )

    def dmax_bound_right(self, dt: Fraction | Surd) -> Surd:
        """2(1-lambda_low) v dt - 2 Q dt^2: the t = dt end of the trapezoid."""
        return 2 * (1 - self.lam_low) * self.vmax * dt - 2 * self.Q * dt * dt

    def dmax_sup(self, dt: Fraction) -> Surd:
        """The largest admissible d_max for this dt (exact min of the two bounds)."""
        a, b = self.dmax_bound_left(dt), self.dmax_bound_right(dt)
        return a if a <= b else b

    def optimal_dt(self) -> Surd:
        """The dt maximising dmax_sup: the vertex dt_cap/2 of the right bound if the left
        bound is larger there, else the crossing of the two bounds."""
        if self.dt_cap is None:
            return Surd.of(1, self.K.n)
        v = self.dt_cap / 2
        if self.dmax_bound_left(v) >= self.dmax_bound_right(v):
            return v
        P = self.K + self.L2
        return ((1 - self.lam_low) * self.vmax * P - self.Q) / (self.Q * P)

    def choose(self, dt: Fraction | None, dmax: Fraction | None) -> tuple[Fraction, Fraction, str]:
        """Fill in dt and/or dmax when the spec omits them; returns (dt, dmax, rule).

        The rules of docs/spec.md "When dt or dmax are omitted":

        * dt: the largest rational with denominator <= 1000 not above the target, the dt that
          maximises the admissible d_max (:meth:`optimal_dt`), itself kept at or below
          999/1000 of t_bar's lower end under Theorem 5.1.  A target below 1/1000 takes the
          least denominator bound 10^6, 10^9, ... that gives a positive dt.  No admissible
          dt > 0 (the target is <= 0): dt = 1/100, so that the obligations can say so.
        * dmax: the largest rational with denominator <= 10^4 (then 10^8, ... while that is
          0) not above 999/1000 of the sup of (dmax:interval) at that dt: the margin lets the
          interval decision procedures (Corollaries 5.3/5.6) prove what the sup itself
          would only touch.  No admissible d_max > 0: d_max = 1/100, as for dt.

        Examples
        --------
        >>> from fractions import Fraction as F
        >>> tb = TheoremBounds.build(F(10), F(1), F(1), F(5), 1, 2, F(2, 5), F(1), None,
        ...                          zero_dev=True)
        >>> tb.choose(None, None)[:2], tb.choose(F(3, 14), None)[1] < F(9, 14)
        ((Fraction(3, 14), Fraction(5209, 8111)), True)
        """

        def floor_positive(x: Surd, den: int, step: int) -> tuple[Fraction, int]:
            """:meth:`Surd.floor_rational` for the least den = den * step^k giving q > 0."""
            q = x.floor_rational(den)
            while q <= 0 and den < 10**1300:  # numbers are >= 1e-300: x is far above 1e-1300
                den *= step
                q = x.floor_rational(den)
            return q, den

        rule = []
        n = self.K.n
        if dt is None:
            target = self.optimal_dt()
            if self.tbar is not None:
                cap = Surd.of(self.tbar.lo * Fraction(999, 1000), n)
                target = cap if target >= cap else target
            chosen, den = (
                floor_positive(target, 1000, 1000) if target.sign() > 0 else (Fraction(0), 0)
            )
            if chosen <= 0:
                chosen = Fraction(1, 100)
                rule.append(
                    "dt: (deltat:interval) admits no dt > 0; dt = 1/100 is taken so that the "
                    "obligations can say so"
                )
            else:
                rule.append(
                    f"dt: the largest rational with denominator <= {den} not above the dt "
                    "that maximises the admissible d_max (vertex of the right bound of "
                    "(dmax:interval) or the crossing of its two bounds), kept at or below "
                    "999/1000 of t_bar"
                )
            dt = chosen
        if dmax is None:
            sup = self.dmax_sup(dt)
            if sup.sign() <= 0:
                rule.append(
                    "dmax: (dmax:interval) admits no d_max > 0 at this dt; d_max = 1/100 is "
                    "taken so that the obligations can say so"
                )
                return dt, Fraction(1, 100), "; ".join(rule)
            dmax, den = floor_positive(sup * Fraction(999, 1000), 10**4, 10**4)
            dmax = dmax if dmax > 0 else Fraction(1, 100)  # beyond 1e-1300: cannot happen
            rule.append(
                f"dmax: the largest rational with denominator <= {den} not above 999/1000 of "
                "the sup of (dmax:interval) at that dt (a margin for the interval proofs)"
            )
        return dt, dmax, "; ".join(rule)

    # -- Corollaries 5.3/5.6 ----------------------------------------------
    def A_left(self, dt: Fraction, dmax: Fraction) -> Surd:
        """A^L of (ALeft)."""
        return (
            (1 - self.lam_low) * self.vmax
            - dmax / (2 * dt)
            - self.L2 * dmax / 2
            - self.K * (dmax / 2)
        )

    def A_right(self, dt: Fraction, dmax: Fraction, cM_i: Fraction) -> Surd:
        """A^R_i of (ARight), both printed branches (c_i M = 0 under Lemma 3.7; Corollary 5.6
        is that case): the control left at t = dt by the Theorem 5.1 bound of agent i."""
        return (
            (1 - self.lam_low) * self.vmax
            - dmax / (2 * dt)
            - self.L2 * self.lam_low * self.vmax * dt
            - self.K * ((cM_i + self.lam_high * self.vmax) * dt)
        )

    def sympy_intervals(self) -> dict[str, object]:
        """The intervals as exact sympy expressions of the spec's constants."""
        sp = _sympy()
        dt = sp.Symbol("dt", positive=True)
        K = self.K.sympy()

        def q(x: Fraction):
            return sp.Rational(x.numerator, x.denominator)

        lam, lamh, v, L2 = (q(x) for x in (self.lam_low, self.lam_high, self.vmax, self.L2))
        Q = K * (q(self.cM) + lamh * v) + lam * L2 * v
        return {
            "dt_sup": sp.simplify((1 - lam) * v / Q),
            "dmax_left": 2 * (1 - lam) * v * dt / (1 + (K + L2) * dt),
            "dmax_right": sp.expand(2 * (1 - lam) * v * dt - 2 * Q * dt**2),
        }
