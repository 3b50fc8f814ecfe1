"""Benchmark cases of the network-scale issue: one JSON line per case (run by run.py, or
alone: ``python benchmarks/network.py [--quick]``).

verify_100k_m2, verify_100k_m3   `symabs verify` on a 100,000-agent random geometric graph in
                    R^2 (mean degree ~6, the Section 6 saturation averaged over N_i), wall time
                    and peak resident memory of the command; baseline: the per-agent verify
                    (no falsifier, the workspace check per agent included) on a 40- or
                    150-agent graph, extrapolated linearly
verify_1m_m2        `symabs generate rgg --agents 1000000 --m 2`, then `symabs verify` (issue 27
                    item 4): wall time and peak memory of the verify command; target <= 30 s and
                    <= 4 GiB (the issue's); ``verdict_goal`` states whether it also gave a
                    verdict (exit 0 or 1; exit 3, unknown within the budget, is NOT met): every
                    agent of the graph is its own reference class, so the falsifier and the
                    workspace check cannot all run in the budget (``agents_unchecked``)
store_build_1000    every agent's table of a 1,000-agent heterogeneous ring into the store, in
                    process vs a distributed.LocalCluster with 2 worker processes; target ratio
                    >= 1.8 (the median of REPEATS interleaved pairs' ratios, each on a fresh
                    cluster in its steady state); each build timed after the same warm-up
                    (a 3-agent store built on that side), and the cluster's first build on
                    fresh workers and its start reported apart (ratio_first_build*); with the
                    CPU time of both (client and workers), the CPU the rest of the machine
                    spent during each build, and the load average, since on a loaded 2-core
                    machine wall time does not measure the parallelism
store_post          Post_i queries per second read from the store (one at a time, and batched)
post_store_vs_fly   `symabs post SPEC --store DIR` (one query) against `symabs post SPEC` on the
                    fly, Section 6 agent 1, wall time of the command (median of 5 each, the runs
                    interleaved); target: the store at least as fast
"""

from __future__ import annotations

import contextlib
import functools
import json
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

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


