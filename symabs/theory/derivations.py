"""Derivations on demand: the dt / d_max constraints of Theorems 5.1 and 5.5 and the
constants of Corollaries 5.3 and 5.6, derived by sympy from the one worst-case control bound.

Everything starts from :class:`symabs.theory.control_bound.ControlBound` with sympy symbols
(``K = L1 sqrt(N_max)``, ``cM = c M`` for Theorem 5.1 (alpha:dfn), ``0`` for Theorem 5.5 and
under Lemma 3.7) and ``zeta_i = lambda_low``, ``Z_i(t) = lambda_low t`` (zeta:selection):

* the bound is checked to be linear in t (condition:dmax:vmax:plan), so it suffices to look at
  the trapezoid ends t = 0 and t = dt;
* ``sympy.solve`` of ``bound(0) = v_max`` and ``bound(dt) = v_max`` for d_max gives the two
  upper bounds of (dmax:interval) / (dmax:interval2) (each bound increases in d_max, checked);
* ``sympy.solve`` of ``(d_max bound at t = dt) = 0`` for dt > 0 gives the cap of
  (deltat:interval) / (deltat:interval2); Theorem 5.1 also needs dt <= t_bar, whose defining
  function (time:tbar) is derived from ``H_2(t) = cbar M t`` (function:Hm:bound, m = 2);
* A^L and A^R_i of (ALeft), (ARight) are the slack ``v_max - bound`` at t = 0 and t = dt,
  and the admissible xi_i of (xi:dfn) solves ``bound(zeta = lambda_low + xi) = v_max``.

Each derived form is compared with the printed equation (:func:`compare`, three-valued:
"agrees", "disagrees" only with an exact counterexample at a rational point, "undecided").
With a design (``symabs.theory.design.design(spec)``; this module is below ``symabs.theory.design`` in the
layers of ``tests/test_architecture.py`` and does not import it) the spec's constants are
substituted exactly (:func:`spec_constraints`).  :func:`constraints_report` is the entry
point of ``symabs formulas --constraints [--theorem 5.1|5.5|5.3|5.6] [--latex | --json] [SPEC]
[--plot FILE]`` (``--plot``: :func:`symabs.plot.plot_admissible_region`), and
``python -m symabs.theory.derivations --write docs/formulas.md`` regenerates ``docs/formulas.md``.

Examples
--------
Section 6 with the paper's lambda_high = 1 (K = L1 sqrt(N_max) = 1, L2 = 1, alpha = 0): the
derived (deltat:interval2) is dt < (1 - lambda_low)/(1 + lambda_low), 3/7 for 2/5.

>>> s = SYMBOLS
>>> th = derive_theorem("5.5")
>>> cap = th.dt_cap.subs({s.L1: 1, s.N_max: 1, s.L2: 1, s.lambda_high: 1})
>>> sp.simplify(cap - (1 - s.lambda_low) / (1 + s.lambda_low))
0
>>> cap.subs(s.lambda_low, sp.Rational(2, 5))
3/7
>>> [(c.label, c.verdict) for c in th.comparisons if c.quantity.startswith("d_max bound")]
[('dmax:interval2', 'agrees'), ('dmax:interval2', 'agrees')]
"""

from __future__ import annotations

import argparse
import re
import sys
from collections.abc import Sequence
from dataclasses import dataclass, fields
from fractions import Fraction
from functools import cache
from pathlib import Path
from typing import TYPE_CHECKING, Any

import sympy as sp

from ..core.exact import Surd, fraction_str
from .bounds import H_closed_form, TheoremBounds
from .control_bound import ControlBound
from .times import Enclosure, t_bar

if TYPE_CHECKING:
    from .design import Design

__all__ = [
    "SYMBOLS",
    "Symbols",
    "THEOREMS",
    "VERDICTS",
    "TABLE_HEADER",
    "Comparison",
    "TheoremDerivation",
    "CorollaryDerivation",
    "SpecRegion",
    "SpecConstraints",
    "ConstraintsReport",
    "compare",
    "printed_forms",
    "derive_theorem",
    "derive_corollary",
    "derive",
    "spec_region",
    "spec_constraints",
    "constraints_report",
    "formulas_markdown",
    "write_formulas_doc",
    "main",
]

