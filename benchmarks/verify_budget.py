"""Benchmark cases of issue 24 item 5: every verify bounded in time.  One JSON line per
reproducer (run by run.py --case verify, or alone: ``python benchmarks/verify_budget.py``):
the wall time of ``symabs verify SPEC --json`` under the default --time-budget, its CPU time
(the budget's unit, docs/spec.md "Time budget"), its exit code and its unknown obligations;
target: under 10 s wall ("met" / "NOT met"; on a loaded machine the wall time stretches, the
CPU time does not).
"""

from __future__ import annotations

import json
import resource
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SPECS = ROOT / "tests" / "specs"
CASES = [
    ("verify_budget_minutes_workspace", SPECS / "oracle" / "verify_minutes_workspace.toml"),
    ("verify_budget_lambda_low_0", SPECS / "oracle" / "lambda_low_0_false_refutation.toml"),
    ("verify_budget_drift_small_class", SPECS / "by_class" / "drift_small_class.toml"),
    ("verify_budget_repulsion20", SPECS / "by_class" / "repulsion20_network.toml"),
    ("verify_budget_sampler_miss", SPECS / "workspace_sampler_miss.toml"),
    ("verify_budget_degrees_0_200", SPECS / "redteam3" / "net_degrees_0_200.toml"),
]
TARGET_S = 10.0


def main(quick: bool = False) -> None:
    from run import _met, emit

    for case, spec in CASES[:2] if quick else CASES:
        t0, r0 = time.perf_counter(), resource.getrusage(resource.RUSAGE_CHILDREN)
        p = subprocess.run(
            [sys.executable, "-m", "symabs.cli.main", "verify", str(spec), "--json", "--quiet"],
            capture_output=True,
            text=True,
            cwd=ROOT,
        )
        wall, r1 = time.perf_counter() - t0, resource.getrusage(resource.RUSAGE_CHILDREN)
        cpu = (r1.ru_utime + r1.ru_stime) - (r0.ru_utime + r0.ru_stime)
        js = json.loads(p.stdout) if p.stdout else {}
        emit(
            case=case,
            engine_s=round(wall, 2),
            cpu_s=round(cpu, 2),
            exit_code=p.returncode,
            time_budget_s=js.get("time_budget_s"),
            summary=js.get("summary"),
            target_s=TARGET_S,
            target=f"wall < {TARGET_S:g} s: {_met(wall < TARGET_S)}",
        )


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    main("--quick" in sys.argv)
