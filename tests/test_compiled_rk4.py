"""The compiled validated RK4 (symabs.rigorous.compiled.rk4) gives the numpy path's values bit for bit.

The numpy path of :func:`symabs.rigorous.integrate.validated_rk4` (with
:func:`symabs.rigorous.enclosures.enclose_along`) is the oracle: the kernel is a second
implementation of the same operations, so X, eps, the accepted steps and the trial count
must be *equal* (not close) -- on random expressions of the compiled subset, random states
and every tier of Section 6's pattern tables (reference:trajectories, Definition 3.4).
"""

from __future__ import annotations

import math
import os
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from symabs.rigorous.compiled import rk4 as compiled_rk4
from symabs.rigorous.integrate import expression_field, validated_rk4
from symabs.rigorous.lattice import lattice_error
from symabs.spec.expressions import parse_expression
from tests.strategies import exprs

pytestmark = pytest.mark.filterwarnings("ignore::RuntimeWarning")


@pytest.fixture(scope="module", autouse=True)
def _kernel() -> None:
    compiled_rk4.warm_up()  # compiles once per machine (cached), then every call is compiled


def _both(field, X0, *args, **kw):
    """(numpy path, compiled path) of one validated_rk4 call."""
    assert compiled_rk4.worthwhile(len(X0), 1)
    old = os.environ.get("SYMABS_KERNEL")
    os.environ["SYMABS_KERNEL"] = "numpy"
    try:
        ref = validated_rk4(field, X0, *args, **kw)
    finally:
        if old is None:
            del os.environ["SYMABS_KERNEL"]
        else:
            os.environ["SYMABS_KERNEL"] = old
    return ref, validated_rk4(field, X0, *args, **kw)


def _assert_same(ref, got) -> None:
    assert np.array_equal(ref.X, got.X, equal_nan=True)
    assert np.array_equal(ref.eps, got.eps, equal_nan=True)
    assert np.array_equal(ref.steps, got.steps)
    assert ref.trials == got.trials


@st.composite
def compiled_exprs(draw, depth: int = 3):
    """Vector expressions (dimension 2) of the compiled subset only."""
    leaves = [
        "x1",
        "x2",
        "x3",
        "(x2 - x1)",
        "[x1[1], x1[0]]",
        "[x2[0] - x1[0], 1]",
        "[1, 2]",
        "(x3 - x2)",
        "-x3",
    ]
    if depth == 0:
        return draw(st.sampled_from(leaves))
    v = lambda: draw(compiled_exprs(depth - 1))
    c = draw(st.sampled_from(["2", "0.5", "-1", "0", "pi", "1/3"]))
    r = draw(st.sampled_from(["3", "0.5", "1 + norm(x1)", "rho"]))
    return draw(
        st.sampled_from(
            [
                lambda: f"sat({v()}, {r})",
                lambda: f"({v()}) + ({v()})",
                lambda: f"({v()}) - ({v()})",
                lambda: f"{c}*({v()})",
                lambda: f"({v()})/3",
                lambda: f"({v()})/(1 + dot({v()}, {v()}))",
                lambda: f"norm({v()})*sat({v()}, 1)",
                lambda: f"[({v()})[0], ({v()})[1] - ({v()})[0]]",
                lambda: f"dot({v()}, {v()})*[1, 0]",
                lambda: f"-({v()})",
            ]
        )
    )()


def _field(texts: list[str | None], n: int = 2):
    ids = {"1", "2", "3"}
    exs = [None if t is None else parse_expression(t, n, {"rho": Fraction(10)}, ids) for t in texts]
    reads = [{"1": 0, "2": 1, "3": 2} if e is not None else {} for e in exs]
    return expression_field(exs, reads)


