"""The cascade tier (symabs.rigorous.cascade; issue 27 item 1, round 11): agent 4 of Section 6
(members 4, 3, 2; Case (i) of Definition 3.4, ``reference:trajectories``) with agent 3's
trajectory computed once per offset of agent 2 from agent 3.

Checks, each against something computed another way:

* the split of the members, decided from the expressions (agent 4: lead (4), shared (3, 2);
  agents 1 and 3: nothing shared);
* an independent oracle written here: the exact initial states (Fractions), the true
  trajectory by an mpmath RK4 of 2,000 steps at 30 digits (within 1e-7 of 1,000 steps,
  twice that difference allowed for), on patterns whose trajectories cross the saturation
  kinks (rho = 2, and one of Section 6's): the cascade's eps, with and without event
  location, encloses the true distance;
* a linear cascade against its closed form (the shared curve's defect a large part of eps);
* a hypothesis property: the cascade's enclosure and the tight tier's (both proven) meet;
* no bound is never a number: a NaN in the shared or the lead member gives eps = inf;
* the counts: the reduced tables of agent 4 (tests/test_agent4_reduced_table.py, and
  tests/test_events.py's rho = 2 one, where the kinks are crossed) with the cascade tier
  first (before today's tiers, or with events in place of today's first tier) have
  today's counts.
"""

from __future__ import annotations

import math
from fractions import Fraction

import mpmath
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from symabs.engine.offset_integrator import COARSE, TIGHT_SUBINTERVALS, TIGHT_TOL
from symabs.engine.transys import AgentAbstraction
from symabs.rigorous.cascade import cascade_of, cascade_rk4, shared_members
from symabs.rigorous.integrate import validated_rk4
from symabs.spec.expressions import parse_expression
from symabs.spec.parse import load_spec, parse_spec
from symabs.theory.design import design

SECTION6 = "examples/paper_section6.toml"


def _design(rho: int = 10, workspace: str | None = None):
    text = open(SECTION6).read().split("[scenario]")[0]
    if workspace:
        text = text.replace("[[-10, 10], [-10, 10]]", workspace)
    return design(parse_spec(text.replace("rho = 10", f"rho = {rho}")))


@pytest.fixture(scope="module")
def sec6():
    D = design(load_spec(SECTION6))
    return D, AgentAbstraction(D, "4").integrator


@pytest.fixture(scope="module")
def sec6_rule():
    """Agent 4's Post rule (its ``decided``: the test the integrator's tiers use)."""
    return AgentAbstraction(design(load_spec(SECTION6)), "4").rule


@pytest.fixture(scope="module")
def rho2():
    D = _design(2)
    return D, AgentAbstraction(D, "4").integrator


def test_the_split_is_decided_from_the_expressions(sec6) -> None:
    D, oi = sec6
    cas = oi.cascade
    assert oi.ref.order == ("4", "3", "2")
    assert (cas.lead, cas.shared, cas.anchor) == ((0,), (1, 2), 1)
    for agent in ("1", "3"):  # members (1, 2) and (3, 2): the other member does not move
        assert AgentAbstraction(D, agent).integrator.cascade is None
    ids = {"1", "2", "3"}
    e = [parse_expression(t, 1, {}, ids) for t in ("x2 - x1", "x3 - x2", "x1 - x3")]
    ring = [{"1": 0, "2": 1}, {"2": 1, "3": 2}, {"3": 2, "1": 0}]
    assert shared_members(e, ring) == ()  # 3 reads 1: every member reaches member 0
    assert cascade_of(e, ring) is None
    chain = [{"1": 0, "2": 1}, {"2": 1, "3": 2}, {}]
    fixed = [e[0], parse_expression("x3 - 2 * x2", 1, {}, ids), None]  # not invariant
    assert not fixed[1].translation_invariant and shared_members(fixed, chain) == (1, 2)
    assert cascade_of(fixed, chain) is None


# --------------------------------------------------------------------- the oracle
def _sat(v: list, r: mpmath.mpf) -> list:
    nv = mpmath.sqrt(v[0] ** 2 + v[1] ** 2)
    return v if nv < r else [x * r / nv for x in v]


