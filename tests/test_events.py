"""Event location at a saturation kink (symabs.rigorous.events, ``validated_rk4(events=K)``):
the reference trajectories chi^[i] of Definition 3.4 (reference:trajectories) cross
``|x_l - x_k| = rho`` of Section 6's saturated dynamics (label ``example``) within a step.

Oracles written here, independent of the code under test:

* a closed form: ``x' = sat(a - x, r)`` in one dimension moves at speed r until
  ``|a - x| = r`` (time ``t* = (a - x0 - r) / r``), then ``a - x`` decays as ``e^{-(t - t*)}``;
  computed in mpmath at 40 digits;
* the exact dyadic graded sub-intervals and Hermite basis (Fractions), and the Gronwall
  factors by mpmath's exponential at 50 digits;
* the tight tier alone for the reduced agent-4 table (a decided coarse pattern has the
  tight tier's set: post_rule.decided).
"""

from __future__ import annotations

from fractions import Fraction

import mpmath
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from symabs.rigorous import events
from symabs.rigorous.hermite import graded_subdivision
from symabs.rigorous.integrate import expression_field, validated_rk4
from symabs.spec.expressions import parse_expression

DT = Fraction(1, 2)


L_F = 2  #: the Lipschitz constant of _field's F (its docstring)


def _field():
    """Agent 1: x1' = sat(x2 - x1, 1); agent 2 frozen (row 1).  Lipschitz constant L_F = 2
    in the norm max_a |x_a| (|sat(u) - sat(v)| <= |x2 - y2| + |x1 - y1|; the review found
    these tests passing L_F = 1, which held only because the frozen row is exact)."""
    ex = parse_expression("sat(x2 - x1, 1)", 1, {}, {"1", "2"})
    return expression_field([ex, None], [{"1": 0, "2": 1}, {}])


def _exact(x0: float, a: float, t: Fraction) -> float:
    """The closed form of x' = sat(a - x, 1) from x0 < a - 1 (written here)."""
    mpmath.mp.dps = 40
    x0m, am, tm = mpmath.mpf(x0), mpmath.mpf(a), mpmath.mpf(t.numerator) / t.denominator
    ts = am - x0m - 1  # the switching time (speed 1 until |a - x| = 1)
    if tm <= ts:
        return float(x0m + tm)
    return float(am - mpmath.exp(-(tm - ts)))


def _states(v0: np.ndarray) -> np.ndarray:
    """States (C, 2, 1) with x1 = 0 and the frozen agent at a = v0 (so a - x1 = v0)."""
    X0 = np.zeros((len(v0), 2, 1))
    X0[:, 1, 0] = v0
    return X0


@settings(max_examples=30, deadline=None)
@given(
    v0=st.lists(st.floats(1.0 + 1e-6, 1.0 + 0.999 * float(DT)), min_size=5, max_size=20),
    K=st.sampled_from([2, 4, 6, 9]),
    steps=st.sampled_from([1, 2]),
)
def test_events_keep_a_proven_bound_of_the_closed_form(v0, K, steps) -> None:
    """The switching time lies inside [0, dt]: with events on, the error bound covers the
    true error of the returned state (closed form), on both paths' code (numpy here)."""
    X0 = _states(np.array(v0))
    r = validated_rk4(_field(), X0, DT, steps, L_F, max_depth=0, events=K)
    for c, a in enumerate(v0):
        err = abs(float(r.X[c, 0, 0]) - _exact(0.0, a, DT))
        assert np.isfinite(r.eps[c]) and err <= r.eps[c], (a, err, r.eps[c])


