"""Joint cooperative plans of a dependency cycle (symabs.synthesis.joint) on a 1-D pair of
agents that follow each other, against an independent breadth-first search over the
product of their TS_i written here; joint lassos of tasks that must hold forever (patrol,
safe, reach and stay) against a brute-force search of the joint product (an accepting node
reachable and on a cycle), and the fallback to robust games when a lasso is refused."""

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


def _joint_graph(D, step):
    """The reachable joint product (x, y, q) from the initial cells: ``step(q, x) -> q'``
    the automaton of agent 1's task after reading its cell x."""
    a1, a2 = AgentAbstraction(D, "1"), AgentAbstraction(D, "2")
    init = (int(D.grid.cell_of([8.0])[0]), int(D.grid.cell_of([12.0])[0]), 0)
    succ, todo = {}, [init]
    while todo:
        n = todo.pop()
        if n in succ:
            continue
        x, y, q = n
        p = step(q, x)
        succ[n] = [
            (s[0], r[0], p)
            for s in a1.post([[x], [y]]).successors
            for r in a2.post([[y], [x]]).successors
        ]
        todo += succ[n]
    return init, succ


def _reach(succ, src, ok):
    out, todo = set(), [s for s in succ[src] if ok(s)]
    while todo:
        n = todo.pop()
        if n not in out:
            out.add(n)
            todo += [s for s in succ[n] if ok(s)]
    return out


@pytest.mark.slow  # 6.0 s on this 2-core machine (issue 27 item 5: the not-slow suite)
def test_a_cycle_with_a_patrol_is_a_joint_lasso(pair):
    """AUTO plans the cycle jointly as a lasso; found iff the brute-force oracle finds an
    accepting joint node reachable from the start and on a cycle."""
    spec, cert = pair
    D = cert.design
    g, h = _cells(D, 9, 10), _cells(D, 11, 12)
    tasks = _tasks(
        spec,
        {
            "regions": {"g": {"box": [[9, 10]]}, "h": {"box": [[11, 12]]}},
            "1": {"patrol": ["g", "h"]},
        },
    )
    res = synthesize(cert, tasks, horizon=4)
    a = res.agents["1"]
    assert a.mode == "cooperative" and "lasso" in a.why

    def step(q, x):
        q = 0 if q == 2 else q
        return q + 1 if x in (g, h)[q] else q

    init, succ = _joint_graph(D, step)
    live = _reach(succ, init, lambda n: True) | {init}
    want = any(step(n[2], n[0]) == 2 and n in _reach(succ, n, lambda m: True) for n in live)
    assert a.winning_initial is want
    assert a.status is (Status.PROVED if want else Status.REFUTED)
    assert want  # agent 1 can swing between g and h while agent 2 follows
    cyc = [c[0] for c in a.plan["lasso"]["cycle"]]
    assert any(c in g for c in cyc) and any(c in h for c in cyc)


def test_a_refused_joint_lasso_falls_back_to_robust(pair, monkeypatch):
    from symabs.synthesis import joint

    spec, cert = pair
    tasks = _tasks(
        spec,
        {
            "regions": {"g": {"box": [[9, 10]]}, "h": {"box": [[11, 12]]}},
            "1": {"patrol": ["g", "h"]},
        },
    )
    monkeypatch.setattr(joint, "JOINT_BUDGET", 10)
    monkeypatch.setattr(joint.plan_joint_lasso, "__defaults__", (10,))
    res = synthesize(cert, tasks, horizon=4)
    a = res.agents["1"]
    assert a.mode == "robust" and "joint plan refused" in a.why and "10 joint states" in a.why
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


def test_a_joint_lasso_of_a_safe_task_is_proved(pair):
    """A safe task on a dependency cycle: a joint lasso (no horizon) proved, as the oracle
    says (a cycle inside the band reachable inside it); replayed for 60 steps."""
    from symabs.apps.synthesis_loop import simulate

    spec, cert = pair
    D = cert.design
    band = _cells(D, 6, 14)
    tasks = _tasks(spec, {"regions": {"band": {"box": [[6, 14]]}}, "1": {"safe": "band"}})
    res = synthesize(cert, tasks, horizon=4)
    a = res.agents["1"]
    assert a.mode == "cooperative" and "cycle" in a.why and a.plan["status"] == "found"
    init, succ = _joint_graph(D, lambda q, x: 0)

    def ok(n):
        return n[0] in band

    want = ok(init) and any(n in _reach(succ, n, ok) for n in _reach(succ, init, ok) | {init})
    assert want and a.status is Status.PROVED and res.exit_code == 0
    cells = [c[0] for c in a.plan["lasso"]["prefix"] + a.plan["lasso"]["cycle"]]
    assert all(c in band for c in cells)
    assert "2" in res.header["free_lassos"]  # agent 2's cells for ever, from the joint plan
    sim = simulate(cert, tasks, res.header, res.controllers, steps=60)
    assert sim.violations == 0 and sim.agents["1"]["met"] and len(sim.steps) == 60


TRIPLE = """
[system]
dimension = 1
workspace = [[0, 20]]
[agents]
1 = { neighbors = [2, 3], dynamics = "tanh(x2 - x1) + tanh(x3 - x1)" }
2 = { neighbors = [1], dynamics = "tanh(x1 - x2)" }
3 = { neighbors = [], dynamics = "0" }
[bounds]
M = 2
L1 = 2
L2 = 2
vmax = 1
[design]
m = 1
lambda_low = "2/5"
lambda_high = "9/10"
cbar = "1/2"
[scenario]
initial = { 1 = [8], 2 = [12], 3 = [10] }
horizon = 2
exogenous = { 3 = [0] }
"""


def test_a_joint_lasso_with_two_forever_tasks_and_a_beacon():
    """The cycle {1, 2} sees a beacon at rest (agent 3, outside the cycle): one joint lasso
    decides agent 1's safe and agent 2's reach-and-stay at once; every step of it is a
    transition of both TS_i (checked here with ``post``), and agent 1 rests on the beacon's
    premise."""
    spec = parse_spec(TRIPLE, "triple.toml")
    cert = verify(spec, falsify=False)
    D = cert.design
    band = _cells(D, 6, 14)
    raw = {
        "regions": {"band": {"box": [[6, 14]]}},
        "1": {"safe": "band"},
        "2": {"reach_and_stay": "band"},
    }
    res = synthesize(cert, _tasks(spec, raw))
    a1, a2 = res.agents["1"], res.agents["2"]
    assert a1.status is Status.PROVED and a2.status is Status.PROVED and res.exit_code == 0
    assert "lasso" in a1.why and "synthesis.exogenous.1.3" in a1.rests_on
    runs = {}
    for a, s in (("1", a1), ("2", a2)):
        x = s.plan["lasso"]
        runs[a] = [c[0] for c in x["prefix"] + x["cycle"]] + [x["cycle"][0][0]]
        assert len(x["prefix"]) == len(a1.plan["lasso"]["prefix"])  # one joint lasso
    beacon = int(D.grid.cell_of([10.0])[0])
    ab1, ab2 = AgentAbstraction(D, "1"), AgentAbstraction(D, "2")
    for t in range(len(runs["1"]) - 1):
        x, y = runs["1"][t], runs["2"][t]
        assert [runs["1"][t + 1]] in ab1.post([[x], [y], [beacon]]).successors
        assert [runs["2"][t + 1]] in ab2.post([[y], [x]]).successors
    assert all(c in band for c in runs["1"])
    n = len(a2.plan["lasso"]["cycle"])
    assert all(c in band for c in runs["2"][-n - 1 :])
