"""What one agent's synthesis records: its obligation ``synthesis.<i>``
(:mod:`symabs.certify.obligations`), its :class:`~symabs.synthesis.result.AgentSynthesis`
and its controller (:mod:`symabs.synthesis.controller`), for a robust game, a cooperative
plan, a joint plan of a dependency cycle (:mod:`symabs.synthesis.joint`) or an undecided
agent.

A robust verdict rests on the members' envelope obligations and ``agent.<i>.planning``; a
cooperative one on ``agent.<i>.planning`` and, per controlled member, its own synthesis
(a task agent) or ``synthesis.plan.<j>`` (a task-less agent's recorded run, part of the
controller: :func:`recorded_runs`); a joint one on every task agent's planning obligation
of the cycle and ``synthesis.plan.<j>`` of its task-less agents and of the task-less agents
outside the cycle it follows.
"""

from __future__ import annotations

import dataclasses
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
    "recorded_runs",
    "budget_fallback",
    "PLAN_PREFIX",
    "LOST_ROBUST",
]

#: Why a lost robust game is no proof that the task is lost (review of issue 25, finding 4).
LOST_ROBUST = (
    "lost on the robust game (envelopes over-approximate the neighbours' moves); not a "
    "proof that the task is lost under a cooperative plan"
)

#: The obligation of a task-less agent j's recorded run: ``synthesis.plan.<j>``.
PLAN_PREFIX = "synthesis.plan."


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
        else f"the initial configuration is outside the winning domain: {LOST_ROBUST}"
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
        *(f"synthesis.{j}" if j in task_agents else f"{PLAN_PREFIX}{j}" for j in planned),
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


def _joint_claim(
    a: str,
    aut: TaskAutomaton,
    cycle: Sequence[str],
    jp: JointPlan,
    K: int,
    note: str,
    lasso: bool,
) -> tuple[bool | None, str, str]:
    """(won from the start, reason, claim) of task agent ``a`` of a joint plan."""
    if lasso:
        win0, reason = {"found": True, "infeasible": False}.get(jp.status), jp.reason
    else:
        win0, reason = bounded_verdict(aut, jp.status, jp.reason, K)
        if note and win0 is not True:
            reason = f"{reason}; no lasso plan: {note}"
    claim = (
        f"the joint lasso plan of {list(cycle)} on the product of their TS_i (with the "
        f"phases of the ultimately periodic agents they see) satisfies agent {a}'s task "
        f"at every step, obstacles and kept predicates included (no horizon)"
        if lasso
        else f"the joint plan of {list(cycle)} on the product of their TS_i satisfies agent "
        f"{a}'s task within {K} steps (obstacles and kept predicates through step {K})"
    )
    return win0, reason, claim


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
    # the agents outside the cycle that it follows (their runs are premises: a task agent's
    # ``synthesis.plan.<j>`` is renamed ``synthesis.<j>`` by :func:`recorded_runs`, an
    # exogenous agent's dropped there: its premise is ``synthesis.exogenous.<i>.<j>``)
    outside = tuple(
        sorted({f"{PLAN_PREFIX}{j}" for b in cycle for j in abs_[b].order[1:] if j not in cycle})
    )
    for a, aut in automata.items():
        win0, reason, claim = _joint_claim(a, aut, cycle, jp, K, note, lasso)
        verdict = Status.from_fuzzy(win0)
        premises = (
            *(f"agent.{b}.planning" if b in tasks else f"{PLAN_PREFIX}{b}" for b in cycle),
            *outside,
        )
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


def budget_fallback(out: Outcome, refused: str) -> Outcome:
    """AUTO's robust fallback after a budget refused the cooperative (lasso or joint)
    search: a lost game is then **unknown**, not refuted (the search a budget stopped could
    have won); a won game stays won.  ``refused`` says what was refused.

    Examples
    --------
    >>> ob = _obligation("1", "wins", Status.REFUTED, "lost")
    >>> syn = AgentSynthesis("1", "robust", "", "reach", "reach", Status.REFUTED, False)
    >>> got = budget_fallback(Outcome([ob], syn), "the lasso plan (budget)")
    >>> got.synthesis.status.value, got.obligations[-1].verdict.value
    ('unknown', 'unknown')
    """
    if out.synthesis.winning_initial is not False:
        return out
    why = (
        f"{out.synthesis.reason}; unknown, not refuted: a budget refused {refused}, a "
        "search that could have won"
    )
    last = dataclasses.replace(out.obligations[-1], verdict=Status.UNKNOWN, detail=why)
    syn = dataclasses.replace(out.synthesis, status=Status.UNKNOWN, reason=why)
    return Outcome([*out.obligations[:-1], last], syn, out.controller)


def recorded_runs(
    obligations: Sequence[Obligation],
    task_agents: Sequence[str],
    exogenous: Sequence[str],
    recorded: Mapping[str, str],
) -> list[Obligation]:
    """The obligations with ``synthesis.plan.<j>`` for every task-less agent j a plan
    depends on: that j follows its recorded run (``recorded[j]``: where the controller
    keeps it, ``free_lassos`` for every step or ``free_plans`` within the horizon; it is
    our plan for j and ``symabs simulate`` replays it).  A task agent's premise of that
    name becomes ``synthesis.<j>`` and an exogenous agent's is dropped (its motion is the
    premise ``synthesis.exogenous.<i>.<j>``).  A run that is not recorded leaves the
    obligation unknown.  (docs/synthesis.md "Composition".)

    Examples
    --------
    >>> o = _obligation("3", "wins", Status.PROVED, "", ("agent.3.planning", "synthesis.plan.1"))
    >>> obs = recorded_runs([o], ["3"], [], {"1": "free_lassos.1"})
    >>> [(x.id, x.verdict.value) for x in obs]
    [('synthesis.3', 'proved'), ('synthesis.plan.1', 'proved')]
    >>> obs[1].premises
    ('agent.1.planning',)
    """
    tasks, exo = set(task_agents), set(exogenous)
    out: list[Obligation] = []
    needed: list[str] = []
    for o in obligations:
        prem = []
        for p in o.premises:
            j = p[len(PLAN_PREFIX) :] if p.startswith(PLAN_PREFIX) else None
            if j is None:
                prem.append(p)
            elif j in tasks:
                prem.append(f"synthesis.{j}")
            elif j not in exo:
                prem.append(p)
                needed += [j] if j not in needed else []
        out.append(o if tuple(prem) == o.premises else dataclasses.replace(o, premises=tuple(prem)))
    for j in needed:
        where = recorded.get(j)
        out.append(
            Obligation(
                id=f"{PLAN_PREFIX}{j}",
                label="individual:ts",
                claim=(
                    f"agent {j} (no task) follows its recorded run, part of the controller "
                    f"({where or 'not recorded'}; symabs simulate replays it with --neighbours "
                    f"planned): at each step a successor in Post_{j}(l_{j}; pr_{j}(l)) given the "
                    f"recorded cells of the agents it follows; the plans resting on it hold "
                    f"only while it does (another successor of its Post may break them)"
                ),
                verdict=Status.PROVED if where else Status.UNKNOWN,
                method="graph",
                detail=(
                    f"the run is a path of TS_{j} (each step chosen in its Post)"
                    if where
                    else f"no run of agent {j} is recorded in the controller"
                ),
                agent=j,
                premises=(f"agent.{j}.planning",),
            )
        )
    return out
