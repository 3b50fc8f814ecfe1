"""One synthesis run (:func:`symabs.synthesis.synthesize.synthesize`): the agents taken in
dependency order, each synthesised in its mode, and the result composed.

A task that must hold forever (off a dependency cycle) is planned cooperatively as a
**lasso** (:mod:`symabs.synthesis.lasso_plan`, no horizon) when every other member of its
m-neighbour set moves ultimately periodically (:meth:`SynthesisRun.lasso_of`: an exogenous
agent at rest, a lasso plan, a free agent whose dependencies are lassos); otherwise AUTO gives
it its robust game and COOPERATIVE its plan within the horizon (at most unknown), both saying
which dependency is not periodic and why.  A reach task is planned as a lasso too when its
goal is reached within the horizon that way (so agents after it may rely on its cells for
ever), else within the horizon.  An agent asking for COOPERATIVE or AUTO is planned
cooperatively when the cells of every member of its m-neighbour set are known (exogenous,
planned before it, or a controlled agent without a task given its free plan,
:func:`symabs.synthesis.cooperative.free_plan`); an agent on a dependency cycle is planned
jointly with its cycle (:mod:`symabs.synthesis.joint`).  Otherwise AUTO falls back to its
robust game and COOPERATIVE is left unknown.  :meth:`SynthesisRun.finish` adds ``synthesis.composition``
(:data:`symabs.synthesis.result.COMPOSITION`) and resolves every obligation with the
certificate's.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Mapping, Sequence
from fractions import Fraction

import numpy as np

from ..certify.obligations import Obligation, exact_obligation, resolve
from ..certify.verify import Certificate
from ..core.errors import ResourceRefusal, SpecError
from ..core.exact import fraction_str
from ..core.status import Status
from ..engine.transys import AgentAbstraction
from ..spec.contract import ContractKind
from ..spec.tasks import AgentTask, Distance, Region, SynthesisMode, Tasks
from ..spec.tree import Op
from ..theory.bounds import beta
from ..theory.design import Design
from .contracts import apply_contracts
from .controller import AgentController
from .cooperative import CellTrack, cell_labels, exogenous_cells, free_plan, plan_cooperative
from .envelopes import Envelope
from .fixed_points import solve
from .game import RobustGame
from .joint import Current, plan_joint, plan_joint_lasso
from .lasso import Lasso
from .lasso_plan import LassoPlan, exogenous_lasso, free_lasso, plan_lasso
from .objectives import TaskAutomaton, compile_objective
from .outcomes import (
    Outcome,
    cooperative_outcome,
    joint_outcomes,
    lasso_outcome,
    robust_outcome,
    unknown_outcome,
)
from .problem import envelopes_of, keep_predicates, objective_of, robust_game
from .result import COMPOSITION, AgentSynthesis, SynthesisResult

__all__ = ["SynthesisRun", "forced_contract"]

#: Why AUTO solves a forever task's robust game (a finite plan cannot prove it).
_FOREVER = (
    "the task ({}) must hold forever: a plan within a finite horizon cannot prove it, so "
    "its robust game (no horizon)"
)
#: Why AUTO plans a forever task as a lasso.
_LASSO = (
    "the task must hold forever and every agent it depends on moves ultimately "
    "periodically: a lasso plan on the finite product (no horizon)"
)


def forced_contract(i: str, task: AgentTask, want: SynthesisMode) -> None:
    """A contract (the region a robust game guarantees, docs/synthesis.md "Contracts") on
    an agent forced to COOPERATIVE mode would never be applied: a
    :class:`~symabs.core.errors.SpecError` naming ``tasks.i.contract``.

    Examples
    --------
    >>> from symabs.spec.contract import Contract, ContractKind
    >>> c = Contract(ContractKind.CORRIDOR, "tasks.1.contract", corridor=1)
    >>> t = AgentTask("1", None, contract=c)
    >>> forced_contract("1", t, SynthesisMode.AUTO)
    >>> try:
    ...     forced_contract("1", t, SynthesisMode.COOPERATIVE)
    ... except SpecError as exc:
    ...     print(exc.field)
    tasks.1.contract
    """
    c = task.contract
    if want is SynthesisMode.COOPERATIVE and c is not None and c.kind is not ContractKind.NONE:
        raise SpecError(
            f"tasks.{i}.contract",
            c.to_json(),
            f"a contract is what agent {i}'s robust game guarantees (docs/synthesis.md "
            f'"Contracts"), but the agent is forced to cooperative mode (--mode cooperative '
            f"or tasks.{i}.mode), where no contract is applied: drop the contract or use "
            f"mode auto or robust",
        )


@dataclasses.dataclass
class SynthesisRun:
    """The state of one run: the design, tasks and abstractions, the exogenous agents'
    velocities, the initial cells, the horizon K, and what is decided so far (plans,
    outcomes, controllers, obligations)."""

    D: Design
    tasks: Tasks
    abs_: dict[str, AgentAbstraction]
    exo: dict[str, tuple[Fraction, ...]]
    init: dict[str, list[int]]
    K: int
    adversarial: bool
    memory_limit: int
    names: dict[str, Region | Distance]
    say: Callable[[str], None]
    plans: dict[str, list[list[int]]] = dataclasses.field(default_factory=dict)
    out: dict[str, AgentSynthesis] = dataclasses.field(default_factory=dict)
    ctrls: dict[str, AgentController] = dataclasses.field(default_factory=dict)
    obligations: list[Obligation] = dataclasses.field(default_factory=list)
    #: agents whose cells are ultimately periodic, and why the others' are not
    lassos: dict[str, Lasso] = dataclasses.field(default_factory=dict)
    no_lasso: dict[str, str] = dataclasses.field(default_factory=dict)
    _exo_cells: dict[str, list[list[int]]] | None = None
    _joint: dict[tuple[str, ...], str | None] = dataclasses.field(default_factory=dict)
    _visiting: set[str] = dataclasses.field(default_factory=set)
    #: the game :meth:`robust_game_outcome` solved last (None: refused)
    last_game: RobustGame | None = None

    def record(self, i: str, outcome: Outcome) -> None:
        """Keep an agent's outcome (its obligations, result and controller)."""
        self.obligations += outcome.obligations
        self.out[i] = outcome.synthesis
        if outcome.controller is not None:
            self.ctrls[i] = outcome.controller

    def replace(self, i: str, outcome: Outcome) -> None:
        """Replace agent i's robust outcome (its game and envelope obligations) by another
        one of the same agent (a contract round, :mod:`symabs.synthesis.contracts`)."""
        mine = (f"synthesis.{i}", f"synthesis.envelope.{i}.")
        self.obligations = [
            o for o in self.obligations if o.id != mine[0] and not o.id.startswith(mine[1])
        ]
        self.ctrls.pop(i, None)
        self.record(i, outcome)

    def known_cells(self, j: str) -> list[list[int]] | None:
        """Cells of agent j at t = 0..K when they are known (exogenous or planned), after
        planning a controlled agent without a task (free plan) if it has none."""
        if j in self.exo:
            if self._exo_cells is None:
                self._exo_cells = exogenous_cells(self.D, self.K)
            return self._exo_cells[j]
        if j in self.plans:
            return self.plans[j]
        if j in self.tasks.agents or j in self._visiting:
            return None  # a task of its own, not planned cooperatively (or a free cycle)
        lasso = self.lasso_of(j)
        if isinstance(lasso, Lasso):
            self.plans[j] = lasso.unrolled(self.K)
            return self.plans[j]
        ab = self.abs_[j]
        self._visiting.add(j)
        try:
            known = self.members_known(ab.order[1:])
        finally:
            self._visiting.discard(j)
        if isinstance(known, str):
            return None
        self.plans[j] = free_plan(ab, self.init[j], known, self.K)
        return self.plans[j]

    def members_known(self, members: Sequence[str]) -> dict[str, CellTrack] | str:
        """The known cells of every agent of ``members``, or why not (the first unknown)."""
        known: dict[str, CellTrack] = {}
        for j in members:
            c = self.known_cells(j)
            if c is None:
                return f"depends on agent {j}, which is not planned cooperatively"
            known[j] = c
        return known

    def lasso_of(self, j: str) -> Lasso | str:
        """Agent j's cells for every step as a lasso, or why they are not ultimately
        periodic: an exogenous agent at rest keeps its cell (a constant non-zero velocity
        leaves the workspace); a task agent's lasso plan, made before; a controlled agent
        without a task its free run (:func:`symabs.synthesis.lasso_plan.free_lasso`) when
        its own dependencies are lassos."""
        if j in self.lassos:
            return self.lassos[j]
        if j in self.no_lasso:
            return self.no_lasso[j]
        if j in self.exo:
            g = self.D.required_grid()
            sc = self.D.spec.scenario
            assert sc is not None  # synthesis checked [scenario]
            got = exogenous_lasso(self.exo[j], self.init[j], sc.initial[j], self.D.dt, g.lo, g.hi)
            why = f"exogenous agent {j}: {got}" if isinstance(got, str) else ""
        elif j in self.tasks.agents or j in self._visiting:
            got = why = f"agent {j} has no ultimately periodic plan (not planned as a lasso)"
        else:
            ab = self.abs_[j]
            self._visiting.add(j)
            try:
                known = self.members_lassos(ab.order[1:])
            finally:
                self._visiting.discard(j)
            got = free_lasso(ab, self.init[j], known) if not isinstance(known, str) else known
            why = (
                f"agent {j} (no task) follows agents {list(ab.order[1:])}: {got}"
                if isinstance(got, str)
                else ""
            )
        if isinstance(got, Lasso):
            self.lassos[j] = got
            return got
        self.no_lasso[j] = why
        return why

    def members_lassos(self, members: Sequence[str]) -> dict[str, Lasso] | str:
        """The lassos of every agent of ``members``, or why not (the first that is not
        ultimately periodic)."""
        out: dict[str, Lasso] = {}
        for j in members:
            got = self.lasso_of(j)
            if isinstance(got, str):
                return got
            out[j] = got
        return out

    def agent(
        self,
        i: str,
        task: AgentTask,
        want: SynthesisMode,
        cycle: tuple[str, ...] | None,
    ) -> None:
        """Synthesise agent i in the mode it wants (module docstring); a contract with
        COOPERATIVE forced is bad input (:func:`forced_contract`)."""
        forced_contract(i, task, want)
        ab = self.abs_[i]
        aut = compile_objective(objective_of(task), self.names)
        keep = keep_predicates(task, self.tasks, ab.order)
        known: dict[str, CellTrack] | str = "requested"
        note = ""
        if aut.forever and want is not SynthesisMode.ROBUST and cycle is None:
            lassos = self.members_lassos(ab.order[1:])
            if not isinstance(lassos, str):
                mode_why = "requested" if want is SynthesisMode.COOPERATIVE else _LASSO
                if self.lasso(i, task, aut, keep, lassos, mode_why, want):
                    return
                note = self.no_lasso[i]
            else:
                note = lassos
        if want is SynthesisMode.AUTO and aut.forever and cycle is None:
            forever = _FOREVER.format(aut.acceptance.value)
            self.robust(i, task, aut, f"{forever}; no lasso plan: {note}")
            return
        if want is not SynthesisMode.ROBUST:
            if cycle is not None:
                why = self.joint(cycle)
                if why is None:
                    return  # planned jointly with its dependency cycle
                known = why
            else:
                known = self.members_known(ab.order[1:])
        if not isinstance(known, str):
            reason = (
                "requested"
                if want is SynthesisMode.COOPERATIVE
                else "every agent it depends on is planned"
            )
            self.cooperative(i, task, aut, keep, known, reason, note)
        elif want is SynthesisMode.COOPERATIVE:
            self.record(i, unknown_outcome(i, "cooperative", known, task, aut))
        else:
            self.robust(i, task, aut, known)

    def joint(self, cycle: tuple[str, ...]) -> str | None:
        """Plan a dependency cycle jointly (:mod:`symabs.synthesis.joint`), once; None when
        its agents were planned (found or proved infeasible), else why not."""
        if cycle in self._joint:
            return self._joint[cycle]
        t0 = time.perf_counter()
        outside = sorted({j for a in cycle for j in self.abs_[a].order[1:] if j not in cycle})
        tasks = {a: self.tasks.agents[a] for a in cycle if a in self.tasks.agents}
        automata = {a: compile_objective(objective_of(t), self.names) for a, t in tasks.items()}
        lassos = self.members_lassos(outside)
        forever = any(aut.forever for aut in automata.values())
        known: dict[str, CellTrack] | str = (
            dict(lassos) if forever and not isinstance(lassos, str) else self.members_known(outside)
        )
        if isinstance(known, str):
            self._joint[cycle] = f"the cycle {list(cycle)} {known}"
            return self._joint[cycle]
        current: dict[str, np.ndarray] = {}
        labelers = {}
        for a in tasks:
            ab = self.abs_[a]
            view = {m: Current(m, current, known) for m in ab.order[1:]}
            keep = keep_predicates(tasks[a], self.tasks, ab.order)
            obstacles = self.tasks.obstacles_for(a)
            labelers[a] = cell_labels(automata[a], ab.grid, ab.order, obstacles, keep, view)
        if forever and not isinstance(lassos, str):
            self.say(f"agents {list(cycle)}: a joint lasso plan on their product")
            jp = plan_joint_lasso(
                self.abs_, list(cycle), automata, labelers, current, self.init, lassos, self.K
            )
        else:
            self.say(f"agents {list(cycle)}: a joint cooperative plan over {self.K} steps")
            jp = plan_joint(
                self.abs_, list(cycle), automata, labelers, current, self.init, known, self.K
            )
        if jp.status in ("unsupported", "budget"):
            self._joint[cycle] = (
                f"on the dependency cycle {list(cycle)}; joint plan refused: {jp.reason}"
                + (f" (no lasso plan: {lassos})" if forever and isinstance(lassos, str) else "")
            )
            return self._joint[cycle]
        self._joint[cycle] = None
        if jp.status == "found":
            self.plans.update({a: jp.cells[a] for a in cycle})
        self.lassos.update(jp.lassos or {})
        note = lassos if forever and isinstance(lassos, str) else ""
        seconds = time.perf_counter() - t0
        outcomes = joint_outcomes(cycle, automata, tasks, self.abs_, jp, self.K, seconds, note)
        for a, o in outcomes.items():
            self.record(a, o)
        return None

    def robust(self, i: str, task: AgentTask, aut: TaskAutomaton, why: str = "requested") -> None:
        """Agent i's robust game, solved (refused with the estimate over the budget)."""
        self.record(i, self.robust_game_outcome(i, task, aut, why))

    def robust_game_outcome(
        self,
        i: str,
        task: AgentTask,
        aut: TaskAutomaton,
        why: str,
        regions: Mapping[str, np.ndarray] | None = None,
        envelopes: Sequence[Envelope] | None = None,
    ) -> Outcome:
        """The outcome of agent i's robust game (not recorded), with the contract
        ``regions`` by agent (:mod:`symabs.synthesis.contracts`) and, when given, these
        envelopes of its members instead of theirs."""
        ab = self.abs_[i]
        t0 = time.perf_counter()
        envs = (
            list(envelopes) if envelopes is not None else envelopes_of(self.D, ab, self.adversarial)
        )
        self.last_game = None
        self.say(f"agent {i}: robust game over {ab.grid.n_cells:,}^{ab.n_members} configurations")
        try:
            game = robust_game(
                self.D,
                self.tasks,
                i,
                adversarial=self.adversarial,
                abstraction=ab,
                memory_limit=self.memory_limit,
                regions=regions,
            )
        except ResourceRefusal as exc:
            out = unknown_outcome(i, "robust", why, task, aut, f"refused: {exc}")
            out.synthesis.states = ab.grid.n_cells**ab.n_members
            return out
        except SpecError as exc:
            if exc.field != f"agents.{i}.dynamics":
                raise  # bad input in the task (exit 2)
            return unknown_outcome(i, "robust", why, task, aut, exc.problem)
        if envelopes is not None:
            game = dataclasses.replace(game, envelopes=tuple(envs))
        self.last_game = game
        build = time.perf_counter() - t0
        sol = solve(
            game, game.labels, game.allowed, aut.delta, aut.accepting_mask(), aut.acceptance
        )
        return robust_outcome(i, why, task, aut, ab, game, envs, sol, self.init, {"build": build})

    def cooperative(
        self,
        i: str,
        task: AgentTask,
        aut: TaskAutomaton,
        keep: Sequence[Distance],
        known: dict[str, CellTrack],
        why: str,
        note: str = "",
    ) -> None:
        """Agent i's cooperative plan on TS_i with its members' known cells (a reach task:
        as a lasso when its goal is reached within the horizon that way)."""
        ab = self.abs_[i]
        if not aut.forever:
            lassos = self.members_lassos(ab.order[1:])
            if isinstance(lassos, str):
                self.no_lasso[i] = f"agent {i}'s reach plan is bounded by the horizon: {lassos}"
            elif self.lasso(i, task, aut, keep, lassos, why, SynthesisMode.AUTO, self.K):
                return
        t0 = time.perf_counter()
        self.say(f"agent {i}: cooperative plan over {self.K} steps")
        obstacles = self.tasks.obstacles_for(i)
        labels_at = cell_labels(aut, ab.grid, ab.order, obstacles, keep, known)
        plan = plan_cooperative(ab, aut, self.init[i], known, self.K, labels_at)
        if plan.status == "found":
            self.plans[i] = plan.cells
        planned = [j for j in ab.order[1:] if j not in self.exo]
        seconds = time.perf_counter() - t0
        task_agents = list(self.tasks.agents)
        outcome = cooperative_outcome(
            i, why, task, aut, ab, plan, planned, task_agents, self.K, seconds, note
        )
        self.record(i, outcome)

    def lasso(
        self,
        i: str,
        task: AgentTask,
        aut: TaskAutomaton,
        keep: Sequence[Distance],
        known: dict[str, Lasso],
        why: str,
        want: SynthesisMode,
        reach_by: int | None = None,
    ) -> bool:
        """Agent i's lasso plan (:mod:`symabs.synthesis.lasso_plan`), recorded unless it is
        refused on the budget under AUTO (or, ``reach_by``, a reach task whose lasso does
        not reach its goal by that step); False then, with the reason in ``no_lasso``."""
        ab = self.abs_[i]
        t0 = time.perf_counter()
        self.say(f"agent {i}: a lasso plan on the product with its dependencies' phases")
        labels_at = cell_labels(aut, ab.grid, ab.order, self.tasks.obstacles_for(i), keep, known)
        lp = plan_lasso(ab, aut, self.init[i], known, labels_at)
        if reach_by is not None and not (lp.status == "found" and (lp.value or 0) <= reach_by):
            self.no_lasso[i] = (
                f"agent {i}'s reach plan is bounded by the horizon (no lasso reaches its goal "
                f"within K = {reach_by} steps: {lp.reason or f'the least step is {lp.value}'})"
            )
            return False
        if lp.status == "budget" and want is SynthesisMode.AUTO:
            self.no_lasso[i] = f"agent {i}'s lasso plan was refused: {lp.reason}"
            return False
        self._record_lasso(i, task, aut, lp, why, time.perf_counter() - t0)
        return True

    def _record_lasso(
        self, i: str, task: AgentTask, aut: TaskAutomaton, lp: LassoPlan, why: str, s: float
    ) -> None:
        ab = self.abs_[i]
        if lp.lasso is not None:
            self.lassos[i] = lp.lasso
            self.plans[i] = lp.cells(self.K)
        else:
            self.no_lasso[i] = f"agent {i} has no lasso plan ({lp.status}: {lp.reason})"
        planned = [j for j in ab.order[1:] if j not in self.exo]
        outcome = lasso_outcome(
            i, why, task, aut, ab, lp, planned, list(self.tasks.agents), self.K, s
        )
        self.record(i, outcome)

    def uncovered_pairs(self, chosen: Sequence[str]) -> list[tuple[str, str]]:
        """Pairs of agents ``tasks.min_distance`` speaks of (any two) that no synthesised
        agent keeps apart: neither is synthesised with the other in its m-neighbour set."""
        if self.tasks.min_distance is None:
            return []
        ids = list(self.D.spec.agents)
        kept = {frozenset((i, j)) for i in chosen if i in self.out for j in self.abs_[i].order[1:]}
        return [
            (a, b) for k, a in enumerate(ids) for b in ids[k + 1 :] if frozenset((a, b)) not in kept
        ]

    def composition(self, chosen: Sequence[str]) -> Obligation:
        """``synthesis.composition``: every synthesised agent's verdict and every controlled
        agent's planning and control obligations (Proposition 3.18); undecided when
        ``tasks.min_distance`` binds a pair no synthesised agent keeps apart."""
        ctrl = [a for a in self.D.spec.agents if a not in self.exo]
        loose = self.uncovered_pairs(chosen)
        return exact_obligation(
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

    def exogenous_premises(self) -> list[Obligation]:
        """The obligations with, for every agent i whose m-neighbour set holds an exogenous
        agent j, a premise ``synthesis.exogenous.i.j`` of ``synthesis.i``.

        Proposition 3.18 bounds |v_i| <= v_max for the disturbances that satisfy
        (disturbance:bounds), |d_j(t) - chi_j^[i](t)| <= alpha_i(t) + beta(t): every member
        that follows its own abstraction does; an exogenous agent's prescribed motion need
        not (docs/errata.md, Section 6: agent 2's deviation can reach 1.20 > beta(dt)).  The
        premise is proved, exactly, when f_j is the constant 0 (so chi_j^[i] stays at the
        reference point x_{l_j,G}, within d_max/2 of x_j(0)) and d_max/2 + |v_j| t <= beta(t)
        on [0, dt] (alpha_i >= 0; both sides affine in t by (beta:dfn), equal at t = 0, so
        the check is at t = dt: |v_j| dt <= lambda_high v_max dt - d_max/2); otherwise it is
        unknown, and so is agent i's verdict (a lost game stays lost: the motion is exact)."""
        obs = list(self.obligations)
        for k, o in enumerate(self.obligations):
            i = o.agent
            if i is None or o.id != f"synthesis.{i}" or i not in self.abs_:
                continue
            new = [self.exogenous_premise(i, j) for j in self.abs_[i].order[1:] if j in self.exo]
            if new:
                obs[k] = dataclasses.replace(o, premises=(*o.premises, *(n.id for n in new)))
                obs += new
        return obs

    def exogenous_premise(self, i: str, j: str) -> Obligation:
        """``synthesis.exogenous.i.j``: exogenous agent j's motion satisfies
        (disturbance:bounds) for agent i (see :meth:`exogenous_premises`)."""
        dyn = self.D.spec.agents[j].dynamics
        dt, half = self.D.dt, self.D.dmax / 2
        lam, vmax = Fraction(self.D.parameters.lambda_high), self.D.constants.vmax
        slack = beta(dt, dt, self.D.dmax, lam, vmax) - half  # beta(dt) - d_max/2 (beta:dfn)
        speed2 = sum(x * x for x in self.exo[j]) * dt * dt  # |v_j dt|^2
        zero = dyn is not None and dyn.root.op == Op.NUM and dyn.root.exact == (0, 0)
        ok = zero and slack >= 0 and speed2 <= slack * slack
        why = (
            f"f_{j} = 0 and |v_{j}| dt = sqrt({fraction_str(speed2)}) <= lambda_high v_max dt"
            f" - d_max/2 = {fraction_str(slack)}"
            if ok
            else f"f_{j} is not the constant 0"
            if not zero
            else f"|v_{j}| dt = sqrt({fraction_str(speed2)}) > lambda_high v_max dt - d_max/2 "
            f"= {fraction_str(slack)}: agent {j} may leave the tube (docs/synthesis.md)"
        )
        return Obligation(
            id=f"synthesis.exogenous.{i}.{j}",
            label="disturbance:bounds",
            claim=(
                f"exogenous agent {j} keeps agent {i}'s disturbances within "
                f"(disturbance:bounds), as agent.{i}.control assumes of every member"
            ),
            verdict=Status.PROVED if ok else Status.UNKNOWN,
            method="exact" if ok else "assumption",
            detail=why,
            agent=i,
        )

    def finish(
        self, certificate: Certificate, chosen: Sequence[str], sha: str | None
    ) -> SynthesisResult:
        """The result: the obligations resolved with the certificate's, per agent its
        status and what it rests on, the controllers and their header (after the contract
        phase, :func:`symabs.synthesis.contracts.apply_contracts`)."""
        apply_contracts(self, chosen)
        obs = [dataclasses.replace(o) for o in certificate.obligations]
        obs += [*self.exogenous_premises(), self.composition(chosen)]
        resolve(obs)
        by = {o.id: o for o in obs}
        for i, a in self.out.items():
            mine = by[f"synthesis.{i}"]
            a.status = mine.status
            a.rests_on = ("synthesis.composition", mine.id, *mine.premises)
        res_agents = {i: self.out[i] for i in chosen if i in self.out}
        grid = self.D.required_grid()
        header = {
            "spec_sha256": sha,
            "design": {
                "dt": fraction_str(self.D.dt),
                "grid": list(grid.counts),
                "workspace": [
                    [fraction_str(a), fraction_str(b)]
                    for a, b in zip(grid.lo, grid.hi, strict=True)
                ],
            },
            "horizon_steps": self.K,
            # the cells planned for controlled agents without a task that cooperative plans
            # rely on (simulate replays them with --neighbours planned)
            "free_plans": {a: c for a, c in self.plans.items() if a not in self.tasks.agents and c},
            # the same for every step when they are ultimately periodic (lasso plans rely on them)
            "free_lassos": {
                a: x.to_json()
                for a, x in self.lassos.items()
                if a in self.abs_ and a not in self.tasks.agents
            },
        }
        ctrls = {i: c for i, c in self.ctrls.items() if i in res_agents}
        return SynthesisResult(res_agents, obs, ctrls, self.K, header)
