"""What a plan on the abstractions TS_i (Definition 3.15) reports: its outcome on TS_i
(:class:`PlanOutcome`, with its exit code), each agent's (:class:`AgentOutcome`), every joint
step executed and simulated in closed loop (:class:`PlanStep`, Proposition 3.18,
discrete:transitions:result) and the whole plan (:class:`PlanResult`), under the exact
assumption :data:`PLANNER_ASSUMPTION`.  The planner itself is :mod:`symabs.apps.planner`."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import StrEnum
from fractions import Fraction
from typing import Any

import numpy as np

from ..core.display import facts_html, facts_repr, one_line
from ..core.exact import fraction_str
from ..core.status import ExitCode
from ..spec.tasks import Tasks
from ..theory.design import Design
from .closed_loop import StepResult

__all__ = [
    "PLANNER_ASSUMPTION",
    "EXIT_CODES",
    "PlanOutcome",
    "AgentStatus",
    "AgentOutcome",
    "PlanStep",
    "PlanResult",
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
    vmax: float = math.inf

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
