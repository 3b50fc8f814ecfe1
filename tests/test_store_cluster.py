"""The store build on a ``distributed`` cluster (issue 27 item 4, docs/cluster.md): the
plan, the grouping and the build's batches submitted as one graph
(:func:`symabs.engine.store._submit`), and a task that runs on a worker as in a plain
process (:func:`symabs.engine.store_worker.task_environment`).

The oracle is the in-process build (the same tasks run one after the other): every path
writes the same arrays bit for bit (Definitions 3.4 and 3.16: TS_i of each agent over its
m-neighbour set; agents with the same reference IVP up to renaming share one table).
"""

from __future__ import annotations

import time

import pytest
from test_store import NON_INVARIANT, _same_bits

from symabs.core.errors import ResourceRefusal, SpecError
from symabs.engine import store as S
from symabs.engine.store import build_store, open_store
from symabs.spec.generate import ring
from symabs.spec.parse import load_spec, parse_spec

pytest.importorskip("zarr")
pytest.importorskip("distributed")


def test_shared_tables_on_a_cluster_are_bit_for_bit(tmp_path, local_cluster) -> None:
    """A homogeneous ring: every agent has the same reference IVP up to renaming, so the
    grouping task (run on a worker) gives one table of all 8 agents, as in process."""
    spec = parse_spec(ring(8, heterogeneous=False, half_width=2))
    a = build_store(spec, tmp_path / "in.zarr")
    b = build_store(spec, tmp_path / "lc.zarr", scheduler=local_cluster.scheduler_address)
    assert [t["agents"] for t in b.tables] == [[str(k) for k in range(1, 9)]]
    assert b.tables == [{**t, "seconds": b.tables[0]["seconds"]} for t in a.tables]
    _same_bits(tmp_path / "in.zarr", tmp_path / "lc.zarr")


@pytest.mark.slow  # 7.4 s on this 2-core machine (issue 27 item 5: the not-slow suite)
def test_more_batches_than_submitted_ahead(tmp_path, local_cluster) -> None:
    """40 tables of 1,089 rows are 10 guided batches on 2 workers, more than the 4
    submitted with the plan (AHEAD_PER_THREAD per worker thread): the rest are submitted
    once the client has the plan, and every table is written once, bit for bit."""
    spec = parse_spec(ring(40, half_width=2))
    jobs = [{"kind": "patterns", "shape": (1089, 2)}] * 40
    assert len(S._batches(jobs, 2)) > 2 * S.AHEAD_PER_THREAD
    build_store(spec, tmp_path / "in.zarr")
    b = build_store(spec, tmp_path / "lc.zarr", scheduler=local_cluster.scheduler_address)
    assert sorted(int(t["table"]) for t in b.tables) == list(range(40))
    _same_bits(tmp_path / "in.zarr", tmp_path / "lc.zarr")


def test_general_engine_tables_on_a_cluster(tmp_path, local_cluster) -> None:
    """A non-translation-invariant agent (the general engine): the grouping task creates
    its arrays in the store on a worker, a batch writes its chunk, and the counts and the
    arrays are the in-process build's."""
    spec = parse_spec(NON_INVARIANT)
    a = build_store(spec, tmp_path / "in.zarr")
    b = build_store(spec, tmp_path / "lc.zarr", scheduler=local_cluster.scheduler_address)
    assert b.tables[0]["kind"] == "configurations"
    for k in ("transitions", "dropped", "blocking", "eps_max"):
        assert a.tables[0][k] == b.tables[0][k], k
    _same_bits(tmp_path / "in.zarr", tmp_path / "lc.zarr")


