"""The paper's side of the derivations: the sympy symbols (:data:`SYMBOLS`), the equations
as printed in the paper's LaTeX (:func:`printed_forms`: condition:dmax:vmax:plan,
condition:dmax:vmax:plan2, deltat:interval, dmax:interval, time:tbar, ALeft, ARight, xi:dfn
and their Theorem 5.5 / Corollary 5.6 versions) and the three-valued comparison of a derived
form with a printed one (:func:`compare`: "agrees", "disagrees" only with an exact
counterexample at a rational point, "undecided").  The derivations themselves are in
:mod:`symabs.theory.theorem_derivations`; the report in :mod:`symabs.theory.derivations`."""

from __future__ import annotations

from dataclasses import dataclass, fields
from fractions import Fraction
from typing import Any

import sympy as sp

from ..core.exact import Surd, fraction_str

__all__ = [
    "SYMBOLS",
    "Symbols",
    "THEOREMS",
    "VERDICTS",
    "TITLES",
    "Comparison",
    "compare",
    "printed_forms",
    "paper_latex",
    "fields_json",
    "q_sqrt_parts",
]

THEOREMS = ("5.1", "5.5", "5.3", "5.6")
VERDICTS = ("agrees", "disagrees", "undecided")
TITLES = {
    "5.1": ("Theorem 5.1", "discretizations:for:planning"),
    "5.5": ("Theorem 5.5", "discretizations:for:planning:zero:dev"),
    "5.3": ("Corollary 5.3", "corollary:planning"),
    "5.6": ("Corollary 5.6", "corollary:planning2"),
}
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


def paper_latex(e: sp.Expr) -> str:
    """LaTeX in the paper's notation (lambda_low underlined, dt as delta t, ...)."""
    names = {x: _TEX_NAMES[x.name] for x in e.free_symbols if x.name in _TEX_NAMES}
    return sp.latex(e, symbol_names=names)


def _expr_json(e: sp.Expr) -> dict[str, str]:
    return {"str": str(e), "srepr": sp.srepr(e), "latex": paper_latex(e)}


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


def fields_json(obj: Any) -> dict[str, Any]:
    return {f.name: _jsonable(getattr(obj, f.name)) for f in fields(obj)}


def q_sqrt_parts(e: sp.Expr) -> tuple[sp.Rational, sp.Rational, int] | None:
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
        parts = q_sqrt_parts(diff.subs(point))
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
        return fields_json(self)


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
