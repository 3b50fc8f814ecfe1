"""Reachable cells over a horizon and the scenario of Section 6.

:func:`reachable` propagates the set of cells of one agent through its
transition system TS_i given the discrete trajectories of the other members
of its m-neighbour set.  :func:`run_scenario` reproduces Section 6: agent 2
moves with constant velocity (-1, -4); the reachable cells of agents 1 and 3
given agent 2; a discrete trajectory of agent 3 chosen from its reachable
cells and realised by the closed loop; the reachable cells of agent 4 given
it; and a sample plan of every agent executed in closed loop.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .certificates import Design
from .control import StepResult, closed_loop_step
from .errors import SpecError
from .transys import AgentAbstraction

__all__ = ["Reach", "reachable", "ScenarioResult", "run_scenario", "greedy_successor"]

Cell = tuple[int, ...]


@dataclass
class Reach:
    """Cells reachable by one agent at each step, and their union."""

    agent: str
    steps: list[set[Cell]]
    dropped: int = 0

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


def _posts(
    ab: AgentAbstraction, configs: list[list[Sequence[int]]]
) -> tuple[list[list[list[int]]], int]:
    if not configs:
        return [], 0
    out, dropped = [], 0
    for c in ab.endpoints(np.array(configs, dtype=np.int64)):
        s, d = ab.successors_at(c)
        out.append(s)
        dropped += d
    return out, dropped


def reachable(
    ab: AgentAbstraction,
    start: Sequence[int],
    others: Mapping[str, Sequence[Sequence[int]]],
    steps: int,
) -> Reach:
    """Reachable cells of ``ab.agent`` for ``steps`` steps; ``others[a][k]`` is the cell of
    member ``a`` of the m-neighbour set at step k."""
    cur: set[Cell] = {tuple(int(x) for x in start)}
    hist = [cur]
    dropped = 0
    for k in range(steps):
        cells = sorted(cur)
        configs = [
            [list(c) if a == ab.agent else list(others[a][k]) for a in ab.order] for c in cells
        ]
        posts, d = _posts(ab, configs)
        dropped += d
        cur = {tuple(s) for p in posts for s in p}
        hist.append(cur)
    return Reach(ab.agent, hist, dropped)


def greedy_successor(
    ab: AgentAbstraction, config: list[Sequence[int]], goal: np.ndarray
) -> list[int]:
    """The successor (planning:condition) whose closest point to chi_i(dt) lies nearest to
    ``goal``-ward: the cell containing chi_i(dt) + (radius) * unit(goal - chi_i(dt))."""
    center = ab.endpoints(np.array([config], dtype=np.int64))[0]
    succ, _ = ab.successors_at(center)
    if not succ:
        raise ValueError(f"Post_{ab.agent} is empty for {config}")
    d = goal - center
    aim = center + (0.8 * ab.radius) * d / max(np.linalg.norm(d), 1e-12)
    ctr = ab.grid.centers(np.array(succ))
    return list(succ[int(np.argmin(np.linalg.norm(ctr - aim, axis=1)))])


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

    def to_json(self) -> dict[str, Any]:
        allv: dict[str, float] = {}
        landed: dict[str, bool] = {}
        for s in self.sample_plan:
            for i, v in s.max_v.items():
                allv[i] = max(allv.get(i, 0.0), v)
                landed[i] = landed.get(i, True) and s.landed[i]
        plan_v = max((max(s.max_v.values()) for s in self.plan_steps if s.max_v), default=None)
        return {
            "steps": self.steps,
            "dt": str(self.design.dt),
            "dmax": str(self.design.dmax),
            "grid": list(self.design.grid.counts),
            "reachable_cells": {
                i: r.union.__len__() for i, r in {**self.reach, **self.dependent}.items()
            },
            "reach": {i: r.to_json() for i, r in {**self.reach, **self.dependent}.items()},
            "plan_agent": self.plan_agent,
            "plan_cells": self.plan_cells,
            "plan_landed": all(s.ok for s in self.plan_steps),
            "plan_max_abs_v": plan_v,
            "closed_loop": {
                "max_abs_v": allv,
                "landed": landed,
                "all_landed": all(landed.values()) if landed else None,
                "steps": [s.to_json() for s in self.sample_plan],
            },
        }


def run_scenario(
    design: Design,
    abstractions: Mapping[str, AgentAbstraction],
    progress: Callable[[str], None] | None = None,
    cl_steps: int = 64,
) -> ScenarioResult:
    """Reachability and closed loop for the spec's ``[scenario]`` (Section 6)."""
    spec = design.spec
    sc = spec.scenario
    if sc is None:
        raise ValueError("the spec has no [scenario]")
    grid = design.grid
    dt = float(design.dt)
    K = max(1, math.floor(float(sc.horizon) / dt))
    say = progress or (lambda s: None)
    exo = {
        a: (np.array([float(x) for x in sc.initial[a]]), np.array([float(x) for x in v]))
        for a, v in sc.exogenous.items()
    }
    for a, vel in sc.exogenous.items():  # exact: an exogenous agent must stay in the workspace
        for k in range(K + 1):
            pos = [x + w * k * design.dt for x, w in zip(sc.initial[a], vel, strict=True)]
            if not all(
                lo <= x <= hi for x, (lo, hi) in zip(pos, spec.system.workspace, strict=True)
            ):
                raise SpecError(
                    f"scenario.exogenous.{a}",
                    [str(w) for w in vel],
                    f"agent {a} leaves the workspace at t = {k * design.dt} <= horizon "
                    f"{sc.horizon}; cells are never clipped",
                )
    exo_fun = {a: (lambda t, p=p, v=v: p + v * t) for a, (p, v) in exo.items()}
    exo_pos = {a: np.stack([exo_fun[a](k * dt) for k in range(K + 1)]) for a in exo}
    exo_cells = {a: grid.cell_of(exo_pos[a]).tolist() for a in exo}
    known = {a: exo_cells[a] for a in exo}
    x0 = {a: np.array([float(x) for x in sc.initial[a]]) for a in spec.agents}
    start = {a: grid.cell_of(x0[a]).tolist() for a in spec.agents}
    reach: dict[str, Reach] = {}
    for i, ab in abstractions.items():
        if i in exo:
            continue
        if all(a == i or a in exo for a in ab.order):
            say(f"reachable cells of agent {i} over {K} steps")
            reach[i] = reachable(ab, start[i], known, K)
    plan_cells: list[list[int]] = []
    plan_steps: list[StepResult] = []
    p = sc.plan_agent
    if p is not None and p in reach:
        say(f"discrete trajectory of agent {p} realised in closed loop")
        ab = abstractions[p]
        x = {a: x0[a] for a in (p, *exo)}
        cur = start[p]
        plan_cells = [cur]
        goal = np.array([float((a + b) / 2) for a, b in zip(grid.lo, grid.hi, strict=True)])
        for k in range(K):
            cfg = [cur if a == p else known[a][k] for a in ab.order]
            nxt = greedy_successor(ab, cfg, goal - np.array([0.0] * (grid.dimension - 1) + [5.0]))
            r = closed_loop_step(
                design,
                abstractions,
                x,
                {p: nxt},
                exogenous=exo_fun,
                t0=k * dt,
                steps=cl_steps,
                agents=[p, *exo],
            )
            plan_steps.append(r)
            x = {a: np.array(v) for a, v in r.end.items()}
            cur = grid.cell_of(x[p]).tolist()
            plan_cells.append(cur)
        known[p] = plan_cells
    dependent: dict[str, Reach] = {}
    for i, ab in abstractions.items():
        if i in exo or i in reach:
            continue
        if all(a == i or a in known for a in ab.order):
            say(f"reachable cells of agent {i} given agent(s) {[a for a in ab.order if a != i]}")
            dependent[i] = reachable(ab, start[i], known, K)
    say("sample plan of every agent in closed loop")
    sample: list[StepResult] = []
    x = dict(x0)
    goal = np.array([float((a + b) / 2) for a, b in zip(grid.lo, grid.hi, strict=True)])
    for k in range(K):
        cells = {a: grid.cell_of(x[a]).tolist() for a in spec.agents}
        targets = {}
        for i, ab in abstractions.items():
            if i in exo:
                continue
            cfg = [cells[a] for a in ab.order]
            targets[i] = greedy_successor(ab, cfg, goal)
        r = closed_loop_step(
            design, abstractions, x, targets, exogenous=exo_fun, t0=k * dt, steps=cl_steps
        )
        sample.append(r)
        x = {a: np.array(v) for a, v in r.end.items()}
    # agents still without a reachable set: given the others' cells along the sample plan
    realised = {
        a: [start[a]] + [grid.cell_of(np.array(r.end[a])).tolist() for r in sample]
        for a in spec.agents
    }
    for i, ab in abstractions.items():
        if i in exo or i in reach or i in dependent:
            continue
        say(f"reachable cells of agent {i} given the sample plan of the others")
        dependent[i] = reachable(ab, start[i], {**realised, **known}, K)
    return ScenarioResult(
        design, K, exo_pos, exo_cells, reach, p, plan_cells, plan_steps, dependent, sample
    )