def test_events_make_the_kink_bound_smaller() -> None:
    """On steps containing the switching time the pieces are taken (two accepted steps) and
    the bound shrinks by a large factor; the state stays within it."""
    v0 = np.linspace(1.02, 1.45, 40)
    X0 = _states(v0)
    plain = validated_rk4(_field(), X0, DT, 2, L_F, max_depth=0)
    ev = validated_rk4(_field(), X0, DT, 2, L_F, max_depth=0, events=6)
    assert (ev.steps == 3).mean() > 0.9 and (plain.steps == 2).all()
    assert np.median(ev.eps / plain.eps) < 0.3
    exact = np.array([_exact(0.0, a, DT) for a in v0])
    assert (np.abs(ev.X[:, 0, 0] - exact) <= ev.eps).all()


def test_no_kink_no_event() -> None:
    """Far from the kink (saturated or inside all along) nothing changes, bit for bit."""
    X0 = _states(np.array([5.0, 3.0, 0.3, -0.2]))
    plain = validated_rk4(_field(), X0, DT, 2, L_F, max_depth=0)
    ev = validated_rk4(_field(), X0, DT, 2, L_F, max_depth=0, events=6)
    assert np.array_equal(plain.X, ev.X) and np.array_equal(plain.eps, ev.eps)
    assert plain.trials == ev.trials


