"""A store build whose cluster goes away, and a task that Dask runs again (issue 27 item 4,
review rsb's findings; docs/cluster.md, "When the cluster goes away").

* A scheduler killed mid-build -- while the tasks plan, or once batches arrive -- is a
  :class:`~symabs.core.scheduling.WorkersLost` naming ``--scheduler`` and its value (exit 2
  with one line from the CLI), never ``CommClosedError`` or a ``TypeError`` from
  ``take_batch`` (exit 4), and nothing of the build is left.
* Every task of a build can run again (a worker that dies after a task makes Dask run it
  again): the store is the same, file for file and byte for byte, as a build where nothing
  ran twice (Definitions 3.4 and 3.16: TS_i's tables are functions of the spec text).

The oracle of "the same store" is written here: every file of the two stores read as bytes
(the root's attributes apart from each table's ``seconds`` and what depends on them: the
digest and its signature).
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from symabs.core.scheduling import WorkersLost
from symabs.engine import store as S
from symabs.engine.store import build_store, open_store
from symabs.spec.generate import ring
from symabs.spec.parse import parse_spec

pytest.importorskip("zarr")
pytest.importorskip("distributed")

from distributed import WorkerPlugin  # noqa: E402


def general(n: int) -> str:
    """A spec of ``n`` agents of the general engine (not translation invariant: sat(-a x_i, 1)
    depends on where x_i is), each its own table (no two have the same reference IVP)."""
    return (
        "[system]\ndimension = 2\nworkspace = [[-2, 2], [-2, 2]]\n[agents]\n"
        + "\n".join(
            f'{k} = {{ neighbors = [], dynamics = "sat(-{100 + k}/100 * x{k}, 1)" }}'
            for k in range(1, n + 1)
        )
        + "\n[bounds]\nM = 2\nL1 = 2\nL2 = 1\nvmax = 1\n[design]\nm = 1\n"
        'lambda_low = "2/5"\nlambda_high = "9/10"\ncbar = "1/2"\n'
    )


GENERAL = general(24)  #: 24 tables: the cluster's batches outlast the grouping's death


def store_files(path: Path) -> dict[str, bytes]:
    """Every file of a store as bytes; the root zarr.json as its attributes without the
    tables' build times, the digest and the signature (which cover those times)."""
    out = {}
    for f in sorted(path.rglob("*")):
        if f.is_file():
            out[str(f.relative_to(path))] = f.read_bytes()
    attrs = json.loads(out.pop("zarr.json"))["attributes"]
    for k in ("digest", "signature"):
        assert attrs.pop(k)
    for t in attrs["tables"]:
        assert t.pop("seconds") >= 0
    out["zarr.json"] = json.dumps(attrs, sort_keys=True).encode()
    return out


def test_store_files_oracle_sees_one_changed_byte(tmp_path) -> None:
    """The oracle itself: a store and its copy are equal; one byte of a chunk changed, or a
    chunk removed, is seen."""
    import shutil

    spec = parse_spec(ring(3, half_width=2))
    build_store(spec, tmp_path / "a.zarr")
    shutil.copytree(tmp_path / "a.zarr", tmp_path / "b.zarr")
    assert store_files(tmp_path / "a.zarr") == store_files(tmp_path / "b.zarr")
    chunk = tmp_path / "b.zarr" / "tables" / "1" / "eps" / "c" / "0"
    data = bytearray(chunk.read_bytes())
    data[3] ^= 1
    chunk.write_bytes(bytes(data))
    assert store_files(tmp_path / "a.zarr") != store_files(tmp_path / "b.zarr")
    chunk.unlink()
    assert store_files(tmp_path / "a.zarr").keys() != store_files(tmp_path / "b.zarr").keys()


@pytest.mark.parametrize("text", [ring(12, half_width=2), general(4)], ids=["patterns", "general"])
def test_every_task_run_again_gives_the_same_store(tmp_path, monkeypatch, text) -> None:
    """In process, each task run twice, and the grouping run again after the first batch
    has written its chunks (what Dask does when the worker holding the grouping dies):
    the store is the one of a build where every task ran once, byte for byte.  Before,
    the general engine's arrays were made by zarr's create_array, which refused the second
    time (ContainsArrayError)."""
    spec = parse_spec(text)
    build_store(spec, tmp_path / "once.zarr")
    real_group, real_batch, real_plan = S.group_task, S.build_batch, S.plan_task
    seen: dict[str, object] = {}

    def group_twice(job, *found):
        seen["group"] = (job, found)
        real_group(job, *found)
        return real_group(job, *found)

    def batch_twice(batch):
        real_batch(batch)
        out = real_batch(batch)
        job, found = seen["group"]
        real_group(job, *found)  # the grouping again, after chunks were written
        return out

    monkeypatch.setattr(S, "group_task", group_twice)
    monkeypatch.setattr(S, "build_batch", batch_twice)
    monkeypatch.setattr(S, "plan_task", lambda job: (real_plan(job), real_plan(job))[1])
    build_store(spec, tmp_path / "twice.zarr")
    assert store_files(tmp_path / "once.zarr") == store_files(tmp_path / "twice.zarr")
    assert open_store(tmp_path / "twice.zarr").tables.keys() == spec.agents.keys()


