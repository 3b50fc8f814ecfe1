"""The decided test of the tiered pattern integration (Definition 3.15 individual:ts,
(planning:condition); :meth:`symabs.engine.post_rule.PostRule.decided`): a pattern is kept
from a coarse tier when the one rule selects the same cells for every radius in
[r - eps - 2 T, r + eps], T a bound of the tight tier's margin (the window was
[r - 3 eps - 2 tol, r + eps] before round 10 of issue 27).  Issue 27 item 1 replaced its two exact counts
(:func:`symabs.model.cells.ball_totals` at both radii) by one compiled pass per pattern
(:func:`symabs.model.ball_cells.same_cells`).

The oracle is the former implementation, copied here with only the window's lower end
changed (:func:`_two_counts`): the
new test must return exactly what it returned, on every input it answered -- centres on
cell faces and corners, radii a few ulps from the distances to faces (where the float
decisions are ambiguous and rows are recounted exactly), negative, NaN and infinite margins
and offsets, in dimensions 1 to 3 with unequal cell widths.  Where it refused (a huge finite
margin built a local grid of the margin's size), the new test answers "not decided".
"""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from symabs.core.errors import ResourceRefusal
from symabs.engine.post_rule import PostRule
from symabs.model.cells import Grid, ball_totals
from symabs.rigorous.compiled import rk4 as compiled_rk4

TOL = 5e-7  # about offset_integrator.OffsetIntegrator.tight_margin: the T the tiers pass


@pytest.fixture(scope="module", autouse=True)
def _kernel() -> None:
    compiled_rk4.warm_up()  # then batches of >= 2048 patterns take the compiled pass


def _two_counts(rule: PostRule, delta: np.ndarray, eps: np.ndarray, tol: float) -> np.ndarray:
    """The oracle: PostRule.decided before issue 27 (two exact counts per pattern), with the
    window of round 10 (T = ``tol``): from the rule's radius at eps (rounded down) less 2 T,
    to r_i rounded up plus eps (both rounded outward).  Not independent of the window's
    formula: the exact-oracle tests below are."""
    r_up = float(rule.r_lower)
    r_up = r_up if Fraction(r_up) >= rule.r_lower else math.nextafter(r_up, math.inf)
    ok = np.isfinite(eps) & np.isfinite(delta).all(axis=1)
    e = np.where(ok, eps, 0.0)
    lo = np.nextafter(rule.radius(e) - 2 * tol - 4 * np.spacing(r_up), -np.inf)
    hi = np.nextafter(r_up + e, np.inf)
    ok &= lo > 0
    grid = rule.local_grid(delta, hi)  # covers both balls: lo <= hi
    return ok & (ball_totals(grid, delta, lo) == ball_totals(grid, delta, hi))


def _rule(hs: list[Fraction], r: Fraction) -> PostRule:
    n = len(hs)
    lo = tuple(-hj / 2 - 20 * hj for hj in hs)
    return PostRule(Grid(lo, tuple(-x for x in lo), (41,) * n), r)


def _face_distances(c: np.ndarray, hf: np.ndarray) -> np.ndarray:
    """Distances (floats) from c to the nearest faces of the own-cell lattice, per axis, and
    to the nearest corner: the radii at which the rule's set changes."""
    k = np.round(c / hf - 0.5)
    faces = np.concatenate([np.abs(c - (k + 0.5) * hf), np.abs(c - (k - 0.5) * hf)])
    return np.concatenate([faces, [float(np.hypot.reduce(faces[: len(c)]))]])


