"""Where work runs (symabs.core.scheduling): the forked Background of ``symabs run`` gives what the
work gives in process, raises the child's error once, never outlives its caller and stays
in process where a child is not allowed."""

from __future__ import annotations

import multiprocessing
import signal
import time
from pathlib import Path

import pytest

from symabs.core.errors import ResourceRefusal, SpecError
from symabs.core.scheduling import Background, cores

TWO = pytest.mark.skipif(cores() < 2, reason="the child runs only with a second core")


def _square(x: int) -> int:
    return x * x


def _fail_once(path: str) -> None:
    with open(path, "a") as f:
        f.write("ran\n")
    raise ValueError("the work itself fails")


def _spec_error(path: str) -> None:
    with open(path, "a") as f:
        f.write("ran\n")
    raise SpecError("design.dt", "1/0", "not a number")


def _killed(_: object) -> None:
    import os
    import signal

    os.kill(os.getpid(), signal.SIGKILL)


def _unpicklable(path: str):
    with open(path, "a") as f:
        f.write("ran\n")
    return lambda: 42


def _sleep(seconds: float) -> float:
    time.sleep(seconds)
    return seconds


class _Locked(Exception):
    def __init__(self) -> None:
        import threading

        super().__init__("holds a lock")
        self.lock = threading.Lock()  # cannot be pickled


def _raise_locked(path: str) -> None:
    with open(path, "a") as f:
        f.write("ran\n")
    raise _Locked()


def _counted(path: str) -> int:
    with open(path, "a") as f:
        f.write("ran\n")
    return 7


def _sigterm_is_default(_: object) -> bool:
    import signal

    return signal.getsignal(signal.SIGTERM) is signal.SIG_DFL


def _inside_a_pool(_: object) -> tuple[bool, int]:
    bg = Background(_square, 3)
    return bg.forked, bg.result()


@TWO
def test_the_child_gives_the_in_process_result():
    bg = Background(_square, 7)
    assert bg.forked and bg.result() == 49
    serial = Background(_square, 7, parallel=False)
    assert not serial.forked and serial.result() == 49


@TWO
def test_the_childs_error_is_raised_once(tmp_path: Path):
    log = tmp_path / "calls"
    with pytest.raises(ValueError, match="the work itself fails"):
        Background(_fail_once, str(log)).result()
    assert log.read_text() == "ran\n"  # not redone in process


@TWO
def test_a_library_error_reaches_the_caller_once(tmp_path: Path):
    log = tmp_path / "calls"
    with pytest.raises(SpecError, match="design.dt: not a number"):
        Background(_spec_error, str(log)).result()
    assert log.read_text() == "ran\n"  # SymabsError pickles: no redo in process


@TWO
def test_a_killed_child_is_a_refusal_not_a_redo():
    with pytest.raises(ResourceRefusal, match="SIGKILL"):
        Background(_killed, None).result()


@TWO
def test_an_answer_that_cannot_travel_is_computed_here(tmp_path: Path):
    log = tmp_path / "calls"
    f = Background(_unpicklable, str(log)).result()
    assert f() == 42 and log.read_text() == "ran\nran\n"


@TWO
def test_cancel_ends_a_running_child():
    bg = Background(_sleep, 30.0)
    child = bg.proc
    assert child is not None and child.is_alive()
    bg.cancel()
    assert child.exitcode == -signal.SIGKILL  # killed, not waited for: it would have exited 0
    bg.cancel()  # twice is harmless


def test_a_daemonic_process_runs_the_work_itself():
    with multiprocessing.get_context("fork").Pool(1) as pool:
        forked, value = pool.apply(_inside_a_pool, (None,))
    assert (forked, value) == (False, 9)


@TWO
@pytest.mark.skipif(not Path("/proc").is_dir(), reason="Linux: PR_SET_PDEATHSIG")
def test_the_child_dies_with_its_parent():
    import subprocess
    import sys

    code = (
        "import os, sys, time\n"
        "from symabs.core.scheduling import Background\n"
        "from test_scheduling import _sleep\n"
        "bg = Background(_sleep, 60.0)\n"
        "print(bg.proc.pid, flush=True)\n"
        "time.sleep(0.5)\n"
        "os.kill(os.getpid(), 9)\n"  # no finally, no atexit: only the kernel can help
    )
    here = str(Path(__file__).parent)
    proc = subprocess.Popen(
        [sys.executable, "-c", code],
        stdout=subprocess.PIPE,
        text=True,
        cwd=here,
        env={**__import__("os").environ, "PYTHONPATH": here},
    )
    pid = int(proc.stdout.readline())  # the child holds the pipe too: read one line only
    proc.wait()
    proc.stdout.close()
    for _ in range(100):
        stat = Path(f"/proc/{pid}/stat")
        if not stat.exists() or stat.read_text().split()[2] == "Z":
            break
        time.sleep(0.05)
    else:
        pytest.fail(f"the child {pid} outlived its parent")


