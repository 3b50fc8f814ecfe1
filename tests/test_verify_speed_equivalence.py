"""The fast paths of verify (issue 27 item 2) decide exactly what the slow ones do.

* The workspace check's interval test (:meth:`symabs.certify.workspace._Check.has_successor`,
  outward-rounded floats with an exact-rational fallback near the bound; the rule's cells
  where r_i - eps <= 0) equals the exact decision "the engine's rule selects a cell of W at
  every own cell" (remark:post:nonempty, issue 24 item 4) on random rows.
  The oracle here is independent: it visits *every* own cell of the box (not only the
  corners, so it does not rest on the convexity argument) and computes in Fractions.
* Agents with the same reference IVP up to renaming (reference:trajectories) share
  ``agent.i.workspace`` in per-agent verify, and the shared verdict is the one the agent's own
  check gives.
"""

from __future__ import annotations

import itertools
import math
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from symabs.certify.budget import Clock
from symabs.certify.by_class import reference_key
from symabs.certify.verify import verify
from symabs.certify.workspace import _Check, _Rows, workspace_obligation
from symabs.spec.parse import load_spec
from symabs.theory.design import design

_D = design(load_spec("examples/paper_section6.toml"))


@pytest.fixture(scope="module")
def check() -> _Check:
    return _Check(_D, "1", Clock(None))


def _exact_ok(ck: _Check, lo, hi, delta, eps: float, relative: bool) -> bool:
    """Oracle: at every own cell of the box (all of them), the engine's rule with radius
    rho (r_i - eps rounded down, PostRule.radius) selects a cell of W, in exact rationals:
    rho > 0, a cell of W meets B(c, rho) iff dist(c, W) <= rho (the cells tile W); rho <= 0,
    a cell of W contains B(c, -rho), per axis an index k in 0 .. N - 1 with
    lo + k h <= c - s and c + s <= lo + (k + 1) h (issue 24 item 4: a ball inside W across
    a cell face has no successor)."""
    g = ck.grid
    h = [Fraction(x) for x in g.h]
    L = [int(N) * hh for N, hh in zip(ck.N, h, strict=True)]
    rho = Fraction(float(np.nextafter(ck.r - eps, -np.inf)))
    ranges = [range(int(a), int(b) + 1) for a, b in zip(lo, hi, strict=True)]
    for cell in itertools.product(*ranges):
        if relative:
            y = [
                (c + Fraction(1, 2)) * hh + Fraction(float(d))
                for c, hh, d in zip(cell, h, delta, strict=True)
            ]
        else:
            y = [Fraction(float(d)) - Fraction(a) for d, a in zip(delta, g.lo, strict=True)]
        if rho > 0:
            out = [max(-v, v - top, Fraction(0)) for v, top in zip(y, L, strict=True)]
            if sum(e * e for e in out) > rho * rho:
                return False
            continue
        s = -rho
        for v, hh, N in zip(y, h, ck.N, strict=True):
            k_hi = math.floor((v - s) / hh)  # lo + k h <= c - s
            k_lo = math.ceil((v + s) / hh) - 1  # c + s <= lo + (k + 1) h
            if max(k_lo, 0) > min(k_hi, int(N) - 1):
                return False
    return True


@st.composite
def _row(draw, ck: _Check):
    n = ck.n
    N = [int(x) for x in ck.N]
    relative = draw(st.booleans())
    r = float(ck.r_lo)
    eps = draw(st.sampled_from([0.0, 1e-12, 1e-6, 0.01, r / 2, r, 2 * r]))
    if relative:
        lo = [draw(st.integers(0, N[a] - 1)) for a in range(n)]
        hi = [min(N[a] - 1, lo[a] + draw(st.integers(0, 2))) for a in range(n)]
        lo = [
            draw(st.sampled_from([lo[a], 0, N[a] - 1])) if lo[a] == hi[a] else lo[a]
            for a in range(n)
        ]
        hi = [max(lo[a], hi[a]) for a in range(n)]
    else:
        lo = hi = [draw(st.integers(0, N[a] - 1)) for a in range(n)]
    scale = float(max(ck.h)) * 3
    delta = [draw(st.floats(-scale, scale, allow_nan=False)) for _ in range(n)]
    if draw(st.booleans()):  # aim at the bound: one axis just at r_i - eps beyond W's edge
        a = draw(st.integers(0, n - 1))
        L = float(ck.N[a] * Fraction(ck.grid.h[a]))
        target = L + (r - eps) + draw(st.integers(-3, 3)) * 1e-16 * max(1.0, L)
        base = (hi[a] + 0.5) * float(ck.grid.h[a]) if relative else float(ck.grid.lo[a])
        delta[a] = target - base if relative else target + base
        for b in range(n):  # the other axes inside W
            if b != a:
                delta[b] = 0.0 if relative else float(ck.grid.lo[b]) + L / 2
    return lo, hi, delta, eps, relative


