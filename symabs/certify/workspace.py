"""Well-posedness inside the workspace (remark:post:nonempty restricted to the grid).

The paper's cell decomposition covers R^n; the engine's grid covers a box W.  A configuration
is *blocking* when Post_i inside W is empty (e.g. ``f_1 = [9, 0]`` drives agent 1 out of the
right edge faster than its planning radius).  chi_i(dt) is known as a float centre ``c`` with
a proven margin eps (:meth:`symabs.model.trajectories.ReferenceSystem.integrate_validated`),
and every configuration is decided three ways (issue 24 items 2 and 4):

* *has a successor*: the engine's one rule (:func:`symabs.model.cells.ball_cells`, radius
  rho = r_i - eps) selects a cell of W: for rho > 0 when dist(c, W) <= rho, for rho <= 0
  when a cell of W contains B(c, -rho); each such cell meets B(chi_i(dt), r_i) for every
  chi_i within eps of c, so it is a successor by (planning:condition); decided in
  outward-rounded float intervals, and in exact rationals for the rows the intervals leave
  within :data:`_BAND` of the bound (``tests/test_verify_speed_equivalence.py``);
* *blocking*: dist(c, W) > r_i + eps in exact rational arithmetic, so no cell of W meets
  B(chi_i(dt), r_i) for any chi_i within eps of c -- a proof, never a float comparison;
* *open* otherwise (the margin alone could empty Post): integrated again with a tighter
  tolerance, and still open after that, the obligation is *unknown*, never refuted.

Rows are the offset patterns of a translation-invariant agent (all own cells of a pattern
share the endpoint offset; the worst own cell of each pattern is an end of its own-cell box
per axis, the squared distance to W being separable and convex per axis), or the
configurations of another agent.  When the rows fit :data:`EXACT_ROWS` and the time budget,
all are decided: *proved* when every one has a successor, *refuted* with a blocking
configuration.  Beyond that, :data:`SAMPLES` configurations (own cells on the boundary
layer and anywhere, the other members near the agent and anywhere) can only refute or pass.

Examples
--------
>>> from symabs.spec.parse import load_spec
>>> from symabs.theory.design import design
>>> o = workspace_obligation(design(load_spec("examples/paper_section6.toml")), "1")
>>> o.verdict.value, o.method
('proved', 'exhaustive')
"""

from __future__ import annotations

import itertools
import math
import time
from dataclasses import dataclass
from fractions import Fraction
from typing import TYPE_CHECKING

import numpy as np

from ..core.exact import count_text, frac_of_mpf
from ..core.status import Status
from ..model.trajectories import ReferenceSystem
from ..rigorous.lattice import lattice_error
from .budget import Clock
from .obligations import Obligation

if TYPE_CHECKING:  # pragma: no cover
    from ..theory.design import Design

__all__ = ["workspace_obligation", "workspace_rows", "EXACT_ROWS", "SAMPLES", "TIGHT_TOL"]

#: rows (offset patterns, or configurations) decided exhaustively when the time allows
EXACT_ROWS = 200_000
#: configurations of the sampled check beyond :data:`EXACT_ROWS`
SAMPLES = 3_000
#: the integration tolerance of the second pass over the open rows
TIGHT_TOL = 1e-11
#: the first pass's tolerance, relative to the smallest cell side (margins matter near W only)
COARSE_TOL = 1e-3
#: RK4 steps of the cheap pass that clears most rows before the 16-step one (issue 27)
FAST_STEPS = 2
FIRST_CHUNK = 32  # rows of the first chunk; later chunks grow while one takes < CHUNK_S
CHUNK_S = 1.0
CONFIRM = 64  # candidate rows per pass tested exactly, farthest from W first
_BAND = 1e-9  # rows the interval test leaves this close (relative) to r_i - eps: decided exactly
_CLAIM = "agent {i}: every configuration inside the workspace has a successor cell inside it"


