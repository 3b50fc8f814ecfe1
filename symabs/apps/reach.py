"""Reachable cells over a horizon and the scenario of Section 6.

:func:`reachable` propagates the set of cells of one agent through its transition system
TS_i (the engine's one rule, :mod:`symabs.engine.transys`) given the discrete trajectories of the
other members of its m-neighbour set.  :func:`run_scenario` reproduces Section 6 from the
spec's ``[scenario]``: the exogenous agent 2 moves with constant velocity (-1, -4); the
reachable cells of agents 1 and 3 given agent 2; a discrete trajectory of the plan agent
(agent 3) chosen from its successors and realised by the closed loop; the reachable cells of
agent 4 given it; and a sample plan of every agent executed in closed loop (a simulation).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..core.display import one_line
from ..core.errors import HypothesisViolation, SpecError
from ..engine.transys import AgentAbstraction
from ..synthesis.cooperative import exogenous_positions
from ..theory.design import Design
from .closed_loop import StepResult, closed_loop_step

__all__ = [
    "Reach",
    "reachable",
    "reachable_many",
    "ScenarioResult",
    "run_scenario",
    "greedy_successor",
]

Cell = tuple[int, ...]


@dataclass
class Reach:
    """Cells reachable by one agent at each step, and their union."""

    agent: str
    steps: list[set[Cell]]
    dropped: int = 0

    def __repr__(self) -> str:
        return one_line(
            "Reach",
            [f"agent {self.agent}", f"{len(self.steps)} steps", f"{len(self.union):,} cells"],
        )

    @property
    def union(self) -> set[Cell]:
        return set().union(*self.steps)

    def to_json(self) -> dict[str, Any]:
        return {
            "agent": self.agent,
            "per_step": [len(s) for s in self.steps],
            "union": len(self.union),
            "dropped_outside_workspace": self.dropped,
        }


def posts(ab: AgentAbstraction, configs: np.ndarray) -> tuple[list[list[list[int]]], int]:
    """Post_i of many configurations at once (the engine's one rule,
    :meth:`symabs.engine.transys.AgentAbstraction.posts`: from the offset patterns of a
    translation-invariant agent), and the dropped count."""
    if not len(configs):
        return [], 0
    succ, dropped = ab.posts(np.asarray(configs, dtype=np.int64))
    return succ, int(np.sum(dropped))


def reachable(
    ab: AgentAbstraction,
    start: Sequence[int],
    others: Mapping[str, Sequence[Sequence[int]]],
    steps: int,
) -> Reach:
    """Reachable cells of ``ab.agent`` for ``steps`` steps; ``others[a][k]`` is the cell of
    member ``a`` of the m-neighbour set at step k."""
    return reachable_many([ab], [start], others, steps)[0]


def _configs(ab: AgentAbstraction, cur: set[Cell], others, k: int) -> np.ndarray:
    cells = sorted(cur)
    return np.array(
        [[list(c) if a == ab.agent else list(others[a][k]) for a in ab.order] for c in cells],
        dtype=np.int64,
    ).reshape(len(cells), ab.n_members, ab.grid.dimension)


def reachable_many(
    abs_: Sequence[AgentAbstraction],
    starts: Sequence[Sequence[int]],
    others: Mapping[str, Sequence[Sequence[int]]],
    steps: int,
) -> list[Reach]:
    """:func:`reachable` of several agents in lockstep: at each step the offset patterns
    of agents sharing one offset integrator (:func:`symabs.engine.transys.shared_groups`) are
    integrated in one batch, then every agent's Post comes from the cache (the same rule
    and values as one agent at a time)."""
    cur = [{tuple(int(x) for x in s)} for s in starts]
    hist, dropped = [[c] for c in cur], [0] * len(abs_)
    for k in range(steps):
        cfgs = [_configs(ab, c, others, k) for ab, c in zip(abs_, cur, strict=True)]
        groups: dict[int, list[np.ndarray]] = {}
        owner: dict[int, AgentAbstraction] = {}
        for ab, cfg in zip(abs_, cfgs, strict=True):
            if ab.integrator is not None and len(cfg):
                groups.setdefault(id(ab.integrator), []).append(cfg - cfg[:, :1, :])
                owner[id(ab.integrator)] = ab
        for key, rels in groups.items():
            if len(rels) > 1:  # fill the shared integrator's cache at once
                owner[key].offsets(np.concatenate(rels))
        for j, (ab, cfg) in enumerate(zip(abs_, cfgs, strict=True)):
            ps, d = posts(ab, cfg)
            dropped[j] += d
            cur[j] = {tuple(s) for p in ps for s in p}
            hist[j].append(cur[j])
    return [Reach(ab.agent, h, d) for ab, h, d in zip(abs_, hist, dropped, strict=True)]


def greedy_successor(
    ab: AgentAbstraction, config: Sequence[Sequence[int]], goal: np.ndarray
) -> list[int]:
    """The successor (planning:condition) nearest to the point 0.8 of the way from chi_i(dt)
    towards ``goal`` along the planning radius."""
    ctr, eps = ab.endpoints(np.array([config], dtype=np.int64))
    succ, _ = ab.successors_at(ctr[0], float(eps[0]))
    if not succ:
        raise HypothesisViolation(
            f"Post_{ab.agent} is empty for the configuration {config} (remark:post:nonempty)",
            label="remark:post:nonempty",
        )
    d = goal - ctr[0]
    rho = max(float(ab.radius_for(eps)[0]), 0.0)
    aim = ctr[0] + (0.8 * rho) * d / max(np.linalg.norm(d), 1e-12)
    c = ab.grid.centers(np.array(succ))
    return list(succ[int(np.argmin(np.linalg.norm(c - aim, axis=1)))])


@dataclass
class ScenarioResult:
    design: Design
    steps: int
    exo_positions: dict[str, np.ndarray]
    exo_cells: dict[str, list[list[int]]]
    reach: dict[str, Reach]
    plan_agent: str | None
    plan_cells: list[list[int]]
    plan_steps: list[StepResult]
    dependent: dict[str, Reach]
    sample_plan: list[StepResult] = field(default_factory=list)

    def __repr__(self) -> str:
        return one_line(
            "ScenarioResult",
            [
                f"{self.steps} steps",
                f"{len(self.reach)} agents abstracted",
                f"plan agent {self.plan_agent}",
                f"{len(self.dependent)} dependent",
            ],
        )

    def to_json(self) -> dict[str, Any]:
        allv: dict[str, float] = {}
        landed: dict[str, bool] = {}
        for s in self.sample_plan:
            for i, v in s.max_v.items():
                allv[i] = max(allv.get(i, 0.0), v)
                landed[i] = landed.get(i, True) and s.landed[i]
        plan_v = max((max(s.max_v.values()) for s in self.plan_steps if s.max_v), default=None)
        everyone = {**self.reach, **self.dependent}
        return {
            "steps": self.steps,
            "dt": str(self.design.dt),
            "dmax": str(self.design.dmax),
            "grid": list(self.design.required_grid().counts),
            "reachable_cells": {i: len(r.union) for i, r in everyone.items()},
            "reach": {i: r.to_json() for i, r in everyone.items()},
            "plan_agent": self.plan_agent,
            "plan_cells": self.plan_cells,
            "plan_landed": all(s.ok for s in self.plan_steps),
            "plan_max_abs_v": plan_v,
            "closed_loop": {
                "method": "simulation",
                "max_abs_v": allv,
                "landed": landed,
                "all_landed": all(landed.values()) if landed else None,
                "steps": [s.to_json() for s in self.sample_plan],
            },
        }


@dataclass
class _Run:
    """The state shared by the steps of :func:`run_scenario`."""

    design: Design
    abstractions: Mapping[str, AgentAbstraction]
    K: int
    exo: dict[str, np.ndarray]
    exo_pos: dict[str, np.ndarray]
    known: dict[str, list[list[int]]]
    x0: dict[str, np.ndarray]
    start: dict[str, list[int]]
    say: Callable[[str], None]
    cl_steps: int


def _point(p, grid) -> np.ndarray:
    """A scenario point as floats, default the workspace centre."""
    if p is None:
        return np.array([float((a + b) / 2) for a, b in zip(grid.lo, grid.hi, strict=True)])
    return np.array([float(x) for x in p])


def _setup(design, abstractions, progress, cl_steps) -> _Run:
    sc, grid = design.spec.scenario, design.grid
    if sc is None:
        raise SpecError("[scenario]", None, "this needs a [scenario] section")
    K = max(1, math.floor(sc.horizon / design.dt))
    exogenous_positions(design, K)
    dt = float(design.dt)
    exo = {a: np.array([float(x) for x in v]) for a, v in sc.exogenous.items()}
    x0 = {a: np.array([float(x) for x in sc.initial[a]]) for a in design.spec.agents}
    exo_pos = {a: np.stack([x0[a] + exo[a] * k * dt for k in range(K + 1)]) for a in exo}
    known = {a: grid.cell_of(exo_pos[a]).tolist() for a in exo}
    start = {a: grid.cell_of(x0[a]).tolist() for a in design.spec.agents}
    say = progress or (lambda s: None)
    return _Run(design, abstractions, K, exo, exo_pos, known, x0, start, say, cl_steps)


def _reach_given_exogenous(run: _Run) -> dict[str, Reach]:
    ids = [
        i
        for i, ab in run.abstractions.items()
        if i not in run.exo and all(a == i or a in run.exo for a in ab.order)
    ]
    for i in ids:
        run.say(f"reachable cells of agent {i} over {run.K} steps")
    abs_ = [run.abstractions[i] for i in ids]
    got = reachable_many(abs_, [run.start[i] for i in ids], run.known, run.K)
    return dict(zip(ids, got, strict=True))


def _plan_agent(run: _Run, p: str | None, reach: dict[str, Reach]):
    """The plan agent's greedy discrete trajectory towards ``plan_goal``, in closed loop."""
    if p is None or p not in reach:
        return [], []
    run.say(f"discrete trajectory of agent {p} realised in closed loop")
    ab, grid, dt = run.abstractions[p], run.design.required_grid(), float(run.design.dt)
    goal = _point(run.design.spec.required_scenario.plan_goal, grid)
    x = {a: run.x0[a] for a in (p, *run.exo)}
    cur, cells, steps = run.start[p], [run.start[p]], []
    for k in range(run.K):
        cfg = [cur if a == p else run.known[a][k] for a in ab.order]
        nxt = greedy_successor(ab, cfg, goal)
        r = closed_loop_step(
            run.design,
            run.abstractions,
            x,
            {p: nxt},
            exogenous=run.exo,
            steps=run.cl_steps,
            agents=[p, *run.exo],
            t0=k * dt,
        )
        steps.append(r)
        x = {a: np.array(v) for a, v in r.end.items()}
        cur = grid.cell_of(x[p]).tolist()
        cells.append(cur)
    run.known[p] = cells
    return cells, steps


