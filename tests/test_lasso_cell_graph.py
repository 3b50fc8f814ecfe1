"""The (phase, own cell) graph of the lasso plans (Definition 3.15 individual:ts with the
members' cells periodic; docs/synthesis.md "Modes"), built a frontier at a time in arrays,
against the former per-cell version kept here verbatim as the oracle: identical keys, CSR and
pair counts (also on the refusal path above a cap), on the bundled patrol example and on
random 2-D abstractions with random periodic neighbours."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from symabs.apps.planner import load_plan_spec
from symabs.certify.verify import verify
from symabs.engine.transys import AgentAbstraction
from symabs.spec.tasks import SynthesisMode
from symabs.synthesis import lasso_plan
from symabs.synthesis.lasso import Clock, Lasso
from symabs.synthesis.synthesize import synthesize

EX = Path(__file__).resolve().parent.parent / "examples"


def _oracle_cell_graph(ab, s0, known, clock, cap, edge_cap):
    """The former _cell_graph: per-cell Python sets and a dict of successor arrays."""
    grid = ab.grid
    n = grid.n_cells
    seen = [set() for _ in range(clock.n_phases)]
    seen[0].add(s0)
    pending = {0: [s0]}
    succ = {}
    total, edges = 1, 0
    while pending:
        p = min(pending)
        cells = np.array(pending.pop(p), dtype=np.int64)
        cfg = np.empty((len(cells), ab.n_members, grid.dimension), dtype=np.int64)
        cfg[:, 0, :] = grid.unravel(cells)
        for m, a in enumerate(ab.order[1:], start=1):
            cfg[:, m, :] = known[a][p]
        posts, _ = ab.posts(cfg)
        q = clock.next(p)
        for c, s in zip(cells.tolist(), posts, strict=True):
            flat = (
                grid.ravel(np.asarray(s, dtype=np.int64).reshape(-1, grid.dimension))
                if len(s)
                else np.zeros(0, np.int64)
            )
            succ[p * n + c] = np.sort(flat + q * n)
            edges += len(flat)
            for w in flat.tolist():
                if w not in seen[q]:
                    seen[q].add(w)
                    pending.setdefault(q, []).append(w)
                    total += 1
        if total > cap or edges > edge_cap:
            return None, total
    keys = np.array(sorted(succ), dtype=np.int64)
    deg = np.array([len(succ[k]) for k in keys.tolist()], dtype=np.int64)
    indptr = np.concatenate([[0], np.cumsum(deg)]).astype(np.int64)
    flat = np.concatenate([succ[k] for k in keys.tolist()]) if len(keys) else np.zeros(0, int)
    return (keys, indptr, np.searchsorted(keys, flat).astype(np.int64)), total


def _same(new, old) -> None:
    (g1, t1), (g2, t2) = new, old
    assert t1 == t2
    assert (g1 is None) == (g2 is None)
    if g1 is not None:
        for a, b in zip(g1, g2, strict=True):
            assert a.dtype == np.int64 and np.array_equal(a, b)


NEW = lasso_plan._cell_graph


def _compare_everywhere(ab, s0, known, clock, cap, edge_cap):
    """Both versions at the caller's caps and at caps that stop them midway."""
    out = NEW(ab, s0, known, clock, cap, edge_cap)
    _same(out, _oracle_cell_graph(ab, s0, known, clock, cap, edge_cap))
    pairs = out[1]
    for c, e in ((max(1, pairs // 3), edge_cap), (cap, max(1, pairs))):
        _same(
            NEW(ab, s0, known, clock, c, e),
            _oracle_cell_graph(ab, s0, known, clock, c, e),
        )
    return out


def test_the_patrol_example_builds_the_oracle_graphs(monkeypatch):
    calls = []

    def checked(*args):
        out = _compare_everywhere(*args)
        calls.append(out[1])
        return out

    monkeypatch.setattr(lasso_plan, "_cell_graph", checked)
    spec, tasks = load_plan_spec(EX / "synthesis_patrol.toml")
    cert = verify(spec, falsify=False)
    abs_ = {a: AgentAbstraction(cert.design, a) for a in ("1", "3")}
    res = synthesize(cert, tasks, SynthesisMode.COOPERATIVE, abstractions=abs_)
    assert res.exit_code == 0
    assert len(calls) == 2 and min(calls) > 1  # agent 1 beside the beacon, agent 3 after it


class _Grid:
    """A W x H grid with the Grid methods _cell_graph reads."""

    def __init__(self, shape: tuple[int, int]) -> None:
        self.shape, self.dimension, self.n_cells = shape, 2, shape[0] * shape[1]

    def ravel(self, a):
        a = np.asarray(a, dtype=np.int64)
        return np.ravel_multi_index(tuple(np.atleast_2d(a).T), self.shape).astype(np.int64)

    def unravel(self, flat):
        return np.stack(np.unravel_index(np.asarray(flat), self.shape), axis=-1).astype(np.int64)


class _RandomAbstraction:
    """Post_i: a random but fixed subset of the cells within distance 1 of the own cell,
    shifted by the first member's cell (so phases matter); duplicates never, order random."""

    def __init__(self, grid: _Grid, seed: int, members: int) -> None:
        self.grid, self.seed = grid, seed
        self.order = tuple(str(k) for k in range(1, members + 2))
        self.n_members = members + 1

    def posts(self, cfg):
        out = []
        W, H = self.grid.shape
        for row in np.asarray(cfg).tolist():
            own, rest = row[0], [c for m in row[1:] for c in m]
            rng = np.random.default_rng([self.seed, *own, *rest])
            shift = (rest[0] % 2, rest[1] % 2) if rest else (0, 0)
            cand = [
                [own[0] + dx + shift[0], own[1] + dy - shift[1]]
                for dx in (-1, 0, 1)
                for dy in (-1, 0, 1)
            ]
            cand = [c for c in cand if 0 <= c[0] < W and 0 <= c[1] < H]
            keep = [c for c in cand if rng.random() < 0.45]
            out.append([keep[i] for i in rng.permutation(len(keep))])
        return out, np.zeros(len(out), np.int64)


@st.composite
def cases(draw):
    shape = (draw(st.integers(1, 9)), draw(st.integers(1, 9)))
    members = draw(st.integers(0, 2))
    cell = st.tuples(st.integers(0, shape[0] - 1), st.integers(0, shape[1] - 1))
    known = {
        str(k): Lasso(
            tuple(draw(st.lists(cell, max_size=3))),
            tuple(draw(st.lists(cell, min_size=1, max_size=4))),
        )
        for k in range(2, members + 2)
    }
    s0 = draw(cell)
    return shape, members, known, s0, draw(st.integers(0, 2**31))


@settings(max_examples=150, deadline=None)
@given(cases())
def test_random_2d_abstractions_build_the_oracle_graphs(case):
    shape, members, known, s0, seed = case
    grid = _Grid(shape)
    ab = _RandomAbstraction(grid, seed, members)
    clock = Clock.of(list(known.values()))
    s = int(grid.ravel(np.asarray(s0))[0])
    (keys, indptr, idx), pairs = _compare_everywhere(ab, s, known, clock, 10**6, 10**7)
    assert pairs == len(keys) and indptr[-1] == len(idx)
    assert np.all(np.diff(keys) > 0) and s in keys  # (0, s0) is a pair
