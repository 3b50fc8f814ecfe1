"""Planning on TS_i (symabs.apps.planner, symabs.spec.tasks): both examples, with their goals made
``reach_only`` (visited; kept goals are tests/test_review_plan.py's), reach every goal, and every
executed step is checked against Definition 3.14 (conditionCC) by a simulation written HERE
from the paper's formulas -- the reference IVP of Definition 3.4 (Cases (i)/(ii)), the law
(feedback:ki) = (feedback:ki1) + (feedback:ki2) + (feedback:ki3:plan) with w_i of
(vector:wi), our own RK4 of the coupled closed loop -- not symabs.apps.closed_loop: each agent lands
in its chosen cell at dt with |k_i(t)| <= v_max (controler:consistency).  Also: choices lie
in the engine's Post_i, avoid obstacles (exact), visit waypoints in order; tasks validation
names the field; infeasible and gave-up outcomes."""

from __future__ import annotations

import json
import re
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest

from symabs.apps.planner import load_plan_spec, plan
from symabs.certify.verify import verify
from symabs.core.errors import SpecError
from symabs.engine.transys import AgentAbstraction
from symabs.spec.tasks import ObjectiveKind, Tasks, parse_tasks, split_tasks

EX = Path(__file__).resolve().parent.parent / "examples"
WS = ((Fraction(-10), Fraction(10)), (Fraction(-10), Fraction(10)))


# -- fixtures: the two examples, verified once, planned once ----------------------------------
def reach_only(tasks: Tasks, agents) -> Tasks:
    """The tasks with every goal ``reach_only = true`` (parsed again, as a user writes it)."""
    raw = {k: v for k, v in tasks.to_json().items() if k != "agents" and v is not None}
    raw |= {i: {**t.to_json(), "reach_only": True} for i, t in tasks.agents.items()}
    out = parse_tasks(raw, list(agents), 2, WS)
    assert all(t.objective.kind is ObjectiveKind.REACH for t in out.agents.values())
    return out


def _reach_only_case(name: str):
    """(spec, its tasks made reach-only, its certificate) of the example ``name``."""
    spec, tasks = load_plan_spec(EX / name)
    cert = verify(spec, falsify=False)
    return spec, reach_only(tasks, spec.agents), cert


@pytest.fixture(scope="module")
def s6():
    return _reach_only_case("section6_plan.toml")


@pytest.fixture(scope="module")
def s6_plan(s6):
    return plan(s6[2], s6[1])


@pytest.fixture(scope="module")
def f20():
    return _reach_only_case("formation20.toml")


@pytest.fixture(scope="module")
def f20_plan(f20):
    return plan(f20[2], f20[1], cl_steps=16)


# -- the independent check of Definition 3.14 ------------------------------------------------
def _sat(v, r):
    n = np.linalg.norm(v)
    return v if n < r else r * v / n


def _f(spec, i, pos):
    """f_i = sat(mean_j x_j - x_i, rho), 0 without neighbours (both examples' dynamics)."""
    nb = spec.agents[i].neighbors
    if not nb:
        return np.zeros(2)
    return _sat(np.mean([pos[j] for j in nb], axis=0) - pos[i], float(spec.parameters["rho"]))


def _dynamics_are_the_tested_ones(spec):
    for i, a in spec.agents.items():
        if not a.neighbors:
            assert a.dynamics.text.strip() == "0"
        else:
            (j,) = a.neighbors
            assert re.fullmatch(rf"sat\(x{j} - x{i}, rho\)", a.dynamics.text.strip())


def _layers(spec, i, m):
    """N_i^0, ..., N_i^{m+1} by definition (Section 2): shortest path lengths to i."""
    out, seen = [{i}], {i}
    for _ in range(m + 1):
        nxt = set().union(*(set(spec.agents[a].neighbors) for a in out[-1])) - seen
        out.append(nxt)
        seen |= nxt
    return out


