"""Cooperative synthesis (symabs.synthesis.cooperative) against an independent breadth-first
search over (step, cell) written here, on the 1-D example; the AUTO mode's choices, the
refusal with an estimate, the min_distance coverage and the CLI's bad input (exit 2,
nothing written)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from inprocess import cli

from symabs.apps.planner import load_plan_spec
from symabs.certify.verify import verify
from symabs.core.status import Status
from symabs.engine.transys import AgentAbstraction
from symabs.spec.tasks import SynthesisMode, parse_tasks
from symabs.synthesis.synthesize import synthesize

EX = Path(__file__).resolve().parent.parent / "examples"


@pytest.fixture(scope="module")
def safe1d():
    spec, tasks = load_plan_spec(EX / "synthesis_1d_safe.toml")
    return spec, tasks, verify(spec, falsify=False)


def _tasks(spec, raw):
    return parse_tasks(raw, list(spec.agents), 1, spec.system.workspace)


def _bfs(ab, start, beacon, target, K):
    """Least steps to a target cell on TS_1 with the beacon's cell fixed (it is at rest)."""
    frontier, seen = {start}, {start}
    for t in range(K + 1):
        if frontier & target:
            return t
        nxt = set()
        for c in frontier:
            nxt |= {s[0] for s in ab.post([[c], [beacon]]).successors}
        frontier = nxt
        seen |= nxt
    return None


@pytest.mark.parametrize("box, K", [([[11, 12]], 30), ([[3, 4]], 30), ([[3, 4]], 4)])
def test_cooperative_reach_is_the_shortest_path(safe1d, box, K):
    spec, _, cert = safe1d
    tasks = _tasks(spec, {"regions": {"goal": {"box": box}}, "1": {"reach": "goal"}})
    res = synthesize(cert, tasks, SynthesisMode.COOPERATIVE, horizon=K)
    a = res.agents["1"]
    ab = AgentAbstraction(cert.design, "1")
    g = cert.design.grid
    lo, h = g.lo[0], g.h[0]
    target = {
        k for k in range(g.n_cells) if box[0][0] <= lo + k * h and lo + (k + 1) * h <= box[0][1]
    }
    start, beacon = g.cell_of(np.array([8.0]))[0], g.cell_of(np.array([10.0]))[0]
    want = _bfs(ab, int(start), int(beacon), target, K)
    if want is None:
        assert a.status is Status.REFUTED and a.winning_initial is False
        assert res.exit_code == 1
        return
    assert a.status is Status.PROVED and a.plan["value"] == want
    cells = [c[0] for c in a.plan["cells"]]
    assert len(cells) == K + 1 and cells[want] in target
    for c, d in zip(cells, cells[1:], strict=False):  # every step a transition of TS_1
        assert [d] in ab.post([[c], [int(beacon)]]).successors


def test_auto_picks_cooperative_when_dependencies_are_known(safe1d):
    spec, tasks, cert = safe1d
    res = synthesize(cert, tasks)  # agent 2 is exogenous: known cells
    assert res.agents["1"].mode == "robust"  # the task says mode = "robust"
    free = _tasks(spec, {"regions": {"goal": {"box": [[9, 10]]}}, "1": {"reach": "goal"}})
    res = synthesize(cert, free, horizon=30)
    assert res.agents["1"].mode == "cooperative" and res.agents["1"].status is Status.PROVED
    # a task that must hold forever, the beacon at rest (a lasso of period 1): a lasso plan
    # (no horizon), proved as its robust game is
    safe = _tasks(spec, {"regions": {"band": {"box": [[6, 14]]}}, "1": {"safe": "band"}})
    res = synthesize(cert, safe)
    assert res.agents["1"].mode == "cooperative" and "lasso" in res.agents["1"].why
    assert res.agents["1"].status is Status.PROVED and res.agents["1"].plan["lasso"]
    res = synthesize(cert, safe, SynthesisMode.ROBUST)
    assert res.agents["1"].status is Status.PROVED


def test_refusal_over_the_memory_budget_is_unknown(safe1d):
    spec, tasks, cert = safe1d
    res = synthesize(cert, tasks, memory_limit=1000)
    a = res.agents["1"]
    assert a.status is Status.UNKNOWN and res.exit_code == 3
    assert "refused" in a.reason and "about" in a.reason
    js = res.to_json()["agents"]["1"]
    assert js["mode_why"] and "agent.1.planning" in js["rests_on"]


def test_min_distance_between_unwatched_agents_is_not_guaranteed(safe1d):
    spec, _, cert = safe1d
    tasks = _tasks(
        spec,
        {
            "min_distance": "1/10",
            "regions": {"band": {"box": [[6, 14]]}},
            "1": {"safe": "band", "mode": "robust"},
        },
    )
    res = synthesize(cert, tasks)
    assert res.obligation("synthesis.composition").status is Status.PROVED  # 1 watches 2
    assert res.exit_code == 0