@pytest.mark.parametrize("wrong", ["first", "last", "shifted"])
def test_a_wrong_crossing_estimate_costs_accuracy_never_soundness(monkeypatch, wrong) -> None:
    """A deliberately wrong event node: the pieces' bound (event_pieces) still covers the
    true error at their end, and validated_rk4 stays sound (it takes the pieces only when
    their bound is smaller, so at worst it keeps the plain step)."""
    fld = _field()
    v0 = np.linspace(1.05, 1.45, 25)
    X0 = _states(v0)
    tb = events.tables(DT, 1, 0, 6, float(L_F))
    n = 1 << tb.K
    j = {"first": np.ones(len(v0), np.int64), "last": np.full(len(v0), n - 1)}.get(
        wrong, np.array([(int((a - 1) / float(DT) * n) + n // 3) % (n - 1) + 1 for a in v0])
    )
    Y2, _, E2, total = events.event_pieces(fld, tb, X0, fld.f(X0), j, np.zeros(len(v0), int), 0.0)
    exact = np.array([_exact(0.0, a, DT) for a in v0])
    assert np.isfinite(E2).all() and (np.abs(Y2[:, 0, 0] - exact) <= E2).all()
    assert (total <= E2).all()
    real = events.locate

    def bad(branches, tb, Y, S, Y1, S1, h):
        got = real(branches, tb, Y, S, Y1, S1, h)
        return np.where(got > 0, j[: len(got)], 0)

    monkeypatch.setattr(events, "locate", bad)
    r = validated_rk4(fld, X0, DT, 1, L_F, max_depth=0, events=6)
    assert (np.abs(r.X[:, 0, 0] - exact) <= r.eps).all()


@pytest.mark.parametrize("g", [1, 2, 3, 5])
def test_graded_subdivisions_are_exact(g) -> None:
    """Widths 2^-1, ..., 2^-g, 2^-g toward the node (the far ones merged when keep is
    smaller), summing to 1; the Hermite basis at the midpoints exact (Fractions here)."""
    for keep in range(1, g + 2):
        for toward_end in (True, False):
            theta, wf = graded_subdivision(g, toward_end, keep)
            ws = [Fraction(1, 2 ** (k + 1)) for k in range(g)] + [Fraction(1, 2**g)]
            ws = [sum(ws[: g + 1 - keep])] * (keep < g + 1) + ws[g + 1 - keep :]
            if not toward_end:
                ws = ws[::-1]
            assert [Fraction(w) for w in wf] == ws and sum(ws) == 1
            assert wf[-1 if toward_end else 0] == 2.0**-g
            lo = Fraction(0)
            for k, w in enumerate(ws):
                t = lo + w / 2
                lo += w
                want = (t * t * (3 - 2 * t), t * (1 - t) ** 2, -t * t * (1 - t))
                assert [Fraction(float(theta[q, k, 0, 0, 0])) for q in range(3)] == list(want)


@pytest.mark.parametrize("K", [1, 2, 5, 6, 9])
def test_tables_grade_the_pieces(K) -> None:
    """The first piece is graded toward its end (grade(K) levels, KEEP kept apart), the
    second, which starts after the located crossing, toward its start one level less
    (KEEP_AFTER kept apart; at least one level): the widths of graded_subdivision."""
    tb = events.tables(Fraction(3, 14), 2, 0, K, 2.0)
    g = events.grade(K)
    want_a = graded_subdivision(g, True, events.KEEP)
    want_b = graded_subdivision(max(1, g - 1), False, events.KEEP_AFTER)
    for got, want in ((tb.sub_a, want_a), (tb.sub_b, want_b)):
        assert np.array_equal(got[0], want[0]) and np.array_equal(got[1], want[1])
        assert sum(Fraction(w) for w in got[1]) == 1
    if K == 6:  # the engine's tiers: 3 and 2 sub-intervals, [0, 1/4], [1/4, 1] second
        assert len(tb.sub_a[1]) == 3 and tb.sub_b[1].tolist() == [0.25, 0.75]


@pytest.mark.parametrize("dt,steps,K", [(Fraction(3, 14), 2, 6), (Fraction(1, 3), 4, 3)])
def test_tables_enclose_lengths_and_bound_the_gronwall_factor(dt, steps, K) -> None:
    tb = events.tables(dt, steps, 2, K, 2.0)
    n = 1 << K
    mpmath.mp.dps = 50
    for u in range(1, n):
        x = dt / steps * Fraction(u, n)
        assert Fraction(tb.hlo[u]) <= x <= Fraction(tb.hhi[u])
        assert tb.hhi[u] == tb.hlo[u] or np.nextafter(tb.hlo[u], 1.0) == tb.hhi[u]
        for d in range(3):
            e = mpmath.exp(2 * mpmath.mpf(x.numerator) / (x.denominator * 2**d))
            assert mpmath.mpf(tb.eL[d, u]) >= e


def test_events_argument_checks() -> None:
    X0 = _states(np.array([1.2]))
    with pytest.raises(ValueError, match="events"):
        validated_rk4(_field(), X0, DT, 2, L_F, events=17)
    for bad in (2.5, True, "3", events.MAX_EVENTS + 1):  # never coerced (the review: 2.5 ran as 2)
        with pytest.raises(ValueError, match="events"):
            validated_rk4(_field(), X0, DT, 2, L_F, events=bad)
    with pytest.raises(ValueError, match="events"):
        validated_rk4(_field(), X0, DT, 2, L_F, events=-1)


#: the reduced Section 6 with rho = 2 (tests/test_agent4_reduced_table.py's workspace [-3, 3]^2):
#: with rho = 10 no two members are farther apart than 6 sqrt 2 < rho, so no sat ever
#: switches and events never fire (the review of the event location); rho = 2 makes them
#: fire.  Counts of the tight tier alone (the oracle), measured once.
REDUCED_RHO2 = (60_276_984, 1_338_976, 0)


def _reduced_rho2():
    from symabs.spec.parse import parse_spec
    from symabs.theory.design import design

    text = open("examples/paper_section6.toml").read().split("[scenario]")[0]
    text = text.replace("workspace = [[-10, 10], [-10, 10]]", "workspace = [[-3, 3], [-3, 3]]")
    assert "rho = 10" in text
    return design(parse_spec(text.replace("rho = 10", "rho = 2")))


@pytest.mark.slow  # three reduced agent-4 tables (one the tight tier alone): 10-30 s
def test_reduced_agent4_table_is_the_same_with_and_without_events() -> None:
    """Agent 4 of Section 6 on [-3, 3]^2 with rho = 2, where the trajectories cross the kink:
    the tiers with events (offset_integrator.COARSE) do locate events (their first tier
    makes more trial steps than the same tier without them and keeps more patterns), and
    they, the tiers before events and the tight tier alone (the oracle) give the same
    counts and the same successor sets."""
    from symabs.engine.offset_integrator import COARSE
    from symabs.engine.transys import AgentAbstraction

    assert any(len(t) > 3 and t[3] > 0 for t in COARSE)
    D = _reduced_rho2()
    old = ((2, 1, 0), (4, 2, 0), (8, 2, 0), (16, 2, 3))
    tabs = [AgentAbstraction(D, "4", tiers=t) for t in (None, old, ())]
    built = [ab.table() for ab in tabs]
    counts = [(t.transitions, t.dropped, t.blocking) for t in built]
    assert counts == [REDUCED_RHO2] * 3
    first_new, first_old = tabs[0].patterns().tiers[0], tabs[1].patterns().tiers[0]
    assert first_new.patterns == first_old.patterns
    assert first_new.trials > first_old.trials and first_new.kept > first_old.kept
    rng = np.random.default_rng(11)
    cfg = np.stack([rng.integers(0, c, size=(4000, 3)) for c in D.grid.counts], axis=-1)
    succ = [ab.patterns().successors(cfg)[0] for ab in tabs]
    for k in range(len(cfg)):
        want = {tuple(x) for x in succ[2][k]}
        assert {tuple(x) for x in succ[0][k]} == want == {tuple(x) for x in succ[1][k]}


#: Section 6 (rho = 10) on [-5, 5]^2: 22 x 22 cells of the full table's h = 5/11, offsets
#: up to 21 cells, so |x3 - x4| reaches 13.5 > rho and trajectories cross the kink (the
#: review of round 6, review/kink_reduced_table.py on branch rspeed).  Counts of the tight
#: tier alone (the oracle), measured once.
REDUCED_KINK = (853_628_020, 3_532_660, 0)


@pytest.mark.slow  # two reduced agent-4 tables of 1.9 M patterns (one the tight tier alone)
def test_kink_reaching_agent4_table_is_the_tight_tiers() -> None:
    """Agent 4 of Section 6 itself (rho = 10) on a workspace where its patterns reach the
    kink: the tiers (with events, which fire: the first tier makes more trial steps than
    its two plain ones per pattern) give the counts of the tight tier alone."""
    from symabs.engine.transys import AgentAbstraction
    from symabs.spec.parse import parse_spec
    from symabs.theory.design import design

    text = open("examples/paper_section6.toml").read().split("[scenario]")[0]
    D = design(parse_spec(text.replace("[[-10, 10], [-10, 10]]", "[[-5, 5], [-5, 5]]")))
    assert D.grid.counts == (22, 22)
    tiered, tight = AgentAbstraction(D, "4"), AgentAbstraction(D, "4", tiers=())
    for ab in (tiered, tight):
        t = ab.table()
        assert (t.transitions, t.dropped, t.blocking) == REDUCED_KINK
    first = tiered.patterns().tiers[0]
    assert first.events > 0 and first.trials > first.steps * first.patterns


def test_branch_function_reads_every_non_smooth_operation() -> None:
    """sat (|v| < r), abs (>= 0), min and max (the first operand taken) at float states; a
    field without them has none (the numpy path's branch test; nothing proven rests on it)."""
    ids = {"1", "2"}
    texts = [
        "sat(x2 - x1, 1) + abs(x1[0])*[1, 0]",
        "min(x1[0], x2[0])*[0, 1] + max(x1[0], x2[0])*[1, 1]",
    ]
    exs = [parse_expression(t, 2, {}, ids) for t in texts]
    F = expression_field(exs, [{"1": 0, "2": 1}] * 2)
    X = np.array([[[0.0, 0.0], [0.5, 0.0]], [[-1.0, 0.0], [3.0, 0.0]]])
    got = F.branches(X)
    # postorder: sat, abs (agent 1); min, max (agent 2)
    assert got.tolist() == [[True, True, True, False], [False, False, True, False]]
    assert expression_field([None, None], [{}, {}]).branches is None
