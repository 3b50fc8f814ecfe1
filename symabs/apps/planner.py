"""Decentralized planning on the abstractions TS_i (Definition 3.15, individual:ts), executed
by the closed loop of Proposition 3.18 (discrete:transitions:result).

At every step each controlled agent i picks one successor l_i' in Post_i(l_i; pr_i(l))
(:meth:`symabs.engine.transys.AgentAbstraction.posts`, the engine's one rule, with the *current*
cells of its m-neighbours) that lowers a cost-to-go computed on its own abstraction.  The
joint choice l' lies in Post_1 x ... x Post_N, so Proposition 3.18 gives feedback laws
(feedback:ki) realising it with |v_i| <= v_max; the joint step is then *simulated*
(:func:`symabs.apps.closed_loop.closed_loop_step`) and reported as a simulation.  Every step rests on
the obligations ``agent.i.planning`` (planning:condition) of the certificate passed in.  The
exact assumption is :data:`PLANNER_ASSUMPTION` (also in every report).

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
(:attr:`PlanResult.exit_code`, :attr:`PlanStep.ok`).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from enum import StrEnum
from fractions import Fraction
from pathlib import Path
from typing import Any

import numpy as np

from ..certify.verify import Certificate
from ..core.display import facts_html, facts_repr, one_line
from ..core.errors import HypothesisViolation, SpecError
from ..core.exact import fraction_str
from ..core.status import ExitCode, Status
from ..engine.transys import AgentAbstraction
from ..spec.model import Spec
from ..spec.parse import load_spec, parse_spec
from ..spec.tasks import AgentTask, ObjectiveKind, Region, Tasks, parse_tasks, split_tasks
from ..synthesis.cooperative import exogenous_cells
from ..theory.design import Design
from .closed_loop import StepResult, closed_loop_step
from .frozen_posts import frozen_graph
from .grid_graphs import ball_reach, bfs_distances, csr_min

__all__ = [
    "PLANNER_ASSUMPTION",
    "EXIT_CODES",
    "PlanOutcome",
    "AgentStatus",
    "AgentOutcome",
    "PlanStep",
    "PlanResult",
    "plan",
    "load_plan_spec",
    "certificate_status",
]

PLANNER_ASSUMPTION = (
    "At step k each controlled agent i takes its candidates from Post_i(l_i; pr_i(l)) (the "
    "engine's rule, the m-neighbours in their current cells) minus every cell meeting an "
    "obstacle (exact, closed cell box). Regions (waypoints in order, then the goal) are the "
    "cells inside them outside obstacles. Cost-to-go on i's own abstraction: "
    "(a) 'time-expanded' when the other members of i's m-neighbour set are all exogenous "
    "(their cells known over the horizon from the prescribed velocity) or none: the exact "
    "least number of steps on TS_i to visit the remaining regions within the horizon "
    "(dynamic programming over time on the reachable cells); "
    "(b) 'neighbours frozen' otherwise: the BFS distance on the graph whose successors of a "
    "cell c are Post_i(c; the other members frozen in their current cells), over the box "
    "spanned by the agent's cell and the remaining regions widened by 4 cells plus the "
    "longest jump, recomputed every step (a heuristic: the neighbours do move); "
    "(c) 'distance' (grids above max_cells, and ties or infinite costs in (a), (b)): the "
    "Euclidean distance between cell centres. Candidates are ranked by (regions left, cost, "
    "distance); a finite cost (a) or (b) strictly decreases along the chosen successor "
    "unless min_distance forces another one. "
    "A goal is reached and kept unless the task says reach_only: an agent in its goal "
    "(after its waypoints) takes a successor inside the goal while Post_i has one (the "
    "joint choice first tries every such agent in its goal cells); an agent that leaves "
    "its goal is no longer reached and plans for it again. The run stops, 'reached', at "
    "the first step k at which every agent with a task is in its goal (reach_only: has "
    "visited it); the simulated end states are checked inside the goal regions (exact). "
    "min_distance: a priority "
    "search (agents still planning first, backtracking) keeps the exact box-to-box distance "
    "between the chosen cells, and to the exogenous agents' next cells, >= min_distance. "
    "Obstacles and min_distance hold at t = k dt (cells), not along the continuous path "
    "(that stays in the tube of xi:consistency:bounds, not checked against obstacles). "
    "'infeasible' only with a proof on TS_i as the engine builds it: a region without a "
    "cell inside it outside obstacles; a start cell meeting an obstacle; a region "
    "unreachable in order in the over-approximation whose successors of a cell are the "
    "cells meeting B(x_G, M dt + r_i) (dynamics:bound), avoiding obstacles; at step 0 no "
    "successor outside obstacles or no joint successor keeping min_distance (exhaustive). "
    "'gave_up': the horizon (also when (a) proves it too short) or a later dead end."
)


class PlanOutcome(StrEnum):
    """The outcome of a plan on the abstractions TS_i (a ``str``: JSON shows the word)."""

    REACHED = "reached"
    INFEASIBLE = "infeasible"  # proved on TS_i as the engine builds it
    GAVE_UP = "gave_up"  # the horizon, or a later dead end

    @property
    def exit_code(self) -> ExitCode:
        """0 reached, 1 infeasible (proved), 3 gave up (undecided)."""
        return _OUTCOME_EXIT[self]


_OUTCOME_EXIT = {
    PlanOutcome.REACHED: ExitCode.OK,
    PlanOutcome.INFEASIBLE: ExitCode.REFUTED,
    PlanOutcome.GAVE_UP: ExitCode.UNKNOWN,
}
#: The exit code of each outcome, by its word (kept for callers of the earlier string tags).
EXIT_CODES = {o.value: int(c) for o, c in _OUTCOME_EXIT.items()}


class AgentStatus(StrEnum):
    """One agent's outcome in a plan."""

    REACHED = "reached"
    INFEASIBLE = "infeasible"
    GAVE_UP = "gave_up"
    NOT_STARTED = "not_started"
    PLANNING = "planning"  # while the plan runs
    EXOGENOUS = "exogenous"  # prescribed velocity, not controlled
    FREE = "free"  # controlled, no task