@settings(max_examples=300, deadline=None)
@given(data=st.data())
def test_interval_fast_path_equals_exact_decision(check, data):
    lo, hi, delta, eps, relative = data.draw(_row(check))
    rows = _Rows(
        np.array([lo], dtype=np.int64),
        np.array([hi], dtype=np.int64),
        np.array([delta], dtype=float),
        np.array([eps], dtype=float),
        relative,
    )
    assert bool(check.has_successor(rows)[0]) == _exact_ok(check, lo, hi, delta, eps, relative)


def test_sd_upper_bounds_the_exact_signed_distance(check):
    """sd_upper >= the exact signed distance at each corner (a fixed grid of cases)."""
    g = check.grid
    N = [int(x) for x in check.N]
    rng = np.random.default_rng(0)
    for _ in range(200):
        lo = rng.integers(0, N)
        hi = np.minimum(np.array(N) - 1, lo + rng.integers(0, 3, size=len(N)))
        d = rng.normal(0, float(max(g.h)) * 2, size=len(N))
        rows = _Rows(lo[None], hi[None], d[None], np.zeros(1), True)
        up = check.sd_upper(rows)[0]
        for v, corner in enumerate(check.pick):
            cell = np.where(corner == 0, lo, hi)
            y = [
                (int(c) + Fraction(1, 2)) * Fraction(h) + Fraction(float(x))
                for c, h, x in zip(cell, g.h, d, strict=True)
            ]
            L = [int(n) * Fraction(h) for n, h in zip(N, g.h, strict=True)]
            e = [max(-a, a - t, Fraction(0)) for a, t in zip(y, L, strict=True)]
            if any(x > 0 for x in e):
                assert Fraction(float(up[v])) ** 2 >= sum(x * x for x in e) and up[v] > 0
            else:
                assert Fraction(float(up[v])) >= -min(
                    min(a, t - a) for a, t in zip(y, L, strict=True)
                )


def test_agents_with_one_reference_ivp_share_the_workspace_check():
    """Section 6: agents 1 and 3 have one reference IVP up to renaming (the example of
    reference_signature); agent 3's shared verdict is the one its own check gives."""
    classes = _D.classes()
    assert reference_key(_D, classes, "1") == reference_key(_D, classes, "3")
    assert reference_key(_D, classes, "1") != reference_key(_D, classes, "4")
    own = workspace_obligation(_D, "3")
    cert = verify(_D.spec, falsify=False, derived=_D)
    got = {o.id: o for o in cert.obligations}["agent.3.workspace"]
    assert (got.verdict, got.method, got.counterexample) == (own.verdict, own.method, None)
    assert got.detail.startswith(own.detail) and "agent 1's check" in got.detail
    assert got.claim == own.claim


@pytest.mark.parametrize(
    ("path", "agent"),
    [("examples/synthesis_1d_unreachable.toml", "1"), ("examples/paper_section6.toml", "4")],
)
def test_fast_first_pass_changes_no_verdict_detail_or_counterexample(monkeypatch, path, agent):
    """The cheap tiers only clear rows (any valid margin proves a successor): with them and
    without it (FAST_TIERS = ((16, 20),) is the 16-step pass alone) the refutation of
    synthesis_1d_unreachable (its blocking rows, eps, configuration) and agent 4's sampled
    pass are the same."""
    import symabs.certify.workspace as ws

    D = design(load_spec(path))
    fast = workspace_obligation(D, agent)
    monkeypatch.setattr(ws, "FAST_TIERS", ((16, 20),))
    slow = workspace_obligation(D, agent)
    assert (fast.verdict, fast.detail, fast.counterexample) == (
        slow.verdict,
        slow.detail,
        slow.counterexample,
    )
    if path.endswith("unreachable.toml"):
        assert fast.verdict.value == "refuted" and fast.counterexample["blocking"] == 32
