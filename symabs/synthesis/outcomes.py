"""What one agent's synthesis records: its obligation ``synthesis.<i>``
(:mod:`symabs.certify.obligations`), its :class:`~symabs.synthesis.result.AgentSynthesis`
and its controller (:mod:`symabs.synthesis.controller`), for a robust game, a cooperative
plan, a joint plan of a dependency cycle (:mod:`symabs.synthesis.joint`) or an undecided
agent.

A robust verdict rests on the members' envelope obligations and ``agent.<i>.planning``; a
cooperative one on ``agent.<i>.planning`` and, per controlled member, its own synthesis
(a task agent) or its planning obligation (a free plan); a joint one on every cycle
agent's planning obligation.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from ..certify.obligations import Obligation
from ..core.status import Status
from ..engine.transys import AgentAbstraction
from ..spec.tasks import AgentTask
from .controller import AgentController
from .cooperative import Plan
from .envelopes import Envelope
from .fixed_points import Solution
from .game import RobustGame
from .joint import JointPlan
from .lasso_plan import LassoPlan
from .objectives import Acceptance, TaskAutomaton
from .problem import automaton_json, objective_of
from .result import AgentSynthesis

__all__ = [
    "Outcome",
    "unknown_outcome",
    "robust_outcome",
    "cooperative_outcome",
    "lasso_outcome",
    "joint_outcomes",
    "bounded_verdict",
]


@dataclass
class Outcome:
    """One agent's record: its obligations (``synthesis.<i>`` last), result, controller."""

    obligations: list[Obligation]
    synthesis: AgentSynthesis
    controller: AgentController | None = None


def _obligation(
    i: str, claim: str, status: Status, detail: str, premises: Sequence[str] = ()
) -> Obligation:
    return Obligation(
        id=f"synthesis.{i}",
        label="individual:ts",
        claim=claim,
        verdict=status,
        method="graph",
        detail=detail,
        agent=i,
        premises=tuple(premises),
    )


def unknown_outcome(
    i: str, mode: str, why: str, task: AgentTask, aut: TaskAutomaton, reason: str = ""
) -> Outcome:
    """An agent left undecided (refused, or its mode impossible): status unknown (resting on
    its planning obligation, as a decided one would)."""
    ob = _obligation(
        i, f"agent {i} wins its task", Status.UNKNOWN, reason or why, (f"agent.{i}.planning",)
    )
    kind = objective_of(task).kind.value
    syn = AgentSynthesis(
        i, mode, why, kind, aut.acceptance.value, Status.UNKNOWN, None, reason or why
    )
    return Outcome([ob], syn)


def robust_outcome(
    i: str,
    why: str,
    task: AgentTask,
    aut: TaskAutomaton,
    ab: AgentAbstraction,
    game: RobustGame,
    envs: Sequence[Envelope],
    sol: Solution,
    start: Mapping[str, Sequence[int]],
    seconds: dict[str, float],
) -> Outcome:
    """Agent i's robust game solved: winning from the initial configuration or not (proved
    on the game), or undecided when the solver stopped on its budget."""
    cfg = np.concatenate([np.asarray(start[a]) for a in ab.order])
    s0 = int(np.ravel_multi_index(tuple(cfg), game.shape))
    win0 = bool(sol.win[aut.initial, s0]) if sol.complete else None
    verdict = Status.from_fuzzy(win0)
    detail = (
        "the initial configuration is in the winning domain"
        if win0
        else "the initial configuration is outside the winning domain (proved on the game)"
        if win0 is False
        else f"stopped after {sol.iterations} rounds (budget)"
    )
    claim = (
        f"agent {i} wins its {aut.acceptance.value} game on TS_{i} against its members' envelopes"
    )
    premises = (*(e.obligation.id for e in envs), f"agent.{i}.planning")
    obligations = [e.obligation for e in envs] + [_obligation(i, claim, verdict, detail, premises)]
    winning = int(np.count_nonzero(sol.win))
    syn = AgentSynthesis(
        i,
        "robust",
        why,
        objective_of(task).kind.value,
        aut.acceptance.value,
        verdict,
        win0,
        detail,
        game.n_states * aut.n_states,
        game.n_edges * aut.n_states,
        winning,
        sol.iterations,
        {**game.seconds, **seconds, "solve": sol.seconds},
        envelopes=[e.to_json() for e in envs],
    )
    header = {
        "mode": "robust",
        "order": list(ab.order),
        "counts": list(game.grid.counts),
        "automaton": automaton_json(aut),
        "envelopes": [
            {"agent": e.agent, "offsets": e.offsets.tolist(), "leaves_loses": e.leaves_loses}
            for e in envs
        ],
        "winning_states": winning,
        "winning_from_initial": win0,
    }
    ctrl = AgentController(i, "robust", header, sol.rank, game.labels)
    return Outcome(obligations, syn, ctrl)