def _true_endpoint(x0: list, rho: int, dt: Fraction, steps: int) -> list:
    """Agent 4's chi(dt) of the chain x2' = 0, x3' = sat(x2 - x3), x4' = sat(x3 - x4) from
    the exact x0 = [x4, x3, x2], by a plain mpmath RK4 (written here, not the package's)."""
    r, h = mpmath.mpf(rho), mpmath.mpf(dt.numerator) / dt.denominator / steps

    def f(x: list) -> list:
        d34 = [x[1][c] - x[0][c] for c in range(2)]
        d23 = [x[2][c] - x[1][c] for c in range(2)]
        return [_sat(d34, r), _sat(d23, r), [mpmath.mpf(0)] * 2]

    def add(x: list, k: list, s: mpmath.mpf) -> list:
        return [[x[a][c] + s * k[a][c] for c in range(2)] for a in range(3)]

    x = x0
    for _ in range(steps):
        k1 = f(x)
        k2 = f(add(x, k1, h / 2))
        k3 = f(add(x, k2, h / 2))
        k4 = f(add(x, k3, h))
        x = [
            [
                x[a][c] + h / 6 * (k1[a][c] + 2 * k2[a][c] + 2 * k3[a][c] + k4[a][c])
                for c in range(2)
            ]
            for a in range(3)
        ]
    return x[0]


PATTERNS = [
    [[0, 0], [-24, -2], [-8, 12]],  # |x3 - x4| crosses rho = 10 within dt (events fire)
    [[0, 0], [3, -2], [40, 1]],
    [[0, 0], [-4, 1], [-4, 7]],  # agent 3 starts 6 cells from agent 2
    [[0, 0], [5, 0], [9, 0]],  # along an axis
    [[0, 0], [1, 1], [-2, 3]],
]


@pytest.mark.slow  # the mpmath oracle: 3,000 RK4 steps at 30 digits per pattern, 3-8 s
@pytest.mark.parametrize("rho", [2, 10])
def test_the_margin_encloses_the_true_endpoint(rho: int) -> None:
    D = _design(rho) if rho != 10 else design(load_spec(SECTION6))
    oi = AgentAbstraction(D, "4").integrator
    rel = np.array(PATTERNS)
    with mpmath.workdps(30):
        true, slack = [], []
        for pat in PATTERNS:
            x0 = [[mpmath.mpf(v * hh.numerator) / hh.denominator for v, hh in
                   zip(row, D.grid.h, strict=True)] for row in pat]  # fmt: skip
            fine_end = _true_endpoint(x0, rho, Fraction(D.dt), 2000)
            coarse_end = _true_endpoint(x0, rho, Fraction(D.dt), 1000)
            oracle_err = max(abs(a - b) for a, b in zip(fine_end, coarse_end, strict=True))
            assert oracle_err < 1e-7  # second order where a kink is crossed
            true.append(fine_end)
            slack.append(2 * oracle_err)
        for fine, events in ((16, 0), (64, 0), (64, 6), (16, 4)):
            r = cascade_rk4(oi.cascade, rel, D.grid.h, D.dt, 2, oi.L_F, fine=fine, events=events)
            for p, pat in enumerate(PATTERNS):
                dist = mpmath.sqrt(sum((mpmath.mpf(r.X[p, 0, c]) - true[p][c]) ** 2
                                       for c in range(2)))  # fmt: skip
                assert np.isfinite(r.eps[p]) and dist + slack[p] <= r.eps[p], (pat, fine, events)
    d34 = [np.hypot(*(np.array(p[1]) - p[0]) * float(D.grid.h[0])) for p in PATTERNS]
    assert max(d34) > rho  # some trajectory starts beyond agent 4's kink


# --------------------------------------------------------------------- the property
_offset = st.lists(st.integers(-20, 20), min_size=2, max_size=2)


@settings(max_examples=40, deadline=None)
@given(
    st.lists(st.tuples(_offset, _offset), min_size=1, max_size=6),
    st.sampled_from([8, 32]),
    st.sampled_from([0, 3, 6]),
)
def test_the_cascade_and_the_tight_tier_enclose_the_same_point(pats, fine, events) -> None:
    """Both margins are proven, so the two balls must meet (on Section 6 with rho = 2,
    where the kinks are crossed)."""
    D = _design(2)
    oi = AgentAbstraction(D, "4").integrator
    rel = np.array([[[0, 0], a, b] for a, b in pats], dtype=np.int64)
    r = cascade_rk4(oi.cascade, rel, D.grid.h, D.dt, 2, oi.L_F, fine=fine, events=events)
    X0, e0 = oi.start(rel)
    t = validated_rk4(
        oi.field, X0, oi.dt, 16, oi.L_F, x0_err=e0, tol=TIGHT_TOL, max_depth=20,
        subintervals=TIGHT_SUBINTERVALS,
    )  # fmt: skip
    gap = np.linalg.norm(r.X[:, 0] - t.X[:, 0], axis=1)
    assert np.all(np.isfinite(r.eps)) and np.all(r.eps > 0)
    assert np.all(gap <= r.eps + t.eps)


