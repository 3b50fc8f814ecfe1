"""Coordinate symmetries of the reference IVP (symabs.model.symmetry) and the pattern tables that
integrate one offset pattern per orbit (symabs.engine.transys, Definition 3.15 individual:ts).

The rule is attacked with evaluations: whenever it accepts Q for an expression, f(Q x) must
equal Q f(x) numerically (an oracle independent of the rule).  The tables built with the
symmetries must equal, bit for bit, the tables that integrate every pattern."""

from __future__ import annotations

import dataclasses
from fractions import Fraction as F

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from strategies import exprs

from symabs.engine.transys import AgentAbstraction
from symabs.model.symmetry import (
    SignedPermutation,
    equivariant,
    signed_permutations,
    symmetry_group,
)
from symabs.spec.expressions import parse_expression
from symabs.spec.parse import load_spec, parse_spec
from symabs.theory.design import design

SECTION6 = "examples/paper_section6.toml"
AGENTS = {"1", "2", "3"}


def parse(text: str, n: int = 2):
    return parse_expression(text, n, {"rho": F(10)}, AGENTS)


def accepted(text: str) -> list[str]:
    ex = parse(text)
    return [str(q) for q in signed_permutations(2) if equivariant(ex.root, q)]


@pytest.mark.parametrize(
    ("text", "count"),
    [
        ("sat(x2 - x1, rho)", 8),  # Section 6
        ("norm(x2 - x1)*sat(x3 - x1, 1) + (x3 - x2)/3", 8),
        ("tanh(x2 - x1)", 8),  # odd elementwise function
        ("abs(x2 - x1)", 2),  # elementwise, even: permutations only
        ("x2 - x1 + 1", 2),  # the constant vector (1, 1): fixed by the swaps only
        ("x2 - x1 + [1, 0]", 2),  # fixed by flipping the second axis only
        ("[x2[0] - x1[0], x2[1] - x1[1]]", 1),  # components: not decided (sound, incomplete)
        ("dot(x2 - x1, x3 - x1)*(x2 - x1)", 8),
        ("min(norm(x2 - x1), 2)*(x3 - x1)", 8),
        ("x1[0]*(x2 - x1)", 1),
        ("0", 1),  # a scalar broadcast to a vector: the identity only
    ],
)
def test_rule_on_known_expressions(text, count):
    got = accepted(text)
    assert len(got) == count, got
    assert got[0] == "(+x0, +x1)"  # the identity always


def test_signed_permutations_compose_and_invert():
    qs = signed_permutations(3)
    assert len(qs) == 48 and qs[0].is_identity
    rng = np.random.default_rng(0)
    x = rng.normal(size=(5, 3))
    for a in qs[:10]:
        assert np.array_equal(a.apply_transpose(a.apply(x)), x)
        for b in qs[10:20]:
            assert np.array_equal(a.compose(b).apply(x), a.apply(b.apply(x)))
    assert len(signed_permutations(5)) == 1  # above MAX_DIMENSION: the identity only


@settings(max_examples=200, deadline=None)
@given(exprs(), st.integers(0, 2**32 - 1))
def test_accepted_symmetries_hold_on_evaluations(text, seed):
    ex = parse(text)
    rng = np.random.default_rng(seed)
    X = {k: rng.uniform(-5, 5, (64, 2)) for k in AGENTS}
    for q in signed_permutations(2):
        if not equivariant(ex.root, q):
            continue
        with np.errstate(all="ignore"):
            f0 = ex.evaluate(X)
            f1 = ex.evaluate({k: q.apply(v) for k, v in X.items()})
        ok = np.isfinite(f0) & np.isfinite(np.broadcast_to(f1, f0.shape))
        assert np.allclose(f1[ok], q.apply(f0)[ok], rtol=1e-9, atol=1e-9), (text, str(q))


def test_grid_restricts_permutations_and_the_set_is_a_group():
    ex = parse("sat(x2 - x1, rho)")
    square = symmetry_group([ex.root], 2, (F(1, 2), F(1, 2)), (4, 4))
    assert len(square) == 8
    assert all(a.compose(b) in square for a in square for b in square)
    oblong = symmetry_group([ex.root], 2, (F(1, 2), F(1, 3)), (4, 6))
    assert [str(q) for q in oblong] == ["(+x0, +x1)", "(+x0, -x1)", "(-x0, +x1)", "(-x0, -x1)"]
    # a set that is not a group is never used: only the identity comes back
    a, b = SignedPermutation((1, 0), (1, 1)), SignedPermutation((0, 1), (1, -1))
    assert a.compose(b) != b.compose(a)


