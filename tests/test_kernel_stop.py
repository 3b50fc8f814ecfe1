"""The validated RK4 kernels stop when asked (``rigorous.compiled.rk4.request_stop``, called
by the CLI's SIGTERM and SIGINT handlers): they release the GIL and see no signal, so before
this a SIGTERM during one long chunk of a pattern table (Definition 3.15 ``individual:ts``,
the integration of Definition 3.4 ``reference:system``) acted only once the chunk ended, minutes
later for the ring of ``tests/specs/slow_dt10_ring6_wide.toml``.  A stopped call returns
nothing (:class:`Stopped`); cleared, the kernels give the same values bit for bit."""

from __future__ import annotations

import signal
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from symabs.engine.transys import AgentAbstraction
from symabs.rigorous.compiled import rk4
from symabs.rigorous.integrate import validated_rk4
from symabs.spec.parse import load_spec
from symabs.theory.design import design

pytest.importorskip("numba")
ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def agent4():
    oi = AgentAbstraction(design(load_spec(ROOT / "examples/paper_section6.toml")), "4").integrator
    rng = np.random.default_rng(3)
    rel = np.zeros((30_000, 3, 2), dtype=np.int64)
    rel[:, 1:] = rng.integers(-30, 31, size=(30_000, 2, 2))
    return oi, *oi.start(rel)


def _tight(oi, X0, e0):
    """The tight tier (16 steps refined to 5e-7: thousands of trial steps, the kernels)."""
    return validated_rk4(oi.field, X0, oi.dt, 16, oi.L_F, x0_err=e0, tol=5e-7, max_depth=20)


def test_a_stop_asked_before_the_call_makes_nothing(agent4):
    oi, X0, e0 = agent4
    want = _tight(oi, X0[:4000], e0[:4000])
    rk4.request_stop()
    try:
        with pytest.raises(rk4.Stopped):
            _tight(oi, X0[:4000], e0[:4000])
    finally:
        rk4.clear_stop()
    got = _tight(oi, X0[:4000], e0[:4000])
    assert np.array_equal(got.X, want.X) and np.array_equal(got.eps, want.eps)
    assert got.trials == want.trials


def test_a_stop_asked_during_the_call_ends_it_early(agent4):
    """The call runs in a thread (as a table's chunks do); asked to stop while its kernels
    run (a call of about a second: 30,000 patterns of agent 4 in the tight tier), it raises
    Stopped instead of returning."""
    oi, X0, e0 = agent4
    seen: list = []

    def call():
        try:
            seen.append(_tight(oi, X0, e0))
        except BaseException as exc:  # Stopped is a BaseException
            seen.append(exc)

    t = threading.Thread(target=call)
    try:
        t.start()
        time.sleep(0.05)
        rk4.request_stop()
        t.join()
    finally:
        rk4.clear_stop()
    assert len(seen) == 1 and isinstance(seen[0], rk4.Stopped), seen
    assert _tight(oi, X0[:100], e0[:100]).trials > 0  # cleared: the kernels run again


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT])
def test_the_cli_handlers_ask_the_kernels_to_stop(signum):
    """The handlers of ``symabs`` (``cli.main``) set the flag before they raise, in the main
    thread, while the chunks' threads still run their kernels; ``main`` clears it when the
    ranges queued behind it have ended (a later call in the process runs)."""
    from symabs.cli import main as cli

    handler = cli._terminate if signum == signal.SIGTERM else cli._interrupt
    # called outside ``main``, the handler's ``_later_signals`` installs ``_during_cleanup``
    # and no ``main`` puts the process's handlers back: this test does (it left SIGINT
    # ignored for every later test of its process, which made the swap_in signal test fail)
    saved = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        with pytest.raises((cli.Terminated, KeyboardInterrupt)):
            handler(signum, None)
        assert rk4.stop_requested()
    finally:
        rk4.clear_stop()
        for s, h in saved.items():
            signal.signal(s, h)
    rk4.request_stop()
    assert cli.main(["formulas", "--help"]) == 0 and not rk4.stop_requested()


def _signalled_command(monkeypatch, signum: int) -> int:
    """``main`` of a command that gets ``signum`` from its own process while it runs, in
    process (the handlers of ``cli.main`` installed); its exit status."""
    import os

    from symabs.cli import main as cli

    def command(args: object) -> int:
        os.kill(os.getpid(), signum)
        time.sleep(5)  # the handler raises before this ends
        return 0

    monkeypatch.setattr(cli, "cmd_neighbors", command)
    return cli.main(["neighbors", str(ROOT / "examples/line1d.toml"), "--agent", "1", "--m", "1"])


def test_a_command_ended_by_sigterm_leaves_the_kernels_free(agent4, monkeypatch, capsys):
    """In process (a notebook, the test suite): a command ended by a SIGTERM asks the
    kernels to stop, and ``main`` lifts the stop once the ranges queued behind it have ended,
    so the process's later calls run (it stayed set: the next test's kernels raised
    Stopped)."""
    assert _signalled_command(monkeypatch, signal.SIGTERM) == 143
    assert not rk4.stop_requested()
    oi, X0, e0 = agent4
    assert _tight(oi, X0[:100], e0[:100]).trials > 0


