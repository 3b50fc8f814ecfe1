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

from .errors import SpecError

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
    the child's result, or the error it raised, raised here; only when the child itself was
    lost (it died, or its result or error could not be sent back) is the work redone in
    process.  :meth:`cancel` ends the child (call it on every way out: a running child keeps
    the interpreter from exiting).  Inside a daemonic process (a pool worker), which may not
    have children, the work runs in process.
    """

    def __init__(self, fn: Callable[[Any], Any], arg: Any, parallel: bool = True) -> None:
        import multiprocessing

        self.fn, self.arg, self.pool, self.future = fn, arg, None, None
        if not (parallel and cores() >= 2 and "fork" in multiprocessing.get_all_start_methods()):
            return
        if multiprocessing.current_process().daemon:
            return
        from concurrent.futures import ProcessPoolExecutor

        try:
            self.pool = ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("fork"))
            self.future = self.pool.submit(fn, arg)
        except (OSError, AssertionError, RuntimeError):  # no child could be started
            self.pool, self.future = None, None

    @property
    def forked(self) -> bool:
        return self.future is not None

    def result(self) -> Any:
        if self.future is None:
            return self.fn(self.arg)
        import pickle
        from concurrent.futures.process import BrokenProcessPool

        try:
            return self.future.result()
        except (BrokenProcessPool, pickle.PicklingError):  # the child was lost: redo here
            return self.fn(self.arg)
        finally:
            self.cancel()

    def cancel(self) -> None:
        if self.pool is None:
            return
        for p in list(getattr(self.pool, "_processes", {}).values()):
            if p.is_alive():
                p.terminate()
        self.pool.shutdown(wait=True, cancel_futures=True)
        self.pool = None