def _tables(D, agent: str):
    sym, plain = AgentAbstraction(D, agent), AgentAbstraction(D, agent, symmetry=False)
    return sym, plain, sym.patterns(), plain.patterns()


def test_section6_table_with_symmetry_equals_the_full_integration():
    D = design(load_spec(SECTION6))
    sym, plain, ps, pp = _tables(D, "1")
    assert len(sym.symmetries) == 8 and len(plain.symmetries) == 0
    assert np.array_equal(ps.delta, pp.delta) and np.array_equal(ps.eps, pp.eps)
    ts, tp = sym.table(), plain.table()
    assert (ts.transitions, ts.dropped, ts.blocking) == (tp.transitions, tp.dropped, tp.blocking)
    assert ts.transitions == 27_879_200  # the count of the benchmark ts_agent1_section6
    js = ts.to_json()
    assert js["patterns"] == 7_569 and js["patterns_integrated"] == 990 == ps.integrated
    assert len(js["symmetries"]) == 8 and tp.to_json()["patterns_integrated"] == 7_569


def _variant(dynamics: str, workspace: str = "[[-10, 10], [-10, 10]]"):
    text = open(SECTION6).read()
    text = text.replace('dynamics = "sat(x2 - x1, rho)"', f'dynamics = "{dynamics}"')
    text = text.replace("workspace = [[-10, 10], [-10, 10]]", f"workspace = {workspace}")
    return parse_spec(text)


@pytest.mark.parametrize(
    ("dynamics", "workspace", "count"),
    [
        ("sat(x2 - x1 + [1, 0], rho)", "[[-10, 10], [-10, 10]]", 2),
        ("sat(x2 - x1, rho)", "[[-10, 10], [-6, 6]]", 4),  # an oblong workspace
    ],
)
def test_fewer_symmetries_still_give_the_same_posts(dynamics, workspace, count):
    spec = _variant(dynamics, workspace)
    D = design(dataclasses.replace(spec, design=dataclasses.replace(spec.design, dmax=None)))
    sym, plain = AgentAbstraction(D, "1"), AgentAbstraction(D, "1", symmetry=False)
    assert len(sym.symmetries) == count
    rng = np.random.default_rng(1)
    cfg = np.stack([rng.integers(0, c, size=(300, 2)) for c in D.grid.counts], axis=-1)
    s1, d1 = sym.posts(cfg)  # on the fly: one integration per orbit, the rest unfolded
    s2, d2 = plain.posts(cfg)
    assert s1 == s2 and np.array_equal(d1, d2)
    e1, e2 = sym.endpoints(cfg), plain.endpoints(cfg)
    assert np.array_equal(e1[0], e2[0]) and np.array_equal(e1[1], e2[1])


def test_each_node_is_typed_once(monkeypatch):
    """Nested elementwise functions: one visit per node (the rule was exponential in the
    depth, 33 s for 21 levels of sin)."""
    import symabs.model.symmetry as sm

    text = "sin(" * 50 + "x2 - x1" + ")" * 50
    ex = parse(text)
    calls = []
    real = sm._kind_of
    monkeypatch.setattr(
        sm, "_kind_of", lambda node, q, memo: calls.append(1) or real(node, q, memo)
    )
    q = signed_permutations(2)[3]
    assert equivariant(ex.root, q)  # sin is odd
    assert len(calls) <= 53  # 50 sin nodes, the difference and its two positions


