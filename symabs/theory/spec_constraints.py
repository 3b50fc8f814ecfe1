"""A spec's constants substituted exactly into the derived constraints: the admissible
(dt, d_max) region of a theorem (:func:`spec_region`: deltat:interval, dmax:interval and, for
Theorem 5.1, dt < t_bar of time:tbar) and a design's numbers (:func:`spec_constraints`: dt_sup,
dmax_sup, A^L and A^R_i of ALeft and ARight, zeta:and:lambdas), in Q(sqrt(N_max)).  With a
design (``symabs.theory.design.design(spec)``; this module is below ``symabs.theory.design`` in
the layers of ``tests/test_architecture.py`` and does not import it)."""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction
from typing import TYPE_CHECKING, Any

import sympy as sp

from ..core.exact import Surd
from .bounds import TheoremBounds
from .printed_equations import SYMBOLS, fields_json, q_sqrt_parts
from .theorem_derivations import derive_corollary, derive_theorem
from .times import Enclosure, t_bar

if TYPE_CHECKING:
    from .design import Design

__all__ = ["SpecRegion", "SpecConstraints", "spec_region", "spec_constraints"]


def _q(x: Fraction | int) -> sp.Rational:
    x = Fraction(x)
    return sp.Rational(x.numerator, x.denominator)


def _surd(e: sp.Expr, n: int) -> Surd:
    """An exact number of Q(sqrt(n)) given as a sympy expression, as a Surd."""
    parts = q_sqrt_parts(e)
    if parts is None or (parts[1] != 0 and parts[2] != n):
        raise ArithmeticError(f"not a number of Q(sqrt({n})): {e}")
    a, b = (Fraction(int(x.p), int(x.q)) for x in parts[:2])
    return Surd(a, b, n)


@dataclass(frozen=True)
class SpecRegion:
    """The admissible (dt, d_max) region of one theorem with a spec's constants.

    ``dmax_left`` / ``dmax_right``: exact sympy expressions in ``SYMBOLS.dt``; ``dt_sup``: the
    closed-form cap (None when its denominator vanishes: no bound on dt); Theorem 5.1 also
    needs dt < t_bar, a certified enclosure ``t_bar``."""

    theorem: str
    values: dict[sp.Symbol, sp.Expr]
    cbar: Fraction | None
    cbar_source: str
    n: int
    dmax_left: sp.Expr
    dmax_right: sp.Expr
    dt_sup: Surd | None
    t_bar: Enclosure | None

    def dmax_sup(self, dt: Fraction) -> Surd:
        """The min of the two d_max bounds at ``dt``, exact."""
        a, b = (
            _surd(e.subs(SYMBOLS.dt, _q(dt)), self.n) for e in (self.dmax_left, self.dmax_right)
        )
        return a if a <= b else b

    def contains(self, dt: Fraction, dmax: Fraction) -> bool:
        """0 < dt < dt_sup, dt <= t_bar.lo (certified below t_bar), 0 < d_max <= sup (exact)."""
        if not (dt > 0 and dmax > 0):
            return False
        if self.dt_sup is not None and not Surd.of(dt, self.n) < self.dt_sup:
            return False
        if self.t_bar is not None and not dt <= self.t_bar.lo:
            return False
        return Surd.of(dmax, self.n) <= self.dmax_sup(dt)

    def to_json(self) -> dict[str, Any]:
        return {**fields_json(self), "values": {str(k): str(v) for k, v in self.values.items()}}