def _reference(spec, i, m, xg, dt, n):
    """chi^[i] of Definition 3.4 at the half steps of an n-step RK4 on [0, dt]."""
    L = _layers(spec, i, m)
    members = sorted(set().union(*L[: m + 1]))
    moving = set().union(*L[:m]) if L[m + 1] else set(members)  # Case (ii) freezes N_i^m

    def F(X):
        return {a: _f(spec, a, X) if a in moving else np.zeros(2) for a in members}

    X = {a: np.array(xg[a], dtype=float) for a in members}
    traj = {a: [X[a]] for a in members}
    h = dt / n
    for _ in range(n):
        k1 = F(X)
        k2 = F({a: X[a] + h / 2 * k1[a] for a in members})
        k3 = F({a: X[a] + h / 2 * k2[a] for a in members})
        k4 = F({a: X[a] + h * k3[a] for a in members})
        mid = {a: X[a] + h * (5 * k1[a] + 4 * k2[a] + 4 * k3[a] - k4[a]) / 24 for a in members}
        X = {a: X[a] + h / 6 * (k1[a] + 2 * k2[a] + 2 * k3[a] + k4[a]) for a in members}
        for a in members:
            traj[a] += [mid[a], X[a]]
    return {a: np.array(v) for a, v in traj.items()}


def _check_definition_3_14(spec, D, step, exo, n=100):
    """Integrate the closed loop of all agents from the planner's start states and check
    (xi:in:finalcell) in the chosen cell and (controler:consistency)."""
    assert spec.design.zeta == "theorem"  # zeta_i = lambda_low (zeta:selection)
    dt, lam = float(D.dt), float(spec.design.lambda_low)
    vmax, m = float(spec.bounds.vmax), spec.design.m
    lo, h = np.array([float(x) for x in D.grid.lo]), np.array([float(x) for x in D.grid.h])
    x0 = {a: np.array(v) for a, v in step.result.start.items()}
    for a, x in x0.items():  # the recorded cells are the start states' cells
        assert np.floor((x - lo) / h).astype(int).tolist() == step.cells[a]
    centre = {a: lo + (np.array(c) + 0.5) * h for a, c in step.cells.items()}
    ref, w, xp = {}, {}, {}
    r_i = lam * vmax * dt  # (distance:r) with zeta_i = lambda_low
    for i, cell in step.chosen.items():
        ref[i] = _reference(spec, i, m, centre, dt, n)
        end = ref[i][i][-1]
        blo, bhi = lo + np.array(cell) * h, lo + (np.array(cell) + 1) * h
        xp[i] = np.clip(end, blo + 1e-9 * h, bhi - 1e-9 * h)  # a point of the chosen cell
        assert np.linalg.norm(xp[i] - end) <= r_i + 1e-9  # (planning:condition)
        w[i] = (xp[i] - end) / (lam * dt)  # (vector:wi), w_i in W = B(v_max) (set:W)
        assert np.linalg.norm(w[i]) <= vmax * (1 + 1e-9)
    ids = list(x0)
    worst = dict.fromkeys(step.chosen, 0.0)

    def rhs(s, X):  # s: half-step index of the references
        out = {}
        for a in ids:
            if a in exo:
                out[a] = exo[a]
                continue
            r = ref[a]
            est = {b: r[b][s] for b in [a, *spec.agents[a].neighbors]}
            k = _f(spec, a, est) - _f(spec, a, X) + (centre[a] - x0[a]) / dt + lam * w[a]
            worst[a] = max(worst[a], float(np.linalg.norm(k)))  # (feedback:ki)
            out[a] = _f(spec, a, X) + k
        return out

    X, hs = dict(x0), dt / n
    for s in range(n):
        k1 = rhs(2 * s, X)
        k2 = rhs(2 * s + 1, {a: X[a] + hs / 2 * k1[a] for a in ids})
        k3 = rhs(2 * s + 1, {a: X[a] + hs / 2 * k2[a] for a in ids})
        k4 = rhs(2 * s + 2, {a: X[a] + hs * k3[a] for a in ids})
        X = {a: X[a] + hs / 6 * (k1[a] + 2 * k2[a] + 2 * k3[a] + k4[a]) for a in ids}
    for i, cell in step.chosen.items():
        blo, bhi = lo + np.array(cell) * h, lo + (np.array(cell) + 1) * h
        assert np.all(X[i] >= blo) and np.all(X[i] <= bhi), (i, X[i], cell)  # xi:in:finalcell
        assert np.linalg.norm(X[i] - xp[i]) < 1e-7
        assert worst[i] <= vmax * (1 + 1e-9), (i, worst[i])  # (controler:consistency)
    return worst


