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
* AUTO: a task that must hold forever (safe, reach and stay, patrol, a safety or co-Buchi
  ``ltl``: :attr:`symabs.synthesis.objectives.TaskAutomaton.forever`) a cooperative **lasso
  plan** (:mod:`symabs.synthesis.lasso_plan`, no horizon) when every agent it depends on
  moves ultimately periodically, else robust, since a plan within a horizon cannot prove it
  (a bounded cooperative plan of one is at most unknown: "held within the horizon K only");
  an agent on a dependency cycle its joint plan (a joint lasso for a forever task); a reach
  task cooperative where every controlled agent i depends on is planned (acyclic, or its
  dependency cycle planned jointly, :mod:`symabs.synthesis.joint`), else robust where the
  game fits the budget, else refused with the estimate (unknown).

Every agent's verdict rests on ``synthesis.<i>``, its envelopes and the certificate's
``agent.<i>.planning``; the whole on ``synthesis.composition``
(:data:`symabs.synthesis.result.COMPOSITION`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence

from ..certify.verify import Certificate
from ..core.errors import SpecError, UnknownAgent
from ..engine.transys import AgentAbstraction, shared_groups
from ..spec.tasks import SynthesisMode, Tasks
from ..theory.design import Design
from .game import GAME_MEMORY
from .problem import dependency_order, initial_cells, proposition_names
from .result import SynthesisResult
from .run import SynthesisRun

__all__ = ["synthesize"]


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
    D = certificate.design
    chosen, K = _checked(D, tasks, agents, horizon)
    exo = dict(D.spec.scenario.exogenous) if D.spec.scenario is not None else {}
    ctrl = [a for a in D.spec.agents if a not in exo]
    abs_ = _abstractions(D, ctrl, abstractions)
    deps = {a: [j for j in abs_[a].order[1:] if j not in exo] for a in ctrl}
    order, cycles = dependency_order(ctrl, deps)
    say = progress or (lambda s: None)
    run = SynthesisRun(
        D,
        tasks,
        abs_,
        exo,
        initial_cells(D),
        K,
        adversarial,
        memory_limit,
        proposition_names(tasks),
        say,
    )
    for i in order:
        if i not in chosen:
            continue
        task = tasks.agents[i]
        want = mode if mode is not SynthesisMode.AUTO else (task.mode or SynthesisMode.AUTO)
        run.agent(i, task, want, cycles.get(i))
    return run.finish(certificate, chosen, spec_sha256)


def _abstractions(
    D: Design, ctrl: Sequence[str], given: Mapping[str, AgentAbstraction] | None
) -> dict[str, AgentAbstraction]:
    """TS_i of every controlled agent (the given ones reused); agents with one reference
    IVP share their integrations (:func:`symabs.engine.transys.shared_groups`)."""
    abs_: dict[str, AgentAbstraction] = dict(given or {})
    for a in ctrl:
        abs_.setdefault(a, AgentAbstraction(D, a))
    group = {a: abs_[a] for a in ctrl}
    shared_groups(group)
    abs_.update(group)
    return abs_


def _checked(
    D: Design, tasks: Tasks, agents: Sequence[str] | None, horizon: int | None
) -> tuple[list[str], int]:
    """(the agents to synthesise, the horizon K in steps); bad input raises SpecError."""
    sc = D.spec.scenario
    if sc is None or D.grid is None:
        raise SpecError("[scenario]", None, "synthesis needs [scenario] initial and a workspace")
    for i in tasks.agents:
        if i in sc.exogenous:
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
    return chosen, K