THEOREMS = ("5.1", "5.5", "5.3", "5.6")
VERDICTS = ("agrees", "disagrees", "undecided")
TABLE_HEADER = ("theorem", "label", "quantity", "result", "detail")
TITLES = {
    "5.1": ("Theorem 5.1", "discretizations:for:planning"),
    "5.5": ("Theorem 5.5", "discretizations:for:planning:zero:dev"),
    "5.3": ("Corollary 5.3", "corollary:planning"),
    "5.6": ("Corollary 5.6", "corollary:planning2"),
}
ERRATUM_XI = "docs/errata.md #4"
DOC_COMMAND = "python -m symabs.theory.derivations --write docs/formulas.md"
_NAMES = "t L1 L2 N_max M v_max lambda_low lambda_high c c_i cbar dt d_max xi t_bar".split()


@dataclass(frozen=True)
class Symbols:
    """The sympy symbols of the derivations: all positive (t, L1, L2, N_max, M as in
    ``bounds.HSYMS``, so H_m plugs in) except lambda_low, c_i and xi, nonnegative."""

    t: sp.Symbol
    L1: sp.Symbol
    L2: sp.Symbol
    N_max: sp.Symbol
    M: sp.Symbol
    v_max: sp.Symbol
    lambda_low: sp.Symbol
    lambda_high: sp.Symbol
    c: sp.Symbol
    c_i: sp.Symbol
    cbar: sp.Symbol
    dt: sp.Symbol
    d_max: sp.Symbol
    xi: sp.Symbol
    t_bar: sp.Symbol

    @property
    def K(self) -> sp.Expr:
        """L1 sqrt(N_max), the factor of (dynamics:bound1) with (Nmax)."""
        return self.L1 * sp.sqrt(self.N_max)


SYMBOLS = Symbols(
    *(
        sp.Symbol(x, nonnegative=True)
        if x in ("lambda_low", "c_i", "xi")
        else sp.Symbol(x, positive=True)
        for x in _NAMES
    )
)

# Rational points satisfying the hypotheses (0 <= lambda_low <= lambda_high < 1, cbar in
# (0, 1), N_max not a square): an exact nonzero value there proves a difference nonzero.
_POINTS = tuple(
    {
        getattr(SYMBOLS, k): sp.Rational(*Fraction(q).as_integer_ratio())
        for k, q in zip(_NAMES[:14], p.split(), strict=True)
    }
    for p in (
        "1/30 3/2 2 3 7 5 1/5 3/5 1/3 1/3 1/3 1/10 1/20 1/7",
        "1/11 2/3 5/2 2 3 7/2 2/7 5/7 1/2 1/2 1/2 1/7 1/9 1/13",
    )
)
_TEX_NAMES = {
    "lambda_low": r"\underline{\lambda}",
    "lambda_high": r"\bar{\lambda}",
    "v_max": r"v_{\max}",
    "d_max": r"d_{\max}",
    "N_max": r"N_{\max}",
    "dt": r"\delta t",
    "cbar": r"\bar{c}",
    "t_bar": r"\bar{t}",
    "L1": "L_1",
    "L2": "L_2",
}


def _latex(e: sp.Expr) -> str:
    """LaTeX in the paper's notation (lambda_low underlined, dt as delta t, ...)."""
    names = {x: _TEX_NAMES[x.name] for x in e.free_symbols if x.name in _TEX_NAMES}
    return sp.latex(e, symbol_names=names)


def _expr_json(e: sp.Expr) -> dict[str, str]:
    return {"str": str(e), "srepr": sp.srepr(e), "latex": _latex(e)}


def _jsonable(x: Any) -> Any:
    """JSON form: sympy expressions as str/srepr/LaTeX, exact numbers as strings."""
    if isinstance(x, Surd):
        return str(x.sympy())
    if hasattr(x, "to_json"):
        return x.to_json()
    if isinstance(x, sp.Basic):
        return _expr_json(x)
    if isinstance(x, Fraction):
        return fraction_str(x)
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    return [_jsonable(v) for v in x] if isinstance(x, tuple | list) else x


def _fields_json(obj: Any) -> dict[str, Any]:
    return {f.name: _jsonable(getattr(obj, f.name)) for f in fields(obj)}


def _q_sqrt(e: sp.Expr) -> tuple[sp.Rational, sp.Rational, int] | None:
    """``(a, b, n)`` with e = a + b sqrt(n), a and b rational (n = 1 when b = 0)."""
    e = sp.expand(sp.radsimp(sp.together(e)))
    roots = {p for p in e.atoms(sp.Pow) if p.exp == sp.S.Half and p.base.is_Integer}
    if len(roots) > 1:
        return None
    r = next(iter(roots)) if roots else sp.Integer(1)
    b = e.coeff(r) if roots else sp.Integer(0)
    a = sp.expand(e - b * r)
    ok = a.is_Rational and b.is_Rational
    return (a, b, int(r.base) if roots else 1) if ok else None


