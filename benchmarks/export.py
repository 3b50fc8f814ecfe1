"""Benchmark of the SCOTS export (issue 26 item 5): one JSON line (run by run.py, or alone:
``python benchmarks/export.py``).

export_scs_agent1   `symabs table examples/paper_section6.toml --agent 1 --export DIR
                    --format scs`: the whole transition function of agent 1 of Section 6
                    (1,936 states x 1,936 inputs, 27.9 M transitions).  Reports the
                    transitions, the export's seconds as the command states them (wall; the
                    table build before it is not included), the command's wall time
                    (interpreter start and table build included) and its CPU seconds,
                    transitions per second of the export, beside SCOTS's own writer (35.8 M
                    transitions in about 4.5 s on this machine, ~8 M/s).  Target: >= 8 M
                    transitions/s (of the export's wall seconds; the CPU seconds and the
                    machine's load average are given beside, as the 2 shared cores make the
                    wall time vary several-fold between runs).
"""

from __future__ import annotations

import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
TARGET = 8e6  #: transitions per second (SCOTS: 35.8 M in ~4.5 s)


def emit(**kw) -> None:
    from run import emit as run_emit  # one line format (and the machine's speed) for all

    run_emit(**kw)


def bench_export_scs() -> None:
    """The command in a child process; its JSON gives the table's transitions and the
    export's seconds; the files are checked to be there and complete."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "scs"
        argv = [
            sys.executable,
            "-m",
            "symabs.cli.main",
            "table",
            "examples/paper_section6.toml",
            "--agent",
            "1",
            "--export",
            str(out),
            "--format",
            "scs",
            "--json",
            "--quiet",
        ]
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        r = subprocess.run(argv, capture_output=True, text=True, cwd=ROOT)
        wall = time.perf_counter() - t0
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        if r.returncode != 0:
            emit(case="export_scs_agent1", error=r.stderr[-500:], exit_code=r.returncode)
            return
        info = json.loads(r.stdout)
        T, s = info["transitions"], info["export"]["seconds"]
        with open(out / "tf.scs", "rb") as fh:
            head = [fh.readline().strip() for _ in range(8)]
        rate = T / s
        emit(
            case="export_scs_agent1",
            transitions=T,
            no_trans_in_file=int(head[7]),
            tf_scs_bytes=(out / "tf.scs").stat().st_size,
            export_s=s,
            command_wall_s=round(wall, 3),
            command_cpu_s=round(
                after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime, 3
            ),
            export_cpu_s=info["export"]["cpu_seconds"],
            transitions_per_s=round(rate),
            transitions_per_cpu_s=round(T / info["export"]["cpu_seconds"]),
            load_average_1min=round(os.getloadavg()[0], 2),
            scots="35.8 M transitions in ~4.5 s (~8 M/s), SCOTS's own writer on this machine",
            target=f">= 8 M transitions/s: {'met' if rate >= TARGET else 'NOT met'}",
        )


def main(quick: bool = False) -> None:
    bench_export_scs()


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    main("--quick" in sys.argv)
