"""A pattern table whose counts would exceed the one rule's column budget
(:data:`symabs.model.ball_cells.COLUMN_LIMIT`; the cells meeting B(chi_i(dt), r_i - eps) of
(planning:condition), Definition 3.15 ``individual:ts``) is refused before its integration,
not after it: a ring of 6 with dt = 10 (``tests/specs/slow_dt10_ring6.toml``, balls of radius
r_i = 20 on a 566 x 566 grid) integrated for 162 s and was then refused by its counts.  Found
by the hostile review r7 (issue 27, round 7)."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from symabs.core.errors import ResourceRefusal
from symabs.engine.transys import AgentAbstraction
from symabs.model.ball_cells import COLUMN_LIMIT, ball_columns
from symabs.spec.parse import load_spec
from symabs.theory.design import design

ROOT = Path(__file__).resolve().parent.parent
SLOW = ROOT / "tests/specs/slow_dt10_ring6.toml"


def test_counts_over_the_column_budget_are_refused_before_the_integration():
    ab = AgentAbstraction(design(load_spec(SLOW)), "1")
    with pytest.raises(ResourceRefusal, match=r"counting 159,896 balls of radius about 20 \(r_i\)"):
        ab.patterns(time_limit_s=1e9)  # no time limit: only the columns refuse


def test_the_refusal_is_reckoned_below_what_the_counts_would_need():
    """An independent count of the columns (the ball's span in cells plus 2 on each side, both
    ways, and the centre's column): at r_i itself the chunk needs about twice the columns
    reported at r_i / 2, and both exceed the limit."""
    D = design(load_spec(SLOW))
    ab = AgentAbstraction(D, "1")
    h = float(D.grid.h[0])
    r = float(ab.r_lower)
    rows = -(-1_279_161 // 8)  # every pattern realizable, 8 symmetries
    for radius in (r / 2, r):
        R = 2 * math.ceil(radius / h + 2) + 1
        assert abs(R - ball_columns(radius, ab.grid.h_float)) <= 1
        assert rows * R > COLUMN_LIMIT
    assert ball_columns(r, ab.grid.h_float) > 1.9 * ball_columns(r / 2, ab.grid.h_float)


def test_a_store_of_every_agent_lists_the_tables_refused_when_they_start(tmp_path):
    """In a store build of every agent a table refused when its task starts it is left out
    and listed under ``refused`` (as the plan's refusals are); asked for alone, the agent is
    refused and nothing is written."""
    pytest.importorskip("zarr")
    from symabs.engine.store import build_store, open_store

    spec = load_spec(SLOW)
    b = build_store(spec, tmp_path / "s.zarr")
    assert b.tables == [] and sorted(b.refused) == ["1", "2", "3", "4", "5", "6"]
    assert all("balls of radius about 20 (r_i)" in why for why in b.refused.values())
    assert open_store(tmp_path / "s.zarr").attrs["refused"] == b.refused
    with pytest.raises(ResourceRefusal, match="counting 159,896 balls"):
        build_store(spec, tmp_path / "one.zarr", agents=["2"])
    assert not (tmp_path / "one.zarr").exists()