def _timed(
    cmd: list[str], env: dict[str, str] | None = None
) -> tuple[float, float, subprocess.CompletedProcess]:
    """Wall seconds and peak resident MiB of one command (a fresh child each time)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    t0 = time.perf_counter()
    p = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT, env=env)
    wall = time.perf_counter() - t0
    peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    return wall, max(peak, before) / 1024, p


def bench_verify_1m(quick: bool) -> None:
    """verify_1m_m2 (issue 27 item 4); --quick: 200,000 agents."""
    n = 200_000 if quick else 1_000_000
    with tempfile.TemporaryDirectory() as d:
        spec = Path(d) / "rgg.toml"
        gen = [sys.executable, "-m", "symabs.cli.main", "generate", "rgg", "--agents", str(n)]
        g_wall, _, g = _timed([*gen, "--m", "2", "--out", str(spec)])
        if g.returncode != 0:
            raise RuntimeError(g.stderr)
        wall, peak, p = _timed(
            [sys.executable, "-m", "symabs.cli.main", "verify", str(spec), "--json"]
        )
    js = json.loads(p.stdout) if p.stdout else {}
    fits = wall <= 30 and peak <= 4 * 1024
    verdict = p.returncode in (0, 1)
    unchecked = (js.get("reference_classes") or {}).get("agents_unchecked")
    emit(
        case="verify_1m_m2" if not quick else "verify_200k_m2",
        engine_s=round(wall, 2),
        generate_s=round(g_wall, 2),
        exit_code=p.returncode,
        peak_MiB=round(peak, 1),
        agents=n,
        classes=len(js.get("classes") or []),
        summary=js.get("summary"),
        agents_unchecked=unchecked,
        target=f"<= 30 s, <= 4 GiB (issue 27 item 4): {_met(fits)}",
        verdict_goal=f"a verdict (exit 0/1; this benchmark's own goal, beyond the issue): "
        f"{_met(verdict)}",
        note="wall time and peak RSS of `symabs verify` (interpreter start included) on "
        "`symabs generate rgg --m 2`; exit 3 is a verify that spent its time budget "
        "(certify/budget.py) with obligations left unknown",
    )


def _met(ok: bool) -> str:
    return "met" if ok else "NOT met"


def bench_post_store_vs_fly(quick: bool) -> None:
    """post_store_vs_fly: one query through the CLI from the store and on the fly."""
    spec = str(ROOT / "examples" / "paper_section6.toml")
    cells = ["--agent", "1", "--cells", "20,20", "30,30", "--json"]
    post = [sys.executable, "-m", "symabs.cli.main", "post", spec]
    runs = 3 if quick else 5
    with tempfile.TemporaryDirectory() as d:
        store = str(Path(d) / "s6.zarr")
        b = subprocess.run(
            [sys.executable, "-m", "symabs.cli.main", "table", spec, "--agent", "1"]
            + ["--store", store, "--quiet"],
            capture_output=True,
            text=True,
            cwd=ROOT,
        )
        if b.returncode != 0:
            raise RuntimeError(b.stderr)
        # as a user runs it: Python's bytecode cache on (this machine's environment sets
        # PYTHONDONTWRITEBYTECODE, which makes every run compile every module it imports)
        env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
        fly, stored, same = [], [], True
        for k in range(runs + 1):  # interleaved: the machine's load hits both alike
            w1, _, p1 = _timed([*post, *cells], env)
            w2, _, p2 = _timed([*post, "--store", store, *cells], env)
            if k == 0:
                continue  # the first pair writes the bytecode cache

            fly.append(w1)
            stored.append(w2)
            same = same and p1.returncode == p2.returncode == 0 and p1.stdout == p2.stdout
    f, s_ = float(np.median(fly)), float(np.median(stored))
    emit(
        case="post_store_vs_fly",
        baseline_s=round(f, 3),
        engine_s=round(s_, 3),
        ratio=round(f / s_, 2),
        fly_s=[round(x, 3) for x in fly],
        store_s=[round(x, 3) for x in stored],
        same_output=same,
        target=f"store <= on the fly (median of {runs}), same output: {_met(s_ <= f and same)}",
        note="wall time of `symabs post` (interpreter start included), Section 6 agent 1, "
        "one configuration, with Python's bytecode cache on (one warm-up pair first); "
        "baseline = on the fly, engine = --store",
    )


def _ring_spec(n: int):
    from symabs.spec.generate import ring
    from symabs.spec.parse import parse_spec

    return parse_spec(ring(n, half_width=2))


@contextlib.contextmanager
def _user_bytecode(d: str):
    """Child processes (the cluster's workers) with Python's bytecode cache on, as a user
    runs them: this machine's environment sets PYTHONDONTWRITEBYTECODE, so each fresh
    worker compiled every symabs module it imported in the build's first task (0.06 s
    quiet, 0.2-0.3 s loaded, against 0.035 s from the cache).  The cache goes to ``d``
    (PYTHONPYCACHEPREFIX, not the source tree) and is written first by a child that
    imports what a build's tasks import (a 3-agent store built in process)."""
    saved = dict(os.environ)
    os.environ.pop("PYTHONDONTWRITEBYTECODE", None)
    os.environ["PYTHONPYCACHEPREFIX"] = str(Path(d) / "pycache")
    warm = (
        "import sys, distributed.nanny, distributed.worker; "
        "from symabs.engine.store import build_store; "
        "from symabs.spec.generate import ring; from symabs.spec.parse import parse_spec; "
        "build_store(parse_spec(ring(3, half_width=2)), sys.argv[1])"
    )
    try:
        subprocess.run(
            [sys.executable, "-c", warm, str(Path(d) / "warm.zarr")], check=True, cwd=ROOT
        )
        yield
    finally:
        os.environ.clear()
        os.environ.update(saved)


REPEATS = 3  #: store_build's pairs of timed builds (in process, on a fresh cluster)


def _busy_cpu_s() -> float | None:
    """CPU seconds the whole machine has spent busy since boot (/proc/stat), or None."""
    try:
        with open("/proc/stat") as f:
            v = [int(x) for x in f.readline().split()[1:9]]
    except (OSError, ValueError):
        return None
    return (sum(v) - v[3] - v[4]) / os.sysconf("SC_CLK_TCK")  # less idle and iowait


def _timed_build(build, workers_cpu) -> dict[str, float | None]:
    """Wall and CPU seconds of one ``build()``: this process's CPU (in process: the build;
    on the cluster: the client, the scheduler and the nannies, which LocalCluster runs in
    this process), the workers' (``workers_cpu()``, a list, or None), and the CPU the rest
    of the machine spent meanwhile (``foreign``: other users' jobs, which take a core from
    a build of two processes on a 2-core machine)."""
    w0 = workers_cpu()
    u0, t0, c0 = _busy_cpu_s(), time.perf_counter(), time.process_time()
    out = build()
    t, c = time.perf_counter() - t0, time.process_time() - c0
    u1 = _busy_cpu_s()
    w = [b - a for a, b in zip(w0, workers_cpu(), strict=True)] if w0 is not None else []
    foreign = None if u0 is None or u1 is None else max(0.0, u1 - u0 - c - sum(w))
    return {"wall": t, "cpu": c, "workers": w, "foreign": foreign, "result": out}


