"""Paths and the subprocess CLI runner shared by the tests (imported by tests and by
``conftest.py``; no test imports ``conftest``)."""

from __future__ import annotations

import contextlib
import io
import os
import subprocess
import sys
from fractions import Fraction
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = ROOT / "examples"
SPECS = ROOT / "tests" / "specs"


def spec_text(name: str, **values: str) -> str:
    """The text of ``tests/specs/NAME`` with every ``{key}`` of ``values`` filled in (a spec
    template shared by several test modules instead of pasted into each)."""
    text = (SPECS / name).read_text(encoding="utf-8")
    for key, value in values.items():
        token = "{" + key + "}"
        assert token in text, f"{name} has no {token}"
        text = text.replace(token, value)
    return text


def mpf(q: Fraction | int | str) -> Any:
    """The exact rational ``q`` (a Fraction, an int or a string) as an mpmath number at the
    current precision: the input of the tests' mpmath oracles."""
    import mpmath

    r = Fraction(q)
    return mpmath.mpf(r.numerator) / r.denominator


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