def test_a_refusal_on_a_cluster_writes_nothing(tmp_path, local_cluster) -> None:
    """Section 6's agent 4 asked for alone with a tenth of the time budget: the grouping
    task (on a worker) refuses it with the estimate and the --budget that would allow it,
    the client raises that refusal, and nothing is written."""
    spec = load_spec("examples/paper_section6.toml")
    addr = local_cluster.scheduler_address
    with pytest.raises(ResourceRefusal, match="57,289,761"):
        build_store(spec, tmp_path / "x.zarr", agents=["4"], scheduler=addr, budget=0.1)
    assert sorted(p.name for p in tmp_path.iterdir()) == [".x.zarr.lock"]
    b = build_store(spec, tmp_path / "y.zarr", scheduler=addr, budget=0.1)  # every agent
    assert set(b.refused) == {"4"} and "--budget" in b.refused["4"]
    assert open_store(tmp_path / "y.zarr").tables["1"]["rows"] == 87 * 87


def test_a_spec_without_a_grid_is_refused_on_a_cluster(tmp_path, local_cluster) -> None:
    """The design is the workers' (it comes back with the plan); a spec without a workspace
    grid is refused by the client first, naming system.workspace, before anything (the
    build's lock file included) is written."""
    text = NON_INVARIANT.replace("workspace = [[-2, 2], [-2, 2]]\n", "")
    spec = parse_spec(text)
    addr = local_cluster.scheduler_address
    for kw in ({}, {"scheduler": addr}):
        with pytest.raises(SpecError, match="system.workspace.*workspace grid"):
            build_store(spec, tmp_path / "g.zarr", **kw)
        assert sorted(p.name for p in tmp_path.iterdir()) == []


def test_a_grid_that_would_not_fit_is_refused_saying_why(tmp_path, local_cluster) -> None:
    """The workers derive the design: a grid over the limit is refused by the planning tasks
    with the design's reason (its size and the limit), in process and on a cluster, and only
    the lock file is left."""
    big = "workspace = [[-1e12, 1e12], [-1e12, 1e12]]"
    spec = parse_spec(NON_INVARIANT.replace("workspace = [[-2, 2], [-2, 2]]", big))
    for kw in ({}, {"scheduler": local_cluster.scheduler_address}):
        with pytest.raises(ResourceRefusal, match=r"design.dmax: .*above the limit of 1.00e\+12"):
            build_store(spec, tmp_path / "g.zarr", **kw)
        assert sorted(p.name for p in tmp_path.iterdir()) == [".g.zarr.lock"]


def test_a_design_error_of_the_workers_reaches_the_client_whole(tmp_path, local_cluster) -> None:
    """The design is derived only in the tasks: a spec whose design breaks a hypothesis
    (Theorem 5.1 applies and cbar is missing, time:tbar) raises the same error, its label
    and field intact, in process and on a cluster, and only the lock file is left."""
    from symabs.core.errors import HypothesisViolation

    text = "\n".join(ln for ln in ring(6, half_width=2).splitlines() if not ln.startswith("cbar"))
    spec = parse_spec(text)
    for kw in ({}, {"scheduler": local_cluster.scheduler_address}):
        with pytest.raises(HypothesisViolation, match=r"cbar.*\(time:tbar\)") as got:
            build_store(spec, tmp_path / "g.zarr", **kw)
        assert (got.value.label, got.value.field) == ("time:tbar", "design.cbar")
        assert sorted(p.name for p in tmp_path.iterdir()) == [".g.zarr.lock"]


def test_a_spec_object_that_is_not_its_text_is_refused_on_a_cluster(tmp_path, local_cluster):
    """The tasks parse the text the store keeps and compare its sections with the client's
    Spec object (tests/test_store_spec_text.py in process): refused, naming the section."""
    import dataclasses
    from fractions import Fraction

    spec = parse_spec(ring(6, half_width=2))
    odd = dataclasses.replace(spec, design=dataclasses.replace(spec.design, dt=Fraction(1, 20)))
    with pytest.raises(SpecError, match=r"^design: .*\[design\] differs"):
        build_store(odd, tmp_path / "g.zarr", scheduler=local_cluster.scheduler_address)
    assert sorted(p.name for p in tmp_path.iterdir()) == [".g.zarr.lock"]