def bench_store_build(quick: bool) -> None:
    from symabs.engine.store import build_store

    n = 200 if quick else 1000
    spec = _ring_spec(n)
    load0 = os.getloadavg()[0]
    with tempfile.TemporaryDirectory() as d:
        t0 = time.perf_counter()
        build_store(_ring_spec(3), Path(d) / "warm.zarr")
        warm_in = time.perf_counter() - t0
        pairs, clusters = [], []
        for k in range(REPEATS):  # interleaved: a slow hour of the machine hits both sides
            # in process while no cluster exists (its scheduler and nannies run in this
            # process's event loop thread, which would take the GIL from the build); each
            # timed build after the same warm-up, a 3-agent store built on that side (its
            # imports and first calls; a process keeps the last spec it parsed, so the
            # warm-up also makes every timed build parse the ring's spec, on both sides)
            build_store(_ring_spec(3), Path(d) / f"warm{k}.zarr")
            build = functools.partial(build_store, spec, Path(d) / f"in{k}.zarr")
            timed_in = _timed_build(build, lambda: None)
            timed_lc, extra = _on_a_cluster(d, k, spec)
            pairs.append((timed_in, timed_lc))
            clusters.append(extra)
            for name in (f"in{k}", f"lc{k}", f"first{k}"):  # 26 MB each
                shutil.rmtree(Path(d) / f"{name}.zarr", ignore_errors=True)
    _emit_store_build(n, pairs, clusters, load0, warm_in)


def _on_a_cluster(d: str, k: int, spec) -> tuple[dict[str, Any], dict[str, float]]:
    """One timed build on a fresh LocalCluster of 2 worker processes, in its steady state:
    after the first build on the fresh workers (a user's, their imports inside: timed and
    reported apart) and the same 3-agent warm-up as in process."""
    from distributed import Client, LocalCluster

    from symabs.engine.store import build_store

    with _user_bytecode(d):
        t0 = time.perf_counter()
        cluster = LocalCluster(
            n_workers=2,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address=None,
        )
        start = time.perf_counter() - t0
    with _user_bytecode(d), cluster:
        address = cluster.scheduler_address

        def workers_cpu() -> list[float]:
            # a Client of its own, closed before the build: a second Client open in this
            # process during a build hung it about once in 20-30 builds (a tornado stream
            # written from two threads: an AssertionError in Client._update_scheduler_info,
            # then as_completed waited for ever)
            with Client(address) as cl:
                return list(cl.run(time.process_time).values())

        t0 = time.perf_counter()
        build_store(spec, Path(d) / f"first{k}.zarr", scheduler=address)
        first = time.perf_counter() - t0
        t0 = time.perf_counter()
        build_store(_ring_spec(3), Path(d) / f"warm_lc{k}.zarr", scheduler=address)
        warm = time.perf_counter() - t0
        build = functools.partial(build_store, spec, Path(d) / f"lc{k}.zarr", scheduler=address)
        timed = _timed_build(build, workers_cpu)
    return timed, {"start": start, "first": first, "warm": warm}


#: a build during which the rest of the machine spent more CPU than this share of its wall
#: time shared its cores with another job (review rsb: such pairs were not flagged)
BUSY_SHARE = 0.25


def _busy_pairs(pairs) -> dict[str, Any]:
    """Which pairs ran on a busy machine (either build's foreign CPU above
    :data:`BUSY_SHARE` of its wall time), and the median ratio of the others (None when
    none was quiet).  Reported beside the target, which stays the median of every pair:
    a quiet run is one with ``busy_pairs`` empty."""

    def loud(t: dict[str, Any]) -> bool:
        return t["foreign"] is None or t["foreign"] > BUSY_SHARE * t["wall"]

    busy = [k for k, (a, b) in enumerate(pairs) if loud(a) or loud(b)]
    quiet = [a["wall"] / b["wall"] for k, (a, b) in enumerate(pairs) if k not in busy]
    return {
        "busy_pairs": busy,
        "ratio_quiet_pairs_median": round(float(np.median(quiet)), 2) if quiet else None,
        "machine_busy": bool(busy),
    }