def test_a_nan_gives_no_bound() -> None:
    ids = {"1", "2", "3"}
    reads = [{"1": 0, "2": 1}, {"2": 1, "3": 2}, {}]
    for lead, shared in (("x2 - x1", "(x3 - x2) / (x3[0] - x3[0])"),
                         ("(x2 - x1) / (x1[0] - x1[0])", "x3 - x2")):  # fmt: skip
        exprs = [parse_expression(lead, 2, {}, ids), parse_expression(shared, 2, {}, ids), None]
        cas = cascade_of(exprs, reads)
        assert cas is not None and cas.shared == (1, 2)
        rel = np.array([[[0, 0], [1, 2], [3, 1]], [[0, 0], [0, 0], [0, 0]]])
        h = (Fraction(1, 4), Fraction(1, 4))
        r = cascade_rk4(cas, rel, h, Fraction(1, 5), 2, 2, fine=8)
        assert np.all(np.isinf(r.eps)), (lead, shared, r.eps)


def test_refused_arguments(sec6) -> None:
    D, oi = sec6
    rel = np.array([PATTERNS[0]])
    for fine in (0, 2, 6):  # not a positive multiple of 2 steps
        with pytest.raises(ValueError, match="fine"):
            cascade_rk4(oi.cascade, rel, D.grid.h, D.dt, 2, oi.L_F, fine=fine)
    with pytest.raises(ValueError, match="cascade tier"):
        oi.integrate(rel, tiers=((2, 1, 2, 6, 64),))  # halvings
    with pytest.raises(ValueError, match="events"):
        cascade_rk4(oi.cascade, rel, D.grid.h, D.dt, 2, oi.L_F, events=11)
    one = AgentAbstraction(D, "1").integrator  # nothing shared: the joint tier of 2 steps
    r1 = [[[0, 0], [3, -2]]]
    assert np.array_equal(one.integrate(r1, tiers=((2, 1, 0, 0, 64),))[1],
                          one.integrate(r1, tiers=((2, 1, 0),))[1])  # fmt: skip


def test_the_cascade_tier_keeps_patterns_the_joint_one_does(sec6, sec6_rule) -> None:
    """On 3,000 random patterns of Section 6, pattern by pattern (the integrator's own decided
    test on each tier's ball): the cascade tier keeps every pattern the joint (2, 1, 0) tier
    keeps there, and more (agent 3's two coarse steps' defect is no longer in its margin);
    the profiles count the same, the cascade's with its fifth entry.  Not every pattern: on
    the 100,000 representatives of benchmarks/tiers.py one, [[0, 0], [-12, -8], [-16, -9]],
    is kept by the joint tier only (eps 4.39e-5 there, the cascade's 4.59e-5), a fixed case."""
    D, oi = sec6
    rng = np.random.default_rng(5)
    rel = np.zeros((3001, 3, 2), dtype=np.int64)
    rel[:-1, 1:] = rng.integers(-25, 26, size=(3000, 2, 2))
    rel[-1] = [[0, 0], [-12, -8], [-16, -9]]
    X0, e0 = oi.start(rel)
    tm = oi.tight_margin(e0)
    c = cascade_rk4(oi.cascade, rel, D.grid.h, D.dt, 2, oi.L_F, fine=32, tol=TIGHT_TOL)
    j = validated_rk4(oi.field, X0, oi.dt, 2, oi.L_F, x0_err=e0, tol=TIGHT_TOL, max_depth=0)
    kc = sec6_rule.decided(c.X[:, 0] - X0[:, 0], c.eps, tm)
    kj = sec6_rule.decided(j.X[:, 0] - X0[:, 0], j.eps, tm)
    assert np.all(kc[:-1] | ~kj[:-1]) and kc[:-1].sum() > kj[:-1].sum() > 0
    assert kj[-1] and not kc[-1] and c.eps[-1] > j.eps[-1]  # the joint tier's only one
    casc, joint = [], []
    for tiers, out in ((((2, 1, 0, 0, 32),), casc), (((2, 1, 0),), joint)):
        prof: list = []
        oi.integrate(rel[:-1], tiers=(*tiers, (2, 1, 0)), profile=prof)
        out.append(prof[0])
    assert casc[0].tier == (2, 1, 0, 0, 32) and joint[0].tier == (2, 1, 0, 0)
    assert (casc[0].kept, joint[0].kept) == (kc[:-1].sum(), kj[:-1].sum())


@pytest.mark.slow  # four reduced agent-4 tables, numpy cascade tier: 30-60 s
def test_reduced_tables_keep_their_counts_with_the_cascade_tier_first() -> None:
    import test_agent4_reduced_table as plain
    import test_events as kink

    cases = ((_design(10, "[[-3, 3], [-3, 3]]"), plain.REDUCED),
             (kink._reduced_rho2(), kink.REDUCED_RHO2))  # fmt: skip
    for D, want in cases:
        for tiers in (((2, 1, 0, 0, 64), *COARSE), ((2, 1, 0, 6, 64), *COARSE[1:])):
            ab = AgentAbstraction(D, "4", tiers=tiers)
            t = ab.table()
            assert (t.transitions, t.dropped, t.blocking) == want, tiers
            first = ab.patterns().tiers[0]
            assert first.fine == 64 and first.kept > 0


