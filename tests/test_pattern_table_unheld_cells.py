"""A pattern table of at most MATERIALIZE patterns whose successor offsets would exceed the
rule's column budget is counted without holding them (``PatternTable.cells`` computes the
cells of the patterns asked for), not refused after its integration (Definition 3.15
``individual:ts``: the counts are the one rule's either way).  The ring of 6 with dt = 10 on
a wide grid (``tests/specs/slow_dt10_ring6_wide.toml``: 400,689 balls of radius 20) was
integrated for 80 s and then refused; here a held table and an unheld one of Section 6
give the same counts and Post sets, patterns and configurations."""

from __future__ import annotations

import numpy as np
import pytest

from symabs.core.errors import ResourceRefusal
from symabs.engine.pattern_table import MATERIALIZE, PatternTable
from symabs.engine.transys import AgentAbstraction
from symabs.spec.parse import load_spec
from symabs.theory.design import design


@pytest.mark.parametrize("agent", ["1", "3"])
def test_unheld_cells_give_the_held_counts_and_posts(agent, monkeypatch):
    D = design(load_spec("examples/paper_section6.toml"))
    held = AgentAbstraction(D, agent).patterns()
    assert len(held.eps) <= MATERIALIZE
    held.cells(np.arange(3))  # asked for some rows, a small table holds every pattern's
    assert held.materialized
    want = held.counts()

    def refuse(self):
        raise ResourceRefusal("every pattern's cells", 10**12, 10**9)

    monkeypatch.setattr(PatternTable, "_compact_cells", refuse)
    unheld = AgentAbstraction(D, agent).patterns()
    unheld.cells(np.arange(3))  # they would not fit: the rows asked for are computed
    assert not unheld.materialized
    got = unheld.counts()
    assert (got[0], got[1]) == (want[0], want[1])
    assert got[2].blocking == want[2].blocking and got[2].undecided == want[2].undecided
    rng = np.random.default_rng(0)
    configs = np.stack([rng.integers(0, c, size=(500, 3)) for c in D.grid.counts], axis=-1)
    configs = configs[:, : len(unheld.integrator.ref.order)]
    cells_u, dropped_u = unheld.successors(configs)
    cells_h, dropped_h = held.successors(configs)
    assert cells_u == cells_h and np.array_equal(dropped_u, dropped_h)