def _emit_store_build(n, pairs, clusters, load0, warm_in) -> None:
    ins = [p[0]["wall"] for p in pairs]
    lcs = [p[1]["wall"] for p in pairs]
    t_in, t_lc = float(np.median(ins)), float(np.median(lcs))
    ratio = float(np.median([x / y for x, y in zip(ins, lcs, strict=True)]))
    t_first = float(np.median([c["first"] for c in clusters]))
    start = float(np.median([c["start"] for c in clusters]))
    a, b = pairs[0][0]["result"], pairs[0][1]["result"]
    tr = sum(t["transitions"] for t in a.tables)
    rows = sum(int(t["rows"]) for t in a.tables)  # offset patterns stored

    def r2(xs):
        return [round(x, 2) if x is not None else None for x in xs]

    def table_ms(build) -> float:
        return round(1e3 * float(np.median([t["seconds"] for t in build.tables])), 3)

    emit(
        case=f"store_build_{n}",
        baseline_s=round(t_in, 2),
        engine_s=round(t_lc, 2),
        ratio=round(ratio, 2),
        transitions_per_s=round(tr / t_lc),
        agents=n,
        tables=len(a.tables),
        transitions=tr,
        stored_rows=rows,
        in_process_s=r2(ins),
        cluster_s=r2(lcs),
        ratio_pairs=[round(x / y, 2) for x, y in zip(ins, lcs, strict=True)],
        warmup_in_process_s=round(warm_in, 2),
        warmup_cluster_s=r2(c["warm"] for c in clusters),
        engine_first_build_s=r2(c["first"] for c in clusters),
        ratio_first_build=round(t_in / t_first, 2),
        cluster_start_s=r2(c["start"] for c in clusters),
        ratio_first_build_with_start=round(t_in / (t_first + start), 2),
        cpu_in_process_s=r2(p[0]["cpu"] for p in pairs),
        cpu_cluster_client_s=r2(p[1]["cpu"] for p in pairs),
        cpu_cluster_workers_s=[r2(p[1]["workers"]) for p in pairs],
        foreign_cpu_in_process_s=r2(p[0]["foreign"] for p in pairs),
        foreign_cpu_cluster_s=r2(p[1]["foreign"] for p in pairs),
        load_average_1min=[round(load0, 2), round(os.getloadavg()[0], 2)],
        table_ms_median_in_process=table_ms(a),
        table_ms_median_cluster=table_ms(b),
        **_busy_pairs(pairs),
        target=f"ratio >= 1.8: {_met(ratio >= 1.8)}",
        note="baseline = in process, engine = a plain LocalCluster with 2 worker processes of 1 "
        "thread (this 2-core machine; the workers with Python's bytecode cache, as a user's: "
        f"_user_bytecode), both writing the same zarr store; {REPEATS} pairs, interleaved: a "
        "build in process (while no cluster exists: its scheduler and nannies run in this "
        "process's event loop thread), then a fresh cluster started (cluster_start_s), its "
        "first build on the fresh workers, whose imports it includes (engine_first_build_s), "
        "and its timed build; each timed build after the same warm-up, a 3-agent store built "
        "on that side (warmup_*_s), so that each parses the ring's spec; ratio is the median "
        "of the pairs' ratios (ratio_pairs), baseline_s and engine_s the medians; the target "
        "is this steady state, a cluster that stays up between builds; a user who starts a "
        "cluster for one build pays its start and the first build (ratio_first_build*, "
        "medians); cpu_*: the CPU each side spent (the cluster's client process runs the "
        "scheduler and the nannies too); foreign_cpu_*: what the rest of the machine spent "
        "during each build (another user's job: 1 s of it a second takes a core from the "
        "cluster's two processes, and a pair with it is not a measurement of the build: "
        f"busy_pairs lists the pairs where either build's foreign CPU exceeded {BUSY_SHARE:g} "
        "of its wall time, ratio_quiet_pairs_median the median ratio of the others, "
        "machine_busy whether any pair was busy; the target is the median of every pair); "
        "table_ms_median_*: one table's task time on each side, first pair (equal since "
        "symabs tasks run on a worker as in a plain process: store_worker.task_environment)",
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


def main(quick: bool = False, only: str | None = None) -> None:
    cases = {
        "verify_100k": bench_verify_100k,
        "verify_1m": bench_verify_1m,
        "store_build": bench_store_build,
        "store_post": bench_store_post,
        "post_store_vs_fly": bench_post_store_vs_fly,
    }
    for name, fn in cases.items():
        if only in (None, name):
            fn(quick)


if __name__ == "__main__":
    picked = [a for a in sys.argv[1:] if not a.startswith("--")]
    main("--quick" in sys.argv, picked[0] if picked else None)