def test_a_linear_cascade_against_its_closed_form() -> None:
    """x1' = x2 - x1 (lead), x2' = x3 - x2 (shared), x3 frozen, dt = 1: with u = x2(0) - x3,
    x1(t) = x3 + e^{-t} (x1(0) - x3 + u t) (the closed form, in mpmath); coarse steps (2 lead
    steps, 4 and 8 shared ones), so the shared curve's defect J is a large part of eps."""
    ids = {"1", "2", "3"}
    exprs = [parse_expression(t, 1, {}, ids) for t in ("x2 - x1", "x3 - x2")] + [None]
    cas = cascade_of(exprs, [{"1": 0, "2": 1}, {"2": 1, "3": 2}, {}])
    h = (Fraction(1, 3),)
    rel = np.array([[[0], [3], [-5]], [[0], [-7], [2]], [[0], [1], [1]]])
    eps = []
    for fine in (4, 8):
        r = cascade_rk4(cas, rel, h, Fraction(1), 2, 1, fine=fine)
        eps.append(r.eps)
        with mpmath.workdps(30):
            for p, (x1, x2, x3) in enumerate(rel[:, :, 0].tolist()):
                x1, x2, x3 = (mpmath.mpf(v) / 3 for v in (x1, x2, x3))
                true = x3 + mpmath.exp(-1) * (x1 - x3 + (x2 - x3))
                err = abs(mpmath.mpf(r.X[p, 0, 0]) - true)
                assert err <= r.eps[p] < 0.2, (p, fine, float(err), r.eps[p])
                assert err > 0 or x2 == x3  # the RK4 value is not the exact one
    moving = rel[:, 1, 0] != rel[:, 2, 0]
    assert np.all(eps[1][moving] < eps[0][moving])  # J shrinks with the shared steps


def test_the_margin_starts_from_the_shared_defect(sec6) -> None:
    """The decoupled Gronwall start E_0 = x0_err + J (docs/integration-margin.md, "Round
    11"): every margin is at least the shared curve's defect bound J of its offset, which is
    positive and shrinks with the fine steps (the oracles above cannot see J: there the
    lead's own defect dominates the margin)."""
    from symabs.rigorous.cascade import shared_part

    D, oi = sec6
    rel = np.array(PATTERNS)
    own = rel[:, 1:] - rel[:, [1]]
    Js = []
    for fine in (8, 32):
        r = cascade_rk4(oi.cascade, rel, D.grid.h, D.dt, 2, oi.L_F, fine=fine)
        J = shared_part(oi.cascade, own, D.grid.h, D.dt, fine).J
        assert np.all(J > 0) and np.all(r.eps >= J)
        Js.append(J)
    moving = np.any(own[:, 1] != 0, axis=1)
    assert np.all(Js[1][moving] < Js[0][moving])


def test_the_margin_bounds_the_shared_rows_too() -> None:
    """eps bounds the whole state at dt (the joint comparison function), the shared rows
    included: a frozen lead (its own defect 0) beside a coarse shared curve (4 and 8 fine
    steps of x2' = x3 - x2 over dt = 1), against the closed form x2(1) = x3 + e^{-1}
    (x2(0) - x3); the shared curve's error is then all of it, so this fails without J."""
    ids = {"1", "2", "3"}
    exprs = [None, parse_expression("x3 - x2", 1, {}, ids), None]
    cas = cascade_of(exprs, [{}, {"2": 1, "3": 2}, {}])
    assert cas is not None and cas.shared == (1, 2)
    h = (Fraction(1, 3),)
    rel = np.array([[[0], [3], [-5]], [[0], [-7], [2]], [[0], [30], [-30]]])
    for fine in (4, 8):
        r = cascade_rk4(cas, rel, h, Fraction(1), 2, 1, fine=fine)
        with mpmath.workdps(30):
            for p, (_, x2, x3) in enumerate(rel[:, :, 0].tolist()):
                x2, x3 = mpmath.mpf(x2) / 3, mpmath.mpf(x3) / 3
                err = abs(mpmath.mpf(r.X[p, 1, 0]) - (x3 + mpmath.exp(-1) * (x2 - x3)))
                ulp = abs(np.spacing(r.X[p, 1, 0]))  # the float sum c + Y_S(dt)
                assert 0 < err <= r.eps[p] + ulp, (p, fine, float(err), r.eps[p])