@pytest.mark.slow  # issue 27 item 5: 5-12 s on the loaded 2-core machine
@settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    e1=compiled_exprs(),
    e2=compiled_exprs(),
    seed=st.integers(0, 2**32 - 1),
    steps=st.sampled_from([1, 2, 4]),
    depth=st.sampled_from([0, 3]),
    m=st.sampled_from([1, 2, 4]),
    scale=st.sampled_from([0.1, 1.0, 30.0]),
    events=st.sampled_from([0, 0, 3, 6]),
)
def test_random_fields_bit_for_bit(e1, e2, seed, steps, depth, m, scale, events):
    F = _field([e1, e2, None])
    assert F.program is not None, (e1, e2)
    X0 = np.random.default_rng(seed).normal(size=(7, 3, 2)) * scale
    kw = {"tol": 1e-9, "max_depth": depth, "subintervals": m, "events": events}
    ref, got = _both(F, X0, Fraction(1, 5), steps, 3, x0_err=1e-9, **kw)
    _assert_same(ref, got)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    e1=compiled_exprs(depth=2),
    seed=st.integers(0, 2**32 - 1),
    steps=st.sampled_from([1, 2]),
    depth=st.sampled_from([0, 2]),
    events=st.sampled_from([2, 5]),
)
def test_random_saturated_fields_with_events_bit_for_bit(e1, seed, steps, depth, events):
    """Events on (rigorous.events): fields whose saturations switch within the steps (states
    near the kink |v| = r), so that events are located and their pieces taken."""
    F = _field([f"sat(x2 - x1, 3) + 0.1*({e1})", "sat(x3 - x2, 2)", None])
    X0 = np.random.default_rng(seed).normal(size=(40, 3, 2)) * 2.5
    ref, got = _both(F, X0, Fraction(1, 2), steps, 3, tol=1e-9, max_depth=depth, events=events)
    _assert_same(ref, got)
    plain = validated_rk4(F, X0, Fraction(1, 2), steps, 3, tol=1e-9, max_depth=depth)
    assert ref.trials > plain.trials  # events were located and computed


@pytest.mark.parametrize("n", [1, 3, 4])
def test_other_dimensions_bit_for_bit(n: int) -> None:
    v = "x2 - x1" if n == 1 else "sat(x2 - x1, 2) + (x3 - x1)/(1 + norm(x3))"
    F = _field([v, "0.5*(x1 - x2)", None], n)
    X0 = np.random.default_rng(n).normal(size=(40, 3, n)) * 3
    _assert_same(*_both(F, X0, Fraction(3, 14), 2, 4, max_depth=6, tol=1e-8))


def test_non_finite_states_have_no_bound() -> None:
    F = _field(["sat(x2 - x1, 3)", None, None])
    X0 = np.ones((3, 3, 2))
    X0[0, 1, 0] = np.nan
    X0[1, 1, 1] = np.inf
    ref, got = _both(F, X0, 1, 2, 2, max_depth=2)
    _assert_same(ref, got)
    assert np.isinf(got.eps[:2]).all() and np.isfinite(got.eps[2])


@settings(max_examples=40, deadline=None)
@given(e=exprs())
def test_outside_the_subset_is_numpy(e: str) -> None:
    """libm functions, powers and abs are left to the numpy path (program None)."""
    F = _field([e, None, None])
    uses = any(f in e for f in ("tanh", "abs", "**"))
    assert (F.program is None) == uses


def test_dimension_five_is_numpy() -> None:
    assert _field(["x2 - x1", None, None], 5).program is None


@pytest.mark.parametrize("agent", ["1", "4"])
def test_section6_tiers_bit_for_bit(agent: str) -> None:
    """Every tier of the pattern table of Section 6's agents (transys.COARSE and the tight
    tier) on random offset patterns."""
    from symabs.engine.offset_integrator import COARSE, TIGHT_SUBINTERVALS, TIGHT_TOL
    from symabs.engine.offset_patterns import pattern_offsets
    from symabs.engine.transys import AgentAbstraction
    from symabs.spec.parse import load_spec
    from symabs.theory.design import design

    D = design(load_spec("examples/paper_section6.toml"))
    ab = AgentAbstraction(D, agent)
    A = len(ab.ref.order)
    spans = tuple([2 * c - 1 for c in D.grid.counts] * (A - 1))
    shift = np.array([c - 1 for c in D.grid.counts] * (A - 1), dtype=np.int64)
    P = int(np.prod(spans))
    keys = np.sort(np.random.default_rng(0).choice(P, 300, replace=False))
    rel = pattern_offsets(keys, spans, shift, A, 2)
    X0 = rel * np.array([float(h) for h in ab.grid.h])  # independent of OffsetIntegrator.start
    err = lattice_error(X0, [0, 0], ab.grid.h, rel)
    old = [(2, 1, 0, 0), (4, 2, 0, 0), (8, 2, 0, 0), (16, 2, 3, 0)]  # the tiers before events
    tiers = [(*t, 0)[:4] for t in COARSE] + [(ab.steps, TIGHT_SUBINTERVALS, 20, 0)]
    tiers += [t for t in old + [(*t[:3], 6) for t in old] if t not in tiers]
    trials = {}
    for steps, m, depth, events in tiers:
        kw = {"tol": TIGHT_TOL, "max_depth": depth, "subintervals": m, "events": events}
        ref, got = _both(ab.integrator.field, X0, D.dt, steps, ab.L_F, x0_err=err, **kw)
        _assert_same(ref, got)
        trials[steps, m, depth, events] = got.trials
    # some of agent 4's patterns cross the kink within a coarse step: events were computed
    assert agent == "1" or trials[2, 1, 0, 6] > trials[2, 1, 0, 0]


