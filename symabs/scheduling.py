"""Where independent tasks run: in process, on Dask's local process pool, or on a running
``distributed`` cluster (the store builds of :mod:`symabs.store`, the sweeps of
:mod:`symabs.study`).

A task is a module-level function and a job of plain data (spec text, numbers, numpy arrays):
workers import the function from an installed ``symabs`` and parse the spec themselves, so
nothing but data crosses the wire.  Results come back in job order whatever the scheduler.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from .errors import ResourceRefusal, SpecError

__all__ = ["Runner", "Background", "cores"]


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
        if scheduler is not None or (workers is not None and workers > 1):
            _need("distributed" if scheduler is not None else "dask", scheduler or workers)
        if scheduler is not None:
            from distributed import Client

            try:
                self.client = Client(scheduler, timeout="10s")
            except (OSError, TimeoutError, ValueError) as exc:
                raise SpecError("--scheduler", scheduler, f"cannot connect ({exc})") from None

    @property
    def name(self) -> str:
        if self.client is not None:
            return f"distributed {self.scheduler}"
        if self.workers is not None and self.workers > 1:
            return f"dask processes x{self.workers}"
        return "in process"

    def run(self, fn: Callable[[Any], Any], jobs: list, progress=None) -> list:  # noqa: ANN001
        if self.client is not None:
            from distributed import as_completed

            futures = self.client.map(fn, jobs, pure=False)
            for k, fut in enumerate(as_completed(futures), 1):
                fut.result()  # raises the task's error here
                if progress:
                    progress(k / len(jobs))
            return [f.result() for f in futures]
        if self.workers is not None and self.workers > 1:
            import dask

            tasks = [dask.delayed(fn, pure=False)(j) for j in jobs]
            return list(dask.compute(*tasks, scheduler="processes", num_workers=self.workers))
        out = []
        for k, j in enumerate(jobs, 1):
            out.append(fn(j))
            if progress:
                progress(k / len(jobs))
        return out

    def close(self) -> None:
        if self.client is not None:
            self.client.close()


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
    the child's result, or the error it raised, raised here.  The work is redone in process
    only when the child was lost without a word (it died, or its result could not be
    pickled); a child killed by SIGKILL (the kernel's out-of-memory killer, most likely) is
    a :class:`~symabs.errors.ResourceRefusal` instead, since the caller, which holds its own
    memory, would not fare better.  :meth:`cancel` ends the child (``result`` does too); call
    it on every way out.  The child dies with its parent (Linux ``PR_SET_PDEATHSIG``) and
    reads nothing from it, so it never outlives or blocks the caller.  Inside a daemonic
    process (a pool worker), which may not have children, the work runs in process.
    """

    def __init__(self, fn: Callable[[Any], Any], arg: Any, parallel: bool = True) -> None:
        import multiprocessing

        self.fn, self.arg, self.proc, self.conn = fn, arg, None, None
        if not (parallel and cores() >= 2 and "fork" in multiprocessing.get_all_start_methods()):
            return
        if multiprocessing.current_process().daemon:
            return
        ctx = multiprocessing.get_context("fork")
        recv, send = ctx.Pipe(duplex=False)
        try:
            self.proc = ctx.Process(target=_child, args=(fn, arg, send, recv), daemon=True)
            self.proc.start()
        except (OSError, AssertionError, RuntimeError):  # no child could be started
            self.proc = None
            recv.close()
        else:
            self.conn = recv
        send.close()  # the parent keeps the reading end only: a dead child means EOF

    @property
    def forked(self) -> bool:
        return self.proc is not None

    def result(self) -> Any:
        if self.proc is None:
            return self.fn(self.arg)
        try:
            kind, value = self.conn.recv()  # type: ignore[union-attr]
        except (EOFError, OSError):  # the child died without a word
            self.proc.join(5)
            code = self.proc.exitcode
            self.cancel()
            if code == -9:
                raise ResourceRefusal(
                    "the background work (its process was killed: out of memory?)", 0, 0,
                    "refusing to redo the background work: its process was killed by "
                    "SIGKILL (the out-of-memory killer?)",
                ) from None  # fmt: skip
            return self.fn(self.arg)
        except Exception:  # noqa: BLE001 - the message could not be unpickled: redo here
            self.cancel()
            return self.fn(self.arg)
        self.cancel()
        if kind == "ok":
            return value
        if kind == "error":
            raise value
        return self.fn(self.arg)  # "lost": the child's answer could not be pickled

    def cancel(self) -> None:
        if self.proc is None:
            return
        if self.proc.is_alive():
            self.proc.terminate()
            self.proc.join(2)
            if self.proc.is_alive():
                self.proc.kill()
        self.proc.join(2)
        if self.conn is not None:
            self.conn.close()
        self.proc, self.conn = None, None


def _child(fn: Callable[[Any], Any], arg: Any, send: Any, recv: Any) -> None:
    """The body of :class:`Background`'s child: dies with the parent, sends one message."""
    import os
    import pickle

    recv.close()
    parent = os.getppid()
    _die_with_parent()
    if os.getppid() != parent:  # the parent died before prctl took effect
        os._exit(1)
    try:
        msg: tuple[str, Any] = ("ok", fn(arg))
    except BaseException as exc:  # noqa: BLE001 - every failure goes back to the parent
        msg = ("error", exc)
    try:
        send.send(msg)
    except (pickle.PicklingError, TypeError, AttributeError, ValueError):
        send.send(("lost", None))
    finally:
        send.close()
        os._exit(0)  # no atexit handlers of the parent's copy


def _die_with_parent() -> None:
    """Linux: SIGKILL this process when its parent dies (prctl PR_SET_PDEATHSIG)."""
    import ctypes
    import signal

    try:
        libc = ctypes.CDLL("libc.so.6", use_errno=True)
        libc.prctl(1, int(signal.SIGKILL))  # PR_SET_PDEATHSIG = 1
    except (OSError, AttributeError):  # not glibc Linux: the parent's cancel() still ends it
        pass
