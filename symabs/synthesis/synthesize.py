"""``synthesize(certificate, tasks, mode=...)``: per-agent controllers for the ``[tasks]``
objectives on the abstractions TS_i (Definition 3.15 individual:ts), executed by the hybrid
feedback laws of Proposition 3.18 (discrete:transitions:result).

Modes (:class:`symabs.spec.tasks.SynthesisMode`; the command's ``--mode`` overrides a task's
``mode``):

* ROBUST: agent i's game (:mod:`symabs.synthesis.game`) against its members' envelopes,
  solved by fixed points (:mod:`symabs.synthesis.fixed_points`); the initial configuration
  is winning or not, for every future (no horizon);
* COOPERATIVE: agents in the dependency order of the neighbour graph, each planned on TS_i
  with the plans of those it depends on (:mod:`symabs.synthesis.cooperative`), within the
  horizon;
* AUTO: cooperative where every controlled agent i depends on is planned (acyclic, or its
  dependency cycle planned jointly, :mod:`symabs.synthesis.joint`), else robust where the
  game fits the budget, else refused with the estimate (unknown).

Every agent's verdict rests on ``synthesis.<i>``, its envelopes and the certificate's
``agent.<i>.planning``; the whole on ``synthesis.composition``
(:data:`symabs.synthesis.result.COMPOSITION`).
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from ..certify.obligations import Obligation, exact_obligation, resolve
from ..certify.verify import Certificate
from ..core.errors import ResourceRefusal, SpecError, UnknownAgent
from ..core.exact import fraction_str
from ..core.status import Status
from ..engine.transys import AgentAbstraction, shared_groups
from ..spec.tasks import AgentTask, Distance, Objective, SynthesisMode, Tasks
from .controller import AgentController
from .cooperative import cell_labels, exact_cell, exogenous_cells, free_plan, plan_cooperative
from .fixed_points import solve
from .game import GAME_MEMORY, RobustGame, abstraction_envelope, exogenous_envelope
from .joint import Current, plan_joint
from .objectives import TaskAutomaton, compile_objective
from .result import COMPOSITION, AgentSynthesis, SynthesisResult

__all__ = [
    "synthesize",
    "initial_cells",
    "keep_predicates",
    "robust_game",
    "envelopes_of",
    "objective_of",
]


def initial_cells(design) -> dict[str, list[int]]:
    """The exact cell of every agent's initial point (faces go up)."""
    g, sc = design.grid, design.spec.scenario
    return {a: exact_cell(list(p), g.lo, g.h, g.counts) for a, p in sc.initial.items()}


def objective_of(task: AgentTask) -> Objective:
    """The task's objective (every parsed task has one)."""
    if task.objective is None:
        raise SpecError(f"tasks.{task.agent}", None, "the task has no synthesis objective")
    return task.objective


def keep_predicates(task: AgentTask, tasks: Tasks, order: Sequence[str]) -> tuple[Distance, ...]:
    """The task's kept predicates and ``min_distance`` to every other member."""
    md = tasks.min_distance
    extra = (
        ()
        if md is None
        else tuple(Distance("tasks.min_distance", order[0], j, True, md) for j in order[1:])
    )
    return (*task.keep, *extra)


def envelopes_of(design, ab: AgentAbstraction, adversarial: bool):
    """The envelopes of agent i's members (order[1:]): exogenous ones from their velocity,
    controlled ones from their abstraction (:mod:`symabs.synthesis.game`)."""
    exo = design.spec.scenario.exogenous if design.spec.scenario is not None else {}
    return [
        exogenous_envelope(design, j, ab.agent, exo[j], adversarial)
        if j in exo
        else abstraction_envelope(design, j, ab.agent)
        for j in ab.order[1:]
    ]