def test_threads_do_not_change_values() -> None:
    """More configurations than one thread's share: the split is invisible."""
    F = _field(["sat(x2 - x1, 3)", "sat(x3 - x2, 3)", None])
    X0 = np.random.default_rng(5).normal(size=(3000, 3, 2)) * 4
    _assert_same(*_both(F, X0, Fraction(1, 3), 2, 3, max_depth=3, tol=1e-8))


def test_small_calls_stay_in_numpy_until_loaded(monkeypatch) -> None:
    monkeypatch.setattr(compiled_rk4, "_LOADED", False)
    assert not compiled_rk4.worthwhile(10, 2)
    assert compiled_rk4.worthwhile(compiled_rk4.MIN_TRIAL_STEPS, 1)
    assert not compiled_rk4.pays_off(0.1) and compiled_rk4.pays_off(0.6)
    monkeypatch.setenv("SYMABS_KERNEL", "numpy")
    assert not compiled_rk4.worthwhile(10**9, 8) and not compiled_rk4.pays_off(10.0)


@settings(max_examples=60, deadline=None)
@given(
    n=st.integers(1, 4),
    seed=st.integers(0, 2**32 - 1),
    h=st.sampled_from([0.45, 0.5, 1 / 3, 0.1, 9 / 14 / 2**0.5]),
)
def test_float_ranges_of_the_one_rule_bit_for_bit(n, seed, h):
    """compiled_cells.float_ranges against cells._float_ranges (the float part of the one
    Post rule, ball_cells): ranges and ambiguity flags equal, on centres snapped to cell
    boundaries and radii a few ulps from cell widths."""
    from symabs.model.ball_cells import _float_ranges
    from symabs.rigorous.compiled.cells import float_ranges

    rng = np.random.default_rng(seed)
    hs = np.full(n, h) * rng.choice([1.0, 2.0], n)
    lo = -hs / 2 - 10 * hs
    C, Q = 200, 7
    c = rng.normal(size=(C, n)) * 3
    c = np.where(rng.random((C, n)) < 0.4, lo + np.round((c - lo) / hs) * hs, c)
    r = rng.choice([0.3, 0.5, -0.1, -0.2, 1.0, h / 2, h], C)
    r = r * rng.choice([1.0, 1 + 2**-52, 1 - 2**-53], C)
    cols = rng.integers(-3, 25, size=(C, Q, n - 1))
    scale = np.abs(c).max(axis=1) + np.abs(lo).max() + np.abs(r) + hs.max() + 1.0
    k0, k1, amb = _float_ranges(c, r, cols, lo, hs, scale)
    g0, g1, gamb = np.empty((C, Q), np.int64), np.empty((C, Q), np.int64), np.empty((C, Q), bool)
    float_ranges(c, r, cols, lo, hs, scale, g0, g1, gamb)
    assert np.array_equal(k0, g0) and np.array_equal(k1, g1) and np.array_equal(amb, gamb)


