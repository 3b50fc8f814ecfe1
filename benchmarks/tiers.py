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
                        "tier": list(st.tier),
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


#: The first tier of round 8's cascade design (2 uniform RK4 steps, 1 sub-interval, no
#: halving, no events) on the joint system, and the cascade tier itself (numpy,
#: ``symabs.rigorous.cascade.cascade_rk4``, agent 3's curve of 64 steps).
CASCADE_TIER = (2, 1, 0)
CASCADE_NUMPY = (2, 1, 0, 0, 64)
#: The cascade tier with event location in agent 4 (6 bits), in place of today's first tier.
CASCADE_EVENTS = (2, 1, 0, 6, 64)


def _trial_cpu(oi, X0: np.ndarray, e0: np.ndarray, tier: tuple) -> tuple[float, int]:
    """Process CPU seconds and trial steps of one ``validated_rk4`` run of ``tier``."""
    from symabs.rigorous.integrate import validated_rk4

    steps, m, depth, events = (*tier, 0)[:4]
    c0 = time.process_time()
    r = validated_rk4(
        oi.field, X0, oi.dt, steps, oi.L_F, x0_err=e0, max_depth=depth, subintervals=m,
        events=events,
    )  # fmt: skip
    return time.process_time() - c0, int(r.trials)


def _member_ratio(D, oi4, rep4: np.ndarray, rounds: int) -> tuple[float, dict]:
    """CPU per trial step of agent 3's reference system (members 3, 2: one moving member
    reading one other row, the work a cascade tier does per pattern for agent 4) over agent
    4's (members 4, 3, 2), tier :data:`CASCADE_TIER`, alternated ``rounds`` times."""
    from symabs.engine.offset_patterns import realizable
    from symabs.engine.transys import AgentAbstraction
    from symabs.rigorous.compiled import rk4 as compiled_rk4

    oi3 = AgentAbstraction(D, "3").integrator
    compiled_rk4.specialize(oi3.program)  # the unrolled tape, as agent 4's
    rel3 = oi3.patterns_of(np.arange(int(np.prod(oi3.spans))))
    rel3 = rel3[realizable(rel3, D.grid.counts)]
    rel3 = np.tile(rel3, (len(rep4) // len(rel3) + 1, 1, 1))[: len(rep4)]
    starts = {"3": (oi3, *oi3.start(rel3)), "4": (oi4, *oi4.start(rep4))}
    for oi, X0, e0 in starts.values():
        _trial_cpu(oi, X0[:64], e0[:64], CASCADE_TIER)  # loads the modules, untimed
    per: dict[str, list[float]] = {"3": [], "4": []}
    for _ in range(rounds):
        for a, (oi, X0, e0) in starts.items():
            cpu, trials = _trial_cpu(oi, X0, e0, CASCADE_TIER)
            per[a].append(cpu / trials * 1e6)
    med = {a: float(np.median(v)) for a, v in per.items()}
    return med["3"] / med["4"], {a: [round(x, 3) for x in v] for a, v in per.items()}


def cascade_estimate(quick: bool) -> None:
    """Round 11's estimate of round 8's cascade first tier (docs/integration-margin.md,
    "Round 11"), before building it: (1) the tiers now and :data:`CASCADE_TIER` followed by
    them, alternated on the same representatives, per tier the patterns kept and the process
    CPU of the integration (one driver: the tiers' CPU adds up); (2) the CPU of a trial step of
    agent 3's system against agent 4's (``member_ratio``, the share a cascade step keeps);
    (3) the model: a compiled cascade tier costs ``member_ratio`` times the joint (2, 1, 0)
    tier and the patterns it leaves (measured with the numpy cascade tier,
    :data:`CASCADE_NUMPY`) go on to today's tiers; with events (:data:`CASCADE_EVENTS` in place
    of today's first tier), ``member_ratio`` times today's first tier per trial step, times
    the cascade tier's trial steps.  One JSON line per round and an estimate
    line (target: the modelled cascade sequence needs at most 2/3 of today's tier CPU)."""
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
    oi.integrate(rep[:64], tiers=(CASCADE_TIER, *COARSE))  # loads the modules, untimed
    seqs = {
        "today": COARSE,
        "joint_210": (CASCADE_TIER, *COARSE),
        "cascade_numpy": (CASCADE_NUMPY, *COARSE),
        "cascade_events_numpy": (CASCADE_EVENTS, *COARSE[1:]),
    }
    cpu: dict[str, list[list[float]]] = {k: [] for k in seqs}
    kept: dict[str, list[int]] = {}
    trials: dict[str, list[int]] = {}
    for rnd in range(3):
        for name, seq in seqs.items():
            stats: list = []
            oi.integrate(rep, tiers=seq, profile=stats)
            cpu[name].append([st.integrate_cpu_s / len(rep) * 1e6 for st in stats])
            kept[name] = [st.kept for st in stats]
            trials[name] = [st.trials for st in stats]
            emit(
                **kern,
                case=f"table4cascade_{name}",
                round=rnd,
                patterns=len(rep),
                tape_unrolled=unrolled,
                tiers=[list(st.tier) for st in stats],
                tier_patterns=[st.patterns for st in stats],
                tier_kept=kept[name],
                tier_trials=[st.trials for st in stats],
                tier_cpu_us_per_pattern=[round(x, 3) for x in cpu[name][-1]],
            )
    ratio, per_trial = _member_ratio(D, oi, rep, 3)

    def med(name: str, part: slice) -> float:
        return float(np.median([sum(r[part]) for r in cpu[name]]))

    today, first = med("today", slice(None)), med("joint_210", slice(0, 1))
    # with events: member_ratio times today's first tier per trial step, times its trials
    per_trial_today = med("today", slice(0, 1)) / trials["today"][0]
    models = {  # the compiled cascade tier modelled as member_ratio times the joint tier
        "joint_210": ratio * first + med("joint_210", slice(1, None)),
        "cascade": ratio * first + med("cascade_numpy", slice(1, None)),
        "cascade_events": ratio * per_trial_today * trials["cascade_events_numpy"][0]
        + med("cascade_events_numpy", slice(1, None)),
    }
    emit(
        **kern,
        case="table4cascade",
        patterns=len(rep),
        first_tier_keeps={k: round(v[0] / len(rep), 4) for k, v in kept.items()},
        member_ratio=round(ratio, 3),
        cpu_us_per_trial=per_trial,
        today_cpu_us=round(today, 3),
        joint_210_cpu_us=round(first, 3),
        cascade_numpy_cpu_us=round(med("cascade_numpy", slice(0, 1)), 3),
        after_cascade_cpu_us=round(med("cascade_numpy", slice(1, None)), 3),
        after_cascade_events_cpu_us=round(med("cascade_events_numpy", slice(1, None)), 3),
        first_tier_trials={k: v[0] for k, v in trials.items()},
        model_cpu_us={k: round(v, 3) for k, v in models.items()},
        model_over_today={k: round(v / today, 3) for k, v in models.items()},
        free_cascade_over_today=round(med("cascade_numpy", slice(1, None)) / today, 3),
        target="a modelled cascade sequence needs at most 2/3 of today's tier CPU: "
        + _met(min(models["cascade"], models["cascade_events"]) <= 2 / 3 * today),
    )
