"""The pieces of one agent's synthesis problem, shared by :func:`symabs.synthesis.synthesize.
synthesize`, ``table --format scs-game`` and ``symabs simulate``: the agents' initial cells,
a task's objective and kept predicates, the members' envelopes (:mod:`symabs.synthesis.game`),
agent i's robust game, and the dependency order of the controlled agents in the neighbour
graph (cooperative synthesis plans an agent after those it depends on).

Examples
--------
>>> order, cycles = dependency_order(["1", "2", "3"], {"1": ["2"], "2": [], "3": ["1"]})
>>> order, cycles
(['2', '1', '3'], {})
>>> order, cycles = dependency_order(["1", "2"], {"1": ["2"], "2": ["1"]})
>>> order, sorted(cycles.items())
(['1', '2'], [('1', ('1', '2')), ('2', ('1', '2'))])
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from ..core.errors import SpecError, UnknownAgent
from ..engine.transys import AgentAbstraction
from ..spec.tasks import AgentTask, Distance, Objective, Region, Tasks
from ..theory.design import Design
from .cooperative import exact_cell
from .envelopes import Envelope, abstraction_envelope, exogenous_envelope
from .game import GAME_MEMORY, RobustGame
from .objectives import TaskAutomaton, compile_objective

__all__ = [
    "initial_cells",
    "objective_of",
    "proposition_names",
    "keep_predicates",
    "envelopes_of",
    "robust_game",
    "dependency_order",
    "automaton_json",
]


def initial_cells(design: Design) -> dict[str, list[int]]:
    """The exact cell of every agent's initial point (faces go up)."""
    g, sc = design.required_grid(), design.spec.scenario
    if sc is None:
        raise SpecError("[scenario]", None, "synthesis needs [scenario] initial")
    return {a: exact_cell(list(p), g.lo, g.h, g.counts) for a, p in sc.initial.items()}


def objective_of(task: AgentTask) -> Objective:
    """The task's objective (every parsed task has one)."""
    if task.objective is None:
        raise SpecError(f"tasks.{task.agent}", None, "the task has no synthesis objective")
    return task.objective


def proposition_names(tasks: Tasks) -> dict[str, Region | Distance]:
    """The names an objective's propositions may use: ``[tasks.regions]`` and
    ``[tasks.predicates]``."""
    return {**tasks.regions, **tasks.predicates}


def keep_predicates(task: AgentTask, tasks: Tasks, order: Sequence[str]) -> tuple[Distance, ...]:
    """The task's kept predicates and ``min_distance`` to every other member."""
    md = tasks.min_distance
    extra = (
        ()
        if md is None
        else tuple(Distance("tasks.min_distance", order[0], j, True, md) for j in order[1:])
    )
    return (*task.keep, *extra)


def envelopes_of(design: Design, ab: AgentAbstraction, adversarial: bool) -> list[Envelope]:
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
    design: Design,
    tasks: Tasks,
    agent: str,
    *,
    adversarial: bool = False,
    abstraction: AgentAbstraction | None = None,
    memory_limit: int = GAME_MEMORY,
    regions: Mapping[str, np.ndarray] | None = None,
) -> RobustGame:
    """Agent ``agent``'s robust game for its task (what ``synthesize`` solves and
    ``table --format scs-game`` writes); ``regions`` the contract regions by agent (flat
    bool over the cells): its own is guaranteed, its members' assumed
    (:mod:`symabs.synthesis.contracts`)."""
    if agent not in tasks.agents:
        raise UnknownAgent("--agent", agent, list(tasks.agents))
    ab = abstraction or AgentAbstraction(design, agent)
    task = tasks.agents[agent]
    aut = compile_objective(objective_of(task), proposition_names(tasks))
    keep = keep_predicates(task, tasks, ab.order)
    envs = envelopes_of(design, ab, adversarial)
    regs = [None if regions is None else regions.get(a) for a in ab.order]
    return RobustGame.build(ab, envs, aut, tasks.obstacles_for(agent), keep, memory_limit, regs)


def dependency_order(
    ctrl: Sequence[str], deps: Mapping[str, Sequence[str]]
) -> tuple[list[str], dict[str, tuple[str, ...]]]:
    """(topological order, agents on a dependency cycle -> their cycle) of the controlled
    agents: an agent comes after those it depends on; the agents of one strongly connected
    component come together (sorted)."""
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


def automaton_json(aut: TaskAutomaton) -> dict[str, Any]:
    """The task automaton as a controller header records it."""
    return {
        "propositions": list(aut.propositions),
        "delta": aut.delta.tolist(),
        "initial": aut.initial,
        "accepting": sorted(aut.accepting),
        "acceptance": aut.acceptance.value,
    }
