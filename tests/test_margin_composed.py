"""Printed margins are the composed bound; a refutation is a proof (issue 24 item 4).

``post``'s eps must bound the shown centre's distance to the exact chi_i(dt) (Definition 3.4,
planning:condition), including the rounding of x_G + delta; and an empty Post caused by the
margin alone (r_i - eps < 0 near a cell face, r_i = 0 when lambda_low = 0) is never a
counterexample of ``agent.i.workspace`` (remark:post:nonempty).  Oracles written here: exact
rationals for static and constant dynamics (chi_i(dt) = x_G + c dt), mpmath's ODE solver for
``f_1 = sin(x2 - x1)``.
"""

from __future__ import annotations

import json
from fractions import Fraction
from pathlib import Path

import mpmath
import pytest
from hypothesis import given
from hypothesis import strategies as st
from inprocess import cli
from support import mpf, spec_text

from symabs.certify.workspace import workspace_obligation
from symabs.core.status import Status
from symabs.engine.transys import AgentAbstraction
from symabs.spec.parse import load_spec, parse_spec
from symabs.theory.design import design

SPECS = Path(__file__).resolve().parent / "specs"
CONST = "constant_field_1d.toml"  # dx/dt = c on [-1, 1], the exact oracle


def _centre(D, k: int) -> Fraction:
    g = D.grid
    return Fraction(g.lo[0]) + (k + Fraction(1, 2)) * Fraction(g.h[0])


def test_static_agent_post_eps_bounds_the_centre(section6_design) -> None:
    """Agent 2 of Section 6 does not move: chi_2(dt) = x_G exactly.  The shown eps was the
    pattern's 1e-121 beside a centre 1e-16 off; it is now the composed bound."""
    argv = ("examples/paper_section6.toml", "--agent", "2", "--cells", "30,30", "--json")
    code, out, err = cli("post", *argv)
    assert code == 0, err
    js = json.loads(out)
    g = section6_design.grid
    exact = [Fraction(g.lo[a]) + (30 + Fraction(1, 2)) * Fraction(g.h[a]) for a in range(2)]
    dist2 = sum((Fraction(c) - e) ** 2 for c, e in zip(js["center"], exact, strict=True))
    assert dist2 <= Fraction(js["eps"]) ** 2
    assert js["eps"] > 1e-17 and js["rule_eps"] <= js["eps"]


@given(
    st.fractions(min_value=Fraction(-7, 4), max_value=Fraction(7, 4), max_denominator=40),
    st.integers(0, 9),
)
def test_constant_drift_post_eps_bounds_the_centre(c: Fraction, k: int) -> None:
    D = design(parse_spec(spec_text(CONST, c=f"{c.numerator}/{c.denominator}", lam="1/2")))
    res = AgentAbstraction(D, "1").post([[k]])
    chi = _centre(D, k) + c * D.dt
    assert abs(Fraction(res.center[0]) - chi) <= Fraction(res.eps)


def test_moving_agent_post_eps_against_mpmath() -> None:
    spec = load_spec(SPECS / "workspace_sampler_miss.toml")
    D = design(spec)
    for k1, k2 in ((100, 200), (384, 191), (0, 383)):
        res = AgentAbstraction(D, "1").post([[k1], [k2]])
        mpmath.mp.dps = 30
        x1, x2 = (mpf(_centre(D, k)) for k in (k1, k2))
        chi = mpmath.odefun(lambda t, y, x2=x2: mpmath.sin(x2 - y), 0, x1)(mpf(D.dt))
        assert abs(mpmath.mpf(res.center[0]) - chi) <= res.eps


def test_margin_alone_is_never_a_counterexample() -> None:
    """r_1 = 0 (lambda_low = 0) and c dt = h/2: chi_1(dt) lies on a cell face, the edge
    cell's on the workspace boundary.  The engine's rule (cells containing B(c, eps))
    lists nothing there, yet chi_1(dt) is in the workspace: ``table`` counts the 10
    configurations undecided, none blocking, and the check says the same: unknown with
    the count, never refuted (issue 24 item 4)."""
    D = design(parse_spec(spec_text(CONST, c="2/5", lam="0")))
    assert D.agents["1"].zeta.radius_exact() == 0 and D.dt * Fraction(2, 5) == D.grid.h[0] / 2
    tab = AgentAbstraction(D, "1").table()
    assert (tab.blocking, tab.undecided, tab.transitions) == (0, 10, 0)
    o = workspace_obligation(D, "1")
    assert o.verdict is Status.UNKNOWN and "10 configurations undecided" in o.detail
    assert o.counterexample["undecided"] == 10
    assert o.counterexample["configuration"] == [[9]]  # the edge cell: chi on W's boundary


@pytest.mark.slow
def test_lambda_low_0_oracle_spec_is_not_refuted() -> None:
    """The audit's random parameter set: agent 4 was refuted by a configuration whose Post
    was empty only because r_i - eps < 0 near a face (an independent derivation says the
    design is right)."""
    D = design(load_spec(SPECS / "oracle" / "lambda_low_0_false_refutation.toml"))
    for i in ("4", "5"):
        o = workspace_obligation(D, i, samples=300)
        assert o.verdict is not Status.REFUTED, (i, o.counterexample)
