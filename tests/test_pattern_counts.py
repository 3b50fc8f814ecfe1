"""The exact transition counts of a pattern table (Definition 3.15 individual:ts,
(planning:condition)) in one compiled pass per pattern (issue 27 item 1):
:func:`symabs.model.ball_cells.pattern_box_counts` gives, per row, exactly what
:func:`symabs.model.cells.ball_box_counts` and :func:`symabs.model.cells.never_blocking`
gave (the oracles: the same counts where neither is ambiguous, never more ambiguous rows,
the same blocking test bit for bit; and the cells listed exactly by
:func:`symabs.model.cells.ball_cells` and counted by :func:`symabs.model.cells.box_counts`),
and :meth:`symabs.engine.pattern_table.PatternTable.counts` gives the same
(transitions, dropped, empty) with the pass as without it (every pattern's cells listed).
"""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from symabs.core.errors import ResourceRefusal
from symabs.engine.offset_patterns import own_cells
from symabs.model.ball_cells import local_grid, middle_cell, pattern_box_counts
from symabs.model.cells import (
    BallCells,
    Grid,
    ball_box_counts,
    ball_cells,
    box_counts,
    never_blocking,
)
from symabs.rigorous.compiled import rk4 as compiled_rk4


@pytest.fixture(scope="module", autouse=True)
def _kernel() -> None:
    compiled_rk4.warm_up()


def _rows(rng, hs, U: int, N: np.ndarray):
    """U balls (offsets, radii) in the own cell's frame and own-cell boxes: offsets random
    and on faces, radii positive (meeting), negative (containing), a few ulps from cell
    widths, NaN and inf; boxes inside the grid, empty, and at its edges."""
    n = len(hs)
    hf = np.array([float(x) for x in hs])
    c = rng.uniform(-2, 2, (U, n)) * hf
    c = np.where(rng.random((U, n)) < 0.4, np.round(c / hf * 2) / 2 * hf, c)
    rho = rng.choice([0.3, -0.1, 0.9, float(hs[0]), float(hs[0]) / 2, 1.7], U)
    rho = rho * rng.choice([1.0, 1 + 2**-52, 1 - 2**-53], U)
    rho[rng.integers(0, U)], rho[rng.integers(0, U)] = np.nan, np.inf
    c[rng.integers(0, U), rng.integers(0, n)] = np.nan
    c[rng.integers(0, U), rng.integers(0, n)] = np.inf
    a = rng.integers(-2, N, (U, n))
    b = a + rng.integers(-1, 6, (U, n))
    lo_c, hi_c = np.clip(a, 0, N - 1), np.clip(b, -1, N - 1)
    return c, rho, lo_c, hi_c


@settings(max_examples=40, deadline=None)
@given(
    n=st.integers(1, 3),
    seed=st.integers(0, 2**32 - 1),
    h=st.sampled_from([Fraction(9, 14), Fraction(1, 3), Fraction(5, 11), Fraction(1, 4)]),
)
def test_one_pass_is_box_counts_and_never_blocking(n, seed, h) -> None:
    rng = np.random.default_rng(seed)
    hs = [h * int(k) for k in rng.choice([1, 2], n)]
    N = rng.integers(3, 12, n)
    lo = tuple(-hj / 2 - 3 * hj for hj in hs)
    grid = Grid(lo, tuple(x + int(k) * hj for x, k, hj in zip(lo, N, hs, strict=True)), tuple(N))
    c, rho, lo_c, hi_c = _rows(rng, hs, 64, N)
    c, rho = np.tile(c, (80, 1)), np.tile(rho, 80)  # 5,120 rows: past the 4,096 columns
    lo_c, hi_c = np.tile(lo_c, (80, 1)), np.tile(hi_c, (80, 1))
    local = local_grid(grid, c, rho, Fraction(1, 2))
    own = middle_cell(local)
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(compiled_rk4, "_cores", lambda: 2)
        got = pattern_box_counts(local, c, rho, own, lo_c, hi_c, N, grid.h_float)
        want = ball_box_counts(local, c, rho, own, lo_c, hi_c, N)
    assert got is not None and want is not None
    ins, tot, amb, clear = got
    assert not (amb & ~want[2]).any()  # fewer columns visited: never more ambiguous
    both = ~amb & ~want[2]
    assert np.array_equal(ins[both], want[0][both]) and np.array_equal(tot[both], want[1][both])
    assert np.array_equal(clear, never_blocking(lo_c, hi_c, grid.h_float, N, c, rho))
    for i in np.flatnonzero(~amb[:64]):  # the exact oracle: the listed cells, counted
        bc = ball_cells(local, c[i : i + 1], rho[i : i + 1])
        rel = BallCells(bc.cols - own[:-1], bc.k0 - own[-1], bc.k1 - own[-1], bc.counts)
        assert box_counts(lo_c[i : i + 1], hi_c[i : i + 1], rel, N) == (ins[i], tot[i])