def _inside_and_after(pause: float) -> dict[str, object]:
    """On a worker: the profiler, malloc and garbage collector state inside a
    task_environment and after (the frozen objects: gc.get_freeze_count)."""
    import gc

    from distributed import get_worker

    from symabs.engine import store_worker as W

    pc = get_worker().periodic_callbacks["profile"]
    before = pc.is_running()
    with W.task_environment():
        time.sleep(pause)  # the loop stops the profiler
        inside = (pc.is_running(), W._STATE["malloc"] is not None, W._STATE["tasks"])
        frozen = gc.get_freeze_count() > 0
    time.sleep(pause)
    after = (pc.is_running(), W._STATE["tasks"], gc.get_freeze_count())
    return {"before": before, "inside": inside, "frozen": frozen, "after": after}


def _with_objects_frozen_before() -> tuple[int, int, int]:
    """On a worker whose objects someone else froze: the frozen count before, inside and
    after a task_environment (none thawed by it, none added), thawed here."""
    import gc

    from symabs.engine import store_worker as W

    gc.freeze()
    try:
        before = gc.get_freeze_count()
        with W.task_environment():
            inside = gc.get_freeze_count()
        return before, inside, gc.get_freeze_count()
    finally:
        gc.unfreeze()


def test_a_task_runs_on_a_worker_as_in_a_plain_process(local_cluster) -> None:
    """Inside a symabs task the worker's statistical profiler is paused, malloc has a
    plain process's thresholds (the nanny starts workers with MALLOC_TRIM_THRESHOLD_) and
    the objects the worker had before are frozen (gc.freeze: a full collection during the
    task does not walk the worker's own objects again); all three are restored when the
    task ends; in process nothing changes.  Objects someone else froze stay frozen."""
    from distributed import Client

    from symabs.engine import store_worker as W

    with Client(local_cluster.scheduler_address) as c:
        got = c.submit(_inside_and_after, 0.1, pure=False).result()
        theirs = c.submit(_with_objects_frozen_before, pure=False).result()
    want = {"before": True, "inside": (False, True, 1), "frozen": True, "after": (True, 0, 0)}
    assert got == want, got
    before, inside, after = theirs  # none thawed, none added (a frozen object can be freed)
    assert before > 0 and before >= inside >= after > before // 2, theirs
    with W.task_environment():  # not on a worker
        assert W._STATE == {"tasks": 0, "paused": None, "malloc": None}


def test_nanny_malloc_settings_are_read_not_guessed(monkeypatch) -> None:
    """The thresholds restored after a task are the worker's own (its environment's), and
    without MALLOC_TRIM_THRESHOLD_ nothing is set (glibc's dynamic thresholds stay on)."""
    from symabs.engine import store_worker as W

    monkeypatch.delenv("MALLOC_TRIM_THRESHOLD_", raising=False)
    monkeypatch.delenv("MALLOC_MMAP_THRESHOLD_", raising=False)
    assert W._nanny_malloc() is None
    monkeypatch.setenv("MALLOC_TRIM_THRESHOLD_", "65536")
    assert W._nanny_malloc() == (65536, 128 * 1024)
    monkeypatch.setenv("MALLOC_MMAP_THRESHOLD_", "262144")
    assert W._nanny_malloc() == (65536, 262144)
    monkeypatch.setenv("MALLOC_TRIM_THRESHOLD_", "lots")
    assert W._nanny_malloc() is None
    monkeypatch.setenv("MALLOC_TRIM_THRESHOLD_", str(2**31))  # no C int: not touched
    assert W._nanny_malloc() is None


def test_a_worker_of_two_threads_is_left_as_it_is() -> None:
    """On a worker of two threads another task may run beside a symabs task, and the
    profiler and malloc belong to the whole process: nothing is changed there (the task
    is still counted, active_tasks)."""
    from distributed import Client, LocalCluster

    with (
        LocalCluster(
            n_workers=1, threads_per_worker=2, processes=True, dashboard_address=None
        ) as lc,
        Client(lc) as c,
    ):
        got = c.submit(_inside_and_after, 0.1, pure=False).result()
    want = {"before": True, "inside": (True, False, 1), "frozen": False, "after": (True, 0, 0)}
    assert got == want, got


