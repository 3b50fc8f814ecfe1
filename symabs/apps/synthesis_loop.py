"""Synthesised controllers in closed loop (Proposition 3.18, discrete:transitions:result): the
replay behind ``symabs simulate``, reported as a *simulation*.

At every step each synthesised agent picks its successor: a robust agent the first successor
its permissive controller allows at the current product state (least worst rank,
:func:`symabs.synthesis.controller.allowed_successors`), a cooperative agent its planned cell;
every other controlled agent (no task, or not synthesised) moves within its abstraction:
``planned`` the successor nearest to chi_i(dt) (as ``plan``), ``random`` a random cell of
Post_i (seeded), ``adversarial`` the cell of Post_i that maximises the robust agents' worst
ranks (a heuristic opponent).  The joint step is integrated in closed loop
(:func:`symabs.apps.closed_loop.closed_loop_step`) and checked step by step: the chosen cell
lies in Post_i of the actual configuration, the agent landed in it, |v_i| <= v_max, and the
task automaton's state is followed; the run meets a task when its automaton accepts as the
objective says (reach: some step; safe: every step; reach and stay: the last step and, from
its entry on, every step; patrol: at least one completed round, every region visited in
order; a finite run shows k rounds, never "infinitely often", and ``rounds`` reports k).
Obstacles and kept predicates are checked at every step, after a reach goal too.

Verdict (a simulation: at best *passed*): refuted (exit 1) on a violation or a task not met;
unknown (exit 3) when the run stopped before the steps asked for (an exogenous agent left
the workspace: ``stopped`` says so); else passed.  A robust agent outside its winning domain
(e.g. neighbours moving outside the envelopes the game assumed) is a warning,
``outside_winning``, not a violation, while its controller still has an allowed move; it
follows Post_i's first cell then.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..certify.verify import Certificate
from ..core.display import one_line
from ..core.errors import SpecError
from ..core.status import Status
from ..engine.transys import AgentAbstraction
from ..spec.tasks import Tasks
from ..synthesis.controller import AgentController, allowed_successors
from ..synthesis.cooperative import Labeler, cell_labels
from ..synthesis.lasso import Lasso
from ..synthesis.objectives import Acceptance, TaskAutomaton, compile_objective
from ..synthesis.problem import initial_cells, keep_predicates, objective_of, proposition_names
from ..theory.design import Design
from .closed_loop import StepResult, closed_loop_step

__all__ = ["simulate", "SimulationResult", "NEIGHBOURS"]

NEIGHBOURS = ("planned", "random", "adversarial")


@dataclass
class _Track:
    agent: str
    ctrl: AgentController
    aut: TaskAutomaton
    labels_at: Labeler | None
    q: int
    next_q: int = 0
    accepted: list[bool] = field(default_factory=list)
    violations: list[str] = field(default_factory=list)
    outside: list[str] = field(default_factory=list)


@dataclass
class SimulationResult:
    """The replay: per step the cells, choices and checks; per agent whether the run met
    its task and the violations."""

    agents: dict[str, dict[str, Any]]
    steps: list[dict[str, Any]]
    violations: int
    stopped: str = ""
    #: violations of the controlled agents without a synthesised controller (their
    #: envelopes, which the robust games assume, then do not hold); counted in ``violations``
    neighbour_violations: list[str] = field(default_factory=list)
    #: steps asked for (``stopped`` says why fewer were taken)
    steps_asked: int = 0

    def __repr__(self) -> str:
        met = sum(bool(a.get("met")) for a in self.agents.values())
        parts = [
            self.status.value,
            f"{len(self.steps)} steps",
            f"{met} of {len(self.agents)} tasks met",
        ]
        return one_line("SimulationResult", [*parts, f"{self.violations} violations"])

    @property
    def status(self) -> Status:
        """refuted (a violation, a task not met), unknown (stopped early), else passed."""
        if self.violations or not all(a["met"] for a in self.agents.values()):
            return Status.REFUTED
        return Status.UNKNOWN if self.stopped else Status.PASSED

    @property
    def exit_code(self) -> int:
        return {Status.PASSED: 0, Status.REFUTED: 1}.get(self.status, 3)

    @property
    def outside_winning(self) -> int:
        """Steps a robust agent spent outside its winning domain (warnings)."""
        return sum(int(a.get("outside_winning", 0)) for a in self.agents.values())

    def to_json(self) -> dict[str, Any]:
        return {
            "status": self.status.value,
            "exit_code": self.exit_code,
            "method": "simulation",
            "steps_taken": len(self.steps),
            "steps_asked": self.steps_asked,
            "violations": self.violations,
            "outside_winning": self.outside_winning,
            "stopped": self.stopped,
            "neighbour_violations": self.neighbour_violations[:20],
            "agents": self.agents,
            "steps": self.steps,
        }


def _met(acceptance: Acceptance, acc: list[bool]) -> bool:
    if not acc:
        return False
    if acceptance is Acceptance.REACH:
        return any(acc)
    if acceptance is Acceptance.SAFE:
        return all(acc)
    if acceptance is Acceptance.CO_BUCHI:
        return acc[-1]
    return sum(acc) >= 1


def simulate(
    certificate: Certificate,
    tasks: Tasks,
    header: Mapping[str, Any],
    controllers: Mapping[str, AgentController],
    *,
    neighbours: str = "planned",
    steps: int | None = None,
    seed: int = 0,
    cl_steps: int = 64,
    abstractions: Mapping[str, AgentAbstraction] | None = None,
    progress: Callable[[str], None] | None = None,
) -> SimulationResult:
    """Replay the controllers in closed loop (module docstring)."""
    if neighbours not in NEIGHBOURS:
        raise SpecError("--neighbours", neighbours, f"expected one of {list(NEIGHBOURS)}")
    say = progress or (lambda s: None)
    D = certificate.design
    sc, grid = D.spec.scenario, D.grid
    if sc is None or grid is None:
        raise SpecError("[scenario]", None, "simulation needs [scenario] initial and a workspace")
    if list(header.get("design", {}).get("grid", [])) != list(grid.counts):
        raise SpecError("--controller", header.get("design"), "the controller is for another grid")
    exo = {a: [float(v) for v in vel] for a, vel in sc.exogenous.items()}
    ctrl_agents = [a for a in D.spec.agents if a not in exo]
    abs_ = dict(abstractions or {})
    for a in ctrl_agents:
        abs_.setdefault(a, AgentAbstraction(D, a))
    K = int(steps if steps is not None else _default_steps(header, controllers))
    for a, c in controllers.items():
        if a in abs_ and list(c.header["order"]) != list(abs_[a].order):
            raise SpecError(
                "--controller",
                f"agents.{a}.order",
                f"expected agent {a}'s m-neighbour set {list(abs_[a].order)}",
            )
    loop = _Loop(D, tasks, header, abs_, _tracks(tasks, controllers), ctrl_agents, neighbours)
    loop.rng = np.random.default_rng(seed)
    x = {a: np.array([float(v) for v in sc.initial[a]]) for a in D.spec.agents}
    cells = initial_cells(D)
    out_steps: list[dict[str, Any]] = []
    stopped = ""
    for k in range(K + 1):
        loop.read_automata(k, cells)
        if k == K:
            break
        choice = loop.choices(k, cells)
        say(f"step {k + 1}/{K}")
        x0 = {a: v.tolist() for a, v in x.items()}
        targets = {a: list(c) for a, c in choice.items()}
        t0 = k * float(D.dt)
        r = closed_loop_step(D, abs_, x0, targets, exogenous=exo, steps=cl_steps, t0=t0)
        loop.check(k, r)
        x = {a: np.array(v) for a, v in r.end.items()}
        cells = {a: grid.cell_of(v).tolist() for a, v in x.items()}
        for a in choice:
            cells[a] = list(choice[a]) if r.landed.get(a, False) else cells[a]
        out_steps.append(loop.step_record(k, choice, r))
        gone = [
            a
            for a in exo
            if not all(lo <= v <= hi for v, lo, hi in zip(x[a], grid.lo, grid.hi, strict=True))
        ]
        if gone:
            stopped = f"exogenous agent(s) {gone} left the workspace after step {k}"
            break
    res = loop.result(out_steps, stopped)
    res.steps_asked = K
    return res


def _lasso(header: Mapping[str, Any]) -> Lasso | None:
    """The lasso of a cooperative controller's header (None: a plan within the horizon)."""
    raw = header.get("lasso")
    if raw is None:
        return None
    try:
        return Lasso.from_json(raw)
    except ValueError as exc:
        raise SpecError("--controller", "lasso", f"a malformed lasso plan: {exc}") from None


