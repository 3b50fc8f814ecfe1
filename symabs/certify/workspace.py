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
  within a relative band of the bound (:class:`symabs.certify.workspace_check.WorkspaceCheck`,
  ``tests/test_verify_speed_equivalence.py``);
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

import time
from typing import TYPE_CHECKING

import numpy as np

from ..core.exact import count_text
from ..core.status import Status
from ..model.trajectories import ReferenceSystem
from .budget import Clock
from .obligations import Obligation
from .workspace_check import WorkspaceCheck as _Check
from .workspace_check import WorkspaceRows as _Rows
from .workspace_check import kernel_choice

if TYPE_CHECKING:  # pragma: no cover
    from ..theory.design import Design

__all__ = ["workspace_obligation", "workspace_rows", "EXACT_ROWS", "SAMPLES", "TIGHT_TOL"]

#: rows (offset patterns, or configurations) decided exhaustively when the time allows
EXACT_ROWS = 200_000
#: configurations of the sampled check beyond :data:`EXACT_ROWS`
SAMPLES = 3_000
#: the integration tolerance of the second pass over the open rows
TIGHT_TOL = 1e-11
#: (RK4 steps, halvings) of the tight passes: the halvings are capped, since refining a
#: trajectory across a saturation kink to TIGHT_TOL can take minutes per row (issue 24
#: item 5: a 5-member, m = 3 row took 85 s with 20 halvings and 5 s with 4)
TIGHT_TIERS = ((64, 2), (64, 4))
#: (RK4 steps, halvings) of the cheap tiers that clear most rows before the 16-step pass
#: (issue 27 item 2; Section 6 agent 4: 2,853 of 3,000 sampled rows cleared by the first)
FAST_TIERS = ((1, 0), (2, 0))
FIRST_CHUNK = 32  # rows of the first chunk; later chunks grow while one takes < CHUNK_S
CHUNK_S = 1.0
CONFIRM = 64  # candidate rows per pass tested exactly, farthest from W first
_CLAIM = "agent {i}: every configuration inside the workspace has a successor cell inside it"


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
    with kernel_choice(clock):  # the numpy path when compiling would not fit the budget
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
    """Centres and margins of the first pass (issue 27 item 2): the rows are integrated in
    the cheap tiers :data:`FAST_TIERS` (a few RK4 steps without halving) first; the rows a
    tier proves to have a successor keep that validated enclosure (any valid margin proves
    it: the rule's cell meets B(chi_i(dt), r_i), :meth:`~.WorkspaceCheck.has_successor`), the others
    go to the next tier and at last are integrated as before (16 steps, :data:`~.COARSE_TOL`),
    so the rows left open, the blocking candidates and every counterexample are those of
    the 16-step pass.  While the first tier clears under half of a chunk's rows the cheap
    tiers are skipped for the next chunk.  ``pre``: the first tier of these rows computed
    already (each row's values do not depend on the rows integrated with it,
    :func:`symabs.rigorous.integrate.validated_rk4`)."""
    if not ck.fast:
        return ck.integrate(rel, ti, None)
    d = e = None
    todo = np.arange(len(rel))
    for t, (steps, depth) in enumerate(FAST_TIERS):
        if t == 0 and pre is not None:
            dt, et = pre
        else:
            dt, et = ck.integrate(rel[todo], ti, None, steps=steps, depth=depth)
        if d is None or e is None:
            d, e = np.array(dt), np.array(et)
        else:
            d[todo], e[todo] = dt, et
        ok = ck.has_successor(_Rows(lo[todo], hi[todo], d[todo], e[todo], ti))
        if t == 0:
            ck.fast = 2 * int(np.count_nonzero(ok)) >= len(ok)
        todo = todo[~ok]
        if not len(todo):
            break
    assert d is not None and e is not None  # FAST_TIERS is not empty
    if len(todo):
        d[todo], e[todo] = ck.integrate(rel[todo], ti, None)
    return d, e


def _tight_text() -> str:
    return ", then ".join(f"{s} steps, {d} halvings" for s, d in TIGHT_TIERS)


