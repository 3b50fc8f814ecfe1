"""Agent 4 of Section 6: the integration tiers with and without event location at the kink
(issue 27 item 1; ``offset_integrator.COARSE``, ``validated_rk4(events=K)``), one JSON line
per tier sequence and round (``python benchmarks/run.py --case table4tiers``).

A random sample of realizable orbit representatives (100,000; ``--quick``: 20,000) is
integrated through every tier (and the tight tier) by ``OffsetIntegrator.integrate`` (the
tiers before events, ``BEFORE``; event location's first round, ``ROUND5``; ``COARSE``), the
sequences alternated in one process (the machine's speed varies between minutes), with
the straight-line tape as the full build uses it.  Per sequence: microseconds per pattern
(wall and process CPU), and per tier the patterns in and left undecided and the seconds of
its integration and decided test.  The last line compares them (target: the events tiers
take less time per pattern than the tiers before, in every round).
"""

from __future__ import annotations

import time

import numpy as np
from run import ROOT, _kernel, _met, emit

#: The coarse tiers before event location (issue 27 item 1).
BEFORE = ((2, 1, 0), (4, 2, 0), (8, 2, 0), (16, 2, 3))
#: The tiers of event location's first round (round 5), before round 6's tiers after the
#: first (docs/integration-margin.md, "Round 6").
ROUND5 = ((2, 1, 0, 6), (4, 2, 0, 6), (16, 2, 3))


def representatives(oi, counts, n: int, seed: int = 7) -> np.ndarray:
    """``n`` distinct realizable orbit representatives drawn at random (the patterns a full
    build integrates: one per orbit of the proved symmetries)."""
    from symabs.engine.offset_patterns import pattern_offsets, realizable

    P = int(np.prod(oi.spans))
    keys = np.sort(np.random.default_rng(seed).choice(P, 4 * n, replace=False))
    rel = pattern_offsets(keys, oi.spans, oi.shift, oi.n_members, len(counts))
    rep = np.unique(oi.canonical(rel[realizable(rel, counts)])[0], axis=0)
    return rep[np.random.default_rng(0).permutation(len(rep))[:n]]


def main(quick: bool) -> None:
    from symabs.engine.offset_integrator import COARSE
    from symabs.engine.transys import AgentAbstraction
    from symabs.rigorous.compiled import rk4 as compiled_rk4
    from symabs.spec.parse import load_spec
    from symabs.theory.design import design

    kern = _kernel()
    D = design(load_spec(ROOT / "examples" / "paper_section6.toml"))
    oi = AgentAbstraction(D, "4").integrator
    unrolled = compiled_rk4.specialize(oi.program)
    rep = representatives(oi, D.grid.counts, 20_000 if quick else 100_000)
    oi.integrate(rep[:64])  # loads the tape's module outside the timing
    took: dict[str, list[float]] = {"before": [], "round5": [], "events": []}
    for rnd in range(2):
        for name, seq in (("before", BEFORE), ("round5", ROUND5), ("events", COARSE)):
            stats: list = []
            c0, t0 = time.process_time(), time.perf_counter()
            oi.integrate(rep, tiers=seq, profile=stats)
            wall, cpu = time.perf_counter() - t0, time.process_time() - c0
            took[name].append(wall / len(rep) * 1e6)
            emit(
                **kern,
                case=f"table4tiers_{name}",
                round=rnd,
                patterns=len(rep),
                tape_unrolled=unrolled,
                tiers=[list(t) for t in seq],
                us_per_pattern=round(took[name][-1], 2),
                cpu_us_per_pattern=round(cpu / len(rep) * 1e6, 2),
                profile=[
                    {
                        "tier": [st.steps, st.subintervals, st.depth, st.events],
                        "patterns": st.patterns,
                        "left": st.patterns - st.kept,
                        "trials": st.trials,
                        "integrate_us": round(st.integrate_s / len(rep) * 1e6, 2),
                        "decide_us": round(st.decide_s / len(rep) * 1e6, 2),
                    }
                    for st in stats
                ],
            )
    ok = all(e < b for e, b in zip(took["events"], took["before"], strict=True))
    emit(
        **kern,
        case="table4tiers",
        patterns=len(rep),
        before_us=[round(x, 2) for x in took["before"]],
        round5_us=[round(x, 2) for x in took["round5"]],
        events_us=[round(x, 2) for x in took["events"]],
        ratio=round(sum(took["before"]) / sum(took["events"]), 3),
        ratio_round5=round(sum(took["round5"]) / sum(took["events"]), 3),
        target="the tiers with events take less time per pattern than the tiers before, "
        "in every round: " + _met(ok),
    )
