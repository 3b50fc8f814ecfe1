"""Cooperative lasso plans of tasks that must hold forever on examples/synthesis_patrol.toml
(docs/synthesis.md "Modes"; Definition 3.15 individual:ts, Proposition 3.18
discrete:transitions:result): agent 1 patrols beside a beacon at rest, agent 3 reaches and
stays in a band while following agent 1's lasso.  Both are *proved* (exit 0).  The oracle
here is independent of symabs.synthesis: it builds the product of TS_i (one
``AgentAbstraction.post`` per configuration) with the phases of the dependencies' cells and
the task's acceptance written out by hand, reads regions by exact comparisons of the cells'
faces, and searches it by brute force (for every accepting node: is it reachable, and does it
reach itself?).  Hypothesis draws patrol regions and compares found / not found."""

from __future__ import annotations

import json
from fractions import Fraction
from pathlib import Path

import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st
from inprocess import cli

from symabs.apps.planner import load_plan_spec
from symabs.certify.verify import verify
from symabs.core.status import Status
from symabs.engine.transys import AgentAbstraction
from symabs.spec.tasks import SynthesisMode, parse_tasks
from symabs.synthesis.synthesize import synthesize

EX = Path(__file__).resolve().parent.parent / "examples"
SPEC = EX / "synthesis_patrol.toml"


@pytest.fixture(scope="module")
def patrol():
    spec, tasks = load_plan_spec(SPEC)
    cert = verify(spec, falsify=False)
    D = cert.design
    return spec, tasks, cert, {a: AgentAbstraction(D, a) for a in ("1", "3")}


class Oracle:
    """Brute force on (phase, own cell, automaton state) for a 1-D agent whose members'
    cells are given as functions of the phase."""

    def __init__(self, D, ab, members, n_phases, offset):
        self.D, self.ab, self.members = D, ab, members
        self.n_phases, self.offset = n_phases, offset
        self.cache: dict[tuple[int, int], list[int]] = {}

    def nxt(self, p):
        return p + 1 if p + 1 < self.n_phases else self.offset

    def phase(self, t):
        p = 0
        for _ in range(t):
            p = self.nxt(p)
        return p

    def post(self, p, c):
        if (p, c) not in self.cache:
            cfg = [[c], *[[m(p)] for m in self.members]]
            self.cache[(p, c)] = sorted(s[0] for s in self.ab.post(cfg).successors)
        return self.cache[(p, c)]

    def inside(self, c, box):
        g = self.D.grid
        lo, h = g.lo[0], g.h[0]
        a, b = (Fraction(x) for x in box)
        return a <= lo + c * h and lo + (c + 1) * h <= b

    def graph(self, start, step):
        """Reachable nodes and successors: ``step(q, p, c) -> the next automaton state``."""
        init = (0, start, 0)
        seen, todo, succ = {init}, [init], {}
        while todo:
            p, c, q = node = todo.pop()
            q2 = step(q, p, c)
            succ[node] = [(self.nxt(p), d, q2) for d in self.post(p, c)]
            for s in succ[node]:
                if s not in seen:
                    seen.add(s)
                    todo.append(s)
        return init, succ

    @staticmethod
    def reach(succ, src, within):
        """Nodes reachable from src in one or more steps inside ``within``."""
        out, todo = set(), [s for s in succ[src] if within(s)]
        while todo:
            n = todo.pop()
            if n not in out:
                out.add(n)
                todo += [s for s in succ[n] if within(s)]
        return out

    def buchi(self, start, regions):
        """Patrol ``regions`` in order: a reachable accepting node on a cycle."""
        k = len(regions)

        def step(q, p, c):
            q = 0 if q == k else q
            return q + 1 if self.inside(c, regions[q]) else q

        init, succ = self.graph(start, step)

        def acc(n):
            return step(n[2], n[0], n[1]) == k

        live = self.reach(succ, init, lambda n: True) | {init}
        return any(acc(a) and a in self.reach(succ, a, lambda n: True) for a in live)

    def safe(self, start, box):
        """Always inside ``box``: the start inside, a cycle inside reachable inside."""
        init, succ = self.graph(start, lambda q, p, c: 0)

        def good(n):
            return self.inside(n[1], box)

        live = self.reach(succ, init, good) | {init}
        return good(init) and any(v in self.reach(succ, v, good) for v in live)

    def co_buchi(self, start, box):
        """Eventually always inside ``box``: a reachable node inside on a cycle inside."""
        init, succ = self.graph(start, lambda q, p, c: 0)
        live = self.reach(succ, init, lambda n: True) | {init}

        def good(n):
            return self.inside(n[1], box)

        return any(good(v) and v in self.reach(succ, v, good) for v in live)


