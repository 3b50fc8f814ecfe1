"""The outcome of :func:`symabs.synthesis.synthesize.synthesize`.

Per agent an :class:`AgentSynthesis` (mode and why, objective, status, whether the initial
configuration is winning, sizes, rounds, seconds, ``rests_on``); the whole a
:class:`SynthesisResult` whose status is the weakest of the agents' and of the composition
obligation ``synthesis.composition`` (docs/synthesis.md "Composition").

Exit codes: 0 every task won from the initial configuration, 1 one is proved lost (the
initial configuration is outside the winning domain, or the cooperative search is
exhausted), 3 unknown (a budget stopped it, or a premise is not proved).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from ..certify.obligations import Obligation
from ..core.display import one_line
from ..core.status import Status, weakest
from .controller import AgentController

__all__ = ["AgentSynthesis", "SynthesisResult", "COMPOSITION"]

COMPOSITION = (
    "If every controlled agent wins its game from the initial configuration, the joint "
    "closed loop satisfies every task: at each step every agent k takes a successor in "
    "Post_k(l_k; pr_k(l)) (its controller's, its plan's, or any for an agent without a task), "
    "so the joint successor lies in Post_1 x ... x Post_N and Proposition 3.18 "
    "(discrete:transitions:result) gives feedback laws that realise it with |v_k| <= v_max; "
    "each member j of agent i's m-neighbour set then lands in E_j(l_j) (the envelope "
    "obligations synthesis.envelope.i.j) or in its planned cell (cooperative), a move of "
    "i's game, so i's winning invariant and its rank argument carry over to the closed loop "
    "(with contracts, a move in E_j(l_j) ∩ R_j: that every agent stays in its region R is "
    "the induction synthesis.contracts)."
)


@dataclass
class AgentSynthesis:
    """One agent's synthesis."""

    agent: str
    mode: str
    why: str
    objective: str
    acceptance: str
    status: Status
    winning_initial: bool | None
    reason: str = ""
    states: int = 0
    edges: int = 0
    winning_states: int | None = None
    iterations: int = 0
    seconds: dict[str, float] = field(default_factory=dict)
    rests_on: tuple[str, ...] = ()
    envelopes: list[dict[str, Any]] = field(default_factory=list)
    plan: dict[str, Any] | None = None
    #: the contract round (:mod:`symabs.synthesis.contracts`): its region, what it assumes,
    #: the rounds tried, whether a contract can exist (None: no contract concerns it)
    contract: dict[str, Any] | None = None

    def __repr__(self) -> str:
        won = {True: "wins from the initial", False: "loses from the initial", None: "undecided"}
        parts = [f"agent {self.agent}", self.mode, self.objective, self.status.value]
        parts += [won[self.winning_initial], f"{self.states:,} states"]
        return one_line("AgentSynthesis", parts)

    def to_json(self) -> dict[str, Any]:
        solve = self.seconds.get("solve", self.seconds.get("plan", 0.0))
        return {
            "agent": self.agent,
            "mode": self.mode,
            "mode_why": self.why,
            "objective": self.objective,
            "acceptance": self.acceptance,
            "status": self.status.value,
            "winning_from_initial": self.winning_initial,
            "reason": self.reason,
            "game_states": self.states,
            "edges": self.edges,
            "winning_states": self.winning_states,
            "iterations": self.iterations,
            # the game's edges over the seconds of solving it (SCOTS's transitions / s)
            "edges_per_second": round(self.edges / solve) if solve > 0 and self.edges else None,
            "seconds": {k: round(v, 4) for k, v in self.seconds.items()},
            "rests_on": list(self.rests_on),
            "envelopes": self.envelopes,
            "plan": self.plan,
            "contract": self.contract,
        }


@dataclass
class SynthesisResult:
    """Every agent's synthesis, the obligations they rest on and the controllers."""

    agents: dict[str, AgentSynthesis]
    obligations: list[Obligation]
    controllers: dict[str, AgentController]
    horizon: int
    header: dict[str, Any] = field(default_factory=dict)

    @property
    def status(self) -> Status:
        """The weakest of the agents' statuses and of ``synthesis.composition``."""
        comp = [o.status for o in self.obligations if o.id == "synthesis.composition"]
        return weakest([a.status for a in self.agents.values()], comp)

    @property
    def exit_code(self) -> int:
        """0 all won, 1 one lost (proved on the abstraction), 3 unknown."""
        return {Status.PROVED: 0, Status.PASSED: 0, Status.REFUTED: 1}.get(self.status, 3)

    @property
    def rests_on(self) -> tuple[str, ...]:
        return ("synthesis.composition",)

    def obligation(self, oid: str) -> Obligation:
        return next(o for o in self.obligations if o.id == oid)

    def to_json(self) -> dict[str, Any]:
        own = [o for o in self.obligations if o.id.startswith("synthesis.")]
        return {
            "status": self.status.value,
            "exit_code": self.exit_code,
            "composition": COMPOSITION,
            "rests_on": list(self.rests_on),
            "horizon_steps": self.horizon,
            "agents": {a: s.to_json() for a, s in self.agents.items()},
            "obligations": [o.to_json() for o in own],
            **{k: v for k, v in self.header.items() if k in ("spec_sha256", "design")},
        }

    def __repr__(self) -> str:
        per = ", ".join(f"{a}: {s.mode} {s.status.value}" for a, s in self.agents.items())
        return f"SynthesisResult({self.status.value}, exit {self.exit_code}; {per})"