def _cell_inside(grid, region, x):
    """Exact: the cell of point x lies inside the region (ball: its farthest corner)."""
    lo = [float(a) for a in grid.lo]
    cell = [int(np.floor((v - a) / float(h))) for v, a, h in zip(x, lo, grid.h, strict=True)]
    blo, bhi = grid.box(cell)
    if region.kind == "ball":
        far = [max(abs(a - c), abs(b - c)) for a, b, c in zip(blo, bhi, region.center, strict=True)]
        return sum(d * d for d in far) <= region.radius**2
    return all(qa <= a and b <= qb for a, b, (qa, qb) in zip(blo, bhi, region.box, strict=True))


def _box_meets(grid, cell, box):
    lo, hi = grid.box(cell)
    return all(a <= qb and qa <= b for a, b, (qa, qb) in zip(lo, hi, box, strict=True))


def _check_result(spec, D, res, tasks):
    assert res.status == "reached" and res.exit_code == 0
    exo = {a: np.array([float(v) for v in vel]) for a, vel in spec.scenario.exogenous.items()}
    vmax = float(spec.bounds.vmax)
    for step in res.steps:
        assert step.result.ok and all(step.result.landed.values())  # the engine's simulation
        assert max(step.result.max_v.values()) <= vmax * (1 + 1e-9)
        _check_definition_3_14(spec, D, step, exo)
        for i, cell in step.chosen.items():
            assert not any(
                _box_meets(D.grid, cell, o.box) for o in tasks.obstacles_for(i) if o.kind == "box"
            )
    for i, task in tasks.agents.items():  # waypoints in order, then the goal
        ends = [np.array(s.result.start[i]) for s in res.steps] + [
            np.array(res.steps[-1].result.end[i])
        ]
        t = 0
        for region in task.regions:
            while t < len(ends) and not _cell_inside(D.grid, region, ends[t]):
                t += 1
            assert t < len(ends), (i, region.field)
        assert res.agents[i].status == "reached" and res.agents[i].reached_step == t


# -- the examples ------------------------------------------------------------------------------
def test_section6_plan_reaches_every_goal_and_steps_satisfy_definition_3_14(s6, s6_plan):
    spec, tasks, cert = s6
    assert cert.exit_code == 0  # the example verifies
    _dynamics_are_the_tested_ones(spec)
    _check_result(spec, cert.design, s6_plan, tasks)
    assert s6_plan.agents["2"].status == "exogenous"


@pytest.mark.slow  # issue 27 item 5: 5-12 s on the loaded 2-core machine
def test_formation20_reaches_every_goal_and_steps_satisfy_definition_3_14(f20, f20_plan):
    spec, tasks, cert = f20
    assert cert.exit_code == 0 and len(spec.agents) == 20 and spec.design.m == 1
    _dynamics_are_the_tested_ones(spec)
    _check_result(spec, cert.design, f20_plan, tasks)
    assert all(s.min_distance_ok for s in f20_plan.steps)
    assert tasks.min_distance == Fraction(1, 10)


