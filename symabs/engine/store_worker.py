"""What a store build's task sets up on a Dask worker (:mod:`symabs.engine.store`), so that
a table costs there what it costs in process (docs/cluster.md, "How fast").

Two things a ``distributed`` worker has and a plain process has not made a table's task
about 8 % slower there (the 1,000-table ring: 5.7-6.2 ms a table on a worker, 5.3-5.45 ms
in process; both removed: 5.3-5.5 ms):

* the worker's statistical profiler (``distributed.worker.profile``), which takes the GIL
  every 10 ms in the worker's event loop to walk the task thread's stack;
* the nanny's malloc setting: it starts each worker with ``MALLOC_TRIM_THRESHOLD_=65536``
  (``distributed.nanny.pre-spawn-environ``), and a glibc with any threshold set keeps its
  mmap threshold fixed at 128 KiB, so every larger numpy temporary is a fresh ``mmap``
  whose pages fault in and a ``munmap`` when freed; a plain process raises the threshold as
  it frees such blocks (glibc's dynamic threshold, up to 32 MiB) and reuses its heap.

A third is the worker's heap of its own objects (about 110,000 that the garbage collector
tracks: distributed's state, its modules): a full collection walks them all, and a build of
the 1,000-table ring made 1-2 of them on each worker (0.045-0.07 s of CPU each, measured
with ``gc.callbacks``; in process one).  While a symabs task runs, the objects the worker
had before it are frozen (``gc.freeze``: the collector leaves them alone, and the task's own
objects are collected as usual; no full collection during the tasks of that build), and
thawed when it ends (``gc.unfreeze``: back in the oldest generation, collected as before);
objects someone else froze are left as they are.

:func:`task_environment` pauses the profiler, gives malloc a plain process's thresholds and
freezes the worker's objects while a symabs task runs on the worker, and restores all three
when the last such task of the process ends (the next ``free`` then returns the heap's top
to the system, as under the nanny's setting; a ``malloc_trim`` cost 2-3 ms a batch).  All
belong to the whole worker process, so they are changed only on a worker of one thread in
a process of its own (the nanny's: a child process), where no other task runs beside the
symabs task; a worker of several threads, or one in the client's process, runs symabs
tasks as they are.  Nothing else of the worker is changed; in any other process it does
nothing.  :func:`active_tasks` counts the symabs tasks a worker process runs (a failed
build waits for it to reach 0 before it removes its build directory).  The arithmetic is
untouched (the stored arrays are the same bit for bit: ``tests/test_store_cluster.py``).
"""

from __future__ import annotations

import contextlib
import ctypes
import functools
import gc
import os
import sys
import threading
from collections.abc import Iterator
from typing import Any

from ..core.errors import BadArgument
from ..core.version import code_fingerprint

__all__ = [
    "task_environment",
    "active_tasks",
    "same_code",
    "stop_build",
    "PLAIN_MMAP_THRESHOLD",
]

_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3  # mallopt's parameters (glibc malloc.h)
#: the mmap threshold while a task runs: where glibc's dynamic threshold stops growing
#: (DEFAULT_MMAP_THRESHOLD_MAX, 64-bit), the trim threshold twice it (glibc's own rule)
PLAIN_MMAP_THRESHOLD = 32 * 2**20
_GLIBC_MMAP_THRESHOLD = 128 * 1024  # glibc's default, kept fixed once a threshold is set

_LOCK = threading.Lock()
_STATE: dict[str, Any] = {"tasks": 0, "paused": None, "malloc": None}


@contextlib.contextmanager
def task_environment() -> Iterator[None]:
    """Run the body as in a plain process when it runs on a Dask worker (the module's
    docstring); elsewhere do nothing.

    Examples
    --------
    >>> with task_environment():  # not on a worker: nothing changes
    ...     1 + 1
    2
    """
    worker = _current_worker()
    if worker is None:
        yield
        return
    alone = _alone(worker)
    with _LOCK:
        _STATE["tasks"] += 1
        if _STATE["tasks"] == 1 and alone:
            _enter(worker)
    try:
        yield
    except BaseException as exc:  # the kernels stopped by the client (stop_build)
        from ..rigorous.compiled.rk4 import Stopped

        if isinstance(exc, Stopped):  # an Exception for Dask: a BaseException is not one
            raise RuntimeError("the client stopped this build (a SIGTERM or SIGINT)") from exc
        raise
    finally:
        with _LOCK:
            _STATE["tasks"] -= 1
            if _STATE["tasks"] == 0:
                _leave(worker)


def active_tasks() -> int:
    """The symabs tasks (:func:`task_environment` bodies) running in this process now."""
    with _LOCK:
        return int(_STATE["tasks"])