def _hard_rows(rng, hs, r: float, U: int) -> tuple[np.ndarray, np.ndarray]:
    """U patterns (delta, eps): centres random, on faces and on corners; margins zero,
    random, tied (to a few ulps) to a face distance at either radius, negative, NaN, inf."""
    n = len(hs)
    hf = np.array([float(x) for x in hs])
    c = rng.uniform(-1.5, 1.5, (U, n)) * hf
    snap = rng.random((U, n)) < 0.4
    c = np.where(snap, np.round(c / hf * 2) / 2 * hf, c)  # faces, centres, corners
    eps = rng.uniform(0, r / 4, U)
    for i in range(U):
        pick = rng.integers(0, 8)
        dist = rng.choice(_face_distances(c[i], hf))
        if pick == 0:
            eps[i] = 0.0
        elif pick == 1:  # r + eps at a face distance (the larger ball touches a face)
            eps[i] = dist - r
        elif pick == 2:  # r - eps - 2 T at a face distance (the smaller ball touches)
            eps[i] = r - 2 * TOL - dist
        elif pick == 3:
            eps[i] = -rng.uniform(0, 2 * r)  # negative margins (the containing rule at hi)
        eps[i] *= rng.choice([1.0, 1 + 2**-52, 1 - 2**-53, 1 + 2**-50])
    eps[rng.integers(0, U)] = np.nan
    eps[rng.integers(0, U)] = np.inf
    c[rng.integers(0, U), rng.integers(0, n)] = np.nan
    c[rng.integers(0, U), rng.integers(0, n)] = -np.inf
    return c, eps


@settings(max_examples=40, deadline=None)
@given(
    n=st.integers(1, 3),
    seed=st.integers(0, 2**32 - 1),
    h=st.sampled_from([Fraction(9, 14), Fraction(1, 3), Fraction(5, 11), Fraction(1, 4)]),
    r=st.sampled_from([Fraction(3, 7), Fraction(1, 8), Fraction(9, 10), Fraction(2)]),
)
def test_decided_is_the_two_counts(n, seed, h, r) -> None:
    """The compiled pass (batches of >= 2048 patterns) and the numpy path (small batches)
    against the former two counts, on the hard rows above tiled past the compiled
    threshold, split over two threads."""
    rng = np.random.default_rng(seed)
    hs = [h * int(k) for k in rng.choice([1, 2], n)]
    rule = _rule(hs, r)
    c, eps = _hard_rows(rng, hs, float(r), 96)
    want = _two_counts(rule, c, eps, TOL)
    import symabs.rigorous.compiled.cells as kernels

    ran: list = []
    real = kernels.same_cells

    def spy(*args):
        ran.append(args[-2:])
        return real(*args)

    tile = 48  # 4,608 rows: past the compiled pass's 2,048
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(kernels, "same_cells", spy)
        mp.setattr(compiled_rk4, "_cores", lambda: 2)
        got = rule.decided(np.tile(c, (tile, 1)), np.tile(eps, tile), TOL)
    assert ran and all(lo < hi for lo, hi in ran)  # compiled, in pieces
    assert np.array_equal(got, np.tile(want, tile))
    assert np.array_equal(rule.decided(c, eps, TOL), want)  # 96 rows: the numpy path


def test_section6_tiers_are_decided_as_before() -> None:
    """Agent 4 of Section 6 (the table's own tiers): 6,000 realizable patterns after the
    first and second coarse tier, decided as the two counts decide them."""
    from symabs.engine.offset_patterns import realizable
    from symabs.engine.transys import AgentAbstraction
    from symabs.rigorous.integrate import validated_rk4
    from symabs.spec.parse import load_spec
    from symabs.theory.design import design

    D = design(load_spec("examples/paper_section6.toml"))
    ab = AgentAbstraction(D, "4")
    oi = ab.integrator
    keys = np.random.default_rng(3).choice(math.prod(oi.spans), 12_000, replace=False)
    rel = oi.patterns_of(np.sort(keys))
    rel = rel[realizable(rel, D.grid.counts)][:6000]
    X0, err = oi.start(rel)
    for steps, m in ((2, 1), (4, 2)):
        got = validated_rk4(
            oi.field, X0, oi.dt, steps, oi.L_F, x0_err=err, tol=TOL, max_depth=0, subintervals=m
        )
        delta, eps = got.X[:, 0, :] - X0[:, 0, :], got.eps
        want = _two_counts(ab.rule, delta, eps, TOL)
        assert 0 < want.sum() < len(want)
        assert np.array_equal(ab.rule.decided(delta, eps, TOL), want)


