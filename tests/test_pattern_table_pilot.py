"""The pattern table's pilot (:func:`symabs.engine.pattern_table._pilot`): before a table of
many integrations, a spread sample of them is timed, so that a table whose integrations cost
far more than the estimate assumes (Section 6's cost per pattern; here dt = 10, where every
reference trajectory of Definition 3.4, ``reference:IVP1``, is refined far more) is refused
with the measured estimate within seconds, instead of running for minutes; a table the pilot
finds far slower than estimated says so on the progress; the table's values never depend on
it.  Found by the hostile review r7 (issue 27 round 7)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from symabs.core.errors import ResourceRefusal
from symabs.engine import pattern_table
from symabs.engine.offset_patterns import pattern_seconds, realizable_patterns
from symabs.engine.transys import AgentAbstraction
from symabs.spec.parse import load_spec
from symabs.theory.design import design

ROOT = Path(__file__).resolve().parent.parent


def _estimate(ab: AgentAbstraction) -> float:
    oi = ab.integrator
    P = int(np.prod(oi.spans))
    R = realizable_patterns(oi.grid.counts, oi.n_members)
    return pattern_seconds(P, len(oi.symmetries), oi.grid.dimension, R)


WIDE = ROOT / "tests/specs/slow_dt10_ring6_wide.toml"


def test_a_table_far_slower_than_its_estimate_is_refused_with_the_measurement(monkeypatch):
    monkeypatch.setattr(pattern_table, "PILOT", 256)
    ab = AgentAbstraction(design(load_spec(WIDE)), "1")
    est = _estimate(ab)
    limit = 1.5 * est  # the estimate admits the table; its integrations cost about 40x it
    with pytest.raises(ResourceRefusal, match=r"measured on 256 of its 50,403 integrations"):
        ab.patterns(time_limit_s=limit)


def test_counts_over_the_column_budget_are_refused_before_the_integration():
    """dt = 10 on a 566 x 566 grid: balls of radius r_i = 20 (2,830 cells) for 159,896 orbits
    a chunk; the counts would refuse them after 162 s of integration."""
    ab = AgentAbstraction(design(load_spec(ROOT / "tests/specs/slow_dt10_ring6.toml")), "1")
    with pytest.raises(ResourceRefusal, match=r"counting 159,896 balls of radius about 20 \(r_i\)"):
        ab.patterns(time_limit_s=1e9)


def test_the_pilot_says_so_and_leaves_the_values_as_they_are(monkeypatch):
    """Section 6, agent 1 (7,569 patterns, 1,097 orbits): with the pilot forced (a tiny
    estimate, every table piloted) the table is the one built without it, bit for bit."""
    spec = load_spec(ROOT / "examples/paper_section6.toml")
    plain = AgentAbstraction(design(spec), "1").patterns()
    notes: list[str] = []

    def progress(_fraction: float) -> None:
        pass

    progress.note = notes.append  # type: ignore[attr-defined]
    monkeypatch.setattr(pattern_table, "PILOT_MIN", 100)
    monkeypatch.setattr(pattern_table, "PILOT", 64)
    monkeypatch.setattr(pattern_table, "pattern_seconds", lambda *a, **k: 1e-9)
    ab = AgentAbstraction(design(spec), "1")
    piloted = pattern_table.PatternTable.build(ab.integrator, ab.rule, progress, name="1")
    assert [n for n in notes if "by 64 of its integrations (the estimate was 1e-09 s)" in n]
    assert np.array_equal(piloted.delta, plain.delta)
    assert np.array_equal(piloted.eps, plain.eps)
    assert piloted.count_transitions() == plain.count_transitions()


@pytest.mark.slow
def test_a_store_of_every_agent_lists_the_tables_its_tasks_measured_over_the_budget(
    tmp_path, monkeypatch
):
    """In a store build of every agent the pilot's refusal leaves the agent out and lists it
    with the measured estimate and the --budget factor (as the plan's refusals are listed);
    asked for alone, the agent is refused and nothing is written."""
    pytest.importorskip("zarr")
    from symabs.engine.store import build_store, open_store

    monkeypatch.setattr(pattern_table, "PILOT", 256)
    spec = load_spec(WIDE)
    budget = 0.005  # 3 s: the estimate (about 1.6 s) admits each table
    b = build_store(spec, tmp_path / "s.zarr", agents=None, budget=budget)
    assert b.tables == [] and sorted(b.refused) == ["1", "2", "3", "4", "5", "6"]
    assert all("measured on 256 of its" in why and "--budget" in why for why in b.refused.values())
    assert open_store(tmp_path / "s.zarr").attrs["refused"] == b.refused
    with pytest.raises(ResourceRefusal, match="measured on 256"):
        build_store(spec, tmp_path / "one.zarr", agents=["2"], budget=budget)
    assert not (tmp_path / "one.zarr").exists()