@dataclass
class _Rows:
    """Own-cell boxes lo..hi (R, n) and centres: ``c = x_G + delta`` for the exact centre
    x_G of each own cell (translation invariant), or ``c = delta`` absolute (then lo = hi)."""

    lo: np.ndarray
    hi: np.ndarray
    delta: np.ndarray
    eps: np.ndarray
    relative: bool


class _Check:
    """One agent's rows and the three-way decision of the module docstring."""

    def __init__(self, D: Design, i: str, clock: Clock) -> None:
        self.D, self.i, self.clock = D, i, clock
        self.grid = D.required_grid()
        self.ref = ReferenceSystem.build(D.spec, i, D.parameters.m)
        self.A, self.n = len(self.ref.order), self.grid.dimension
        self.N = np.array(self.grid.counts, dtype=np.int64)
        self.h = np.array([float(x) for x in self.grid.h])
        self.L_F = D.field_lipschitz()
        z = D.agents[i].zeta
        self.r_lo = z.radius_lower()
        exact = z.radius_exact()
        self.r_hi = exact if exact is not None else frac_of_mpf(z.radius_iv(40).b)
        r = float(self.r_lo)
        self.r = r if Fraction(r) <= self.r_lo else math.nextafter(r, -math.inf)
        self.fast = True  # the cheap first pass (_first_pass) pays off
        self.pick = np.array(list(itertools.product(range(2), repeat=self.n)))  # (V, n)
        self.h_iv = _enclose(self.grid.h)
        self.lo_iv = _enclose(self.grid.lo)

    # -- integration ------------------------------------------------------------------
    def integrate(
        self, cfg_or_rel: np.ndarray, relative: bool, tol: float | None, steps: int | None = None
    ):
        X0 = (
            cfg_or_rel * self.h
            if relative
            else self.grid.centers(cfg_or_rel)  # absolute configurations
        )
        off = (
            [0] * self.n
            if relative
            else [a + h / 2 for a, h in zip(self.grid.lo, self.grid.h, strict=True)]
        )
        err = lattice_error(X0, off, self.grid.h, cfg_or_rel)
        steps = steps if steps is not None else 16 if tol is None else 64
        tol = COARSE_TOL * float(min(self.h)) if tol is None else tol
        with np.errstate(all="ignore"):
            X, eps, _ = self.ref.integrate_validated(
                X0, self.D.dt, steps, L_F=self.L_F, x0_err=err, nodes=False, tol=tol
            )
        delta = X[:, 0, :] - X0[:, 0, :] if relative else X[:, 0, :]
        return delta, np.asarray(eps, dtype=float)

    # -- the three-way decision -----------------------------------------------------------
    def corners(self, rows: _Rows) -> np.ndarray:
        """Centres relative to W's lower corner at the 2^n corners of each own-cell box
        (R, V, n); the signed distance to W is convex, so its largest value over the box
        is at a corner."""
        if not rows.relative:
            lo = np.array([float(x) for x in self.grid.lo])
            return (rows.delta - lo)[:, None, :]
        ends = np.stack([rows.lo, rows.hi], axis=1)  # (R, 2, n)
        pick = np.array(list(itertools.product(range(2), repeat=self.n)))  # (V, n)
        cells = ends[:, pick, np.arange(self.n)]  # (R, V, n)
        return (cells + 0.5) * self.h + rows.delta[:, None, :]

    def signed_distance(self, y: np.ndarray) -> np.ndarray:
        """dist(y, W) outside W, minus the depth inside (..., n) -> (...)."""
        L = self.N * self.h
        with np.errstate(invalid="ignore"):
            e = np.maximum(np.maximum(-y, y - L), 0.0)
            out = np.sqrt(np.sum(e * e, axis=-1))
            depth = np.min(np.minimum(y, L - y), axis=-1)
        return np.where(out > 0, out, -depth)

    def has_successor(self, rows: _Rows) -> np.ndarray:
        """sd(c, W) < r_i - eps at every own cell of the row: then for every chi_i within
        eps of c, B(chi_i, r_i) meets W (sd is 1-Lipschitz; inside W at depth delta, the
        point c + delta u lies in W), so a cell of W is a successor (planning:condition).
        Decided with outward-rounded float intervals (:meth:`sd_upper`); the rows the
        intervals leave within :data:`_BAND` of the bound are decided in exact rationals
        (:meth:`succeeds`), so no row is cleared by a float comparison."""
        sd = np.max(self.sd_upper(rows), axis=1)
        rho = _dn(self.r - rows.eps)  # <= r_lo - eps: r <= r_lo, one rounding
        ok = np.isfinite(rows.eps) & np.all(np.isfinite(rows.delta), axis=1) & np.isfinite(sd)
        with np.errstate(invalid="ignore"):
            clear = ok & (sd < rho)
            band = ok & ~clear & (sd - rho <= _BAND * (1.0 + np.abs(rho)))
        for k in np.flatnonzero(band):
            clear[k] = self.succeeds(rows, int(k))
        return clear

    def sd_upper(self, rows: _Rows) -> np.ndarray:
        """Upper bounds (R, V) of the signed distance to W at the corners of each own-cell
        box (:meth:`corners`), every float operation rounded outward (one ulp of
        :func:`numpy.nextafter` encloses a round-to-nearest result; the cell sides enter as
        enclosures of the rationals h)."""
        h_lo, h_hi = self.h_iv
        L_lo = _dn(self.N * h_lo)
        with np.errstate(all="ignore"):
            if rows.relative:
                ends = np.stack([rows.lo, rows.hi], axis=1)
                cells = ends[:, self.pick, np.arange(self.n)] + 0.5  # exact: small integers
                d = rows.delta[:, None, :]
                y_lo, y_hi = _dn(_dn(cells * h_lo) + d), _up(_up(cells * h_hi) + d)
            else:
                lo_lo, lo_hi = self.lo_iv
                y_lo = _dn(rows.delta - lo_hi)[:, None, :]
                y_hi = _up(rows.delta - lo_lo)[:, None, :]
            e = np.maximum(np.maximum(-y_lo, _up(y_hi - L_lo)), 0.0)
            s = np.zeros(e.shape[:-1])
            for a in range(self.n):
                s = _up(s + _up(e[..., a] * e[..., a]))
            out = np.where(np.any(e > 0, axis=-1), _up(np.sqrt(s)), 0.0)  # 0 is exact
            depth = np.minimum(np.min(y_lo, axis=-1), np.min(_dn(L_lo - y_hi), axis=-1))
            return np.where(out > 0, out, -depth)

    def succeeds(self, rows: _Rows, k: int) -> bool:
        """sd(c, W) < r_i - eps at every corner of row k's own-cell box, in exact rationals
        (the fallback of :meth:`has_successor`; r_i is the exact lower bound r_lo)."""
        rho = self.r_lo - Fraction(float(rows.eps[k]))
        g = self.grid
        for corner in self.pick:
            e2, outside = Fraction(0), False
            depth: Fraction | None = None
            for a in range(self.n):
                L = int(self.N[a]) * Fraction(g.h[a])
                d = Fraction(float(rows.delta[k, a]))
                if rows.relative:
                    cell = int((rows.lo, rows.hi)[int(corner[a])][k, a])
                    y = (cell + Fraction(1, 2)) * Fraction(g.h[a]) + d
                else:
                    y = d - Fraction(g.lo[a])
                e = max(-y, y - L, Fraction(0))
                outside |= e > 0
                e2 += e * e
                depth = min(y, L - y) if depth is None else min(depth, y, L - y)
            assert depth is not None  # n >= 1
            if (outside and not (rho > 0 and e2 < rho * rho)) or (not outside and -depth >= rho):
                return False
        return True

    def worst_cell(self, rows: _Rows, k: int) -> np.ndarray:
        """The own cell of row k farthest from W (the corner of largest signed distance)."""
        if not rows.relative:
            return rows.lo[k]
        sl = slice(k, k + 1)
        one = _Rows(rows.lo[sl], rows.hi[sl], rows.delta[sl], rows.eps[sl], True)
        sd = self.signed_distance(self.corners(one))[0]
        pick = np.array(list(itertools.product(range(2), repeat=self.n)))[int(np.argmax(sd))]
        return np.where(pick == 0, rows.lo[k], rows.hi[k])

    def candidates(self, rows: _Rows, todo: np.ndarray) -> np.ndarray:
        """Rows of ``todo`` whose float signed distance exceeds r_i + eps, farthest first
        (the exact test :meth:`blocks` decides)."""
        if not len(todo):
            return todo
        sub = _Rows(rows.lo[todo], rows.hi[todo], rows.delta[todo], rows.eps[todo], rows.relative)
        sd = np.max(self.signed_distance(self.corners(sub)), axis=1)
        with np.errstate(invalid="ignore"):
            far = np.isfinite(sd) & (sd > float(self.r_hi) + sub.eps)
        idx = np.flatnonzero(far)
        return todo[idx[np.argsort(-sd[idx])]]

    def blocks(self, rows: _Rows, k: int) -> bool:
        """dist(c, W) > r_i + eps at the worst own cell of row k, in exact arithmetic."""
        if not (np.isfinite(rows.eps[k]) and np.all(np.isfinite(rows.delta[k]))):
            return False
        cell = self.worst_cell(rows, k)
        g = self.grid
        d2 = Fraction(0)
        for a in range(self.n):
            lo, h = Fraction(g.lo[a]), Fraction(g.h[a])
            if rows.relative:
                y = (int(cell[a]) + Fraction(1, 2)) * h + Fraction(float(rows.delta[k, a]))
            else:
                y = Fraction(float(rows.delta[k, a])) - lo
            top = int(self.N[a]) * h
            e = max(-y, y - top, Fraction(0))
            d2 += e * e
        bound = self.r_hi + Fraction(float(rows.eps[k]))
        return d2 > bound * bound

    def configuration(self, rows: _Rows, k: int, rel: np.ndarray | None) -> list:
        if not rows.relative:
            return rel[k].tolist() if rel is not None else []
        own = self.worst_cell(rows, k)
        assert rel is not None  # relative rows come with their offset patterns
        return (own[None, :] + rel[k]).tolist()