def _reach_given_known(run: _Run, done: set[str]) -> dict[str, Reach]:
    out = {}
    for i, ab in run.abstractions.items():
        if i not in run.exo and i not in done and all(a == i or a in run.known for a in ab.order):
            others = [a for a in ab.order if a != i]
            run.say(f"reachable cells of agent {i} given agent(s) {others}")
            out[i] = reachable(ab, run.start[i], run.known, run.K)
    return out


def _sample_plan(run: _Run) -> list[StepResult]:
    """Every agent heads for the scenario's ``goal`` through greedy successors, in closed loop."""
    run.say("sample plan of every agent in closed loop")
    grid, dt = run.design.required_grid(), float(run.design.dt)
    goal = _point(run.design.spec.required_scenario.goal, grid)
    x, out = dict(run.x0), []
    for k in range(run.K):
        cells = {a: grid.cell_of(x[a]).tolist() for a in run.design.spec.agents}
        targets = {
            i: greedy_successor(ab, [cells[a] for a in ab.order], goal)
            for i, ab in run.abstractions.items()
            if i not in run.exo
        }
        r = closed_loop_step(
            run.design,
            run.abstractions,
            x,
            targets,
            exogenous=run.exo,
            steps=run.cl_steps,
            t0=k * dt,
        )
        out.append(r)
        x = {a: np.array(v) for a, v in r.end.items()}
    return out