def _default_steps(header: Mapping[str, Any], controllers: Mapping[str, AgentController]) -> int:
    """The scenario's horizon, or longer: every lasso's prefix and one full cycle."""
    K = int(header.get("horizon_steps", 1))
    raws = [c.header.get("lasso") for c in controllers.values()]
    raws += list(header.get("free_lassos", {}).values())
    for raw in raws:
        if raw is not None:
            x = _lasso({"lasso": raw})
            if x is not None:
                K = max(K, x.offset + x.period)
    return K


def _tracks(tasks: Tasks, controllers: Mapping[str, AgentController]) -> dict[str, _Track]:
    """A track per synthesised agent: its controller and task automaton, from q_0."""
    names = proposition_names(tasks)
    tracks = {}
    for a, c in controllers.items():
        if a not in tasks.agents:
            raise SpecError("--controller", a, f"agent {a} has no task in this spec")
        aut = compile_objective(objective_of(tasks.agents[a]), names)
        if c.rank is not None and c.rank.shape[0] != aut.n_states:
            raise SpecError(
                "--controller",
                f"rank_{a}",
                f"{c.rank.shape[0]} automaton states, the spec's task of agent {a} has "
                f"{aut.n_states}: a controller for another task",
            )
        tracks[a] = _Track(a, c, aut, None, aut.initial, aut.initial)
    return tracks