def test_run_without_matplotlib_is_bad_input_and_writes_nothing(tmp_path, monkeypatch):
    import sys

    from inprocess import cli

    monkeypatch.setitem(sys.modules, "matplotlib", None)
    code, _, err = cli("run", "examples/paper_section6.toml", "--out", str(tmp_path / "o"))
    assert code == 2 and "pip install 'symabs[plot]'" in err
    assert not (tmp_path / "o").exists()


def test_failed_figures_leave_no_partial_file(tmp_path, monkeypatch):
    import symabs.plot
    from symabs.cli.run import _figures

    def broken(panels, path):
        Path(path).write_bytes(b"half a png")
        raise OSError("disk full")

    monkeypatch.setattr(symabs.plot, "section6_figure", broken)
    job = type("Job", (), {"certificate": None, "panels": [("p", None)]})()
    with pytest.raises(OSError, match="disk full"):
        _figures(job, tmp_path)
    assert sorted(p.name for p in tmp_path.iterdir()) == []


@TWO
def test_an_error_that_cannot_travel_arrives_once_as_runtime_error(tmp_path: Path):
    log = tmp_path / "calls"
    with pytest.raises(RuntimeError, match="_Locked: holds a lock") as info:
        Background(_raise_locked, str(log)).result()
    assert log.read_text() == "ran\n"
    assert "in the background child" in str(info.value.__cause__)
    assert "_raise_locked" in str(info.value.__cause__)  # the child's traceback


@TWO
def test_result_twice_is_the_same_answer(tmp_path: Path):
    log = tmp_path / "calls"
    bg = Background(_counted, str(log))
    assert bg.result() == 7 and bg.result() == 7
    assert log.read_text() == "ran\n"


@TWO
def test_the_child_takes_the_default_sigterm():
    import signal

    old = signal.signal(signal.SIGTERM, lambda *a: None)
    try:
        assert Background(_sigterm_is_default, None).result() is True
    finally:
        signal.signal(signal.SIGTERM, old)


def test_an_interrupted_process_pool_kills_its_workers_before_it_returns():
    """``Runner(workers=2)`` (``--workers 2``): a SIGTERM or SIGINT during the tasks -- here
    an exception raised in the waiting thread, as the CLI's handlers raise -- ends the
    workers' running tasks instead of waiting for them (Dask's own pool waited: a table build
    into a store took 230 s to exit after a SIGTERM), and none is alive when ``run`` raises,
    so the caller's cleanup removes a build directory nobody writes into.  Without the kill
    the script below waits an hour for its two tasks; ``communicate``'s limit is that case."""
    import subprocess
    import sys

    pytest.importorskip("dask")
    code = (
        "import os, signal, time\n"
        "from pathlib import Path\n"
        "from symabs.core.scheduling import Runner\n"
        "def stop(signum, frame):\n"
        "    raise KeyboardInterrupt\n"
        "signal.signal(signal.SIGALRM, stop)\n"
        "signal.alarm(4)\n"
        "try:\n"
        "    Runner(2, None).run(time.sleep, [3600.0, 3600.0])\n"
        "except KeyboardInterrupt:\n"
        "    print('interrupted', flush=True)\n"
        "me = str(os.getpid())\n"
        "for p in Path('/proc').iterdir():\n"
        "    try:\n"
        "        stat = (p / 'stat').read_text().rsplit(')', 1)[1].split()\n"
        "        cmd = (p / 'cmdline').read_bytes()\n"
        "    except OSError:\n"
        "        continue\n"
        "    if stat[1] == me and stat[0] != 'Z' and b'spawn_main' in cmd:\n"
        "        print('alive', p.name, flush=True)\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.splitlines() == ["interrupted"], proc.stdout


def _pid_after(seconds: float) -> int:
    time.sleep(seconds)
    import os

    return os.getpid()


@TWO
def test_two_jobs_on_two_workers_run_in_two_processes():
    """Review r9: Dask's process scheduler sends tasks in batches of 6, so ``--workers 2``
    ran 2 to 6 jobs in one process, one after the other (``study --workers`` with few design
    points); the pool now takes one task at a time."""
    pytest.importorskip("dask")
    from symabs.core.scheduling import Runner

    pids = Runner(2, None).run(_pid_after, [1.0, 1.0])
    assert len(set(pids)) == 2