def _counterexample(diff: sp.Expr) -> dict[str, str] | None:
    """A rational point where ``diff`` is an exact nonzero number of Q or Q(sqrt(n))."""
    for point in _POINTS:
        parts = _q_sqrt(diff.subs(point))
        if parts is not None and (parts[0] != 0 or parts[1] != 0):  # sqrt(n) is irrational
            used = {str(k): str(q) for k, q in point.items() if k in diff.free_symbols}
            return {**used, "difference": str(parts[0] + parts[1] * sp.sqrt(parts[2]))}
    return None


@dataclass(frozen=True)
class Comparison:
    """A derived closed form against the equation printed in the paper.

    ``verdict`` is "agrees" (the difference cancels, or ``sympy.simplify`` / ``.equals(0)``
    give 0), "disagrees" (only with ``counterexample``: a rational point where the difference
    is an exact nonzero number) or "undecided"; ``erratum`` points into ``docs/errata.md``."""

    quantity: str
    label: str
    derived: sp.Expr
    printed: sp.Expr
    verdict: str
    difference: sp.Expr
    counterexample: dict[str, str] | None = None
    erratum: str | None = None
    note: str = ""
    against: str = "printed"

    def to_json(self) -> dict[str, Any]:
        return _fields_json(self)


def compare(
    quantity: str,
    label: str,
    derived: sp.Expr,
    printed: sp.Expr,
    *,
    erratum: str | None = None,
    note: str = "",
    against: str = "printed",
) -> Comparison:
    """Compare a derived form with the printed one (three-valued, see :class:`Comparison`).

    Examples
    --------
    >>> s = SYMBOLS
    >>> c = compare("x", "lbl", s.L2 * s.t, s.t)
    >>> c.verdict, c.difference, c.counterexample
    ('disagrees', t*(L2 - 1), {'t': '1/30', 'L2': '2', 'difference': '1/30'})
    >>> compare("y", "lbl", 2 * s.t, s.t + s.t).verdict
    'agrees'
    """
    diff = sp.cancel(sp.together(derived - printed))
    cex = None if diff == 0 else _counterexample(diff)  # a counterexample proves diff != 0
    if cex is not None:
        verdict, diff = "disagrees", sp.factor(diff)
    elif diff == 0 or sp.simplify(diff) == 0 or diff.equals(0) is True:
        verdict, diff = "agrees", sp.Integer(0)
    else:
        verdict = "undecided"
    return Comparison(quantity, label, derived, printed, verdict, diff, cex, erratum, note, against)


def printed_forms(theorem: str) -> dict[str, sp.Expr]:
    """The equations as printed in the paper (transcribed from its LaTeX source), keyed
    ``"name (label)"``.  Theorem 5.5 has no printed proof: its bound is 5.1's with c = 0.

    (condition:dmax:vmax:plan2) is printed with an unbalanced parenthesis, ``+ L_1
    sqrt(N_max)(cM + lambda_high v_max) + L_2 lambda_low v_max) t``, read as
    ``(L1 sqrt(N_max)(cM + lambda_high v_max) + L2 lambda_low v_max) t``."""
    s = SYMBOLS
    K, v, ll, lh, dt, dm, t, L2 = (
        s.K,
        s.v_max,
        s.lambda_low,
        s.lambda_high,
        s.dt,
        s.d_max,
        s.t,
        s.L2,
    )
    cM = s.c * s.M if theorem in ("5.1", "5.3") else sp.Integer(0)
    Q = K * (cM + lh * v) + ll * L2 * v
    AL = (1 - ll) * v - K * dm / 2 - dm / (2 * dt) - L2 * dm / 2
    AR0 = (1 - ll) * v - dm / (2 * dt) - L2 * ll * v * dt - K * lh * v * dt
    ARc = (1 - ll) * v - dm / (2 * dt) - L2 * ll * v * dt - K * (s.c * s.M + lh * v) * dt
    if theorem in ("5.1", "5.5"):
        n = "" if theorem == "5.1" else "2"
        out = {
            "bound (condition:dmax:vmax:plan)": K * (dm * (dt - t) / (2 * dt) + (cM + lh * v) * t)
            + dm / (2 * dt)
            + L2 * ((dt - t) * dm / (2 * dt) + ll * v * t)
            + ll * v,
            "rearranged (condition:dmax:vmax:plan2)": dm / (2 * dt)
            + dm / (2 * dt) * (K + L2) * (dt - t)
            + Q * t,
            f"dt cap (deltat:interval{n})": (1 - ll) * v / Q,
            f"left (dmax:interval{n})": 2 * (1 - ll) * v * dt / (1 + (K + L2) * dt),
            f"right (dmax:interval{n})": 2 * (1 - ll) * v * dt - 2 * Q * dt**2,
        }
        if theorem == "5.1":
            g = sp.exp(L2 * t) - (L2 + s.cbar * L2**2 / K) * t - 1
            out["t_bar function (time:tbar)"] = g
        return out
    if theorem == "5.3":
        AR, ARx = {"A_R, c_i = c (ARight)": ARc, "A_R, c_i = 0 (ARight)": AR0}, ARc
    else:
        AR, ARx = {"A_R, c_i = 0 (corollary:planning2)": AR0}, AR0
    xi = (AL * (dt - t) + ARx * t) / (dt * v * (1 + t))
    return {"A_L (ALeft)": AL, **AR, "xi (xi:dfn)": xi}