#: numpy seconds of one field evaluation of a closed-loop step (Section 6, measured)
_STAGE_S = 3.5e-5


def _kernel_for_closed_loops(run: _Run) -> None:
    """Load the compiled RK4 (:mod:`symabs.rigorous.compiled.rk4`) when the scenario's closed loops
    (the plan agent's and the sample plan's K steps, each a reference RK4 and a loop RK4 of
    ``cl_steps`` steps, four evaluations per step) would take longer on numpy than the
    load; :mod:`symabs.apps.closed_loop` then runs them compiled, with the same values."""
    from ..rigorous.compiled import rk4 as compiled_rk4

    evaluations = 2 * run.K * 2 * run.cl_steps * 4
    if not compiled_rk4.loaded() and compiled_rk4.pays_off(evaluations * _STAGE_S):
        compiled_rk4.warm_up()


def run_scenario(
    design: Design,
    abstractions: Mapping[str, AgentAbstraction],
    progress: Callable[[str], None] | None = None,
    cl_steps: int = 64,
) -> ScenarioResult:
    """Reachability and closed loop for the spec's ``[scenario]`` (Section 6).

    Examples
    --------
    >>> from symabs.theory.design import design
    >>> from symabs.spec.parse import load_spec
    >>> D = design(load_spec("examples/paper_section6.toml"))
    >>> abs_ = {i: AgentAbstraction(D, i) for i in D.spec.agents}
    >>> res = run_scenario(D, abs_)
    >>> res.to_json()["reachable_cells"]["1"], res.steps
    (154, 9)
    """
    run = _setup(design, abstractions, progress, cl_steps)
    _kernel_for_closed_loops(run)
    reach = _reach_given_exogenous(run)
    p = design.spec.required_scenario.plan_agent
    plan_cells, plan_steps = _plan_agent(run, p, reach)
    dependent = _reach_given_known(run, set(reach))
    sample = _sample_plan(run)
    grid = design.required_grid()
    realised = {
        a: [run.start[a]] + [grid.cell_of(np.array(r.end[a])).tolist() for r in sample]
        for a in design.spec.agents
    }
    run.known = {**realised, **run.known}
    for i, ab in abstractions.items():  # the rest: given the sample plan of the others
        if i not in run.exo and i not in reach and i not in dependent:
            run.say(f"reachable cells of agent {i} given the sample plan of the others")
            dependent[i] = reachable(ab, run.start[i], run.known, run.K)
    return ScenarioResult(
        design,
        run.K,
        run.exo_pos,
        {a: run.known[a] for a in run.exo},
        reach,
        p,
        plan_cells,
        plan_steps,
        dependent,
        sample,
    )