@dataclass
class _Loop:
    """The replay's state: the synthesised agents' tracks and the violations of the other
    controlled agents (a cell outside Post_i, not landed, too fast: their envelopes then
    do not hold)."""

    D: Design
    tasks: Tasks
    header: Mapping[str, Any]
    abs_: dict[str, AgentAbstraction]
    tracks: dict[str, _Track]
    ctrl_agents: list[str]
    neighbours: str
    rng: np.random.Generator = field(default_factory=np.random.default_rng)
    others: list[str] = field(default_factory=list)

    def read_automata(self, k: int, cells: Mapping[str, list[int]]) -> None:
        """Every task automaton reads the configuration at step k."""
        for a, tr in self.tracks.items():
            lab, ok = _label(tr, self.tasks, self.D, self.abs_[a], cells)
            p = int(tr.aut.delta[tr.q, lab])
            tr.accepted.append(bool(ok and p in tr.aut.accepting))
            if not ok:  # at every step, after a reach goal too
                tr.violations.append(f"step {k}: a forbidden cell or a kept predicate fails")
            tr.next_q = p

    def choices(self, k: int, cells: Mapping[str, list[int]]) -> dict[str, list[int]]:
        """Every controlled agent's cell for step k + 1 (module docstring), checked in
        Post_i of the current configuration."""
        abs_, tracks = self.abs_, self.tracks
        posts = {
            a: [tuple(c) for c in abs_[a].posts(_config(abs_[a], cells))[0][0]]
            for a in self.ctrl_agents
        }
        choice = {}
        for a in self.ctrl_agents:
            free = (
                self.header.get("free_plans", {}).get(a) if self.neighbours == "planned" else None
            )
            periodic = (
                _lasso({"lasso": self.header.get("free_lassos", {}).get(a)})
                if self.neighbours == "planned" and a not in tracks
                else None
            )
            if periodic is not None:
                choice[a] = list(periodic[k + 1])  # the cells lasso plans rely on, for ever
                continue
            if free is not None and k + 1 < len(free) and a not in tracks:
                choice[a] = list(free[k + 1])  # the cells cooperative plans rely on
                continue
            tr = tracks.get(a)
            choice[a] = _choose(a, tr, posts[a], cells, abs_, k, self.neighbours, self.rng, tracks)
        for a in self.ctrl_agents:
            if tuple(choice[a]) not in posts[a]:
                self._violation(a, f"step {k}: the chosen cell is not in Post_{a}")
        return choice

    def _violation(self, a: str, what: str) -> None:
        if a in self.tracks:
            self.tracks[a].violations.append(what)
        else:
            self.others.append(f"agent {a}, {what}")

    def check(self, k: int, r: StepResult) -> None:
        """The step's checks: every controlled agent landed, |v_i| <= v_max; the
        automata move on."""
        vmax = float(self.D.constants.vmax)
        for a in self.ctrl_agents:  # exogenous agents move as prescribed
            if not r.landed.get(a, True):
                self._violation(a, f"step {k}: did not land in its chosen cell")
            v = r.max_v.get(a, 0.0)
            if not (math.isfinite(v) and v <= vmax):
                self._violation(a, f"step {k}: |v| = {v:.4g} > v_max")
        for tr in self.tracks.values():
            tr.q = tr.next_q

    def step_record(self, k: int, choice: Mapping[str, list[int]], r: StepResult) -> dict[str, Any]:
        return {
            "step": k,
            "chosen": {a: list(c) for a, c in choice.items()},
            "landed": r.landed,
            "max_abs_v": r.max_v,
            "automaton": {a: tr.q for a, tr in self.tracks.items()},
            "method": "simulation",
        }

    def result(self, out_steps: list[dict[str, Any]], stopped: str) -> SimulationResult:
        agents = {
            a: {
                "objective": objective_of(self.tasks.agents[a]).kind.value,
                "mode": tr.ctrl.mode,
                "met": _met(tr.aut.acceptance, tr.accepted),
                "accepting_steps": [k for k, v in enumerate(tr.accepted) if v],
                "violations": len(tr.violations),
                "violation_list": tr.violations[:20],
                "outside_winning": len(tr.outside),
                "outside_winning_list": tr.outside[:20],
                **({"rounds": sum(tr.accepted)} if tr.aut.acceptance is Acceptance.BUCHI else {}),
            }
            for a, tr in self.tracks.items()
        }
        own = sum(len(t.violations) for t in self.tracks.values())
        return SimulationResult(agents, out_steps, own + len(self.others), stopped, self.others)