def test_a_call_overlapping_a_stop_never_returns_unwritten_rows(agent4):
    """Review r8b (critical): ``run`` read the global flag after its kernels returned, and
    ``clear_stop`` may lift it first; a call cut short then returned rows of ``np.empty``
    (8 of 10 trials, 58,681-59,874 of 60,000 rows unlike the whole call).  Now a row not
    made keeps ``tries = -1`` and the call raises Stopped; the oracle is the whole call's
    rows, bit for bit."""
    oi, X0, e0 = agent4
    want = _tight(oi, X0, e0)
    for delay in (0.05, 0.15, 0.25):
        seen: list = []

        def call(seen: list = seen) -> None:
            try:
                seen.append(_tight(oi, X0, e0))
            except BaseException as exc:  # Stopped is a BaseException
                seen.append(exc)

        t = threading.Thread(target=call)
        t.start()
        time.sleep(delay)
        rk4.request_stop()
        rk4.clear_stop()  # lifted as soon as the queued ranges have ended
        t.join()
        rk4.clear_stop()
        got = seen[0]
        assert isinstance(got, rk4.Stopped) or (
            np.array_equal(got.X, want.X, equal_nan=True)
            and np.array_equal(got.eps, want.eps, equal_nan=True)
        ), f"delay {delay}: a stopped call returned rows its kernels never wrote"


def test_a_forked_child_starts_with_no_range_pending_and_no_stop():
    """Review r8b: a child forked while ranges were queued inherited ``_PENDING`` (and the
    stop) but not the threads that lower it: its ``clear_stop`` waited the whole timeout.
    The parent here looks as if 8 ranges were queued and a stop asked for."""
    import os

    rk4.request_stop()
    rk4._PENDING[0] += 8
    try:
        pid = os.fork()
        if pid == 0:  # the child
            os._exit(0 if rk4._PENDING[0] == 0 and not rk4.stop_requested() else 1)
        _, status = os.waitpid(pid, 0)
    finally:
        rk4._PENDING[0] -= 8
        rk4.clear_stop()
    assert os.waitstatus_to_exitcode(status) == 0


def test_a_sigint_says_so_in_one_line(monkeypatch, capsys):
    """Review r8b: SIGINT ended a command with 130 and nothing on stderr (a SIGTERM says one
    line); now it says one line too, after the same cleanups."""
    assert _signalled_command(monkeypatch, signal.SIGINT) == 130
    err = capsys.readouterr().err.splitlines()
    assert err == ["symabs neighbors: interrupted (SIGINT); partial files removed"]
    assert not rk4.stop_requested()


def test_a_second_signal_does_not_cut_the_cleanup_short(monkeypatch, capsys):
    """Ctrl-C, then a SIGTERM while the command's ``finally`` blocks remove its partial files
    (a user pressing twice, a supervisor following up): the second signal is noted and
    ignored, the cleanup runs to its end, the status is the first signal's, and ``main``
    gives the caller its handlers back (before, the second raised inside the cleanup and cut
    it short: a partial file could stay)."""
    import os

    from symabs.cli import main as cli

    cleaned: list[str] = []

    def command(args: object) -> int:
        try:
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(5)  # the handler raises before this ends
            return 0
        finally:
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(0.05)  # the second handler runs here
            cleaned.append("removed")

    monkeypatch.setattr(cli, "cmd_neighbors", command)
    before = signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)
    code = cli.main(["neighbors", str(ROOT / "examples/line1d.toml"), "--agent", "1", "--m", "1"])
    assert code == 130 and cleaned == ["removed"]
    assert capsys.readouterr().err.splitlines() == [
        "symabs: SIGTERM ignored while the command ends and removes its partial files",
        "symabs neighbors: interrupted (SIGINT); partial files removed",
    ]
    assert (signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)) == before
    assert not rk4.stop_requested()


def test_a_third_signal_ends_a_cleanup_that_hangs():
    """Review r9 (critical): a cleanup that hangs (a frozen cluster worker) could not be left
    once the second signal was ignored.  A third ends the process at once, with the first
    one's status and a line saying partial files may remain."""
    import subprocess
    import sys

    code = (
        "import os, signal, sys, time\n"
        "from symabs.cli import main as cli\n"
        "def command(args):\n"
        "    try:\n"
        "        os.kill(os.getpid(), signal.SIGTERM)\n"
        "        time.sleep(5)\n"
        "    finally:\n"
        "        os.kill(os.getpid(), signal.SIGINT)\n"
        "        time.sleep(0.05)\n"
        "        os.kill(os.getpid(), signal.SIGINT)\n"
        "        time.sleep(600)\n"  # a cleanup that hangs
        "cli.cmd_neighbors = command\n"
        "cli.entry(['neighbors', sys.argv[1], '--agent', '1', '--m', '1'])\n"
    )
    proc = subprocess.run(
        [sys.executable, "-c", code, str(ROOT / "examples/line1d.toml")],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 143
    assert proc.stderr.splitlines() == [
        "symabs: SIGINT ignored while the command ends and removes its partial files",
        "symabs: SIGINT again: ending now, without the cleanup (partial files may remain)",
    ]