def test_far_rows_are_ambiguous_and_listing_refuses() -> None:
    """A ball 2^54 cells from the origin: counted 0 and flagged (its cells are listed, and
    listing refuses it), where ball_box_counts refused the whole batch."""
    q = Fraction(1, 3)
    lo = (-q / 2 - 4 * q,) * 2
    grid = Grid(lo, tuple(-x for x in lo), (9, 9))
    c = np.full((6000, 2), 0.1)
    c[5] = [2.0**54 / 3, 0.0]
    rho = np.full(6000, 0.3)
    box = np.zeros((6000, 2), dtype=np.int64)
    N = np.array([9, 9])
    got = pattern_box_counts(grid, c, rho, [4, 4], box, box + 2, N, grid.h_float)
    assert got is not None
    assert got[2][5] and got[0][5] == 0 == got[1][5] and not got[2][:5].any()
    with pytest.raises(ResourceRefusal, match="cells from the grid's origin"):
        ball_box_counts(grid, c, rho, [4, 4], box, box + 2, N)


def test_table_counts_with_and_without_the_pass(monkeypatch) -> None:
    """Agent 4 of Section 6 on the workspace [-2, 2]^2 (9 x 9 cells, 17^4 patterns, one per
    orbit of the 8 symmetries): the counts of the compiled pass and of the listed cells of
    every pattern are the same; own_cells against its definition (min and max over the
    members)."""
    from symabs.engine.post_rule import PostRule
    from symabs.engine.transys import AgentAbstraction
    from symabs.spec.parse import parse_spec
    from symabs.theory.design import design

    text = open("examples/paper_section6.toml").read().split("[scenario]")[0]
    text = text.replace("workspace = [[-10, 10], [-10, 10]]", "workspace = [[-2, 2], [-2, 2]]")
    D = design(parse_spec(text))
    assert D.grid.counts == (9, 9)
    ab = AgentAbstraction(D, "4")
    pt = ab.patterns()
    assert pt.orbits is not None
    calls: list = []
    real = PostRule.pattern_counts
    monkeypatch.setattr(
        PostRule, "pattern_counts", lambda *a: calls.append(1) or real(*a), raising=True
    )
    compiled = pt.counts()
    assert calls
    monkeypatch.setattr(PostRule, "pattern_counts", lambda *a: None)
    listed = pt.counts()
    assert compiled[:2] == listed[:2] and compiled[2] == listed[2]
    assert compiled[0] > 0 and compiled[1] > 0
    rel = ab.integrator.patterns_of(np.arange(0, 17**4, 7))
    lo_c, hi_c = own_cells(rel, (9, 9))
    N = np.array([9, 9])
    assert np.array_equal(lo_c, np.maximum(0, -rel.min(axis=1)))
    assert np.array_equal(hi_c, np.minimum(N - 1, N - 1 - rel.max(axis=1)))
