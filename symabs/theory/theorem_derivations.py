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

Each derived form is compared with the printed equation
(:func:`symabs.theory.printed_equations.compare`, three-valued: "agrees", "disagrees" only
with an exact counterexample at a rational point, "undecided").  A spec's constants are
substituted exactly by :mod:`symabs.theory.spec_constraints`;
:func:`symabs.theory.derivations.constraints_report` puts everything into one report.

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

from dataclasses import dataclass
from functools import cache
from typing import Any

import sympy as sp

from .bounds import H_closed_form
from .control_bound import ControlBound
from .printed_equations import (
    SYMBOLS,
    THEOREMS,
    TITLES,
    Comparison,
    compare,
    fields_json,
    printed_forms,
)

__all__ = [
    "TheoremDerivation",
    "CorollaryDerivation",
    "derive_theorem",
    "derive_corollary",
    "derive",
    "ERRATUM_XI",
]

ERRATUM_XI = "docs/errata.md #4"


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


def _family_json(f: TheoremDerivation | CorollaryDerivation) -> dict[str, Any]:
    """The JSON form of a derived family: its title and label in the paper, then its fields."""
    return {
        "title": TITLES[f.theorem][0],
        "label": TITLES[f.theorem][1],
        "derived_from": "symabs.theory.control_bound.ControlBound",
        **fields_json(f),
    }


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
        return _family_json(self)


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
        return _family_json(self)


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
    rows, g = _theorem_rows(theorem, V, left, right, cap)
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


def _theorem_rows(
    theorem: str, V: sp.Expr, left: sp.Expr, right: sp.Expr, cap: sp.Expr
) -> tuple[list[Comparison], sp.Expr | None]:
    """The comparisons of :func:`derive_theorem` with the printed equations, and the t_bar
    function g of (time:tbar) (Theorem 5.1; None for 5.5, whose rows add the printed 5.1
    forms at c = 0 instead)."""
    s = SYMBOLS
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
    return rows, g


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
    th = derive_theorem("5.1" if five3 else "5.5")
    rows = _corollary_rows(theorem, V, AL, AR, AR_top, xi_top, th)
    return CorollaryDerivation(theorem, AL, AR, ARg, xi, tuple(rows))


def _corollary_rows(
    theorem: str,
    V: sp.Expr,
    AL: sp.Expr,
    AR: dict[str, sp.Expr],
    AR_top: sp.Expr,
    xi_top: sp.Expr,
    th: TheoremDerivation,
) -> list[Comparison]:
    """The comparisons of :func:`derive_corollary`: A^L and A^R_i (ALeft, ARight) with the
    printed ones and at the theorem's d_max bounds (``th``), then :func:`_slack_rows`."""
    s, five3, P = SYMBOLS, theorem == "5.3", printed_forms(theorem)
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
    ]
    return rows + _slack_rows(V, xi_top, trapezoid, P["xi (xi:dfn)"])


def _slack_rows(
    V: sp.Expr, xi_top: sp.Expr, trapezoid: sp.Expr, printed_xi: sp.Expr
) -> list[Comparison]:
    """The comparisons of :func:`derive_corollary` about the slack v_max - bound: the
    trapezoid of fig:remaining:control, and the xi_i bound against (xi:dfn) as printed and
    as corrected (docs/errata.md #4)."""
    s = SYMBOLS
    return [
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
            printed_xi,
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


def derive(theorem: str) -> TheoremDerivation | CorollaryDerivation:
    """The derivation of one family: "5.1", "5.5" (theorems) or "5.3", "5.6" (corollaries)."""
    if theorem not in THEOREMS:
        raise ValueError(f"theorem must be one of {', '.join(THEOREMS)}; got {theorem!r}")
    return derive_theorem(theorem) if theorem in ("5.1", "5.5") else derive_corollary(theorem)