def _in_process_workers_of_a_child(q) -> None:
    """In a spawned child: a LocalCluster(processes=False) of two one-thread workers, and
    what a symabs task sees on one of them."""
    from distributed import Client, LocalCluster

    with (
        LocalCluster(
            n_workers=2, threads_per_worker=1, processes=False, dashboard_address=None
        ) as lc,
        Client(lc) as c,
    ):
        q.put(c.submit(_inside_and_after, 0.1, pure=False).result())


@pytest.mark.slow  # a spawned child that starts a cluster: 5-10 s on the loaded machine
def test_two_workers_in_the_process_of_a_multiprocessing_child_are_left_as_they_are() -> None:
    """A client that is itself a multiprocessing child (a job runner's) with two one-thread
    workers in its own process: a symabs task there freezes nothing and pauses no profiler
    (they belong to the whole process: the client and the other worker; review rsb, low),
    since its worker has no nanny.  Before, the parent-process test alone let it."""
    import multiprocessing

    ctx = multiprocessing.get_context("spawn")
    q = ctx.Queue()
    p = ctx.Process(target=_in_process_workers_of_a_child, args=(q,))
    p.start()
    try:
        got = q.get(timeout=240)
    finally:
        p.join(60)
    want = {"before": True, "inside": (True, False, 1), "frozen": False, "after": (True, 0, 0)}
    assert got == want, got


def test_a_failed_cluster_build_leaves_nothing_behind(tmp_path, monkeypatch) -> None:
    """A table's task that fails mid-build on a cluster: the build raises its error, and
    once it has, nothing of the build is left beside the lock (the batches still running
    when it failed were waited for: store_worker.active_tasks), so nothing partial is
    written (threaded workers share this process's patched build_task)."""
    from distributed import LocalCluster

    real = S.build_task

    def fail_table_30(job):
        if job["table"] == "30":
            time.sleep(0.05)
            raise RuntimeError("injected: the task of table 30 failed")
        return real(job)

    monkeypatch.setattr(S, "build_task", fail_table_30)
    spec = parse_spec(ring(200, half_width=2))
    with LocalCluster(
        n_workers=2, threads_per_worker=1, processes=False, dashboard_address=None
    ) as lc:
        with pytest.raises(RuntimeError, match="table 30"):
            build_store(spec, tmp_path / "x.zarr", scheduler=lc.scheduler_address)
        assert sorted(p.name for p in tmp_path.iterdir()) == [".x.zarr.lock"]


def test_a_task_still_writing_when_the_build_is_removed_leaves_nothing(tmp_path) -> None:
    """The race behind a flaky ``test_a_failed_cluster_build_leaves_nothing_behind`` under
    load: a task that a cluster started as the client stopped the build writes its arrays
    while the client removes the build directory.  ``store_files.remove_build`` renames it first, so the
    task finds no directory (its writes make no missing parent) and stops, and the renamed
    one is removed once its last file is written: nothing is left (a plain ``rmtree`` that
    ignored its errors left the directory with the task's files)."""
    import threading

    import numpy as np

    from symabs.engine.store_files import remove_build, write_plain_array

    build = tmp_path / ".x.zarr.building-test"
    build.mkdir()
    started, stopped = threading.Event(), []

    def late_task() -> None:
        for k in range(100_000):
            try:
                write_plain_array(build, f"t{k}/delta", np.zeros((64, 2)), 16)
            except FileNotFoundError:
                stopped.append(k)
                return
            started.set()

    th = threading.Thread(target=late_task)
    th.start()
    assert started.wait(30)
    remove_build(build)
    th.join(60)
    assert stopped and not th.is_alive()
    assert list(tmp_path.iterdir()) == []


def _other_code() -> None:
    """Make this worker's process look like another installation of symabs."""
    from symabs.core import version

    version.code_fingerprint()
    version._FINGERPRINT[:] = ["0.0-other+sha256:0000000000000000"]