def _up(x):
    return np.nextafter(x, np.inf)


def _dn(x):
    return np.nextafter(x, -np.inf)


def _enclose(qs) -> tuple[np.ndarray, np.ndarray]:
    """Float arrays lo <= q <= hi for the rationals ``qs`` (equal when q is a double)."""
    f = np.array([float(q) for q in qs])
    exact = np.array([Fraction(x) == q for x, q in zip(f, qs, strict=True)])
    return np.where(exact, f, _dn(f)), np.where(exact, f, _up(f))


def _patterns(N: np.ndarray, A: int, start: int, stop: int) -> np.ndarray:
    """Offset patterns number start..stop (mixed radix, each other member's offset per axis
    in -(N_k - 1) .. N_k - 1), member 0 at offset 0: (P, A, n)."""
    n = len(N)
    spans = np.tile(2 * N - 1, A - 1)
    flat = np.arange(start, stop, dtype=np.int64)
    if A == 1:
        return np.zeros((len(flat), 1, n), dtype=np.int64)
    digits = np.stack(np.unravel_index(flat, tuple(spans)), axis=-1).reshape(len(flat), A - 1, n)
    rel = digits - (N - 1)
    return np.concatenate([np.zeros((len(flat), 1, n), dtype=np.int64), rel], axis=1)