def _hermite_exact(Y0, S0, Y1, S1, h: Fraction, t: Fraction) -> tuple:
    """The cubic Hermite piece with Y(0) = Y0, Y(h) = Y1, slopes S0, S1 (exact Fractions),
    and its first two derivatives at t h (0 <= t <= 1): written here, not the package's."""
    D = Y1 - Y0
    y = Y0 + t * t * (3 - 2 * t) * D + h * (t * (1 - t) ** 2 * S0 - t * t * (1 - t) * S1)
    v = 6 * t * (1 - t) * D / h + (1 - t) * (1 - 3 * t) * S0 + t * (3 * t - 2) * S1
    a = (6 - 12 * t) * D / h**2 + ((6 * t - 4) * S0 + (6 * t - 2) * S1) / h
    return y, v, a


@pytest.mark.parametrize("j", [1, 21, 40, 63])
def test_the_shared_enclosures_contain_the_shared_curve(sec6, j: int) -> None:
    """Over each sub-interval of a lead step and of both event pieces (split at j / 64), the
    boxes :func:`symabs.rigorous.cascade_lead._shared_enclosures` gives contain ``c + Y_S``,
    ``Y_S'`` and ``Y_S''`` at the ends, the midpoint and two inner times, the exact Hermite
    pieces of the float nodes computed here in Fractions; the midpoint enclosures contain
    the values at the midpoint."""
    from symabs.rigorous.cascade import shared_part
    from symabs.rigorous.cascade_lead import _shared_enclosures
    from symabs.rigorous.events import tables
    from symabs.rigorous.hermite import uniform_subdivision

    D, oi = sec6
    fine, steps = 16, 2
    rel = np.array(PATTERNS)
    own = rel[:, 1:] - rel[:, [1]]
    part = shared_part(oi.cascade, own, D.grid.h, D.dt, fine)
    c = oi.start(rel)[0][:, [1]]
    inv = np.arange(len(rel))
    q, hf = fine // steps, Fraction(D.dt) / fine
    tb = tables(Fraction(D.dt), steps, 0, 6, 1.0)
    split = Fraction(q * j, 64)
    pieces = [(Fraction(q), Fraction(q), uniform_subdivision(1)),
              (Fraction(0), split, tb.sub_a), (split, q - split, tb.sub_b)]  # fmt: skip
    for t0, tH, sub in pieces:
        mids, boxes = _shared_enclosures(part, inv, c, (t0, tH, sub))
        start = Fraction(0)
        for m, wf in enumerate(sub[1].tolist()):
            a, b = t0 + start * tH, t0 + (start + Fraction(wf)) * tH
            start += Fraction(wf)
            times = [a, a + (b - a) / 3, (a + b) / 2, b - (b - a) / 5, b]
            for t in times:
                i = max(min(int(t), math.ceil(b) - 1), int(a))  # the fine piece of t in [a, b]
                for p in range(len(rel)):
                    for r in range(2):
                        for x in range(2):
                            args = [Fraction(float(arr[k][p, r, x])) for k in (i, i + 1)
                                    for arr in (part.nodes, part.slopes)]  # fmt: skip
                            Y0, S0, Y1, S1 = args
                            exact = _hermite_exact(Y0, S0, Y1, S1, hf, t - i)
                            shift = (Fraction(float(c[p, 0, x])), 0, 0)
                            for k in range(3):
                                lo, hi = boxes[k][m][0][p, r, x], boxes[k][m][1][p, r, x]
                                assert Fraction(lo) <= exact[k] + shift[k] <= Fraction(hi)
                                if t == (a + b) / 2 and (k < 2 or t != int(t)):
                                    lo, hi = mids[k][m][0][p, r, x], mids[k][m][1][p, r, x]
                                    assert Fraction(lo) <= exact[k] + shift[k] <= Fraction(hi)


# --------------------------------------------------------------------- the structure
# The oracles above sample the true trajectory, and eps is about 6x conservative there, so
# they cannot see a factor of two lost in the margin.  The tests below take the tier apart
# (spies that record the calls of its parts and pass them through) and check each part's
# place in the proof of docs/integration-margin.md, "Round 11": the Gronwall start
# E_0 = x0_err + err_own + J, J the sum of every fine step's bound, each step's
# E_{k+1} >= e^{L_F h} (E_k + I_k), the event pieces' factors e^{L_F h_u}, e^{L_F h_v} and
# their exact dyadic times, and I_k, J against exact integrals (Simpson's rule, exact for
# the cubic defects of a linear field) -- the recursion written here in exact Fractions,
# the exponentials' lower bounds by mpmath's interval arithmetic.


class _Spy:
    """Records ``(args, result)`` of every call of ``module.name`` and passes it through."""

    def __init__(self, monkeypatch, module, name: str) -> None:
        self.calls: list = []
        real = getattr(module, name)

        def wrapper(*args, **kw):
            out = real(*args, **kw)
            self.calls.append((args, out))
            return out

        monkeypatch.setattr(module, name, wrapper)