def _cells(D, x):
    return int(D.grid.cell_of([x])[0])


@pytest.mark.slow  # 5.0 s on this 2-core machine (issue 27 item 5: the not-slow suite)
def test_the_example_is_proved_cooperatively(tmp_path, patrol):
    spec, tasks, cert, abs_ = patrol
    code, stdout, err = cli(
        "synthesize", str(SPEC), "--out", str(tmp_path), "--no-falsify", "--no-plot", "--json"
    )
    assert code == 0, err
    js = json.loads((tmp_path / "synthesis.json").read_text())
    for a in ("1", "3"):
        s = js["agents"][a]
        assert s["mode"] == "cooperative" and s["status"] == "proved", s
        assert "lasso" in s["mode_why"] and s["plan"]["lasso"]["cycle"]
        assert f"agent.{a}.planning" in s["rests_on"]
    assert "synthesis.1" in js["agents"]["3"]["rests_on"]  # agent 3 rests on agent 1's plan
    assert "synthesis.exogenous.1.2" in js["agents"]["1"]["rests_on"]
    code, stdout, err = cli(
        "simulate", str(SPEC), "--controller", str(tmp_path), "--steps", "120", "--no-falsify"
    )
    assert code == 0, err
    assert "120 of 120 steps" in stdout


@pytest.mark.slow  # 5.6 s on this 2-core machine (issue 27 item 5: the not-slow suite)
def test_the_lassos_against_the_brute_force_oracle(patrol):
    spec, tasks, cert, abs_ = patrol
    D = cert.design
    res = synthesize(cert, tasks, abstractions=abs_)
    beacon = _cells(D, 10.0)
    lasso1 = res.agents["1"].plan["lasso"]
    pre1, cyc1 = [c[0] for c in lasso1["prefix"]], [c[0] for c in lasso1["cycle"]]

    def one(t):
        return pre1[t] if t < len(pre1) else cyc1[(t - len(pre1)) % len(cyc1)]

    west, east = ("9.85", "9.95"), ("10.1", "10.2")
    o1 = Oracle(D, abs_["1"], [lambda p: beacon], 1, 0)
    assert o1.buchi(_cells(D, 8.0), [west, east]) is True
    # agent 1's lasso: every step a transition of TS_1, the cycle visits both regions
    run = pre1 + cyc1 + cyc1[:1]
    for c, d in zip(run, run[1:], strict=False):
        assert d in o1.post(0, c)
    assert any(o1.inside(c, west) for c in cyc1) and any(o1.inside(c, east) for c in cyc1)
    o3 = Oracle(D, abs_["3"], [one], len(pre1) + len(cyc1), len(pre1))
    assert o3.co_buchi(_cells(D, 2.0), ("4", "16")) is True
    lasso3 = res.agents["3"].plan["lasso"]
    pre3, cyc3 = [c[0] for c in lasso3["prefix"]], [c[0] for c in lasso3["cycle"]]
    assert len(cyc3) % len(cyc1) == 0  # the cycle returns to agent 1's phase
    run = pre3 + cyc3 + cyc3[:1]
    for t, (c, d) in enumerate(zip(run, run[1:], strict=False)):
        assert d in o3.post(o3.phase(t), c)
    assert all(o3.inside(c, ("4", "16")) for c in cyc3)


def _box(lo_cell, width, D):
    g = D.grid
    a = g.lo[0] + lo_cell * g.h[0]
    return (str(a), str(a + width * g.h[0]))