def robust_game(
    design,
    tasks: Tasks,
    agent: str,
    *,
    adversarial: bool = False,
    abstraction: AgentAbstraction | None = None,
    memory_limit: int = GAME_MEMORY,
) -> RobustGame:
    """Agent ``agent``'s robust game for its task (what ``synthesize`` solves and
    ``table --format scs-game`` writes)."""
    if agent not in tasks.agents:
        raise UnknownAgent("--agent", agent, list(tasks.agents))
    ab = abstraction or AgentAbstraction(design, agent)
    task = tasks.agents[agent]
    aut = compile_objective(objective_of(task), {**tasks.regions, **tasks.predicates})
    keep = keep_predicates(task, tasks, ab.order)
    envs = envelopes_of(design, ab, adversarial)
    return RobustGame.build(ab, envs, aut, tasks.obstacles_for(agent), keep, memory_limit)


def _dependency_order(ctrl: Sequence[str], deps: Mapping[str, list[str]]):
    """(topological order, agents on a dependency cycle) of the controlled agents."""
    import networkx as nx

    g = nx.DiGraph()
    g.add_nodes_from(ctrl)
    g.add_edges_from((i, j) for i in ctrl for j in deps[i])
    cyc = {
        a: tuple(sorted(c)) for c in nx.strongly_connected_components(g) if len(c) > 1 for a in c
    }
    cond = nx.condensation(g)
    order = [
        a
        for c in reversed(list(nx.topological_sort(cond)))
        for a in sorted(cond.nodes[c]["members"])
    ]
    return order, cyc


def synthesize(
    certificate: Certificate,
    tasks: Tasks,
    mode: SynthesisMode = SynthesisMode.AUTO,
    *,
    agents: Sequence[str] | None = None,
    abstractions: Mapping[str, AgentAbstraction] | None = None,
    horizon: int | None = None,
    adversarial: bool = False,
    memory_limit: int = GAME_MEMORY,
    spec_sha256: str | None = None,
    progress: Callable[[str], None] | None = None,
) -> SynthesisResult:
    """Synthesise a controller per task (module docstring).

    Parameters
    ----------
    certificate : :func:`symabs.certify.verify.verify` of the spec (not re-verified).
    tasks : the validated ``[tasks]``.
    mode : AUTO, ROBUST or COOPERATIVE for every agent (AUTO: each task's own ``mode``).
    agents : the agents to synthesise (default: every agent with a task).
    abstractions : TS_i per agent to reuse.
    horizon : steps of the cooperative plans (default floor(scenario.horizon / dt)).
    adversarial : exogenous members move anywhere within their speed (robust games).
    memory_limit : bytes a robust game may take; above, refused with the estimate.
    spec_sha256 : recorded in the controllers' header.

    Returns
    -------
    SynthesisResult
        exit 0 every task won from the initial configuration, 1 one lost, 3 unknown.
    """
    say = progress or (lambda s: None)
    D = certificate.design
    sc = D.spec.scenario
    if sc is None or D.grid is None:
        raise SpecError("[scenario]", None, "synthesis needs [scenario] initial and a workspace")
    exo = dict(sc.exogenous)
    for i in tasks.agents:
        if i in exo:
            raise SpecError(
                f"tasks.{i}", i, "the agent is exogenous ([scenario] exogenous): not controlled"
            )
    chosen = list(agents) if agents else list(tasks.agents)
    for i in chosen:
        if i not in tasks.agents:
            raise UnknownAgent("--agent", i, list(tasks.agents))
    K = max(1, math.floor(sc.horizon / D.dt)) if horizon is None else int(horizon)
    if K < 1:
        raise SpecError("horizon", horizon, "expected a number of steps >= 1")
    ctrl = [a for a in D.spec.agents if a not in exo]
    abs_: dict[str, AgentAbstraction] = dict(abstractions or {})
    for a in ctrl:
        abs_.setdefault(a, AgentAbstraction(D, a))
    group = {a: abs_[a] for a in ctrl}
    shared_groups(group)  # agents with one reference IVP share their integrations
    abs_.update(group)
    deps = {a: [j for j in abs_[a].order[1:] if j not in exo] for a in ctrl}
    order, cyc = _dependency_order(ctrl, deps)
    init = initial_cells(D)
    names = {**tasks.regions, **tasks.predicates}
    run = _Run(D, tasks, abs_, exo, init, K, adversarial, memory_limit, names, say)
    for i in order:
        if i not in chosen:
            continue
        task = tasks.agents[i]
        want: SynthesisMode = (
            mode if mode is not SynthesisMode.AUTO else (task.mode or SynthesisMode.AUTO)
        )
        run.agent(i, task, want, deps[i], cyc.get(i))
    return run.finish(certificate, chosen, spec_sha256)


