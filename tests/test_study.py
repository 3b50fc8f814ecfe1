"""The degree-m trade-off (symabs study): designs per m, sizes counted by hand, shared
pattern tables for agents with the same reference IVP up to renaming (Section 6: 1 and 3)."""

from __future__ import annotations

from fractions import Fraction

import pytest

from symabs.apps.study import study
from symabs.engine.transys import AgentAbstraction, shared_groups
from symabs.spec.parse import load_spec
from symabs.theory.design import design


def test_section6_study_rows():
    s = study(load_spec("examples/paper_section6.toml"), [1, 2], build=False)
    m1, m2 = s.rows
    assert m1["theorem"] == "5.1" and m2["theorem"] == "5.5"  # N_i^{m+1} empty only for m = 2
    c = m2["grid"][0]
    assert m2["agents"]["4"]["patterns"] == (2 * c - 1) ** 4  # members 4, 3, 2: two offsets
    assert m2["agents"]["1"]["configurations"] == (c * c) ** 2
    assert m2["shared_pattern_tables"] == [["1", "3"]]
    assert Fraction(m2["dt"]) < Fraction(m2["dt_sup"][0])


def test_shared_table_is_the_same_table():
    D = design(load_spec("examples/paper_section6.toml"))
    abs_ = {i: AgentAbstraction(D, i) for i in ("1", "3")}
    assert shared_groups(abs_) == [["1", "3"]]
    p1, p3 = abs_["1"].patterns(), abs_["3"].patterns()
    assert p1 is p3 and abs_["3"].integrator is abs_["1"].integrator
    # the same rule for the same relative configuration, agent 2 being the neighbour of both
    assert (
        abs_["1"].post([[20, 20], [25, 22]]).successors
        == abs_["3"].post([[20, 20], [25, 22]]).successors
    )


def test_example22_study_without_building():
    s = study(load_spec("examples/example22_sat.toml"), [1, 2, 3], build=False)
    assert [r["theorem"] for r in s.rows] == ["5.1", "5.1", "5.1"]
    for r in s.rows:
        assert r["agents"]["4"]["patterns"] == 1  # agent 4 has no neighbours


def _untimed(rows):
    """Rows without the measured build time and memory."""
    out = []
    for r in rows:
        r = {
            **r,
            "agents": {
                i: {k: v for k, v in a.items() if k not in ("build_s", "peak_MiB")}
                for i, a in r.get("agents", {}).items()
            },
        }
        out.append(r)
    return out


@pytest.mark.slow
def test_study_sweep_on_a_local_cluster(local_cluster) -> None:
    """Each design point a task on two worker processes: the same rows, in the same order."""
    from fractions import Fraction as F

    from symabs.apps.study import study
    from symabs.spec.parse import load_spec

    spec = load_spec("examples/paper_section6.toml")
    kw = dict(lambda_low=[F(2, 5), F(1, 2)], dmax=[None, F(1, 2)])
    here = study(spec, [1, 2], build=True, **kw)
    there = study(spec, [1, 2], build=True, scheduler=local_cluster.scheduler_address, **kw)
    assert len(here.rows) == 8
    assert _untimed(here.rows) == _untimed(there.rows)
    beyond = [r for r in here.rows if r.get("swept", {}).get("dmax") == "1/2"]
    assert beyond and all(not r["dmax_admissible"] for r in beyond if r["m"] == 1)


def _layers_oracle(edges: dict[str, list[str]], i: str, m: int) -> list[set[str]]:
    """The non-empty layers N_i^1..N_i^m by breadth-first search over in-neighbours
    (Definition 2.1), written here independently of symabs.model.neighbors."""
    seen, frontier, out = {i}, {i}, []
    for _ in range(m):
        nxt = {j for k in frontier for j in edges.get(k, []) if j not in seen}
        if not nxt:
            break
        out.append(nxt)
        seen |= nxt
        frontier = nxt
    return out


def test_study_budget_memory_and_saturated_m():
    """``budget`` scales the study's pattern budget; a built table states the bytes it
    holds; an m whose neighbour sets are those of a smaller m says which (Section 6: the
    sets stop growing at m = 2: 1 <- 2, 3 <- 2, 4 <- 3 <- 2)."""
    spec = load_spec("examples/paper_section6.toml")
    tight = study(spec, [2], budget=0.01).rows[0]  # 2,000 patterns < 6,561 of agent 1
    assert "study's budget" in tight["agents"]["1"]["refused"]
    assert tight["agents"]["1"]["build_s"] is None
    row = study(spec, [2, 3]).rows
    a1 = row[0]["agents"]["1"]
    assert a1["build_s"] is not None and a1["patterns"] == 81**2  # 41 x 41 grid
    assert a1["table_MiB"] >= a1["patterns"] * 3 * 8 / 2**20  # delta (2 floats) and eps
    edges = {i: a.neighbors for i, a in spec.agents.items()}
    sets = {m: [_layers_oracle(edges, i, m) for i in spec.agents] for m in (1, 2, 3)}
    assert sets[2] == sets[3] != sets[1]
    assert row[0]["same_neighbour_sets_as"] is None and row[1]["same_neighbour_sets_as"] == 2