@settings(
    max_examples=15, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(st.integers(179, 189), st.integers(179, 189), st.integers(1, 2))
@example(182, 186, 1)  # the example's regions: feasible
@example(175, 186, 1)  # a region the agent passes once and never again: infeasible
def test_random_patrols_against_the_oracle(patrol, w, e, width):
    """Found / not found agrees with the brute-force oracle for patrols drawn near the
    beacon (some feasible, some not: far from it the agent only moves towards it)."""
    spec, _, cert, abs_ = patrol
    D = cert.design
    west, east = _box(w, width, D), _box(e, width, D)
    raw = {
        "regions": {"w": {"box": [list(west)]}, "e": {"box": [list(east)]}},
        "1": {"patrol": ["w", "e"]},
    }
    tasks = parse_tasks(raw, list(spec.agents), 1, spec.system.workspace)
    res = synthesize(cert, tasks, SynthesisMode.COOPERATIVE, abstractions=abs_)
    a = res.agents["1"]
    want = Oracle(D, abs_["1"], [lambda p: _cells(D, 10.0)], 1, 0).buchi(
        _cells(D, 8.0), [west, east]
    )
    assert a.winning_initial is want
    assert a.status is (Status.PROVED if want else Status.REFUTED)


def test_a_product_over_the_budget_is_refused_with_its_estimate(patrol, monkeypatch):
    """AUTO falls back to the robust game and says why; COOPERATIVE is unknown (exit 3)."""
    from symabs.synthesis import lasso_plan

    spec, tasks, cert, abs_ = patrol
    monkeypatch.setattr(lasso_plan.plan_lasso, "__defaults__", (50,))
    res = synthesize(cert, tasks, abstractions=abs_, agents=["1"])
    a = res.agents["1"]
    assert a.mode == "robust" and "lasso plan was refused" in a.why
    assert "cells x 1 phases x 3 automaton states = 1,104" in a.why  # 368 x 1 x 3
    res = synthesize(cert, tasks, SynthesisMode.COOPERATIVE, abstractions=abs_, agents=["1"])
    assert res.agents["1"].status is Status.UNKNOWN and res.exit_code == 3
    assert "above the budget of 50" in res.agents["1"].reason


def test_a_tampered_lasso_is_bad_input(tmp_path, patrol):
    code, _, err = cli("synthesize", str(SPEC), "--out", str(tmp_path), "--no-falsify", "--no-plot")
    assert code == 0, err
    import numpy as np

    with np.load(tmp_path / "controller.npz") as z:
        arrays = {k: z[k] for k in z.files}
    head = json.loads(bytes(arrays["header"]).decode())
    head["agents"]["1"]["lasso"]["cycle"] = []
    arrays["header"] = np.frombuffer(json.dumps(head).encode(), dtype=np.uint8)
    np.savez(tmp_path / "controller.npz", **arrays)
    code, _, err = cli("simulate", str(SPEC), "--controller", str(tmp_path), "--no-falsify")
    assert code == 2 and "agents.1.lasso" in err and "cycle" in err, err


@settings(
    max_examples=12, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(st.integers(140, 200), st.integers(1, 40), st.sampled_from(["safe", "reach_and_stay"]))
@example(140, 40, "safe")  # from cell 147 into the beacon's cells: kept
@example(150, 40, "safe")  # the start outside: lost at once
@example(186, 3, "reach_and_stay")  # cells the agent can keep beside the beacon
def test_random_bands_against_the_oracle(patrol, lo, width, kind):
    spec, _, cert, abs_ = patrol
    D = cert.design
    band = _box(lo, width, D)
    raw = {"regions": {"b": {"box": [list(band)]}}, "1": {kind: "b"}}
    tasks = parse_tasks(raw, list(spec.agents), 1, spec.system.workspace)
    a = synthesize(cert, tasks, SynthesisMode.COOPERATIVE, abstractions=abs_).agents["1"]
    o = Oracle(D, abs_["1"], [lambda p: _cells(D, 10.0)], 1, 0)
    want = (o.safe if kind == "safe" else o.co_buchi)(_cells(D, 8.0), band)
    assert a.winning_initial is want, (band, kind, a.reason)
    if want:
        x = a.plan["lasso"]
        cells = [c[0] for c in x["prefix"] + x["cycle"]]
        inside = cells if kind == "safe" else [c[0] for c in x["cycle"]]
        assert all(o.inside(c, band) for c in inside)


def test_a_free_agents_lasso_is_its_free_plan(patrol):
    """A controlled agent without a task follows the successor nearest to chi_i(dt): as a
    lasso (its run on the finite (phase, cell) graph repeats) it unrolls to the free plan."""
    from symabs.synthesis.cooperative import free_plan
    from symabs.synthesis.lasso import Lasso
    from symabs.synthesis.lasso_plan import free_lasso

    spec, tasks, cert, abs_ = patrol
    D = cert.design
    known = {"2": Lasso.constant([_cells(D, 10.0)])}
    for x0 in (2.0, 8.0, 15.0):
        start = [_cells(D, x0)]
        x = free_lasso(abs_["1"], start, known)
        assert isinstance(x, Lasso)
        assert x.unrolled(60) == free_plan(abs_["1"], start, known, 60)
