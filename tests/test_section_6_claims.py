"""Section 6's own statements as claims (proofs/section_6.py), each number by an oracle.

The oracles are computed here, not by the code under test: distances and branches by hand in
exact integers; the reachable cells of agents 1 and 3 from the closed-form solution of the
reference IVP (Case (i): chi_2 frozen, chi_i' = sat_rho(chi_2 - chi_i) moves straight towards
chi_2, at speed rho while |chi_2 - chi_i| >= rho and then exponentially) and an own
ball-meets-square rule; agent 4's from an own RK4 of the coupled (chi_3, chi_4) IVP.
"""

from __future__ import annotations

import json
import math
import re
from fractions import Fraction as F

import numpy as np
import pytest

from proofs import run_module
from proofs import section_6 as s6

N, LO, SIDE = 44, -10.0, 20.0 / 44  # the 44 x 44 grid of d_max = 9/14 (checked below)
DT, R, RHO = 3 / 14, 3 / 7, 10.0
EXPECTED = {
    "Section 6: Theorem 5.5 applies for m = 2": "proved",
    "Section 6: printed formulas": "proved",
    "Section 6: dt = 3/14, d_max = 9/14": "proved",
    "Section 6: lambda_high = 1": "refuted",
    "Section 6 with lambda_high = 9/10": "passed",
    "Section 6: the spec is the printed scenario": "proved",
    "Section 6: N_max = 1": "proved",
    "Section 6: M = rho, L1 = L2 = 1": "proved",
    "Section 6: initial distance of agents 1, 2": "proved",
    "Section 6: initial distance of agents 2, 3": "refuted",
    "Section 6: saturation regime at t = 0": "proved",
    "Section 6: v_max = rho/2 keeps the distance bound": "proved",
    "Section 6: distances along simulated runs": "passed",
    "Section 6: v_2 is an admissible input": "proved",
    "Section 6: agent 2 stays in the workspace on [0, 2]": "proved",
    "Section 6: the partition into squares": "proved",
    "Section 6 figure: reachable cells of agents 1 and 3": "proved",
}


@pytest.fixture(scope="module")
def claims():
    return {c.claim: c for c in run_module("section_6")}


def test_every_claim_as_expected(claims):
    assert {k: c.status.value for k, c in claims.items()} == EXPECTED
    for c in claims.values():
        assert c.as_expected, c.to_json()
        if c.method in ("random", "simulation", "sampling"):
            assert c.status.value != "proved"


def test_refuted_claims_have_an_errata_entry(claims):
    text = open(s6.SECTION6.parent.parent / "docs" / "errata.md", encoding="utf-8").read()
    for c in claims.values():
        if c.expected.value == "refuted":
            assert f'"{c.claim}"' in text, c.claim


def test_initial_distances_by_hand(claims):
    # (9,4)-(4,4) = (5,0); (4,4)-(-6,6) = (10,-2)
    assert (
        "|x_1(0) - x_2(0)|^2 = 25 <= rho^2 = 100"
        in claims["Section 6: initial distance of agents 1, 2"].detail
    )
    c = claims["Section 6: initial distance of agents 2, 3"]
    assert 10**2 + 2**2 == 104 > 100 and c.counterexample["distance_sq"] == "104"
    assert c.counterexample["sup_norm"] == "10" and "sup norm 10" in c.detail


def test_saturation_regime_by_hand(claims):
    d = claims["Section 6: saturation regime at t = 0"].detail
    # agent 1: (4-9)^2 + 0 = 25 < 100; agent 3: 104 >= 100; agent 4: (-6+9)^2 + (6+4)^2 = 109
    for part in ("= 25 -> linear", "= 104 -> saturated", "= 109 -> saturated", "agrees"):
        assert part in d


def test_distance_invariance_by_hand(claims):
    T = (math.sqrt(104) - 10) / (5 - math.sqrt(17))
    assert f"~ {T:.4f}" in claims["Section 6: v_max = rho/2 keeps the distance bound"].detail
    # the inequality it rests on, sampled: e' = w - sat(e) with |w| <= 2 v_max = rho, |e| >= rho
    rng = np.random.default_rng(1)
    e = rng.normal(size=(2000, 2))
    e *= (RHO + rng.exponential(5, (2000, 1))) / np.linalg.norm(e, axis=1, keepdims=True)
    w = rng.normal(size=(2000, 2))
    w *= RHO * np.sqrt(rng.uniform(size=(2000, 1))) / np.linalg.norm(w, axis=1, keepdims=True)
    h = 1e-7
    nxt = e + h * (w - RHO * e / np.linalg.norm(e, axis=1, keepdims=True))
    rate = (np.linalg.norm(nxt, axis=1) - np.linalg.norm(e, axis=1)) / h
    assert rate.max() <= 1e-5


def test_bounds_by_hand(claims):
    d = claims["Section 6: M = rho, L1 = L2 = 1"].detail
    # sat is the projection onto B(rho): |sat| = rho far out, slope 1 inside: tight values
    for i in ("1", "3", "4"):
        assert f"agent {i}: M = 10, L1 = 1, L2 = 1" in d
    assert "agent 2: M = 0, L1 = 0, L2 = 0" in d


def test_n_max_and_agent_2_by_hand(claims):
    printed = {"1": {"2"}, "2": set(), "3": {"2"}, "4": {"3"}}
    assert max(len(v) for v in printed.values()) == 1
    assert "N_max = 1" in claims["Section 6: N_max = 1"].detail
    assert (-1) ** 2 + (-4) ** 2 == 17 <= 25
    assert "|v_2|^2 = 17 <= v_max^2 = 25" in claims["Section 6: v_2 is an admissible input"].detail
    # x_2(2) = (4 - 2, 4 - 8)
    assert (
        "x_2(2) = (2, -4)" in claims["Section 6: agent 2 stays in the workspace on [0, 2]"].detail
    )