# -- a scheduler and two workers of their own (processes of dask's CLI) ---------------------
def _dask(what: str) -> list[str]:
    return [sys.executable, "-m", f"distributed.cli.dask_{what}"]


@pytest.fixture
def cli_cluster(tmp_path):
    """``dask scheduler`` and two ``dask worker --nthreads 1`` processes on loopback (the
    scheduler killable on its own); the address and the scheduler's process."""
    from distributed import Client

    file = tmp_path / "scheduler.json"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL, "env": env}
    common = ["--no-dashboard"]
    sched = subprocess.Popen(
        [
            *_dask("scheduler"),
            "--host",
            "127.0.0.1",
            "--port",
            "0",
            "--scheduler-file",
            str(file),
            *common,
        ],
        **quiet,
    )
    procs = [sched]
    try:
        for _ in range(400):
            if file.exists() and file.stat().st_size:
                break
            time.sleep(0.05)
        procs += [
            subprocess.Popen(
                [*_dask("worker"), "--scheduler-file", str(file), "--nthreads", "1", *common],
                **quiet,
            )
            for _ in range(2)
        ]
        address = json.loads(file.read_text())["address"]
        with Client(address, timeout="30s") as c:
            c.wait_for_workers(2, timeout=90)
        yield address, sched
    finally:
        for p in procs:
            p.kill()
        for p in procs:
            p.wait(30)


def _kill(proc: subprocess.Popen) -> None:
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(30)


def _only_the_lock(d: Path, name: str) -> None:
    time.sleep(1.0)  # a batch still running on a worker ends (it finds no build directory)
    left = sorted(p.name for p in d.iterdir() if name in p.name)
    assert left == [f".{name}.lock"], left


@pytest.mark.slow  # a cluster of 3 processes: 8-15 s on the loaded 2-core machine
def test_a_scheduler_killed_while_the_tasks_plan(tmp_path, monkeypatch, cli_cluster) -> None:
    """The scheduler killed right after the build submitted its graph: the error names
    --scheduler, its value and what happened."""
    address, sched = cli_cluster
    real = S._submit

    def submit_then_kill(runner, plan_jobs, group):
        out = real(runner, plan_jobs, group)
        _kill(sched)
        return out

    monkeypatch.setattr(S, "_submit", submit_then_kill)
    t0 = time.monotonic()
    with pytest.raises(WorkersLost) as info:
        build_store(parse_spec(ring(200, half_width=2)), tmp_path / "s.zarr", scheduler=address)
    assert info.value.field == "--scheduler" and info.value.value == address
    assert "connection to the scheduler was lost" in str(info.value)
    assert time.monotonic() - t0 < 60
    _only_the_lock(tmp_path, "s.zarr")


@pytest.mark.slow  # a cluster of 3 processes: 8-15 s on the loaded 2-core machine
def test_a_scheduler_killed_between_batches_is_exit_2_naming_it(
    tmp_path, monkeypatch, capsys, cli_cluster
) -> None:
    """``symabs table SPEC --store DIR --scheduler ADDR`` whose scheduler is killed when the
    first batch has arrived: exit 2 and one line naming --scheduler (before: exit 4, a
    FutureCancelledError passed to take_batch as a batch's results)."""
    from symabs.cli.main import main

    address, sched = cli_cluster
    spec = tmp_path / "ring.toml"
    spec.write_text(ring(200, half_width=2))
    real, calls = S.take_batch, []

    def take_then_kill(*a, **k):
        calls.append(1)
        if len(calls) == 1:
            _kill(sched)
        return real(*a, **k)

    monkeypatch.setattr(S, "take_batch", take_then_kill)
    code = main(
        ["table", str(spec), "--store", str(tmp_path / "s.zarr"), "--scheduler", address, "--quiet"]
    )
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2, err
    assert err[-1].startswith("symabs table: error: --scheduler: the connection to the sched")
    assert err[-1].endswith(f"got {address!r}") and len(err) == 1, err
    _only_the_lock(tmp_path, "s.zarr")