REPULSIVE = """
[system]
dimension = 2
workspace = [[-2, 2], [-2, 2]]
[parameters]
rho = 10
[agents]
1 = { neighbors = [2], dynamics = "sat(x1 - x2, rho)" }
2 = { neighbors = [3], dynamics = "sat(x2 - x3, rho)" }
3 = { neighbors = [], dynamics = "0" }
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
def test_orbit_counts_equal_every_configuration(lam):
    """A table built one orbit at a time counts each representative times its orbit's size
    (PatternTable.count_transitions).  Repulsive dynamics push agents out of a square
    workspace, so there are blocking configurations, and orbits of every size; the counts
    must equal the sums over every configuration, one by one, and the per-pattern counts of
    the table built without symmetries."""
    D = design(parse_spec(REPULSIVE.replace("LAM", lam)))
    sym, plain = AgentAbstraction(D, "2"), AgentAbstraction(D, "2", symmetry=False)
    assert len(sym.symmetries) == 8
    pt = sym.patterns()
    reps, sizes = pt.orbits
    assert sizes.sum() == len(pt.eps) and set(np.unique(sizes)) == {1, 4, 8}
    ts, tp = sym.table(), plain.table()
    sizes_all = [len(ts.successors(k)) for k in range(ts.n_configurations)]
    assert ts.blocking > 0 and ts.blocking == sum(1 for s in sizes_all if s == 0)
    assert ts.transitions == sum(sizes_all) == tp.transitions
    assert (ts.dropped, ts.blocking) == (tp.dropped, tp.blocking)


@pytest.mark.slow
def test_orbit_counts_of_three_members():
    """Agent 1 of the repulsive spec reads 2 which reads 3 (order 1, 2, 3 for m = 2): 4-D
    patterns, the orbit counts against the per-pattern counts."""
    D = design(parse_spec(REPULSIVE.replace("LAM", "2/5")))
    sym, plain = AgentAbstraction(D, "1"), AgentAbstraction(D, "1", symmetry=False)
    assert sym.n_members == 3 and len(sym.symmetries) == 8
    ts, tp = sym.table(), plain.table()
    assert sym.patterns().integrated < len(sym.patterns().eps) // 7
    assert (ts.transitions, ts.dropped, ts.blocking) == (tp.transitions, tp.dropped, tp.blocking)
    assert np.array_equal(sym.patterns().delta, plain.patterns().delta)


@settings(max_examples=30, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    which=st.sampled_from(["1", "4"]),
    dyn=st.sampled_from(
        ["sat(x2 - x1, rho)", "sat(x2 - x1 + [1, 0], rho)", "sat(x2 - x1 + 1, rho)"]
    ),
)
def test_compiled_representatives_equal_numpy(seed, which, dyn):
    """compiled_orbits.representative_range on a random key range of a 42 x 42 grid (agent
    4: 4.7e7 patterns) against AgentAbstraction.canonical (numpy) and realizable: a pattern
    is marked exactly when it is realizable and its own orbit's representative."""
    from symabs.engine.offset_patterns import realizable
    from symabs.rigorous.compiled.orbits import group_arrays, representative_range

    spec = _variant(dyn)
    D = design(dataclasses.replace(spec, design=dataclasses.replace(spec.design, dmax=None)))
    ab = AgentAbstraction(D, which)
    oi = ab.integrator
    P = int(np.prod(oi.spans))
    lo = int(np.random.default_rng(seed).integers(0, P))
    hi = min(P, lo + 3000)
    own = np.zeros(P, dtype=bool)
    counts = np.array(D.grid.counts, dtype=np.int64)
    perms, signs = group_arrays(ab.symmetries, 2)
    representative_range(*oi.digits(), perms, signs, ab.n_members - 1, 2, counts, own, lo, hi)
    keys = np.arange(lo, hi)
    rel = oi.patterns_of(keys)
    rep, _ = ab.canonical(rel)
    want = (ab.pattern_keys(rep) == keys) & realizable(rel, D.grid.counts)
    assert np.array_equal(own[lo:hi], want) and not own[:lo].any() and not own[hi:].any()


def test_cells_on_demand_equal_the_stored_ones(monkeypatch):
    """Tables over MATERIALIZE patterns apply the rule to the patterns asked for."""
    import symabs.engine.pattern_table as pt_mod

    D = design(parse_spec(REPULSIVE.replace("LAM", "2/5")))
    stored = AgentAbstraction(D, "2").table()
    monkeypatch.setattr(pt_mod, "MATERIALIZE", 0)
    ab = AgentAbstraction(D, "2")
    lazy = ab.table()
    assert not ab.patterns().materialized
    assert (lazy.transitions, lazy.dropped, lazy.blocking) == (
        stored.transitions,
        stored.dropped,
        stored.blocking,
    )
    for k in range(0, lazy.n_configurations, 7):
        assert lazy.successors(k) == stored.successors(k)