def test_choices_are_in_post_and_lower_the_cost(s6, s6_plan):
    spec, tasks, cert = s6
    abs_ = {i: AgentAbstraction(cert.design, i) for i in ("1", "3", "4")}
    for step in s6_plan.steps:
        for i, cell in step.chosen.items():
            cfg = [step.cells[a] for a in abs_[i].order]
            assert cell in abs_[i].post(cfg).successors  # Post_i(l_i; pr_i(l))
            before, after = step.cost[i]
            if s6_plan.agents[i].mode == "time-expanded" and np.isfinite(before) and before > 0:
                assert after == before - 1
    assert {s6_plan.agents[i].mode for i in "134"} == {"time-expanded", "neighbours frozen"}


def test_report_json(s6, s6_plan, tmp_path):
    js = json.loads(json.dumps(s6_plan.to_json()))
    assert js["status"] == "reached" and js["exit_code"] == 0 and js["all_landed"]
    assert js["certificate"]["rests_on"] == [
        "agent.1.planning",
        "agent.3.planning",
        "agent.4.planning",
    ]
    assert set(js["certificate"]["status"].values()) <= {"proved", "passed"}
    st = js["steps"][0]
    assert st["method"] == "simulation" and st["rests_on"] == js["certificate"]["rests_on"]
    assert set(st) >= {"cells", "chosen", "states_start", "states_end", "max_abs_v", "landed"}
    assert "time-expanded" in js["assumption"] and js["max_abs_v"] <= 5
    from symabs.plot import plan_animation, plan_figure

    fig = plan_figure(s6_plan, tmp_path / "plan.png")
    anim = plan_animation(s6_plan, tmp_path / "plan.gif", frames_per_step=1)
    assert (tmp_path / "plan.png").read_bytes()[:4] == b"\x89PNG"
    assert (tmp_path / "plan.gif").read_bytes()[:4] == b"GIF8"
    legend = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]  # tests/test_figures.py
    agents = [x.split(" (")[0] for x in legend][: len(s6_plan.initial)]
    assert agents == [f"agent {i}" for i in s6_plan.initial]
    assert "agent 4 (reached: goal visited at step 4, reach only)" in legend  # reach_only tasks
    assert {t.get_text() for t in anim.axes[0].texts} >= set(s6_plan.initial)


# -- tasks: validation names the field --------------------------------------------------------
@pytest.mark.parametrize(
    ("raw", "field"),
    [
        ({"1": {}}, "tasks.1.goal"),
        ({"1": {"goal": {"box": [[1, 0], [0, 1]]}}}, "tasks.1.goal.box[0]"),
        ({"1": {"goal": {"center": [0], "radius": 1}}}, "tasks.1.goal.center"),
        ({"3": {"goal": {"center": [0, 0], "radius": -1}}}, "tasks.3.goal.radius"),
        ({"1": {"goal": {"center": [0, 0], "radius": "x"}}}, "tasks.1.goal.radius"),
        ({"1": {"goal": {"center": [50, 50], "radius": 1}}}, "tasks.1.goal"),
        ({"1": {"goal": [[1, 2], [3]]}}, "tasks.1.goal[1]"),
        ({"1": {"goal": {"box": [[0, 1], [0, 1]]}, "speed": 3}}, "tasks.1.speed"),
        (
            {"1": {"goal": {"box": [[0, 1], [0, 1]]}, "waypoints": [{"radius": 1}]}},
            "tasks.1.waypoints[0]",
        ),
        ({"1": {"goal": {"box": [[0, 1], [0, 1]]}}, "obstacles": [[[1, 1]]]}, "tasks.obstacles[0]"),
        ({"1": {"goal": {"box": [[0, 1], [0, 1]]}}, "min_distance": 0}, "tasks.min_distance"),
        ({"9": {"goal": {"box": [[0, 1], [0, 1]]}}}, "tasks.9"),
        ({"min_distance": 1}, "tasks"),
    ],
)
def test_tasks_validation_names_the_field(raw, field):
    with pytest.raises(SpecError) as exc:
        parse_tasks(raw, ["1", "2", "3", "4"], 2, WS)
    assert exc.value.field == field