class _DieAfter(WorkerPlugin):
    """A worker plugin: the first worker to finish a task whose key starts with ``prefix``
    SIGKILLs itself at once (its nanny starts another), once per ``marker`` file."""

    name = "symabs-test-die-after"

    def __init__(self, prefix: str, marker: str) -> None:
        self.prefix, self.marker = prefix, marker

    def transition(self, key, start, finish, **kwargs) -> None:
        if finish == "memory" and str(key).startswith(self.prefix):
            try:
                os.close(os.open(self.marker, os.O_CREAT | os.O_EXCL | os.O_WRONLY))
            except FileExistsError:
                return
            os.kill(os.getpid(), signal.SIGKILL)


@pytest.mark.slow  # a cluster of 2 nanny-managed workers, one killed: 10-20 s
def test_a_worker_killed_right_after_the_grouping_gives_the_same_store(tmp_path) -> None:
    """The worker that ran group_task SIGKILLed as the task finishes (a worker plugin):
    Dask runs the grouping again on a worker, which makes the general engine's arrays
    again (ContainsArrayError before), and the store is the in-process one, byte for byte."""

    spec = parse_spec(GENERAL)
    build_store(spec, tmp_path / "in.zarr")
    marker = tmp_path / "killed"
    with _two_workers_with(_DieAfter("group_task", str(marker))) as lc:
        build_store(spec, tmp_path / "lc.zarr", scheduler=lc.scheduler_address)
    assert marker.exists()  # a worker died after the grouping
    assert store_files(tmp_path / "in.zarr") == store_files(tmp_path / "lc.zarr")


@contextlib.contextmanager
def _two_workers_with(plugin):
    """A LocalCluster of two nanny-managed one-thread worker processes with the worker
    plugin ``plugin`` registered (this module pickled by value, so the workers have it)."""
    import cloudpickle
    from distributed import Client, LocalCluster

    cloudpickle.register_pickle_by_value(sys.modules[__name__])
    try:
        with (
            LocalCluster(
                n_workers=2,
                threads_per_worker=1,
                processes=True,
                host="127.0.0.1",
                dashboard_address=None,
            ) as lc,
            Client(lc) as c,
        ):
            c.register_plugin(plugin)
            yield lc
    finally:
        cloudpickle.unregister_pickle_by_value(sys.modules[__name__])


class _DieRunning(WorkerPlugin):
    """A worker plugin: a worker SIGKILLs itself whenever it starts a task whose key starts
    with ``prefix``."""

    name = "symabs-test-die-running"

    def __init__(self, prefix: str) -> None:
        self.prefix = prefix

    def transition(self, key, start, finish, **kwargs) -> None:
        if finish == "executing" and str(key).startswith(self.prefix):
            os.kill(os.getpid(), signal.SIGKILL)


@pytest.mark.slow  # a cluster of 2 nanny-managed workers, one killed: 8-15 s
def test_a_task_whose_worker_dies_every_time_is_workers_lost(tmp_path) -> None:
    """Every worker that starts a batch dies (SIGKILL); with Dask's allowed-failures at 0 the
    scheduler gives the batch up (KilledWorker, exit 4 before): the error names --scheduler,
    says what happened, and nothing of the build is left."""
    import dask

    spec = parse_spec(ring(20, half_width=2))
    with (
        dask.config.set({"distributed.scheduler.allowed-failures": 0}),
        _two_workers_with(_DieRunning("batch_task")) as lc,
        pytest.raises(WorkersLost) as info,
    ):
        build_store(spec, tmp_path / "k.zarr", scheduler=lc.scheduler_address)
    assert info.value.field == "--scheduler" and info.value.value == lc.scheduler_address
    assert "1 worker died running task" in str(info.value), info.value
    _only_the_lock(tmp_path, "k.zarr")


def _die(_job: object) -> None:
    os.kill(os.getpid(), signal.SIGKILL)


def test_a_process_of_the_local_pool_killed_is_workers_lost() -> None:
    """``--workers N``: a pool process killed (SIGKILL: the out-of-memory killer) is
    WorkersLost naming --workers (a BrokenProcessPool traceback, exit 4, before)."""
    pytest.importorskip("dask")
    from symabs.core.scheduling import Runner

    with pytest.raises(WorkersLost) as info:
        Runner(2, None).run(_die, [1, 2])
    assert info.value.field == "--workers" and info.value.value == 2
    assert "died" in str(info.value)