def test_compiled_and_numpy_representatives_build_the_same_table(monkeypatch):
    """PatternTable.build takes its representatives from the compiled kernel or from
    AgentAbstraction.canonical (numpy): the same table, orbits and counts."""
    import symabs.engine.pattern_table as pt_mod

    D = design(parse_spec(REPULSIVE.replace("LAM", "2/5")))
    out = []
    for compiled in (False, True):
        monkeypatch.setattr(pt_mod, "_orbit_build", lambda rows, c=compiled: c)
        ab = AgentAbstraction(D, "1")
        t = ab.table()
        p = ab.patterns()
        out.append((p.delta, p.eps, p.orbits, (t.transitions, t.dropped, t.blocking)))
    (d0, e0, o0, c0), (d1, e1, o1, c1) = out
    assert np.array_equal(d0, d1) and np.array_equal(e0, e1) and c0 == c1
    assert np.array_equal(o0[0], o1[0]) and np.array_equal(o0[1], o1[1])


@pytest.mark.slow
@settings(max_examples=12, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    which=st.sampled_from(["1", "4"]),
    dyn=st.sampled_from(["sat(x2 - x1, rho)", "sat(x2 - x1 + [1, 0], rho)", "x2 - x1"]),
    ws=st.sampled_from(["[[-3, 3], [-3, 3]]", "[[-3, 3], [-2, 2]]"]),
)
def test_compiled_orbits_and_unfolding_equal_numpy(seed, which, dyn, ws):
    """pattern_table._representatives and _unfold compiled (compiled_orbits:
    representative_range, unfold_orbits, in threads) against the numpy path
    (AgentAbstraction.canonical, _unfold): the same representatives, exactly the orbits'
    least keys among the patterns an oracle here finds realizable (per axis, the offsets
    with the own 0 span at most count - 1 cells); the same orbit sizes; the same unfolded
    pairs bit for bit, -0.0 included, on random representative pairs."""
    from symabs.engine.pattern_table import _representatives, _unfold

    text = open(SECTION6).read().split("[scenario]")[0]  # its initial states lie outside
    text = text.replace('dynamics = "sat(x2 - x1, rho)"', f'dynamics = "{dyn}"')
    D = design(parse_spec(text.replace("workspace = [[-10, 10], [-10, 10]]", f"workspace = {ws}")))
    assert D.grid.counts[0] == 14  # agent 4 has at most 27^4 = 531,441 patterns
    ab = AgentAbstraction(D, which)
    oi = ab.integrator
    P = int(np.prod(oi.spans))
    own_c, _, _ = _representatives(oi, P, True, None)
    own_n, rep, w = _representatives(oi, P, False, None)
    assert np.array_equal(own_c, own_n)
    rel = oi.patterns_of(np.arange(P))
    span = np.concatenate([rel, np.zeros_like(rel[:, :1])], axis=1)
    live = ((span.max(axis=1) - span.min(axis=1)) <= np.array(D.grid.counts) - 1).all(axis=1)
    assert np.array_equal(rep >= 0, live)
    assert ab.symmetries  # the identity at least
    keys = np.stack([ab.pattern_keys(q.apply(rel)) for q in ab.symmetries], axis=1)
    least = keys.min(axis=1) == np.arange(P)
    assert np.array_equal(own_c, np.flatnonzero(least & live))
    rng = np.random.default_rng(seed)
    delta = np.zeros((P, 2))
    delta[own_c] = rng.choice([-0.0, 0.0, 0.3, -1.5e-300, 7.0], size=(len(own_c), 2))
    eps = np.full(P, np.inf)
    eps[own_c] = rng.random(len(own_c))
    out = [(delta.copy(), eps.copy()) for _ in range(2)]
    sizes = [_unfold(oi, own_c, None, None, *out[0]), _unfold(oi, own_c, rep, w, *out[1])]
    (d1, e1), (d2, e2) = out
    assert np.array_equal(sizes[0], sizes[1]) and sizes[0].sum() == live.sum()
    assert np.array_equal(d1.view(np.int64), d2.view(np.int64)) and np.array_equal(e1, e2)
