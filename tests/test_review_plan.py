"""Review of ``symabs plan`` (issue 25 item 1, issue 24 item 3): a goal is reached *and kept*
unless the task says ``reach_only`` (symabs.spec.tasks), so ``reached`` (exit 0) means that
at the plan's last step every agent with a task is in its goal, and the simulated closed loop
(Proposition 3.18, discrete:transitions:result) ends inside every kept goal region.

The oracles are written here: a point lies in a goal region by exact rational tests of the
float states (a box: its bounds; a ball: the squared distance), and the goal's cells are
those whose closed box lies inside the region (Definition 3.1's cells, checked corner by
corner), independent of ``Region.mask``."""

from __future__ import annotations

import itertools
import json
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest

from symabs.apps.planner import load_plan_spec, plan
from symabs.certify.verify import verify
from symabs.cli.main import main
from symabs.engine.transys import AgentAbstraction
from symabs.spec.tasks import ObjectiveKind, parse_tasks

EX = Path(__file__).resolve().parent.parent / "examples"


def _in_goal(region, x) -> bool:
    """Exact: the point x (floats read as the rationals they are) lies in the closed region."""
    p = [Fraction(float(v)) for v in x]
    if region.kind == "box":
        return all(a <= v <= b for v, (a, b) in zip(p, region.box, strict=True))
    assert region.kind == "ball"
    return sum((v - c) ** 2 for v, c in zip(p, region.center, strict=True)) <= region.radius**2


def _cell_in_goal(grid, region, cell) -> bool:
    """Exact: every corner of the closed cell lies in the region (box or ball: convex)."""
    lo, hi = grid.box(list(cell))
    return all(_in_goal_exact(region, q) for q in itertools.product(*zip(lo, hi, strict=True)))


def _in_goal_exact(region, q) -> bool:
    if region.kind == "box":
        return all(a <= v <= b for v, (a, b) in zip(q, region.box, strict=True))
    return sum((v - c) ** 2 for v, c in zip(q, region.center, strict=True)) <= region.radius**2


def _ends(res) -> dict[str, list[float]]:
    return res.steps[-1].result.end if res.steps else res.initial


def _check_truth(res, tasks) -> None:
    """``reached`` exactly when every kept goal holds the simulated end state; an agent's
    ``reached`` exactly when its end state is in its goal (kept goals)."""
    end = _ends(res)
    inside = {i: _in_goal(t.regions[-1], end[i]) for i, t in tasks.agents.items()}
    for i, t in tasks.agents.items():
        o = res.agents[i]
        assert o.end_in_goal == inside[i], i
        if t.objective.kind is ObjectiveKind.REACH_AND_STAY and o.status != "infeasible":
            assert (o.status == "reached") == inside[i], (i, o.status, end[i])
    assert (res.status == "reached") == all(
        inside[i] or res.agents[i].status == "reached"  # reach-only: visited is enough
        for i in tasks.agents
    )
    if res.status == "reached":
        kept = [i for i, t in tasks.agents.items() if t.objective.kind is not ObjectiveKind.REACH]
        assert res.exit_code == 0 and all(inside[i] for i in kept)


def _check_hold(res, cert, tasks) -> None:
    """An agent in its kept goal (no waypoints, no min_distance) takes a successor inside the
    goal whenever Post_i of its configuration has one (the engine's Post, the goal's cells by
    the oracle above)."""
    grid = cert.design.grid
    for i, t in tasks.agents.items():
        if t.waypoints or t.objective.kind is not ObjectiveKind.REACH_AND_STAY:
            continue
        ab = AgentAbstraction(cert.design, i)
        for s in res.steps:
            if not _cell_in_goal(grid, t.goal, s.cells[i]):
                continue
            post = ab.post([s.cells[a] for a in ab.order]).successors
            if any(_cell_in_goal(grid, t.goal, c) for c in post):
                assert _cell_in_goal(grid, t.goal, s.chosen[i]), (i, s.k, s.chosen[i])


@pytest.fixture(scope="module")
def line1d():
    spec, tasks = load_plan_spec(EX / "line1d.toml")
    cert = verify(spec, falsify=False)
    return spec, tasks, cert, plan(cert, tasks)


def test_line1d_goal_left_is_not_reached(line1d):
    """The reviewer's repro: agent 4 was "reached" (exit 0) and ended at x = 3.243, outside
    [3.5, 3.7].  Its drift tanh(x3 - x4) ~ -1 moves it at least one cell per step to the
    left, so it cannot stay: the plan gives up (exit 3) and says agent 4 left its goal."""
    spec, tasks, cert, res = line1d
    assert all(t.objective.kind is ObjectiveKind.REACH_AND_STAY for t in tasks.agents.values())
    assert res.status == "gave_up" and res.exit_code == 3
    a4 = res.agents["4"]
    assert a4.status == "gave_up" and a4.left_goal and a4.end_in_goal is False
    assert "left its goal" in a4.reason and a4.keeps_goal
    assert _ends(res)["4"][0] < 3.5
    assert res.agents["1"].status == "reached" and res.agents["1"].end_in_goal
    _check_truth(res, tasks)
    _check_hold(res, cert, tasks)


