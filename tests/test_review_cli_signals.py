"""Review 1, item 2: a SIGTERM ends every writing command without partial files.

:func:`symabs.cli.main.main` turns SIGTERM into :class:`symabs.cli.main.Terminated` in the
main thread, so the ``finally`` of the atomic writers (:func:`symabs.apps.bulk_io.complete_files`,
:func:`symabs.cli.output.replace_file`) runs: status 143, no ``.partial`` file left.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from symabs.cli.main import Terminated, main

ROOT = Path(__file__).resolve().parent.parent


def _wait_for(pred, proc: subprocess.Popen, timeout: float = 240.0) -> None:
    end = time.monotonic() + timeout
    while not pred():
        if proc.poll() is not None:
            pytest.fail(f"ended first with {proc.returncode}: {proc.stderr.read()}")
        if time.monotonic() > end:
            proc.kill()
            pytest.fail("the export never started")
        time.sleep(0.02)


@pytest.mark.slow
def test_sigterm_during_scots_export_leaves_no_partial_file(tmp_path: Path) -> None:
    out = tmp_path / "D"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    argv = [sys.executable, "-m", "symabs", "table", str(ROOT / "examples/paper_section6.toml")]
    argv += ["--agent", "1", "--export", str(out), "--format", "scs"]
    proc = subprocess.Popen(
        argv, env=env, stderr=subprocess.PIPE, stdout=subprocess.PIPE, text=True
    )
    tf = out / ".tf.partial.scs"
    _wait_for(lambda: tf.exists() and tf.stat().st_size > 1 << 20, proc)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 143, err
    assert "terminated" in err
    assert not out.exists()  # no partial file, no half export, not the directory it made


def test_sigterm_in_process_is_an_exit_143(monkeypatch: pytest.MonkeyPatch, capsys) -> None:
    """In-process: the handler is installed for the command and restored after it."""
    import symabs.cli.main as cli_main

    seen = []

    def command(args: object) -> int:
        seen.append(signal.getsignal(signal.SIGTERM))
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(5)  # the handler raises before this ends
        return 0

    monkeypatch.setattr(cli_main, "cmd_neighbors", command)
    before = signal.getsignal(signal.SIGTERM)
    code = main(["neighbors", str(ROOT / "examples/line1d.toml"), "--agent", "1", "--m", "1"])
    assert code == 143
    assert seen and seen[0] is not before
    assert signal.getsignal(signal.SIGTERM) is before
    assert "terminated (SIGTERM)" in capsys.readouterr().err


def test_terminated_is_not_an_exception() -> None:
    """``except Exception`` in a command cannot swallow it."""
    assert not issubclass(Terminated, Exception)
    assert Terminated(signal.SIGTERM).code == 143
