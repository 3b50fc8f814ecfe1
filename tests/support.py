"""Paths and the subprocess CLI runner shared by the tests (imported by tests and by
``conftest.py``; no test imports ``conftest``)."""

from __future__ import annotations

import contextlib
import io
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = ROOT / "examples"


def run_cli(*args: str, cwd: Path = ROOT) -> subprocess.CompletedProcess[str]:
    """``python -m symabs.cli.main ARGS`` in a fresh process (exit code, stdout, stderr)."""
    return subprocess.run(
        [sys.executable, "-m", "symabs.cli.main", *args], capture_output=True, text=True, cwd=cwd
    )


def run_main(*args: str, cwd: Path = ROOT) -> subprocess.CompletedProcess[str]:
    """:func:`run_cli` in this process (``symabs.cli.main.main``): the same exit code and
    output without a Python start-up and imports per call; for tests of a command's result,
    not of the process (exit paths, closed pipes: :func:`run_cli`)."""
    from symabs.cli.main import main

    out, err = io.StringIO(), io.StringIO()
    here = os.getcwd()
    try:
        os.chdir(cwd)
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            code = main(list(args))
    finally:
        os.chdir(here)
    return subprocess.CompletedProcess(list(args), code, out.getvalue(), err.getvalue())