def test_tasks_are_exact_and_regions_select_cells_exactly(s6):
    text = (EX / "section6_plan.toml").read_text()
    spec_text, raw = split_tasks(text)
    assert "[tasks" not in spec_text and raw["1"]["goal"]["center"] == ["4.5", "-2.5"]
    t = parse_tasks({"1": {"goal": {"center": ["0.5", 0], "radius": "0.4"}}}, ["1"], 2, WS)
    assert t.agents["1"].goal.center == (Fraction(1, 2), 0) and t.agents[
        "1"
    ].goal.radius == Fraction(2, 5)
    grid = s6[2].design.grid
    goal = s6[1].agents["1"].goal
    inside, meets = goal.mask(grid, "inside"), goal.mask(grid, "meets")
    c, r2 = goal.center, goal.radius**2
    for k in range(grid.n_cells):
        lo, hi = grid.box(grid.unravel(np.array([k]))[0].tolist())
        far = sum(max(abs(a - x), abs(b - x)) ** 2 for a, b, x in zip(lo, hi, c, strict=True))
        near = sum(max(a - x, x - b, 0) ** 2 for a, b, x in zip(lo, hi, c, strict=True))
        assert inside[k] == (far <= r2) and meets[k] == (near <= r2)
    with pytest.raises(SpecError) as exc:  # listed cells are checked against the grid
        parse_tasks({"1": {"goal": [[50, 1]]}}, ["1"], 2, WS).agents["1"].goal.mask(grid, "inside")
    assert exc.value.field == "tasks.1.goal"


# -- outcomes: infeasible (proved), gave up ---------------------------------------------------
def _tasks(raw):
    return parse_tasks(raw, ["1", "2", "3", "4"], 2, WS)


def test_goal_inside_an_obstacle_is_infeasible(s6):
    res = plan(
        s6[2],
        _tasks(
            {
                "1": {"goal": {"center": [5, 5], "radius": 1}},
                "obstacles": [{"box": [[3, 7], [3, 7]]}],
            }
        ),
    )
    assert res.status == "infeasible" and res.exit_code == 1 and not res.steps
    assert res.agents["1"].status == "infeasible" and "obstacle" in res.agents["1"].reason


@pytest.mark.parametrize("agent", ["3", "4"])  # time-expanded and neighbours-frozen agents
def test_walled_goal_is_infeasible(s6, agent):
    wall = [{"box": [[4, 10], [4, 7]]}, {"box": [[4, 7], [4, 10]]}]  # 3 > M dt + r_i thick
    res = plan(s6[2], _tasks({agent: {"goal": {"box": [[8, 10], [8, 10]]}}, "obstacles": wall}))
    assert res.status == "infeasible" and res.exit_code == 1
    assert (
        res.agents[agent].reason == "goal not reachable" and "bounds.M" in res.agents[agent].proof
    )


def test_min_distance_blocking_at_step_0_is_infeasible(s6):
    res = plan(s6[2], _tasks({"1": {"goal": {"center": [5, 1], "radius": 1}}, "min_distance": 30}))
    assert res.status == "infeasible" and res.agents["1"].reason == "a neighbour blocks"


def test_too_short_horizon_gives_up(s6):
    res = plan(s6[2], s6[1], horizon=3)  # proved too short for the time-expanded agents
    assert res.status == "gave_up" and res.exit_code == 3
    assert res.agents["1"].reason == "horizon too short"
    res = plan(s6[2], _tasks({"4": s6[1].agents["4"].to_json()}), horizon=2)
    assert res.status == "gave_up" and res.exit_code == 3 and len(res.steps) == 2
    assert res.agents["4"].reason == "horizon exhausted" and res.agents["4"].status == "gave_up"


def test_exogenous_agent_cannot_have_a_task(s6):
    with pytest.raises(SpecError) as exc:
        plan(s6[2], _tasks({"2": {"goal": {"center": [0, 0], "radius": 1}}}))
    assert exc.value.field == "tasks.2"


def test_spec_without_tasks_is_refused():
    with pytest.raises(SpecError) as exc:
        load_plan_spec(EX / "paper_section6.toml")
    assert exc.value.field == "[tasks]"
