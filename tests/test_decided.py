"""The decided test of the tiered pattern integration (Definition 3.15 individual:ts,
(planning:condition); :meth:`symabs.engine.post_rule.PostRule.decided`): a pattern is kept
from a coarse tier when the one rule selects the same cells for every radius in
[r - 3 eps - 2 tol, r + eps].  Issue 27 item 1 replaced its two exact counts
(:func:`symabs.model.cells.ball_totals` at both radii) by one compiled pass per pattern
(:func:`symabs.model.ball_cells.same_cells`).

The oracle is the former implementation, copied here unchanged (:func:`_two_counts`): the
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

TOL = 5e-7  # offset_integrator.TIGHT_TOL, the tol the tiers pass


@pytest.fixture(scope="module", autouse=True)
def _kernel() -> None:
    compiled_rk4.warm_up()  # then batches of >= 2048 patterns take the compiled pass


def _two_counts(rule: PostRule, delta: np.ndarray, eps: np.ndarray, tol: float) -> np.ndarray:
    """The oracle: PostRule.decided before issue 27 (two exact counts per pattern)."""
    r = float(rule.r_lower)
    ok = np.isfinite(eps) & np.isfinite(delta).all(axis=1)
    e = np.where(ok, eps, 0.0)
    lo = np.nextafter(r - 3 * e - 2 * tol, -np.inf)
    hi = np.nextafter(r + e, np.inf)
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
        elif pick == 2:  # r - 3 eps - 2 tol at a face distance (the smaller ball touches)
            eps[i] = (r - 2 * TOL - dist) / 3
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


def test_far_centres_and_huge_margins() -> None:
    """A centre 2^45 cells from the own cell (beyond the compiled pass's 2^40) is decided
    exactly, as the two counts decide it; a huge finite margin (1e10, 1e300) is not
    decided and not looked at, where the two counts refused (a local grid of 1e10 cells);
    a huge negative margin (r - 3 eps > 0, r + eps < 0: never produced by an integration)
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