def _tier0(ck: _Check, rel: np.ndarray, ti: bool):
    """The first cheap tier of :func:`_first_pass` for rows ``rel`` (the prefetch)."""
    steps, depth = FAST_TIERS[0]
    return ck.integrate(rel, ti, None, steps=steps, depth=depth)


def _decide(ck: _Check, rows: _Rows, redo) -> tuple[np.ndarray, list[int], int]:
    """(open rows, blocking rows, rows cleared) after the tight passes :data:`TIGHT_TIERS`
    over the rows the first does not clear (``redo(idx, steps, depth)`` integrates them
    again; a row keeps the pair of smaller margin: each is proven); the blocking rows are
    those of the first pass that finds any, proved exactly (at most :data:`CONFIRM`).  A
    tight pass the budget cannot afford (:meth:`~.WorkspaceCheck.affords`) is skipped: the rows stay
    open (undecided, never cleared)."""
    ok = ck.has_successor(rows)
    todo = np.flatnonzero(~ok)
    for t in range(len(TIGHT_TIERS) + 1):
        if t and len(todo):
            if not ck.affords(len(todo), *TIGHT_TIERS[t - 1]):
                break
            d, e = redo(todo, *TIGHT_TIERS[t - 1])
            with np.errstate(invalid="ignore"):
                better = np.isfinite(e) & ~(e >= rows.eps[todo])
            rows.delta[todo[better]], rows.eps[todo[better]] = d[better], e[better]
            got = ck.has_successor(rows.take(todo))
            ok[todo] = got
            todo = todo[~got]
        block = [int(k) for k in ck.candidates(rows, todo)[:CONFIRM] if ck.blocks(rows, int(k))]
        if block or not len(todo):
            break
    return todo, block, int(np.count_nonzero(ok))


def _open_rows(ck: _Check, rows: _Rows, todo: np.ndarray, block: list[int], w: np.ndarray):
    """(undecided configurations, blocking rows) of the rows ``todo`` left open by
    :func:`_decide`: counted as the engine counts them (:meth:`~.WorkspaceCheck.empties`), row k
    weighted by w[k] (its orbit's size); a row with a blocking configuration that the
    candidates missed is found here, exactly."""
    if block or not len(todo):
        return 0, block
    undecided = blocking = 0
    for v in np.unique(w[todo]):
        e = ck.empties(rows.take(todo[w[todo] == v]))
        undecided, blocking = undecided + int(v) * e.undecided, blocking + e.blocking
    if blocking:
        block = [int(k) for k in todo if ck.blocks(rows, int(k))][:CONFIRM]
    return undecided, block


def _rows_of(ck: _Check, ti: bool, start: int, stop: int):
    """Rows start..stop: (patterns or configurations, own-cell boxes lo, hi, weights), the
    patterns no configuration has left out; of the patterns, only the representative of each
    orbit of the proved symmetries (:meth:`~.WorkspaceCheck.orbits`), weighted by the orbit's size."""
    if ti:
        rel = _patterns(ck.N, ck.A, start, stop)
        lo, hi = _own_boxes(rel, ck.N)
        keep = np.all(lo <= hi, axis=1)  # patterns some configuration has
        rep, w = ck.orbits(rel[keep])
        return rel[keep][rep], lo[keep][rep], hi[keep][rep], w
    flat = np.arange(start, stop)
    members = np.stack(np.unravel_index(flat, (ck.grid.n_cells,) * ck.A), axis=-1)
    rel = ck.grid.unravel(members)
    return rel, rel[:, 0, :], rel[:, 0, :], np.ones(len(rel), dtype=np.int64)


