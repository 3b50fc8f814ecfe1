"""Derivations on demand (issue 13): the constraints of Theorems 5.1/5.5 and Corollaries
5.3/5.6 derived by sympy from ControlBound, compared with the paper and with TheoremBounds."""

from __future__ import annotations

import dataclasses
import json
from fractions import Fraction as F
from pathlib import Path

import pytest
import sympy as sp
from hypothesis import example, given
from hypothesis import strategies as st

from symabs.spec.parse import load_spec, parse_spec
from symabs.theory.bounds import TheoremBounds
from symabs.theory.derivations import TABLE_HEADER, constraints_report, formulas_markdown, main
from symabs.theory.design import design
from symabs.theory.printed_equations import SYMBOLS, THEOREMS, compare, printed_forms
from symabs.theory.spec_constraints import spec_constraints, spec_region
from symabs.theory.theorem_derivations import derive, derive_corollary, derive_theorem

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = ROOT / "examples"
S = SYMBOLS


def _bundled() -> list[Path]:
    out = []
    for p in sorted([*EXAMPLES.glob("*.toml"), *EXAMPLES.glob("errata/*.toml")]):
        s = load_spec(p)
        if s.bounds is not None and s.design is not None:
            out.append(p)
    return out


def _variants() -> dict[str, str]:
    """Section 6 variants where Theorem 5.1 applies (m = 1) or N_max > 1 (sqrt(N_max))."""
    txt = (EXAMPLES / "paper_section6.toml").read_text()
    free = txt.replace('dt = "3/14"', "").replace('dmax = "9/14"', "")
    return {
        "m1_tool_choice": free.replace("m = 2", "m = 1"),
        "m1_given": txt.replace("m = 2", "m = 1"),
        "nmax2": free.replace("4 = { neighbors = [3],", "4 = { neighbors = [3, 2],"),
        "nmax3_m1": free.replace("m = 2", "m = 1").replace(
            "4 = { neighbors = [3],", "4 = { neighbors = [3, 1, 2],"
        ),
    }


DESIGNS = {p.name: design(load_spec(p)) for p in _bundled()}
DESIGNS.update({k: design(parse_spec(t, k)) for k, t in _variants().items()})


# -- the derivations and the paper --------------------------------------------------------------
def test_bundled_examples_found():
    assert {"paper_section6.toml", "section6_lambda_high_1.toml"} <= set(DESIGNS)
    assert {D.theorem for D in DESIGNS.values()} == {"5.1", "5.5"}


@pytest.mark.parametrize("theorem", THEOREMS)
def test_every_printed_form_agrees_except_xi(theorem):
    f = derive(theorem)
    assert f.comparisons
    for c in f.comparisons:
        if c.quantity.startswith("largest xi_i"):
            assert c.verdict == "disagrees" and c.erratum == "docs/errata.md #4"
            assert c.counterexample is not None and c.counterexample["L2"] != "1"
            # the difference is exactly the (1 + t) vs (1 + L2 t) of the erratum
            assert sp.simplify(c.difference.subs(S.L2, 1)) == 0
        else:
            assert c.verdict == "agrees", (c.quantity, c.difference)
            assert c.difference == 0


@pytest.mark.parametrize("theorem", ["5.1", "5.5"])
def test_theorem_derivation_is_linear_and_solved(theorem):
    th = derive_theorem(theorem)
    assert th.linear
    assert sp.diff(th.bound, S.t, 2) == 0
    # each d_max bound makes the bound equal v_max at its end of the trapezoid
    assert sp.simplify(th.at_start.subs(S.d_max, th.dmax_left) - S.v_max) == 0
    assert sp.simplify(th.at_end.subs(S.d_max, th.dmax_right) - S.v_max) == 0
    assert sp.simplify(th.dmax_right.subs(S.dt, th.dt_cap)) == 0
    assert isinstance(th.dmax_sup, sp.Min)
    assert (th.t_bar_function is None) == (theorem == "5.5")


def test_theorem_5_5_printed_is_5_1_at_c0():
    th = derive_theorem("5.5")
    rows = [c for c in th.comparisons if c.quantity.endswith("at c = 0")]
    assert len(rows) == 3 and all(c.verdict == "agrees" for c in rows)
    assert sp.simplify(derive_theorem("5.1").dt_cap.subs(S.c, 0) - th.dt_cap) == 0


def test_t_bar_function_is_the_printed_time_tbar():
    g = derive_theorem("5.1").t_bar_function
    printed = sp.exp(S.L2 * S.t) - (S.L2 + S.cbar * S.L2**2 / (S.L1 * sp.sqrt(S.N_max))) * S.t - 1
    assert sp.simplify(g - printed) == 0