def _own_code() -> None:
    from symabs.core import version

    version._FINGERPRINT.clear()


def test_workers_of_another_symabs_are_refused(tmp_path, local_cluster) -> None:
    """A worker whose symabs is not the client's (another version, or an editable install
    with other sources: ``core.version.code_fingerprint``) would write tables of other code
    under the client's signature; the build is refused naming both, and nothing is left."""
    from distributed import Client

    from symabs.core.errors import BadArgument
    from symabs.core.version import code_fingerprint

    spec = parse_spec(ring(4, half_width=2))
    with Client(local_cluster.scheduler_address) as client:
        client.run(_other_code)
        try:
            with pytest.raises(BadArgument, match="0.0-other") as e:
                build_store(spec, tmp_path / "s.zarr", scheduler=local_cluster.scheduler_address)
        finally:
            client.run(_own_code)
    assert code_fingerprint() in str(e.value) and "--scheduler" in str(e.value)
    assert not (tmp_path / "s.zarr").exists()
    b = build_store(spec, tmp_path / "t.zarr", scheduler=local_cluster.scheduler_address)
    assert b.tables  # the workers restored: the same cluster builds


def _stopped_task() -> None:
    from symabs.engine.store_worker import task_environment
    from symabs.rigorous.compiled.rk4 import Stopped

    with task_environment():
        raise Stopped("the kernels were asked to stop")


def _kernels_stopped() -> bool:
    from symabs.rigorous.compiled import rk4

    return rk4.stop_requested()


def test_a_stopped_task_reaches_dask_as_an_exception_and_the_workers_run_again(local_cluster):
    """Review r8b: the client's SIGTERM now stops its workers' kernels too
    (``store_worker.stop_build``); a task's ``Stopped`` (a BaseException) reaches Dask as a
    RuntimeError, and ``stop_build`` sets the workers' stop, then lifts it (a lasting cluster)."""
    from distributed import Client

    from symabs.engine.store_worker import stop_build

    with Client(local_cluster.scheduler_address) as client:
        with pytest.raises(RuntimeError, match="the client stopped this build"):
            client.submit(_stopped_task, pure=False).result()
        seen: list = []
        real_run = client.run

        def run(fn, *a, **k):  # what stop_build asks of the workers, and their state then
            got = real_run(fn, *a, **k)
            seen.append((fn.__name__, all(real_run(_kernels_stopped).values())))
            return got

        client.run = run
        stop_build(client, [])
        client.run = real_run
        assert ("request_stop", True) in seen and seen[-1] == ("clear_stop", False)
        assert not any(client.run(_kernels_stopped).values())


def _cpu_seconds() -> float:
    return time.process_time()


def test_a_build_finishes_while_another_client_of_the_process_comes_and_goes(
    tmp_path, local_cluster
) -> None:
    """Review rsb (high): a user's own ``distributed.Client``, opened and closed in another
    thread of the process during a build, took the build's completion notices with its
    loop (``as_completed`` without ``loop=`` follows the newest Client) and the build waited
    for ever, on its first build in both of the review's runs.  The build now waits on its
    own client's loop, and its client is not made the process's default."""
    import threading

    from distributed import Client

    spec = parse_spec(ring(60, half_width=2))
    stop, churns = threading.Event(), [0]

    def churn() -> None:
        while not stop.is_set():
            with Client(local_cluster.scheduler_address) as other:
                other.run(_cpu_seconds)
            churns[0] += 1

    th = threading.Thread(target=churn, daemon=True)
    th.start()
    try:
        for k in range(3):
            box: dict = {}

            def build(k: int = k, box: dict = box) -> None:
                box["b"] = build_store(
                    spec, tmp_path / f"s{k}.zarr", scheduler=local_cluster.scheduler_address
                )

            b = threading.Thread(target=build, daemon=True)
            b.start()
            b.join(120)
            assert not b.is_alive(), f"build {k} hung while other clients came and went"
            assert box["b"].tables
    finally:
        stop.set()
        th.join(30)
    assert churns[0] > 0
