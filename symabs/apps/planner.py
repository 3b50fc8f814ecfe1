"""Decentralized planning on the abstractions TS_i (Definition 3.15, individual:ts), executed
by the closed loop of Proposition 3.18 (discrete:transitions:result).

At every step each controlled agent i picks one successor l_i' in Post_i(l_i; pr_i(l))
(:meth:`symabs.engine.transys.AgentAbstraction.posts`, the engine's one rule, with the *current*
cells of its m-neighbours) that lowers a cost-to-go computed on its own abstraction.  The
joint choice l' lies in Post_1 x ... x Post_N, so Proposition 3.18 gives feedback laws
(feedback:ki) realising it with |v_i| <= v_max; the joint step is then *simulated*
(:func:`symabs.apps.closed_loop.closed_loop_step`) and reported as a simulation.  Every step rests on
the obligations ``agent.i.planning`` (planning:condition) of the certificate passed in.  The
exact assumption is :data:`symabs.apps.plan_result.PLANNER_ASSUMPTION` (also in every report);
the result objects are in :mod:`symabs.apps.plan_result`.

Examples
--------
>>> from symabs.certify.verify import verify
>>> spec, tasks = load_plan_spec("examples/section6_plan.toml")
>>> sorted(tasks.agents), tasks.agents["4"].goal.kind, len(tasks.agents["4"].waypoints)
(['1', '3', '4'], 'ball', 1)
>>> res = plan(verify(spec, falsify=False), tasks, horizon=1)
>>> res.status.value, int(res.exit_code), res.agents["3"].reason, res.agents["3"].status.value
('gave_up', 3, 'horizon too short', 'gave_up')

A plan's exit code counts every violation (as ``symabs run``): a simulated step that breaks
v_max (input:bound) or misses its chosen cell makes it 1 whatever the outcome on TS_i
(:attr:`~symabs.apps.plan_result.PlanResult.exit_code`, :attr:`~symabs.apps.plan_result.PlanStep.ok`).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path
from typing import Any

import numpy as np

from ..certify.verify import Certificate
from ..core.errors import HypothesisViolation, SpecError
from ..core.status import Status
from ..engine.transys import AgentAbstraction
from ..spec.model import Spec
from ..spec.parse import load_spec, parse_spec
from ..spec.tasks import ObjectiveKind, Region, Tasks, parse_tasks, split_tasks
from ..synthesis.cooperative import exogenous_cells
from ..theory.design import Design
from .closed_loop import closed_loop_step
from .cost_to_go import INF, PlanningAgent, candidate_keys, time_costs
from .grid_graphs import ball_reach
from .joint_choice import far_apart, joint_choice
from .plan_result import AgentOutcome, AgentStatus, PlanOutcome, PlanResult, PlanStep

__all__ = ["plan", "load_plan_spec", "certificate_status"]


def load_plan_spec(path: str | Path) -> tuple[Spec, Tasks]:
    """The spec and its ``[tasks]`` table.  Until :func:`symabs.spec.model.parse_spec` accepts
    ``[tasks]`` (``Spec.tasks``), the spec is parsed without it
    (:func:`symabs.spec.tasks.split_tasks`) and the tasks are validated here."""
    try:
        spec = load_spec(path)
    except SpecError as exc:
        if exc.field != "tasks":
            raise
        spec = parse_spec(split_tasks(Path(path).read_text(encoding="utf-8"))[0], str(path))
    if (tasks := getattr(spec, "tasks", None)) is None:
        raw = split_tasks(Path(path).read_text(encoding="utf-8"))[1]
        if raw is None:
            raise SpecError("[tasks]", None, "planning needs a [tasks] section")
        sy = spec.system
        tasks = parse_tasks(
            raw, list(spec.agents), sy.dimension if sy else 1, sy.workspace if sy else None
        )
    return spec, tasks


# -- the planner --------------------------------------------------------------------------
@dataclass
class _Run:
    D: Design
    abs_: dict[str, AgentAbstraction]
    ag: dict[str, PlanningAgent]
    exo: dict[str, np.ndarray]
    known: dict[str, list]
    K: int
    out: dict[str, AgentOutcome]
    rests_on: tuple[str, ...]
    cl_steps: int
    budget: int
    dmin2: Fraction | None


def plan(
    certificate: Certificate,
    tasks: Tasks,
    *,
    abstractions: Mapping[str, AgentAbstraction] | None = None,
    horizon: int | None = None,
    cl_steps: int = 64,
    max_cells: int = 20_000,
    budget: int = 100_000,
    progress: Callable[[str], None] | None = None,
) -> PlanResult:
    """Plan every agent's task on its TS_i and execute each joint step in closed loop.

    Parameters
    ----------
    certificate : :func:`symabs.certify.verify.verify` of the spec, not re-verified; every step
        rests on its obligations ``agent.i.planning`` (a refuted one is refused).
    tasks : the validated ``[tasks]`` (:func:`load_plan_spec`, :func:`symabs.spec.tasks.parse_tasks`).
    abstractions : TS_i per agent to reuse (default: built here).
    horizon : number of steps (default floor(scenario.horizon / dt)).
    cl_steps : RK4 steps of each simulated closed-loop step.
    max_cells : above this many cells the cost-to-go is the cell distance only.
    budget : nodes of the min_distance search per step.
    progress : called with a line per step.

    Returns
    -------
    PlanResult
        ``status`` reached (exit 0), infeasible (1, proved on TS_i) or gave_up (3).
    """
    t_setup, say = time.perf_counter(), progress or (lambda s: None)
    run = _setup(certificate, tasks, abstractions, horizon, cl_steps, max_cells, budget)
    sc, grid = run.D.spec.required_scenario, run.D.required_grid()
    x = {a: np.array([float(v) for v in sc.initial[a]]) for a in run.D.spec.agents}
    initial, steps = {a: v.tolist() for a, v in x.items()}, []
    status = _initial_verdict(run, x)
    seconds = {"setup": time.perf_counter() - t_setup, "plan": 0.0, "closed_loop": 0.0}
    for k in range(run.K + 1):
        if status is not None:
            break
        if all(a.done for a in run.ag.values()):
            status = PlanOutcome.REACHED
        elif k == run.K:
            for i, a in run.ag.items():
                run.out[i].reason = None if a.done else _horizon_reason(a)
            status = PlanOutcome.GAVE_UP
        else:
            say(f"step {k + 1}/{run.K}")
            t0 = time.perf_counter()
            cells = {a: grid.cell_of(v).tolist() for a, v in x.items()}
            choice, cost, why = _choose(run, k, cells)
            seconds["plan"] += (plan_s := time.perf_counter() - t0)
            if choice is None:
                status = _stuck(run, k, why)
                break
            steps.append(_execute(run, k, x, cells, choice, cost, plan_s))
            seconds["closed_loop"] += steps[-1].loop_seconds
            x = {a: np.array(v) for a, v in steps[-1].result.end.items()}
            _after_step(run, k + 1, x)
    return _finish(run, certificate, tasks, status, steps, initial, seconds)


def _horizon_reason(a: PlanningAgent) -> str:
    """Why an agent is not in its goal when the horizon ends."""
    if not a.left:
        return "horizon exhausted"
    steps = ", ".join(map(str, a.left))
    return (
        f"horizon exhausted; left its goal at step {steps} (no successor in Post_i inside "
        "it, or min_distance forced another)"
    )


def _finish(run: _Run, certificate, tasks, status, steps, initial, seconds) -> PlanResult:
    """Per-agent outcomes and the result.  ``reached`` needs every agent with a task in its
    goal at the last step (reach_only: visited) and, for a kept goal, the simulated end
    state inside the goal region (exact, :func:`_in_region`); otherwise it gave up."""
    x_end = steps[-1].result.end if steps else initial
    for i, a in run.ag.items():
        o = run.out[i]
        o.phase, o.reached_step = a.phase, a.reached
        o.keeps_goal, o.left_goal = a.stay and a.task is not None, list(a.left)
        if a.task is not None:
            o.end_in_goal = _in_region(run.D.grid, a.task.regions[-1], x_end[i])
        bad_end = a.stay and a.task is not None and not o.end_in_goal
        if status is PlanOutcome.REACHED and bad_end:
            o.reason, status = "the simulated end state is outside the goal region", None
        if a.task is not None and o.status is not AgentStatus.INFEASIBLE:
            o.status = (
                AgentStatus.REACHED
                if a.done and not bad_end
                else (AgentStatus.GAVE_UP if steps or o.reason else AgentStatus.NOT_STARTED)
            )
    masks = {i: {"obstacles": a.obs, "regions": a.usable} for i, a in run.ag.items()}
    cert = {i: certificate_status(certificate, i).value for i in run.rests_on}
    exo = {a: v.tolist() for a, v in run.exo.items()}
    status = PlanOutcome.GAVE_UP if status is None else status
    return PlanResult(
        run.D, tasks, status, run.out, steps, cert, run.K, initial, exo, masks, seconds
    )


def _in_region(grid, region: Region, x: Any) -> bool:
    """Exact: the point x (floats, each read as the rational it is) lies in the closed
    region (a box, a ball, or the union of the listed closed cells)."""
    p = [Fraction(float(v)) for v in x]
    if region.kind == "box":
        return all(a <= v <= b for v, (a, b) in zip(p, region.box, strict=True))
    if region.kind == "ball":
        d2 = sum(((v - c) ** 2 for v, c in zip(p, region.center, strict=True)), Fraction(0))
        return d2 <= region.radius**2
    for c in region.cells:
        lo, hi = grid.box(list(c))
        if all(a <= v <= b for v, a, b in zip(p, lo, hi, strict=True)):
            return True
    return False


def certificate_status(cert: Certificate, oid: str) -> Status:
    """The reported status of obligation ``oid`` (unknown when the certificate lacks it)."""
    try:
        return cert.obligation(oid).status
    except StopIteration:
        return Status.UNKNOWN


def _setup(cert, tasks, abstractions, horizon, cl_steps, max_cells, budget) -> _Run:
    D = cert.design
    sc = D.spec.scenario
    if sc is None or D.grid is None:
        raise SpecError("[scenario]", None, "planning needs [scenario] initial and a workspace")
    exo = {a: np.array([float(v) for v in vel]) for a, vel in sc.exogenous.items()}
    for i in tasks.agents:
        if i in exo:
            raise SpecError(
                f"tasks.{i}",
                i,
                "the agent is exogenous ([scenario] exogenous): it is not controlled",
            )
    K = max(1, math.floor(sc.horizon / D.dt)) if horizon is None else int(horizon)
    if K < 1:
        raise SpecError("horizon", horizon, "expected a number of steps >= 1")
    known = exogenous_cells(D, K)
    ctrl = [i for i in D.spec.agents if i not in exo]
    rests_on = tuple(f"agent.{i}.planning" for i in ctrl)
    for oid in rests_on:
        if certificate_status(cert, oid) is Status.REFUTED:
            raise HypothesisViolation(
                f"{oid} is refuted: Post_i is not well posed (planning:condition)",
                label="planning:condition",
            )
    abs_ = dict(abstractions or {})
    ag, out = {}, {a: AgentOutcome(a, AgentStatus.EXOGENOUS, "exogenous") for a in exo}
    for i in ctrl:
        ab, task = abs_.setdefault(i, AgentAbstraction(D, i)), tasks.agents.get(i)
        obs = np.zeros(D.grid.n_cells, dtype=bool)
        for o in tasks.obstacles_for(i):
            obs |= o.mask(D.grid, "meets")
        usable = [] if task is None else [r.mask(D.grid, "inside") & ~obs for r in task.regions]
        mode = _mode(ab, exo, D.grid.n_cells, K, task, max_cells)
        reach_only = task is not None and task.objective is not None
        reach_only = reach_only and task.objective.kind is ObjectiveKind.REACH
        ag[i] = PlanningAgent(ab, task, obs, usable, mode, stay=not reach_only)
        out[i] = AgentOutcome(
            i, AgentStatus.PLANNING if task else AgentStatus.FREE, mode, regions=len(usable)
        )
    out = {a: out[a] for a in D.spec.agents}
    dmin2 = None if tasks.min_distance is None else tasks.min_distance**2
    return _Run(D, abs_, ag, exo, known, K, out, rests_on, cl_steps, budget, dmin2)


def _mode(ab, exo, n_cells, K, task, max_cells) -> str:
    if task is None:
        return "no task"
    if n_cells > max_cells:
        return "distance"
    informed = all(a in exo for a in ab.order[1:])
    if informed and (K + 1) * (len(task.regions) + 1) * n_cells <= 20_000_000:
        return "time-expanded"
    return "neighbours frozen"


def _initial_verdict(run: _Run, x: dict[str, np.ndarray]) -> PlanOutcome | None:
    """Before any step: proved infeasibility (any neighbours, any horizon), or a horizon
    proved too short on the time-expanded TS_i (gave up); None: go on."""
    grid, verdict = run.D.required_grid(), None
    for i, a in run.ag.items():
        if a.task is None:
            continue
        o, start = run.out[i], grid.cell_of(x[i])
        cell = int(grid.ravel(start))
        empty = [r.field for r, u in zip(a.task.regions, a.usable, strict=True) if not u.any()]
        a.phase = int(a.adv[0][cell])
        a.reached = 0 if a.done else None
        if a.obs[cell]:
            o.reason = "starts in a cell meeting an obstacle"
            o.proof = f"the start cell {start.tolist()} meets an obstacle (exact)"
        elif empty:
            o.reason = "no cell of the region lies outside obstacles"
            o.proof = f"no cell lies inside {empty[0]} without meeting an obstacle (exact)"
        elif not a.done and (miss := _over_reach(run, a, cell)) is not None:
            o.reason = "goal not reachable"
            o.proof = (
                f"{miss} is not reachable (in order) in the over-approximation of TS_{i} "
                "whose successors of a cell are the cells meeting B(x_G, M dt + r_i) "
                "(|chi_i(dt) - x_G| <= M dt, dynamics:bound), avoiding obstacles: "
                "exact, for any neighbours and any horizon; rests on bounds.M"
            )
        if o.proof is not None:
            o.status, verdict = AgentStatus.INFEASIBLE, PlanOutcome.INFEASIBLE
        elif a.mode == "time-expanded" and not a.done:
            a.V = time_costs(a, run.known, run.K, 0, cell)
            if not math.isfinite(a.V[0, a.phase, cell]):
                o.reason = "horizon too short"
                o.proof = (
                    f"time-expanded reachability on TS_{i} over {run.K} steps with the "
                    "exogenous members' known cells: no path avoiding obstacles visits "
                    "the regions in order within the horizon (exhaustive)"
                )
                verdict = verdict or PlanOutcome.GAVE_UP
    return verdict


def _over_reach(run: _Run, a: PlanningAgent, cell: int) -> str | None:
    """The first region (its field) not reachable in order from ``cell`` in the
    over-approximation of TS_i whose successors of a cell are the cells meeting
    B(x_G, M dt + r_i) (:func:`symabs.apps.grid_graphs.ball_reach`), avoiding obstacles; None: all are."""
    R = run.D.constants.M * run.D.dt + max(a.ab.r_lower, Fraction(0))
    miss = ball_reach(run.D.required_grid(), R, ~a.obs, cell, a.usable[a.phase :])
    if miss is None:
        return None
    assert a.task is not None  # only agents with a task are checked
    return a.task.regions[a.phase + miss].field


def _choose(run: _Run, k: int, cells: dict[str, list[int]]):
    """Every controlled agent's ranked candidates, then the joint choice: (choice, cost,
    None) or (None, cost, (reason, agents, exhaustive))."""
    grid = run.D.required_grid()
    cands, now, after, empty = {}, {}, {}, []
    for i, a in run.ag.items():
        cfg = np.array([[cells[m] for m in a.ab.order]], dtype=np.int64)
        succ = np.asarray(a.ab.posts(cfg)[0][0], dtype=np.int64).reshape(-1, grid.dimension)
        flat = grid.ravel(succ) if len(succ) else np.zeros(0, dtype=np.int64)
        if not len(flat := flat[~a.obs[flat]]):
            empty.append(i)
            continue
        if a.task is None:  # no task: the successor nearest to chi_i(dt)
            d = np.linalg.norm(grid.centers(grid.unravel(flat)) - a.ab.endpoints(cfg)[0][0], axis=1)
            keys, cost, now[i] = [(0, 0.0, float(x)) for x in d], [INF] * len(d), INF
        else:
            keys, cost, now[i] = candidate_keys(a, k, cells, flat)
        order = sorted(range(len(flat)), key=lambda j: (keys[j], int(flat[j])))
        cands[i] = [tuple(int(v) for v in grid.unravel(flat[j])) for j in order]
        after[i] = {cands[i][r]: cost[j] for r, j in enumerate(order)}
    if empty:
        return None, {}, ("no successor outside obstacles", empty, True)
    fixed = {a: tuple(run.known[a][k + 1]) for a in run.exo}
    pri = sorted(run.ag, key=lambda i: run.ag[i].done)  # still planning first (stable)
    keep = _keep_goal(run, cands)  # agents in their goal: successors inside it first
    choice, exhausted, blocked = joint_choice(grid, pri, keep, fixed, run.dmin2, run.budget)
    if choice is None and keep != cands:
        choice, exhausted, blocked = joint_choice(grid, pri, cands, fixed, run.dmin2, run.budget)
    if choice is None:
        return None, {}, ("a neighbour blocks", blocked, exhausted)
    costs = {i: (now[i], after[i][c]) for i, c in choice.items()}
    return {i: list(c) for i, c in choice.items()}, costs, None


def _keep_goal(run: _Run, cands: dict[str, list]) -> dict[str, list]:
    """The candidates with every agent that keeps a goal it is in restricted to the
    successors inside the goal, when it has any (an agent without one keeps them all)."""
    grid, out = run.D.required_grid(), dict(cands)
    for i, a in run.ag.items():
        if a.task is not None and a.done and a.stay:
            goal = a.usable[-1]
            inside = [c for c in cands[i] if goal[int(grid.ravel(np.array(c)))]]
            out[i] = inside or cands[i]
    return out


def _stuck(run: _Run, k: int, why) -> PlanOutcome:
    """No joint step: infeasible when proved at step 0 (exhaustive), else gave up."""
    reason, agents, exhaustive = why
    proved = k == 0 and exhaustive
    what = (
        "every successor in Post_{i} of the initial configuration meets an obstacle"
        if reason.startswith("no successor")
        else "no joint successor in Post_1 x ... x Post_N keeps min_distance (exhaustive)"
    )
    for i in agents:
        o = run.out[i]
        o.reason = reason
        if proved:
            o.status, o.proof = AgentStatus.INFEASIBLE, "step 0: " + what.format(i=i)
    return PlanOutcome.INFEASIBLE if proved else PlanOutcome.GAVE_UP


def _execute(run, k, x, cells, choice, cost, plan_s) -> PlanStep:
    t0 = time.perf_counter()
    r = closed_loop_step(
        run.D,
        run.abs_,
        {a: v.tolist() for a, v in x.items()},
        choice,
        exogenous=run.exo,
        steps=run.cl_steps,
        t0=k * float(run.D.dt),
    )
    loop_s = time.perf_counter() - t0
    ok = None
    if run.dmin2 is not None:  # at t = (k + 1) dt, on the simulated end states
        end = [run.D.required_grid().cell_of(np.array(v)) for v in r.end.values()]
        cache: dict[Any, bool] = {}
        ok = all(
            far_apart(run.D.required_grid(), run.dmin2, end[p], end[q], cache)
            for p in range(len(end))
            for q in range(p + 1, len(end))
        )
    vmax = float(run.D.spec.bounds.vmax)
    return PlanStep(k, cells, choice, cost, r, run.rests_on, plan_s, loop_s, ok, vmax)


def _after_step(run: _Run, k: int, x: dict[str, np.ndarray]) -> None:
    """Phases and reached flags at t = k dt; an exogenous cell that differs from the exact
    prediction (a point on a face) replaces it, and time-expanded costs that are stale or
    infinite at the agent's cell are recomputed (once while they stay infinite)."""
    grid, moved = run.D.required_grid(), False
    for e in run.exo:
        if (c := grid.cell_of(x[e]).tolist()) != run.known[e][k]:
            run.known[e][k], moved = c, True
    for a in run.ag.values():
        if a.task is None:
            continue
        cell = int(grid.ravel(grid.cell_of(x[a.ab.agent])))
        if a.done:
            if not a.stay or a.usable[-1][cell]:
                continue  # kept (or reach_only: visited)
            a.phase, a.reached, a.hopeless = a.P - 1, None, False  # left: plan for it again
            a.left.append(k)
        a.phase = int(a.adv[a.phase][cell])
        a.reached = k if a.done else None
        if a.mode != "time-expanded" or a.done or k >= run.K:
            continue
        assert a.V is not None  # the time-expanded costs exist in this mode
        stale = not math.isfinite(a.V[k, a.phase, cell])
        if moved or (stale and not a.hopeless):
            a.V = time_costs(a, run.known, run.K, k, cell)
