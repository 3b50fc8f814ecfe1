"""``symabs ARGV`` run in this process, shared by the CLI tests."""

from __future__ import annotations

import contextlib
import io

from symabs.cli.main import main


def cli(*argv: str) -> tuple[int, str, str]:
    """``symabs ARGV`` in-process: (exit code, stdout, stderr)."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(list(argv))
    return code, out.getvalue(), err.getvalue()
