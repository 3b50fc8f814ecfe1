"""Joint cooperative plans of a dependency cycle (symabs.synthesis.joint) on a 1-D pair of
agents that follow each other, against an independent breadth-first search over the
product of their TS_i written here; the fallback to robust games for a patrol task."""

from __future__ import annotations

import pytest

from symabs.certify.verify import verify
from symabs.core.status import Status
from symabs.engine.transys import AgentAbstraction
from symabs.spec.parse import parse_spec
from symabs.spec.tasks import SynthesisMode, parse_tasks
from symabs.synthesis.synthesize import synthesize

SPEC = """
[system]
dimension = 1
workspace = [[0, 20]]
[agents]
1 = { neighbors = [2], dynamics = "tanh(x2 - x1)" }
2 = { neighbors = [1], dynamics = "tanh(x1 - x2)" }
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
[scenario]
initial = { 1 = [8], 2 = [12] }
horizon = 2
"""


@pytest.fixture(scope="module")
def pair():
    spec = parse_spec(SPEC, "pair.toml")
    return spec, verify(spec, falsify=False)


def _tasks(spec, raw):
    return parse_tasks(raw, list(spec.agents), 1, spec.system.workspace)


def _cells(D, lo, hi):
    g = D.grid
    return {
        k
        for k in range(g.n_cells)
        if lo <= g.lo[0] + k * g.h[0] and g.lo[0] + (k + 1) * g.h[0] <= hi
    }


def _joint_bfs(D, K, goal1):
    """Some joint path of K steps whose agent 1 visits goal1 (the oracle)."""
    a1, a2 = AgentAbstraction(D, "1"), AgentAbstraction(D, "2")
    c1, c2 = (int(D.grid.cell_of([8.0])[0]), int(D.grid.cell_of([12.0])[0]))
    layer = {(c1, c2, c1 in goal1)}
    for _ in range(K):
        nxt = set()
        for x, y, done in layer:
            for s in a1.post([[x], [y]]).successors:
                for r in a2.post([[y], [x]]).successors:
                    nxt.add((s[0], r[0], done or s[0] in goal1))
        layer = nxt
    return any(d for _, _, d in layer)


@pytest.mark.parametrize(
    "lo, hi, K",
    [  # the two K = 8 cases take 8-10 s each on the loaded 2-core machine (issue 27 item 5)
        pytest.param(9, 10, 8, marks=pytest.mark.slow),
        pytest.param(2, 3, 8, marks=pytest.mark.slow),
        (2, 3, 3),
    ],
)
def test_joint_plan_matches_the_product_search(pair, lo, hi, K):
    spec, cert = pair
    D = cert.design
    tasks = _tasks(spec, {"regions": {"g": {"box": [[lo, hi]]}}, "1": {"reach": "g"}})
    res = synthesize(cert, tasks, horizon=K)
    a = res.agents["1"]
    assert a.mode == "cooperative" and "cycle" in a.why
    want = _joint_bfs(D, K, _cells(D, lo, hi))
    assert a.winning_initial is want
    assert a.status is (Status.PROVED if want else Status.REFUTED)
    if want:
        cells = [c[0] for c in a.plan["cells"]]
        other = [c[0] for c in res.controllers["1"].header["plan"]] and a.plan["cells"]
        assert len(cells) == K + 1 and any(c in _cells(D, lo, hi) for c in cells)
        assert other


def test_a_cycle_with_a_patrol_falls_back_to_robust(pair):
    spec, cert = pair
    tasks = _tasks(
        spec,
        {
            "regions": {"g": {"box": [[9, 10]]}, "h": {"box": [[11, 12]]}},
            "1": {"patrol": ["g", "h"]},
        },
    )
    res = synthesize(cert, tasks, horizon=4)
    a = res.agents["1"]
    assert a.mode == "robust" and "joint plan refused" in a.why
    res = synthesize(cert, tasks, SynthesisMode.COOPERATIVE, horizon=4)
    assert res.agents["1"].status is Status.UNKNOWN


def test_joint_plans_replay_in_closed_loop(pair):
    """The joint plan replayed by symabs simulate (agent 2 follows its planned cells): no
    violation, the reach task met in the run."""
    from symabs.apps.synthesis_loop import simulate

    spec, cert = pair
    tasks = _tasks(spec, {"regions": {"g": {"box": [[9, 10]]}}, "1": {"reach": "g"}})
    res = synthesize(cert, tasks, horizon=8)
    assert "2" in res.header["free_plans"]
    sim = simulate(cert, tasks, res.header, res.controllers)
    assert sim.violations == 0 and sim.agents["1"]["met"], sim.agents
    rnd = simulate(cert, tasks, res.header, res.controllers, neighbours="random", seed=2)
    assert len(rnd.steps) == 8  # agent 2 moves at random: reported, whatever it does


def test_a_joint_plan_of_a_forever_task_is_unknown(pair):
    """A safe task on a dependency cycle: AUTO plans the cycle jointly (it keeps the band
    through K) but a finite plan does not prove "always": unknown, exit 3."""
    spec, cert = pair
    tasks = _tasks(spec, {"regions": {"band": {"box": [[6, 14]]}}, "1": {"safe": "band"}})
    res = synthesize(cert, tasks, horizon=4)
    a = res.agents["1"]
    assert a.mode == "cooperative" and "cycle" in a.why and a.plan["status"] == "found"
    assert a.status is Status.UNKNOWN and res.exit_code == 3
    assert "within the horizon K = 4 steps" in a.reason
