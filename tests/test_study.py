"""The degree-m trade-off (symabs study): designs per m, sizes counted by hand, shared
pattern tables for agents with the same reference IVP up to renaming (Section 6: 1 and 3)."""

from __future__ import annotations

from fractions import Fraction

from symabs.design import design
from symabs.spec import load_spec
from symabs.study import study
from symabs.transys import AgentAbstraction, shared_groups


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
    assert p1.delta is p3.delta and p3.abstraction is abs_["3"]
    # the same rule for the same relative configuration, agent 2 being the neighbour of both
    assert abs_["1"].post([[20, 20], [25, 22]]).successors == abs_["3"].post(
        [[20, 20], [25, 22]]
    ).successors


def test_example22_study_without_building():
    s = study(load_spec("examples/example22_sat.toml"), [1, 2, 3], build=False)
    assert [r["theorem"] for r in s.rows] == ["5.1", "5.1", "5.1"]
    for r in s.rows:
        assert r["agents"]["4"]["patterns"] == 1  # agent 4 has no neighbours


def _untimed(rows):  # noqa: ANN001, ANN202
    """Rows without the measured build time and memory."""
    out = []
    for r in rows:
        r = {**r, "agents": {i: {k: v for k, v in a.items() if k not in ("build_s", "peak_MiB")}
                             for i, a in r.get("agents", {}).items()}}  # fmt: skip
        out.append(r)
    return out


def test_study_sweep_on_a_local_cluster(local_cluster) -> None:  # noqa: ANN001
    """Each design point a task on two worker processes: the same rows, in the same order."""
    from fractions import Fraction as F

    from symabs.spec import load_spec
    from symabs.study import study

    spec = load_spec("examples/paper_section6.toml")
    kw = dict(lambda_low=[F(2, 5), F(1, 2)], dmax=[None, F(1, 2)])
    here = study(spec, [1, 2], build=True, **kw)
    there = study(spec, [1, 2], build=True, scheduler=local_cluster.scheduler_address, **kw)
    assert len(here.rows) == 8
    assert _untimed(here.rows) == _untimed(there.rows)
    beyond = [r for r in here.rows if r.get("swept", {}).get("dmax") == "1/2"]
    assert beyond and all(not r["dmax_admissible"] for r in beyond if r["m"] == 1)