def _cells_selected(lo, h, c, r) -> int:
    """Test oracle (independent of symabs.model.cells): the number of cells of the infinite grid
    lo + k h meeting the closed ball B(c, r) (r > 0) or containing B(c, -r) (r <= 0), cell
    by cell in exact rationals; 0 for a non-finite ball."""
    import itertools
    import math

    if not (np.isfinite(c).all() and np.isfinite(r)):
        return 0
    cq, rq = [Fraction(float(x)) for x in c], Fraction(float(r))
    s = abs(rq)
    win = [
        range(math.floor((cj - s - lj) / hj) - 1, math.ceil((cj + s - lj) / hj) + 2)
        for cj, lj, hj in zip(cq, lo, h, strict=True)
    ]
    count = 0
    for k in itertools.product(*win):
        a = [lj + kj * hj for lj, kj, hj in zip(lo, k, h, strict=True)]
        b = [aj + hj for aj, hj in zip(a, h, strict=True)]
        if rq > 0:
            d2 = sum(max(aj - cj, cj - bj, 0) ** 2 for aj, bj, cj in zip(a, b, cq, strict=True))
            count += d2 <= rq * rq
        else:
            count += all(aj <= cj - s and cj + s <= bj for aj, bj, cj in zip(a, b, cq, strict=True))
    return count


