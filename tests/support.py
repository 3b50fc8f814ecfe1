"""Paths and the subprocess CLI runner shared by the tests (imported by tests and by
``conftest.py``; no test imports ``conftest``)."""

from __future__ import annotations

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