def _exhaustive(ck: _Check, ti: bool, total: int):
    """Every row, in growing chunks; None when the budget would not cover them all (then
    the sampled check runs in what is left)."""
    done = cleared = opened = integrated = 0
    chunk, c0 = FIRST_CHUNK, ck.clock.now()
    first_open = None
    pre: tuple[np.ndarray, np.ndarray] | None = None  # the fast pass of the rows after ``at``
    at = 0
    while done < total:
        if ck.clock.expired():
            return None
        ck.clock.note(f"workspace check of agent {ck.i}: {done:,} of {total:,} rows")
        stop, t_chunk = min(total, done + chunk), time.perf_counter()
        rel, lo, hi, w = _rows_of(ck, ti, done, stop)
        integrated += len(rel)
        if len(rel):
            got = None
            if pre is not None:  # the chunk's kept rows follow each other in the prefetch
                got = (pre[0][at : at + len(rel)], pre[1][at : at + len(rel)])
                at += len(rel)
            d, e = _first_pass(ck, rel, lo, hi, ti, got)
            rows = _Rows(lo, hi, d, e, ti)
            todo, block, ok = _decide(
                ck, rows, lambda k, s, dp, r=rel: ck.integrate(r[k], ti, TIGHT_TOL, s, dp)
            )
            cleared += ok
            undecided, block = _open_rows(ck, rows, todo, block, w)
            if block:
                cex = _cex(ck, rows, block, rel)
                how = f"a blocking configuration after {done + len(rel):,} of {total:,} rows"
                return Status.REFUTED, how, cex
            if undecided and first_open is None:
                first_open = ck.configuration(rows, int(todo[0]), rel)
            opened += undecided
        done = stop
        spent = ck.clock.now() - c0  # in the budget's unit (CPU seconds)
        rate = spent / done
        if spent > 0.5 and rate * (total - done) > ck.clock.remaining():
            return None  # the rest would outlast the budget: sample in what is left
        took = time.perf_counter() - t_chunk
        if pre is None and ck.fast and done < total and took / chunk * total <= CHUNK_S:
            rest = _rows_of(ck, ti, done, total)[0]  # the fast pass of every row left, at once
            pre, at = _tier0(ck, rest, ti), 0
        chunk = _next_chunk(chunk, took, 20_000)
    what = "offset patterns" if ti else "configurations"
    if integrated < total and ti:
        what += f" ({integrated:,} orbits of {len(ck.group)} proved symmetries)"
    if opened:
        return (
            Status.UNKNOWN,
            f"all {total:,} {what}: {opened:,} configurations undecided (Post empty under "
            f"the proven margin even at tol = {TIGHT_TOL:g} ({_tight_text()}), yet not "
            "provably outside the "
            "workspace: r_i - eps <= 0 near a cell face, or the ball near the edge of W)",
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
        todo, block, _ = _decide(
            ck, rows, lambda k, s, dp, p=part: ck.integrate(p[k], False, TIGHT_TOL, s, dp)
        )
        undecided, block = _open_rows(ck, rows, todo, block, np.ones(len(part), np.int64))
        if block:
            return (
                Status.REFUTED,
                "a blocking configuration found by sampling",
                _cex(ck, rows, block, part),
            )
        opened += undecided
        done += len(part)
        spent = time.perf_counter() - t_chunk
        if pre is None and ck.fast and done < len(cfg) and spent / len(part) * len(cfg) <= CHUNK_S:
            pre, pre_at = _tier0(ck, cfg[done:], False), done
        chunk = _next_chunk(chunk, spent, 2_000)
    how = (
        f"sampled {done:,} of {len(cfg):,} configurations (own cells on the boundary layer "
        f"and anywhere), no blocking found; {_why_sampled(total, done < len(cfg))}"
    )
    if opened or done == 0:
        return (
            Status.UNKNOWN,
            how + f"; {opened:,} configurations undecided" if opened else how,
            None,
        )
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


def _why_sampled(total: int, cut: bool) -> str:
    """Why a workspace check sampled instead of counting every configuration, in words:
    its rows are above :data:`EXACT_ROWS`, or the time budget ran out first (``cut``: the
    sampling too stopped at the budget).

    Examples
    --------
    >>> _why_sampled(10, False)
    'not checked exhaustively: the time budget ran out before its 10 rows were all checked'
    >>> _why_sampled(300_000, True)[:60]
    'not checked exhaustively: its 300,000 rows are more than the'
    """
    if total > EXACT_ROWS:
        return (
            f"not checked exhaustively: its {count_text(total)} rows are more than the "
            f"{EXACT_ROWS:,} an exhaustive check takes"
            + ("; the sampling stopped at the time budget" if cut else "")
        )
    return (
        "not checked exhaustively: the time budget ran out before its "
        f"{count_text(total)} rows were all checked"
    )
