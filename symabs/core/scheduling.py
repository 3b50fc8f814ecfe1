"""Where independent tasks run: in process, on Dask's local process pool, or on a running
``distributed`` cluster (the store builds of :mod:`symabs.engine.store`, the sweeps of
:mod:`symabs.apps.study`).

A task is a module-level function and a job of plain data (spec text, numbers, numpy arrays):
workers import the function from an installed ``symabs`` and parse the spec themselves, so
nothing but data crosses the wire.  Results come back in job order whatever the scheduler.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from .errors import ResourceRefusal, SpecError

__all__ = [
    "Runner",
    "Background",
    "WorkersLost",
    "cores",
    "connect",
    "lost_cluster",
    "no_workers_patience",
    "CONNECT_TIMEOUT_S",
    "NO_WORKERS_S",
]


CONNECT_TIMEOUT_S = 10.0  #: seconds a --scheduler has to answer as a Dask scheduler
#: Seconds a command waits on a ``--scheduler`` that has no worker (all gone, or none joined
#: yet) before it gives up (:class:`WorkersLost`); ``SYMABS_NO_WORKERS_S`` sets another
#: (workers queued by a batch system may take longer to join).
NO_WORKERS_S = 300.0


class WorkersLost(SpecError):
    """The workers of ``--scheduler ADDRESS`` (or ``--workers N``) went away while they ran a
    command's tasks: the connection to the scheduler was lost (it stopped or restarted, or
    the network failed), Dask gave up a task whose workers kept dying (``KilledWorker``), or
    a process of the local pool died (killed: out of memory?).

    Neither bad input nor a defect of symabs, and no verdict: it is reported as the code
    reports the other resources that go missing -- a scheduler that does not answer at the
    start (:func:`connect`, a :class:`~symabs.core.errors.SpecError` naming ``--scheduler``)
    and a background child killed by SIGKILL (:class:`Background`, a
    :class:`~symabs.core.errors.ResourceRefusal`): a :class:`~symabs.core.errors.SymabsError`
    naming the flag and its value, so the CLI exits 2 with one line, after the command's
    ``finally`` blocks removed its partial files.  Exit 4 is a defect of symabs, and 3 an
    unknown verdict: a lost cluster is neither (docs/cluster.md, "When the cluster goes
    away").

    Examples
    --------
    >>> e = WorkersLost("--scheduler", "tcp://127.0.0.1:8786", "the scheduler went away")
    >>> e.field, e.value, isinstance(e, SpecError)
    ('--scheduler', 'tcp://127.0.0.1:8786', True)
    """


#: a future cancelled for this reason: the client lost its scheduler (distributed's words)
_CONNECTION_LOST = "scheduler-connection-lost"


def lost_cluster(client: Any, address: object, exc: BaseException) -> WorkersLost | None:
    """The :class:`WorkersLost` that ``exc``, raised while ``client`` waited for the tasks of
    a cluster at ``address``, means, or None when it means something else (a task's own
    error, a signal): a future cancelled because the client lost its scheduler, a closed
    comm (``CommClosedError``), any error once the client is no longer connected, or
    ``KilledWorker``.  A task's own ``OSError`` on a connected client is the task's."""
    if not isinstance(exc, Exception) or client is None:
        return None
    from distributed import KilledWorker
    from distributed.comm.core import CommClosedError

    if isinstance(exc, KilledWorker):
        n = exc.allowed_failures + 1
        why = (
            f"{n} worker{'s' if n > 1 else ''} died running task {exc.task!r}, and Dask gave "
            f"it up (distributed.scheduler.allowed-failures = {exc.allowed_failures}): "
            "killed, out of memory, or crashed (then a defect: please report it)?"
        )
        return WorkersLost("--scheduler", address, f"{why}; nothing of the build is kept")
    gone = getattr(exc, "reason", None) == _CONNECTION_LOST or isinstance(exc, CommClosedError)
    if not gone and getattr(client, "status", "running") in ("running", "newly-created"):
        return None
    return WorkersLost(
        "--scheduler",
        address,
        "the connection to the scheduler was lost while it ran the tasks (it stopped or "
        "restarted, or the network failed); nothing of the work is kept: run the command "
        "again once the cluster is up",
    )


def connect(address: str, timeout: float = CONNECT_TIMEOUT_S) -> Any:
    """A ``distributed.Client`` of the scheduler at ``address``, made in a daemon thread with
    a hard deadline: a peer that accepts and stays silent, or answers with anything but
    Dask's protocol, is a :class:`~symabs.core.errors.SpecError` naming ``--scheduler``
    (exit 2), never a hang or a traceback."""
    import gc
    import threading

    from distributed import Client

    box: dict[str, Any] = {}
    gave_up = threading.Event()

    def make() -> None:
        try:
            client = Client(address, timeout=f"{timeout}s", set_as_default=False)
        except BaseException as exc:  # any answer that is not Dask's
            box["error"] = " ".join(f"{type(exc).__name__}: {exc}".split())[:200]
        else:
            if gave_up.is_set():  # made after the deadline: nobody will close it
                client.close()
            else:
                box["client"] = client
            return
        # the half-made Client of the failed constructor is finalized here, in this thread:
        # finalized later by the collector inside the next Client's LoopRunner.start, it takes
        # a lock that code already holds and the process hangs (seen in the test suite)
        gc.collect()

    th = threading.Thread(target=make, daemon=True, name="symabs-connect")
    th.start()
    th.join(timeout + 2.0)
    if th.is_alive():
        gave_up.set()
        raise SpecError(
            "--scheduler",
            address,
            f"no answer as a Dask scheduler within {timeout:g} s (is it one, and reachable?)",
        )
    if "error" in box:
        raise SpecError("--scheduler", address, f"cannot connect ({box['error']})") from None
    return box["client"]


def no_workers_patience() -> float:
    """:data:`NO_WORKERS_S`, or ``SYMABS_NO_WORKERS_S`` when set: a number of seconds > 0
    (else a :class:`~symabs.core.errors.SpecError` naming the variable; never ``eval``).

    Examples
    --------
    >>> no_workers_patience() > 0
    True
    """
    import math
    import os

    text = os.environ.get("SYMABS_NO_WORKERS_S")
    if text is None:
        return NO_WORKERS_S
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and value > 0):
        raise SpecError("SYMABS_NO_WORKERS_S", text, "must be a finite number of seconds > 0")
    return value


class _NoWorkersWatch:
    """While a command waits on the futures ``futures()`` of ``runner``'s cluster: a daemon
    thread asks the scheduler for its workers every ``poll`` s, and after ``patience`` s
    with none (all gone, or none ever joined) it records a :class:`WorkersLost` on the
    runner (:meth:`Runner.lost` gives it) and cancels the futures, so that the wait ends
    (review rsbf, critical: the command waited for ever and said nothing).  A question
    the scheduler does not answer is asked again at the next poll (a connection lost for
    good ends the wait itself: :func:`lost_cluster`)."""

    def __init__(self, runner: Runner, futures: Callable[[], list], poll: float = 1.0) -> None:
        import threading

        self.runner, self.futures, self.poll = runner, futures, poll
        self.patience = no_workers_patience()
        self.done = threading.Event()
        self.thread = threading.Thread(target=self.watch, daemon=True, name="symabs-no-workers")

    def __enter__(self) -> _NoWorkersWatch:
        self.runner.starved = None  # a former watch's finding is not this wait's
        self.thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.done.set()
        self.thread.join(5.0)

    def watch(self) -> None:
        import time

        client, since = self.runner.client, None
        assert client is not None  # a watch: only on a cluster
        while not self.done.wait(self.poll):
            try:
                threads: int | None = sum(client.nthreads().values())
            except Exception:  # noqa: BLE001 - no answer this time: asked again (review
                threads = None  # rlead M1: one failed question ended the watch for good)
            if self.done.is_set():  # the wait ended while the question ran (rlead M2)
                return
            now = time.monotonic()
            if threads is not None:
                since = None if threads else (now if since is None else since)
            if since is not None and now - since >= self.patience:
                self.runner.starved = WorkersLost(
                    "--scheduler",
                    self.runner.scheduler,
                    f"the scheduler has had no worker for {self.patience:g} s (all gone, or "
                    "none joined; SYMABS_NO_WORKERS_S sets how long to wait); nothing of the "
                    "work is kept: run the command again once the cluster has workers",
                )
                try:
                    client.cancel(self.futures())
                except Exception:  # noqa: BLE001 - the wait ends with the connection then
                    pass
                return


def _need(module: str, value: object) -> None:
    import importlib.util

    if importlib.util.find_spec(module) is None:
        flag = "--scheduler" if module == "distributed" else "--workers"
        raise SpecError(flag, value, f"needs {module}: pip install 'symabs[dist]'")


class Runner:
    """Where the tasks run; a cluster is connected to at construction (before any output
    is created), so that an unreachable ``--scheduler`` fails first."""

    def __init__(self, workers: int | None, scheduler: str | None) -> None:
        self.workers, self.scheduler, self.client = workers, scheduler, None
        self.starved: WorkersLost | None = None  # set by a watch (:meth:`watching`)
        if scheduler is not None or (workers is not None and workers > 1):
            _need("distributed" if scheduler is not None else "dask", scheduler or workers)
        if scheduler is not None:
            no_workers_patience()  # a bad SYMABS_NO_WORKERS_S is refused before anything runs
            self.client = connect(scheduler)

    @property
    def name(self) -> str:
        if self.client is not None:
            return f"distributed {self.scheduler}"
        if self.workers is not None and self.workers > 1:
            return f"dask processes x{self.workers}"
        return "in process"

    def parallelism(self) -> int:
        """Tasks that run at once: the cluster's worker threads, the local process pool's
        processes, or 1 in process."""
        if self.client is not None:
            try:
                return max(1, sum(self.client.nthreads().values()))
            except Exception:  # noqa: BLE001 - a cluster that does not say: assume 2
                return 2
        return self.workers if self.workers is not None and self.workers > 1 else 1

    def run(self, fn: Callable[[Any], Any], jobs: list, progress=None) -> list:
        if self.client is not None:
            try:
                return self._on_cluster(fn, jobs, progress)
            except Exception as exc:
                if (lost := self.lost(exc)) is not None:
                    raise lost from exc
                raise
        if self.workers is not None and self.workers > 1:
            return self._in_pool(fn, jobs)
        out = []
        for k, j in enumerate(jobs, 1):
            out.append(fn(j))
            if progress:
                progress(k / len(jobs))
        return out

    def lost(self, exc: BaseException) -> WorkersLost | None:
        """What ``exc``, raised while this runner's cluster ran tasks, says when it means
        the cluster went away: its workers all gone for too long (:meth:`watching`), or
        :func:`lost_cluster`; else None."""
        if self.starved is not None and isinstance(exc, Exception):
            return self.starved
        return lost_cluster(self.client, self.scheduler, exc)

    def watching(self, futures: Callable[[], list]) -> Any:
        """A context in which a cluster without any worker for :func:`no_workers_patience`
        seconds ends the wait on ``futures()`` (cancelled), and :meth:`lost` then gives the
        :class:`WorkersLost` that says so."""
        return _NoWorkersWatch(self, futures)

    def _on_cluster(self, fn: Callable[[Any], Any], jobs: list, progress=None) -> list:
        from distributed import as_completed

        client = self.client
        assert client is not None  # run: only with a cluster
        futures = client.map(fn, jobs, pure=False)
        with self.watching(lambda: futures):
            for k, fut in enumerate(as_completed(futures, loop=client.loop), 1):
                fut.result()  # raises the task's error here
                if progress:
                    progress(k / len(jobs))
            return [f.result() for f in futures]

    def _in_pool(self, fn: Callable[[Any], Any], jobs: list) -> list:
        """The jobs on Dask's local process pool, on a pool of our own (Dask's, made as
        ``dask.multiprocessing.get`` makes it), so that an exception here -- the command's
        SIGTERM or SIGINT, or a task's error -- kills its processes before it leaves: Dask's
        own pool waits for every running task (a table build of minutes after a SIGTERM),
        and the caller removes the build's directory only once nothing writes into it.  Its
        processes die with this one (``PR_SET_PDEATHSIG``: a SIGKILL of the command left a
        worker building), take one task at a time, and read Dask's ``pool``,
        ``num_workers`` and ``multiprocessing.initializer`` settings no more."""
        import os
        from concurrent.futures import ProcessPoolExecutor
        from concurrent.futures.process import BrokenProcessPool
        from functools import partial

        import dask
        from dask.multiprocessing import get_context, initialize_worker_process

        if os.environ.get("PYTHONHASHSEED") in (None, "0"):  # as dask.multiprocessing.get
            os.environ["PYTHONHASHSEED"] = "6640"
        init = partial(initialize_worker_process, user_initializer=_die_with_parent)
        pool = ProcessPoolExecutor(self.workers, mp_context=get_context(), initializer=init)
        tasks = [dask.delayed(fn, pure=False)(j) for j in jobs]
        try:  # one task at a time: Dask's batches of 6 ran 2 to 6 jobs in one process
            return list(dask.compute(*tasks, scheduler="processes", pool=pool, chunksize=1))
        except BrokenProcessPool as exc:  # a process died (SIGKILL: out of memory?)
            _kill_pool(pool)
            raise WorkersLost(
                "--workers",
                self.workers,
                "a process of the local pool died while it ran a task (killed: out of "
                "memory? or crashed: then a defect, please report it); nothing of the work "
                "is kept",
            ) from exc
        except BaseException:
            _kill_pool(pool)
            raise
        finally:
            pool.shutdown(wait=True, cancel_futures=True)

    def close(self) -> None:
        """Close the cluster's client.  One that lost its scheduler is closed at once and
        quietly: its reconnection, cancelled by the close, is not logged as a traceback
        beneath the command's one-line error (:class:`WorkersLost`)."""
        if self.client is None:
            return
        if self.client.status == "running":
            self.client.close()
            return
        import contextlib
        import logging

        names = ("distributed.client", "distributed.utils")
        levels = {n: logging.getLogger(n).level for n in names}
        try:  # nothing it raises replaces the command's error (it runs in a ``finally``)
            for n in names:
                logging.getLogger(n).setLevel(logging.CRITICAL)
            with contextlib.suppress(Exception):
                self.client.close(timeout=2)
        finally:
            for n, level in levels.items():
                logging.getLogger(n).setLevel(level)


