"""Benchmarks (not tests): one JSON line per case.

    python benchmarks/run.py            # all cases
    python benchmarks/run.py --quick    # smaller baselines samples

Cases
-----
neighbors_100k      all 3-neighbour sets of a 100,000-agent random digraph (mean in-degree 4):
                    vectorised all_layers vs a per-agent networkx BFS (sampled, extrapolated)
ts_agent1_section6  the full transition table of agent 1 of Section 6 (44 x 44 grid,
                    ~3.7 M configurations): engine vs a Python loop calling scipy's solve_ivp
                    per configuration plus an exact successor enumeration (sampled, extrapolated)
verify_section6     wall time of `symabs verify examples/paper_section6.toml` (interpreter
                    start included) and the slowest z3 check
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from fractions import Fraction
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent


def emit(**kw) -> None:  # noqa: ANN003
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


def bench_neighbors(quick: bool) -> None:
    import networkx as nx

    from symabs.neighbors import all_layers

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

    from symabs.design import design
    from symabs.spec import load_spec
    from symabs.transys import AgentAbstraction

    spec = load_spec(ROOT / "examples" / "paper_section6.toml")
    D = design(spec)
    ab = AgentAbstraction(D, "1")
    t0 = time.perf_counter()
    tab = ab.table()
    eng = time.perf_counter() - t0
    # naive baseline: per configuration, solve_ivp on the 2-agent reference IVP + exact post
    rho, dt = 10.0, float(D.dt)
    grid = D.grid
    rng = np.random.default_rng(1)
    sample = 100 if quick else 400
    r = Fraction(ab.radius)

    def f(_t, y):  # noqa: ANN001, ANN202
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
    emit(
        case="ts_agent1_section6",
        baseline_s=round(base, 1),
        engine_s=round(eng, 3),
        ratio=round(base / eng, 1),
        transitions_per_s=round(tab.transitions / eng),
        bytes_per_config=tab.bytes_per_configuration,
        configurations=tab.n_configurations,
        transitions=tab.transitions,
        dropped_outside_workspace=tab.dropped,
        eps=ab.eps,
        rk4_steps=ab.steps,
        note=f"baseline: solve_ivp + exact successor enumeration per configuration, "
        f"{sample} configurations timed and extrapolated",
    )


def bench_verify(quick: bool) -> None:
    runs = []
    for _ in range(3):
        t0 = time.perf_counter()
        r = subprocess.run(
            [
                sys.executable,
                "-m",
                "symabs.cli",
                "verify",
                "examples/paper_section6.toml",
                "--json",
            ],
            capture_output=True,
            text=True,
            cwd=ROOT,
        )
        runs.append(time.perf_counter() - t0)
        assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    z3ms = [o["ms"] for o in d["obligations"] if o["method"] == "z3"]
    emit(
        case="verify_section6",
        engine_s=round(min(runs), 3),
        wall_s_runs=[round(x, 3) for x in runs],
        z3_max_ms=max(z3ms),
        z3_checks=len(z3ms),
    )


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--case", choices=["neighbors", "table", "verify"])
    a = ap.parse_args()
    if a.case in (None, "neighbors"):
        bench_neighbors(a.quick)
    if a.case in (None, "table"):
        bench_table(a.quick)
    if a.case in (None, "verify"):
        bench_verify(a.quick)


if __name__ == "__main__":
    main()
