"""The lasso search (symabs.synthesis.lasso.find_lasso) against an independent oracle written
here: on random small graphs, a lasso exists iff some node v of the core is reachable from
the initial node through the base and lies on a cycle of the core that meets every Buchi mask
(a transitive closure by Warshall's algorithm in plain Python); every lasso found is checked
edge by edge.  Used by the cooperative plans of tasks that must hold forever
(docs/synthesis.md "Modes"; Definition 3.15 individual:ts)."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from symabs.synthesis.lasso import Clock, Lasso, find_lasso, strong_components


@st.composite
def graphs(draw):
    n = draw(st.integers(1, 7))
    succ = [sorted(draw(st.sets(st.integers(0, n - 1), max_size=3))) for _ in range(n)]
    base = [draw(st.integers(0, 5)) > 0 for _ in range(n)]
    core = [draw(st.booleans()) for _ in range(n)]
    masks = [[draw(st.booleans()) for _ in range(n)] for _ in range(draw(st.integers(0, 2)))]
    return succ, base, core, masks


def _csr(succ):
    indptr = np.concatenate([[0], np.cumsum([len(s) for s in succ])]).astype(np.int64)
    idx = np.array([x for s in succ for x in s], dtype=np.int64)
    return indptr, idx


def _closure(succ, inside):
    """plus[u][v]: a path of at least one edge from u to v with every node inside."""
    n = len(succ)
    plus = [[inside[u] and inside[v] and v in succ[u] for v in range(n)] for u in range(n)]
    for k in range(n):
        for u in range(n):
            if plus[u][k]:
                for v in range(n):
                    if plus[k][v]:
                        plus[u][v] = True
    return plus


def _oracle(succ, base, core, masks, init=0):
    n = len(succ)
    core = [c and b for c, b in zip(core, base, strict=True)]
    if not base[init]:
        return False
    reach = _closure(succ, base)
    cyc = _closure(succ, core)
    for v in range(n):
        if not core[v] or not (v == init or reach[init][v]) or not cyc[v][v]:
            continue
        if all(
            any(m[a] and (a == v or (cyc[v][a] and cyc[a][v])) for a in range(n)) for m in masks
        ):
            return True
    return False


def _check(succ, base, core, masks, lasso, init=0):
    prefix, cycle = lasso
    run = prefix + cycle
    assert run[0] == init and cycle
    for a, b in zip(run, run[1:], strict=False):
        assert b in succ[a]
    assert cycle[0] in succ[cycle[-1]]
    assert all(base[v] for v in run)
    assert all(core[v] for v in cycle)
    for m in masks:
        assert any(m[v] for v in cycle)


@settings(max_examples=800, deadline=None)
@given(graphs())
def test_find_lasso_against_the_closure_oracle(case):
    succ, base, core, masks = case
    indptr, idx = _csr(succ)
    got = find_lasso(
        indptr,
        idx,
        np.array(base),
        np.array(core),
        [np.array(m) for m in masks],
    )
    assert (got is not None) is _oracle(succ, base, core, masks)
    if got is not None:
        _check(succ, base, core, masks, got)


@settings(max_examples=300, deadline=None)
@given(graphs())
def test_strong_components_against_mutual_reachability(case):
    succ, _, core, _ = case
    indptr, idx = _csr(succ)
    comp, ncomp, nontrivial = strong_components(indptr, idx, np.array(core))
    plus = _closure(succ, core)
    n = len(succ)
    for u in range(n):
        assert bool(comp[u] >= 0) is core[u]
        if core[u]:
            assert bool(nontrivial[comp[u]]) is plus[u][u]
        for v in range(n):
            if core[u] and core[v] and u != v:
                assert bool(comp[u] == comp[v]) is (plus[u][v] and plus[v][u])


def test_compiled_and_python_components_agree(monkeypatch):
    """The numba path (big graphs) and the Python one give the same partition."""
    from symabs.synthesis import lasso

    rng = np.random.default_rng(3)
    n = 3000
    succ = [sorted(set(rng.integers(0, n, 2).tolist())) for _ in range(n)]
    indptr, idx = _csr(succ)
    active = rng.random(n) < 0.9
    a = strong_components(indptr, idx, active)
    monkeypatch.setattr(lasso, "COMPILED_EDGES", 0)
    b = strong_components(indptr, idx, active)
    assert a[1] == b[1] and (a[2] == b[2]).all()
    same = a[0][:, None] == a[0][None, :200]
    assert (same == (b[0][:, None] == b[0][None, :200])).all()
    src = np.array([0, 5, 17])  # breadth-first distances and the reversed graph agree too
    monkeypatch.setattr(lasso, "COMPILED_EDGES", 10**9)
    d1 = lasso.bfs_parents(indptr, idx, src, active)[1]
    r1 = lasso._reverse(indptr, idx)
    monkeypatch.setattr(lasso, "COMPILED_EDGES", 0)
    d2 = lasso.bfs_parents(indptr, idx, src, active)[1]
    r2 = lasso._reverse(indptr, idx)
    assert (d1 == d2).all() and (r1[0] == r2[0]).all()
    for v in range(0, n, 97):  # the same in-neighbours of each node
        assert sorted(r1[1][r1[0][v] : r1[0][v + 1]]) == sorted(r2[1][r2[0][v] : r2[0][v + 1]])


def test_lasso_track_and_clock():
    x = Lasso(((0,), (1,)), ((2,), (3,), (4,)))
    assert [x[t][0] for t in range(9)] == [0, 1, 2, 3, 4, 2, 3, 4, 2]
    assert Lasso.from_json(x.to_json()) == x
    c = Clock.of([x, Lasso.constant([7]), Lasso(((5,),), ((6,), (8,)))])
    assert (c.offset, c.period) == (2, 6)
    for t in range(40):  # every lasso's cell depends on t through the phase only
        assert x[t] == x[c.phase(t)]
        assert c.phase(t + 1) == c.next(c.phase(t))