def _kill_pool(pool: Any) -> None:
    """Terminate a ProcessPoolExecutor's processes and wait for them (Python 3.14's
    ``terminate_workers``; before it, the processes the executor keeps)."""
    stop = getattr(pool, "terminate_workers", None)
    if stop is not None:
        stop()
        return
    procs = list((getattr(pool, "_processes", None) or {}).values())
    for p in procs:
        if p.is_alive():
            p.terminate()
    for p in procs:
        p.join(10.0)


def cores() -> int:
    """CPUs this process may run on."""
    import os

    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


class Background:
    """``fn(arg)`` (a module-level function of plain data) computed in a forked child process
    while the caller goes on, or in process when there is one core or no ``fork``.

    The work must be deterministic: :meth:`result` gives what ``fn(arg)`` gives in process:
    the child's result, or the error it raised, raised here once (with the child's traceback
    as its cause; an error that cannot be pickled arrives as a RuntimeError with its type,
    message and traceback).  The work is redone in process only when the child was lost
    without a word (it died, or its result could not be pickled); a child killed by SIGKILL
    (the kernel's out-of-memory killer, most likely) is a
    :class:`~symabs.core.errors.ResourceRefusal` instead, since the caller, which holds its own
    memory, would not fare better; a MemoryError while receiving is raised.  :meth:`cancel`
    kills the child (``result`` does too, and so does garbage collection).  The child dies
    with its parent (Linux ``PR_SET_PDEATHSIG``: create the Background from the thread that
    waits for it), takes the default SIGTERM action whatever the parent installed, and reads
    nothing from the parent.  Inside a daemonic process (a pool worker), which may not have
    children, the work runs in process.
    """

    def __init__(self, fn: Callable[[Any], Any], arg: Any, parallel: bool = True) -> None:
        import multiprocessing
        import os
        import weakref

        self.fn, self.arg, self.proc, self.conn = fn, arg, None, None
        self._outcome: tuple[str, Any] | None = None
        if not (parallel and cores() >= 2 and "fork" in multiprocessing.get_all_start_methods()):
            return
        if multiprocessing.current_process().daemon:
            return
        ctx = multiprocessing.get_context("fork")
        recv, send = ctx.Pipe(duplex=False)
        try:
            proc = ctx.Process(target=_child, args=(fn, arg, send, recv, os.getpid()), daemon=True)
            proc.start()
        except (OSError, AssertionError, RuntimeError):  # no child could be started
            recv.close()
        else:
            self.proc, self.conn = proc, recv
            weakref.finalize(self, _kill, proc, recv)
        send.close()  # the parent keeps the reading end only: a dead child means EOF

    @property
    def forked(self) -> bool:
        return self.proc is not None

    def result(self) -> Any:
        if self._outcome is None:
            self._outcome = self._receive()
        kind, value = self._outcome
        if kind == "error":
            raise value
        return value

    def _receive(self) -> tuple[str, Any]:
        if self.proc is None:
            return "ok", self.fn(self.arg)
        try:
            kind, value = self.conn.recv()  # type: ignore[union-attr]
        except MemoryError:
            self.cancel()
            raise
        except (EOFError, OSError):  # the child died without a word
            self.proc.join(5)
            code = self.proc.exitcode
            self.cancel()
            if code == -9:
                raise ResourceRefusal(
                    "the background work (its process was killed: out of memory?)",
                    0,
                    0,
                    "refusing to redo the background work: its process was killed by "
                    "SIGKILL (the out-of-memory killer?)",
                ) from None
            return "ok", self.fn(self.arg)
        except Exception:
            self.cancel()
            return "ok", self.fn(self.arg)
        self.cancel()
        if kind == "error":
            value, text = value
            value.__cause__ = _RemoteTraceback(text)
            return "error", value
        if kind == "lost":  # the child's answer could not be pickled
            return "ok", self.fn(self.arg)
        return "ok", value

    def cancel(self) -> None:
        if self.proc is not None:
            _kill(self.proc, self.conn)
        self.proc, self.conn = None, None


