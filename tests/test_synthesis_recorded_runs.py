"""Task-less agents that a proved plan depends on (issue 25 review, finding 1): their
recorded runs are part of the controller (``free_lassos`` / ``free_plans``), the obligation
``synthesis.plan.<j>`` says that j follows its run and is in every dependant's ``rests_on``,
and the composition text (docs/synthesis.md "Composition", resting on
``discrete:transitions:result``) says so instead of "any successor".  The review's
reproducers (review/specs/lasso/v9_free.toml, review/specs/joint/pair_patrol1.toml) as
fixed cases; an independent check (written here) that another successor of j's Post breaks
the dependant's plan, so the premise is needed."""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
import pytest

from symabs.certify.verify import verify
from symabs.core.status import Status
from symabs.engine.transys import AgentAbstraction
from symabs.spec.parse import parse_spec
from symabs.spec.tasks import SynthesisMode, parse_tasks
from symabs.synthesis.lasso import Lasso
from symabs.synthesis.result import COMPOSITION
from symabs.synthesis.synthesize import synthesize

_HEAD = """
[system]
dimension = 1
workspace = [[0, 20]]
[bounds]
M = 2
L1 = 1
L2 = 1
vmax = 1
[design]
m = 1
lambda_low = "2/5"
lambda_high = "9/10"
cbar = "1/2"
"""

#: review/specs/lasso/v9_free.toml: agent 1 (no task) follows an exogenous beacon, agent 3
#: (reach and stay) follows agent 1.
V9 = (
    _HEAD
    + """
[agents]
1 = { neighbors = [2], dynamics = "tanh(x2 - x1)" }
2 = { neighbors = [],  dynamics = "0" }
3 = { neighbors = [1], dynamics = "tanh(x1 - x3)" }
[scenario]
initial = { 1 = [8], 2 = [10], 3 = [2] }
horizon = 2
exogenous = { 2 = [0] }
"""
)
V9_TASKS = {"regions": {"band": {"box": [[4, 16]]}}, "3": {"reach_and_stay": "band"}}

#: review/specs/joint/pair_patrol1.toml: a dependency cycle, agent 2 without a task.
PAIR = (
    _HEAD
    + """
[agents]
1 = { neighbors = [2], dynamics = "tanh(x2 - x1)" }
2 = { neighbors = [1], dynamics = "tanh(x1 - x2)" }
[scenario]
initial = { 1 = [8], 2 = [12] }
horizon = 2
"""
)
PAIR_TASKS = {
    "regions": {"g": {"box": [[9, 10]]}, "h": {"box": [[11, 12]]}},
    "1": {"patrol": ["g", "h"]},
}


def _run(text, raw, mode=SynthesisMode.AUTO):
    spec = parse_spec(text, "t.toml")
    cert = verify(spec, falsify=False)
    tasks = parse_tasks(raw, list(spec.agents), 1, spec.system.workspace)
    return cert, synthesize(cert, tasks, mode)


@pytest.fixture(scope="module")
def v9():
    return _run(V9, V9_TASKS, SynthesisMode.COOPERATIVE)


@pytest.fixture(scope="module")
def pair():
    return _run(PAIR, PAIR_TASKS)


@pytest.mark.parametrize("case, agent, free", [("v9", "3", "1"), ("pair", "1", "2")])
def test_a_plan_rests_on_the_recorded_run_of_a_free_agent(case, agent, free, request):
    _, res = request.getfixturevalue(case)
    assert res.agents[agent].status is Status.PROVED
    plan = f"synthesis.plan.{free}"
    assert plan in res.agents[agent].rests_on
    ob = res.obligation(plan)
    assert ob.status is Status.PROVED and ob.premises == (f"agent.{free}.planning",)
    assert f"free_lassos.{free}" in ob.claim
    assert free in res.header["free_lassos"]  # the run is part of the controller
    assert plan in {o["id"] for o in res.to_json()["obligations"]}


def test_the_composition_text_says_free_agents_follow_their_runs():
    assert "or any for an agent without a task" not in COMPOSITION
    assert "recorded run" in COMPOSITION and "synthesis.plan.k" in COMPOSITION


def _at(lasso: Lasso, t: int) -> tuple[int, ...]:
    return tuple(lasso[t])


def _posts(ab: AgentAbstraction, cfg) -> list[tuple[int, ...]]:
    return sorted(tuple(int(v) for v in c) for c in ab.posts(np.array([cfg]))[0][0])


def test_another_successor_of_the_free_agent_breaks_the_plan(v9):
    """Independent oracle (after review/free_deviation.py): agent 1 takes, from step 0 on,
    the successor of its Post farthest from its recorded one; agent 3 replays its lasso;
    some planned cell of agent 3 leaves Post_3, so "any successor" would be unsound."""
    cert, res = v9
    D = cert.design
    ab1, ab3 = AgentAbstraction(D, "1"), AgentAbstraction(D, "3")
    assert ab1.order == ("1", "2") and ab3.order == ("3", "1")
    lf = Lasso.from_json(res.header["free_lassos"]["1"])
    l3 = Lasso.from_json(res.controllers["3"].header["lasso"])
    g = D.grid
    x2 = Fraction(D.spec.scenario.initial["2"][0])
    beacon = (
        min(max(math.floor((x2 - Fraction(g.lo[0])) / Fraction(g.h[0])), 0), g.counts[0] - 1),
    )
    run1 = [_at(lf, 0)]
    broke = None
    for t in range(200):
        post1 = _posts(ab1, [run1[t], beacon])
        rec = _at(lf, t + 1)
        if run1[t] == _at(lf, t):
            assert rec in post1  # the recorded run is a path of TS_1
        run1.append(max(post1, key=lambda s: abs(s[0] - rec[0])))
        if _at(l3, t + 1) not in _posts(ab3, [_at(l3, t), run1[t]]):
            broke = t
            break
    assert broke is not None
