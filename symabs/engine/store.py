"""A chunked on-disk store (zarr) of every agent's transition system TS_i, built in process
or as Dask tasks (Definitions 3.4 and 3.16: per-agent abstractions over m-neighbour sets).

Layout of a store ``DIR`` (a zarr v3 group; every array chunked, read a chunk at a time)::

    DIR/                       attrs: format, the spec text and its sha256,
                               the design (theorem, dt, d_max, grid), per table its agents,
                               members, spans, counts (transitions, dropped, blocking), eps_max,
                               the agents refused, the attributes' digest, its signature, key_id
      network/indptr, indices  the neighbour lists of a [network] spec (CSR, int64)
      tables/<k>/delta, eps    translation-invariant agents: chi_i(dt) - x_{l_i,G} (P, n) and
                               its proven margin (P,) per offset pattern (mixed-radix key)
      tables/<k>/center, eps   other agents: chi_i(dt) (C, n) and margin (C,) per
                               configuration (lexicographic in the members' flat cells)

Agents with the same reference IVP up to renaming share one table
(:func:`symabs.engine.transys.shared_groups`).  Each table (or, for the general engine, each chunk
of configurations) is one task; a task carries the spec *text* (and the CSR arrays of a
``[network]`` spec), parses it on the worker with the restricted parser and writes its
arrays into the store itself: no closure or parsed expression is pickled.  The scheduler is
the caller's choice: in process (default), Dask's local process pool (``workers=N``), or a
running ``distributed`` cluster (``scheduler=ADDRESS``; the store must be on a file system
the workers share).  Every path computes the same floating-point operations, so the stored
arrays are equal bit for bit (tested with a ``distributed.LocalCluster``).  On a cluster the
planning tasks, the grouping and the first batches are one task graph (:func:`_submit`), and
a task runs on a worker as in a plain process (:mod:`symabs.engine.store_worker`).

:class:`Store` answers Post_i of any configuration from the store
(:meth:`Store.abstraction` is a :class:`~symabs.engine.transys.AgentAbstraction` whose endpoints
come from the stored rows), so ``post``, ``table``, reachability and the planner read it
without loading it whole.

Integrity (:mod:`symabs.engine.store_files`): each table records a sha256 per chunk and
array, bound to the spec, the table and its agents, verified on every read; a reader opens
no symlink, FIFO or device; a build writes into a new directory beside ``DIR`` under a lock
and swaps it in, and refuses a ``DIR`` holding files it did not write.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import tempfile
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..core.display import one_line
from ..core.errors import ResourceRefusal, SpecError
from ..core.exact import count_text
from ..core.scheduling import Runner
from ..core.signing import user_key
from ..core.version import code_fingerprint
from ..spec.model import Spec
from ..spec.parse import parse_spec
from ..theory.design import Design, design
from .offset_patterns import offset_spans, pattern_seconds, realizable_patterns
from .pattern_table import (
    MEMORY_LIMIT,
    TIME_LIMIT_S,
)
from .store_files import (
    FORMAT,
    _arrays,
    _design_json,
    _zarr,
    build_lock,
    check_target,
    chunk_sha256,
    create_plain_array,
    integration_record,
    is_store,
    local_abstraction,
    remove_build,
    remove_stale_builds,
    spec_digest,
    spec_sections,
    swap_in,
    table_key,
    write_plain_array,
    write_plain_chunk,
)
from .store_finish import check_counts, finish_attrs, take_batch, task_refusals
from .store_read import Store, open_store, trust_store
from .store_worker import same_code, stop_build, task_environment
from .transys import _signature

__all__ = [
    "build_store",
    "open_store",
    "trust_store",
    "is_store",
    "Store",
    "StoreBuild",
    "FORMAT",
    "CHUNK",
]

CHUNK = 65_536  #: rows per zarr chunk (and per task of the general engine)


# -- the work of one task (runs in process or on any Dask worker) -------------------------
_WORKER: dict[str, tuple[Spec, Design]] = {}
_CHECKED: set[tuple] = set()  # (spec sha256, a client's sections) found equal here


SPEC_FILE = ".spec.toml"  #: the spec text beside a store being built (read by the tasks)


def _load(job: dict[str, Any]) -> tuple[Spec, Design]:
    """Parse and design once per process (a worker keeps it for its later tasks).  A job
    names the spec by its sha256 and the build directory holding its text
    (:data:`SPEC_FILE`) and network arrays, written once by the client (a job does not
    carry the text: 1,000 jobs of a 1,000-agent spec were 100 MB to serialize)."""
    key = job["spec_sha256"]
    same_code(job["code"])  # a worker of another symabs refuses
    if key not in _WORKER:
        from .store_read import _plain, _RawArray

        base = Path(job["build"])
        text = (base / SPEC_FILE).read_text(encoding="utf-8")
        arrays = None
        if job["network"]:
            got = []
            for name in ("indptr", "indices"):
                meta = json.loads((base / "network" / name / "zarr.json").read_text())
                if not _plain(meta):
                    raise SpecError("--store", str(base), f"network/{name} is not plain")
                got.append(np.asarray(_RawArray(str(base), f"network/{name}", meta)[:]))
            arrays = (got[0], got[1])
        if spec_digest(text, arrays) != key:
            raise SpecError("--store", str(base), "the spec beside the build changed")
        spec = parse_spec(text, source="<store>", network_arrays=arrays)
        _WORKER.clear()
        _CHECKED.clear()
        _WORKER[key] = (spec, design(spec))
    if "sections" in job:  # planning and grouping: the client's Spec is its text's (once)
        seen = (key, tuple(sorted(job["sections"].items())))
        if seen not in _CHECKED:
            _same_sections(job["sections"], _WORKER[key][0])
            _CHECKED.add(seen)
    return _WORKER[key]


def build_task(job: dict[str, Any]) -> dict[str, Any]:
    """Build one table (or one chunk of configurations) and write it into the store."""
    t0 = time.perf_counter()
    spec, D = _load(job)
    ab = local_abstraction(spec, D, job["agent"])
    key = job["key"]
    if job["kind"] == "patterns":
        budget = job.get("budget", 1.0)
        try:  # refused when it starts (e.g. its counts' columns, pattern_table._refuse_counts)
            pt = ab.patterns(time_limit_s=TIME_LIMIT_S * budget)
        except ResourceRefusal as exc:
            if not job.get("skip_refused"):
                raise
            why = str(exc.for_budget("--budget", budget))
            return {"table": job["table"], "refused": why, "files": [], "sha256": {}}
        ch = _chunk_rows(job["shape"][0])
        for name, a in (("delta", pt.delta), ("eps", pt.eps)):  # zarr's files, not its overhead
            write_plain_array(job["store"], f"tables/{job['table']}/{name}", a, ch)
        tr, dr, bl = pt.count_transitions()
        eps_max = pt.eps_max
        sums = {
            name: {
                str(c): chunk_sha256(key, name, c, a[c * ch : (c + 1) * ch])
                for c in range(-(-len(a) // ch))
            }
            for name, a in (("delta", pt.delta), ("eps", pt.eps))
        }
    else:
        from ..model.cells import ball_cells

        s, e = job["rows"]
        ctr, eps = ab.endpoints(ab.configurations(np.arange(s, e)))
        base, ch = Path(job["store"]) / "tables" / job["table"], _chunk_rows(job["shape"][0])
        write_plain_chunk(base / "center", s // ch, ctr, ch)  # the same bytes if run again
        write_plain_chunk(base / "eps", s // ch, eps, ch)
        ins, out = ball_cells(ab.grid, ctr, ab.radius_for(eps)).totals()
        tr, dr, bl = int(ins.sum()), int(out.sum()), int(np.count_nonzero(ins == 0))
        eps_max = float(np.max(eps, initial=0.0))
        c = s // CHUNK  # a job is one chunk (_jobs)
        sums = {n: {str(c): chunk_sha256(key, n, c, a)} for n, a in (("center", ctr), ("eps", eps))}
    return {
        "files": _written(job["store"], job["table"], sums),
        "sha256": sums,
        "table": job["table"],
        "transitions": int(tr),
        "dropped": int(dr),
        "blocking": int(bl),
        "eps_max": eps_max,
        "seconds": time.perf_counter() - t0,
    }


BATCH_ROWS = 65_536  #: at most this many rows of small pattern tables in one task
SHARE = 2  #: with w workers, a batch takes at most 1/(SHARE w) of the rows left
MIN_BATCH_ROWS = 4_096  #: no batch smaller than this (per-task overhead)


def build_batch(batch: dict[str, Any]) -> list[dict[str, Any]]:
    """Several small tables in one task (:func:`build_task` each): a 1,000-agent ring has
    1,000 tables of about 1,000 rows, whose per-task overhead (scheduling, results) was
    about as large as their work.  On a Dask worker it runs as in a plain process
    (:func:`symabs.engine.store_worker.task_environment`)."""
    with task_environment():
        return [build_task(job) for job in batch["jobs"]]


def _batches(jobs: list[dict[str, Any]], workers: int = 1) -> list[dict[str, Any]]:
    """Consecutive jobs grouped up to a batch size (a larger job alone): at most
    :data:`BATCH_ROWS` rows; with several ``workers`` at most a 1/(:data:`SHARE` workers)
    share of the rows not yet batched (and at least :data:`MIN_BATCH_ROWS`), so that the
    batches shrink towards the end and the last ones leave no worker idle for long
    (guided self-scheduling: a 1,000-table ring is 28 batches of 60 tables down to 2; in
    equal batches of 42 tables a worker waited up to one batch, about 0.25 s)."""
    left = sum(_job_rows(j) for j in jobs)
    out: list[dict[str, Any]] = []
    rows = size = 0
    for job in jobs:
        n = _job_rows(job)
        if not out or rows + n > size:
            size = BATCH_ROWS
            if workers > 1:
                size = min(size, max(MIN_BATCH_ROWS, -(-left // (SHARE * workers))))
            out.append({"jobs": []})
            rows = 0
        out[-1]["jobs"].append(job)
        rows += n
        left -= n
    return out


def _job_rows(job: dict[str, Any]) -> int:
    return job["shape"][0] if job["kind"] == "patterns" else job["rows"][1] - job["rows"][0]


# -- planning the build -------------------------------------------------------------------
@dataclasses.dataclass
class StoreBuild:
    """What :func:`build_store` did: the tables, their agents and counts, and the time."""

    path: str
    tables: list[dict[str, Any]]
    seconds: float
    scheduler: str
    refused: dict[str, str] = dataclasses.field(default_factory=dict)

    def __repr__(self) -> str:
        agents = sum(len(t["agents"]) for t in self.tables)
        parts = [self.path, f"{len(self.tables)} tables", f"{agents:,} agents"]
        return one_line("StoreBuild", [*parts, f"{len(self.refused):,} refused"])

    def to_json(self) -> dict[str, Any]:
        return {
            "store": self.path,
            "scheduler": self.scheduler,
            "seconds": round(self.seconds, 3),
            "tables": len(self.tables),
            "agents": sum(len(t["agents"]) for t in self.tables),
            "transitions": sum(t["transitions"] for t in self.tables),
            "shared": [t["agents"] for t in self.tables if len(t["agents"]) > 1],
            "refused": self.refused,
            "details": self.tables,
        }


PLAN_AGENTS = 64  #: agents per planning task


def plan_task(job: dict[str, Any]) -> list[dict[str, Any]]:
    """The table entries of ``job["agents"]`` (each agent's members, kind, size, the number
    of its symmetries) and the signature of its reference IVP up to renaming
    (:func:`symabs.engine.transys._signature`), on whichever worker runs it."""
    with task_environment():
        return _plan_entries(job)


def _plan_entries(job: dict[str, Any]) -> list[dict[str, Any]]:
    spec, D = _load(job)
    D.required_grid()  # no grid (it would not fit): why, before any agent
    out = []
    for i in job["agents"]:
        ab = local_abstraction(spec, D, i)
        entry: dict[str, Any] = {
            "members": list(ab.order),
            "dimension": ab.grid.dimension,
            "kind": "patterns" if ab.use_patterns else "configurations",
        }
        if ab.use_patterns:
            spans, shift = offset_spans(ab.grid.counts, ab.n_members)
            entry["spans"], entry["rows"], entry["shift"] = spans, math.prod(spans), shift
            entry["realizable"] = realizable_patterns(ab.grid.counts, ab.n_members)
        else:
            entry["rows"] = ab.n_configurations()
        entry["integration"] = integration_record(ab)
        sig = _signature(ab)
        out.append({"agent": i, "sig": sig, "symmetries": len(ab.symmetries), "entry": entry})
    return out


def _plan_jobs(
    ref: dict[str, Any], agents: Sequence[str], workers: int = 1
) -> list[dict[str, Any]]:
    """The planning tasks' jobs: :data:`PLAN_AGENTS` agents each, fewer when that leaves a
    worker without two of them (a worker's first task imports symabs and parses the spec:
    a worker given none had its first batch wait for that)."""
    size = (
        min(PLAN_AGENTS, max(1, -(-len(agents) // (2 * workers)))) if workers > 1 else PLAN_AGENTS
    )
    return [{**ref, "agents": list(agents[k : k + size])} for k in range(0, len(agents), size)]


def _group(
    found: list[dict[str, Any]], skip_refused: bool, budget: float = 1.0
) -> tuple[list[dict[str, Any]], dict[str, str]]:
    """One entry per distinct table (its agents, members, kind and size) from the planning
    tasks' entries ``found``, and the agents whose table is refused (over the engine's
    limits, the time limit times ``budget``) when ``skip_refused``.  Agents with equal
    signatures share one table (:func:`symabs.engine.transys.shared_groups`' rule)."""
    groups: dict[Any, list[dict[str, Any]]] = {}
    for r in found:
        groups.setdefault(r["sig"] if r["sig"] is not None else ("single", r["agent"]), []).append(
            r
        )
    out: list[dict[str, Any]] = []
    refused: dict[str, str] = {}
    for rs in groups.values():
        group = [r["agent"] for r in rs]
        entry = {"table": str(len(out)), "agents": group, **rs[0]["entry"]}
        entry = {k: entry[k] for k in ("table", "agents", *rs[0]["entry"])}
        try:
            _refuse_early(entry, group, rs[0]["symmetries"], budget)
        except ResourceRefusal as exc:
            if not skip_refused:
                raise
            refused.update({a: str(exc.for_budget("--budget", budget)) for a in group})
            continue
        out.append(entry)
    return out, refused


def _same_sections(want: dict[str, str], spec: Spec) -> None:
    """Refuse (SpecError naming the section) a build whose Spec object says something its
    text does not (:func:`~symabs.engine.store_files.spec_sections`: the client sends its
    object's, the tasks compare them with the spec they parsed from the text; e.g.
    ``dataclasses.replace(spec, design=...)``): the store keeps the text,
    and every table, the design and a reader's checks follow it."""
    got = spec_sections(spec)
    differ = sorted(k for k in set(want) | set(got) if want.get(k) != got.get(k))
    if differ:
        raise SpecError(
            differ[0],
            "a Spec object whose sections differ from its text",
            f"a store is built from the spec's text (Spec.text), and this Spec's "
            f"[{'], ['.join(differ)}] {'differs' if len(differ) == 1 else 'differ'} from "
            "what its text says; build from a Spec whose text describes it (parse_spec(text) "
            "or Spec.from_dict(d))",
        )


def group_task(job: dict[str, Any], *found: list[dict[str, Any]]) -> dict[str, Any]:
    """The build's plan from the planning tasks' results ``found`` (:func:`_group`), the
    general engine's arrays created in the store (:func:`_create_tables`), and the build's
    batches (:func:`_batches` for ``job["workers"]``).  ``job`` is a planning job's
    reference (the spec's sha256, the build directory) with the store, ``budget``,
    ``skip_refused`` and ``workers``; on a cluster this task runs on a worker and the
    first batches wait for it there (:func:`_submit`)."""
    D = _load(job)[1]  # its sections checked too: a worker may have the text's spec cached
    plan, refused = _group([r for rs in found for r in rs], job["skip_refused"], job["budget"])
    _create_tables(job["store"], plan)
    ref = {k: job[k] for k in ("spec_sha256", "build", "network", "code")}
    jobs = _jobs(job["store"], {**ref, "skip_refused": job["skip_refused"]}, plan, job["budget"])
    design_json = _design_json(D)  # the design the tasks use
    batches = _batches(jobs, job["workers"])
    return {"plan": plan, "refused": refused, "batches": batches, "design": design_json}


def batch_task(k: int, grouped: dict[str, Any]) -> list[dict[str, Any]]:
    """Batch ``k`` of the build's batches (:func:`group_task`'s), none when there are
    fewer (:func:`_submit` submits the first batches before their number is known).  On a
    cluster every batch is this task, given the grouping's future: a worker holds the
    grouping already, so a batch's task carries two numbers, not its jobs."""
    batches = grouped["batches"]
    return build_batch(batches[k]) if k < len(batches) else []


def summary_task(grouped: dict[str, Any]) -> dict[str, Any]:
    """What the client needs of :func:`group_task`'s result: the plan, the refusals, the
    design and the number of batches (not the batches' jobs: the workers have them)."""
    return {
        **{k: grouped[k] for k in ("plan", "refused", "design")},
        "batches": len(grouped["batches"]),
    }


#: batches per worker thread submitted with the plan, before the client has it
AHEAD_PER_THREAD = 2


def _submit(
    runner: Runner, plan_jobs: list[dict[str, Any]], group: dict[str, Any]
) -> tuple[Any, Any, Any, list[Any]] | None:
    """On a cluster: the planning tasks, :func:`group_task` (depending on them) and the
    first :data:`AHEAD_PER_THREAD` batches per worker thread (:func:`batch_task`,
    depending on it, each bound to its worker: a task depending on one result would run
    where that result is) submitted at once, so that no worker waits between the plan and
    the build for the client's round trip (0.2-0.3 s of a build of 1,000 tables when the
    client grouped the plan itself).  The client derives no design: the workers' (parsed
    from the spec text the store keeps) comes back with the plan, so a build derives it
    once per process that plans, not once more in the client.  Elsewhere None:
    :func:`_collect` runs the rounds one after the other, the same tasks."""
    client = runner.client
    if client is None:
        return None
    plans = client.map(plan_task, plan_jobs, pure=False)
    grouped_f = client.submit(group_task, group, *plans, pure=False)
    slots = [w for w, n in client.nthreads().items() for _ in range(n)] * AHEAD_PER_THREAD
    first = [
        client.submit(batch_task, k, grouped_f, workers=[w], allow_other_workers=True, pure=False)
        for k, w in enumerate(slots)
    ]
    # first on its worker: queued behind that worker's batches, the summary (and with it
    # the client's submission of the later batches) waited for two of them (0.7-1.5 s),
    # and the other worker ran out of batches for 0.12-0.15 s
    summary_f = client.submit(summary_task, grouped_f, pure=False, priority=1)
    return client, grouped_f, summary_f, first


def _collect(
    runner: Runner,
    submitted: tuple[Any, Any, Any, list[Any]] | None,
    plan_jobs: list[dict[str, Any]],
    group: dict[str, Any],
    progress: Callable[[float], None] | None,
    key: bytes,
) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    """:func:`group_task`'s result (on a cluster :func:`summary_task`'s) and the tables'
    results, each batch's chunk files checked and its chunks signed with ``key`` as it
    arrives (:func:`symabs.engine.store_finish.take_batch`).  On a cluster the later
    batches are submitted as soon as the client has the plan, while the first ones run."""

    def take(grouped: dict[str, Any]) -> Callable[[list[dict[str, Any]]], None]:
        tables = {t["table"]: t for t in grouped["plan"]}
        sha, tmp, final = group["spec_sha256"], group["store"], group["final"]
        return lambda rs: take_batch(rs, tables, sha, key, tmp, final)

    if submitted is None:
        grouped = group_task(group, *runner.run(plan_task, plan_jobs))
        done, taken = runner.run(build_batch, grouped["batches"], progress), take(grouped)
        for rs in done:
            taken(rs)
        return grouped, [r for rs in done for r in rs]
    from distributed import as_completed

    client, grouped_f, summary_f, futures = submitted
    results: list[dict[str, Any]] = []
    try:  # a planning task's error, or a refusal, is raised here
        grouped = summary_f.result()
        futures = futures + [
            client.submit(batch_task, k, grouped_f, pure=False)
            for k in range(len(futures), grouped["batches"])
        ]
        taken = take(grouped)
        # the build's own client's loop: by default as_completed takes the loop of the
        # process's newest Client, and a user's Client closed meanwhile lost its notices
        # (the build waited for ever: review rsb)
        arriving = as_completed(futures, loop=client.loop, with_results=True)
        for k, (_, rs) in enumerate(arriving, 1):
            if isinstance(rs, BaseException):  # a cancelled future's error, as its result
                raise rs
            taken(rs)
            results += rs
            if progress:
                progress(k / len(futures))
    except BaseException:
        if client.status == "running":  # else no scheduler reaches the workers any more
            stop_build(client, futures)  # no batch writes into the build directory once removed
        raise
    return grouped, results


def _rounds(
    runner: Runner,
    plan_jobs: list[dict[str, Any]],
    group: dict[str, Any],
    progress: Callable[[float], None] | None,
    key: bytes,
) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    """The build's tasks (:func:`_submit`, :func:`_collect`); a cluster that went away
    meanwhile (its scheduler lost, or a task whose workers kept dying) is a
    :class:`~symabs.core.scheduling.WorkersLost` naming ``--scheduler`` (exit 2), not the
    ``distributed`` error it arrived as (docs/cluster.md, "When the cluster goes away")."""
    try:
        return _collect(runner, _submit(runner, plan_jobs, group), plan_jobs, group, progress, key)
    except Exception as exc:
        if (lost := runner.lost(exc)) is not None:
            raise lost from exc
        raise


def _refuse_early(
    entry: dict[str, Any], group: list[str], symmetries: int, budget: float = 1.0
) -> None:
    """The engine's own limits (:data:`symabs.engine.pattern_table.MEMORY_LIMIT`, ``TIME_LIMIT_S`` times
    ``budget`` at the estimate :func:`symabs.engine.offset_patterns.pattern_seconds`), checked before
    the store is created."""
    rows, n = int(entry["rows"]), entry["dimension"]
    what = f"the table of agent {group[0]} ({count_text(rows)} {entry['kind']})"
    if rows * (n + 1) * 8 * 4 > MEMORY_LIMIT:
        raise ResourceRefusal(what, rows * (n + 1) * 8 * 4, MEMORY_LIMIT)
    est = pattern_seconds(rows, symmetries, n, entry.get("realizable"))
    if entry["kind"] == "patterns" and est > TIME_LIMIT_S * budget:
        raise ResourceRefusal.time(what, est, TIME_LIMIT_S * budget)


def _create(path: str, spec: Spec) -> tuple[Any, dict[str, Any]]:
    """The store's group, its network arrays and the spec text beside it (removed before
    the swap), and what every job carries instead of the spec: its sha256 and this path."""
    zarr = _zarr()
    root = zarr.open_group(path, mode="w")
    arrays = _arrays(spec)
    if arrays is not None:
        for name, a in zip(("indptr", "indices"), arrays, strict=True):
            a = np.asarray(a, dtype="<i8")
            root.create_array(f"network/{name}", data=a, compressors=None)
    root.create_group("tables")
    (Path(path) / SPEC_FILE).write_text(spec.text, encoding="utf-8")
    sha = spec_digest(spec.text, arrays)
    ref = {"spec_sha256": sha, "build": path, "network": arrays is not None}
    return root, {**ref, "code": code_fingerprint()}


def _create_tables(store: str, plan: list[dict[str, Any]]) -> None:
    """The arrays of the general engine's tables, plain little-endian float64 with NaN as
    the fill value (a chunk never written never reads as data), written a chunk per task
    (:func:`build_task`).  Made again by a :func:`group_task` that Dask runs again after
    its worker died, they are the same files, and the chunks the first batches wrote stay
    (:func:`symabs.engine.store_files.create_plain_array`)."""
    for t in plan:  # a pattern table's task creates its own arrays (in parallel)
        if t["kind"] != "patterns":
            rows, ch = int(t["rows"]), _chunk_rows(int(t["rows"]))
            name = f"tables/{t['table']}"
            create_plain_array(store, f"{name}/center", (rows, t["dimension"]), ch)
            create_plain_array(store, f"{name}/eps", (rows,), ch)


def _written(store: str, table: str, sums: dict[str, dict[str, str]]) -> list[str]:
    """The chunk files a task wrote (paths relative to the store), each checked to exist
    on the task's side: the task's own completeness check."""
    out = []
    for name, by in sums.items():
        for c in by:
            rel = f"tables/{table}/{name}/c/{c}" + ("/0" if name != "eps" else "")
            if not os.path.isfile(os.path.join(store, rel)):
                raise SpecError("--store", store, f"{rel} was not written by its task")
            out.append(rel)
    return out


def _chunk_rows(rows: int) -> int:
    """Rows per chunk of a table of ``rows`` rows."""
    return min(CHUNK, max(int(rows), 1))


def _jobs(
    path: str, ref: dict[str, Any], plan: list[dict[str, Any]], budget: float = 1.0
) -> list[dict[str, Any]]:
    sha = ref["spec_sha256"]
    base = {**ref, "store": path, "budget": budget}
    jobs = []
    for t in plan:
        job = {
            **base,
            "key": table_key(sha, t),
            "agent": t["agents"][0],
            "table": t["table"],
            "kind": t["kind"],
            "shape": (int(t["rows"]), t["dimension"]),
        }
        if t["kind"] == "patterns":
            jobs.append(job)
        else:
            rows = t["rows"]
            jobs += [{**job, "rows": (s, min(s + CHUNK, rows))} for s in range(0, rows, CHUNK)]
    return jobs


def build_store(
    spec: Spec,
    path: str | Path,
    *,
    agents: Sequence[str] | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    progress: Callable[[float], None] | None = None,
    budget: float = 1.0,
) -> StoreBuild:
    """Build TS_i of ``agents`` (default: every agent) into the zarr store at ``path``.

    With ``agents`` omitted, an agent whose table is over the engine's limits (the time
    limit multiplied by ``budget``, as ``table --budget F``) is left out and listed in
    ``refused`` with the estimate (Post_i stays available on the fly); a requested agent
    over the limits is refused (:class:`~symabs.core.errors.ResourceRefusal`).

    Examples
    --------
    Section 6 (m = 2): agents 1 and 3 share one pattern table of 87^2 = 7,569 offsets.

    >>> import tempfile, os
    >>> from symabs.spec.parse import load_spec
    >>> d = tempfile.mkdtemp()
    >>> b = build_store(load_spec("examples/paper_section6.toml"), os.path.join(d, "s6.zarr"),
    ...                 agents=["1", "3"])
    >>> b.to_json()["shared"], b.tables[0]["rows"]
    ([['1', '3']], 7569)
    """
    t0 = time.perf_counter()
    key = user_key()  # the store is signed: no key, no build (before any work)
    spec.require("bounds", "design")
    if spec.system is None or spec.system.workspace is None:
        raise SpecError("system.workspace", None, "a store of TS_i needs a workspace grid")
    every = agents is None
    agents = list(spec.agents) if agents is None else list(agents)
    final = Path(path).resolve()  # workers resolve it too: absolute
    with build_lock(final):
        check_target(final)
        remove_stale_builds(final)  # a killed build's directory: no build uses it (the lock)
        runner = Runner(workers, scheduler)  # an unreachable scheduler fails before any output
        tmp = None
        try:  # built into a new directory beside it, then swapped in whole
            tmp = tempfile.mkdtemp(prefix=f".{final.name}.building-", dir=final.parent)
            root, ref = _create(tmp, spec)
            ref["sections"] = spec_sections(spec)  # checked against the text's by the tasks
            group = {**ref, "store": tmp, "final": str(final), "budget": budget}
            group.update(skip_refused=every, workers=runner.parallelism())
            plan_jobs = _plan_jobs(ref, agents, group["workers"])
            grouped, results = _rounds(runner, plan_jobs, group, progress, key)
            plan, refused, results = task_refusals(grouped, results)
            check_counts(plan, results, str(final), _chunk_rows)
            finish_attrs(root, spec, grouped["design"], plan, refused, results, key, _chunk_rows)
            os.unlink(Path(tmp) / SPEC_FILE)  # not part of the store
            swap_in(Path(tmp), final)
        finally:  # only what this build wrote is removed
            runner.close()
            if tmp is not None:
                remove_build(Path(tmp))
    return StoreBuild(str(final), plan, time.perf_counter() - t0, runner.name, refused)
