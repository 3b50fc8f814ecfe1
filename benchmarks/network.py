"""Benchmark cases of the network-scale issue: one JSON line per case (run by run.py, or
alone: ``python benchmarks/network.py [--quick]``).

verify_100k_m2, verify_100k_m3   `symabs verify` on a 100,000-agent random geometric graph in
                    R^2 (mean degree ~6, the Section 6 saturation averaged over N_i), wall time
                    and peak resident memory of the command; baseline: the per-agent verify
                    (no falsifier, the workspace check per agent included) on a 40- or
                    150-agent graph, extrapolated linearly
store_build_1000    every agent's table of a 1,000-agent heterogeneous ring into the store, in
                    process vs a distributed.LocalCluster with 2 worker processes
store_post          Post_i queries per second read from the store (one at a time, and batched)
"""

from __future__ import annotations

import json
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent


def emit(**kw) -> None:
    from run import emit as run_emit  # one line format (and the machine's speed) for both

    run_emit(**kw)


def _per_agent_baseline(m: int, n: int = 300) -> float:
    """Seconds per agent of the per-agent verify (no falsifier; workspace check included)."""
    from symabs.certify.verify import verify
    from symabs.spec.generate import random_geometric
    from symabs.spec.parse import parse_spec

    text, arrays = random_geometric(n, degree=6.0, m=m, seed=1)
    spec = parse_spec(text, network_arrays=(arrays["indptr"], arrays["indices"]))
    t0 = time.perf_counter()
    verify(spec, falsify=False, by_class=False)
    return (time.perf_counter() - t0) / n


def bench_verify_100k(quick: bool) -> None:
    from symabs.spec.generate import random_geometric, write_network

    with tempfile.TemporaryDirectory() as d:
        for m in (2, 3):
            text, arrays = random_geometric(100_000, degree=6.0, m=m, seed=1)
            spec = Path(d) / f"rgg_100k_m{m}.toml"
            write_network(spec, text, arrays)
            before = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
            t0 = time.perf_counter()
            p = subprocess.run(
                [sys.executable, "-m", "symabs.cli.main", "verify", str(spec), "--json"],
                capture_output=True,
                text=True,
                cwd=ROOT,
            )
            wall = time.perf_counter() - t0
            peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
            js = json.loads(p.stdout) if p.stdout else {}
            base = _per_agent_baseline(m, 40 if quick else 150) * 100_000
            emit(
                case=f"verify_100k_m{m}",
                baseline_s=round(base, 1),
                engine_s=round(wall, 2),
                ratio=round(base / wall, 1),
                exit_code=p.returncode,
                peak_MiB=round(max(peak, before) / 1024, 1),
                agents=100_000,
                mean_degree=round(float(arrays["degree_mean"]), 3),
                classes=len(js.get("classes") or []),
                summary=js.get("summary"),
                target_s=10,
                target_GiB=2,
                note="wall time of the command (interpreter start included); baseline: the "
                "per-agent verify (no falsifier, the workspace check included) on a 40 (quick) "
                "or 150-agent graph, extrapolated",
            )


def _ring_spec(n: int):
    from symabs.spec.generate import ring
    from symabs.spec.parse import parse_spec

    return parse_spec(ring(n, half_width=2))


def bench_store_build(quick: bool) -> None:
    from distributed import LocalCluster

    from symabs.engine.store import build_store

    n = 200 if quick else 1000
    spec = _ring_spec(n)
    with tempfile.TemporaryDirectory() as d:
        t0 = time.perf_counter()
        a = build_store(spec, Path(d) / "in.zarr")
        t_in = time.perf_counter() - t0
        with LocalCluster(
            n_workers=2,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address=None,
        ) as cluster:
            t0 = time.perf_counter()
            build_store(spec, Path(d) / "lc.zarr", scheduler=cluster.scheduler_address)
            t_lc = time.perf_counter() - t0
    tr = sum(t["transitions"] for t in a.tables)
    rows = sum(int(t["rows"]) for t in a.tables)  # offset patterns stored
    emit(
        case=f"store_build_{n}",
        baseline_s=round(t_in, 2),
        engine_s=round(t_lc, 2),
        ratio=round(t_in / t_lc, 2),
        transitions_per_s=round(tr / t_lc),
        agents=n,
        tables=len(a.tables),
        transitions=tr,
        stored_rows=rows,
        note="baseline = in process, engine = LocalCluster with 2 worker processes (this "
        "2-core machine), both writing the same zarr store",
    )


def bench_store_post(quick: bool) -> None:
    from symabs.engine.store import build_store, open_store

    spec = _ring_spec(50)
    rng = np.random.default_rng(0)
    with tempfile.TemporaryDirectory() as d:
        build_store(spec, Path(d) / "s.zarr")
        st = open_store(Path(d) / "s.zarr")
        ab = st.abstraction("7")
        N = ab.grid.counts[0]
        q = 300 if quick else 2000
        cfg = rng.integers(0, N, size=(q, ab.n_members, 2))
        t0 = time.perf_counter()
        for c in cfg:
            ab.posts(c[None])  # Post_i of one configuration: its successor cells
        single = q / (time.perf_counter() - t0)
        t0 = time.perf_counter()
        for c in cfg[:50]:
            ab.post(c.tolist())  # + the centre and margin shown by `symabs post`
        shown = 50 / (time.perf_counter() - t0)
        big = rng.integers(0, N, size=(100_000, ab.n_members, 2))
        t0 = time.perf_counter()
        ab.posts(big)
        batched = len(big) / (time.perf_counter() - t0)
    emit(
        case="store_post",
        engine_s=round(q / single, 3),
        queries_per_s=round(single),
        post_with_centre_per_s=round(shown, 1),
        batched_queries_per_s=round(batched),
        note="Post_7 of a 50-agent ring read from the zarr store: one configuration at a "
        "time (ab.posts), 100,000 at once, and ab.post (which also integrates the pattern's "
        "tight pair for the centre it shows)",
    )


def main(quick: bool = False) -> None:
    bench_verify_100k(quick)
    bench_store_build(quick)
    bench_store_post(quick)


if __name__ == "__main__":
    main("--quick" in sys.argv)