def _q(x) -> Fraction:
    return Fraction(float(x))


def _exp_lo(L_F, h: Fraction) -> Fraction:
    """A rational <= e^{L_F h} (mpmath's outward-rounded interval exponential)."""
    L = Fraction(L_F)
    x = mpmath.iv.mpf(L.numerator) / L.denominator * mpmath.iv.mpf(h.numerator) / h.denominator
    return Fraction(math.nextafter(float(mpmath.iv.exp(x).a), -math.inf))


def _rows_of(own_all: np.ndarray, uniq: np.ndarray) -> list[int]:
    """The row of ``uniq`` (the shared part's distinct offsets) of each pattern's offset."""
    flat = [u.reshape(-1).tolist() for u in uniq]
    return [flat.index(o.reshape(-1).tolist()) for o in own_all]


@pytest.mark.parametrize("events", [0, 6])
def test_the_gronwall_recursion_from_its_parts(sec6, monkeypatch, events: int) -> None:
    """eps >= the recursion E_{k+1} = e^{L_F h} (E_k + I_k) from E_0 = x0_err + err_own + J
    (exact Fractions, with the recorded I_k, J and the recorded e^{L_F h} bound, itself
    checked >= e^{L_F h}); each step's trial bound >= eL (E_k + I_k) exactly (no rounding
    down); the lead steps' times k q, q fine steps; eps >= e^{L_F dt} (x0_err + err_own + J)."""
    import symabs.rigorous.cascade as C
    from symabs.rigorous.lattice import scaled_points

    D, oi = sec6
    fine, steps = 16, 2
    q, P = fine // steps, len(PATTERNS)
    rel = np.array(PATTERNS)
    parts, leads, eLs = (
        _Spy(monkeypatch, C, n) for n in ("shared_part", "_lead_defect", "exp_upper")
    )
    trials = _Spy(monkeypatch, C, "event_step")
    r = cascade_rk4(oi.cascade, rel, D.grid.h, D.dt, steps, oi.L_F, fine=fine, events=events)
    (args, part), = parts.calls  # fmt: skip
    rows = _rows_of(rel[:, 1:] - rel[:, [1]], args[1])
    x0_err = scaled_points(D.grid.h, rel)[1]
    E0 = [_q(x0_err[p]) + _q(part.x0_err[u]) + _q(part.J[u]) for p, u in enumerate(rows)]
    assert all(part.J[u] > 0 and part.x0_err[u] > 0 for u in rows)  # both can be lost
    (_, eL), = eLs.calls  # fmt: skip
    H = Fraction(D.dt) / steps
    assert _q(eL) >= _exp_lo(oi.L_F, H)
    assert len(leads.calls) == steps and len(trials.calls) == (steps if events else 0)
    R = list(E0)
    for k, (a, (I, _)) in enumerate(leads.calls):
        t0, tH, _sub = a[6]
        assert (t0, tH) == (k * q, q)
        R = [_q(eL) * (R[p] + _q(I[p])) for p in range(P)]
        if events:
            Y, S, Y1, S1, I_t, rough, E, E1 = trials.calls[k][0][4]
            assert np.array_equal(I_t, I)
            for p in range(P):
                assert _q(E1[p]) >= _q(eL) * (_q(E[p]) + _q(I[p])), (k, p)
                if k == 0:
                    assert _q(E[p]) >= E0[p]
            if k:
                assert np.array_equal(E, trials.calls[k - 1][1][2])
    whole = _exp_lo(oi.L_F, Fraction(D.dt))
    for p in range(P):
        assert np.isfinite(r.eps[p]) and _q(r.eps[p]) >= whole * E0[p]
        if not events:
            assert _q(r.eps[p]) >= R[p], p
        else:
            assert r.eps[p] == trials.calls[-1][1][2][p]
    if events:  # the event rule took pieces somewhere (they are checked below)
        assert any(not np.array_equal(o[2], a[4][7]) for a, o in trials.calls)