WINDOW = 4
INF = math.inf


def _num(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


@dataclass
class AgentOutcome:
    """Per agent: ``status`` reached | infeasible | gave_up | not_started | exogenous | free
    (controlled, no task); ``mode`` the cost-to-go; ``proof`` what an infeasibility (or a
    too-short horizon) rests on."""

    agent: str
    status: AgentStatus
    mode: str
    reason: str | None = None
    proof: str | None = None
    reached_step: int | None = None
    phase: int = 0
    regions: int = 0
    keeps_goal: bool = False
    left_goal: list[int] = field(default_factory=list)
    end_in_goal: bool | None = None

    def __repr__(self) -> str:
        parts = [f"agent {self.agent}", self.status, f"cost-to-go {self.mode}"]
        if self.reached_step is not None:
            parts.append(f"reached at step {self.reached_step}")
        return one_line("AgentOutcome", parts)

    def to_json(self) -> dict[str, Any]:
        keys = (
            *("status", "reason", "proof", "reached_step", "regions"),
            *("keeps_goal", "left_goal", "end_in_goal"),
        )
        return {
            **{k: getattr(self, k) for k in keys},
            "cost_to_go": self.mode,
            "regions_visited": self.phase,
        }


@dataclass
class PlanStep:
    """One executed joint step: cells at t = k dt, chosen successors, cost-to-go (before,
    after) and the simulated closed loop (Proposition 3.18)."""

    k: int
    cells: dict[str, list[int]]
    chosen: dict[str, list[int]]
    cost: dict[str, tuple[float, float]]
    result: StepResult
    rests_on: tuple[str, ...]
    plan_seconds: float
    loop_seconds: float
    min_distance_ok: bool | None = None
    vmax: float = INF

    @property
    def within_vmax(self) -> bool:
        """Every simulated |v_i(t)| <= v_max (input:bound); NaN is never within."""
        return all(v <= self.vmax for v in self.result.max_v.values())

    @property
    def ok(self) -> bool:
        """The simulated step landed every agent in its chosen cell and kept |v_i| <= v_max
        (a simulation: it can show a violation, never prove the step)."""
        return self.result.ok and self.within_vmax

    def to_json(self, dt: Fraction) -> dict[str, Any]:
        r = self.result
        return {
            "ok": self.ok,
            "within_vmax": self.within_vmax,
            "step": self.k,
            "t": fraction_str(self.k * dt),
            "cells": self.cells,
            "chosen": self.chosen,
            "cost_to_go": {i: [_num(a), _num(b)] for i, (a, b) in self.cost.items()},
            "states_start": r.start,
            "states_end": r.end,
            "max_abs_v": r.max_v,
            "landed": r.landed,
            "min_distance_ok": self.min_distance_ok,
            "rests_on": list(self.rests_on),
            "method": "simulation",
            "plan_seconds": round(self.plan_seconds, 6),
            "closed_loop_seconds": round(self.loop_seconds, 6),
        }


@dataclass
class PlanResult:
    """The outcome of :func:`plan`: ``status`` the outcome on TS_i (:class:`PlanOutcome`);
    ``simulation_ok`` whether every simulated step landed and kept v_max."""

    design: Design
    tasks: Tasks
    status: PlanOutcome
    agents: dict[str, AgentOutcome]
    steps: list[PlanStep]
    certificate: dict[str, str]
    horizon: int
    initial: dict[str, list[float]]
    exogenous: dict[str, list[float]]
    masks: dict[str, dict[str, Any]] = field(default_factory=dict, repr=False)
    seconds: dict[str, float] = field(default_factory=dict)

    def _facts(self) -> list[tuple[str, str]]:
        counts: dict[str, int] = {}
        for a in self.agents.values():
            counts[a.status] = counts.get(a.status, 0) + 1
        each = ", ".join(f"{n} {s}" for s, n in counts.items())
        return [
            ("status", self.status),
            ("agents", f"{len(self.agents)} agents: {each}"),
            ("steps", f"{len(self.steps)} of {self.horizon} steps"),
            ("dt", f"dt={fraction_str(self.design.dt)}"),
        ]

    def __repr__(self) -> str:
        return facts_repr("PlanResult", self._facts())

    def _repr_html_(self) -> str:
        return facts_html("Plan (symabs plan)", self._facts())

    @property
    def simulation_ok(self) -> bool:
        """Every simulated step landed every agent in its cell and kept |v_i| <= v_max."""
        return all(s.ok for s in self.steps)

    @property
    def exit_code(self) -> ExitCode:
        """1 when a simulated step breaks v_max or misses its cell (as ``symabs run``),
        else the outcome's: 0 reached, 1 infeasible, 3 gave up."""
        return ExitCode.REFUTED if not self.simulation_ok else self.status.exit_code

    def violations(self) -> dict[str, Any]:
        """What the simulation broke: the agents over v_max (their largest |v_i|) and the
        steps whose agents missed their cells."""
        vmax = float(self.design.constants.vmax)
        over: dict[str, float] = {}
        for s in self.steps:
            for i, v in s.result.max_v.items():
                if not v <= vmax:
                    over[i] = v if not over.get(i, 0.0) >= v else over[i]
        missed = {s.k: [i for i, ok in s.result.landed.items() if not ok] for s in self.steps}
        return {"over_vmax": over, "missed": {k: v for k, v in missed.items() if v}}

    def to_json(self) -> dict[str, Any]:
        D, n = self.design, max(1, len(self.steps))
        sec = {k: round(v, 6) for k, v in self.seconds.items()}
        sec["plan_per_step"] = round(self.seconds.get("plan", 0.0) / n, 6)
        sec["closed_loop_per_step"] = round(self.seconds.get("closed_loop", 0.0) / n, 6)
        return {
            "status": self.status,
            "exit_code": int(self.exit_code),
            "ok": self.exit_code is ExitCode.OK,
            "simulation_ok": self.simulation_ok,
            "assumption": PLANNER_ASSUMPTION,
            "method": {
                "choice": "graph search on TS_i (the engine's Post rule)",
                "closed_loop": "simulation",
            },
            "dt": fraction_str(D.dt),
            "grid": list(D.required_grid().counts),
            "horizon_steps": self.horizon,
            "steps_taken": len(self.steps),
            "certificate": {"rests_on": list(self.certificate), "status": self.certificate},
            "tasks": self.tasks.to_json(),
            "initial": self.initial,
            "exogenous": self.exogenous,
            "agents": {i: a.to_json() for i, a in self.agents.items()},
            "all_landed": all(s.result.ok for s in self.steps),
            "all_within_vmax": all(s.within_vmax for s in self.steps),
            "max_abs_v": max(
                (v for s in self.steps for v in s.result.max_v.values()), default=None
            ),
            "vmax": fraction_str(D.constants.vmax),
            "seconds": sec,
            "steps": [s.to_json(D.dt) for s in self.steps],
        }

    def trajectories(self) -> dict[str, np.ndarray]:
        """The simulated closed-loop positions of every agent, (samples, n), for figures."""
        out = {a: [np.array([x])] for a, x in self.initial.items()}
        for s in self.steps:  # path: (samples, agents, n) in the spec's agent order
            for k, a in enumerate(self.initial):
                out[a].append(s.result.path[1:, k, :])
        return {a: np.vstack(v) for a, v in out.items()}


# -- spec and tasks -----------------------------------------------------------------------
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


# -- graphs on the grid (CSR over flat cells) ---------------------------------------------
def _advance(usable: list[np.ndarray], N: int) -> np.ndarray:
    """adv[p, s]: the phase after landing in cell s in phase p (regions in order; a cell in
    several consecutive regions visits them all)."""
    adv = np.full((len(usable) + 1, N), len(usable), dtype=np.int64)
    for p in range(len(usable) - 1, -1, -1):
        adv[p] = np.where(usable[p], adv[p + 1], p)
    return adv


# -- per agent ----------------------------------------------------------------------------
@dataclass
class _Agent:
    """The planning state of one controlled agent."""

    ab: AgentAbstraction
    task: AgentTask | None
    obs: np.ndarray  # cells meeting an obstacle
    usable: list[np.ndarray]  # per region: cells inside it, outside obstacles
    mode: str
    phase: int = 0
    V: np.ndarray | None = None  # time-expanded costs (K + 1, P + 1, N)
    hopeless: bool = False
    reached: int | None = None
    stay: bool = True  # a goal is kept (reach and stay) unless the task is reach_only
    left: list[int] = field(default_factory=list)  # steps at which it left its goal

    def __post_init__(self) -> None:
        grid = self.ab.grid
        self.adv = _advance(self.usable, grid.n_cells)
        self.centers = [grid.centers(grid.unravel(np.flatnonzero(u))) for u in self.usable]

    @property
    def P(self) -> int:
        return len(self.usable)

    @property
    def done(self) -> bool:
        return self.task is None or self.phase >= self.P

    def distance(self, q: int, flat: np.ndarray) -> np.ndarray:
        """Euclidean distance of cell centres to the nearest usable cell of region q."""
        c, t = self.ab.grid.centers(self.ab.grid.unravel(flat)), self.centers[min(q, self.P - 1)]
        if not len(t):
            return np.full(len(flat), INF)
        return np.sqrt(((c[:, None, :] - t[None]) ** 2).sum(-1)).min(axis=1)

    def depth(self, flat: np.ndarray) -> np.ndarray:
        """Euclidean distance of cell centres to the centroid of the goal's usable cells
        (holding in the goal: the smaller, the deeper inside)."""
        c, t = self.ab.grid.centers(self.ab.grid.unravel(flat)), self.centers[self.P - 1]
        if not len(t):
            return np.full(len(flat), INF)
        return np.sqrt(((c - t.mean(axis=0)) ** 2).sum(-1))

    def cells_of(self, cells: Mapping[str, Any]) -> list:
        return [cells[a] for a in self.ab.order[1:]]


def _time_costs(ag: _Agent, known: Mapping[str, list], K: int, k0: int, cell: int) -> np.ndarray:
    """V[t, p, c], t = k0..K (earlier rows inf): the least number of steps to visit the
    remaining regions from cell c in phase p at step t within the horizon, on TS_i with the
    other members' known cells, over the cells reachable from ``cell`` at step k0."""
    N, P = ag.ab.grid.n_cells, ag.P
    graphs, reach = {}, np.array([cell])
    for t in range(k0, K):  # forward: the cells reachable at each step
        cur = {a: known[a][t] for a in ag.ab.order[1:]}
        graphs[t] = frozen_graph(ag.ab, ag.cells_of(cur), reach, ag.obs)
        reach = np.unique(graphs[t][1])
    V = np.full((K + 1, P + 1, N), INF)
    V[k0:, P, :] = 0.0
    for t in range(K - 1, k0 - 1, -1):  # backward: dynamic programming
        indptr, idx = graphs[t]
        for p in range(P):
            V[t, p] = 1.0 + csr_min(V[t + 1][ag.adv[p][idx], idx], indptr)
    return V


def _keys(ag: _Agent, k: int, cells: Mapping, cand: np.ndarray) -> tuple[list, list, float]:
    """Sort keys of the candidate cells -- (cost, regions left, distance) for the exact
    time-expanded cost, else (regions left, cost, distance) --, their costs, and the
    cost-to-go of the agent's own cell."""
    grid = ag.ab.grid
    cur = int(grid.ravel(np.asarray(cells[ag.ab.agent])))
    if ag.done:  # hold: goal cells first, the deepest (nearest the goal cells' centroid)
        goal, dist = ag.usable[-1], ag.depth(cand)
        cost = [float(not goal[s]) for s in cand]
        return [(0, c, x) for c, x in zip(cost, dist, strict=True)], cost, float(not goal[cur])
    ph = ag.adv[ag.phase][cand]
    costs: np.ndarray
    if ag.mode == "time-expanded":
        assert ag.V is not None  # computed at set-up for this mode
        costs, now = ag.V[k + 1][ph, cand], float(ag.V[k, ag.phase, cur])
    elif ag.mode == "neighbours frozen":
        indptr, idx = frozen_graph(ag.ab, ag.cells_of(cells), _window(ag, cur, cand), ag.obs)
        d = {
            q: bfs_distances(indptr, idx, ag.usable[q])
            for q in {*map(int, ph), ag.phase}
            if q < ag.P
        }
        costs = np.array([d[q][s] if q < ag.P else 0.0 for s, q in zip(cand, ph, strict=True)])
        now = float(d[ag.phase][cur])
    else:
        costs, now = np.full(len(cand), INF), INF
    h = [float(ag.distance(int(q), np.array([s]))[0]) for s, q in zip(cand, ph, strict=True)]
    cost, left = [float(c) for c in costs], [ag.P - int(q) for q in ph]
    if ag.mode == "time-expanded":
        return list(zip(cost, left, h, strict=True)), cost, now
    return list(zip(left, cost, h, strict=True)), cost, now


def _window(ag: _Agent, cur: int, cand: np.ndarray) -> np.ndarray:
    """The cells of the box spanned by the agent's cell and the remaining regions' cells,
    widened by WINDOW cells plus the longest jump to a candidate."""
    grid = ag.ab.grid
    pts = np.concatenate(
        [grid.unravel(np.array([cur]))]
        + [grid.unravel(np.flatnonzero(u)) for u in ag.usable[ag.phase :]]
    )
    jump = int(np.abs(grid.unravel(cand) - pts[0]).max(initial=0))
    lo = np.maximum(pts.min(axis=0) - WINDOW - jump, 0)
    hi = np.minimum(pts.max(axis=0) + WINDOW + jump, np.array(grid.counts) - 1)
    axes = np.meshgrid(*[np.arange(a, b + 1) for a, b in zip(lo, hi, strict=True)], indexing="ij")
    return grid.ravel(np.stack([x.reshape(-1) for x in axes], axis=-1))


# -- the joint choice ---------------------------------------------------------------------
def _far(grid, dmin2: Fraction | None, a, b, cache: dict) -> bool:
    """Exact: the closed cells a, b are at box-to-box distance >= min_distance."""
    if dmin2 is None:
        return True
    key = tuple(abs(int(x) - int(y)) for x, y in zip(a, b, strict=True))
    if key not in cache:
        cache[key] = (
            sum((max(0, g - 1) * h) ** 2 for g, h in zip(key, grid.h, strict=True)) >= dmin2
        )
    return cache[key]


def _joint(grid, order, cands, fixed, dmin2, budget: int):
    """Priority search with backtracking: one candidate per agent (in its preference order)
    keeping min_distance to the agents chosen before and to the fixed (exogenous) cells.
    Returns (choice or None, search exhausted within the budget, agents failing most)."""
    cache: dict = {}
    fails, count = dict.fromkeys(order, 0), [0]
    chosen: dict[str, tuple[int, ...]] = {}

    def go(k: int) -> bool:
        if k == len(order):
            return True
        i = order[k]
        for c in cands[i]:
            count[0] += 1
            if count[0] > budget:
                return False
            if all(_far(grid, dmin2, c, o, cache) for o in [*chosen.values(), *fixed.values()]):
                chosen[i] = c
                if go(k + 1):
                    return True
                del chosen[i]
        fails[i] += 1
        return False

    found = go(0)
    worst = max(fails.values(), default=0)
    blocked = [i for i, v in fails.items() if v == worst and v > 0]
    return (dict(chosen) if found else None), count[0] <= budget, blocked


# -- the planner --------------------------------------------------------------------------
@dataclass
class _Run:
    D: Design
    abs_: dict[str, AgentAbstraction]
    ag: dict[str, _Agent]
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


def _horizon_reason(a: _Agent) -> str:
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
        ag[i] = _Agent(ab, task, obs, usable, mode, stay=not reach_only)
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
            a.V = _time_costs(a, run.known, run.K, 0, cell)
            if not math.isfinite(a.V[0, a.phase, cell]):
                o.reason = "horizon too short"
                o.proof = (
                    f"time-expanded reachability on TS_{i} over {run.K} steps with the "
                    "exogenous members' known cells: no path avoiding obstacles visits "
                    "the regions in order within the horizon (exhaustive)"
                )
                verdict = verdict or PlanOutcome.GAVE_UP
    return verdict


def _over_reach(run: _Run, a: _Agent, cell: int) -> str | None:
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
            keys, cost, now[i] = _keys(a, k, cells, flat)
        order = sorted(range(len(flat)), key=lambda j: (keys[j], int(flat[j])))
        cands[i] = [tuple(int(v) for v in grid.unravel(flat[j])) for j in order]
        after[i] = {cands[i][r]: cost[j] for r, j in enumerate(order)}
    if empty:
        return None, {}, ("no successor outside obstacles", empty, True)
    fixed = {a: tuple(run.known[a][k + 1]) for a in run.exo}
    pri = sorted(run.ag, key=lambda i: run.ag[i].done)  # still planning first (stable)
    keep = _keep_goal(run, cands)  # agents in their goal: successors inside it first
    choice, exhausted, blocked = _joint(grid, pri, keep, fixed, run.dmin2, run.budget)
    if choice is None and keep != cands:
        choice, exhausted, blocked = _joint(grid, pri, cands, fixed, run.dmin2, run.budget)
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
            _far(run.D.required_grid(), run.dmin2, end[p], end[q], cache)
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
            a.V = _time_costs(a, run.known, run.K, k, cell)
            a.hopeless = not math.isfinite(a.V[k, a.phase, cell])
