"""Proposition 3.18 (discrete:transitions:result): for any successors chosen in the Post sets,
the hybrid laws drive every agent of the coupled closed loop into its cell at dt with
|v_i| <= v_max.  Random initial states and random successors, several steps, by closed-loop
simulation of all agents at once (not by re-running the code that built Post)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from proofs import Claim
from symabs.apps.closed_loop import closed_loop_step
from symabs.core.status import Status
from symabs.engine.transys import AgentAbstraction
from symabs.spec.parse import load_spec
from symabs.theory.design import design

SECTION6 = Path(__file__).resolve().parent.parent / "examples" / "paper_section6.toml"


def obligations(quick: bool = True) -> list[Claim]:
    spec = load_spec(SECTION6)
    D = design(spec)
    abs_ = {i: AgentAbstraction(D, i) for i in spec.agents}
    rng = np.random.default_rng(318)
    trials = 4 if quick else 40
    v = float(spec.bounds.vmax)
    bad, worst, steps = [], 0.0, 0
    for _ in range(trials):
        x = {i: rng.uniform(-8, 8, size=2) for i in spec.agents}
        for _k in range(2):
            cells = {i: D.grid.cell_of(x[i]).tolist() for i in spec.agents}
            targets = {}
            for i, ab in abs_.items():
                post = ab.post([cells[a] for a in ab.order]).successors
                targets[i] = post[int(rng.integers(len(post)))]
            r = closed_loop_step(D, abs_, x, targets, steps=48)
            steps += 1
            worst = max(worst, max(r.max_v.values()))
            if not r.ok or max(r.max_v.values()) > v * (1 + 1e-9):
                bad.append(r.to_json())
            x = {i: np.array(p) for i, p in r.end.items()}
    return [
        Claim(
            "Proposition 3.18",
            "discrete:transitions:result",
            "closed loop of all agents: each lands in its chosen successor cell at dt and "
            "|v_i| <= v_max (feedback:consistency)",
            "simulation",
            Status.from_fuzzy(not bad, sampled=True),
            f"{steps} closed-loop steps of 4 agents; largest |v_i| = {worst:.6g} (v_max = {v})",
            expected=Status.PASSED,
            counterexample=bad[:1] or None,
        )
    ]