class _RemoteTraceback(Exception):
    """The traceback of an error raised in a :class:`Background` child (its ``__cause__``)."""

    def __init__(self, text: str) -> None:
        super().__init__(text)
        self.text = text

    def __str__(self) -> str:
        return f"\n(in the background child)\n{self.text}"


def _kill(proc: Any, conn: Any) -> None:
    """End a child that has nothing to clean up (SIGKILL) and reap it."""
    if proc.is_alive():
        proc.kill()
    proc.join(5)
    if conn is not None:
        conn.close()


def _child(fn: Callable[[Any], Any], arg: Any, send: Any, recv: Any, parent: int) -> None:
    """The body of :class:`Background`'s child: dies with the parent, sends one message."""
    import os
    import signal
    import sys

    recv.close()
    signal.signal(signal.SIGTERM, signal.SIG_DFL)  # the parent's handler is not ours
    _die_with_parent()
    if os.getppid() != parent:  # the parent died before prctl took effect
        os._exit(1)
    try:
        msg: tuple[str, Any] = ("ok", fn(arg))
    except BaseException as exc:
        msg = ("error", _portable(exc))
    try:
        send.send(msg)
    except Exception:
        send.send(("lost", None))
    finally:
        send.close()
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(0)  # no atexit handlers of the parent's copy


def _portable(exc: BaseException) -> tuple[BaseException, str]:
    """The error and its traceback text, the error replaced by a RuntimeError naming it when
    it does not survive pickling."""
    import pickle
    import traceback

    text = "".join(traceback.format_exception(exc))
    try:
        pickle.loads(pickle.dumps(exc))
    except Exception:
        exc = RuntimeError(f"{type(exc).__module__}.{type(exc).__qualname__}: {exc}")
    return exc, text


def _die_with_parent() -> None:
    """Linux: SIGKILL this process when its parent dies (prctl PR_SET_PDEATHSIG)."""
    import ctypes
    import signal

    try:
        libc = ctypes.CDLL("libc.so.6", use_errno=True)
        libc.prctl(1, int(signal.SIGKILL))  # PR_SET_PDEATHSIG = 1
    except (OSError, AttributeError):  # not glibc Linux: the parent's cancel() still ends it
        pass
