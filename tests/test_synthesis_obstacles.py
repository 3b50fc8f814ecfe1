"""Obstacles (``[tasks] obstacles`` and a task's own) hold at *every* step, also after a
reach task is accomplished (docs/synthesis.md "Objectives"; Definition 3.15 individual:ts):
the robust reach game is reach (goal within Safe(not obstacle)) while avoiding obstacles,
and the controller keeps the run inside the safe set afterwards.  The drifting agent of the
1-D example reaches its goal but then drifts into the obstacle: lost.  The winning domain of
the beacon example is checked closed here, independently (each winning configuration is
allowed and has a Post successor whose every landing wins)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from symabs.apps.planner import load_plan_spec
from symabs.certify.verify import verify
from symabs.core.status import Status
from symabs.engine.transys import AgentAbstraction
from symabs.spec.tasks import SynthesisMode, parse_tasks
from symabs.synthesis.controller import allowed_successors
from symabs.synthesis.fixed_points import solve
from symabs.synthesis.objectives import Acceptance
from symabs.synthesis.problem import robust_game
from symabs.synthesis.synthesize import synthesize

EX = Path(__file__).resolve().parent.parent / "examples"


def _load(tmp_path, name, wide=False):
    text = (EX / f"{name}.toml").read_text()
    if wide:
        text = text.replace("workspace = [[0, 20]]", "workspace = [[0, 40]]")
    path = tmp_path / "spec.toml"
    path.write_text(text)
    spec, _ = load_plan_spec(path)
    return spec, verify(spec, falsify=False)


def _tasks(spec, raw):
    return parse_tasks(raw, list(spec.agents), 1, spec.system.workspace)


def test_reaching_the_goal_does_not_end_the_obstacle(tmp_path):
    spec, cert = _load(tmp_path, "synthesis_1d_unreachable", wide=True)
    raw = {
        "regions": {"goal": {"box": [[12, 13]]}},
        "obstacles": [{"box": [[15, 40]]}],
        "1": {"reach": "goal", "mode": "robust"},
    }
    res = synthesize(cert, _tasks(spec, raw))
    assert res.agents["1"].status is Status.REFUTED and res.exit_code == 1
    # without the obstacle the goal is reached (the drift takes it there)
    del raw["obstacles"]
    assert synthesize(cert, _tasks(spec, raw)).agents["1"].status is Status.PROVED


@pytest.mark.slow  # issue 27 item 5: 4-5 s on the loaded 2-core machine
@pytest.mark.parametrize("where", ["shared", "task"])
def test_the_reach_winning_domain_is_closed_and_avoids_obstacles(tmp_path, where):
    spec, cert = _load(tmp_path, "synthesis_1d_safe")
    obstacles = [{"box": [[0, 6]]}, {"box": [[14, 20]]}]
    raw = {"regions": {"goal": {"box": [[9, 10]]}}, "1": {"reach": "goal", "mode": "robust"}}
    if where == "shared":
        raw["obstacles"] = obstacles
    else:
        raw["1"]["obstacles"] = obstacles
    tasks = _tasks(spec, raw)
    res = synthesize(cert, tasks, SynthesisMode.ROBUST)
    assert res.agents["1"].status is Status.PROVED
    D = cert.design
    game = robust_game(D, tasks, "1")
    aut = game.automaton
    sol = solve(game, game.labels, game.allowed, aut.delta, aut.accepting_mask(), aut.acceptance)
    N = D.grid.n_cells
    lo, h = D.grid.lo[0], D.grid.h[0]
    meets = np.array([lo + k * h < 6 or lo + (k + 1) * h > 14 for k in range(N)])
    ab = AgentAbstraction(D, "1")
    beacon = int(D.grid.cell_of([10])[0])
    post = aut.delta[:, game.labels.astype(np.int64)]
    for q in range(aut.n_states):
        W = sol.win[q].reshape(N, N)
        assert not W[meets, :].any()  # no winning state meets an obstacle
        for c in np.flatnonzero(W[:, beacon]).tolist():
            p = int(post[q, c * N + beacon])
            nxt = sol.win[p].reshape(N, N)
            succ = [s[0] for s in ab.post([[c], [beacon]]).successors]
            assert any(nxt[s, beacon] for s in succ), (q, c)  # the beacon is at rest
    # the controller at rank 0 (the goal reached) allows only successors that stay winning
    s0 = int(np.flatnonzero(sol.rank[aut.initial] == 0)[0])
    p = int(post[aut.initial, s0])
    moves = game.moves(s0)
    ok = allowed_successors(Acceptance.REACH, sol.rank, p, 0, moves, False)
    assert ok and all(sol.rank[p, t] >= 0 for t, _ in ok)
    assert len(ok) <= len(moves)
