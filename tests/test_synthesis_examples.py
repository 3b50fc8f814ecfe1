"""The synthesis examples (examples/*synthesis*.toml) end to end: ``symabs synthesize`` and
``symabs simulate`` exit codes, and the winning domains against expectations derived by hand
or checked here independently (closure of the winning domain under the game's moves, with
the landings computed in the test)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from inprocess import cli

from symabs.apps.planner import load_plan_spec
from symabs.certify.verify import verify
from symabs.engine.transys import AgentAbstraction
from symabs.synthesis import kernels
from symabs.synthesis.envelopes import exogenous_envelope
from symabs.synthesis.game import RobustGame, own_successor_offsets
from symabs.synthesis.objectives import compile_objective

ROOT = Path(__file__).resolve().parent.parent
EX = ROOT / "examples"


def _synth(tmp_path, name, *extra):
    out = tmp_path / name
    code, stdout, err = cli("synthesize", str(EX / f"{name}.toml"), "--out", str(out), *extra)
    return code, out, stdout, err


def test_1d_unreachable_goal_is_proved_lost(tmp_path):
    code, out, stdout, err = _synth(tmp_path, "synthesis_1d_unreachable", "--no-falsify")
    assert code == 1, err
    js = json.loads((out / "synthesis.json").read_text())
    a = js["agents"]["1"]
    assert a["status"] == "refuted" and a["winning_from_initial"] is False
    assert "synthesis.composition" in a["rests_on"]
    assert {p.name for p in out.iterdir()} >= {
        "controller.npz",
        "controller.json",
        "synthesis.json",
        "winning.png",
    }
    # by hand: f_1 = 1 drifts right faster than r_1 lets it steer (every successor offset
    # of every pattern is >= 0), so exactly the configurations whose own cell lies inside
    # [0, 2] win (they are in the target already)
    spec, tasks = load_plan_spec(EX / "synthesis_1d_unreachable.toml")
    D = verify(spec, falsify=False).design
    ab = AgentAbstraction(D, "1")
    off, cnt = own_successor_offsets(ab)
    live = np.arange(off.shape[1])[None, :] < cnt[:, None]
    assert off[..., 0][live].min() >= 0
    with np.load(out / "controller.npz") as z:
        rank = z["rank_1"]
    N = D.grid.n_cells
    h = D.grid.h[0]
    inside = np.array([D.grid.lo[0] + (k + 1) * h <= 2 for k in range(N)])
    win0 = (rank[0] >= 0).reshape(N, N)
    assert np.array_equal(win0, np.repeat(inside[:, None], N, axis=1))


@pytest.mark.slow  # issue 27 item 5: 5-12 s on the loaded 2-core machine
def test_1d_safe_holds_forever_and_in_simulation(tmp_path):
    code, out, stdout, err = _synth(tmp_path, "synthesis_1d_safe", "--no-falsify")
    assert code == 0, err
    js = json.loads((out / "synthesis.json").read_text())
    assert js["agents"]["1"]["status"] == "proved"
    spec, tasks = load_plan_spec(EX / "synthesis_1d_safe.toml")
    D = verify(spec, falsify=False).design
    ab = AgentAbstraction(D, "1")
    with np.load(out / "controller.npz") as z:
        win = z["rank_1"][0] >= 0
    N = D.grid.n_cells
    lo, h = D.grid.lo[0], D.grid.h[0]
    band = np.array([6 <= lo + k * h and lo + (k + 1) * h <= 14 for k in range(N)])
    W = win.reshape(N, N)
    assert not W[~band].any()  # only cells inside the band win
    # closure, independently (600 winning configurations drawn at random): each has a
    # successor in Post_1 whose every landing of agent 2 (the prescribed stencil: at rest,
    # its own cell) wins
    stencil = exogenous_envelope(D, "2", "1", [0], False).offsets[:, 0]
    assert stencil.tolist() == [0]
    rng = np.random.default_rng(1)
    won = np.argwhere(W)
    for i, j in won[rng.choice(len(won), size=min(len(won), 600), replace=False)].tolist():
        succ = ab.post([[i], [j]]).successors
        assert any(all(W[s[0], j + o] for o in stencil) for s in succ), (i, j)
    code, stdout, err = cli(
        "simulate",
        str(EX / "synthesis_1d_safe.toml"),
        "--controller",
        str(out),
        "--steps",
        "12",
        "--no-falsify",
        "--json",
    )
    assert code == 0, err
    sim = json.loads(stdout)
    assert sim["violations"] == 0 and sim["agents"]["1"]["met"]


def test_compiled_successor_table_equals_numpy(monkeypatch):
    """The numba successor table against the numpy path, on the 1-D game."""
    if not kernels.compiled():
        pytest.skip("numba is not installed")
    spec, tasks = load_plan_spec(EX / "synthesis_1d_safe.toml")
    D = verify(spec, falsify=False).design
    ab = AgentAbstraction(D, "1")
    aut = compile_objective(tasks.agents["1"].objective, tasks.regions)
    env = [exogenous_envelope(D, "2", "1", [0], False)]
    monkeypatch.setattr(kernels, "COMPILED_MIN_STATES", 10**12)
    slow = RobustGame.build(ab, env, aut, (), ()).successors
    monkeypatch.setattr(kernels, "COMPILED_MIN_STATES", 0)
    fast = RobustGame.build(ab, env, aut, (), ()).successors
    assert np.array_equal(slow, fast)


@pytest.mark.slow
def test_section6_synthesis_and_simulation(tmp_path):
    """Agent 1 robust reach-avoid against agent 2's envelope, agent 3 an LTL task and agent
    4 a patrol, cooperative after agent 3: agents 1 and 3 win their games, but agent 2 is
    exogenous, so their input bound rests on an unknown premise (synthesis.exogenous.i.2,
    docs/synthesis.md); agent 4's patrol (a task that must hold forever) is held within the
    horizon only (unknown, exit 3): no lasso plan, since agent 3's plan depends on agent 2,
    whose prescribed motion (-1, -4) is not periodic (it leaves the workspace at step 17);
    the closed loop replays them."""
    code, out, stdout, err = _synth(tmp_path, "section6_synthesis", "--no-falsify")
    assert code == 3, err
    js = json.loads((out / "synthesis.json").read_text())
    modes = {a: (s["mode"], s["status"]) for a, s in js["agents"].items()}
    assert js["agents"]["3"]["acceptance"] == "reach"  # !north U goal3 is co-safe
    assert modes == {  # 1 and 3 win, but rest on exogenous agent 2's unproved tube
        "1": ("robust", "unknown"),
        "3": ("cooperative", "unknown"),
        "4": ("cooperative", "unknown"),
    }
    assert js["agents"]["1"]["winning_from_initial"] is True
    assert js["agents"]["3"]["winning_from_initial"] is True
    premise = {o["id"]: o for o in js["obligations"]}
    for i in ("1", "3"):  # agent 2 is exogenous and a member of agents 1 and 3
        assert f"synthesis.exogenous.{i}.2" in js["agents"][i]["rests_on"]
        assert premise[f"synthesis.exogenous.{i}.2"]["status"] == "unknown"
    assert "may leave the tube" in premise["synthesis.exogenous.1.2"]["detail"]
    assert "synthesis.exogenous.1.2 unknown" in stdout
    assert "within the horizon" in js["agents"]["4"]["reason"]
    assert (  # why no lasso: the exact exit step of agent 2 (4 - 4 t < -10 from t = 51/14)
        "no lasso plan: agent 3's reach plan is bounded by the horizon: exogenous agent 2: its "
        "prescribed motion (-1, -4) is not periodic: it leaves the workspace at t = 17 dt = "
        "51/14" in js["agents"]["4"]["reason"]
    )
    assert js["agents"]["1"]["game_states"] == 3 * 1936**2
    code, stdout, err = cli(
        "simulate",
        str(EX / "section6_synthesis.toml"),
        "--controller",
        str(out),
        "--no-falsify",
        "--json",
    )
    assert code == 0, err
    sim = json.loads(stdout)
    assert sim["violations"] == 0 and all(a["met"] for a in sim["agents"].values())


def test_a_violation_in_the_simulated_closed_loop_is_exit_1(tmp_path, monkeypatch):
    """synthesize's one closed-loop run is a simulation, but a violation it sees (here one
    planted in the result of the real run) makes the exit code 1, never 0 (as ``run``)."""
    import dataclasses

    from symabs.apps import synthesis_loop

    real = synthesis_loop.simulate

    def one_violation(*args, **kwargs):
        return dataclasses.replace(real(*args, **kwargs), violations=1)

    monkeypatch.setattr(synthesis_loop, "simulate", one_violation)
    code, out, stdout, err = _synth(tmp_path, "synthesis_1d_safe", "--no-falsify")
    assert code == 1, err
    assert "VIOLATED (simulation): exit 1" in stdout
    assert json.loads((out / "synthesis.json").read_text())["status"] == "proved"  # the games
    monkeypatch.setattr(synthesis_loop, "simulate", real)
    code, _, stdout, err = _synth(tmp_path, "synthesis_1d_safe", "--no-falsify")
    assert code == 0 and "VIOLATED" not in stdout, err