def _bound(cM: sp.Expr, extra: sp.Expr | int = 0) -> sp.Expr:
    """ControlBound.value with zeta_i = lambda_low + extra and Z_i(t) = zeta_i t."""
    s = SYMBOLS
    cb = ControlBound(
        K=s.K, L2=s.L2, cM=cM, dt=s.dt, dmax=s.d_max, vmax=s.v_max, lam_high=s.lambda_high
    )
    zeta = s.lambda_low + extra
    return cb.value(s.t, zeta, zeta * s.t)


def _is_linear(V: sp.Expr, cM: sp.Expr) -> bool:
    """d^2 V/dt^2 = 0 and V = a0 + a1 t + L2 v_max lambda_low t + v_max lambda_low
    (``ControlBound.affine_part``), both by sympy.simplify."""
    s = SYMBOLS
    a0, a1 = ControlBound(s.K, s.L2, cM, s.dt, s.d_max, s.v_max, s.lambda_high).affine_part()
    affine = a0 + a1 * s.t + s.L2 * s.v_max * s.lambda_low * s.t + s.v_max * s.lambda_low
    return sp.simplify(sp.diff(V, s.t, 2)) == 0 and sp.simplify(V - affine) == 0


def _solve_upper(lhs: sp.Expr, rhs: sp.Expr, var: sp.Symbol) -> sp.Expr:
    """The unique solution of lhs = rhs for var, lhs increasing in var (checked): then
    lhs <= rhs iff var <= the solution."""
    sols = sp.solve(sp.Eq(lhs, rhs), var)
    if len(sols) != 1 or sp.diff(lhs, var).is_positive is not True:
        raise ArithmeticError(f"expected one solution with an increasing left side: {sols}")
    return sols[0]


def _solve_cap(right: sp.Expr) -> sp.Expr:
    """The dt > 0 where the d_max bound at t = dt vanishes; right/dt decreases (checked), so
    d_max > 0 is possible iff dt is below it."""
    s = SYMBOLS
    sols = sp.solve(right, s.dt)  # dt is a positive symbol: the root dt = 0 is excluded
    if len(sols) != 1 or sp.diff(sp.cancel(right / s.dt), s.dt).is_negative is not True:
        raise ArithmeticError(f"expected one positive root of a decreasing bound: {sols}")
    return sols[0]


@dataclass(frozen=True)
class TheoremDerivation:
    """The derived constraints of Theorem 5.1 or 5.5 (sympy expressions in :data:`SYMBOLS`).

    ``bound``: the worst-case control with zeta_i = lambda_low, ``linear``: see
    :func:`_is_linear`; ``dmax_left`` / ``dmax_right`` solve bound = v_max at t = 0 / dt;
    ``dt_cap`` makes ``dmax_right`` vanish; ``dt_sup`` is ``Min(t_bar, dt_cap)`` for
    Theorem 5.1, t_bar = sup{t > 0: g(t) < 0} with g = ``t_bar_function`` (time:tbar)."""

    theorem: str
    bound: sp.Expr
    linear: bool
    at_start: sp.Expr
    at_end: sp.Expr
    dmax_left: sp.Expr
    dmax_right: sp.Expr
    dmax_sup: sp.Expr
    dt_cap: sp.Expr
    dt_sup: sp.Expr
    t_bar_function: sp.Expr | None
    comparisons: tuple[Comparison, ...]

    def to_json(self) -> dict[str, Any]:
        return {
            "title": TITLES[self.theorem][0],
            "label": TITLES[self.theorem][1],
            "derived_from": "symabs.theory.control_bound.ControlBound",
            **_fields_json(self),
        }