def _own_boxes(rel: np.ndarray, N: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The own cells whose members all lie in the grid, per pattern: a box lo..hi."""
    return np.maximum(0, -rel.min(axis=1)), N - 1 - np.maximum(0, rel.max(axis=1))


def workspace_obligation(
    D: Design, i: str, seed: int = 0, samples: int = SAMPLES, clock: Clock | None = None
) -> Obligation:
    """``agent.i.workspace``: every configuration inside the workspace has a successor inside
    it (module docstring: exhaustive when the rows fit, else sampled; three-way)."""
    t0 = time.perf_counter()
    clock = clock if clock is not None else Clock(None)
    ck = _Check(D, i, clock)
    ti = ck.ref.translation_invariant
    total = _rows(ck.N, ck.A, ti)
    res = _exhaustive(ck, ti, total) if total <= EXACT_ROWS else None
    exhaustive = res is not None
    if res is None:
        res = _sampled(ck, np.random.default_rng(seed), max(2, int(samples)), total)
    status, how, cex = res
    return Obligation(
        id=f"agent.{i}.workspace",
        label="remark:post:nonempty",
        claim=_CLAIM.format(i=i),
        verdict=status,
        method="exhaustive" if exhaustive else "sampling",
        detail=how,
        counterexample=cex,
        agent=i,
        seconds=time.perf_counter() - t0,
        premises=("bounds",),
        budget=None if exhaustive else f"{EXACT_ROWS:,} rows exhaustively, or the time budget",
    )


def _rows(N: np.ndarray, A: int, ti: bool) -> int:
    """Offset patterns (translation invariant) or configurations of A members on the grid."""
    if ti:
        return int(np.prod((2 * N - 1).astype(object) ** (A - 1)))
    return int(np.prod(N.astype(object))) ** A


def workspace_rows(D: Design, i: str) -> int:
    """The rows :func:`workspace_obligation` decides for agent i when they fit
    :data:`EXACT_ROWS` (verify runs the small checks first)."""
    ref = ReferenceSystem.build(D.spec, i, D.parameters.m)
    N = np.array(D.required_grid().counts, dtype=np.int64)
    return _rows(N, len(ref.order), ref.translation_invariant)


def _first_pass(ck: _Check, rel: np.ndarray, lo: np.ndarray, hi: np.ndarray, ti: bool, pre=None):
    """Centres and margins of the first pass (issue 27 item 2): every row integrated with
    :data:`FAST_STEPS` steps first; the rows it proves to have a successor keep that
    validated enclosure (any valid margin proves it, :meth:`_Check.has_successor`), the
    others are integrated as before (16 steps, :data:`COARSE_TOL`), so the rows left open,
    the blocking candidates and every counterexample are those of the 16-step pass.  While
    the fast pass clears under half of a chunk's rows it is skipped for the next chunk.
    ``pre``: the fast pass of these rows computed already (each row's values do not depend
    on the rows integrated with it, :func:`symabs.rigorous.integrate.validated_rk4`)."""
    if not ck.fast:
        return ck.integrate(rel, ti, None)
    d, e = pre if pre is not None else ck.integrate(rel, ti, None, steps=FAST_STEPS)
    d, e = np.array(d), np.array(e)
    ok = ck.has_successor(_Rows(lo, hi, d, e, ti))
    ck.fast = 2 * int(np.count_nonzero(ok)) >= len(ok)
    rest = np.flatnonzero(~ok)
    if len(rest):
        d[rest], e[rest] = ck.integrate(rel[rest], ti, None)
    return d, e


def _decide(ck: _Check, rows: _Rows, redo) -> tuple[np.ndarray, list[int], int]:
    """(open rows, blocking rows, rows cleared) after a tight second pass over the rows the
    first does not clear (``redo(idx)`` integrates them again); the blocking rows are those
    of the first pass that finds any, proved exactly (at most :data:`CONFIRM`)."""
    ok = ck.has_successor(rows)
    todo = np.flatnonzero(~ok)
    for second in (False, True):
        if second and len(todo):
            d, e = redo(todo)
            rows.delta[todo], rows.eps[todo] = d, e
            ok = ck.has_successor(rows)
            todo = todo[~ok[todo]]
        block = [int(k) for k in ck.candidates(rows, todo)[:CONFIRM] if ck.blocks(rows, int(k))]
        if block or not len(todo):
            break
    return todo, block, int(np.count_nonzero(ok))


def _rows_of(ck: _Check, ti: bool, start: int, stop: int):
    """Rows start..stop: (patterns or configurations, own-cell boxes lo, hi), the patterns
    no configuration has left out."""
    if ti:
        rel = _patterns(ck.N, ck.A, start, stop)
        lo, hi = _own_boxes(rel, ck.N)
        keep = np.all(lo <= hi, axis=1)  # patterns some configuration has
        return rel[keep], lo[keep], hi[keep]
    flat = np.arange(start, stop)
    members = np.stack(np.unravel_index(flat, (ck.grid.n_cells,) * ck.A), axis=-1)
    rel = ck.grid.unravel(members)
    return rel, rel[:, 0, :], rel[:, 0, :]


def _exhaustive(ck: _Check, ti: bool, total: int):
    """Every row, in growing chunks; None when the budget would not cover them all (then
    the sampled check runs in what is left)."""
    done = cleared = opened = 0
    chunk, c0 = FIRST_CHUNK, ck.clock.now()
    first_open = None
    pre: tuple[np.ndarray, np.ndarray] | None = None  # the fast pass of the rows after ``at``
    at = 0
    while done < total:
        if ck.clock.expired():
            return None
        ck.clock.note(f"workspace check of agent {ck.i}: {done:,} of {total:,} rows")
        stop, t_chunk = min(total, done + chunk), time.perf_counter()
        rel, lo, hi = _rows_of(ck, ti, done, stop)
        if len(rel):
            got = None
            if pre is not None:  # the chunk's kept rows follow each other in the prefetch
                got = (pre[0][at : at + len(rel)], pre[1][at : at + len(rel)])
                at += len(rel)
            d, e = _first_pass(ck, rel, lo, hi, ti, got)
            rows = _Rows(lo, hi, d, e, ti)
            todo, block, ok = _decide(ck, rows, lambda k, r=rel: ck.integrate(r[k], ti, TIGHT_TOL))
            cleared += ok
            if block:
                cex = _cex(ck, rows, block, rel)
                how = f"a blocking configuration after {done + len(rel):,} of {total:,} rows"
                return Status.REFUTED, how, cex
            if len(todo) and first_open is None:
                first_open = ck.configuration(rows, int(todo[0]), rel)
            opened += len(todo)
        done = stop
        spent = ck.clock.now() - c0  # in the budget's unit (CPU seconds)
        rate = spent / done
        if spent > 0.5 and rate * (total - done) > ck.clock.remaining():
            return None  # the rest would outlast the budget: sample in what is left
        took = time.perf_counter() - t_chunk
        if pre is None and ck.fast and done < total and took / chunk * total <= CHUNK_S:
            rest = _rows_of(ck, ti, done, total)[0]  # the fast pass of every row left, at once
            pre, at = ck.integrate(rest, ti, None, steps=FAST_STEPS), 0
        chunk = _next_chunk(chunk, took, 20_000)
    what = "offset patterns" if ti else "configurations"
    if opened:
        return (
            Status.UNKNOWN,
            f"all {total:,} {what}: {opened:,} undecided (Post empty under the proven "
            f"margin even at tol = {TIGHT_TOL:g}, yet not provably outside the workspace)",
            {"configuration": first_open, "undecided": opened},
        )
    return Status.PROVED, f"all {total:,} {what}: every one has a successor inside W", None


def _next_chunk(chunk: int, seconds: float, cap: int) -> int:
    """The next chunk: doubled while the last one took less than :data:`CHUNK_S` seconds
    (the validated integration is vectorised: its cost grows slowly with the rows), so a
    chunk ends close to the deadline; never smaller than the last."""
    return min(cap, chunk * 2) if seconds < CHUNK_S else chunk


def _cex(ck: _Check, rows: _Rows, block: list[int], rel: np.ndarray) -> dict:
    k = block[0]
    return {
        "blocking": len(block),
        "blocking_note": f"rows proved blocking in the chunk of the first (at most {CONFIRM})",
        "configuration": ck.configuration(rows, k, rel),
        "center_offset" if rows.relative else "center": rows.delta[k].tolist(),
        "eps": float(rows.eps[k]),
        "r": str(ck.r_hi),
        "reason": "dist(center, W) > r_i + eps (exact): no cell of W meets B(chi_i(dt), r_i)",
    }


def _sampled(ck: _Check, rng: np.random.Generator, S: int, total: int):
    """Boundary-layer and random own cells, members near and anywhere: refuted or passed."""
    cfg = _sample_configurations(ck, rng, S)
    done, opened = 0, 0
    chunk = FIRST_CHUNK
    pre: tuple[np.ndarray, np.ndarray] | None = None  # the fast pass of rows pre_at ..
    pre_at = 0
    while done < len(cfg):
        if ck.clock.expired():
            break
        ck.clock.note(f"sampled workspace check of agent {ck.i}: {done:,} of {len(cfg):,}")
        part, t_chunk = cfg[done : done + chunk], time.perf_counter()
        got = None
        if pre is not None:
            got = (
                pre[0][done - pre_at : done - pre_at + len(part)],
                pre[1][done - pre_at :][: len(part)],
            )
        d, e = _first_pass(ck, part, part[:, 0, :], part[:, 0, :], False, got)
        rows = _Rows(part[:, 0, :], part[:, 0, :], d, e, False)
        todo, block, _ = _decide(ck, rows, lambda k, p=part: ck.integrate(p[k], False, TIGHT_TOL))
        if block:
            return (
                Status.REFUTED,
                "a blocking configuration found by sampling",
                _cex(ck, rows, block, part),
            )
        opened += len(todo)
        done += len(part)
        spent = time.perf_counter() - t_chunk
        if pre is None and ck.fast and done < len(cfg) and spent / len(part) * len(cfg) <= CHUNK_S:
            pre, pre_at = ck.integrate(cfg[done:], False, None, steps=FAST_STEPS), done
        chunk = _next_chunk(chunk, spent, 2_000)
    bound = (
        f"{count_text(total)} rows > {EXACT_ROWS:,}"
        + ("; then the time budget" if done < len(cfg) else "")
        if total > EXACT_ROWS
        else "the time budget"
    )
    how = (
        f"sampled {done:,} of {len(cfg):,} configurations (own cells on the boundary layer "
        f"and anywhere; exhaustive check beyond its bound: {bound}); no blocking found"
    )
    if opened or done == 0:
        return Status.UNKNOWN, how + f"; {opened:,} undecided" if opened else how, None
    return Status.PASSED, how, None


def _sample_configurations(ck: _Check, rng: np.random.Generator, S: int) -> np.ndarray:
    N, n, A = ck.N, ck.n, ck.A
    own = rng.integers(0, N, size=(S, n))
    half = S // 2
    axis = rng.integers(0, n, size=half)
    own[np.arange(half), axis] = rng.integers(0, 2, size=half) * (N[axis] - 1)
    reach = np.maximum(1, np.ceil(float(ck.D.bounds.M) * float(ck.D.dt) / ck.h)).astype(np.int64)
    near = np.clip(own[:, None, :] + rng.integers(-reach, reach + 1, size=(S, A, n)), 0, N - 1)
    anywhere = rng.integers(0, N, size=(S, A, n))
    pick = rng.random((S, A, 1)) < 0.5
    cfg = np.where(pick, near, anywhere)
    cfg[:, 0, :] = own
    return cfg
