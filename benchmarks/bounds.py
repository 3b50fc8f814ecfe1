"""Benchmark of the certified bound calculus at high degree (fix item 2): one JSON line (run
alone: ``python benchmarks/bounds.py``).

bounds_degrees_0_200  the certificates of (dynamics:bound), (dynamics:bound1),
                      (dynamics:bound2) of tests/specs/redteam3/net_degrees_0_200.toml: the
                      ``mean_j`` template at every degree 0..200 (one certify_bounds per
                      degree, as symabs.theory.design does), in CPU seconds of this process;
                      and the degree-200 certificate alone.  Before the linear affine rule
                      (every agent's operator norm recomputed at every sum) it took 9.7 CPU s
                      (0.106 s at degree 200; machine_py_loop_1e6_s 0.036), after it 3.7 CPU
                      s (0.037 s).  Target: the 201 certificates in < 8 CPU s.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SPEC = ROOT / "tests" / "specs" / "redteam3" / "net_degrees_0_200.toml"
TARGET_S = 8.0


def main() -> None:
    import numpy as np
    from run import _met, emit

    from symabs.rigorous.calculus import certify_bounds
    from symabs.spec.parse import load_spec
    from symabs.spec.templates import PLACEHOLDER_SELF, placeholder_ids

    net = load_spec(SPEC).network
    degrees = [int(d) for d in np.unique(net.degrees)]
    exprs = {d: net.parse_canonical(d) for d in degrees}  # parsing is not the calculus
    t0 = time.process_time()
    certs = {d: certify_bounds(exprs[d], PLACEHOLDER_SELF, placeholder_ids(d)) for d in degrees}
    total = time.process_time() - t0
    t1 = time.process_time()
    certify_bounds(exprs[max(degrees)], PLACEHOLDER_SELF, placeholder_ids(max(degrees)))
    top = time.process_time() - t1
    emit(
        case="bounds_degrees_0_200",
        engine_s=round(total, 3),
        cpu_s=round(total, 3),
        degree_200_cpu_s=round(top, 4),
        certificates=len(certs),
        L1_degree_200=str(certs[max(degrees)].L1),
        target_s=TARGET_S,
        target=f"201 certificates < {TARGET_S:g} CPU s: {_met(total < TARGET_S)}",
    )


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    main()