def test_corollary_constants():
    c3, c6 = derive_corollary("5.3"), derive_corollary("5.6")
    assert set(c3.A_right) == {"c_i = c", "c_i = 0"} and set(c6.A_right) == {"c_i = 0"}
    assert sp.simplify(c3.A_right["c_i = 0"] - c6.A_right["c_i = 0"]) == 0
    assert sp.simplify(c3.A_left - c6.A_left) == 0
    # A^R_i is A^L-like slack at t = dt: v_max - ControlBound at t = dt
    th = derive_theorem("5.1")
    assert sp.simplify(c3.A_right["c_i = c"] - (S.v_max - th.at_end)) == 0


def test_printed_transcriptions_have_labels():
    for t in THEOREMS:
        for key in printed_forms(t):
            assert key.endswith(")") and "(" in key


def test_compare_is_three_valued():
    assert compare("q", "l", S.t * S.L2, S.t).verdict == "disagrees"
    # nonzero but not in Q(sqrt(n)) at the rational points: no exact counterexample
    c = compare("q", "l", sp.exp(S.t), 1 + S.t)
    assert c.verdict == "undecided" and c.counterexample is None
    assert compare("q", "l", sp.sqrt(S.N_max) ** 2, S.N_max).verdict == "agrees"


def test_bad_theorem():
    with pytest.raises(ValueError, match="5.2"):
        derive("5.2")
    with pytest.raises(TypeError):
        spec_constraints(load_spec(EXAMPLES / "paper_section6.toml"))


# -- a spec's numbers equal TheoremBounds's -----------------------------------------------------
@pytest.mark.parametrize("name", sorted(DESIGNS))
def test_spec_values_equal_theorem_bounds(name):
    D = DESIGNS[name]
    tb, sc = D.bounds, spec_constraints(D)
    assert sc.theorem == D.theorem == tb.theorem
    assert sc.dt_sup.sympy() == tb.dt_cap.sympy()
    assert sc.dmax_sup.sympy() == tb.dmax_sup(D.dt).sympy()
    assert sc.A_left == tb.A_left(D.dt, D.dmax)
    assert all(sc.A_right[i] == a.A_right for i, a in D.agents.items())
    # the same numbers straight from the derived sympy expressions, simplified by sympy
    region = sc.regions[D.theorem]
    th = derive_theorem(D.theorem)
    vals = {**region.values, S.dt: sp.Rational(D.dt.numerator, D.dt.denominator)}
    assert sp.simplify(th.dt_cap.subs(vals) - tb.dt_cap.sympy()) == 0
    assert sp.simplify(th.dmax_sup.subs(vals) - tb.dmax_sup(D.dt).sympy()) == 0
    assert sc.in_region == (D.dt < tb.dt_cap and 0 < D.dmax <= tb.dmax_sup(D.dt))
    if D.theorem == "5.1":
        assert region.t_bar == tb.tbar and sc.regions.keys() == {"5.1"}
    else:
        assert set(sc.regions) == {"5.5", "5.1"}


def test_section6_numbers():
    sc = spec_constraints(DESIGNS["paper_section6.toml"])
    assert (sc.dt_sup.sympy(), sc.dmax_sup.sympy()) == (sp.Rational(6, 13), sp.Rational(135, 196))
    assert (sc.dt, sc.dmax) == (F(3, 14), F(9, 14)) and sc.admissible
    # the paper's printed numbers are for lambda_high = 1, which breaks (zeta:and:lambdas)
    sc1 = spec_constraints(DESIGNS["section6_lambda_high_1.toml"])
    assert (sc1.dt_sup.sympy(), sc1.dmax_sup.sympy()) == (sp.Rational(3, 7), sp.Rational(9, 14))
    assert sc1.in_region and not sc1.lambdas_ok and not sc1.admissible