def test_grid_by_hand(claims):
    # side 20/44 = 5/11: 2 (5/11)^2 = 50/121 <= (9/14)^2 = 81/196 since 50*196 = 9800 <= 9801;
    # 43 squares: 2 (20/43)^2 = 800/1849 > 81/196 since 800*196 = 156800 > 149769
    assert 50 * 196 <= 81 * 121 and 800 * 196 > 81 * 1849
    d = claims["Section 6: the partition into squares"].detail
    assert "grid 44 x 44, side 5/11, diameter^2 = 50/121" in d and "800/1849" in d


# -- the figure: an independent oracle --------------------------------------------------------
def _cell(x) -> tuple[int, int]:
    return tuple(min(max(math.floor((c - LO) / SIDE), 0), N - 1) for c in x)


def _center(k) -> np.ndarray:
    return np.array([LO + (a + 0.5) * SIDE for a in k])


def _towards(x: np.ndarray, c: np.ndarray, t: float) -> np.ndarray:
    """Closed form of chi' = sat_rho(c - chi), chi(0) = x, c fixed."""
    e = c - x
    s = float(np.linalg.norm(e))
    if s == 0:
        return x
    t1 = max(s - RHO, 0.0) / RHO  # time spent saturated
    s2 = s - RHO * t if t <= t1 else min(s, RHO) * math.exp(-(t - t1))
    return c - e * s2 / s


def _ball(c: np.ndarray, r: float) -> set[tuple[int, int]]:
    """Cells (closed squares) meeting the closed ball B(c, r)."""
    out = set()
    rng = [
        range(max(int((c[j] - LO - r) / SIDE) - 1, 0), min(int((c[j] - LO + r) / SIDE) + 2, N))
        for j in range(2)
    ]
    for a in rng[0]:
        for b in rng[1]:
            lo = np.array([LO + a * SIDE, LO + b * SIDE])
            gap = np.maximum(np.maximum(lo - c, c - lo - SIDE), 0.0)
            if gap @ gap <= r * r:
                out.add((a, b))
    return out


def _x2_cells(K: int = 9) -> list[tuple[int, int]]:
    return [_cell((4 - k * DT, 4 - 4 * k * DT)) for k in range(K + 1)]


def _reach(x0, post, K: int = 9) -> tuple[list[int], int]:
    cur, hist, union = {_cell(x0)}, [1], {_cell(x0)}
    for k in range(K):
        cur = set().union(*(post(c, k) for c in sorted(cur)))
        hist.append(len(cur))
        union |= cur
    return hist, len(union)


def test_figure_agents_1_and_3_by_oracle(claims):
    d = claims["Section 6 figure: reachable cells of agents 1 and 3"].detail
    x2 = _x2_cells()
    for agent, x0 in (("1", (9, 4)), ("3", (-6, 6))):
        for r in (R, R - 1e-6):  # symabs uses r_i - eps, eps tiny: the count must not move
            hist, union = _reach(
                x0, lambda c, k, r=r: _ball(_towards(_center(c), _center(x2[k]), DT), r)
            )
            assert f"agent {agent} {union}" in d and f"agent {agent} {hist}" in d, (agent, hist)
    assert "9 steps of dt = 3/14 cover [0, 27/14]" in d and math.floor(2 / F(3, 14)) == 9


def _chi4(X: np.ndarray, steps: int = 400) -> np.ndarray:
    """chi_4(dt) of Case (i) for agent 4: (chi_4, chi_3, chi_2), chi_2 fixed; own RK4."""

    def sat(e: np.ndarray) -> np.ndarray:
        n = np.linalg.norm(e, axis=-1, keepdims=True)
        return np.where(n < RHO, e, RHO * e / np.maximum(n, 1e-300))

    def f(X: np.ndarray) -> np.ndarray:
        d = np.zeros_like(X)
        d[:, 0], d[:, 1] = sat(X[:, 1] - X[:, 0]), sat(X[:, 2] - X[:, 1])
        return d

    h = DT / steps
    for _ in range(steps):
        k1 = f(X)
        k2 = f(X + h / 2 * k1)
        k3 = f(X + h / 2 * k2)
        X = X + h / 6 * (k1 + 2 * k2 + 2 * k3 + f(X + h * k3))
    return X[:, 0]


@pytest.mark.slow
def test_thorough_agent_4_and_closed_loop_by_oracle():
    """``symabs prove --thorough``: agent 4 given agent 3's realised cells (the red cells)."""
    c = {x.claim: x for x in run_module("section_6", quick=False)}
    assert all(x.as_expected for x in c.values())
    cl = c["Section 6 figure: agent 4 and the closed loop"]
    assert cl.status.value == "passed" and cl.method == "simulation"
    plan = [tuple(p) for p in json.loads(re.search(r"red cells\) (\[\[.*?\]\])", cl.detail)[1])]
    x2 = _x2_cells()

    def post(cell, k):
        X = np.array([[_center(cell), _center(plan[k]), _center(x2[k])]])
        return _ball(_chi4(X)[0], R)

    hist, union = _reach((-9, -4), post)
    assert f"'4': {union}" in cl.detail and min(hist) > 0


def test_labels_are_labels_of_the_paper(claims):
    """Section 6 has no \\label of its own: each claim cites the label of what it concerns."""
    from test_errata import PAPER

    if not PAPER.exists():
        pytest.skip(f"the LaTeX source is not at {PAPER}")
    text = PAPER.read_text(encoding="utf-8")
    for c in claims.values():
        assert f"\\label{{{c.label}}}" in text, (c.claim, c.label)