@dataclasses.dataclass
class _Run:
    D: Any
    tasks: Tasks
    abs_: dict[str, AgentAbstraction]
    exo: dict
    init: dict[str, list[int]]
    K: int
    adversarial: bool
    memory_limit: int
    names: dict
    say: Callable[[str], None]
    plans: dict[str, list] = dataclasses.field(default_factory=dict)
    out: dict[str, AgentSynthesis] = dataclasses.field(default_factory=dict)
    ctrls: dict[str, AgentController] = dataclasses.field(default_factory=dict)
    obligations: list[Obligation] = dataclasses.field(default_factory=list)
    _exo_cells: dict | None = None
    _joint: dict = dataclasses.field(default_factory=dict)
    _visiting: set = dataclasses.field(default_factory=set)

    def exo_cells(self) -> dict:
        if self._exo_cells is None:
            self._exo_cells = exogenous_cells(self.D, self.K)
        return self._exo_cells

    def known_cells(self, j: str) -> list | None:
        """Cells of agent j at t = 0..K when they are known (exogenous or planned), after
        planning a controlled agent without a task (free plan) if it has none."""
        if j in self.exo:
            return self.exo_cells()[j]
        if j in self.plans:
            return self.plans[j]
        if j in self.tasks.agents or j in self._visiting:
            return None  # a task of its own, not planned cooperatively (or a free cycle)
        ab = self.abs_[j]
        known = {}
        self._visiting.add(j)
        try:
            for k in ab.order[1:]:
                c = self.known_cells(k)
                if c is None:
                    return None
                known[k] = c
        finally:
            self._visiting.discard(j)
        self.plans[j] = free_plan(ab, self.init[j], known, self.K)
        return self.plans[j]

    def agent(self, i: str, task: AgentTask, want: SynthesisMode, deps: list[str], cycle):
        ab = self.abs_[i]
        aut = compile_objective(objective_of(task), self.names)
        keep = keep_predicates(task, self.tasks, ab.order)
        known: dict[str, list] | None = None
        why = ""
        if want is not SynthesisMode.ROBUST:
            if cycle is not None:
                done = self.joint(cycle)
                if done is None:
                    return  # planned jointly with its dependency cycle
                why = done
            else:
                known = {}
                for j in ab.order[1:]:
                    c = self.known_cells(j)
                    if c is None:
                        why = f"depends on agent {j}, which is not planned cooperatively"
                        known = None
                        break
                    known[j] = c
        if known is not None:
            reason = (
                "requested"
                if want is SynthesisMode.COOPERATIVE
                else "every agent it depends on is planned"
            )
            self.cooperative(i, task, aut, keep, known, reason)
        elif want is SynthesisMode.COOPERATIVE:
            self.out[i] = self.unknown(i, "cooperative", why, task, aut)
        else:
            self.robust(i, task, aut, keep, "requested" if want is SynthesisMode.ROBUST else why)

    def joint(self, cycle: tuple[str, ...]) -> str | None:
        """Plan a dependency cycle jointly (:mod:`symabs.synthesis.joint`), once; None when
        its agents were planned (found or proved infeasible), else why not."""
        key = ("joint", cycle)
        if key in self._joint:
            return self._joint[key]
        D, t0 = self.D, time.perf_counter()
        outside = sorted({j for a in cycle for j in self.abs_[a].order[1:] if j not in cycle})
        known = {}
        for j in outside:
            c = self.known_cells(j)
            if c is None:
                self._joint[key] = f"the cycle {list(cycle)} depends on agent {j}, not planned"
                return self._joint[key]
            known[j] = c
        tasks = [a for a in cycle if a in self.tasks.agents]
        automata = {
            a: compile_objective(objective_of(self.tasks.agents[a]), self.names) for a in tasks
        }
        current: dict[str, list[int]] = {}
        labelers = {}
        for a in tasks:
            ab = self.abs_[a]
            view = {m: Current(m, current, known) for m in ab.order[1:]}
            keep = keep_predicates(self.tasks.agents[a], self.tasks, ab.order)
            labelers[a] = cell_labels(
                automata[a], D.grid, ab.order, self.tasks.obstacles_for(a), keep, view
            )
        self.say(f"agents {list(cycle)}: a joint cooperative plan over {self.K} steps")
        jp = plan_joint(
            self.abs_, list(cycle), automata, labelers, current, self.init, known, self.K
        )
        if jp.status in ("unsupported", "budget"):
            self._joint[key] = (
                f"on the dependency cycle {list(cycle)}; joint plan refused: {jp.reason}"
            )
            return self._joint[key]
        self._joint[key] = None
        win0 = jp.status == "found"
        for a in cycle:
            if win0:
                self.plans[a] = jp.cells[a]
        self._record_joint(cycle, automata, jp, time.perf_counter() - t0)
        return None

    def _record_joint(self, cycle, automata, jp, seconds: float) -> None:
        """The outcome, obligation and controller of every task agent of a joint plan."""
        win0 = jp.status == "found"
        for a, aut in automata.items():
            verdict = Status.from_fuzzy(win0)
            self.obligations.append(
                Obligation(
                    id=f"synthesis.{a}",
                    label="individual:ts",
                    claim=f"the joint plan of {list(cycle)} on the product of their TS_i satisfies agent "
                    f"{a}'s task within {self.K} steps",
                    verdict=verdict,
                    method="graph",
                    detail=jp.reason or "found",
                    agent=a,
                    premises=tuple(f"agent.{b}.planning" for b in cycle),
                )
            )
            plan = {
                "status": jp.status,
                "cells": jp.cells.get(a, []),
                "layer_sizes": jp.layers,
                "automaton_states": jp.automaton_states.get(a, []),
                "joint_with": list(cycle),
                "value": None,
                "reason": jp.reason,
            }
            self.out[a] = AgentSynthesis(
                a,
                "cooperative",
                f"planned jointly with its dependency cycle {list(cycle)}",
                objective_of(self.tasks.agents[a]).kind.value,
                aut.acceptance.value,
                verdict,
                win0,
                jp.reason,
                sum(jp.layers),
                0,
                None,
                self.K,
                {"plan": seconds},
                plan=plan,
            )
            self.ctrls[a] = AgentController(
                a,
                "cooperative",
                {
                    "mode": "cooperative",
                    "order": list(self.abs_[a].order),
                    "automaton": _automaton_json(aut),
                    "plan": jp.cells.get(a, []),
                    "automaton_states": jp.automaton_states.get(a, []),
                    "horizon": self.K,
                    "joint_with": list(cycle),
                },
            )

    def unknown(self, i, mode, why, task, aut, reason="") -> AgentSynthesis:
        self.obligations.append(
            Obligation(
                id=f"synthesis.{i}",
                label="individual:ts",
                claim=f"agent {i} wins its task",
                verdict=Status.UNKNOWN,
                method="graph",
                detail=reason or why,
                agent=i,
            )
        )
        return AgentSynthesis(
            i,
            mode,
            why,
            task.objective.kind.value,
            aut.acceptance.value,
            Status.UNKNOWN,
            None,
            reason or why,
        )

    def robust(self, i, task, aut: TaskAutomaton, keep, why: str) -> None:
        D, ab = self.D, self.abs_[i]
        t0 = time.perf_counter()
        envs = envelopes_of(D, ab, self.adversarial)
        self.say(f"agent {i}: robust game over {D.grid.n_cells:,}^{ab.n_members} configurations")
        try:
            game = robust_game(
                D,
                self.tasks,
                i,
                adversarial=self.adversarial,
                abstraction=ab,
                memory_limit=self.memory_limit,
            )
        except ResourceRefusal as exc:
            self.out[i] = self.unknown(
                i, "robust", why or "requested", task, aut, f"refused: {exc}"
            )
            self.out[i].states = D.grid.n_cells**ab.n_members
            return
        except SpecError as exc:
            if exc.field != f"agents.{i}.dynamics":
                raise  # bad input in the task (exit 2)
            self.out[i] = self.unknown(i, "robust", why or "requested", task, aut, exc.problem)
            return
        t1 = time.perf_counter()
        sol = solve(
            game, game.labels, game.allowed, aut.delta, aut.accepting_mask(), aut.acceptance
        )
        s0 = int(
            np.ravel_multi_index(
                tuple(np.concatenate([self.init[a] for a in ab.order])), game.shape
            )
        )
        q0 = aut.initial
        win0 = bool(sol.win[q0, s0]) if sol.complete else None
        verdict = Status.from_fuzzy(win0)
        detail = (
            "the initial configuration is in the winning domain"
            if win0
            else "the initial configuration is outside the winning domain (proved on the game)"
            if win0 is False
            else f"stopped after {sol.iterations} rounds (budget)"
        )
        self.obligations += [e.obligation for e in envs]
        self.obligations.append(
            Obligation(
                id=f"synthesis.{i}",
                label="individual:ts",
                claim=(
                    f"agent {i} wins its {aut.acceptance.value} game on TS_{i} against its "
                    "members' envelopes"
                ),
                verdict=verdict,
                method="graph",
                detail=detail,
                agent=i,
                premises=(*(e.obligation.id for e in envs), f"agent.{i}.planning"),
            )
        )
        secs = {**game.seconds, "build": t1 - t0, "solve": sol.seconds}
        self.out[i] = AgentSynthesis(
            i,
            "robust",
            why or "requested",
            task.objective.kind.value,
            aut.acceptance.value,
            verdict,
            win0,
            detail,
            game.n_states * aut.n_states,
            game.n_edges * aut.n_states,
            int(np.count_nonzero(sol.win)),
            sol.iterations,
            secs,
            envelopes=[e.to_json() for e in envs],
        )
        self.ctrls[i] = AgentController(
            i,
            "robust",
            {
                "mode": "robust",
                "order": list(ab.order),
                "counts": list(D.grid.counts),
                "automaton": _automaton_json(aut),
                "envelopes": [
                    {
                        "agent": e.agent,
                        "offsets": e.offsets.tolist(),
                        "leaves_loses": e.leaves_loses,
                    }
                    for e in envs
                ],
                "winning_states": int(np.count_nonzero(sol.win)),
                "winning_from_initial": win0,
            },
            sol.rank,
            game.labels,
        )

    def cooperative(self, i, task, aut: TaskAutomaton, keep, known, why: str) -> None:
        D, ab = self.D, self.abs_[i]
        t0 = time.perf_counter()
        self.say(f"agent {i}: cooperative plan over {self.K} steps")
        labels_at = cell_labels(aut, D.grid, ab.order, self.tasks.obstacles_for(i), keep, known)
        plan = plan_cooperative(ab, aut, self.init[i], known, self.K, labels_at)
        win0 = {"found": True, "infeasible": False}.get(plan.status)
        verdict = Status.from_fuzzy(win0)
        if plan.status == "found":
            self.plans[i] = plan.cells
        planned = [j for j in ab.order[1:] if j not in self.exo]
        self.obligations.append(
            Obligation(
                id=f"synthesis.{i}",
                label="individual:ts",
                claim=f"agent {i}'s plan on TS_{i} satisfies its task within {self.K} steps, with the "
                f"planned cells of {planned or 'no controlled agent'}",
                verdict=verdict,
                method="graph",
                detail=plan.reason or f"found (value {plan.value})",
                agent=i,
                premises=(
                    f"agent.{i}.planning",
                    *(
                        f"synthesis.{j}" if j in self.tasks.agents else f"agent.{j}.planning"
                        for j in planned
                    ),
                ),
            )
        )
        self.out[i] = AgentSynthesis(
            i,
            "cooperative",
            why,
            task.objective.kind.value,
            aut.acceptance.value,
            verdict,
            win0,
            plan.reason,
            sum(plan.layers) * aut.n_states,
            plan.edges * aut.n_states,
            None,
            self.K,
            {"plan": time.perf_counter() - t0},
            plan=plan.to_json(),
        )
        self.ctrls[i] = AgentController(
            i,
            "cooperative",
            {
                "mode": "cooperative",
                "order": list(ab.order),
                "automaton": _automaton_json(aut),
                "plan": plan.cells,
                "automaton_states": plan.automaton_states,
                "horizon": self.K,
            },
        )

    def uncovered_pairs(self, chosen) -> list[tuple[str, str]]:
        """Pairs of agents ``tasks.min_distance`` speaks of (any two) that no synthesised
        agent keeps apart: neither is synthesised with the other in its m-neighbour set."""
        if self.tasks.min_distance is None:
            return []
        ids = list(self.D.spec.agents)
        kept = {frozenset((i, j)) for i in chosen if i in self.out for j in self.abs_[i].order[1:]}
        return [
            (a, b) for k, a in enumerate(ids) for b in ids[k + 1 :] if frozenset((a, b)) not in kept
        ]

    def finish(self, certificate, chosen, sha) -> SynthesisResult:
        ctrl = [a for a in self.D.spec.agents if a not in self.exo]
        loose = self.uncovered_pairs(chosen)
        comp = exact_obligation(
            "synthesis.composition",
            "discrete:transitions:result",
            COMPOSITION,
            None if loose else True,
            detail=(
                f"tasks.min_distance between {len(loose)} pairs of agents is kept by no "
                f"synthesised agent (neither has the other in its m-neighbour set), e.g. "
                f"{loose[:20]}: not guaranteed"
                if loose
                else ""
            ),
            premises=(
                *(f"synthesis.{i}" for i in chosen),
                *(f"agent.{k}.{w}" for k in ctrl for w in ("planning", "control")),
            ),
        )
        obs = [dataclasses.replace(o) for o in certificate.obligations] + self.obligations + [comp]
        resolve(obs)
        by = {o.id: o for o in obs}
        for i, a in self.out.items():
            mine = by[f"synthesis.{i}"]
            a.status = mine.status
            a.rests_on = ("synthesis.composition", mine.id, *mine.premises)
        res_agents = {i: self.out[i] for i in chosen if i in self.out}
        header = {
            "spec_sha256": sha,
            "design": {
                "dt": fraction_str(self.D.dt),
                "grid": list(self.D.grid.counts),
                "workspace": [
                    [fraction_str(a), fraction_str(b)]
                    for a, b in zip(self.D.grid.lo, self.D.grid.hi, strict=True)
                ],
            },
            "horizon_steps": self.K,
            # the cells planned for controlled agents without a task that cooperative plans
            # rely on (simulate replays them with --neighbours planned)
            "free_plans": {a: c for a, c in self.plans.items() if a not in self.tasks.agents and c},
        }
        return SynthesisResult(
            res_agents,
            obs,
            {i: c for i, c in self.ctrls.items() if i in res_agents},
            self.K,
            header,
        )


def _automaton_json(aut: TaskAutomaton) -> dict[str, Any]:
    return {
        "propositions": list(aut.propositions),
        "delta": aut.delta.tolist(),
        "initial": aut.initial,
        "accepting": sorted(aut.accepting),
        "acceptance": aut.acceptance.value,
    }
