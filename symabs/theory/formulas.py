"""Regeneration of the Appendix formulas for H_m (functions:Hkappa).

For each k, the closed form of :func:`symabs.theory.bounds.H_closed_form` is checked
two ways, both exact (sympy):

* against the recursion (functions:Hkappa), in its equivalent differential
  form ``H_k(0) = 0`` and ``H_k' = L2 H_k + K H_{k-1}`` (K = L1 sqrt(N_max)),
  which characterises ``H_k = K int_0^t e^(L2(t-s)) H_{k-1}(s) ds``;
* against the formula printed in the Appendix (H_2, H_3, general m >= 4).

Examples
--------
>>> rep = formulas_report(4)
>>> [r.agrees_with_appendix for r in rep.rows]
[True, True, True, True]
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import sympy as sp

from .bounds import HSYMS, H_appendix, H_closed_form

__all__ = ["FormulaRow", "FormulasReport", "formulas_report"]


@dataclass(frozen=True)
class FormulaRow:
    k: int
    closed_form: sp.Expr
    appendix: sp.Expr
    satisfies_recursion: bool
    agrees_with_appendix: bool
    derive_ms: float

    def to_json(self) -> dict[str, Any]:
        return {
            "k": self.k,
            "closed_form": str(self.closed_form),
            "latex": sp.latex(self.closed_form),
            "appendix": str(self.appendix),
            "satisfies_recursion": self.satisfies_recursion,
            "agrees_with_appendix": self.agrees_with_appendix,
            "derive_ms": round(self.derive_ms, 3),
            "label": "functions:Hkappa",
        }


@dataclass(frozen=True)
class FormulasReport:
    rows: tuple[FormulaRow, ...]

    @property
    def ok(self) -> bool:
        return all(r.satisfies_recursion and r.agrees_with_appendix for r in self.rows)

    def to_json(self) -> dict[str, Any]:
        return {"ok": self.ok, "formulas": [r.to_json() for r in self.rows]}


def _is_zero(e: sp.Expr) -> bool:
    return sp.simplify(sp.expand(e)) == 0


def formulas_report(m: int) -> FormulasReport:
    """H_1 .. H_m: closed forms, recursion check and Appendix agreement."""
    if m < 1:
        from ..core.errors import HypothesisViolation

        raise HypothesisViolation(
            f"H_m is defined for m >= 1 (functions:Hkappa); got m={m}",
            label="functions:Hkappa",
            field="m",
        )
    t, L1, L2, N, M = HSYMS
    K = L1 * sp.sqrt(N)
    rows = []
    prev = None
    for k in range(1, m + 1):
        t0 = time.perf_counter()
        H = H_closed_form(k)
        ms = (time.perf_counter() - t0) * 1000
        if k == 1:
            rec = _is_zero(sp.diff(H, t) - M) and H.subs(t, 0) == 0
        else:
            rec = _is_zero(sp.diff(H, t) - L2 * H - K * prev) and _is_zero(H.subs(t, 0))
        app = H_appendix(k)
        rows.append(FormulaRow(k, H, app, bool(rec), _is_zero(H - app), ms))
        prev = H
    return FormulasReport(tuple(rows))