def cooperative_outcome(
    i: str,
    why: str,
    task: AgentTask,
    aut: TaskAutomaton,
    ab: AgentAbstraction,
    plan: Plan,
    planned: Sequence[str],
    task_agents: Sequence[str],
    K: int,
    seconds: float,
    note: str = "",
) -> Outcome:
    """Agent i's cooperative plan within the horizon of K steps (found, proved infeasible on
    the layers, or refused on the budget); ``planned`` its controlled members; ``note`` why
    no lasso plan was made (a task that must hold forever)."""
    win0, reason = bounded_verdict(aut, plan.status, plan.reason, K)
    if note and win0 is not True:
        reason = f"{reason}; no lasso plan: {note}" if reason else f"no lasso plan: {note}"
    verdict = Status.from_fuzzy(win0)
    claim = (
        f"agent {i}'s plan on TS_{i} satisfies its task within {K} steps (obstacles and kept "
        f"predicates through step {K}), with the planned cells of "
        f"{list(planned) or 'no controlled agent'}"
        + (" (a task that must hold forever: at most unknown)" if aut.forever else "")
    )
    premises = _dependency_premises(i, planned, task_agents)
    ob = _obligation(i, claim, verdict, reason or f"found (value {plan.value})", premises)
    syn = AgentSynthesis(
        i,
        "cooperative",
        why,
        objective_of(task).kind.value,
        aut.acceptance.value,
        verdict,
        win0,
        reason,
        sum(plan.layers) * aut.n_states,
        plan.edges * aut.n_states,
        None,
        K,
        {"plan": seconds},
        plan=plan.to_json(),
    )
    header = {
        "mode": "cooperative",
        "order": list(ab.order),
        "automaton": automaton_json(aut),
        "plan": plan.cells,
        "automaton_states": plan.automaton_states,
        "horizon": K,
    }
    return Outcome([ob], syn, AgentController(i, "cooperative", header))


def _dependency_premises(
    i: str, planned: Sequence[str], task_agents: Sequence[str]
) -> tuple[str, ...]:
    return (
        f"agent.{i}.planning",
        *(f"synthesis.{j}" if j in task_agents else f"agent.{j}.planning" for j in planned),
    )


def lasso_outcome(
    i: str,
    why: str,
    task: AgentTask,
    aut: TaskAutomaton,
    ab: AgentAbstraction,
    plan: LassoPlan,
    planned: Sequence[str],
    task_agents: Sequence[str],
    K: int,
    seconds: float,
) -> Outcome:
    """Agent i's lasso plan (:mod:`symabs.synthesis.lasso_plan`): found (proved on the
    abstraction for every step, no horizon), infeasible (the product exhausted: proved lost
    with these plans of its dependencies) or refused on the budget (unknown)."""
    win0 = {"found": True, "infeasible": False}.get(plan.status)
    verdict = Status.from_fuzzy(win0)
    lasso = plan.lasso
    shape = (
        f"a prefix of {lasso.offset} steps, then a cycle of {lasso.period} steps repeated forever"
        if lasso is not None
        else "a prefix and a cycle"
    )
    what = (
        "reaches its goal, obstacles and kept predicates holding at every step"
        if aut.acceptance is Acceptance.REACH
        else f"satisfies its {aut.acceptance.value} task for ever, obstacles and kept "
        "predicates holding at every step"
    )
    claim = (
        f"agent {i}'s lasso plan ({shape}) on TS_{i} with the ultimately periodic cells of "
        f"{list(ab.order[1:])} (phases: offset {plan.clock.offset}, period "
        f"{plan.clock.period}) {what} (no horizon)"
    )
    detail = plan.reason or f"found (value {plan.value}; {plan.nodes:,} product states)"
    ob = _obligation(i, claim, verdict, detail, _dependency_premises(i, planned, task_agents))
    syn = AgentSynthesis(
        i,
        "cooperative",
        why,
        objective_of(task).kind.value,
        aut.acceptance.value,
        verdict,
        win0,
        plan.reason,
        plan.nodes,
        plan.edges,
        None,
        0,
        {"plan": seconds},
        plan={**plan.to_json(), "cells": plan.cells(K)},
    )
    header = {
        "mode": "cooperative",
        "order": list(ab.order),
        "automaton": automaton_json(aut),
        "plan": plan.cells(K),
        "automaton_states": plan.automaton_states,
        "horizon": K,
        **({"lasso": lasso.to_json()} if lasso is not None else {}),
    }
    return Outcome([ob], syn, AgentController(i, "cooperative", header))


