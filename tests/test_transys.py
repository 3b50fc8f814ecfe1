"""Transition systems (individual:ts): the one Post rule against an exact oracle written here,
the proven margin, pattern tables against the general engine, exports, refusals."""

from __future__ import annotations

import dataclasses
import math
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from symabs.core.errors import ResourceRefusal
from symabs.engine.transys import AgentAbstraction
from symabs.model.cells import BallCells, Grid, ball_cells
from symabs.theory.design import design

G = Grid.from_dmax(((Fraction(-10), Fraction(10)), (Fraction(-10), Fraction(10))), Fraction(9, 14))


def oracle(grid: Grid, c, rho) -> tuple[list[list[int]], int]:
    """Independent exact rule: enumerate every cell of a bounding box in Fractions."""
    cq = [Fraction(float(x)) for x in c]
    r = Fraction(float(rho))
    s = abs(r)
    ranges = [
        range(math.floor((x - s - a) / h) - 1, math.floor((x + s - a) / h) + 2)
        for x, a, h in zip(cq, grid.lo, grid.h, strict=True)
    ]
    inside, out = [], 0
    import itertools

    for idx in itertools.product(*ranges):
        lo = [a + k * h for a, k, h in zip(grid.lo, idx, grid.h, strict=True)]
        hi = [x + h for x, h in zip(lo, grid.h, strict=True)]
        if r > 0:
            d2 = sum(max(a - x, x - b, 0) ** 2 for x, a, b in zip(cq, lo, hi, strict=True))
            sel = d2 <= r * r
        else:
            sel = all(a <= x - s and x + s <= b for x, a, b in zip(cq, lo, hi, strict=True))
        if sel:
            if all(0 <= k < n for k, n in zip(idx, grid.counts, strict=True)):
                inside.append(list(idx))
            else:
                out += 1
    return sorted(inside), out


corner = float(G.lo[0] + 3 * G.h[0])  # a cell boundary, nearly exactly


@settings(max_examples=300)
@given(st.floats(-11, 11), st.floats(-11, 11), st.floats(-0.5, 1.5))
@example(corner, corner, 0.5)
@example(corner, corner, -0.0)
@example(-10.0, -10.0, 0.3)
@example(float(G.lo[0] + G.h[0] / 2), 0.0, float(G.h[0] / 2))
def test_one_rule_matches_exact_oracle(x, y, r):
    bc = ball_cells(G, np.array([[x, y]]), np.array([r]))
    ins, dropped = bc.totals()
    exact, ex_out = oracle(G, (x, y), r)
    assert bc.cells(0) == exact and int(ins[0]) == len(exact) and int(dropped[0]) == ex_out


def test_margin_is_proven_and_small(section6_design):
    ab = AgentAbstraction(section6_design, "1")
    res = ab.post([[41, 30], [30, 30]])  # shown: the tight pair (it selects the same cells)
    assert 0 < res.eps < 1e-6  # issue target: eps <= 1e-6 on Section 6
    assert res.radius < float(ab.r_lower) and res.well_posed
    bulk = AgentAbstraction(section6_design, "1")  # many: coarse tier first, decided here
    cfg = np.array([[[41, 30], [30, 30]]])
    assert bulk.posts(cfg)[0][0] == res.successors
    cached = bulk.offsets(cfg - cfg[:, :1])[1][0]
    assert res.eps < cached < 1e-3
    assert bulk.patterns().lookup(cfg - cfg[:, :1])[1][0] == cached  # the table kept it


def test_decided_patterns_give_the_ideal_set(section6):
    """A pattern kept from the coarse tier has the cells meeting B(chi_i(dt), r_i) as its
    successors: the tight tier (a smaller margin) never finds more, cell by cell."""
    D = design(_small(section6))
    tiered, tight = AgentAbstraction(D, "1"), AgentAbstraction(D, "1", tiers=())
    pt, pq = tiered.patterns(), tight.patterns()
    a, b = pt.cells(), pq.cells()
    for k in range(len(pt.eps)):
        got = {tuple(c) for c in BallCellsRow(a, k)}
        ref = {tuple(c) for c in BallCellsRow(b, k)}
        assert ref <= got or pt.eps[k] == pq.eps[k]
    assert tiered.table().transitions >= tight.table().transitions


def BallCellsRow(bc, k):
    """Every selected offset of row k of a BallCells (inside or not)."""
    for q in range(bc.cols.shape[1]):
        for kk in range(int(bc.k0[k, q]), int(bc.k1[k, q]) + 1):
            yield (*map(int, bc.cols[k, q]), kk)


def _small(section6):
    ws = ((Fraction(-2), Fraction(2)), (Fraction(-2), Fraction(2)))
    return dataclasses.replace(section6, system=dataclasses.replace(section6.system, workspace=ws))