def test_cli_bad_input_writes_nothing(tmp_path):
    bad = (EX / "synthesis_1d_safe.toml").read_text().replace('safe = "band"', 'safe = "nowhere"')
    path = tmp_path / "bad.toml"
    path.write_text(bad)
    out = tmp_path / "out"
    code, stdout, err = cli("synthesize", str(path), "--out", str(out), "--no-falsify")
    assert code == 2 and "tasks.1.safe" in err and not out.exists()
    code, stdout, err = cli(
        "synthesize", str(EX / "synthesis_1d_safe.toml"), "--out", str(out), "--agent", "7"
    )
    assert code == 2 and not out.exists()
    code, stdout, err = cli(
        "simulate", str(EX / "synthesis_1d_safe.toml"), "--controller", str(tmp_path)
    )
    assert code == 2 and "controller" in err


@pytest.mark.slow
def test_formation20_robust_games(tmp_path):
    """The ring is a dependency cycle: every agent gets a robust game (21 x 21 cells, its
    predecessor's envelope); every game is lost and no contract can win it (exit 1,
    tests/test_synthesis_contracts.py)."""
    code, stdout, err = cli(
        "synthesize",
        str(EX / "formation20_synthesis.toml"),
        "--out",
        str(tmp_path),
        "--no-falsify",
        "--no-plot",
        "--json",
    )
    assert code == 1, err
    import json

    js = json.loads((tmp_path / "synthesis.json").read_text())
    assert len(js["agents"]) == 20
    assert all(a["mode"] == "robust" and a["status"] == "refuted" for a in js["agents"].values())
    assert all(a["game_states"] == 2 * 441**2 for a in js["agents"].values())


# -- the bounded dynamic programme against enumerating every path --------------------------------
from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from symabs.synthesis.cooperative import solve_layers  # noqa: E402
from symabs.synthesis.objectives import Acceptance  # noqa: E402


@st.composite
def layered(draw):
    K = draw(st.integers(1, 5))
    nq = draw(st.integers(1, 3))
    sizes = [1] + [draw(st.integers(1, 4)) for _ in range(K)]
    csr = []
    for t in range(K):
        succ = st.sets(st.integers(0, sizes[t + 1] - 1), min_size=1, max_size=3)
        rows = [sorted(draw(succ)) for _ in range(sizes[t])]
        indptr = np.concatenate([[0], np.cumsum([len(r) for r in rows])]).astype(np.int64)
        idx = np.array([x for r in rows for x in r], dtype=np.int64)
        csr.append((indptr, idx))
    post = [
        np.array([[draw(st.integers(0, nq - 1)) for _ in range(n)] for _ in range(nq)])
        for n in sizes
    ]
    ok = [np.array([draw(st.integers(0, 11)) > 0 for _ in range(n)]) for n in sizes]
    acc = np.array([draw(st.booleans()) for _ in range(nq)])
    acc[draw(st.integers(0, nq - 1))] = True
    return K, csr, post, ok, acc, draw(st.sampled_from(list(Acceptance)))


def _paths(K, csr):
    def go(t, node):
        if t == K:
            yield [node]
            return
        ip, ix = csr[t]
        for nxt in ix[ip[node] : ip[node + 1]]:
            for rest in go(t + 1, int(nxt)):
                yield [node, *rest]

    yield from go(0, 0)


def _score(acceptance, path, post, ok, acc, q0):
    """The bounded value of one path (None: it fails), and its automaton states."""
    q, flags, qs = q0, [], [q0]
    for t, node in enumerate(path):
        if not ok[t][node]:
            return None, qs
        p = int(post[t][q, node])
        flags.append(bool(acc[p]))
        q = p
        qs.append(q)
    if acceptance is Acceptance.REACH:
        return (flags.index(True) if any(flags) else None), qs
    if acceptance is Acceptance.SAFE:
        return (0 if all(flags) else None), qs
    if acceptance is Acceptance.CO_BUCHI:
        entry = [t for t in range(len(flags)) if all(flags[t:])]
        return (entry[0] if entry else None), qs
    return (sum(flags) if any(flags) else None), qs


@pytest.mark.slow  # issue 27 item 5: 5-12 s on the loaded 2-core machine
@settings(max_examples=600, deadline=None)
@given(layered())
def test_bounded_objectives_against_every_path(case):
    K, csr, post, ok, acc, acceptance = case
    v0, path, qs, _ = solve_layers(acceptance, csr, post, ok, acc, 0)
    scores = [
        s for p in _paths(K, csr) if (s := _score(acceptance, p, post, ok, acc, 0)[0]) is not None
    ]
    if not scores:
        assert path is None
        return
    best = max(scores) if acceptance is Acceptance.BUCHI else min(scores)
    assert v0 == best
    got, states = _score(acceptance, path, post, ok, acc, 0)
    assert len(path) == K + 1 and got == best  # the extracted path attains the optimum
    assert states[:-1] == qs


def test_cli_json_summary_says_why_and_what_it_rests_on(tmp_path):
    import json

    code, stdout, err = cli(
        "synthesize",
        str(EX / "synthesis_1d_safe.toml"),
        "--out",
        str(tmp_path / "o"),
        "--no-falsify",
        "--no-simulate",
        "--json",
    )
    assert code == 0, err
    a = json.loads(stdout)["agents"]["1"]
    assert a["mode_why"] == "requested" and "agent.1.planning" in a["rests_on"]