@dataclass(frozen=True)
class CorollaryDerivation:
    """The derived constants of Corollary 5.3 or 5.6: ``A_left`` = v_max - bound(0)
    (ALeft); ``A_right_general`` = v_max - bound(dt) with alpha_i = c_i M t, ``A_right`` its
    cases "c_i = c" and "c_i = 0" (lemma:zero:deviation) (ARight; 5.6: c_i = 0 only);
    ``xi_bound``: the largest xi with bound(zeta = lambda_low + xi, Z = zeta t) <= v_max."""

    theorem: str
    A_left: sp.Expr
    A_right: dict[str, sp.Expr]
    A_right_general: sp.Expr
    xi_bound: sp.Expr
    comparisons: tuple[Comparison, ...]

    def to_json(self) -> dict[str, Any]:
        return {
            "title": TITLES[self.theorem][0],
            "label": TITLES[self.theorem][1],
            "derived_from": "symabs.theory.control_bound.ControlBound",
            **_fields_json(self),
        }


_PAREN = (
    "the printed (condition:dmax:vmax:plan2) has an unbalanced parenthesis "
    "(docs/errata.md #10); compared with the balanced reading"
)
_ARIGHT_NOTE = (
    "the LaTeX source prints both branches of (ARight) (c_i = 0 if N_i^{m+1} and "
    "every N_l^{m+1} are empty, else c_i = c); they agree (docs/errata.md #5)"
)
_XI_NOTE = (
    "printed: dt v_max (1 + t), derived: 1 + L2 t (equal for L2 = 1, as in Section 6); "
    "the step Z_i(t) = zeta_i(t) t also needs zeta_i nondecreasing (docs/errata.md #4)"
)


@cache
def derive_theorem(theorem: str) -> TheoremDerivation:
    """Derive (deltat:interval), (dmax:interval) of Theorem 5.1 or their 5.5 versions."""
    if theorem not in ("5.1", "5.5"):
        raise ValueError(f"derive_theorem: theorem must be '5.1' or '5.5'; got {theorem!r}")
    s = SYMBOLS
    cM = s.c * s.M if theorem == "5.1" else sp.Integer(0)
    V = _bound(cM)
    V0, V1 = V.subs(s.t, 0), V.subs(s.t, s.dt)
    left, right = _solve_upper(V0, s.v_max, s.d_max), _solve_upper(V1, s.v_max, s.d_max)
    cap = _solve_cap(right)
    P, n = printed_forms(theorem), "" if theorem == "5.1" else "2"
    rows = [
        compare(
            "worst-case control bound, zeta = lambda_low",
            "condition:dmax:vmax:plan",
            V,
            P["bound (condition:dmax:vmax:plan)"],
            note=""
            if theorem == "5.1"
            else "Theorem 5.5's proof is omitted: Theorem 5.1's bound with alpha = 0",
        ),
        compare(
            "bound - lambda_low v_max",
            "condition:dmax:vmax:plan2",
            V - s.lambda_low * s.v_max,
            P["rearranged (condition:dmax:vmax:plan2)"],
            note=_PAREN,
        ),
        compare("d_max bound at t = 0", f"dmax:interval{n}", left, P[f"left (dmax:interval{n})"]),
        compare(
            "d_max bound at t = dt", f"dmax:interval{n}", right, P[f"right (dmax:interval{n})"]
        ),
        compare(
            "dt cap (d_max bound at t = dt stays > 0)",
            f"deltat:interval{n}",
            cap,
            P[f"dt cap (deltat:interval{n})"],
        ),
    ]
    g = None
    if theorem == "5.1":  # H_2(t) <= cbar M t iff g(t) <= 0, as L2^2/(M K) > 0
        g = sp.expand((H_closed_form(2) - s.cbar * s.M * s.t) * s.L2**2 / (s.M * s.K))
        rows.append(
            compare(
                "t_bar: (H_2(t) - cbar M t) L2^2/(M L1 sqrt(N_max))",
                "time:tbar",
                g,
                P["t_bar function (time:tbar)"],
            )
        )
    else:
        p1, c = printed_forms("5.1"), s.c
        rows += [
            compare(f"printed ({a}) at c = 0", b, p1[f"{k} ({a})"].subs(c, 0), P[f"{k} ({b})"])
            for k, a, b in (
                ("dt cap", "deltat:interval", "deltat:interval2"),
                ("left", "dmax:interval", "dmax:interval2"),
                ("right", "dmax:interval", "dmax:interval2"),
            )
        ]
    dt_sup = sp.Min(s.t_bar, cap) if g is not None else cap
    return TheoremDerivation(
        theorem,
        V,
        _is_linear(V, cM),
        V0,
        V1,
        left,
        right,
        sp.Min(left, right),
        cap,
        dt_sup,
        g,
        tuple(rows),
    )


