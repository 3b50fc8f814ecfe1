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
its entry on, every step; patrol: at least one completed round).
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
from ..synthesis.cooperative import cell_labels
from ..synthesis.objectives import Acceptance, compile_objective
from ..synthesis.synthesize import initial_cells, keep_predicates, objective_of
from .closed_loop import closed_loop_step

__all__ = ["simulate", "SimulationResult", "NEIGHBOURS"]

NEIGHBOURS = ("planned", "random", "adversarial")


@dataclass
class _Track:
    agent: str
    ctrl: AgentController
    aut: Any
    labels_at: Callable | None
    q: int
    next_q: int = 0
    accepted: list[bool] = field(default_factory=list)
    violations: list[str] = field(default_factory=list)


@dataclass
class SimulationResult:
    """The replay: per step the cells, choices and checks; per agent whether the run met
    its task and the violations."""

    agents: dict[str, dict[str, Any]]
    steps: list[dict[str, Any]]
    violations: int
    stopped: str = ""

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
        ok = self.violations == 0 and all(a["met"] for a in self.agents.values())
        return Status.PASSED if ok else Status.REFUTED

    @property
    def exit_code(self) -> int:
        return 0 if self.status is Status.PASSED else 1

    def to_json(self) -> dict[str, Any]:
        return {
            "status": self.status.value,
            "exit_code": self.exit_code,
            "method": "simulation",
            "steps_taken": len(self.steps),
            "violations": self.violations,
            "stopped": self.stopped,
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
    exo = {a: np.array([float(v) for v in vel]) for a, vel in sc.exogenous.items()}
    ctrl_agents = [a for a in D.spec.agents if a not in exo]
    abs_ = dict(abstractions or {})
    for a in ctrl_agents:
        abs_.setdefault(a, AgentAbstraction(D, a))
    K = int(steps if steps is not None else header.get("horizon_steps", 1))
    names = {**tasks.regions, **tasks.predicates}
    tracks = {}
    for a, c in controllers.items():
        if a not in tasks.agents:
            raise SpecError("--controller", a, f"agent {a} has no task in this spec")
        aut = compile_objective(objective_of(tasks.agents[a]), names)
        tracks[a] = _Track(a, c, aut, None, aut.initial, aut.initial)
    rng = np.random.default_rng(seed)
    x = {a: np.array([float(v) for v in sc.initial[a]]) for a in D.spec.agents}
    cells = initial_cells(D)
    vmax = float(D.spec.bounds.vmax)
    out_steps, total = [], 0
    stopped = ""
    for k in range(K + 1):
        for a, tr in tracks.items():  # the automaton reads the configuration at step k
            lab, ok = _label(tr, tasks, D, abs_[a], cells)
            p = int(tr.aut.delta[tr.q, lab])
            over = tr.aut.acceptance is Acceptance.REACH and any(tr.accepted)
            tr.accepted.append(bool(ok and p in tr.aut.accepting))
            if not ok and not over:  # a reach task ends when it is accomplished
                tr.violations.append(f"step {k}: a forbidden cell or a kept predicate fails")
            tr.next_q = p
        if k == K:
            break
        posts = {
            a: [tuple(c) for c in abs_[a].posts(_config(abs_[a], cells))[0][0]] for a in ctrl_agents
        }
        choice = {}
        for a in ctrl_agents:
            free = header.get("free_plans", {}).get(a) if neighbours == "planned" else None
            if free is not None and k + 1 < len(free) and a not in tracks:
                choice[a] = list(free[k + 1])  # the cells cooperative plans rely on
                continue
            choice[a] = _choose(a, tracks.get(a), posts[a], cells, abs_, k, neighbours, rng, tracks)
        for a in ctrl_agents:
            if tuple(choice[a]) not in posts[a]:
                if a in tracks:
                    tracks[a].violations.append(f"step {k}: the chosen cell is not in Post_{a}")
                else:
                    total += 1
        say(f"step {k + 1}/{K}")
        r = closed_loop_step(
            D,
            abs_,
            {a: v.tolist() for a, v in x.items()},
            {a: list(c) for a, c in choice.items()},
            exogenous=exo,
            steps=cl_steps,
            t0=k * float(D.dt),
        )
        fast = {a: v for a, v in r.max_v.items() if not (math.isfinite(v) and v <= vmax)}
        total += sum(1 for a in r.landed if a not in tracks and not r.landed[a])
        total += sum(1 for a in fast if a not in tracks)
        for a, tr in tracks.items():
            if not r.landed.get(a, True):
                tr.violations.append(f"step {k}: did not land in its chosen cell")
            if a in fast:
                tr.violations.append(f"step {k}: |v| = {fast[a]:.4g} > v_max")
            tr.q = tr.next_q
        x = {a: np.array(v) for a, v in r.end.items()}
        ws = D.spec.system.workspace
        gone = [
            a for a in exo if not all(lo <= v <= hi for v, (lo, hi) in zip(x[a], ws, strict=True))
        ]
        cells = {a: grid.cell_of(v).tolist() for a, v in x.items()}
        for a in choice:
            cells[a] = list(choice[a]) if r.landed.get(a, False) else cells[a]
        out_steps.append(
            {
                "step": k,
                "chosen": {a: list(c) for a, c in choice.items()},
                "landed": r.landed,
                "max_abs_v": r.max_v,
                "automaton": {a: tr.q for a, tr in tracks.items()},
                "method": "simulation",
            }
        )
        if gone:
            stopped = f"exogenous agent(s) {gone} left the workspace after step {k}"
            break
    agents = {
        a: {
            "objective": objective_of(tasks.agents[a]).kind.value,
            "mode": tr.ctrl.mode,
            "met": _met(tr.aut.acceptance, tr.accepted),
            "accepting_steps": [k for k, v in enumerate(tr.accepted) if v],
            "violations": len(tr.violations),
            "violation_list": tr.violations[:20],
        }
        for a, tr in tracks.items()
    }
    return SimulationResult(
        agents, out_steps, sum(len(t.violations) for t in tracks.values()), stopped
    )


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
    s = _state(tr, cells)
    r_now = int(tr.ctrl.rank[tr.q, s])
    p = int(tr.aut.delta[tr.q, int(tr.ctrl.labels[s])])
    if r_now < 0:
        tr.violations.append(f"step {k}: outside the winning domain")
        return list(post[0])
    moves = []
    for c in post:
        lands = []
        per = []
        for env in h["envelopes"]:
            cur = np.array(cells[env["agent"]])
            opts = []
            for o in env["offsets"]:
                n = cur + np.array(o)
                if np.all((n >= 0) & (n < np.array(counts))):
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
    ok = allowed_successors(tr.aut.acceptance, tr.ctrl.rank, p, r_now, moves, in_g)
    if not ok:
        tr.violations.append(f"step {k}: the controller allows no successor")
        return list(post[0])
    t = ok[0][0]
    return list(np.unravel_index(t, shape)[: len(counts)])
