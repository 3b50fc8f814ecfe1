"""The constraints report of ``symabs formulas --constraints [--theorem 5.1|5.5|5.3|5.6]
[--latex | --json] [SPEC] [--plot FILE]`` (:func:`constraints_report`; ``--plot``:
:func:`symabs.plot.plot_admissible_region`) and ``docs/formulas.md``
(:func:`formulas_markdown`; ``python -m symabs.theory.derivations --write docs/formulas.md``
regenerates it).

The derivations are split by what they are about: the symbols, the printed equations and
the three-valued comparison (:mod:`symabs.theory.printed_equations`); the derivations of
Theorems 5.1/5.5 (discretizations:for:planning, discretizations:for:planning:zero:dev) and
Corollaries 5.3/5.6 (corollary:planning, corollary:planning2) from the one worst-case control
bound (:mod:`symabs.theory.theorem_derivations`); a spec's constants substituted exactly
(:mod:`symabs.theory.spec_constraints`).  This module puts them into one report.

Examples
--------
>>> rep = constraints_report("5.5")
>>> rep.verdicts()
{'5.5': 'agrees'}
>>> TABLE_HEADER
('theorem', 'label', 'quantity', 'result', 'detail')
"""

from __future__ import annotations

import argparse
import re
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import sympy as sp

from .printed_equations import THEOREMS, TITLES, Comparison, paper_latex
from .spec_constraints import SpecConstraints, spec_constraints
from .theorem_derivations import CorollaryDerivation, TheoremDerivation, derive

__all__ = [
    "TABLE_HEADER",
    "DOC_COMMAND",
    "ConstraintsReport",
    "constraints_report",
    "formulas_markdown",
    "write_formulas_doc",
    "main",
]

TABLE_HEADER = ("theorem", "label", "quantity", "result", "detail")
DOC_COMMAND = "python -m symabs.theory.derivations --write docs/formulas.md"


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
                rf"{c.verdict}: difference ${paper_latex(c.difference)}$, see "
                rf"\texttt{{{_tex_text(c.erratum or 'no erratum')}}}"
            )
        )
        out += [
            rf"\paragraph{{{_tex_text(c.quantity)} (\texttt{{{_tex_text(c.label)}}})}}",
            rf"derived \[ {paper_latex(c.derived)} \] {_tex_text(c.against)} "
            rf"\[ {paper_latex(c.printed)} \]",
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
    return ["", "$$", paper_latex(e), "$$", ""]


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