def test_pattern_table_equals_general_engine(section6):
    """Pattern-table Post against the general engine (full integration from the cell centres)
    on random configurations, cell by cell: equal up to cells within the margins of the rim."""
    D = design(_small(section6))
    ab = AgentAbstraction(D, "1")
    general = AgentAbstraction(D, "1", patterns=False)
    assert ab.use_patterns and not general.use_patterns
    tab = ab.table()
    rng = np.random.default_rng(1)
    for k in rng.integers(0, tab.n_configurations, size=60):
        cfg = tab.configuration(int(k))
        p, g = ab.post(cfg), general.post(cfg)
        assert np.allclose(p.center, g.center, atol=p.eps + g.eps)
        for cell in {tuple(c) for c in p.successors} ^ {tuple(c) for c in g.successors}:
            lo, hi = D.grid.box(cell)
            c = np.array(p.center)
            d = np.maximum(
                np.maximum(
                    np.array([float(a) for a in lo]) - c, c - np.array([float(b) for b in hi])
                ),
                0,
            )
            assert abs(np.linalg.norm(d) - p.radius) <= 2 * (p.eps + g.eps) + 1e-12


def test_pattern_table_counts_are_exact(section6):
    D = design(_small(section6))
    ab = AgentAbstraction(D, "1")
    tab = ab.table()
    total = sum(len(tab.successors(k)) for k in range(tab.n_configurations))
    assert total == tab.transitions
    for k in (0, 5, tab.n_configurations // 2, tab.n_configurations - 1):
        assert tab.successors(k) == ab.post(tab.configuration(k)).successors
    g = tab.to_networkx(limit=20)
    assert g.number_of_edges() == sum(len(tab.successors(k)) for k in range(20))
    assert tab.to_dot(limit=3).startswith('digraph "TS_1"')


def test_refusal_with_estimate(section6_design):
    with pytest.raises(ResourceRefusal) as exc:
        AgentAbstraction(section6_design, "4").table(memory_limit=2**20)
    assert "GiB" in str(exc.value)


def test_cli_table_exports(tmp_path):
    import json

    from support import run_main

    dot, exp = tmp_path / "ts.dot", tmp_path / "ts.json"
    r = run_main(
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
    assert info["configurations"] == 44 * 44 and info["patterns"] == 1
    rows = json.loads(exp.read_text())["explicit"]
    assert len(rows) == 5 and all(row["successors"] for row in rows)
    assert dot.read_text().startswith('digraph "TS_2"')


BLOCKING_SPEC = """
[system]
dimension = 2
workspace = [[-2, 2], [-2, 3]]
[parameters]
rho = 10
[agents]
1 = { neighbors = [2], dynamics = "sat(x1 - x2, rho) + [3, -1]" }
2 = { neighbors = [], dynamics = "0" }
[bounds]
M = 10
L1 = 1
L2 = 1
vmax = 5
[design]
m = 2
lambda_low = "LAM"
lambda_high = "9/10"
cbar = "1/2"
zeta = "theorem"
"""


@pytest.mark.parametrize("lam", ["2/5", "0"])
def test_counts_with_blocking_configurations(lam):
    """Outward dynamics leave the workspace: transitions and blocking configurations from
    the pattern counts (boxes, the corner test, the layer test, the containment rule when
    r_i = 0) against the successors of every configuration, one by one."""
    from symabs.spec.parse import parse_spec

    ab = AgentAbstraction(design(parse_spec(BLOCKING_SPEC.replace("LAM", lam))), "1")
    tab = ab.table()
    sizes = [len(tab.successors(k)) for k in range(tab.n_configurations)]
    assert tab.blocking > 0 and tab.transitions == sum(sizes)
    assert tab.blocking == sum(1 for s in sizes if s == 0)


@pytest.mark.slow
@pytest.mark.parametrize("bad", ["eps_nan", "delta_nan", "eps_inf"])
def test_a_pattern_without_a_proven_ball_blocks_every_configuration(bad):
    """A pattern whose pair is not finite (NaN or inf margin, NaN offset) selects no cell
    (the one rule, ball_cells), so each of its configurations has an empty Post; it proves
    nothing, so they are *undecided*, never blocking (issue 24 item 4); the blocking
    counts of the other patterns in its weight group are not lost (a NaN once made the
    edge layer of cells.blocking empty: found by a hostile review).  Oracle: the
    successors of every configuration, one by one; the table without the edit."""
    from symabs.spec.parse import parse_spec

    ab = AgentAbstraction(
        design(parse_spec(BLOCKING_SPEC.replace("LAM", "2/5"))), "1", symmetry=False
    )
    pt = ab.patterns()
    k = int(pt.key(np.array([[[0, 0], [1, 0]]]))[0])
    if bad == "eps_nan":
        pt.eps[k] = np.nan
    elif bad == "delta_nan":
        pt.delta[k] = np.nan
    else:
        pt.eps[k] = np.inf
    before = AgentAbstraction(
        design(parse_spec(BLOCKING_SPEC.replace("LAM", "2/5"))), "1", symmetry=False
    ).table()
    assert not pt.materialized  # the counts apply the rule to the edited pairs
    tab = ab.table()
    sizes = [len(tab.successors(c)) for c in range(tab.n_configurations)]
    empty = sum(1 for s in sizes if s == 0)
    assert tab.transitions == sum(sizes) and tab.blocking + tab.undecided == empty
    mine = [
        c
        for c in range(tab.n_configurations)
        if [b - a for a, b in zip(*tab.configuration(c), strict=True)] == [1, 0]
    ]
    assert mine and all(sizes[c] == 0 for c in mine)
    # the edited pattern's configurations are undecided now, none of them blocking
    assert tab.undecided >= len(mine)
    assert before.blocking - len(mine) <= tab.blocking <= before.blocking


@pytest.mark.slow
@pytest.mark.parametrize("lam", ["2/5", "0"])
def test_counts_compiled_and_listed_agree(monkeypatch, lam):
    """PatternTable._counts per pattern compiled (cells.ball_box_counts; the ambiguous
    patterns and those never_blocking does not clear listed) and from the stored cells
    (materialized: every pattern listed), with orbit weights from the symmetries, against
    the successors of every configuration, one by one."""
    from test_symmetry import REPULSIVE

    import symabs.rigorous.compiled.rk4 as kernels
    from symabs.spec.parse import parse_spec

    monkeypatch.setattr(kernels, "pays_off", lambda seconds: kernels.ready())
    for text, oracle in ((BLOCKING_SPEC, True), (REPULSIVE, False)):
        D = design(parse_spec(text.replace("LAM", lam)))
        got = []
        for stored in (False, True):
            ab = AgentAbstraction(D, "1")
            pt = ab.patterns()
            if stored:
                pt.cells(np.arange(len(pt.eps)))
            assert pt.materialized == stored
            got.append(pt.count_transitions())
        assert got[0] == got[1]
        if oracle:  # every configuration, one by one
            tab = AgentAbstraction(D, "1").table()
            sizes = [len(tab.successors(c)) for c in range(tab.n_configurations)]
            assert got[0][0] == sum(sizes) and got[0][2] == sum(1 for z in sizes if z == 0)


@pytest.mark.slow
def test_only_realizable_patterns_are_integrated():
    """A pattern no configuration has is not integrated (delta 0, eps inf: no bound, never
    read).  Oracle: the keys of every configuration of a 9 x 9 grid with three members
    (531,441 configurations), and the successor counts summed over all of them with the rule
    applied per configuration, against the orbit counts."""
    from test_symmetry import REPULSIVE

    from symabs.engine.offset_patterns import pattern_offsets, realizable, realizable_patterns
    from symabs.spec.parse import parse_spec

    D = design(parse_spec(REPULSIVE.replace("LAM", "2/5")))
    ab = AgentAbstraction(D, "1")
    assert ab.n_members == 3 and len(ab.symmetries) == 8
    tab, pt = ab.table(), ab.patterns()
    configs = ab.configurations(np.arange(ab.n_configurations()))
    seen = np.unique(pt.key(configs))
    P = len(pt.eps)
    rel = pattern_offsets(np.arange(P), pt.spans, pt.shift, 3, 2)
    live = realizable(rel, D.grid.counts)
    assert np.array_equal(np.flatnonzero(live), seen)
    assert len(seen) == realizable_patterns(D.grid.counts, 3) == 47_089 < P == 83_521
    assert np.isfinite(pt.eps[live]).all() and (pt.eps[live] < 1e-3).all()
    assert np.isinf(pt.eps[~live]).all() and not pt.delta[~live].any()
    assert pt.eps_max == float(pt.eps[live].max()) == tab.to_json()["eps_max"]
    reps, sizes = pt.orbits
    assert live[reps].all() and sizes.sum() == len(seen) and pt.integrated == len(reps)
    rc = pt.cells(pt.key(configs))
    own = configs[:, 0, :]
    inside, _ = BallCells(
        rc.cols + own[:, None, :-1], rc.k0 + own[:, -1:], rc.k1 + own[:, -1:], D.grid.counts
    ).totals()
    assert int(inside.sum()) == tab.transitions
    assert int(np.count_nonzero(inside == 0)) == tab.blocking
    assert tab.to_json()["patterns_realizable"] == 47_089