def bounded_verdict(
    aut: TaskAutomaton, status: str, reason: str, K: int
) -> tuple[bool | None, str]:
    """(won from the initial configuration, why) of a plan within K steps ("found",
    "infeasible", else refused): a found plan proves a reach task (a bounded claim) but a
    task that must hold forever only within the horizon (unknown); an exhausted search
    refutes reach and safe (a run safe forever is safe through K) but not reach-and-stay or
    patrol (they may be met after K).

    Examples
    --------
    >>> from symabs.spec.tasks import Objective, ObjectiveKind, Region
    >>> from symabs.synthesis.objectives import compile_objective
    >>> band = Region("band", "cells", cells=((0,),))
    >>> aut = compile_objective(Objective(ObjectiveKind.SAFE, "t", (band,)), {})
    >>> won, why = bounded_verdict(aut, "found", "", 5)
    >>> won, why[:45]
    (None, 'held within the horizon K = 5 steps only: the')
    >>> bounded_verdict(aut, "infeasible", "no path", 5)
    (False, 'no path')
    """
    if status == "found":
        if not aut.forever:
            return True, reason
        return None, (
            f"held within the horizon K = {K} steps only: the {aut.acceptance.value} task "
            'must hold forever and a bounded plan does not prove it (mode = "robust" solves '
            "its game)"
        )
    if status == "infeasible":
        if aut.acceptance in (Acceptance.REACH, Acceptance.SAFE):
            return False, reason
        return None, (
            f"{reason}; the {aut.acceptance.value} task may still be met after the horizon "
            f"K = {K} steps (not refuted)"
        )
    return None, reason


def joint_outcomes(
    cycle: Sequence[str],
    automata: Mapping[str, TaskAutomaton],
    tasks: Mapping[str, AgentTask],
    abs_: Mapping[str, AgentAbstraction],
    jp: JointPlan,
    K: int,
    seconds: float,
    note: str = "",
) -> dict[str, Outcome]:
    """The outcome of every task agent of a joint plan of the dependency cycle ``cycle``
    (a joint lasso, :func:`symabs.synthesis.joint.plan_joint_lasso`: for every step; else
    within K steps, and ``note`` why no lasso was planned)."""
    out = {}
    lasso = jp.lassos is not None or jp.product != (0, 0)
    for a, aut in automata.items():
        if lasso:
            win0, reason = {"found": True, "infeasible": False}.get(jp.status), jp.reason
        else:
            win0, reason = bounded_verdict(aut, jp.status, jp.reason, K)
            if note and win0 is not True:
                reason = f"{reason}; no lasso plan: {note}"
        verdict = Status.from_fuzzy(win0)
        claim = (
            f"the joint lasso plan of {list(cycle)} on the product of their TS_i (with the "
            f"phases of the ultimately periodic agents they see) satisfies agent {a}'s task "
            f"at every step, obstacles and kept predicates included (no horizon)"
            if lasso
            else f"the joint plan of {list(cycle)} on the product of their TS_i satisfies agent "
            f"{a}'s task within {K} steps (obstacles and kept predicates through step {K})"
        )
        premises = tuple(f"agent.{b}.planning" for b in cycle)
        ob = _obligation(a, claim, verdict, reason or "found", premises)
        mine = (jp.lassos or {}).get(a)
        plan = {
            "status": jp.status,
            "cells": jp.cells.get(a, []),
            "layer_sizes": jp.layers,
            "automaton_states": jp.automaton_states.get(a, []),
            "joint_with": list(cycle),
            "value": None,
            "reason": reason,
            "lasso": None if mine is None else mine.to_json(),
        }
        syn = AgentSynthesis(
            a,
            "cooperative",
            f"planned jointly with its dependency cycle {list(cycle)}"
            + (" as a lasso (no horizon)" if lasso else ""),
            objective_of(tasks[a]).kind.value,
            aut.acceptance.value,
            verdict,
            win0,
            reason,
            jp.product[0] if lasso else sum(jp.layers),
            jp.product[1],
            None,
            0 if lasso else K,
            {"plan": seconds},
            plan=plan,
        )
        header = {
            "mode": "cooperative",
            "order": list(abs_[a].order),
            "automaton": automaton_json(aut),
            "plan": jp.cells.get(a, []),
            "automaton_states": jp.automaton_states.get(a, []),
            "horizon": K,
            "joint_with": list(cycle),
            **({"lasso": mine.to_json()} if mine is not None else {}),
        }
        out[a] = Outcome([ob], syn, AgentController(a, "cooperative", header))
    return out
