"""Benchmarks (not tests): one JSON line per case.

    python benchmarks/run.py            # all cases
    python benchmarks/run.py --quick    # smaller baselines samples
    python benchmarks/run.py --case run --against ../old   # alternate with another checkout

Every line states ``machine_py_loop_1e6_s`` (a fixed pure-Python loop, best of 3): this
machine's speed varies by 2-4x between hours, so targets in seconds are read beside it.

Cases
-----
neighbors_100k      all 3-neighbour sets of a 100,000-agent random digraph (mean in-degree 4):
                    vectorised all_layers vs a per-agent networkx BFS (sampled, extrapolated)
ts_agent1_section6  the full transition table of agent 1 of Section 6 (44 x 44 grid,
                    ~3.7 M configurations): engine vs a Python loop calling scipy's solve_ivp
                    per configuration plus an exact successor enumeration (sampled, extrapolated)
verify_section6     wall time of `symabs verify examples/paper_section6.toml` (interpreter
                    start included) and the slowest z3 check
verify_slow_corollary  wall time of `symabs verify tests/specs/slow_corollary.toml` (the
                    branch-and-bound that used to run for minutes; now bounded by budgets)
ts_agent4_section6  (--case table4full, and by default) agent 4 of Section 6 (order 4, 3, 2;
                    7.26e9 configurations, 5.7e7 offset patterns): the full table, one
                    integration per orbit of the 8 symmetries of the square, every
                    configuration counted, Post of random configurations from the table
ts_agent4_section6_estimate  (--case table4, and with --quick instead of the full table) the
                    engine on a random sample of 100,000 patterns (--quick: 20,000),
                    extrapolated to the full table
table4tiers         (--case table4tiers only) agent 4's tiers with and without event location at
                    the kink on 100,000 orbit representatives (benchmarks/tiers.py)
table4cascade       (--case table4cascade only) round 11's estimate of a cascade first tier for agent 4
                    (benchmarks/tiers.py: cascade_estimate)
run_section6        wall time of the main job `symabs run examples/paper_section6.toml`
plan_section6, plan_formation20   the decentralized planner on the two planning examples:
                    success, steps, planning time per step, closed-loop time
verify_100k_m2, verify_100k_m3, store_build_1000, store_post   network scale and the store
                    (benchmarks/network.py: its docstring describes them)
export_scs_agent1   the SCOTS export of agent 1 of Section 6 beside SCOTS's own writer
                    (benchmarks/export.py)
synth_agent1_section6, synth_section6_cooperative, synth_formation20, synth_patrol_lasso,
synth_line1d,
synth_lasso_search  synthesis
                    (benchmarks/synthesis.py: its docstring describes them)
tests_not_slow, tests_full  (--case suite only) the test suite's wall time, targets 3 and 6
                    minutes (benchmarks/suite.py)
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import time
from fractions import Fraction
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent


def machine_speed() -> float:
    """Seconds of a fixed pure-Python loop (10^6 additions, best of 3): this machine's
    speed varies by 2-4x between hours, so every line states it (smaller is faster)."""
    best = math.inf
    for _ in range(3):
        t0 = time.perf_counter()
        s = 0
        for i in range(1_000_000):
            s += i
        best = min(best, time.perf_counter() - t0)
    return round(best, 4)


def emit(**kw) -> None:
    kw.setdefault("machine_py_loop_1e6_s", machine_speed())
    base = {
        "case": None,
        "baseline_s": None,
        "engine_s": None,
        "ratio": None,
        "transitions_per_s": None,
        "bytes_per_config": None,
    }
    base.update(kw)
    print(json.dumps(base), flush=True)


#: How the table cases' transitions_per_s is to be read beside SCOTS's 15.5 M/s (issue 9).
_COUNTED = (
    "transitions are counted exactly per offset pattern and orbit (Post of any configuration "
    "is answered from the table), not listed one by one as SCOTS lists its transitions"
)


def _met(ok: bool) -> str:
    """The verdict a target line ends with."""
    return "met" if ok else "NOT met"


def _kernel() -> dict:
    """Load the compiled validated RK4 (symabs.rigorous.compiled.rk4) before a timed table case: its
    one-time load (numba import + cached machine code) is reported, not timed as engine."""
    from symabs.rigorous.compiled import rk4 as compiled_rk4

    load = compiled_rk4.warm_up()
    return {
        "kernel": "numba" if compiled_rk4.available() else "numpy",
        "kernel_load_s": round(load, 3),
    }


def bench_neighbors(quick: bool) -> None:
    import networkx as nx

    from symabs.model.neighbors import all_layers

    n, m = 100_000, 3
    rng = np.random.default_rng(0)
    deg = rng.poisson(4, size=n)
    indptr = np.concatenate([[0], np.cumsum(deg)])
    indices = rng.integers(0, n - 1, size=int(indptr[-1]))
    owner = np.repeat(np.arange(n), deg)
    indices = np.where(indices >= owner, indices + 1, indices)  # no self-loops
    t0 = time.perf_counter()
    al = all_layers(n, indptr, indices, m)
    eng = time.perf_counter() - t0
    sizes = al.sizes().sum(axis=1)
    g = nx.DiGraph()
    g.add_nodes_from(range(n))
    g.add_edges_from(zip(indices.tolist(), owner.tolist(), strict=True))
    rev = g.reverse(copy=False)
    sample = 300 if quick else 2000
    t0 = time.perf_counter()
    for a in range(sample):
        d = nx.single_source_shortest_path_length(rev, a, cutoff=m)
        assert len(d) == sizes[a]
    base = (time.perf_counter() - t0) / sample * n
    emit(
        case="neighbors_100k",
        baseline_s=round(base, 3),
        engine_s=round(eng, 3),
        ratio=round(base / eng, 1),
        mean_set_size=float(sizes.mean()),
        note=f"baseline: networkx BFS per agent, {sample} agents timed and extrapolated",
    )


def bench_table(quick: bool) -> None:
    from scipy.integrate import solve_ivp

    from symabs.engine.transys import AgentAbstraction
    from symabs.spec.parse import load_spec
    from symabs.theory.design import design

    spec = load_spec(ROOT / "examples" / "paper_section6.toml")
    kern = _kernel()
    D = design(spec)
    walls = []
    for _ in range(3):  # a fresh abstraction each time; the machine's speed varies
        ab = AgentAbstraction(D, "1")
        t0 = time.perf_counter()
        pt = ab.patterns()
        t_patterns = time.perf_counter() - t0
        tab = ab.table()
        walls.append(time.perf_counter() - t0)
    eng = min(walls)
    # naive baseline: per configuration, solve_ivp on the 2-agent reference IVP + exact post
    rho, dt = 10.0, float(D.dt)
    grid = D.grid
    rng = np.random.default_rng(1)
    sample = 100 if quick else 400
    r = Fraction(float(ab.radius_for([float(pt.eps.max())])[0]))

    def f(_t, y):
        d = y[2:] - y[:2]
        nd = np.hypot(*d)
        s = d if nd < rho else rho * d / nd
        return np.concatenate([s, [0.0, 0.0]])

    t0 = time.perf_counter()
    total = 0
    for _ in range(sample):
        c = rng.integers(0, 44, size=(2, 2))
        y0 = grid.centers(c).reshape(-1)
        sol = solve_ivp(f, (0, dt), y0, rtol=1e-10, atol=1e-12)
        center = sol.y[:2, -1]
        succ, _ = grid.cells_meeting_ball(tuple(Fraction(float(x)) for x in center), r)
        total += len(succ)
    per = (time.perf_counter() - t0) / sample
    base = per * tab.n_configurations
    # the build's window, with x0_err = 0 (the lattice errors are about 1e-14 here)
    decided = ab.rule.decided(pt.delta, pt.eps, ab.integrator.tight_margin(0.0))
    emit(
        **kern,
        case="ts_agent1_section6",
        baseline_s=round(base, 1),
        engine_s=round(eng, 3),
        engine_all_s=[round(w, 3) for w in walls],
        ratio=round(base / eng, 1),
        transitions_per_s=round(tab.transitions / eng),
        bytes_per_config=tab.bytes_per_configuration,
        configurations=tab.n_configurations,
        transitions=tab.transitions,
        dropped_outside_workspace=tab.dropped,
        patterns=len(pt.delta),
        patterns_s=round(t_patterns, 3),
        count_s=round(eng - t_patterns, 3),
        eps_max=pt.eps_max,
        undecided_patterns=int(np.count_nonzero(~decided)),
        eps_max_undecided=float(np.max(pt.eps[~decided], initial=0.0)),
        blocking=tab.blocking,
        rk4_steps=ab.steps,
        tiers=[list(t) for t in ab.tiers],
        target="engine_s <= 0.05, bytes_per_config <= 0.1 (issue 9): "
        + _met(eng <= 0.05 and tab.bytes_per_configuration <= 0.1)
        + "; eps <= 1e-6 where the successor set is not decided (issue 8): "
        + _met(float(np.max(pt.eps[~decided], initial=0.0)) <= 1e-6),
        transitions_note=_COUNTED,
        note=f"engine: validated pattern table in tiers (proven margins; a pattern kept from a "
        f"coarse tier has exactly the cells meeting B(chi_i(dt), r_i)) + exact counts per "
        f"pattern; baseline: solve_ivp + exact successor enumeration per configuration, "
        f"{sample} configurations timed and extrapolated",
    )


def _naive_per_config(D, members: int, sample: int) -> float:
    """Seconds per configuration of solve_ivp on the chain x_k' = sat(x_{k+1} - x_k, 10)
    (the last member frozen) plus an exact successor enumeration: the naive baseline."""
    from scipy.integrate import solve_ivp

    rng, dt, grid = np.random.default_rng(1), float(D.dt), D.grid
    r = Fraction(3, 7)

    def f(_t, y):
        x = y.reshape(members, 2)
        out = np.zeros_like(x)
        for k in range(members - 1):
            d = x[k + 1] - x[k]
            nd = np.hypot(*d)
            out[k] = d if nd < 10 else 10 * d / nd
        return out.reshape(-1)

    t0 = time.perf_counter()
    for _ in range(sample):
        c = rng.integers(0, grid.counts[0], size=(members, 2))
        sol = solve_ivp(f, (0, dt), grid.centers(c).reshape(-1), rtol=1e-10, atol=1e-12)
        grid.cells_meeting_ball(tuple(Fraction(float(x)) for x in sol.y[:2, -1]), r)
    return (time.perf_counter() - t0) / sample


def bench_table4(quick: bool) -> None:
    """Agent 4 of Section 6 (order 4, 3, 2; 87^4 offset patterns): the engine on a random
    sample of patterns (validated tiers + exact counts of every configuration sharing a
    sampled pattern), extrapolated to the full table: the full build is over the engine's
    time budget (its refusal states the same estimate)."""
    from symabs.engine.offset_patterns import (
        own_cells,
        pattern_offsets,
        realizable,
        realizable_patterns,
    )
    from symabs.engine.transys import AgentAbstraction
    from symabs.model.cells import box_counts, never_blocking
    from symabs.spec.parse import load_spec
    from symabs.theory.design import design

    kern = _kernel()
    D = design(load_spec(ROOT / "examples" / "paper_section6.toml"))
    ab = AgentAbstraction(D, "4")
    N = np.array(D.grid.counts, dtype=np.int64)
    spans = tuple([2 * c - 1 for c in D.grid.counts] * 2)
    shift = np.array([c - 1 for c in D.grid.counts] * 2, dtype=np.int64)
    P, C = int(np.prod(spans)), ab.n_configurations()
    S = 20_000 if quick else 100_000
    keys = np.sort(np.random.default_rng(0).choice(P, S, replace=False))
    rel = pattern_offsets(keys, spans, shift, 3, 2)
    rel = rel[realizable(rel, D.grid.counts)]  # the table integrates only these
    S, live = len(rel), realizable_patterns(D.grid.counts, 3)
    # as the full build does (PatternTable._build_orbits): the tape unrolled for long work
    from symabs.engine.offset_patterns import pattern_seconds
    from symabs.rigorous.compiled import rk4 as compiled_rk4

    tl = time.perf_counter()
    unrolled = compiled_rk4.specialize_for(
        ab.integrator.program, pattern_seconds(P, len(ab.symmetries), 2, live)
    )
    if unrolled:  # its load (or first compilation), outside the timed engine
        ab.integrator.integrate(rel[:16])
    tape_load_s = time.perf_counter() - tl
    t0 = time.perf_counter()
    stats: list = []
    delta, eps = ab.integrator.integrate(rel, profile=stats)
    t1 = time.perf_counter()
    lo_c, hi_c = own_cells(rel, N)
    rc = ab.relative_cells(delta, eps)
    ins, tot = box_counts(lo_c, hi_c, rc, N)
    h = np.array([float(x) for x in D.grid.h])
    cleared = bool(never_blocking(lo_c, hi_c, h, N, delta, ab.radius_for(eps)).all())
    t2 = time.perf_counter()
    from symabs.model.cells import CompactCells

    per_pattern = (delta.nbytes + eps.nbytes + CompactCells.of(rc).nbytes) / S
    orbits = -(-live // len(ab.symmetries))  # one integration per realizable orbit
    eng = (t1 - t0) / S * orbits + (t2 - t1) / S * orbits  # counts: one per orbit too
    base = _naive_per_config(D, 3, 20 if quick else 100) * C
    emit(
        **kern,
        case="ts_agent4_section6_estimate",
        baseline_s=round(base, 1),
        engine_s=round(eng, 1),
        ratio=round(base / eng, 1),
        transitions_per_s=round(ins / (t2 - t0)),
        bytes_per_config=per_pattern * P / C,
        estimate=True,
        configurations=C,
        patterns=P,
        sample_patterns=S,
        sample_s=round(t2 - t0, 3),
        sample_patterns_s=round(t1 - t0, 3),
        sample_count_s=round(t2 - t1, 3),
        transitions_estimate=round(ins / S * live),
        dropped_estimate=round((tot - ins) / S * live),
        patterns_realizable=live,
        tape_unrolled=unrolled,
        tape_load_s=round(tape_load_s, 2),
        sample_never_blocking=cleared,
        eps_max=float(eps.max()),
        resident_estimate_gib=round(per_pattern * P / 2**30, 2),
        tiers=_tier_profile(stats, S),
        symmetries=len(ab.symmetries),
        orbits=orbits,
        previous_engine_estimate_s=round(2.5e-4 * P),
        target="<= 60 s, <= 4 GiB resident (issue 9), extrapolated from a sample (the case "
        "ts_agent4_section6 builds the full table): "
        + _met(eng <= 60 and per_pattern * P <= 4 * 2**30),
        note=f"engine on {S:,} random realizable offset patterns of {P:,} (validated tiers, "
        "exact counts of all configurations sharing them), extrapolated to one realizable "
        "pattern per orbit (the "
        "counts take one representative per orbit times its size); baseline: solve_ivp + "
        "exact successor enumeration per configuration, extrapolated to all configurations",
    )


def _tier_profile(stats: list, patterns: int) -> list[dict]:
    """The profile of the tiered integration (OffsetIntegrator.integrate's TierStat records):
    per tier, the tier (``TierStat.tier``: a cascade tier with its fifth entry ``fine``), the
    patterns it integrated, the trial steps, the patterns it kept (decided),
    its seconds, microseconds per trial step and per integrated pattern of the run, its
    decided test's seconds, and the process CPU seconds of its integration (all threads;
    overlapping between tiers when two drivers run)."""
    return [
        {
            "tier": list(st.tier),
            "patterns": st.patterns,
            "kept": st.kept,
            "trials": st.trials,
            "trials_per_pattern": round(st.trials / max(st.patterns, 1), 2),
            "integrate_s": round(st.integrate_s, 3),
            "us_per_trial": round(st.trial_us, 2),
            "us_per_run_pattern": round(st.integrate_s / max(patterns, 1) * 1e6, 2),
            "decide_s": round(st.decide_s, 3),
            "integrate_cpu_s": round(st.integrate_cpu_s, 3),
        }
        for st in stats
    ]


def bench_table4_full(quick: bool) -> None:
    """Agent 4 of Section 6, the full table: every offset pattern integrated once per orbit of
    the proved symmetries (symabs.model.symmetry), all 7.26e9 configurations counted, then Post of
    random configurations from the table (one lookup each)."""
    import resource

    from symabs.engine.offset_patterns import pattern_seconds, realizable_patterns
    from symabs.engine.transys import AgentAbstraction
    from symabs.rigorous.compiled import rk4 as compiled_rk4
    from symabs.spec.parse import load_spec
    from symabs.theory.design import design

    kern = _kernel()
    D = design(load_spec(ROOT / "examples" / "paper_section6.toml"))
    ab = AgentAbstraction(D, "4")
    # the tape's straight-line module: its load, or its first compilation on this machine
    # (once per machine, about 20-60 s), outside the timed engine and reported
    tl = time.perf_counter()
    P = int(np.prod(ab.integrator.spans))
    est = pattern_seconds(P, len(ab.symmetries), 2, realizable_patterns(D.grid.counts, 3))
    unrolled = compiled_rk4.specialize_for(ab.integrator.program, est)
    tape_load_s = time.perf_counter() - tl
    t0 = time.perf_counter()
    pt = ab.patterns(time_limit_s=3600)
    t1 = time.perf_counter()
    tab = ab.table()
    eng = time.perf_counter() - t0
    rng = np.random.default_rng(0)
    cfg = np.stack([rng.integers(0, c, size=(10_000, 3)) for c in D.grid.counts], axis=-1)
    t2 = time.perf_counter()
    succ, _ = pt.successors(cfg)
    post_s = (time.perf_counter() - t2) / len(cfg)
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    try:  # the baseline needs the bench extra (scipy); the engine's numbers do not
        naive: float | None = _naive_per_config(D, 3, 20)
    except ImportError:
        naive = None
    emit(
        **kern,
        case="ts_agent4_section6",
        full_table=True,
        baseline_s=None if naive is None else round(naive * tab.n_configurations, 1),
        engine_s=round(eng, 1),
        ratio=None,
        transitions_per_s=round(tab.transitions / eng),
        bytes_per_config=tab.bytes_per_configuration,
        configurations=tab.n_configurations,
        patterns=len(pt.eps),
        orbits_integrated=pt.integrated,
        symmetries=len(ab.symmetries),
        patterns_s=round(t1 - t0, 1),
        count_s=round(eng - (t1 - t0), 1),
        phases_s={k: round(v, 1) for k, v in pt.seconds.items()},
        tiers=_tier_profile(pt.tiers, pt.integrated),
        transitions=tab.transitions,
        dropped_outside_workspace=tab.dropped,
        blocking=tab.blocking,
        eps_max=pt.eps_max,  # of the integrated (realizable) patterns
        post_per_config_s=post_s,
        peak_rss_gib=round(rss / 2**30, 2),
        tape_unrolled=unrolled,
        tape_load_s=round(tape_load_s, 2),
        target="<= 60 s, <= 4 GiB resident (issue 9): "
        + _met(eng <= 60 and rss <= 4 * 2**30)
        + "; <= 10 s, <= 2 GiB resident (issue 27): "
        + _met(eng <= 10 and rss <= 2 * 2**30),
        transitions_note=_COUNTED,
    )


#: The CLI cases time a warm start: Python's bytecode cache is written (a user's installation
#: has it; a session with PYTHONDONTWRITEBYTECODE=1 would recompile every symabs module on
#: every start, about 0.1 s), and one untimed run first fills it and the kernel caches.
WARM = "warm: bytecode, numba and tape caches filled by an untimed first run"


def _cli_env() -> dict[str, str]:
    import os

    return {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}


def _cli(args: list[str], cwd: Path = ROOT) -> subprocess.CompletedProcess:
    """``python -m symabs.cli.main ARGS`` in ``cwd`` with the bytecode cache on; the CPU
    seconds it and its children took (user + system) are added to :data:`CPU`."""
    import resource

    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    r = subprocess.run(
        [sys.executable, "-m", "symabs.cli.main", *args],
        capture_output=True,
        text=True,
        cwd=cwd,
        env=_cli_env(),
    )
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    CPU.append(after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime)
    return r


#: CPU seconds (user + system, the process and the children it waited for) of each
#: :func:`_cli` call, in order: on this shared 2-core machine a run's wall time follows the
#: other users' load, its CPU time much less, so the verify and run cases report both.
CPU: list[float] = []


def _walls(
    args: list[str], runs: int = 1, cwd: Path = ROOT
) -> tuple[list[float], subprocess.CompletedProcess, list]:
    """Wall times and exit codes of ``runs`` runs of the CLI (and the last run's process);
    ``python -m`` imports the package of the checkout ``cwd`` (the current directory comes
    first on its path)."""
    walls, codes, r = [], [], None
    for _ in range(runs):
        t0 = time.perf_counter()
        r = _cli(args, cwd)
        walls.append(time.perf_counter() - t0)
        codes.append(r.returncode)
    return walls, r, codes


def _wall(args: list[str], runs: int = 1) -> tuple[float, subprocess.CompletedProcess]:
    walls, r, _ = _walls(args, runs)
    return min(walls), r


def _revision(path: Path) -> str | None:
    r = subprocess.run(
        ["git", "-C", str(path), "rev-parse", "--short", "HEAD"], capture_output=True, text=True
    )
    return r.stdout.strip() or None


def bench_run(quick: bool, against: Path | None = None) -> None:
    """``symabs run`` on Section 6; with ``against`` (another checkout, e.g. the previous
    head), its runs alternate with this checkout's, so both see the same machine speed."""
    import tempfile

    runs = 3 if quick else 7
    cmd = ["run", "examples/paper_section6.toml", "--out"]
    walls, codes, other = [], [], []
    with tempfile.TemporaryDirectory() as out:
        for where in (ROOT,) if against is None else (ROOT, against):
            _cli([*cmd, out], where)  # untimed: fills the caches (WARM)
        cpus, other_cpus = [], []
        for _ in range(runs):
            if against is not None:
                other += _walls([*cmd, out], 1, against)[0]
                other_cpus.append(CPU[-1])
            w, r, c = _walls([*cmd, out], 1)
            walls += w
            codes += c
            cpus.append(CPU[-1])
        rep = json.loads((Path(out) / "report.json").read_text())
    extra = {}
    if against is not None:
        extra = {
            "against": str(against),
            "against_revision": _revision(against),
            "against_best_s": round(min(other), 2),
            "against_median_s": round(float(np.median(other)), 2),
            "against_walls_s": [round(w, 2) for w in other],
            "against_cpu_s": [round(x, 2) for x in other_cpus],
        }
    emit(
        **extra,
        case="run_section6",
        engine_s=round(min(walls), 2),
        median_s=round(float(np.median(walls)), 2),
        walls_s=[round(w, 2) for w in walls],
        cpu_s=[round(x, 2) for x in cpus],
        exit_code=max(codes),
        exit_codes=codes,
        reachable_cells=rep.get("reachable_cells"),
        target="<= 1.5 s wall warm including the m comparison, cells 154/208/187 "
        "(issue 27 item 3): "
        + _met(min(walls) <= 1.5 and rep.get("reachable_cells") == {"1": 154, "3": 208, "4": 187}),
        note=f"symabs run examples/paper_section6.toml --out DIR, interpreter start included; "
        f"best and median of {runs} runs (this machine's speed varies by up to 50% between "
        "runs of the same work; --against DIR alternates with another checkout)",
        cache=WARM,
        revision=_revision(ROOT),
    )


def bench_plan(quick: bool) -> None:
    from symabs.apps.planner import load_plan_spec, plan
    from symabs.certify.verify import verify

    for case, name in (("plan_section6", "section6_plan"), ("plan_formation20", "formation20")):
        spec, tasks = load_plan_spec(ROOT / "examples" / f"{name}.toml")
        t0 = time.perf_counter()
        cert = verify(spec, falsify=False)
        t1 = time.perf_counter()
        res = plan(cert, tasks)
        t2 = time.perf_counter()
        js = res.to_json()
        n = max(1, len(res.steps))
        emit(
            case=case,
            engine_s=round(t2 - t0, 2),
            verify_s=round(t1 - t0, 2),
            success=js.get("status") == "reached",
            steps=len(res.steps),
            planning_s_per_step=round(sum(s.plan_seconds for s in res.steps) / n, 3),
            closed_loop_s_per_step=round(sum(s.loop_seconds for s in res.steps) / n, 3),
            note="verify without the falsifier, then the decentralized planner in closed loop",
        )


def bench_slow_corollary(quick: bool) -> None:
    wall, r = _wall(["verify", "tests/specs/slow_corollary.toml", "--json"])
    d = json.loads(r.stdout)
    emit(
        case="verify_slow_corollary",
        engine_s=round(wall, 2),
        exit_code=r.returncode,
        summary=d["summary"],
        target="a few seconds on any spec (issue 8): budgets instead of minutes",
    )


def bench_verify(quick: bool) -> None:
    args = ["verify", "examples/paper_section6.toml", "--json"]
    _cli(args)  # untimed: fills the caches (WARM)
    runs, cpus = [], []
    for _ in range(3):
        t0 = time.perf_counter()
        r = _cli(args)
        runs.append(time.perf_counter() - t0)
        cpus.append(CPU[-1])
        assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    z3ms = [o["ms"] for o in d["obligations"] if o["method"] == "z3"]
    emit(
        case="verify_section6",
        engine_s=round(min(runs), 3),
        wall_s_runs=[round(x, 3) for x in runs],
        cpu_s_runs=[round(x, 3) for x in cpus],
        z3_max_ms=max(z3ms),
        z3_checks=len(z3ms),
        summary=d["summary"],
        target="<= 0.5 s wall, warm cache, interpreter start included (issue 27 item 2): "
        + _met(min(runs) <= 0.5),
        note="best of 3 runs of symabs verify examples/paper_section6.toml --json",
        cache=WARM,
    )


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    ap.add_argument(
        "--case",
        choices=[
            "neighbors",
            "table",
            "table4",
            "table4full",
            "table4tiers",
            "table4cascade",
            "verify",
            "run",
            "corollary",
            "plan",
            "network",
            "export",
            "synthesis",
            "suite",
        ],
    )
    ap.add_argument(
        "--against",
        type=Path,
        metavar="DIR",
        help="run: alternate with the checkout DIR (same-hour comparison)",
    )
    a = ap.parse_args()
    if a.against is not None and not (a.against / "symabs" / "cli" / "main.py").is_file():
        ap.error(
            f"--against: not a symabs checkout (no symabs/cli/main.py); got {str(a.against)!r}"
        )
    if a.case in (None, "neighbors"):
        bench_neighbors(a.quick)
    if a.case in (None, "table"):
        bench_table(a.quick)
    if a.case == "table4full" or (a.case is None and not a.quick):  # the full table (~1 min)
        bench_table4_full(a.quick)
    if a.case == "table4" or (a.case is None and a.quick):  # a sampled estimate
        bench_table4(a.quick)
    if a.case == "table4tiers":  # the tiers with and without events (benchmarks/tiers.py)
        sys.path.insert(0, str(Path(__file__).resolve().parent))
        import tiers

        tiers.main(a.quick)
    if a.case == "table4cascade":  # round 11's estimate of the cascade tier (benchmarks/tiers.py)
        sys.path.insert(0, str(Path(__file__).resolve().parent))
        import tiers

        tiers.cascade_estimate(a.quick)
    if a.case in (None, "verify"):
        bench_verify(a.quick)
        sys.path.insert(0, str(Path(__file__).resolve().parent))
        import verify_budget  # issue 24 item 5: the reproducers under the default budget

        verify_budget.main(a.quick)
    if a.case in (None, "corollary"):
        bench_slow_corollary(a.quick)
    if a.case in (None, "run"):
        bench_run(a.quick, a.against)
    if a.case in (None, "plan"):
        bench_plan(a.quick)
    if a.case in (None, "network"):
        sys.path.insert(0, str(Path(__file__).resolve().parent))
        import network

        network.main(a.quick)
    if a.case in (None, "export"):
        sys.path.insert(0, str(Path(__file__).resolve().parent))
        import export

        export.main(a.quick)
    if a.case == "suite":  # the test suite's wall time (issue 27 item 5; minutes, explicit only)
        sys.path.insert(0, str(Path(__file__).resolve().parent))
        import suite

        suite.main(a.quick)
    if a.case in (None, "synthesis"):
        sys.path.insert(0, str(Path(__file__).resolve().parent))
        import synthesis

        synthesis.main(a.quick)


if __name__ == "__main__":
    main()