@cache
def derive_corollary(theorem: str) -> CorollaryDerivation:
    """Derive A^L, A^R_i (ALeft, ARight) and the xi_i bound (xi:dfn) of Corollary 5.3/5.6."""
    if theorem not in ("5.3", "5.6"):
        raise ValueError(f"derive_corollary: theorem must be '5.3' or '5.6'; got {theorem!r}")
    s, five3 = SYMBOLS, theorem == "5.3"
    V = _bound(s.c_i * s.M if five3 else sp.Integer(0))
    AL, ARg = sp.expand(s.v_max - V.subs(s.t, 0)), sp.expand(s.v_max - V.subs(s.t, s.dt))
    AR = {
        k: ARg.subs(s.c_i, c)
        for k, c in ((("c_i = c", s.c), ("c_i = 0", 0)) if five3 else (("c_i = 0", 0),))
    }
    if (
        sp.diff(AL, s.d_max).is_negative is not True
        or sp.diff(ARg, s.d_max).is_negative is not True
    ):
        raise ArithmeticError("A^L, A^R_i should decrease in d_max")
    xi = _solve_upper(_bound(s.c_i * s.M if five3 else sp.Integer(0), s.xi), s.v_max, s.xi)
    xi_top, AR_top = (xi.subs(s.c_i, s.c), AR["c_i = c"]) if five3 else (xi, AR["c_i = 0"])
    th, P = derive_theorem("5.1" if five3 else "5.5"), printed_forms(theorem)
    trapezoid = (AL * (s.dt - s.t) + AR_top * s.t) / s.dt
    lbl, iv = ("ARight", "dmax:interval") if five3 else ("corollary:planning2", "dmax:interval2")
    rows = [compare("A_L = v_max - bound(0)", "ALeft", AL, P["A_L (ALeft)"])]
    rows += [
        compare(
            f"A_R, {k} = v_max - bound(dt)",
            lbl,
            e,
            P[f"A_R, {k} ({lbl})"],
            note=_ARIGHT_NOTE if five3 else "",
        )
        for k, e in AR.items()
    ]
    rows += [
        compare(
            f"A_L at d_max = ({iv}) left bound",
            TITLES[theorem][1],
            AL.subs(s.d_max, th.dmax_left),
            sp.Integer(0),
            note="A_L decreases in d_max, so A_L >= 0 follows from the left bound",
            against="the proof's claim A^L >= 0, with equality at the bound",
        ),
        compare(
            f"A_R at d_max = ({iv}) right bound",
            TITLES[theorem][1],
            AR_top.subs(s.d_max, th.dmax_right),
            sp.Integer(0),
            note="A_R decreases in d_max, so A_R >= 0 follows from the right bound",
            against="the proof's claim A^R_i >= 0, with equality at the bound",
        ),
        compare(
            "v_max - bound(t): the trapezoid of fig:remaining:control",
            "fig:remaining:control",
            sp.expand(s.v_max - V.subs(s.c_i, s.c)),
            trapezoid,
            against="the figure: linear from A^L at t = 0 to A^R_i at t = dt",
        ),
        compare(
            "largest xi_i with bound(zeta = lambda_low + xi_i) <= v_max",
            "xi:dfn",
            xi_top,
            P["xi (xi:dfn)"],
            erratum=ERRATUM_XI,
            note=_XI_NOTE,
        ),
        compare(
            "xi_i bound vs the corrected (xi:dfn), 1 + L2 t",
            "xi:dfn",
            xi_top,
            trapezoid / (s.v_max * (1 + s.L2 * s.t)),
            erratum=ERRATUM_XI,
            against="the corrected (xi:dfn) of docs/errata.md #4",
        ),
    ]
    return CorollaryDerivation(theorem, AL, AR, ARg, xi, tuple(rows))