def _config(ab: AgentAbstraction, cells: Mapping[str, list]) -> np.ndarray:
    return np.array([[cells[m] for m in ab.order]], dtype=np.int64)


def _label(tr: _Track, tasks: Tasks, D, ab: AgentAbstraction, cells) -> tuple[int, bool]:
    """The automaton label and the allowed flag of the agent's current configuration."""
    if tr.labels_at is None:
        known = {m: _Now(cells, m) for m in ab.order[1:]}
        task = tasks.agents[tr.agent]

        tr.labels_at = cell_labels(
            tr.aut,
            D.grid,
            ab.order,
            tasks.obstacles_for(tr.agent),
            keep_predicates(task, tasks, ab.order),
            known,
        )
    lab, ok = tr.labels_at(0, np.array([int(D.grid.ravel(np.asarray(cells[tr.agent])))]))
    return int(lab[0]), bool(ok[0])


class _Now:
    """known[a][t] for the labels: the agent's current cell at any t."""

    def __init__(self, cells, a) -> None:
        self.cells, self.a = cells, a

    def __getitem__(self, t):
        return self.cells[self.a]


def _choose(a, tr, post, cells, abs_, k, neighbours, rng, tracks):
    ab = abs_[a]
    grid = ab.grid
    if not post:
        return cells[a]  # a blocking configuration: counted as a violation (not in Post)
    if tr is not None and tr.ctrl.mode == "cooperative":
        if "lasso" not in tr.ctrl.extra:
            tr.ctrl.extra["lasso"] = _lasso(tr.ctrl.header)
        if tr.ctrl.extra["lasso"] is not None:
            return list(tr.ctrl.extra["lasso"][k + 1])  # the lasso: any number of steps
        plan = tr.ctrl.header["plan"]
        return plan[k + 1] if k + 1 < len(plan) else list(post[0])
    if tr is not None:
        return _robust_choice(tr, ab, cells, post, k)
    if neighbours == "random":
        return list(post[int(rng.integers(len(post)))])
    if neighbours == "adversarial":
        scores = []
        for c in post:
            trial = {**cells, a: list(c)}
            s = 0
            for t2 in tracks.values():
                if t2.ctrl.mode == "robust" and a in t2.ctrl.header["order"][1:]:
                    st = _state(t2, trial)
                    r = int(t2.ctrl.rank[t2.q, st])
                    s += 10**9 if r < 0 else r
            scores.append(s)
        return list(post[int(np.argmax(scores))])
    cfg = _config(ab, cells)
    ctr = ab.endpoints(cfg)[0][0]
    d = np.linalg.norm(grid.centers(np.array(post)) - ctr, axis=1)
    return list(post[int(np.argmin(d))])


