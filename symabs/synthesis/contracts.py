"""Assume-guarantee contracts of the robust games (docs/synthesis.md "Contracts").

The envelope E_j(l_j) of a *controlled* member j (:mod:`symabs.synthesis.envelopes`) lets j
act adversarially in agent i's game -- walk into i, drag it.  A contract is a set R_j of j's
own cells that j commits to stay in for ever: j's game adds "always in R_j" to its
objective (the **guarantee**: its own cell must lie in R_j at every state it allows), and
every agent i with j in its m-neighbour set restricts j's moves to E_j(l_j) ∩ R_j (the
**assumption**).  All the games of one **round** use one assignment of regions, so every
agent assumes exactly the R_j the others guarantee.

Soundness is an induction over the time steps (``synthesis.contracts``): at step t every
agent k of the round lies in R_k and its product state in its winning domain (at t = 0:
each game is won from the initial configuration, which lies in every R).  Each agent
chooses, by its controller, a successor all of whose landings (the members' moves in
E_j ∩ R_j) are winning; winning states are allowed, so its own next cell lies in R_k.
Each member j actually moves within Post_j ⊆ E_j(l_j) (``synthesis.envelope.i.j``) and, by
the same argument applied to j, into R_j; Proposition 3.18
(``discrete:transitions:result``) realises every chosen cell.  So the pair lands on one of
the moves i's game considered: every assumption and every winning invariant holds at
t + 1.

Regions come from the spec (``contract = REGION`` or ``{ corridor = k }``,
:mod:`symabs.spec.contract`) or, in robust and auto mode when a plain game is lost, are
derived: the corridors of :data:`DERIVED_CORRIDORS` around each agent's nominal plan
(:func:`nominal_plan`), for the controlled members of the lost agents (transitively),
the first round in which every affected game is won being adopted.

No contract can help an agent that loses even when each contractable member stays at its
initial cell for ever (:func:`parked_envelope`): R_j holds j's initial cell and E_j(l_j)
the own cell, so "stay" is a move of j in every contract game, and a smaller own region
only removes moves of i.  That game is solved for every agent still lost; when it is lost
too, synthesis.json says that no contract exists (proved on the abstraction).

Examples
--------
>>> dilate([[2]], 1, (6,)).astype(int).tolist()
[0, 1, 1, 1, 0, 0]
>>> dilate([[0, 0], [0, 1]], 0, (2, 2)).astype(int).tolist()
[1, 1, 0, 0]
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from ..certify.obligations import Obligation, exact_obligation
from ..core.errors import SpecError
from ..engine.transys import AgentAbstraction
from ..spec.contract import Contract, ContractKind
from ..spec.tasks import AgentTask, Tasks
from ..theory.design import Design
from .cooperative import cell_labels, plan_cooperative
from .envelopes import Envelope
from .game import RobustGame
from .objectives import TaskAutomaton, compile_objective
from .outcomes import Outcome
from .problem import envelopes_of, keep_predicates, objective_of
from .result import AgentSynthesis


class SynthesisRun(Protocol):
    """What the contract phase reads and writes of :class:`symabs.synthesis.run.SynthesisRun`
    (which imports this module)."""

    D: Design
    K: int
    tasks: Tasks
    abs_: dict[str, AgentAbstraction]
    exo: dict[str, Any]
    init: dict[str, list[int]]
    names: dict[str, Any]
    adversarial: bool
    plans: dict[str, list[list[int]]]
    out: dict[str, AgentSynthesis]
    ctrls: dict[str, Any]
    obligations: list[Obligation]
    last_game: RobustGame | None

    def known_cells(self, j: str) -> list[list[int]] | None: ...

    def replace(self, i: str, outcome: Outcome) -> None: ...

    def robust_game_outcome(
        self,
        i: str,
        task: AgentTask,
        aut: TaskAutomaton,
        why: str,
        regions: Mapping[str, np.ndarray] | None = None,
        envelopes: Sequence[Envelope] | None = None,
    ) -> Outcome: ...


__all__ = [
    "ContractRegion",
    "DERIVED_CORRIDORS",
    "dilate",
    "nominal_plan",
    "contract_region",
    "parked_envelope",
    "spec_regions",
    "apply_contracts",
    "ignored_note",
    "CONTRACTS",
]

#: Corridor half-widths (cells) tried, in order, when contracts are derived.
DERIVED_CORRIDORS = (0, 1, 2, 3)

#: The claim of ``synthesis.contracts`` (the induction of the module docstring).
CONTRACTS = (
    "Every agent of the contract round stays in its region R at every step: at t = 0 the "
    "initial configuration lies in every R and in every game's winning domain; if at step t "
    "every agent is in its R and in its winning domain, each agent's controller chooses a "
    "successor all of whose landings (its members' moves in E_j(l_j) ∩ R_j) are winning, "
    "hence inside its own R; every member actually moves within Post_j ⊆ E_j(l_j) (the "
    "envelope obligations) and, by the same argument, into R_j, and Proposition 3.18 "
    "realises every chosen cell; so every assumption and winning invariant holds at t + 1."
)


@dataclass
class ContractRegion:
    """Agent ``agent``'s contract region (flat bool over the grid's cells) and where it
    came from (``source``, ``k`` the corridor width, ``plan`` the nominal plan's cells)."""

    agent: str
    mask: np.ndarray
    source: str
    k: int | None = None
    plan: list[list[int]] | None = None

    def to_json(self) -> dict[str, Any]:
        return {
            "cells": int(np.count_nonzero(self.mask)),
            "source": self.source,
            "corridor": self.k,
            "nominal_plan_steps": None if self.plan is None else len(self.plan) - 1,
        }


def dilate(cells: Sequence[Sequence[int]], k: int, counts: Sequence[int]) -> np.ndarray:
    """The cells within Chebyshev distance k of ``cells`` (multi-indices), flat bool."""
    out = np.zeros(tuple(counts), dtype=bool)
    for c in cells:
        sl = tuple(slice(max(0, x - k), min(n, x + k + 1)) for x, n in zip(c, counts, strict=True))
        out[sl] = True
    return out.reshape(-1)


def nominal_plan(run: SynthesisRun, j: str) -> list[list[int]] | None:
    """Agent j's plan on TS_j within the horizon with its members' cells known: exogenous
    ones prescribed, planned ones their plans, the others held at their initial cells
    (only a candidate for a corridor: soundness comes from the games).  None when no plan
    is found."""
    ab = run.abs_[j]
    task = run.tasks.agents[j]
    aut = compile_objective(objective_of(task), run.names)
    known: dict[str, Any] = {}
    for m in ab.order[1:]:
        try:
            c = run.known_cells(m) if (m in run.exo or m in run.plans) else None
        except SpecError:  # an exogenous agent leaving the workspace within the horizon
            c = None
        known[m] = c if c is not None else [run.init[m]] * (run.K + 1)
    keep = keep_predicates(task, run.tasks, ab.order)
    labels_at = cell_labels(aut, ab.grid, ab.order, run.tasks.obstacles_for(j), keep, known)
    plan = plan_cooperative(ab, aut, run.init[j], known, run.K, labels_at)
    return plan.cells if plan.status == "found" else None


def contract_region(run: SynthesisRun, j: str, contract: Contract | None, k: int) -> ContractRegion:
    """R_j from the spec's contract (a region: its cells inside; a corridor: its k) or,
    derived (``contract`` None), the corridor of width ``k`` around j's nominal plan (its
    initial cell when no plan is found)."""
    grid = run.abs_[j].grid
    if contract is not None and contract.kind is ContractKind.REGION:
        assert contract.region is not None
        mask = contract.region.mask(grid, "inside").reshape(-1)
        return ContractRegion(j, mask, f"spec: {contract.field} (its cells inside)")
    width = contract.corridor if contract is not None and contract.corridor is not None else k
    plan = nominal_plan(run, j)
    cells = plan if plan is not None else [run.init[j]]
    src = "spec" if contract is not None else "derived"
    around = "its nominal plan" if plan is not None else "its initial cell (no nominal plan)"
    mask = dilate(cells, width, grid.counts)
    return ContractRegion(j, mask, f"{src}: the cells within {width} of {around}", width, plan)


def spec_regions(tasks: Tasks, ab: AgentAbstraction) -> dict[str, np.ndarray]:
    """The contract regions the spec gives as regions (``contract = REGION``) for the agents
    of ``ab``'s m-neighbour set (a corridor needs a synthesis run's nominal plan: not here),
    as the ``regions`` of :func:`symabs.synthesis.problem.robust_game`."""
    out = {}
    for a in ab.order:
        t = tasks.agents.get(a)
        c = t.contract if t is not None else None
        if c is not None and c.kind is ContractKind.REGION:
            out[a] = c.region.mask(ab.grid, "inside").reshape(-1)
    return out


def parked_envelope(env: Envelope) -> Envelope:
    """A member held at its cell (the stencil {0}): the weakest adversary of every contract
    game (module docstring)."""
    zero = np.zeros((1, env.offsets.shape[1]), dtype=np.int64)
    return dataclasses.replace(env, offsets=zero)


@dataclass
class _Round:
    """One round: its regions, the affected agents' outcomes, who lost."""

    label: str
    regions: dict[str, ContractRegion]
    outcomes: dict[str, Outcome] = field(default_factory=dict)

    @property
    def lost(self) -> list[str]:
        return [a for a, o in self.outcomes.items() if o.synthesis.winning_initial is not True]

    def to_json(self) -> dict[str, Any]:
        return {"round": self.label, "contracted": sorted(self.regions), "lost": self.lost}


def _robust_agents(run: SynthesisRun, chosen: Sequence[str]) -> list[str]:
    """The agents whose robust game was solved (they can guarantee a region)."""
    return [
        i
        for i in chosen
        if i in run.out and run.out[i].mode == "robust" and i in run.ctrls and i in run.tasks.agents
    ]


def _automaton(run: SynthesisRun, i: str) -> TaskAutomaton:
    return compile_objective(objective_of(run.tasks.agents[i]), run.names)


def _solve_round(run: SynthesisRun, rnd: _Round, robust: Sequence[str]) -> _Round:
    masks = {a: r.mask for a, r in rnd.regions.items()}
    for i in robust:
        if i in masks or set(run.abs_[i].order[1:]) & set(masks):
            task = run.tasks.agents[i]
            rnd.outcomes[i] = run.robust_game_outcome(
                i, task, _automaton(run, i), run.out[i].why, masks
            )
    return rnd


def _closure(run: SynthesisRun, lost: Sequence[str], eligible: set[str]) -> set[str]:
    """The eligible controlled members of the lost agents, transitively."""
    out: set[str] = set()
    todo = list(lost)
    while todo:
        i = todo.pop()
        for j in run.abs_[i].order[1:]:
            if j in eligible and j not in out:
                out.add(j)
                todo.append(j)
    return out


@dataclass
class _Parked:
    """Agent i's game with its contractable members held at their initial cells: won from
    the initial configuration (None: undecided), and the own cells it can reach there."""

    won: bool | None
    reachable: list[list[int]]
    in_target: int | None

    def why(self) -> str:
        cells = self.reachable[:12]
        more = "" if len(self.reachable) <= 12 else f" and {len(self.reachable) - 12} more"
        return (
            "no contract can win it: it loses even when every contractable member stays at "
            "its initial cell for ever (a move of every contract game, whatever the regions); "
            f"then its reachable own cells are {cells}{more}"
            + ("" if self.in_target is None else f", {self.in_target} of them inside its target")
        )


def _reachable(game: RobustGame, s0: int) -> list[int]:
    """The states reachable from s0 by own successors (members where they are)."""
    seen, todo = {s0}, [s0]
    while todo:
        s = todo.pop()
        for t in game.successors[s]:
            t = int(t)
            if t < game.n_states and t not in seen:
                seen.add(t)
                todo.append(t)
    return sorted(seen)


def _parked(run: SynthesisRun, i: str, eligible: set[str]) -> _Parked | None:
    """Agent i's game with its contractable members held at their initial cells (None: no
    contractable member)."""
    ab = run.abs_[i]
    members = [j for j in ab.order[1:] if j in eligible]
    if not members:
        return None
    envs = [
        parked_envelope(e) if e.agent in members else e
        for e in envelopes_of(run.D, ab, run.adversarial)
    ]
    regions = {j: dilate([run.init[j]], 0, ab.grid.counts) for j in members}
    task = run.tasks.agents[i]
    aut = _automaton(run, i)
    o = run.robust_game_outcome(i, task, aut, run.out[i].why, regions, envs)
    game = run.last_game
    if game is None:
        return _Parked(o.synthesis.winning_initial, [], None)
    cfg = np.concatenate([np.asarray(run.init[a]) for a in ab.order])
    s0 = int(np.ravel_multi_index(tuple(cfg), game.shape))
    states = _reachable(game, s0)
    R = ab.grid.n_cells ** (ab.n_members - 1)
    own = sorted({s // R for s in states})
    target = [k for k, p in enumerate(aut.sources) if p.name in ("target", "safe")]
    lab = game.labels[np.asarray(states)]
    hit = {
        s // R for s, b in zip(states, lab, strict=True) if any((int(b) >> k) & 1 for k in target)
    }
    cells = [ab.grid.unravel(np.asarray([c]))[0].tolist() for c in own]
    return _Parked(o.synthesis.winning_initial, cells, len(hit) if target else None)


def apply_contracts(run: SynthesisRun, chosen: Sequence[str]) -> None:
    """The contract phase of a synthesis run (module docstring): the spec's contracts are
    always applied; derived ones only when a game is lost, and only a round in which every
    affected game is won is adopted in their place."""
    robust = _robust_agents(run, chosen)
    explicit = {
        j: c
        for j in robust
        if (c := run.tasks.agents[j].contract) is not None and c.kind is not ContractKind.NONE
    }
    eligible = {j for j in robust if run.tasks.agents[j].contract is None}
    tried: list[_Round] = []
    adopted: _Round | None = None
    spec_regions = {j: contract_region(run, j, c, 0) for j, c in explicit.items()}
    if explicit:
        adopted = _solve_round(run, _Round("spec", dict(spec_regions)), robust)
        tried.append(adopted)
    lost = (
        adopted.lost
        if adopted is not None
        else [i for i in robust if run.out[i].winning_initial is False]
    )
    parked = {i: _parked(run, i, eligible | set(explicit)) for i in lost}
    hopeless = {i: p for i, p in parked.items() if p is not None}
    derive = _closure(run, lost, eligible)
    if lost and derive and not any(p.won is False for p in hopeless.values()):
        for k in DERIVED_CORRIDORS:
            regions = {j: contract_region(run, j, None, k) for j in derive}
            rnd = _Round(f"derived corridor {k}", {**spec_regions, **regions})
            rnd = _solve_round(run, rnd, robust)
            tried.append(rnd)
            if not rnd.lost:
                adopted = rnd
                break
    if adopted is not None:
        _adopt(run, adopted)
    _report(run, robust, adopted, tried, hopeless, explicit)
    _report_ignored(run, chosen, robust)


def ignored_note(mode: str, solved: bool) -> str:
    """What synthesis.json says of a contract that no robust game applies.

    Examples
    --------
    >>> ignored_note("cooperative", False)
    'contract ignored: cooperative mode'
    >>> ignored_note("robust", False)
    'contract ignored: robust mode, its game was not solved'
    """
    unsolved = ", its game was not solved" if mode == "robust" and not solved else ""
    return f"contract ignored: {mode} mode{unsolved}"


def _report_ignored(run: SynthesisRun, chosen: Sequence[str], robust: Sequence[str]) -> None:
    """``contract`` in synthesis.json of every agent whose spec gives a contract that was
    not applied (the agent is not solved by a robust game: cooperative, a lasso, a joint
    plan, or a refused game): ``ignored`` says so and in which mode (COOPERATIVE forced is
    refused before, :func:`symabs.synthesis.run.forced_contract`)."""
    for i in chosen:
        t = run.tasks.agents.get(i)
        c = t.contract if t is not None else None
        if c is None or c.kind is ContractKind.NONE or i in robust or i not in run.out:
            continue
        run.out[i].contract = {
            "ignored": ignored_note(run.out[i].mode, i in run.ctrls),
            "given": c.to_json(),
            "round": None,
            "region": None,
            "assumes": {},
            "rounds_tried": [],
            "contract_exists": None,
        }


def _adopt(run: SynthesisRun, rnd: _Round) -> None:
    """Replace the affected agents' outcomes by the round's, with its obligations."""
    for i, o in rnd.outcomes.items():
        prem = ["synthesis.contracts", *([f"synthesis.contract.{i}"] if i in rnd.regions else [])]
        obs = [
            dataclasses.replace(ob, premises=(*ob.premises, *prem))
            if ob.id == f"synthesis.{i}"
            else ob
            for ob in o.obligations
        ]
        if i in rnd.regions:
            obs.insert(len(obs) - 1, _guarantee(i, rnd.regions[i], o))
        if o.controller is not None:
            o.controller.header["contracts"] = {
                a: np.flatnonzero(rnd.regions[a].mask).tolist()
                for a in run.abs_[i].order
                if a in rnd.regions
            }
        run.replace(i, dataclasses.replace(o, obligations=obs))
    run.obligations.append(_induction(run, rnd))


def _guarantee(i: str, reg: ContractRegion, o: Outcome) -> Obligation:
    """``synthesis.contract.i``: agent i's contract game is won, so its controller keeps it
    in R_i while its assumptions hold."""
    ob = o.obligations[-1]
    return exact_obligation(
        f"synthesis.contract.{i}",
        "individual:ts",
        f"agent {i}'s controller keeps it in R_{i} ({int(reg.mask.sum())} cells; "
        f"{reg.source}) at every step while its members keep their contracts: its game, with "
        f"'always in R_{i}' added to its objective, is won from the initial configuration",
        o.synthesis.winning_initial,
        agent=i,
        premises=tuple(p for p in ob.premises),
    )


def _induction(run: SynthesisRun, rnd: _Round) -> Obligation:
    """``synthesis.contracts``: the induction over the time steps (:data:`CONTRACTS`)."""
    grid = run.D.required_grid()
    outside = [
        a for a, r in rnd.regions.items() if not r.mask[int(grid.ravel(np.asarray(run.init[a])))]
    ]
    agents = sorted(rnd.regions)
    return exact_obligation(
        "synthesis.contracts",
        "discrete:transitions:result",
        CONTRACTS,
        not outside,
        detail=(
            f"round '{rnd.label}': one assignment of regions to {agents[:20]} (each game "
            "assumes the regions the others guarantee); "
            + (
                f"initial cells outside their regions: {outside}"
                if outside
                else "the initial configuration lies in every region"
            )
        ),
        premises=(
            *(f"synthesis.contract.{a}" for a in agents),
            *(f"agent.{a}.{w}" for a in agents for w in ("planning", "control")),
        ),
    )


def _report(
    run: SynthesisRun,
    robust: Sequence[str],
    adopted: _Round | None,
    tried: Sequence[_Round],
    hopeless: Mapping[str, _Parked],
    explicit: Mapping[str, Contract],
) -> None:
    """Per robust agent, ``contract`` in synthesis.json: its region, what it assumes, the
    rounds tried, and whether a contract can exist."""
    regs = adopted.regions if adopted is not None else {}
    for i in robust:
        members = [j for j in run.abs_[i].order[1:] if j in regs]
        info: dict[str, Any] = {
            "round": adopted.label if adopted is not None and i in adopted.outcomes else None,
            "region": regs[i].to_json() if i in regs else None,
            "assumes": {j: regs[j].to_json() for j in members},
            "rounds_tried": [r.to_json() for r in tried],
        }
        won = adopted is not None and i in adopted.outcomes and not adopted.lost
        info["contract_exists"] = True if won else None
        p = hopeless.get(i)
        if p is not None and p.won is False:
            info["contract_exists"] = False
            info["parked_reachable_cells"] = p.reachable[:200]
            if run.out[i].winning_initial is False:
                run.out[i].reason += "; " + p.why()
        if i in regs or members or i in hopeless or i in explicit:
            run.out[i].contract = info
