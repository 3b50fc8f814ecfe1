"""Benchmark cases of synthesis (issue 25): one JSON line per case (run by run.py, or alone:
``python benchmarks/synthesis.py [--quick]``).

synth_agent1_section6       robust reach-avoid of agent 1 of examples/section6_synthesis.toml
                            (1,936^2 configurations x 3 automaton states): build + solve
                            <= 10 s and peak memory <= 4 GiB
synth_section6_cooperative  every task of the Section 6 example planned cooperatively
                            (agent 2 exogenous: known cells) <= 2 s
synth_formation20           the 20 robust games of examples/formation20_synthesis.toml
                            (441^2 configurations x 2 each), every one lost, and the 20
                            games with the predecessor parked that prove no contract
                            exists (docs/synthesis.md "Contracts") <= 30 s
synth_patrol_lasso          the two cooperative lasso plans of examples/synthesis_patrol.toml
                            (a patrol, then a reach-and-stay on its phases) <= 2 s
synth_line1d                symabs.synthesize on examples/line1d.toml (the 4-agent cycle: its
                            joint lasso refused above 200,000 joint states, then agents 1 and
                            4's robust games) <= 5 s; joint_s the joint search alone
synth_lasso_search          symabs.synthesis.lasso.find_lasso on a random graph of 10^6
                            nodes and 4 x 10^6 edges (a Buchi mask): <= 10 s (linear)

The certificate (verify) is computed first and not timed.  ``edges_per_s`` is the game's
edges (state, own successor, envelope move; times the automaton states) over the seconds
of its fixed point, beside SCOTS v0.2's reachability game on its vehicle example: 35.8 M
transitions in 0.25-0.31 s, about 120-140 M transitions/s on this kind of machine.
"""

from __future__ import annotations

import resource
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SCOTS = "SCOTS v0.2 vehicle reachability: about 120-140 M transitions/s"


def emit(**kw) -> None:
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from run import emit as run_emit  # one line format (and the machine's speed)

    run_emit(**kw)


def _met(ok: bool) -> str:
    return "met" if ok else "NOT met"


def _load(name: str):
    from symabs.apps.planner import load_plan_spec
    from symabs.certify.verify import verify

    spec, tasks = load_plan_spec(ROOT / "examples" / name)
    return spec, tasks, verify(spec, falsify=False)


def bench_agent1() -> None:
    from symabs.synthesis.synthesize import synthesize

    spec, tasks, cert = _load("section6_synthesis.toml")
    t0 = time.perf_counter()
    res = synthesize(cert, tasks, agents=["1"])
    took = time.perf_counter() - t0
    a = res.agents["1"]
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    solve = a.seconds.get("solve", 0.0)
    emit(
        case="synth_agent1_section6",
        engine_s=round(took, 3),
        status=a.status.value,
        game_states=a.states,
        edges=a.edges,
        iterations=a.iterations,
        solve_s=round(solve, 3),
        build_s=round(a.seconds.get("build", 0.0), 3),
        edges_per_s=round(a.edges / solve) if solve else None,
        peak_rss_bytes=peak,
        scots=SCOTS,
        target=f"<= 10 s and <= 4 GiB: {_met(took <= 10 and peak <= 4 * 2**30)}",
    )


def bench_cooperative() -> None:
    from symabs.spec.tasks import SynthesisMode
    from symabs.synthesis.synthesize import synthesize

    spec, tasks, cert = _load("section6_synthesis.toml")
    t0 = time.perf_counter()
    res = synthesize(cert, tasks, SynthesisMode.COOPERATIVE)
    took = time.perf_counter() - t0
    states = sum(a.states for a in res.agents.values())
    edges = sum(a.edges for a in res.agents.values())
    emit(
        case="synth_section6_cooperative",
        engine_s=round(took, 3),
        status=res.status.value,
        agents={i: a.status.value for i, a in res.agents.items()},
        game_states=states,
        edges=edges,
        iterations=res.horizon,
        edges_per_s=round(edges / took) if took else None,
        target=f"<= 2 s: {_met(took <= 2)}",
    )