@pytest.mark.parametrize("u", [1, 13, 32, 51, 63])
def test_the_event_pieces_times_and_factors(sec6, monkeypatch, u: int) -> None:
    """The two pieces of a lead step split at u / 64 (cascade_events._pieces, called here for
    each u, both steps): their RK4 and defect bound start at the exact dyadic fine times
    k q and k q + q u / 64, of lengths q u / 64 and q (64 - u) / 64, their lengths' float
    enclosures contain the exact ones, the second starts from the first's end, and the
    bound returned is >= e^{L_F h_v} (e^{L_F h_u} (E + I_1) + I_2) (exact Fractions)."""
    import symabs.rigorous.cascade_events as CE
    from symabs.rigorous.cascade import shared_part
    from symabs.rigorous.cascade_lead import _lead_slope
    from symabs.rigorous.events import tables
    from symabs.rigorous.lattice import _upper

    D, oi = sec6
    cas, fine, steps, K = oi.cascade, 16, 2, 6
    q, n, P = fine // steps, 1 << K, len(PATTERNS)
    rel = np.array(PATTERNS)
    part = shared_part(cas, rel[:, 1:] - rel[:, [1]], D.grid.h, D.dt, fine)
    inv = np.arange(P)
    X0, e0 = oi.start(rel)
    c = X0[:, [1]]
    tb = tables(Fraction(D.dt), steps, 0, K, _upper(oi.L_F))
    H = Fraction(D.dt) / steps
    Y, S = X0[:, [0]], _lead_slope(cas, part, inv, c, X0[:, [0]], Fraction(0))
    E = e0 + 1e-6
    for k in range(steps):
        rk, de = _Spy(monkeypatch, CE, "_lead_rk4"), _Spy(monkeypatch, CE, "_lead_defect")
        Y2, S2, E2, I = CE._pieces(cas, part, inv, c, (Y, S, E), tb, (k, q, u))
        want = [(Fraction(k * q), Fraction(q * u, n)),
                (k * q + Fraction(q * u, n), Fraction(q * (n - u), n))]  # fmt: skip
        assert [a[6:8] for a, _ in rk.calls] == want
        assert [a[6][:2] for a, _ in de.calls] == want
        assert rk.calls[1][0][4][0] is rk.calls[0][1][0]  # the second from the first's end
        assert de.calls[1][0][4][0] is rk.calls[0][1][0]
        (I1, _), (I2, _) = (o for _, o in de.calls)
        for (a, _), length in zip(de.calls, (u, n - u), strict=True):
            hP = a[5]
            assert _q(hP[0][0]) <= H * length / n <= _q(hP[1][0])
        lo_u, lo_v = _exp_lo(oi.L_F, H * u / n), _exp_lo(oi.L_F, H * (n - u) / n)
        for p in range(P):
            assert np.isfinite(E2[p]) and I1[p] > 0 and I2[p] > 0
            assert _q(E2[p]) >= lo_v * (lo_u * (_q(E[p]) + _q(I1[p])) + _q(I2[p])), (k, p)
            assert _q(I[p]) >= _q(I1[p]) + _q(I2[p])
        Y, S, E = Y2, S2, E2


def test_j_is_the_sum_of_every_fine_steps_bound(sec6, monkeypatch) -> None:
    """shared_part's J >= the exact sum of the fine steps' defect bounds, one per fine step,
    each positive where the shared member moves."""
    import symabs.rigorous.cascade as C

    D, oi = sec6
    rel = np.array(PATTERNS)
    own = rel[:, 1:] - rel[:, [1]]
    for fine in (4, 16):
        spy = _Spy(monkeypatch, C, "_defect_bound")
        part = C.shared_part(oi.cascade, own, D.grid.h, D.dt, fine)
        assert len(spy.calls) == fine
        for u in range(len(own)):
            bounds = [_q(out[0][u]) for _, out in spy.calls]
            assert all(b > 0 for b in bounds) and _q(part.J[u]) >= sum(bounds), (fine, u)


def test_a_nan_in_j_gives_no_bound(sec6, monkeypatch) -> None:
    """A NaN in one fine step's defect bound of one offset (injected): J is inf there, and
    so is eps of the patterns with that offset, while the others keep their bound."""
    import symabs.rigorous.cascade as C

    D, oi = sec6
    real = C._defect_bound

    def poisoned(*args):
        out = real(*args)
        bad = out[0].copy()
        bad[0] = np.nan
        return (bad, *out[1:])

    rel = np.array(PATTERNS)
    own = rel[:, 1:] - rel[:, [1]]
    monkeypatch.setattr(C, "_defect_bound", poisoned)
    part = C.shared_part(oi.cascade, own, D.grid.h, D.dt, 8)
    assert np.isposinf(part.J[0]) and np.all(np.isfinite(part.J[1:]))
    r = cascade_rk4(oi.cascade, rel, D.grid.h, D.dt, 2, oi.L_F, fine=8)
    uniq = np.unique(own.reshape(len(rel), -1), axis=0)  # the row poisoned: uniq[0]
    hit = np.all(own.reshape(len(rel), -1) == uniq[0], axis=1)
    assert hit.any() and np.all(np.isposinf(r.eps[hit])) and np.all(np.isfinite(r.eps[~hit]))


def _simpson(d, a: Fraction, b: Fraction) -> Fraction:
    """The exact integral of a cubic ``d`` over [a, b] (Simpson's rule is exact there)."""
    return (b - a) / 6 * (d(a) + 4 * d((a + b) / 2) + d(b))


