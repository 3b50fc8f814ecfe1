"""The test suite's wall time (issue 27 item 5), one JSON line per selection
(``python benchmarks/run.py --case suite``; ``--quick``: the fast selection only).

``tests_not_slow``: ``python -m pytest -m "not slow"``, target under 3 minutes;
``tests_full``: ``python -m pytest`` (what ``.ci/run`` runs), target under 6.  Each runs in a
fresh interpreter from the repository root with the project's own pytest options
(``pyproject.toml``: xdist over the machine's cores), ``-p no:cacheprovider`` so that a run
does not reorder the next, and the numba cache as it is (the kernels' first compilation on a
machine is not a test's cost: run the suite once before measuring).  The line reports the
counts pytest printed and its exit status; a run that failed is never "met".
"""

from __future__ import annotations

import re
import subprocess
import sys
import time

from run import ROOT, _met, emit

#: (case, pytest selection, target seconds) of issue 27 item 5.
SELECTIONS = (
    ("tests_not_slow", ["-m", "not slow"], 180.0),
    ("tests_full", [], 360.0),
)


def _counts(tail: str) -> dict[str, int]:
    """pytest's summary line ("2460 passed, 1 skipped in 338.1s") as counts."""
    return {k: int(n) for n, k in re.findall(r"(\d+) (passed|failed|skipped|errors?)", tail)}


def main(quick: bool) -> None:
    for case, sel, target in SELECTIONS[:1] if quick else SELECTIONS:
        cmd = [sys.executable, "-m", "pytest", "-q", "-rf", "-p", "no:cacheprovider", *sel]
        t0 = time.perf_counter()
        done = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
        wall = time.perf_counter() - t0
        tail = done.stdout.strip().splitlines()[-1] if done.stdout.strip() else ""
        counts = _counts(tail)
        failed = [
            ln.split(" - ")[0][7:] for ln in done.stdout.splitlines() if ln.startswith("FAILED ")
        ]
        ok = done.returncode == 0 and counts.get("passed", 0) > 0
        emit(
            case=case,
            engine_s=round(wall, 1),
            command=" ".join(["python", *cmd[1:]]),
            exit_status=done.returncode,
            counts=counts,
            failed=failed,
            summary=tail,
            target=f"<= {target:.0f} s with every test passing (issue 27 item 5): "
            + _met(ok and wall <= target),
        )


if __name__ == "__main__":
    main("--quick" in sys.argv)
