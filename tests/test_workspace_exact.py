"""The exact workspace check ``agent.i.workspace`` (remark:post:nonempty; issue 24 item 2).

Oracles written here: the closed-form endpoint of constant dynamics (chi_i(dt) = x_G + c dt,
blocking iff it lies farther than r_i from the workspace, in exact rationals), mpmath's
Taylor ODE solver for ``f_1 = sin(x2 - x1)`` (none of the project's integrators), and the
engine's own blocking count (``symabs table``) for agreement.
"""

from __future__ import annotations

from fractions import Fraction
from pathlib import Path

import mpmath
import pytest
from hypothesis import given
from hypothesis import strategies as st
from support import mpf, spec_text

from symabs.certify.verify import verify
from symabs.certify.workspace import workspace_obligation
from symabs.core.status import Status
from symabs.engine.transys import AgentAbstraction
from symabs.spec.parse import load_spec, parse_spec
from symabs.theory.design import design

SPECS = Path(__file__).resolve().parent / "specs"
CONST = "constant_field_1d.toml"  # dx/dt = c on [-1, 1], the exact oracle


def _oracle_gap(D, c: Fraction) -> Fraction:
    """Constant f = c: chi(dt) = x_G + c dt exactly; the last (first) cell is the farthest
    for c > 0 (c < 0).  Blocking iff that endpoint is farther than r_i from W: returns
    dist(chi, W) - r_i (> 0: blocking)."""
    g = D.grid
    lo, h, N = Fraction(g.lo[0]), Fraction(g.h[0]), g.counts[0]
    hi = lo + N * h
    r = D.agents["1"].zeta.radius_exact()
    edge = lo + (N - Fraction(1, 2)) * h if c > 0 else lo + h / 2
    chi = edge + c * D.dt
    return max(chi - hi, lo - chi, Fraction(0)) - r


@given(st.fractions(min_value=Fraction(-19, 10), max_value=Fraction(19, 10), max_denominator=50))
def test_constant_drift_against_the_closed_form(c: Fraction) -> None:
    D = design(parse_spec(spec_text(CONST, c=f"{c.numerator}/{c.denominator}", lam="1/2")))
    o = workspace_obligation(D, "1")
    gap = _oracle_gap(D, c)
    expect = Status.REFUTED if gap > 0 else Status.PROVED
    if abs(gap) < Fraction(1, 10**9):  # on the edge of the margin: undecided is honest
        assert o.verdict in (expect, Status.UNKNOWN), (c, o.detail)
        return
    assert o.verdict is expect, (c, o.detail)
    if expect is Status.REFUTED:  # the witness is the edge cell the drift leaves by
        own = o.counterexample["configuration"][0][0]
        assert own == (D.grid.counts[0] - 1 if c > 0 else 0)


def test_sampler_miss_is_refuted_and_table_counts_112() -> None:
    """``table`` counts 112 blocking configurations; verify refutes with a configuration
    whose endpoint mpmath puts farther than r_1 from the workspace."""
    spec = load_spec(SPECS / "workspace_sampler_miss.toml")
    D = design(spec)
    assert AgentAbstraction(D, "1").table().blocking == 112
    cert = verify(spec, falsify=False, time_budget=None)
    o = cert.obligation("agent.1.workspace")
    assert o.status is Status.REFUTED and o.method == "exhaustive"
    assert int(cert.exit_code) == 1
    (k1,), (k2,) = o.counterexample["configuration"]
    g = D.grid
    mpmath.mp.dps = 30
    x1, x2 = (mpf(g.lo[0] + (k + Fraction(1, 2)) * g.h[0]) for k in (k1, k2))
    sol = mpmath.odefun(lambda t, y: mpmath.sin(x2 - y), 0, x1)
    chi = sol(mpf(D.dt))
    lo, hi = mpmath.mpf(-5), mpmath.mpf(5)
    r = mpf(D.agents["1"].zeta.radius_exact())
    assert max(lo - chi, chi - hi) > r


@pytest.mark.parametrize(
    ("path", "agent"),
    [
        ("../../examples/paper_section6.toml", "1"),
        ("../../examples/paper_section6.toml", "2"),
        ("../../examples/formation20.toml", "1"),
        ("../../examples/line1d.toml", "1"),
        ("../../examples/example22_sat.toml", "4"),
        ("../../examples/leader3d.toml", "2"),
        ("drift.toml", "1"),
        ("by_class/same_class_neighbour_dyn.toml", "B"),
        ("by_class/same_class_neighbour_dyn.toml", "A"),
        ("../../examples/section6_corollary.toml", "1"),
        ("../../examples/synthesis_1d_safe.toml", "1"),
        ("../../examples/synthesis_1d_unreachable.toml", "1"),
        ("../../examples/synthesis_patrol.toml", "3"),
        ("../../examples/line1d.toml", "4"),
        ("../../examples/example22_sat.toml", "2"),
        ("face_r0.toml", "1"),
    ],
)
def test_table_and_verify_agree(path: str, agent: str) -> None:
    """Where the engine's table is built, ``table`` and ``verify`` say the same (issue 24
    items 2 and 4): a blocking configuration <=> refuted; else undecided ones <=> unknown
    with their count (face_r0: r_1 = 0 and chi_1(dt) on a face); else proved."""
    D = design(load_spec(SPECS / path))
    tab = AgentAbstraction(D, agent).table()
    o = workspace_obligation(D, agent)
    if tab.blocking:
        assert o.verdict is Status.REFUTED, (tab, o.detail)
    elif tab.undecided:
        assert o.verdict is Status.UNKNOWN, (tab, o.detail)
        assert o.counterexample["undecided"] == tab.undecided
    else:
        assert o.verdict is Status.PROVED, (tab, o.detail)


def test_beyond_the_exact_bound_sampling_passes_at_best() -> None:
    D = design(load_spec("examples/paper_section6.toml"))
    o = workspace_obligation(D, "4", samples=200)  # 57,289,761 offset patterns
    assert o.verdict is Status.PASSED and o.method == "sampling" and o.budget