def derive(theorem: str) -> TheoremDerivation | CorollaryDerivation:
    """The derivation of one family: "5.1", "5.5" (theorems) or "5.3", "5.6" (corollaries)."""
    if theorem not in THEOREMS:
        raise ValueError(f"theorem must be one of {', '.join(THEOREMS)}; got {theorem!r}")
    return derive_theorem(theorem) if theorem in ("5.1", "5.5") else derive_corollary(theorem)


# -- a spec's constants, substituted exactly ---------------------------------------------------
def _q(x: Fraction | int) -> sp.Rational:
    x = Fraction(x)
    return sp.Rational(x.numerator, x.denominator)


def _surd(e: sp.Expr, n: int) -> Surd:
    """An exact number of Q(sqrt(n)) given as a sympy expression, as a Surd."""
    parts = _q_sqrt(e)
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
        return {**_fields_json(self), "values": {str(k): str(v) for k, v in self.values.items()}}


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
        out = _fields_json(self)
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


# -- the report --------------------------------------------------------------------------------
@dataclass(frozen=True)
class ConstraintsReport:
    """What ``symabs formulas --constraints`` prints: the families (derived forms and their
    comparisons with the paper) and, with a design, the spec's numbers.

    ``to_json()`` (machine form), ``latex()`` (a LaTeX fragment: per family each derived and
    printed form with "agrees" or the erratum pointer), ``table_rows()`` (tuples under
    :data:`TABLE_HEADER`, for a plain table) and ``verdicts()`` (one line per family)."""

    families: tuple[TheoremDerivation | CorollaryDerivation, ...]
    spec: SpecConstraints | None = None

    def verdicts(self) -> dict[str, str]:
        """Per family "agrees", or the non-agreeing verdicts with label and erratum."""
        out = {}
        for f in self.families:
            bad = sorted(
                {
                    f"{c.verdict} ({c.label}, {c.erratum or 'no erratum'})"
                    for c in f.comparisons
                    if c.verdict != "agrees"
                }
            )
            out[f.theorem] = "; ".join(bad) or "agrees"
        return out

    def to_json(self) -> dict[str, Any]:
        return {
            "families": [f.to_json() for f in self.families],
            "verdicts": self.verdicts(),
            "spec": None if self.spec is None else self.spec.to_json(),
        }

    def table_rows(self) -> list[tuple[str, str, str, str, str]]:
        rows = [
            (f.theorem, c.label, c.quantity, c.verdict, _detail(c))
            for f in self.families
            for c in f.comparisons
        ]
        if self.spec is not None:
            sc = self.spec.to_json()
            rows += [
                (sc["theorem"], "spec", k, str(sc[k]), sc["source"])
                for k in ("dt", "dmax", "dt_sup", "dmax_sup", "A_left", "in_region", "lambdas_ok")
            ]
        return rows

    def latex(self) -> str:
        return "\n".join(_latex_family(f) for f in self.families)


def _detail(c: Comparison) -> str:
    if c.verdict == "agrees":
        return c.note
    cex = "" if c.counterexample is None else f"; counterexample {c.counterexample}"
    return f"difference {c.difference}{cex}; see {c.erratum or 'no erratum'}"


def _tex_text(s: str) -> str:
    return s.replace("_", r"\_").replace("#", r"\#").replace("^", r"\^{}")


def _latex_family(f: TheoremDerivation | CorollaryDerivation) -> str:
    title, label = TITLES[f.theorem]
    out = [rf"\subsection*{{{title} (\texttt{{{_tex_text(label)}}})}}"]
    for c in f.comparisons:
        v = (
            "agrees"
            if c.verdict == "agrees"
            else (
                rf"{c.verdict}: difference ${_latex(c.difference)}$, see "
                rf"\texttt{{{_tex_text(c.erratum or 'no erratum')}}}"
            )
        )
        out += [
            rf"\paragraph{{{_tex_text(c.quantity)} (\texttt{{{_tex_text(c.label)}}})}}",
            rf"derived \[ {_latex(c.derived)} \] {_tex_text(c.against)} "
            rf"\[ {_latex(c.printed)} \]",
            f"{v}.",
        ]
    return "\n".join(out)


def constraints_report(theorem: str | None = None, spec: Any = None) -> ConstraintsReport:
    """The derivations of one family (``theorem`` in :data:`THEOREMS`) or of all four and,
    when ``spec`` is a design (``symabs.theory.design.design(load_spec(path))``), its numbers.

    Examples
    --------
    >>> rep = constraints_report()
    >>> rep.verdicts()["5.5"], rep.verdicts()["5.6"]
    ('agrees', 'disagrees (xi:dfn, docs/errata.md #4)')
    >>> rep.table_rows()[2][:4]
    ('5.1', 'dmax:interval', 'd_max bound at t = 0', 'agrees')
    """
    fams = tuple(derive(t) for t in (THEOREMS if theorem is None else (theorem,)))
    return ConstraintsReport(fams, None if spec is None else spec_constraints(spec))


