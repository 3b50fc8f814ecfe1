"""Transition systems (individual:ts): vectorised counting against exact enumeration,
soundness margins, exports, refusal with an estimate."""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from symabs.cells import Grid
from symabs.errors import ResourceRefusal
from symabs.transys import AgentAbstraction, count_cells_in_balls

G = Grid.from_dmax(((Fraction(-10), Fraction(10)), (Fraction(-10), Fraction(10))), Fraction(9, 14))


@given(st.floats(-11, 11), st.floats(-11, 11), st.floats(0.01, 1.5))
def test_counting_matches_exact(x, y, r):
    inside, dropped = count_cells_in_balls(G, np.array([[x, y]]), r)
    exact, ex_dropped = G.cells_meeting_ball((Fraction(x), Fraction(y)), Fraction(r))
    assert inside[0] == len(exact) and dropped[0] == ex_dropped


def test_margin_and_table(section6_design):
    ab = AgentAbstraction(section6_design, "1")
    assert 0 < ab.eps < 0.01 * float(ab.r_lower) and ab.radius < float(ab.r_lower)
    with pytest.raises(ResourceRefusal) as exc:
        AgentAbstraction(section6_design, "4").table(memory_limit=2**30)
    assert "GiB" in str(exc.value) and "1,936^3" in str(exc.value)


def test_small_table_exports(section6):
    import dataclasses

    from symabs.certificates import design

    small = dataclasses.replace(
        section6,
        system=dataclasses.replace(
            section6.system, workspace=((Fraction(-2), Fraction(2)), (Fraction(-2), Fraction(2)))
        ),
    )
    D = design(small)
    tab = AgentAbstraction(D, "1").table()
    assert tab.n_configurations == D.grid.n_cells**2 and tab.bytes_per_configuration == 8
    ab = tab.abstraction
    for k in (0, 5, tab.n_configurations // 2, tab.n_configurations - 1):
        stored = set(map(tuple, tab.successors(k)))
        fresh = set(map(tuple, ab.post(tab.configuration(k)).successors))
        assert stored and stored <= fresh  # float32 storage only ever removes borderline cells
    ins, _ = count_cells_in_balls(ab.grid, tab.centers.astype(float), tab.radius)
    assert int(ins.sum()) == tab.transitions
    g = tab.to_networkx(limit=20)
    assert g.number_of_edges() > 0
    assert tab.to_dot(limit=3).startswith('digraph "TS_1"')


def test_cli_table_exports(tmp_path, section6):
    import json

    from conftest import run_cli

    dot, exp = tmp_path / "ts.dot", tmp_path / "ts.json"
    r = run_cli(
        "table",
        "examples/paper_section6.toml",
        "--agent",
        "2",
        "--json",
        "--dot",
        str(dot),
        "--export",
        str(exp),
        "--limit",
        "5",
    )
    assert r.returncode == 0, r.stderr
    info = json.loads(r.stdout)
    assert info["configurations"] == 44 * 44 and info["bytes_per_configuration"] == 8
    rows = json.loads(exp.read_text())["explicit"]
    assert len(rows) == 5 and all(row["successors"] for row in rows)
    assert dot.read_text().startswith('digraph "TS_2"')
    r = run_cli("table", "examples/paper_section6.toml", "--agent", "4")
    assert r.returncode == 2 and "GiB" in r.stderr