def _slow_square(x: int) -> int:
    time.sleep(0.5)
    return x * x


@pytest.mark.slow  # a cluster of 3 processes: 8-15 s on the loaded 2-core machine
def test_the_runner_of_a_sweep_whose_scheduler_is_killed_is_workers_lost(cli_cluster) -> None:
    """``symabs study --scheduler`` runs its points through Runner.run: a scheduler killed
    while they run is WorkersLost naming --scheduler (a FutureCancelledError, exit 4,
    before), and a connected runner's results come back in job order."""
    import threading

    from symabs.core.scheduling import Runner

    address, sched = cli_cluster
    runner = Runner(None, address)
    try:
        assert runner.run(_slow_square, [3, 1, 2]) == [9, 1, 4]
        killer = threading.Timer(0.7, _kill, (sched,))
        killer.start()
        with pytest.raises(WorkersLost) as info:
            runner.run(_slow_square, list(range(40)))
        killer.join()
    finally:
        runner.close()
    assert info.value.field == "--scheduler" and info.value.value == address


@contextlib.contextmanager
def _no_workers():
    """A scheduler (in this process) with no worker."""
    from distributed import LocalCluster

    with LocalCluster(n_workers=0, processes=True, host="127.0.0.1", dashboard_address=None) as lc:
        yield lc.scheduler_address


@pytest.mark.slow  # a scheduler and a wait of the patience: 4-8 s
def test_a_scheduler_without_workers_is_workers_lost_not_a_hang(tmp_path, monkeypatch) -> None:
    """A scheduler whose workers are all gone (or never joined) while the scheduler stays:
    the build and a sweep's runner waited for ever and said nothing (review rsbf,
    critical). After ``SYMABS_NO_WORKERS_S`` seconds without a worker they are WorkersLost
    naming --scheduler, and nothing of the build is left but its lock."""
    from symabs.core.scheduling import Runner

    monkeypatch.setenv("SYMABS_NO_WORKERS_S", "1.5")
    with _no_workers() as address:
        t = time.monotonic()
        with pytest.raises(WorkersLost) as info:
            build_store(parse_spec(ring(6, half_width=2)), tmp_path / "n.zarr", scheduler=address)
        assert time.monotonic() - t < 60
        assert info.value.field == "--scheduler" and info.value.value == address
        assert "no worker for 1.5 s" in str(info.value)
        _only_the_lock(tmp_path, "n.zarr")
        runner = Runner(None, address)
        try:
            with pytest.raises(WorkersLost, match="no worker for 1.5 s"):
                runner.run(_slow_square, [1, 2])
        finally:
            runner.close()


@pytest.mark.parametrize("text", ["0", "-3", "nan", "inf", "5 minutes", "__import__('os')"])
def test_a_bad_no_workers_patience_is_refused_naming_it(monkeypatch, text) -> None:
    from symabs.core.errors import SpecError
    from symabs.core.scheduling import no_workers_patience

    monkeypatch.setenv("SYMABS_NO_WORKERS_S", text)
    with pytest.raises(SpecError) as info:
        no_workers_patience()
    assert info.value.field == "SYMABS_NO_WORKERS_S" and info.value.value == text


def test_the_no_workers_patience_is_read_from_the_environment(monkeypatch) -> None:
    from symabs.core.scheduling import NO_WORKERS_S, no_workers_patience

    monkeypatch.delenv("SYMABS_NO_WORKERS_S", raising=False)
    assert no_workers_patience() == NO_WORKERS_S == 300.0
    monkeypatch.setenv("SYMABS_NO_WORKERS_S", "2.5")
    assert no_workers_patience() == 2.5


