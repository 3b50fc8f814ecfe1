"""Event location in the lead rows of the cascade tier (:func:`symabs.rigorous.cascade.cascade_rk4`
with ``events = K``; issue 27 item 1, round 11; ``docs/integration-margin.md``, "Round 11").

The shared rows' curve has its own partition (the fine steps), so the lead's partition is
free: a lead step whose defect bound used the first-order bound somewhere (``rough``) and
exceeds its share of ``tol`` may be split at a located node ``j H / 2^K``, as
:mod:`symabs.rigorous.events` does for the joint system.  Nothing rests on the location
(an estimate: the lead's branches at the trial's Hermite points, the shared rows at the
nearest fine node); each piece's defect bound reads the shared rows' curve at its own
sub-interval midpoints (Hermite balls at exact dyadic times) and over its sub-intervals
(hulls of the fine pieces they meet), and the pieces are taken only where their bound is
finite and below the trial's (the tier has no halving, so nothing else is possible).  The
pieces' lengths and ``e^{L_F h}`` bounds are those of :func:`symabs.rigorous.events.tables`.

Examples
--------
>>> from symabs.theory.design import design
>>> from symabs.spec.parse import load_spec
>>> from symabs.engine.transys import AgentAbstraction
>>> from symabs.rigorous.cascade import cascade_rk4
>>> D = design(load_spec("examples/paper_section6.toml"))
>>> oi = AgentAbstraction(D, "4").integrator
>>> rel = np.array([[[0, 0], [-24, -2], [-8, 12]]])   # |x3 - x4| crosses rho within dt
>>> plain = cascade_rk4(oi.cascade, rel, D.grid.h, D.dt, 2, oi.L_F)
>>> split = cascade_rk4(oi.cascade, rel, D.grid.h, D.dt, 2, oi.L_F, events=6)
>>> bool(split.eps[0] < plain.eps[0] / 10), split.trials > plain.trials
(True, True)
"""

from __future__ import annotations

from fractions import Fraction
from typing import Any

import numpy as np

from .cascade_lead import Cascade, SharedPart, _lead_defect, _lead_rk4
from .events import tables
from .hermite import _up

__all__ = ["event_step"]


def event_step(cas: Cascade, part: SharedPart, inv, c, trial: tuple, cfg: tuple) -> tuple:
    """The event rule of lead step ``k`` of the cascade tier.  ``trial = (Y, S, Y1, S1, I,
    rough, E, E1)`` (the trial step: its start, end, defect bound, roughness, and the error
    bounds before and after it); ``cfg = (dt, steps, K, L, k, q, share)``, ``q`` fine steps
    per lead step, ``share`` the step's part of ``tol``.  Returns ``(Y1, S1, E1, tried)``
    with the pieces' end node, slope and error bound where taken, and the number of
    patterns whose pieces were computed (two trial steps each)."""
    Y, S, Y1, S1, I, rough, E, E1 = trial
    dt, steps, K, L, k, q, share = cfg
    ok = np.isfinite(I) & np.isfinite(Y1).reshape(len(Y1), -1).all(axis=1)
    idx = np.flatnonzero(ok & rough & (I > share))
    if not idx.size or cas.lead_field.branches is None:
        return Y1, S1, E1, 0
    tb = tables(Fraction(dt), steps, 0, K, L)
    j = _locate(cas, part, inv[idx], c[idx], (Y[idx], S[idx], Y1[idx], S1[idx]), tb, (k, q))
    idx, j = idx[j > 0], j[j > 0]
    Y1, S1, E1 = Y1.copy(), S1.copy(), E1.copy()
    for u in np.unique(j).tolist():
        g = idx[j == u]
        got = _pieces(cas, part, inv[g], c[g], (Y[g], S[g], E[g]), tb, (k, q, u))
        take = got[3] < I[g]
        Y1[g[take]], S1[g[take]], E1[g[take]] = got[0][take], got[1][take], got[2][take]
    return Y1, S1, E1, len(idx)


def _locate(cas: Cascade, part: SharedPart, inv, c, trial: tuple, tb: Any, at: tuple):
    """``j`` per pattern (0: none): bisection on the lead field's branches at the trial's
    float Hermite points (the shared rows at the fine node nearest to each point's time);
    an estimate, as :func:`symabs.rigorous.events.locate`."""
    k, q = at
    Y, S, Y1, S1 = trial
    n = 1 << tb.K
    h = float(tb.hmid[n])

    def branches(Yl: np.ndarray, u: np.ndarray) -> np.ndarray:
        node = np.rint(k * q + u * q / n).astype(np.int64)
        Z = np.empty((len(Yl), len(cas.lead) + len(cas.shared), Yl.shape[2]))
        Z[:, list(cas.lead)] = Yl
        Z[:, list(cas.shared)] = c + part.nodes[node, inv]
        return cas.lead_field.branches(Z)

    zero, full = np.zeros(len(Y), np.int64), np.full(len(Y), n)
    m0 = branches(Y, zero)
    has = np.any(m0 != branches(Y1, full), axis=1)
    lo, hi = zero.copy(), full.copy()
    D = Y1 - Y
    for _ in range(tb.K):
        mid = (lo + hi) // 2
        a0, b0, c0 = (tb.coef[mid, r][:, None, None] for r in range(3))
        Yt = 1.0 * Y + a0 * D + (h * b0) * S + (h * c0) * S1
        same = np.all(branches(Yt, mid) == m0, axis=1)
        lo, hi = np.where(same, mid, lo), np.where(same, hi, mid)
    return np.where(has, np.minimum(hi, n - 1), 0)


def _pieces(cas: Cascade, part: SharedPart, inv, c, start: tuple, tb: Any, at: tuple) -> tuple:
    """The two pieces of lead step ``k`` split at ``u H / 2^K``: ``(Y2, S2, E2, I)``, the end
    node and slope, ``up(eL[v] up(up(eL[u] up(E + I1)) + I2))`` and ``I = up(I1 + I2)``
    (inf where not finite), ``v = 2^K - u``."""
    k, q, u = at
    Y, S, E = start
    n = 1 << tb.K
    t0, parts = Fraction(k * q), []
    for length, sub in ((u, tb.sub_a), (n - u, tb.sub_b)):
        tH = Fraction(q * length, n)
        hP = (np.full(len(Y), tb.hlo[length]), np.full(len(Y), tb.hhi[length]))
        Y1, S1 = _lead_rk4(cas, part, inv, c, (Y, S), float(tb.hmid[length]), t0, tH)
        I1, _ = _lead_defect(cas, part, inv, c, (Y, S, Y1, S1), hP, (t0, tH, sub))
        E = _up(tb.eL[0, length] * _up(E + I1))
        parts.append(I1)
        Y, S, t0 = Y1, S1, t0 + tH
    total = _up(parts[0] + parts[1])
    bad = ~(np.isfinite(total) & np.isfinite(Y).reshape(len(Y), -1).all(axis=1))
    return Y, S, E, np.where(bad, np.inf, total)