def _state(tr: _Track, cells) -> int:
    order, counts = tr.ctrl.header["order"], tr.ctrl.header["counts"]
    full = [v for m in order for v in cells[m]]
    return int(np.ravel_multi_index(tuple(full), tuple(counts) * len(order)))


def _robust_choice(tr: _Track, ab: AgentAbstraction, cells, post, k: int) -> list[int]:
    """The least-worst-rank successor the permissive controller allows (else the first
    Post cell: the run has left the winning domain, a violation)."""
    h = tr.ctrl.header
    order, counts = h["order"], tuple(h["counts"])
    shape = counts * len(order)
    rank, labels = tr.ctrl.rank, tr.ctrl.labels
    if rank is None or labels is None:
        raise SpecError("--controller", tr.agent, "a robust controller needs its rank and labels")
    s = _state(tr, cells)
    r_now = int(rank[tr.q, s])
    p = int(tr.aut.delta[tr.q, int(labels[s])])
    if r_now < 0:  # a warning: the neighbours left the envelopes the game assumed
        tr.outside.append(f"step {k}: outside the winning domain")
        return list(post[0])
    contracts = {a: set(c) for a, c in h.get("contracts", {}).items()}
    moves = []
    for c in post:
        lands = []
        per = []
        for env in h["envelopes"]:
            cur = np.array(cells[env["agent"]])
            opts = []
            region = contracts.get(env["agent"])  # its contract: moves stay in R_j
            for o in env["offsets"]:
                n = cur + np.array(o)
                if np.all((n >= 0) & (n < np.array(counts))):
                    if region is None or int(np.ravel_multi_index(tuple(n), counts)) in region:
                        opts.append(n.tolist())
                elif env["leaves_loses"]:
                    opts.append(None)
            per.append(opts)
        for combo in itertools.product(*per):
            if any(v is None for v in combo):
                lands.append(-1)
            else:
                full = [*c, *[v for cc in combo for v in cc]]
                lands.append(int(np.ravel_multi_index(tuple(full), shape)))
        moves.append(
            (
                int(
                    np.ravel_multi_index(
                        tuple([*c, *[v for m in order[1:] for v in cells[m]]]), shape
                    )
                ),
                lands,
            )
        )
    acc = tr.aut.accepting
    in_g = p in acc
    ok = allowed_successors(tr.aut.acceptance, rank, p, r_now, moves, in_g)
    if not ok:
        tr.violations.append(f"step {k}: the controller allows no successor")
        return list(post[0])
    t = ok[0][0]
    return [int(v) for v in np.unravel_index(t, shape)[: len(counts)]]