def test_a_chunk_written_again_is_replaced_whole(tmp_path, monkeypatch) -> None:
    """``write_plain_chunk`` writes a temporary file and renames it over the chunk (review
    rsbf M1): written twice it is the same bytes and no temporary file is left; a second
    copy that dies while writing (here: its write raises half-way) leaves the finished
    chunk as it was, where the in-place rewrite left it empty."""
    from symabs.engine.store_files import write_plain_chunk

    arr = tmp_path / "a"
    (arr / "c").mkdir(parents=True)
    block = np.arange(12.0).reshape(6, 2)
    write_plain_chunk(arr, 0, block, 8)
    chunk = arr / "c" / "0" / "0"
    first = chunk.read_bytes()
    assert len(first) == 8 * 2 * 8
    write_plain_chunk(arr, 0, block, 8)
    assert chunk.read_bytes() == first
    assert sorted(p.name for p in (arr / "c" / "0").iterdir()) == ["0"]

    import symabs.engine.store_files as F

    real_fdopen, real_replace = os.fdopen, os.replace

    class _Half:  # a file whose write stops half-way: the worker killed mid-write
        def __init__(self, f):
            self.f = f

        def __enter__(self):
            return self

        def __exit__(self, *a):
            self.f.close()

        def write(self, data):
            self.f.write(data[: len(data) // 2])
            raise KeyboardInterrupt

    monkeypatch.setattr(F.os, "fdopen", lambda fd, mode: _Half(real_fdopen(fd, mode)))
    with pytest.raises(KeyboardInterrupt):
        write_plain_chunk(arr, 0, block, 8)
    assert chunk.read_bytes() == first
    monkeypatch.setattr(F.os, "fdopen", real_fdopen)

    def killed(*a):
        raise KeyboardInterrupt  # killed after the write, before the rename

    monkeypatch.setattr(F.os, "replace", killed)
    with pytest.raises(KeyboardInterrupt):
        write_plain_chunk(arr, 0, block * 2, 8)
    monkeypatch.setattr(F.os, "replace", real_replace)
    assert chunk.read_bytes() == first
    assert sorted(p.name for p in (arr / "c" / "0").iterdir()) == ["0"]  # no temporary left
    mode = chunk.stat().st_mode & 0o777
    umask = os.umask(0)
    os.umask(umask)
    assert mode == 0o666 & ~umask  # the mode a plain write gives, not mkstemp's 0600


class _FakeClient:
    """A client whose scheduler answers ``nthreads`` from ``answers`` (an exception is
    raised), then with no worker; ``delay`` seconds per question."""

    def __init__(self, answers, delay: float = 0.0) -> None:
        self.answers, self.delay, self.cancelled = list(answers), delay, []

    def nthreads(self):
        time.sleep(self.delay)
        a = self.answers.pop(0) if self.answers else {}
        if isinstance(a, BaseException):
            raise a
        return a

    def cancel(self, futures) -> None:
        self.cancelled.append(list(futures))


def _fake_runner(client):
    from symabs.core.scheduling import Runner

    runner = Runner(None, None)
    runner.client, runner.scheduler = client, "tcp://127.0.0.1:1"
    return runner


def test_a_failed_question_does_not_end_the_watch(monkeypatch) -> None:
    """One question the scheduler did not answer (a timeout) is asked again: the watch
    still finds the workers gone (review rlead M1: it ended the watch, and the wait hung)."""
    from symabs.core.scheduling import _NoWorkersWatch

    monkeypatch.setenv("SYMABS_NO_WORKERS_S", "0.2")
    client = _FakeClient([TimeoutError("slow"), {"w": 1}, TimeoutError("slow")])
    runner = _fake_runner(client)
    with _NoWorkersWatch(runner, lambda: ["f"], poll=0.02) as w:
        w.thread.join(10)
    assert client.cancelled == [["f"]]
    assert runner.lost(RuntimeError("x")) is runner.starved is not None
    assert "no worker for 0.2 s" in str(runner.starved)


def test_a_watch_ended_during_its_question_finds_nothing(monkeypatch) -> None:
    """The wait ended while the watch's question ran: nothing is cancelled or recorded
    afterwards, and a next watch starts with no former finding (review rlead M2)."""
    from symabs.core.scheduling import _NoWorkersWatch

    monkeypatch.setenv("SYMABS_NO_WORKERS_S", "0.01")
    client = _FakeClient([], delay=0.3)
    runner = _fake_runner(client)
    with _NoWorkersWatch(runner, lambda: ["done"], poll=0.01) as w:
        time.sleep(0.05)  # the first question is under way
    w.thread.join(10)
    assert client.cancelled == [] and runner.starved is None
    runner.starved = WorkersLost("--scheduler", "x", "an old finding")
    with _NoWorkersWatch(runner, lambda: [], poll=5.0):
        assert runner.starved is None
    assert runner.lost(RuntimeError("a task's own error")) is None


def test_a_bad_no_workers_patience_is_refused_before_connecting(monkeypatch) -> None:
    """``SYMABS_NO_WORKERS_S`` is checked when the runner is made, before the connection and
    before any task is submitted (review rlead L4: it was read when a wait started)."""
    from symabs.core.errors import SpecError
    from symabs.core.scheduling import Runner

    monkeypatch.setenv("SYMABS_NO_WORKERS_S", "abc")
    with pytest.raises(SpecError) as info:
        Runner(None, "tcp://127.0.0.1:1")  # never reached: no connection is tried
    assert info.value.field == "SYMABS_NO_WORKERS_S"