def test_ambiguous_rows_are_decided_exactly(monkeypatch) -> None:
    """B(0, 1/8) on cells of width 1/4 centred on 0 touches four faces exactly: the float
    decisions cannot tell, so that row (only that row) is recounted exactly -- 5 cells at
    1/8 and at 0.15 (same), 1 cell at 0.1 (differ) -- and the others stay compiled."""
    import symabs.model.ball_cells as bc

    q = Fraction(1, 4)
    lo = (-q / 2 - 6 * q,) * 2
    grid = Grid(lo, tuple(-x for x in lo), (13, 13))
    c = np.full((5000, 2), 0.3)
    a, b = np.full(5000, 0.2), np.full(5000, 0.21)
    c[17], a[17], b[17] = 0.0, 0.125, 0.15
    c[18], a[18], b[18] = 0.0, 0.1, 0.125
    seen: list = []
    real = bc.ball_totals

    def spy(g, cc, rr):
        seen.append(np.array(cc))
        return real(g, cc, rr)

    monkeypatch.setattr(bc, "ball_totals", spy)
    got = bc.same_cells(grid, c, a, b)
    assert len(seen) == 2 and all(np.array_equal(s, c[17:19]) for s in seen)
    assert got[17] and not got[18]
    monkeypatch.setattr(bc, "ball_totals", real)
    want = ball_totals(grid, c[:40], a[:40]) == ball_totals(grid, c[:40], b[:40])
    assert np.array_equal(got[:40], want)


@pytest.mark.slow  # 14.7 s on this 2-core machine (issue 27 item 5: the not-slow suite)
def test_far_centres_and_huge_margins() -> None:
    """A centre 2^45 cells from the own cell (beyond the compiled pass's 2^40) is decided
    exactly, as the two counts decide it; a huge finite margin (1e10, 1e300) is not
    decided and not looked at, where the two counts refused (a local grid of 1e10 cells);
    a huge negative margin (r - eps - 2 T > 0, r + eps < 0: never produced by an integration)
    is refused by both."""
    rule = _rule([Fraction(1, 4), Fraction(1, 3)], Fraction(3, 7))
    rng = np.random.default_rng(0)
    c = rng.uniform(-1, 1, (4096, 2))
    eps = rng.uniform(0, 0.05, 4096)
    c[7] = [2.0**45 / 4 + 0.1, 0.2]
    assert np.array_equal(rule.decided(c, eps, TOL), _two_counts(rule, c, eps, TOL))
    huge = eps.copy()
    huge[[3, 9]] = 1e10, 1e300
    with pytest.raises(ResourceRefusal):
        _two_counts(rule, c, huge, TOL)
    got = rule.decided(c, huge, TOL)
    keep = np.ones(len(c), dtype=bool)
    keep[[3, 9]] = False
    assert not got[3] and not got[9]
    assert np.array_equal(got[keep], _two_counts(rule, c[keep], huge[keep], TOL))
    neg = eps.copy()
    neg[5] = -1e300
    for f in (rule.decided, lambda d, e, t: _two_counts(rule, d, e, t)):
        with pytest.raises(ResourceRefusal):
            f(c, neg, TOL)


def _exact_set(grid: Grid, centre, radius: Fraction) -> tuple[list, int]:
    """The oracle: Grid.cells_meeting_ball (exact rationals, its own loops)."""
    return grid.cells_meeting_ball(tuple(Fraction(x) for x in centre), radius)


def _within(rng, centre, radius: Fraction) -> tuple[Fraction, ...]:
    """A rational point within ``radius`` of ``centre`` (its L1 distance <= radius, so its
    Euclidean one is too), often on the sphere itself."""
    a = [Fraction(int(v)) for v in rng.integers(-1000, 1001, len(centre))]
    norm1 = sum(abs(x) for x in a) or Fraction(1)
    scale = radius * (
        Fraction(1) if rng.random() < 0.5 else Fraction(int(rng.integers(0, 1000)), 1000)
    )
    return tuple(Fraction(c) + scale * x / norm1 for c, x in zip(centre, a, strict=True))