def bench_formation() -> None:
    from symabs.synthesis.synthesize import synthesize

    spec, tasks, cert = _load("formation20_synthesis.toml")
    t0 = time.perf_counter()
    res = synthesize(cert, tasks)
    took = time.perf_counter() - t0
    agents = res.agents.values()
    solve = sum(a.seconds.get("solve", 0.0) for a in agents)
    edges = sum(a.edges for a in agents)
    emit(
        case="synth_formation20",
        engine_s=round(took, 3),
        status=res.status.value,
        won=sum(a.winning_initial is True for a in agents),
        lost=sum(a.winning_initial is False for a in agents),
        game_states=sum(a.states for a in agents),
        edges=edges,
        iterations=sum(a.iterations for a in agents),
        solve_s=round(solve, 3),
        edges_per_s=round(edges / solve) if solve else None,
        scots=SCOTS,
        target=f"<= 30 s: {_met(took <= 30)}",
    )


def bench_patrol() -> None:
    from symabs.synthesis.synthesize import synthesize

    spec, tasks, cert = _load("synthesis_patrol.toml")
    t0 = time.perf_counter()
    res = synthesize(cert, tasks)
    took = time.perf_counter() - t0
    emit(
        case="synth_patrol_lasso",
        engine_s=round(took, 3),
        status=res.status.value,
        agents={i: a.status.value for i, a in res.agents.items()},
        game_states=sum(a.states for a in res.agents.values()),
        edges=sum(a.edges for a in res.agents.values()),
        target=f"<= 2 s: {_met(took <= 2)}",
    )


def bench_line1d() -> None:
    from symabs.synthesis import joint, run
    from symabs.synthesis.synthesize import synthesize

    spec, tasks, cert = _load("line1d.toml")
    spent: list[tuple[float, str, int]] = []
    plan = run.plan_joint_lasso

    def timed(*args, **kw):
        t = time.perf_counter()
        got = plan(*args, **kw)
        spent.append((time.perf_counter() - t, got.status, got.layers[0] if got.layers else 0))
        return got

    run.plan_joint_lasso = timed
    try:
        t0 = time.perf_counter()
        res = synthesize(cert, tasks)
        took = time.perf_counter() - t0
    finally:
        run.plan_joint_lasso = plan
    emit(
        case="synth_line1d",
        engine_s=round(took, 3),
        joint_s=round(sum(s for s, _, _ in spent), 3),
        joint=[{"status": st, "joint_states": n} for _, st, n in spent],
        joint_budget=joint.JOINT_BUDGET,
        status=res.status.value,
        agents={i: f"{a.mode}: {a.status.value}" for i, a in res.agents.items()},
        game_states=sum(a.states for a in res.agents.values()),
        edges=sum(a.edges for a in res.agents.values()),
        target=f"<= 5 s: {_met(took <= 5)}",
    )


def bench_lasso_search() -> None:
    import numpy as np

    from symabs.synthesis.lasso import find_lasso

    rng = np.random.default_rng(0)
    n, k = 1_000_000, 4
    idx = rng.integers(0, n, n * k).astype(np.int64)
    indptr = np.arange(0, n * k + 1, k, dtype=np.int64)
    base = rng.random(n) < 0.95
    core = base & (rng.random(n) < 0.9)
    acc = rng.random(n) < 0.001
    t0 = time.perf_counter()
    find_lasso(indptr, idx, base, core, [acc])  # the first call compiles Tarjan's loop
    cold = time.perf_counter() - t0
    t0 = time.perf_counter()
    found = find_lasso(indptr, idx, base, core, [acc])
    took = time.perf_counter() - t0
    emit(
        case="synth_lasso_search",
        engine_s=round(took, 3),
        first_call_s=round(cold, 3),
        found=found is not None,
        game_states=n,
        edges=n * k,
        edges_per_s=round(n * k / took) if took else None,
        target=f"<= 10 s: {_met(took <= 10)}",
    )


def main(quick: bool = False, case: str | None = None) -> None:
    for name, fn in (
        ("agent1", bench_agent1),
        ("cooperative", bench_cooperative),
        ("formation", bench_formation),
        ("patrol", bench_patrol),
        ("line1d", bench_line1d),
        ("lasso", bench_lasso_search),
    ):
        if case in (None, name):
            fn()


if __name__ == "__main__":
    main("--quick" in sys.argv)