def spec_region(
    tb: TheoremBounds, theorem: str | None = None, cbar: Fraction | None = None
) -> SpecRegion:
    """Substitute the constants of ``tb`` (a :class:`~symabs.theory.bounds.TheoremBounds`) exactly
    into the derived bounds of ``theorem`` (default ``tb.theorem``); for Theorem 5.1,
    c = cbar^(m-1) with ``cbar`` (default ``tb.cbar``, else 1/2)."""
    theorem, s = theorem or tb.theorem, SYMBOLS
    vals = {
        s.L1: _q(tb.L1),
        s.L2: _q(tb.L2),
        s.M: _q(tb.M),
        s.N_max: sp.Integer(tb.nmax),
        s.v_max: _q(tb.vmax),
        s.lambda_low: _q(tb.lam_low),
        s.lambda_high: _q(tb.lam_high),
    }
    src, tbar = "not used", None
    if theorem == "5.1":
        if cbar is not None:
            src = "argument"
        elif tb.cbar is not None:
            cbar, src = tb.cbar, "spec"
        else:
            cbar, src = Fraction(1, 2), "default 1/2 (absent in the spec)"
        cbar = Fraction(cbar)
        vals[s.c] = _q(cbar ** (tb.m - 1))
        if tb.nmax >= 1:
            same = tb.theorem == "5.1" and tb.cbar == cbar and tb.tbar is not None
            tbar = tb.tbar if same else t_bar(tb.L1, tb.L2, tb.nmax, cbar)
    th, n = derive_theorem(theorem), max(tb.nmax, 1)
    den = sp.fraction(sp.together(th.dt_cap))[1].subs(vals)
    cap = None if den == 0 else _surd(th.dt_cap.subs(vals), n)
    left, right = (sp.factor(sp.cancel(e.subs(vals))) for e in (th.dmax_left, th.dmax_right))
    return SpecRegion(theorem, vals, cbar, src, n, left, right, cap, tbar)


@dataclass(frozen=True)
class SpecConstraints:
    """A design's numbers from the derived formulas: ``regions`` by theorem (the design's
    first; for a Theorem 5.5 design also Theorem 5.1 with the spec's cbar or 1/2), ``dt_sup``
    and ``dmax_sup`` at the chosen dt, A^L and A^R_i per agent (Corollaries 5.3/5.6);
    ``in_region``: (dt, d_max) in the design theorem's region; ``lambdas_ok``:
    0 <= lambda_low <= lambda_high < 1 (zeta:and:lambdas)."""

    source: str
    theorem: str
    dt: Fraction
    dmax: Fraction
    rule: str
    regions: dict[str, SpecRegion]
    dt_sup: Surd | None
    dmax_sup: Surd
    A_left: Surd
    A_right: dict[str, Surd]
    in_region: bool
    lambdas_ok: bool

    @property
    def admissible(self) -> bool:
        """(dt, d_max) in the region of the design's theorem and (zeta:and:lambdas) holds."""
        return self.in_region and self.lambdas_ok

    def to_json(self) -> dict[str, Any]:
        out = fields_json(self)
        out["rule"] = self.rule or "dt and d_max given in the spec's [design]"
        return {**out, "admissible": self.admissible}


def spec_constraints(D: Design) -> SpecConstraints:
    """The derived constraints with a design's constants (``D = symabs.theory.design.design(spec)``:
    uses ``D.bounds``, ``D.theorem``, ``D.dt``, ``D.dmax``, ``D.rule``, ``D.agents[i].cM``).

    Examples
    --------
    >>> from symabs.theory.design import design
    >>> from symabs.spec.parse import load_spec
    >>> sc = spec_constraints(design(load_spec("examples/paper_section6.toml")))
    >>> sc.theorem, sc.dt_sup, sc.dmax_sup, sc.admissible, sc.regions["5.1"].dt_sup
    ('5.5', 6/13, 135/196, True, 6/23)
    """
    if not isinstance(getattr(D, "bounds", None), TheoremBounds):
        raise TypeError("spec_constraints needs symabs.theory.design.design(spec), not a Spec")
    tb, s = D.bounds, SYMBOLS
    regions = {D.theorem: spec_region(tb)}
    if D.theorem == "5.5":
        regions["5.1"] = spec_region(tb, "5.1")
    main = regions[D.theorem]
    cor = derive_corollary("5.3" if D.theorem == "5.1" else "5.6")
    vals = {**main.values, s.dt: _q(D.dt), s.d_max: _q(D.dmax)}
    AL = _surd(cor.A_left.subs(vals), main.n)
    AR = {
        i: _surd(cor.A_right_general.subs({**vals, s.c_i: _q(a.cM / tb.M)}), main.n)
        for i, a in D.agents.items()
    }
    return SpecConstraints(
        str(getattr(D.spec, "source", "")),
        D.theorem,
        D.dt,
        D.dmax,
        D.rule,
        regions,
        main.dt_sup,
        main.dmax_sup(D.dt),
        AL,
        AR,
        main.contains(D.dt, D.dmax),
        0 <= tb.lam_low <= tb.lam_high < 1,
    )