# -- docs/formulas.md --------------------------------------------------------------------------
def _md_math(e: sp.Expr) -> list[str]:
    return ["", "$$", _latex(e), "$$", ""]


def _md_comparison(c: Comparison) -> list[str]:
    out = [
        f"### {c.quantity} (`{c.label}`)",
        "",
        "Derived:",
        *_md_math(c.derived),
        f"{c.against[0].upper()}{c.against[1:]} (`{c.label}`):",
        *_md_math(c.printed),
    ]
    if c.verdict == "agrees":
        return [*out, "**Verdict: agrees**" + (f" ({c.note})." if c.note else "."), ""]
    out += [
        f"**Verdict: {c.verdict}**, see {c.erratum or 'no erratum'}. Difference:",
        *_md_math(c.difference),
    ]
    if c.counterexample:
        out += [
            "Exact counterexample: "
            + ", ".join(f"{k} = {v}" for k, v in c.counterexample.items())
            + ".",
            "",
        ]
    return [*out, f"Note: {c.note}.", ""] if c.note else out


def formulas_markdown() -> str:
    """The text of ``docs/formulas.md``: every family, derived vs printed, verdict, label."""
    out = [
        "# Derived constraints of Theorems 5.1, 5.5 and Corollaries 5.3, 5.6",
        "",
        f"Generated by `{DOC_COMMAND}` (`symabs.theory.derivations.formulas_markdown`); do not edit.",
        "Every derived form comes from `symabs.theory.control_bound.ControlBound` with sympy symbols",
        "(zeta_i = lambda_low, Z_i(t) = zeta_i t; K = L1 sqrt(N_max); cM = c M, c = cbar^(m-1),",
        "for Theorem 5.1, 0 for Theorem 5.5) by `sympy.solve`.  Verdicts: agrees (the",
        "difference simplifies to 0), disagrees (an exact counterexample at a rational point)",
        "or undecided.  API: `symabs.theory.derivations.constraints_report(theorem=None, spec=None)`",
        "(`spec`: `symabs.theory.design.design(load_spec(path))`) with `.to_json()`, `.latex()`,",
        "`.table_rows()`; `symabs.plot.plot_admissible_region(report, path)` draws a spec's",
        "(dt, d_max) region.  CLI: `symabs formulas --constraints [--theorem 5.1|5.5|5.3|5.6]",
        "[--latex | --json] [SPEC] [--plot FILE]`.",
        "",
    ]
    for name in THEOREMS:
        f = derive(name)
        out += [f"## {TITLES[name][0]} (`{TITLES[name][1]}`)", ""]
        if isinstance(f, TheoremDerivation):
            out += [
                f"The bound is linear in t (checked by sympy): {f.linear}.  Derived "
                "admissible set: dt < dt_sup and d_max <= dmax_sup(dt) with",
                *_md_math(sp.Eq(sp.Symbol("dt_sup"), f.dt_sup)),
                *_md_math(sp.Eq(sp.Symbol("dmax_sup"), f.dmax_sup)),
            ]
        for c in f.comparisons:
            out += _md_comparison(c)
    return re.sub(r"\n{3,}", "\n\n", "\n".join(out)).rstrip("\n") + "\n"


def write_formulas_doc(path: str | Path) -> Path:
    """Write :func:`formulas_markdown` to ``path`` (UTF-8, LF line ends)."""
    p = Path(path)
    p.write_text(formulas_markdown(), encoding="utf-8", newline="\n")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m symabs.theory.derivations [--write PATH | --check PATH]`` (default: print)."""
    ap = argparse.ArgumentParser(prog="python -m symabs.theory.derivations")
    ap.add_argument("--write", metavar="PATH", help="write docs/formulas.md to PATH")
    ap.add_argument("--check", metavar="PATH", help="exit 1 if PATH differs from the output")
    a = ap.parse_args(argv)
    if a.write:
        write_formulas_doc(a.write)
    elif a.check:
        same = Path(a.check).read_text(encoding="utf-8") == formulas_markdown()
        print("up to date" if same else f"{a.check} is stale: run {DOC_COMMAND}")
        return 0 if same else 1
    else:
        sys.stdout.write(formulas_markdown())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