def test_section6_region_contains_the_papers_point_exactly(tmp_path):
    from symabs.plot import plot_admissible_region

    rep = constraints_report(spec=DESIGNS["paper_section6.toml"])
    r55, r51 = rep.spec.regions["5.5"], rep.spec.regions["5.1"]
    assert r55.contains(F(3, 14), F(9, 14))
    assert r55.contains(F(3, 14), F(135, 196)) and not r55.contains(
        F(3, 14), F(135, 196) + F(1, 10**12)
    )
    assert not r55.contains(F(6, 13), F(1, 10**9)) and r55.contains(
        F(6, 13) - F(1, 10**6), F(1, 10**9)
    )
    # Theorem 5.1 with the spec's cbar = 1/2 does not admit the point: the gain of Theorem 5.5
    assert r51.cbar == F(1, 2) and r51.cbar_source == "spec"
    assert r51.dt_sup.sympy() == sp.Rational(6, 23) and not r51.contains(F(3, 14), F(9, 14))
    fig = plot_admissible_region(rep, tmp_path / "region.png")
    assert (tmp_path / "region.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    (ax,) = fig.axes
    assert ax.get_xlabel().startswith("dt (") and ax.get_ylabel().startswith("d_max (")
    labels = [ln.get_label() for ln in ax.lines]
    assert "design (3/14, 9/14), inside" in labels and any("Thm 5.5" in x for x in labels)
    fig2 = plot_admissible_region(spec_constraints(DESIGNS["m1_tool_choice"]), tmp_path / "r.png")
    assert any("Thm 5.1" in ln.get_label() for ln in fig2.axes[0].lines)


def test_cbar_default_when_absent():
    D = DESIGNS["paper_section6.toml"]
    tb = dataclasses.replace(D.bounds, cbar=None)
    r = spec_region(tb, "5.1")
    assert r.cbar == F(1, 2) and r.cbar_source.startswith("default")
    assert r.dt_sup == spec_constraints(D).regions["5.1"].dt_sup


fracs = st.fractions(min_value=F(1, 20), max_value=F(5), max_denominator=40)
unit = st.fractions(min_value=F(0), max_value=F(39, 40), max_denominator=40)


@given(
    L1=fracs,
    L2=fracs,
    vmax=fracs,
    nmax=st.integers(1, 6),
    m=st.integers(1, 4),
    lam=st.tuples(unit, unit).map(sorted),
    cbar=unit.filter(lambda x: x > 0),
    dt=st.fractions(min_value=F(1, 100), max_value=F(2), max_denominator=100),
    dmax=st.fractions(min_value=F(1, 100), max_value=F(1), max_denominator=100),
    zero_dev=st.booleans(),
)
@example(
    L1=F(1),
    L2=F(1),
    vmax=F(5),
    nmax=1,
    m=2,
    lam=[F(0), F(0)],
    cbar=F(1, 2),
    dt=F(1, 2),
    dmax=F(1, 2),
    zero_dev=True,
)  # Q = 0: no bound on dt (deltat:interval2)
def test_property_derived_equals_theorem_bounds(
    L1, L2, vmax, nmax, m, lam, cbar, dt, dmax, zero_dev
):
    M = vmax + 1
    tb = TheoremBounds.build(M, L1, L2, vmax, nmax, m, lam[0], lam[1], cbar, zero_dev=zero_dev)
    r = spec_region(tb)
    if tb.dt_cap is None:
        assert r.dt_sup is None
    else:
        assert r.dt_sup == tb.dt_cap and r.dt_sup.sympy() == tb.dt_cap.sympy()
    assert r.dmax_sup(dt) == tb.dmax_sup(dt)
    th = derive_theorem(tb.theorem)
    q = sp.Rational(dt.numerator, dt.denominator)
    assert (
        sp.radsimp(th.dmax_left.subs({**r.values, S.dt: q}) - tb.dmax_bound_left(dt).sympy()) == 0
    )
    cor = derive_corollary("5.3" if tb.theorem == "5.1" else "5.6")
    vals = {**r.values, S.dt: q, S.d_max: sp.Rational(dmax.numerator, dmax.denominator)}
    cM = tb.cM
    AR = cor.A_right_general.subs(
        {**vals, S.c_i: sp.Rational(cM.numerator, cM.denominator) / vals[S.M]}
    )
    assert sp.radsimp(AR - tb.A_right(dt, dmax, cM).sympy()) == 0
    assert sp.radsimp(cor.A_left.subs(vals) - tb.A_left(dt, dmax).sympy()) == 0


# -- the report, the docs --------------------------------------------------------------------
def test_report_forms():
    rep = constraints_report(spec=DESIGNS["paper_section6.toml"])
    j = json.loads(json.dumps(rep.to_json()))
    assert [f["theorem"] for f in j["families"]] == list(THEOREMS)
    expr = j["families"][0]["dt_cap"]
    assert set(expr) == {"str", "srepr", "latex"}
    assert expr["srepr"] == sp.srepr(derive_theorem("5.1").dt_cap)
    assert j["spec"]["dt_sup"] == "6/13" and j["spec"]["dmax_sup"] == "135/196"
    assert rep.verdicts() == {
        "5.1": "agrees",
        "5.5": "agrees",
        "5.3": "disagrees (xi:dfn, docs/errata.md #4)",
        "5.6": "disagrees (xi:dfn, docs/errata.md #4)",
    }
    rows = rep.table_rows()
    assert all(len(r) == len(TABLE_HEADER) for r in rows)
    assert ("5.5", "spec", "dmax_sup", "135/196") in [r[:4] for r in rows]
    tex = rep.latex()
    assert tex.count(r"\subsection*") == 4 and r"docs/errata.md \#4" in tex
    assert "agrees" in tex and r"\underline{\lambda}" in tex
    one = constraints_report("5.6")
    assert [f.theorem for f in one.families] == ["5.6"] and one.spec is None


def test_formulas_doc_is_up_to_date():
    committed = (ROOT / "docs" / "formulas.md").read_text(encoding="utf-8")
    assert formulas_markdown() == committed, (
        "run: python -m symabs.theory.derivations --write docs/formulas.md"
    )
    assert main(["--check", str(ROOT / "docs" / "formulas.md")]) == 0