def _window_case(rng, r: Fraction) -> tuple:
    """The property tests' setting: cells of width 9/14 around the own cell, the rule at r,
    64 random centres, margins in [1e-6, 1e-2] and tight bounds T in [1e-7, 1e-4]."""
    h = Fraction(9, 14)
    lo = (-h / 2 - 8 * h,) * 2
    grid = Grid(lo, tuple(-x for x in lo), (17, 17))
    c = rng.uniform(-1.0, 1.0, (64, 2))
    eps = 10.0 ** rng.uniform(-6, -2, 64)
    T = 10.0 ** rng.uniform(-7, -4, 64)
    return h, grid, PostRule(grid, r), c, eps, T


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), r=st.sampled_from([Fraction(3, 7), Fraction(9, 10)]))
def test_a_decided_set_is_the_exact_set_and_a_tight_pairs_set(seed, r) -> None:
    """The window's two claims (post_rule.PostRule.decided, docs/integration-margin.md "The
    decided window"), on exact rational oracles: for a decided pattern (c, eps) and T, (1)
    for any chi within eps of c, the rule's set at r - eps is the set of cells meeting
    B(chi, r) (Definition 3.15 individual:ts, planning:condition); (2) for any tight pair
    (c_t, eps_t) with eps_t <= T and chi within eps_t of c_t, the tight pair's set at
    r - eps_t is the same set.  Half the rows put r - eps - 2 T just above or below a face
    of the cell lattice, and their tight pair at the worst place: eps + T away from c,
    straight away from that face (its ball then reaches only r - eps - 2 T towards it)."""
    rng = np.random.default_rng(seed)
    h, grid, rule, c, eps, T = _window_case(rng, r)
    away = np.zeros((64, 2))
    for i in range(32):  # r - eps - 2 T just above (even i) or below (odd) a face distance
        k, side = int(rng.integers(0, 2)), float(rng.choice([-0.5, 0.5]))
        face = (math.floor(c[i, k] / float(h) + 0.5) + side) * float(h)
        e = float(r) - 2 * T[i] - abs(c[i, k] - face) + (2.0**-30 if i % 2 else -(2.0**-30))
        if 0 < e < 1e-2:
            eps[i], away[i, k] = e, math.copysign(1.0, c[i, k] - face)
    got = rule.decided(c, eps, T)
    assert got.any() and not got[1:32:2][away[1:32:2].any(axis=1)].any()
    for i in np.flatnonzero(got):
        want = _exact_set(grid, c[i], Fraction(float(rule.radius(eps[i : i + 1])[0])))
        if away[i].any():
            v = [Fraction(x) for x in away[i]]
            e, eps_t = Fraction(float(eps[i])), Fraction(float(T[i]))
            chi = tuple(Fraction(x) + e * y for x, y in zip(c[i], v, strict=True))
            c_t = tuple(x + eps_t * y for x, y in zip(chi, v, strict=True))
        else:
            chi = _within(rng, c[i], Fraction(float(eps[i])))
            eps_t = Fraction(float(T[i])) * Fraction(int(rng.integers(0, 101)), 100)
            c_t = _within(rng, chi, eps_t)
        assert _exact_set(grid, chi, r) == want  # (1)
        assert _exact_set(grid, c_t, r - eps_t) == want  # (2)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), r=st.sampled_from([Fraction(3, 7), Fraction(9, 10)]))
def test_a_decided_set_is_exact_with_chi_at_the_worst_place_beyond_r(seed, r) -> None:
    """Claim 1 at the window's high end (review rwin, M2): a lattice face at a distance d
    from c with r < d < r + eps, and chi = c + eps u towards it.  chi is within eps of c
    and the cell beyond the face meets B(chi, r) (Definition 3.15 individual:ts,
    planning:condition), while the rule's set at r - eps does not hold it: such a pattern
    is never decided.  Oracle: Grid.cells_meeting_ball (exact rationals).  The mutant
    ``hi = r + eps / 2`` passes the test above and fails this one."""
    rng = np.random.default_rng(seed)
    h, grid, rule, c, eps, T = _window_case(rng, r)
    toward = np.zeros((64, 2))
    for i in range(64):  # a face at distance d = r + (1 - s) eps, s in (0, 1/2)
        k, sign = int(rng.integers(0, 2)), float(rng.choice([-1.0, 1.0]))
        face = (int(rng.integers(-2, 3)) + Fraction(1, 2)) * h  # exact
        s = rng.uniform(0.01, 0.49)
        c[i, k] = float(face) - sign * (float(r) + (1 - s) * eps[i])
        d = abs(face - Fraction(c[i, k]))
        e = float((d - r) / Fraction(1 - s))
        if r < d < r + Fraction(e):
            eps[i], toward[i, k] = e, sign
    got = rule.decided(c, eps, T)
    assert toward.any(axis=1).sum() > 16 and not got[toward.any(axis=1)].any()
    for i in np.flatnonzero(got):
        want = _exact_set(grid, c[i], Fraction(float(rule.radius(eps[i : i + 1])[0])))
        chi = _within(rng, c[i], Fraction(float(eps[i])))
        assert _exact_set(grid, chi, r) == want