@pytest.mark.slow  # issue 27 item 5: 5-12 s on the loaded 2-core machine
@settings(max_examples=25, deadline=None)
@given(
    n=st.integers(1, 3),
    seed=st.integers(0, 2**32 - 1),
    h=st.sampled_from([Fraction(9, 14) / 2, Fraction(1, 3), Fraction(5, 11), Fraction(1, 4)]),
)
def test_ball_totals_count_the_one_rule_exactly(n, seed, h):
    """cells.ball_totals (compiled float decisions per row, exact recount of ambiguous rows)
    against an exact count cell by cell, and against ball_cells' totals: centres on cell
    boundaries and corners, radii a few ulps from cell widths and from the distances to
    them, negative radii (the containing rule), NaN and inf rows."""
    from symabs.model.cells import Grid, ball_cells, ball_totals

    rng = np.random.default_rng(seed)
    hs = [h * int(k) for k in rng.choice([1, 2], n)]
    lo = [-hj / 2 - 6 * hj for hj in hs]
    grid = Grid(tuple(lo), tuple(-lj for lj in lo), (13,) * n)
    U = 40  # distinct balls, tiled past the compiled path's 4096 columns
    hf, lf = np.array([float(x) for x in hs]), np.array([float(x) for x in lo])
    c = rng.uniform(-3, 3, (U, n))
    c = np.where(rng.random((U, n)) < 0.5, lf + np.round((c - lf) / hf * 2) / 2 * hf, c)
    r = rng.choice([0.3, -0.1, -0.2, 1.0, float(h) / 2, float(h), 0.0], U)
    r = r * rng.choice([1.0, 1 + 2**-52, 1 - 2**-53], U)
    c[0, 0], r[1], c[2, -1] = np.nan, np.inf, -np.inf
    r[3] = 2.5  # a wide ball: the batch's R is far above the other rows' own
    want = np.array([_cells_selected(lo, hs, c[i], r[i]) for i in range(U)])
    fill = 20_000  # two threads of >= 8192 rows, past the 4096 compiled columns
    c = np.concatenate([c[: U // 2], np.full((fill, n), 0.1), c[U // 2 :]])
    r = np.concatenate([r[: U // 2], np.full(fill, 0.3), r[U // 2 :]])
    f = _cells_selected(lo, hs, c[U // 2], r[U // 2])
    want = np.concatenate([want[: U // 2], np.full(fill, f), want[U // 2 :]])
    import symabs.rigorous.compiled.cells as kernels

    ran = []
    real = kernels.box_totals

    def spy(*args):
        ran.append(args[-2:])
        return real(*args)

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(kernels, "box_totals", spy)
        mp.setattr(compiled_rk4, "_cores", lambda: 2)
        got = ball_totals(grid, c, r)
    assert sorted(ran) == [(0, len(c) // 2), (len(c) // 2, len(c))]  # compiled, split
    assert np.array_equal(got, want)
    small = np.r_[0 : U // 2, len(c) - U // 2 : len(c)]
    ins, out = ball_cells(grid, c[small], r[small]).totals()
    assert np.array_equal(ins + out, want[small])
    assert np.array_equal(ball_totals(grid, c[small], r[small]), want[small])  # numpy


def test_ball_totals_recounts_exactly_the_ambiguous_rows(monkeypatch) -> None:
    """A ball touching cell boundaries exactly (centre 0, radius 1/8 on the grid of width
    1/4 whose cells are centred on 0) is not separated by the float rounding bound: that row,
    and only that row, is recounted by ball_cells (exact), and counts the 4 cells touching
    it plus its own; the other rows stay compiled."""
    import symabs.model.ball_cells as cells  # the rule's home (model.cells gathers its names)

    h = Fraction(1, 4)
    lo = (-h / 2 - 6 * h,) * 2
    grid = cells.Grid(lo, tuple(-x for x in lo), (13, 13))
    c = np.full((5000, 2), 0.3)
    r = np.full(5000, 0.2)
    c[17], r[17] = 0.0, 0.125
    seen = []
    real = cells.ball_cells

    def spy(g, cc, rr):
        seen.append(np.array(cc))
        return real(g, cc, rr)

    monkeypatch.setattr(cells, "ball_cells", spy)
    got = cells.ball_totals(grid, c, r)
    assert len(seen) == 1 and np.array_equal(seen[0], c[17:18])
    assert got[17] == 5 == _cells_selected(lo, (h, h), c[17], r[17])
    assert got[0] == _cells_selected(lo, (h, h), c[0], r[0])


def test_ball_totals_in_four_dimensions_and_far_balls() -> None:
    """n = 4 against the exact oracle; a 1-D ball of 4e5 cells on a cell boundary (an exact
    recount that starts next to the range's ends, not cell by cell); a centre 2^54 cells from
    the grid's origin (the float base column would be cells off) is refused, not miscounted."""
    from symabs.core.errors import ResourceRefusal
    from symabs.model.cells import Grid, ball_cells, ball_totals

    h = Fraction(1, 3)
    lo = (-h / 2 - 4 * h,) * 4
    grid = Grid(lo, tuple(-x for x in lo), (9,) * 4)
    rng = np.random.default_rng(4)
    c = np.round(rng.uniform(-1, 1, (12, 4)) * 6) / 6  # on cell boundaries and centres
    r = rng.choice([0.3, 1 / 3, 0.5, -0.1, 0.0], 12)
    want = [_cells_selected(lo, (h,) * 4, c[i], r[i]) for i in range(12)]
    assert np.array_equal(ball_totals(grid, c, r), want)  # 12 x 9^3 columns: compiled
    q = Fraction(1, 4)
    line = Grid((-q / 2,), (q / 2 + 12 * q,), (13,))
    big = 1e5  # B(1/8, 1e5) touches the boundaries 1/8 +- 1e5 exactly: ambiguous
    lo1, hi1 = Fraction(1, 8) - Fraction(big), Fraction(1, 8) + Fraction(big)
    exact = math.floor((hi1 + q / 2) / q) - (math.ceil((lo1 + q / 2) / q) - 1) + 1
    ins, out = ball_cells(line, np.array([[0.125]]), np.array([big])).totals()
    assert ins[0] + out[0] == exact == 800_002
    with pytest.raises(ResourceRefusal, match="cells from the grid's origin"):
        ball_totals(grid, np.array([[2.0**54 / 3, 0, 0, 0]]), np.array([0.1]))


@pytest.mark.slow
@settings(max_examples=15, deadline=None)
@given(
    n=st.integers(1, 3),
    seed=st.integers(0, 2**32 - 1),
    h=st.sampled_from([Fraction(5, 11), Fraction(1, 4), Fraction(1, 3)]),
)
def test_ball_box_counts_equal_box_counts_of_the_rule(n, seed, h):
    """cells.ball_box_counts (compiled, per ball) against cells.box_counts of ball_cells'
    offsets, ball by ball, on the rows it does not flag ambiguous, and an oracle here for
    some rows: own cells of a box in a grid of N cells counted one by one, each selected
    offset checked to land inside."""
    import itertools

    from symabs.model.cells import BallCells, Grid, ball_box_counts, ball_cells, box_counts

    rng = np.random.default_rng(seed)
    K = 6
    lo = (-h / 2 - K * h,) * n
    local = Grid(lo, tuple(-x for x in lo), (2 * K + 1,) * n)  # its cell K is the own cell
    C = 6000
    c = rng.uniform(-2, 2, (C, n))
    c[: C // 3] = np.round(c[: C // 3] / float(h) * 2) / 2 * float(h)  # on boundaries
    r = rng.choice([0.3, float(h), 1.0, -0.1, 0.0], C)
    N = rng.integers(3, 9, n)
    lo_c = rng.integers(-1, 5, (C, n))
    hi_c = lo_c + rng.integers(-1, 4, (C, n))
    got = ball_box_counts(local, c, r, [K] * n, lo_c, hi_c, N)
    assert got is not None  # compiled
    ins, tot, amb = got
    bc = ball_cells(local, c, r)
    off = BallCells(bc.cols - K, bc.k0 - K, bc.k1 - K, bc.counts)
    for i in list(range(40)) + list(rng.integers(0, C, 60)):
        row = BallCells(off.cols[i : i + 1], off.k0[i : i + 1], off.k1[i : i + 1], bc.counts)
        want = box_counts(lo_c[i : i + 1], hi_c[i : i + 1], row, N)
        if not amb[i]:
            assert (ins[i], tot[i]) == want
        cells = [
            (*map(int, row.cols[0, q]), k)
            for q in range(row.cols.shape[1])
            for k in range(int(row.k0[0, q]), int(row.k1[0, q]) + 1)
        ]
        box = itertools.product(*[range(a, b + 1) for a, b in zip(lo_c[i], hi_c[i], strict=True)])
        pairs = [(o, x) for x in box for o in cells]
        inside = sum(
            all(0 <= xj + oj < Nj for xj, oj, Nj in zip(x, o, N, strict=True)) for o, x in pairs
        )
        assert want == (inside, len(pairs))
    assert amb[: C // 3].any() or n == 1  # the boundary balls reach the exact recount


@pytest.mark.parametrize("n", [1, 2, 3])
def test_lattice_error_bit_for_bit(n: int) -> None:
    """compiled_kernels.lattice_error against integrate.lattice_error's numpy operations
    (the premise x0_err of the pattern integrations), NaN included."""
    rng = np.random.default_rng(n)
    idx = rng.integers(-40, 40, size=(5000, 3, n))
    h = [Fraction(9, 14) / (k + 1) for k in range(n)]
    off = [Fraction(-10) + hh / 2 for hh in h]
    X0 = np.array([float(o) for o in off]) + idx * np.array([float(x) for x in h])
    X0[0, 0, 0] = np.nan
    X0[1, 2, -1] = np.nextafter(X0[1, 2, -1], np.inf)
    got = lattice_error(X0, off, h, idx)
    old = os.environ.get("SYMABS_KERNEL")
    os.environ["SYMABS_KERNEL"] = "numpy"
    try:
        ref = lattice_error(X0, off, h, idx)
    finally:
        os.environ.pop("SYMABS_KERNEL")
        if old is not None:
            os.environ["SYMABS_KERNEL"] = old
    assert np.array_equal(got, ref, equal_nan=True) and np.isnan(got[0])


def test_argument_checks_come_before_the_paths_split() -> None:
    """dt <= 0 or a subnormal step, and steps * 2^max_depth >= 2^62, are refused on both
    paths (the compiled one once returned negative 'bounds' for dt < 0)."""
    F = _field(["sat(x2 - x1, 3)", None, None])
    X0 = np.random.default_rng(0).normal(size=(30000, 3, 2))
    for dt, steps, depth in (
        (Fraction(-1, 5), 2, 0),
        (Fraction(1, 10**310), 2, 0),
        (Fraction(1), 4, 61),
    ):
        with pytest.raises(ValueError, match="dt / steps|2\\*\\*62"):
            validated_rk4(F, X0, dt, steps, 3, max_depth=depth)


def test_reads_outside_the_state_stay_on_numpy() -> None:
    """A tape reading state row 2 of a 2-row state: numpy's IndexError, never a compiled
    read out of bounds."""
    F = _field(["sat(x3 - x1, 3)", None, None])
    with pytest.raises(IndexError):
        validated_rk4(F, np.zeros((30000, 2, 2)), 1, 2, 3)


def test_the_kernels_constants_are_the_numpy_paths() -> None:
    """compiled_kernels copies its floating-point constants (compile-time constants)."""
    from symabs.rigorous import hermite, integrate, interval_arithmetic
    from symabs.rigorous.compiled import kernels as K

    assert K._FLOOR == integrate.RADIUS_FLOOR == hermite.RADIUS_FLOOR
    assert K._BALL_REL == hermite._BALL_REL
    assert K._ETA == interval_arithmetic._ETA and K._C == interval_arithmetic._C
    assert K._GROW == 1.0 + 2.0**-48  # hermite._defect_integral's grow
    assert "grow = 1.0 + 2.0**-48" in open(hermite.__file__).read()


def test_kernel_setting_typo_warns_once_and_keeps_the_default(monkeypatch) -> None:
    """``SYMABS_KERNEL`` accepts ``numpy`` and ``numba``; a typo is named in one warning and
    read as the default, never silently."""
    monkeypatch.setattr(compiled_rk4, "_WARNED", set())
    monkeypatch.setenv("SYMABS_KERNEL", "Numpy")
    assert compiled_rk4._kernel_setting() == "numpy" and not compiled_rk4.available()
    monkeypatch.setenv("SYMABS_KERNEL", "nunpy")
    with pytest.warns(UserWarning, match=r"SYMABS_KERNEL must be .*got 'nunpy'"):
        assert compiled_rk4._kernel_setting() == ""
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the second read does not warn again
        assert compiled_rk4._kernel_setting() == ""


# ------------------------------------------------------------------ closed loop (control.py)
def _both_paths(monkeypatch, fn):
    """fn() on the numpy path (no kernel loaded), then on the compiled one."""
    calls = []
    real = compiled_rk4.dense_rk4
    monkeypatch.setattr(compiled_rk4, "dense_rk4", lambda *a: calls.append(1) or real(*a))
    monkeypatch.setattr(compiled_rk4, "_LOADED", False)
    first = fn()
    assert not calls  # numpy: nothing loaded
    compiled_rk4.warm_up()
    assert compiled_rk4.loaded()
    second = fn()
    assert calls  # the compiled closed loop ran
    return first, second


def _bits(d: dict) -> list:
    """The float64 bit patterns of a result dict's values (NaN compares by its bits)."""
    return [(k, np.asarray(v, dtype=float).view(np.uint64).tolist()) for k, v in sorted(d.items())]


def _same_steps(a, b) -> None:
    assert len(a) == len(b) > 0
    for x, y in zip(a, b, strict=True):
        assert np.array_equal(x.path.view(np.uint64), y.path.view(np.uint64))
        for f in ("end", "max_v", "target_points"):
            assert _bits(getattr(x, f)) == _bits(getattr(y, f)), f
        assert x.landed == y.landed


def test_section6_closed_loops_bit_for_bit(monkeypatch, section6_design) -> None:
    """The scenario of Section 6 (the plan agent 3 and the sample plan of every agent, agent 2
    exogenous): the compiled closed loop gives the numpy path's paths, ends and peaks."""
    import symabs.apps.reach as reach
    from symabs.engine.transys import AgentAbstraction

    D = section6_design
    monkeypatch.setattr(reach, "_kernel_for_closed_loops", lambda run: None)
    a, b = _both_paths(
        monkeypatch,
        lambda: reach.run_scenario(D, {i: AgentAbstraction(D, i) for i in D.spec.agents}),
    )
    assert a.to_json() == b.to_json()
    _same_steps(a.plan_steps + a.sample_plan, b.plan_steps + b.sample_plan)


_SPEC3 = """
[system]
dimension = 3
workspace = [[-4, 4], [-4, 4], [-4, 4]]
[parameters]
rho = 3
[agents]
1 = { neighbors = [2, 3], dynamics = "sat(x2 - x1, rho) + (x3 - x1) / (2 + norm(x3 - x1)) * 0.5" }
2 = { neighbors = [], dynamics = "0" }
3 = { neighbors = [1], dynamics = "-sat([x1[2] - x3[0], x3[1] * 0.25, dot(x1, x3) * 0.01], 1)" }
[bounds]
M = 10
L1 = 1
L2 = 2
vmax = 5
[design]
m = 2
lambda_low = "2/5"
lambda_high = "9/10"
cbar = "1/2"
"""


def test_three_dimensional_closed_loop_bit_for_bit(monkeypatch, tmp_path) -> None:
    """A 3-D spec with norm, dot, division, components and a vector literal, an exogenous
    agent and two controlled ones: |k| is summed over three components in order on both
    paths, so the peaks agree too."""
    from symabs.apps.closed_loop import execute_plan
    from symabs.engine.transys import AgentAbstraction
    from symabs.spec.parse import load_spec
    from symabs.theory.design import design

    p = tmp_path / "s3.toml"
    p.write_text(_SPEC3)
    D = design(load_spec(p))
    abs_ = {i: AgentAbstraction(D, i) for i in ("1", "3")}
    x0 = {"1": [0.3, -1.2, 0.8], "2": [2.0, 1.0, -1.5], "3": [-1.0, 0.4, 2.2]}
    cells = {i: D.grid.cell_of(np.array(v)).tolist() for i, v in x0.items()}
    plan = [{i: abs_[i].post([cells[a] for a in abs_[i].order]).successors[-1] for i in abs_}]
    a, b = _both_paths(
        monkeypatch,
        lambda: execute_plan(D, abs_, x0, plan, exogenous={"2": [0.5, -0.25, 0.125]}, steps=16),
    )
    _same_steps(a, b)
    assert all(np.isfinite(v) for v in a[0].max_v.values())


def test_closed_loop_outside_the_subset_stays_numpy(section6_design) -> None:
    """An expression outside the compiled subset (here ``abs``) has no tape: the closed loop
    runs on numpy even with the kernel loaded."""
    from symabs.apps.closed_loop import _program

    compiled_rk4.warm_up()
    ex = parse_expression("abs(x2 - x1)", 2, {}, {"1", "2"})
    assert _program([(ex, ["1", "2"], 0, [0, 1])], 2, 2) is None
    ok = parse_expression("sat(x2 - x1, 3)", 2, {}, {"1", "2"})
    assert _program([(ok, ["1", "2"], 0, [0, 1])], 2, 2) is not None


def test_closed_loop_edge_inputs_bit_for_bit(monkeypatch, section6_design) -> None:
    """A scalar exogenous velocity (broadcast, as ``out[r] = v`` does), a NaN exogenous
    velocity (NaN states and peaks; the peak's NaN bits are numpy's: np.maximum returns a NaN operand as it is) and an
    expression whose root is replaced between calls (another tape, not a stale one)."""
    from symabs.apps.closed_loop import closed_loop_step
    from symabs.engine.transys import AgentAbstraction

    D = section6_design
    abs_ = {"1": AgentAbstraction(D, "1")}
    post = abs_["1"].post([[41, 30], [30, 30]]).successors

    def step(x1, exo):
        return [
            closed_loop_step(
                D,
                abs_,
                {"1": x1, "2": [4.0, 4.0]},
                {"1": post[0]},
                exogenous={"2": exo},
                agents=["1", "2"],
            )
        ]

    for x1, exo in (
        ([9.0, 4.0], -1.0),
        ([9.0, 4.0], np.float64(2.5)),
        ([9.0, 4.0], [np.nan, -4.0]),
    ):
        a, b = _both_paths(monkeypatch, lambda x1=x1, exo=exo: step(x1, exo))
        _same_steps(a, b)
        bits = [np.array(list(r[0].max_v.values())).view(np.uint64) for r in (a, b)]
        assert np.array_equal(*bits)
    ex = abs_["1"].ref.dyn.exprs["1"]
    old = ex.root
    try:
        ex.root = parse_expression("sat(x1 - x2, rho)", 2, {"rho": Fraction(10)}, {"1", "2"}).root
        a, b = _both_paths(monkeypatch, lambda: step([9.0, 4.0], [-1.0, -4.0]))
        _same_steps(a, b)
    finally:
        ex.root = old