def test_line1d_reach_only_is_visited(line1d):
    """With ``reach_only = true`` a goal is only visited: the old meaning, said as such."""
    spec, tasks, cert, _ = line1d
    raw = {i: {**t.to_json(), "reach_only": True} for i, t in tasks.agents.items()}
    t2 = parse_tasks(raw, list(spec.agents), 1, spec.system.workspace)
    res = plan(cert, t2)
    assert res.status == "reached" and res.exit_code == 0
    assert not res.agents["4"].keeps_goal and res.agents["4"].reached_step is not None
    _check_truth(res, t2)


@pytest.mark.slow
def test_section6_kept_goals_tell_the_truth(tmp_path):
    """examples/section6_plan.toml with kept goals (its ``reach_only`` lines removed): agent 4
    was "reached" at step 4 and ended 1.38 from its goal centre (radius 1).  Now every agent's
    status agrees with its simulated end state, and the plan is ``reached`` only if all of
    them end inside."""
    text = (EX / "section6_plan.toml").read_text(encoding="utf-8")
    assert text.count("reach_only = true\n") == 3
    kept = tmp_path / "section6_kept.toml"
    kept.write_text(text.replace("reach_only = true\n", ""), encoding="utf-8")
    spec, tasks = load_plan_spec(kept)
    cert = verify(spec, falsify=False)
    res = plan(cert, tasks)
    _check_truth(res, tasks)
    _check_hold(res, cert, tasks)
    c, r = tasks.agents["4"].goal.center, tasks.agents["4"].goal.radius
    d = np.hypot(*(np.array(_ends(res)["4"]) - np.array([float(v) for v in c])))
    assert (res.agents["4"].status == "reached") == (d <= float(r))
    assert res.status != "reached" or d <= float(r)


def test_leader3d_reached_and_kept():
    """A plan that reaches: every agent ends inside its goal, checked by the oracle."""
    spec, tasks = load_plan_spec(EX / "leader3d.toml")
    cert = verify(spec, falsify=False)
    res = plan(cert, tasks, cl_steps=16)
    assert res.status == "reached" and res.exit_code == 0
    _check_truth(res, tasks)
    for i, t in tasks.agents.items():  # inside at every sample time from its reached step on
        k0 = res.agents[i].reached_step
        for s in res.steps[k0:]:
            assert _in_goal(t.goal, s.result.end[i]), (i, s.k)


def test_cli_line1d_exit_3_and_plan_json_says_why(tmp_path, capsys):
    code = main(["plan", str(EX / "line1d.toml"), "--out", str(tmp_path), "--figures", "none"])
    out = capsys.readouterr().out
    assert code == 3 and "plan: gave_up" in out
    js = json.loads((tmp_path / "plan.json").read_text())
    a4 = js["agents"]["4"]
    assert js["status"] == "gave_up" and a4["status"] == "gave_up" and a4["left_goal"]
    assert a4["keeps_goal"] is True and a4["end_in_goal"] is False
    assert js["agents"]["1"]["end_in_goal"] is True


# -- item 2: plans with zero steps draw (plan.png and plan.gif), never exit 4 ------------------
def _with_obstacle(tmp_path: Path, name: str, obstacle: str) -> Path:
    text = (EX / name).read_text()
    head, sep, tail = text.partition("\n[tasks]")
    assert sep, name
    first, _, rest = tail.partition("\n")
    out = tmp_path / name
    if rest.startswith("obstacles = ["):  # add to the shared obstacles
        rest = rest.replace("obstacles = [", f"obstacles = [{obstacle}, ", 1)
    else:
        rest = f"obstacles = [{obstacle}]\n{rest}"
    out.write_text(f"{head}{sep}{first}\n{rest}")
    return out


@pytest.mark.parametrize(
    "name, obstacle",
    [
        ("line1d.toml", "{ box = [[-3.5, -2]] }"),  # the reviewer's repro
        ("section6_plan.toml", '{ center = ["4.5", "-2.5"], radius = "1.5" }'),  # over goal 1
    ],
)
def test_infeasible_plan_draws_every_figure(tmp_path, capsys, name, obstacle):
    """An obstacle over agent 1's goal: proved infeasible (exit 1) before any step; ``--figures
    all`` draws plan.png and plan.gif (it was IndexError, exit 4) and neither says a closed
    loop was simulated; the goal is drawn and labelled infeasible."""
    from matplotlib.figure import Figure

    from symabs import plot

    spec_path = _with_obstacle(tmp_path, name, obstacle)
    out = tmp_path / "o"
    code = main(["plan", str(spec_path), "--out", str(out), "--figures", "all", "--no-falsify"])
    stdout = capsys.readouterr().out
    assert code == 1, stdout
    assert sorted(p.name for p in out.iterdir()) == ["plan.gif", "plan.json", "plan.png"]
    assert "closed loop simulated" not in stdout and "before any step" in stdout
    js = json.loads((out / "plan.json").read_text())
    assert js["status"] == "infeasible" and js["steps_taken"] == 0
    assert js["agents"]["1"]["status"] == "infeasible"
    spec, tasks = load_plan_spec(spec_path)
    res = plan(verify(spec, falsify=False), tasks)
    fig = plot.plan_figure(res)
    title = fig._suptitle.get_text()
    assert "infeasible before any step" in title and "no closed loop simulated" in title
    texts = {t.get_text() for a in fig.axes for t in a.texts}
    assert "goal 1 (infeasible)" in texts
    anim = plot.plan_animation(res, tmp_path / "a.gif")
    assert isinstance(anim, Figure) and (tmp_path / "a.gif").stat().st_size > 0
    assert "no closed loop simulated" in anim.axes[0].get_title()