def _alone(worker: Any) -> bool:
    """One thread, in a process of its own -- the nanny's child, which runs one worker and
    nothing else (``worker.nanny`` is its nanny's address) -- so nothing but this task sees
    what :func:`_enter` changes.  A process that is some other multiprocessing child (a job
    runner's, a pool's) may hold several workers of one thread and the client
    (``LocalCluster(processes=False)`` there: review rsb), and is left as it is."""
    import multiprocessing

    state = getattr(worker, "state", None)
    threads = getattr(state, "nthreads", getattr(worker, "nthreads", 0))
    nanny = getattr(worker, "nanny", None)
    return threads == 1 and bool(nanny) and multiprocessing.parent_process() is not None


def _current_worker() -> Any:
    """The ``distributed`` worker running this task, or None."""
    if "distributed" not in sys.modules:  # Dask's process pool, or in process
        return None
    from distributed import get_worker

    try:
        return get_worker()
    except ValueError:  # not inside a worker's task
        return None


def _enter(worker: Any) -> None:
    pc = getattr(worker, "periodic_callbacks", {}).get("profile")
    if pc is not None and pc.is_running():
        worker.loop.add_callback(pc.stop)  # thread-safe: the loop stops it
        _STATE["paused"] = pc
    nanny = _nanny_malloc()
    libc = _libc() if nanny is not None else None
    if libc is not None:
        libc.mallopt(_M_MMAP_THRESHOLD, PLAIN_MMAP_THRESHOLD)
        libc.mallopt(_M_TRIM_THRESHOLD, 2 * PLAIN_MMAP_THRESHOLD)
        _STATE["malloc"] = (libc, nanny)
    if gc.get_freeze_count() == 0:  # nobody else froze objects: ours to thaw
        gc.freeze()
        _STATE["frozen"] = True


def _leave(worker: Any) -> None:
    if _STATE.pop("frozen", False):
        gc.unfreeze()  # back to the oldest generation: collected as before
    pc, _STATE["paused"] = _STATE["paused"], None
    if pc is not None:
        worker.loop.add_callback(pc.start)
    saved, _STATE["malloc"] = _STATE["malloc"], None
    if saved is not None:
        libc, (trim, mmap) = saved
        libc.mallopt(_M_MMAP_THRESHOLD, mmap)
        libc.mallopt(_M_TRIM_THRESHOLD, trim)  # the next free() trims the heap's top again


def _nanny_malloc() -> tuple[int, int] | None:
    """The worker's fixed malloc thresholds (trim, mmap) when its environment sets them
    (the nanny's ``MALLOC_TRIM_THRESHOLD_``), else None: a process without them has glibc's
    dynamic thresholds, which a ``mallopt`` call would switch off."""
    try:
        trim = int(os.environ["MALLOC_TRIM_THRESHOLD_"])
        mmap = int(os.environ.get("MALLOC_MMAP_THRESHOLD_", _GLIBC_MMAP_THRESHOLD))
    except (KeyError, ValueError):
        return None
    if not (0 <= trim < 2**31 and 0 <= mmap < 2**31):  # mallopt takes a C int
        return None
    return trim, mmap


@functools.cache
def _libc() -> Any:
    """glibc (its ``mallopt``), or None on another C library."""
    if not sys.platform.startswith("linux"):
        return None
    try:
        libc = ctypes.CDLL("libc.so.6")
        libc.mallopt.argtypes = [ctypes.c_int, ctypes.c_int]
    except (OSError, AttributeError):  # not glibc
        return None
    return libc


def same_code(client: str) -> None:
    """Refuse a job whose client runs another symabs than this process
    (:func:`symabs.core.version.code_fingerprint`: the version and the sources): a table
    is the code's as much as the spec's, and the store is signed by the client."""
    if client != code_fingerprint():
        raise BadArgument(
            "--scheduler",
            client,
            f"a worker runs symabs {code_fingerprint()}, not the client's: every worker "
            "needs the client's installation (its version and sources; or a source file "
            "changed since the build started)",
        )


def stop_build(client: Any, futures: list[Any], timeout_s: float = 30.0) -> None:
    """Cancel a build's futures, stop the workers' kernels (what the client's SIGTERM or
    SIGINT does in its own process: ``rk4.request_stop``), and wait until no worker runs a
    symabs task any more (:func:`active_tasks`: a cancelled task that already runs ends its
    batch, now at its kernels' next configuration); then lift the stop (``rk4.clear_stop``:
    a worker of a lasting cluster runs the next build).  All of it within ``timeout_s``, in
    a thread of its own: a ``Client.run`` on a frozen worker never returns (review r9: a
    SIGSTOPped worker held the command's cleanup forever); the caller's removal of the build
    directory then proceeds (:func:`symabs.engine.store_files.remove_build`)."""
    import threading
    import time

    from ..rigorous.compiled.rk4 import clear_stop, request_stop

    def stop() -> None:
        with contextlib.suppress(Exception):
            client.cancel(futures)
            client.run(request_stop)
            end = time.monotonic() + timeout_s
            while time.monotonic() < end and any(client.run(active_tasks).values()):
                time.sleep(0.05)
            client.run(clear_stop)

    th = threading.Thread(target=stop, daemon=True, name="symabs-stop-build")
    th.start()
    th.join(timeout_s)