def test_i_and_j_against_exact_integrals_of_a_linear_cascade(monkeypatch) -> None:
    """x1' = x2 - x1 (lead), x2' = x3 - x2 (shared), x3 frozen, dt = 1, 2 lead steps, 4 fine:
    on each fine piece the defects of the Hermite curves (of the tier's float nodes) are
    cubics, so sum |int delta| over quarter pieces (Simpson, exact Fractions, written here)
    is a lower bound of int |delta|: J and every I_k (recorded) must be at least that."""
    import symabs.rigorous.cascade as C

    ids = {"1", "2", "3"}
    exprs = [parse_expression(t, 1, {}, ids) for t in ("x2 - x1", "x3 - x2")] + [None]
    cas = cascade_of(exprs, [{"1": 0, "2": 1}, {"2": 1, "3": 2}, {}])
    h, dt, steps, fine = (Fraction(1, 3),), Fraction(1), 2, 4
    rel = np.array([[[0], [3], [-5]], [[0], [-7], [2]], [[0], [12], [0]]])
    parts, leads = _Spy(monkeypatch, C, "shared_part"), _Spy(monkeypatch, C, "_lead_defect")
    cascade_rk4(cas, rel, h, dt, steps, 1, fine=fine)
    (args, part), = parts.calls  # fmt: skip
    rows = _rows_of(rel[:, 1:] - rel[:, [1]], args[1])
    hs, H, q = dt / fine, dt / steps, fine // steps
    c = [Fraction(float(v)) for v in (rel[:, 1, 0] * h[0]).tolist()]  # exact: floats of k/3

    def shared(u: int, t: Fraction) -> tuple:  # (Y_S rows 0, 1 and Y_S' row 0) at time t
        i = min(int(t / hs), fine - 1)
        val = []
        for r in (0, 1):
            Y0, S0, Y1, S1 = (_q(arr[j][u, r, 0]) for j in (i, i + 1)
                              for arr in (part.nodes, part.slopes))  # fmt: skip
            val.append(_hermite_exact(Y0, S0, Y1, S1, hs, t / hs - i))
        return val[0][0], val[1][0], val[0][1]

    def pieces(a: Fraction, b: Fraction) -> list:
        return [(a + (b - a) * j / 4, a + (b - a) * (j + 1) / 4) for j in range(4)]

    for p, u in enumerate(rows):
        dS = lambda t, u=u: shared(u, t)[2] - (shared(u, t)[1] - shared(u, t)[0])  # noqa: E731
        low = sum(abs(_simpson(dS, a, b)) for i in range(fine)
                  for a, b in pieces(i * hs, (i + 1) * hs))  # fmt: skip
        assert low > 0 and _q(part.J[u]) >= low, (p, float(low), part.J[u])
        for k, (a, (I, _)) in enumerate(leads.calls):
            Y0, S0, Y1, S1 = (_q(x[p, 0, 0]) for x in a[4])

            def dL(t, k=k, Y0=Y0, S0=S0, Y1=Y1, S1=S1, u=u, p=p):
                y, v, _ = _hermite_exact(Y0, S0, Y1, S1, H, (t - k * H) / H)
                return v - (c[p] + shared(u, t)[0] - y)

            low = sum(abs(_simpson(dL, a0, b0)) for i in range(k * q, (k + 1) * q)
                      for a0, b0 in pieces(i * hs, (i + 1) * hs))  # fmt: skip
            assert low > 0 and _q(I[p]) >= low, (p, k, float(low), I[p])


def test_refused_like_validated_rk4(sec6) -> None:
    """cascade_rk4 refuses what validated_rk4 refuses (a negative or NaN Lipschitz constant
    would shrink e^{L_F h} below 1; dt <= 0): a ValueError naming the field and the value."""
    D, oi = sec6
    rel = np.array([PATTERNS[1]])
    X0, e0 = oi.start(rel)
    for L_F in (-5, -1e-300, float("nan"), float("inf")):
        with pytest.raises(ValueError, match=r"L_F must be a finite number >= 0 .*Lipschitz"):
            cascade_rk4(oi.cascade, rel, D.grid.h, D.dt, 2, L_F)
        if L_F < 0:
            with pytest.raises(ValueError, match="L_F must be"):
                validated_rk4(oi.field, X0, D.dt, 2, L_F, x0_err=e0)
    for dt in (Fraction(-3, 14), Fraction(0)):
        with pytest.raises(ValueError, match=r"dt / steps must be positive.*got dt = "):
            cascade_rk4(oi.cascade, rel, D.grid.h, dt, 2, oi.L_F)
        with pytest.raises(ValueError, match="dt / steps must be positive"):
            validated_rk4(oi.field, X0, dt, 2, oi.L_F, x0_err=e0)
    assert np.isfinite(cascade_rk4(oi.cascade, rel, D.grid.h, D.dt, 2, 0).eps[0])
