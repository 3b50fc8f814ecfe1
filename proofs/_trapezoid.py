"""The control bound of Step 3 of the proof of Theorem 5.1 as z3 and sympy objects."""

from __future__ import annotations

import sympy as sp
import z3

from proofs._util import fuzzy_all, vanishes
from symabs.core.status import Status


def z3_step3(zero_dev: bool, timeout_ms: int = 30000) -> tuple[Status, float]:
    """For all parameters satisfying (zeta:and:lambdas), v < M, (deltat:interval) and
    (dmax:interval) (c = 0 and the intervals of Theorem 5.5 when ``zero_dev``), the
    worst-case control bound is <= v_max on [0, dt].  UNSAT of the negation proves it."""
    import time

    lam, lh, v, M, L1, L2, s, c, dt, d, t = z3.Reals("lam lh v M L1 L2 s c dt d t")
    cc = c  # Theorem 5.5 is the instance c = 0 (alpha = 0)
    Q = L1 * s * (cc * M + lh * v) + lam * L2 * v
    hyp = [
        0 <= lam,
        lam <= lh,
        lh < 1,
        0 < v,
        v < M,
        L1 > 0,
        L2 > 0,
        s >= 1,
        c >= 0,
        c <= 1,
        dt > 0,
        dt * Q < (1 - lam) * v,
        d > 0,
        d * (1 + (L1 * s + L2) * dt) <= 2 * (1 - lam) * v * dt,
        d <= 2 * (1 - lam) * v * dt - 2 * Q * dt * dt,
        0 <= t,
        t <= dt,
    ]
    if zero_dev:
        hyp.append(c == 0)
    # 2 dt * [L1 s (alpha + beta) + L2 (d (dt - t)/(2 dt) + lam v t) + d/(2 dt) + lam v]
    B2 = (
        L1 * s * (2 * dt * cc * M * t + d * (dt - t) + 2 * dt * lh * v * t)
        + L2 * (d * (dt - t) + 2 * dt * lam * v * t)
        + d
        + 2 * dt * lam * v
    )
    sol = z3.Solver()
    sol.set("timeout", timeout_ms)
    sol.add(*hyp, B2 > 2 * dt * v)
    t0 = time.perf_counter()
    r = sol.check()
    dur = time.perf_counter() - t0
    status = Status.from_fuzzy(True if r == z3.unsat else (False if r == z3.sat else None))
    return status, dur


def sympy_trapezoid(zero_dev: bool) -> bool | None:
    """The bound is linear in t, and its values at t = 0 and t = dt are <= v_max exactly when
    d_max is below the two bounds of (dmax:interval): B(0) - v = (1 + (K + L2) dt)/(2 dt) *
    (d - left) and B(dt) - v = (d - right)/(2 dt)."""
    lam, lh, v, M, K, L2, c, dt, d, t = sp.symbols("lam lh v M K L2 c dt d t", positive=True)
    cc = 0 if zero_dev else c
    Q = K * (cc * M + lh * v) + lam * L2 * v
    B = (
        K * (cc * M * t + d * (dt - t) / (2 * dt) + lh * v * t)
        + L2 * (d * (dt - t) / (2 * dt) + lam * v * t)
        + d / (2 * dt)
        + lam * v
    )
    left = 2 * (1 - lam) * v * dt / (1 + (K + L2) * dt)
    right = 2 * (1 - lam) * v * dt - 2 * Q * dt**2
    return fuzzy_all(
        [
            vanishes(sp.diff(B, t, 2)),  # linear in t
            vanishes(B.subs(t, 0) - v - (1 + (K + L2) * dt) / (2 * dt) * (d - left)),
            vanishes(B.subs(t, dt) - v - (d - right) / (2 * dt)),
        ]
    )