def test_claim_1_holds_for_T_zero_where_r_rounds_up() -> None:
    """Review rwin, L1: float(9/10) rounds up, the rule's radius rounds r_i down; with
    T = 0 and eps = 0 a face at distance fl(9/10)^- from c is outside the rule's ball but
    inside B(c, 9/10), so the pattern must not be decided (the window used to start at
    fl(r) - eps and said it was)."""
    r = Fraction(9, 10)
    r_down = math.nextafter(float(r), -math.inf)
    grid = Grid((Fraction(-17, 8),) * 2, (Fraction(17, 8),) * 2, (17, 17))
    rule = PostRule(grid, r)
    c = np.array([[0.375 - r_down, 0.0]])  # exact: the face x = 3/8 at distance r_down
    rho = Fraction(float(rule.radius(np.zeros(1))[0]))
    assert _exact_set(grid, c[0], rho) != _exact_set(grid, c[0], r)
    for T in (0.0, 2.0**-60, 1e-17, 5e-7):
        assert not rule.decided(c, np.zeros(1), T)[0]


@pytest.mark.parametrize("bad", ["1e-6", None, np.zeros(3), np.zeros((2, 1)), [1e-6, 2e-6]])
def test_tight_is_a_real_number_or_one_per_pattern(bad) -> None:
    """Review rwin, L2: a string, None or another shape is refused, never read as a bound
    or as "undecided"; NaN, inf and negative bounds are never decided."""
    rule = _rule([Fraction(1, 4), Fraction(1, 3)], Fraction(3, 7))
    c, eps = np.zeros((4, 2)) + 0.01, np.full(4, 1e-4)
    with pytest.raises(ValueError, match="tight must be a real number or one per pattern"):
        rule.decided(c, eps, bad)
    assert rule.decided(c, eps, np.full(4, 1e-6)).all()
    assert not rule.decided(c, eps, np.array([np.nan, np.inf, -1e-6, 1e300])).any()


def test_claim_2_holds_where_its_condition_does_on_a_rounding_dominated_field() -> None:
    """Claim 2 needs eps_t <= T, which a rounding-dominated field breaks (review rwin, M1):
    tests/specs/fp.toml with 1e13 inside the saturation and the workspace [-25, 25]^2,
    agent 1.  The tight tier cannot refine there (rounding dominates its steps) and its
    margin exceeds T by about 10^3.  Built in tiers and by the tight tier alone, the two
    tables are sound, the tight-only sets lie inside the tiered ones (a decided set is
    the exact one, claim 1), and they differ only on patterns whose tight margin exceeds
    T."""
    from symabs.engine.transys import AgentAbstraction
    from symabs.spec.parse import parse_spec
    from symabs.theory.design import design

    text = open("tests/specs/fp.toml").read().split("[scenario]")[0].replace("1e15", "1e13")
    text = text.replace("workspace = [[-10, 10], [-10, 10]]", "workspace = [[-25, 25], [-25, 25]]")
    D = design(parse_spec(text))
    tiered, tight = AgentAbstraction(D, "1"), AgentAbstraction(D, "1", tiers=())
    a, b = tiered.patterns(), tight.patterns()
    fin = np.flatnonzero(np.isfinite(a.eps) & np.isfinite(b.eps))
    rule = tiered.rule
    ra = rule.relative_cells(a.delta[fin], a.eps[fin]).cells_per_row()
    rb = rule.relative_cells(b.delta[fin], b.eps[fin]).cells_per_row()
    T = float(tiered.integrator.tight_margin(0.0)) * (1 + 2.0**-20)  # x0_err ~ 1e-14 here
    differ = []
    for j, (x, y) in enumerate(zip(ra, rb, strict=True)):
        sx, sy = {tuple(v) for v in x}, {tuple(v) for v in y}
        assert sy <= sx
        if sx != sy:
            differ.append(fin[j])
    assert differ and (b.eps[differ] > T).all()  # 4 patterns, eps_t about 1171 T
