"""Agent i's robust game in SCOTS v0.2's files, for a real solver's cross-check.

``tf.scs`` (``#TYPE:TRANSITIONFUNCTION``, the arrays of SCOTS's ``TransitionFunction``):
states are the product states ``(q, l)`` of the game (:mod:`symabs.synthesis.game`) with the
task automaton, id ``q * S + l`` (l the configuration's flat index, lexicographic in the
members' row-major cells, as :meth:`symabs.engine.transys.AgentAbstraction.configurations`),
plus one sink state ``n_q * S`` (a member left the workspace: no input, never winning);
inputs are agent i's successor offsets (``game.json`` lists them); the posts of (state,
input) are the successor with every envelope move of the members, in the post automaton
state.  A state whose configuration is not allowed (obstacles, kept predicates) has no
input.  ``game.json`` holds the target set (reach: the accepting product states; with
obstacles or kept predicates, those inside the safe set of the allowed states, computed here
by the greatest fixed point, since they hold after the goal too) or the
safe set (safe: ``solve_invariance_game``), the ids' meaning and the premises the game
rests on.  So ``solve_reachability_game`` / ``solve_invariance_game`` on these files answer
the question ``symabs synthesize`` answers for a reach / safe task.  Co-Buchi and Buchi
tasks have no SCOTS solver: refused.  The files' layout is :mod:`symabs.synthesis.scots_layout`.

There is no fixed transition limit: :func:`export_estimate` gives, from the counts alone,
the peak bytes (the game's arrays, the N M count and pointer arrays, PRE) and seconds of
the export, refused with the estimate only when they exceed the games' memory budget
(:data:`symabs.synthesis.game.GAME_MEMORY`) or the tables' time budget
(:data:`symabs.engine.pattern_table.TIME_LIMIT_S`), both scaled by ``table --budget``.
"""

from __future__ import annotations

import itertools
import json
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..core.errors import SpecError
from ..engine.pattern_table import TIME_LIMIT_S
from ..spec.model import budget_refusal
from .controller import atomic_write
from .game import GAME_MEMORY, RobustGame
from .objectives import Acceptance
from .scots_layout import plain_lines, write_transition_function

__all__ = ["write_scs_game", "game_edges", "export_estimate", "ExportEstimate"]

#: States of one block of the two passes (its working set is a few arrays of this many
#: states x own successor slots x envelope moves).
_BLOCK_ENTRIES = 1 << 22
#: Rates measured on the project's 2-core machine under load (machine_py_loop_1e6_s 0.13:
#: 4.1e6 transitions per second and pass, 1.0e7 lines per second with
#: :func:`symabs.apps.bulk_io.decimal_lines`), so the time estimate errs long.
GENERATE_RATE = 4e6
WRITE_RATE = 1e7


def _offsets(game: RobustGame) -> tuple[np.ndarray, np.ndarray]:
    """The own successor offsets as inputs: (offsets (K, n), input id per successor slot,
    -1 where there is none), computed in blocks of states."""
    S, Q = game.successors.shape
    R = S // game.grid.n_cells
    n = game.grid.dimension
    counts = np.array(game.grid.counts, dtype=np.int64)
    span = 2 * counts - 1  # an offset o encodes as sum_k (o_k + counts_k - 1) * stride_k
    stride = np.cumprod(np.concatenate([[1], span[::-1][:-1]]))[::-1]
    per = max(1, _BLOCK_ENTRIES // max(1, Q))
    codes = []
    for lo in range(0, S, per):
        codes.append(np.unique(_codes(game, lo, min(S, lo + per), R, counts, stride)))
    uniq_codes = np.unique(np.concatenate(codes)) if codes else np.zeros(0, np.int64)
    uniq_codes = uniq_codes[uniq_codes >= 0]
    ids = np.full((S, Q), -1, dtype=np.int32)
    for lo in range(0, S, per):
        c = _codes(game, lo, min(S, lo + per), R, counts, stride)
        ok = c >= 0
        ids[lo : lo + len(c)][ok] = np.searchsorted(uniq_codes, c[ok])
    digits = (uniq_codes[:, None] // stride[None, :]) % span[None, :]
    offsets = (digits - (counts - 1)[None, :]).reshape(len(uniq_codes), n)
    return offsets, ids


def _codes(game: RobustGame, lo: int, hi: int, R: int, counts, stride) -> np.ndarray:
    """The offset codes of the successor slots of states lo..hi (-1: no successor)."""
    S = game.n_states
    succ = game.successors[lo:hi].astype(np.int64)
    valid = succ < S
    own = game.grid.unravel(np.arange(lo, hi) // R)
    u = game.grid.unravel(np.where(valid, succ, 0) // R)
    off = u - own[:, None, :] + (counts - 1)
    return np.where(valid, off @ stride, -1)


def _moves(game: RobustGame) -> int:
    return int(np.prod([len(e.offsets) for e in game.envelopes]))


def _block_edges(
    game: RobustGame, ids: np.ndarray, post_q: np.ndarray, q: int, lo: int, hi: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(pre, input, post) of the product states q * S + s, lo <= s < hi, each post of a
    (state, input) once, in ascending pre.  Distinct successor slots have distinct cells,
    hence inputs, and distinct envelope moves distinct landings: only the sink (a member
    leaving the workspace) can repeat, and is kept once per (state, input)."""
    S, n = game.n_states, game.grid.dimension
    counts = np.array(game.grid.counts)
    shape = game.shape
    succ = game.successors[lo:hi]
    s_idx, slot = np.nonzero(succ < S)
    s_idx = s_idx + lo
    live = game.allowed[s_idx]  # a configuration that is not allowed has no input
    s_idx, slot = s_idx[live], slot[live]
    t = game.successors[s_idx, slot].astype(np.int64)
    inp = ids[s_idx, slot].astype(np.int64)
    coords = np.stack(np.unravel_index(t, shape), axis=-1)  # (L, A n)
    strides = np.cumprod((1, *shape[::-1]))[:-1][::-1]
    p = post_q[q, s_idx].astype(np.int64)
    base = p * S + t
    sink = game.automaton.n_states * S
    per = []  # per member and envelope offset: (skip, lost, flat delta)
    for m, env in enumerate(game.envelopes, start=1):
        cols = coords[:, m * n : (m + 1) * n]
        R = game.regions[m] if m < len(game.regions) else None
        opts = []
        for e in env.offsets:
            c = cols + e
            inside = np.all((c >= 0) & (c < counts), axis=1)
            exists = inside.copy()
            if R is not None:  # a contract: a move outside R_j does not exist
                where = np.flatnonzero(inside)
                exists[where] = R[np.ravel_multi_index(tuple(c[where].T), game.grid.counts)]
            skip = (inside & ~exists) if env.leaves_loses else ~exists
            lost = ~inside if env.leaves_loses else np.zeros(len(t), dtype=bool)
            opts.append((skip, lost, int(e @ strides[m * n : (m + 1) * n])))
        per.append(opts)
    combos = list(itertools.product(*per))
    dest = np.full((len(t), max(1, len(combos))), -1, dtype=np.int64)
    for k, combo in enumerate(combos):
        skip = np.zeros(len(t), dtype=bool)
        lost = np.zeros(len(t), dtype=bool)
        for sk, lo_, _ in combo:
            skip |= sk
            lost |= lo_
        delta = sum(d for _, _, d in combo)
        ok = ~skip & ~lost
        dest[ok, k] = base[ok] + delta
        dest[~skip & lost, k] = sink
    at_sink = dest == sink
    dest[at_sink & (np.cumsum(at_sink, axis=1) > 1)] = -1  # the sink once per row
    keep = dest.reshape(-1) >= 0
    C = dest.shape[1]
    pre = np.repeat(q * S + s_idx, C)[keep]
    return pre, np.repeat(inp, C)[keep], dest.reshape(-1)[keep]


def _blocks(game: RobustGame) -> list[tuple[int, int, int]]:
    """(q, lo, hi): the product states in ascending id, in blocks."""
    S = game.n_states
    per = max(1, _BLOCK_ENTRIES // max(1, game.successors.shape[1] * _moves(game)))
    return [
        (q, lo, min(S, lo + per)) for q in range(game.automaton.n_states) for lo in range(0, S, per)
    ]


def game_edges(game: RobustGame) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, int]:
    """``(pre, input, post, offsets, n_states)`` of the product game (module docstring), all
    in memory (small games; :func:`write_scs_game` streams them in blocks)."""
    offsets, ids = _offsets(game)
    post_q = game.automaton.delta[:, game.labels.astype(np.int64)]
    got = [_block_edges(game, ids, post_q, q, lo, hi) for q, lo, hi in _blocks(game)]
    pre, inp, post = (np.concatenate([g[k] for g in got]) for k in range(3))
    return pre, inp, post, offsets, game.automaton.n_states * game.n_states + 1


@dataclass(frozen=True)
class ExportEstimate:
    """What an scs-game export needs, from the counts alone: transitions (at most),
    states N and inputs M, peak bytes (the game's arrays, the N M count arrays, PRE), text
    lines and seconds (:data:`GENERATE_RATE`, :data:`WRITE_RATE`)."""

    transitions: int
    states: int
    inputs: int
    bytes: int
    lines: int
    seconds: float


def _count_dtype(bound: int) -> np.dtype:
    for dt in (np.uint8, np.uint16, np.uint32):
        if bound <= np.iinfo(dt).max:
            return np.dtype(dt)
    return np.dtype(np.int64)


def export_estimate(game: RobustGame, inputs: int | None = None) -> ExportEstimate:
    """The estimate of :func:`write_scs_game` for ``game`` (``inputs`` M, when known)."""
    S, nq = game.n_states, game.automaton.n_states
    moves = _moves(game)
    T = int(np.count_nonzero(game.successors < S)) * nq * moves
    N = nq * S + 1
    M = inputs if inputs is not None else _input_bound(game)
    cursor = 4 if T < 2**31 else 8
    counts_b = _count_dtype(nq * moves).itemsize + _count_dtype(moves).itemsize
    pre_b = 4 if N < 2**31 else 8
    own = game.successors.nbytes + game.labels.nbytes + game.allowed.nbytes
    ids = game.successors.size * 4  # the input id of every successor slot
    block = _BLOCK_ENTRIES * 8 * 16  # one block's transitions and their sorts
    peak = own + ids + block + N * M * (counts_b + cursor) + T * pre_b
    lines = 3 * N * M + T
    return ExportEstimate(T, N, M, int(peak), lines, 2 * T / GENERATE_RATE + lines / WRITE_RATE)


def _input_bound(game: RobustGame) -> int:
    """The distinct own successor offsets (the inputs M), counted on the successor table."""
    return max(1, len(_offsets(game)[0]))


def _transition_arrays(
    game: RobustGame, ids: np.ndarray, M: int
) -> tuple[dict[str, list[np.ndarray]], int]:
    """NO_PRE, NO_POST, PRE_PTR and PRE (:mod:`symabs.synthesis.scots_layout`) in two
    passes over the blocks: counts, then each block's pre states written at the end of
    their (post, input) groups' free space, blocks in descending order (so every group is
    ascending and its pointer ends at its start: PRE_PTR)."""
    S, nq = game.n_states, game.automaton.n_states
    N, moves = nq * S + 1, _moves(game)
    post_q = game.automaton.delta[:, game.labels.astype(np.int64)]
    no_pre = np.zeros(N * M - M, dtype=_count_dtype(nq * moves))  # every post but the sink
    sink_pre = np.zeros(M, dtype=np.int64)
    no_post = np.zeros(N * M, dtype=_count_dtype(moves))
    blocks = _blocks(game)
    T = 0
    for q, lo, hi in blocks:
        pre, inp, post = _block_edges(game, ids, post_q, q, lo, hi)
        T += len(pre)
        key, cnt = np.unique(post * M + inp, return_counts=True)
        at_sink = key >= (N - 1) * M
        no_pre[key[~at_sink]] += cnt[~at_sink].astype(no_pre.dtype)
        sink_pre[key[at_sink] - (N - 1) * M] += cnt[at_sink]
        k2, c2 = np.unique(pre * M + inp, return_counts=True)
        no_post[k2] = c2
    cur = np.zeros(N * M, dtype=np.int32 if T < 2**31 else np.int64)
    np.cumsum(no_pre, dtype=cur.dtype, out=cur[: N * M - M])
    cur[N * M - M :] = int(cur[N * M - M - 1]) + np.cumsum(sink_pre)  # the sink's M groups
    PRE = np.empty(T, dtype=np.int32 if N < 2**31 else np.int64)
    for q, lo, hi in reversed(blocks):  # descending pre ids: fill each group from its end
        pre, inp, post = _block_edges(game, ids, post_q, q, lo, hi)
        key = post * M + inp
        order = np.argsort(key, kind="stable")  # pre ascending within each key
        key, pre = key[order], pre[order]
        uk, first, cnt = np.unique(key, return_index=True, return_counts=True)
        rank = np.arange(len(key)) - np.repeat(first, cnt)
        start = cur[uk].astype(np.int64) - cnt
        PRE[np.repeat(start, cnt) + rank] = pre
        cur[uk] = start.astype(cur.dtype)
    arrays = {
        "NO_PRE": [no_pre, sink_pre],
        "NO_POST": [no_post],
        "PRE_PTR": [cur],
        "PRE": [PRE],
    }
    return arrays, T


def _safe_set(game: RobustGame) -> np.ndarray:
    """The product states from which agent i keeps the allowed configurations forever (the
    greatest fixed point of :mod:`symabs.synthesis.fixed_points`, as a reach game uses)."""
    from .fixed_points import solve

    aut = game.automaton
    every = np.ones(aut.n_states, dtype=bool)
    return solve(game, game.labels, game.allowed, aut.delta, every, Acceptance.SAFE).win


def _check_budget(
    game: RobustGame, est: ExportEstimate, memory_limit: int, time_limit_s: float
) -> None:
    """Refuse the export with its estimate when it does not fit the budgets."""
    what = (
        f"the scs-game export of agent {game.agent} ({est.states:,} states x {est.inputs} "
        f"inputs, up to {est.transitions:,} transitions, {est.lines:,} lines)"
    )
    if est.bytes > memory_limit:
        raise budget_refusal(
            "--format", "scs-game", what, est.bytes, memory_limit, "bytes", bytes_per_unit=1
        )
    if est.seconds > time_limit_s:
        raise budget_refusal(
            "--format",
            "scs-game",
            what,
            round(est.seconds),
            round(time_limit_s),
            "seconds",
            bytes_per_unit=0,
            hint="raise it with --budget",
        )


def write_scs_game(
    directory: str | Path,
    game: RobustGame,
    memory_limit: int = GAME_MEMORY,
    time_limit_s: float = TIME_LIMIT_S,
    encode: Callable[[np.ndarray], Iterable[bytes]] = plain_lines,
) -> dict:
    """Write ``tf.scs`` and ``game.json`` of the product game into ``directory`` (temporary
    names, renamed): the transitions are generated twice, in blocks of states (counting,
    then placing each pre state in its (post, input) group), so the peak memory is the
    count arrays and PRE, not the transitions.  Refused with the estimate
    (:func:`export_estimate`) when its bytes exceed ``memory_limit`` (the games' budget) or
    its seconds ``time_limit_s`` (the tables' budget); ``encode`` writes an array's lines."""
    aut = game.automaton
    if aut.acceptance not in (Acceptance.REACH, Acceptance.SAFE):
        raise SpecError(
            f"tasks.{game.agent}",
            aut.acceptance.value,
            "SCOTS solves reachability and invariance games only (a reach, reach_avoid, safe or "
            "ltl task)",
        )
    offsets, ids = _offsets(game)
    M = max(1, len(offsets))
    est = export_estimate(game, M)
    _check_budget(game, est, memory_limit, time_limit_s)
    arrays, T = _transition_arrays(game, ids, M)
    N = est.states
    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    S = game.n_states
    post_q = aut.delta[:, game.labels.astype(np.int64)]
    good = game.allowed[None, :] & aut.accepting_mask()[post_q]
    if aut.acceptance is Acceptance.REACH and not game.allowed.all():
        good &= _safe_set(game)  # obstacles hold after the goal too
    meta: dict[str, Any] = {
        "agent": game.agent,
        "order": list(game.order),
        "grid_counts": list(game.grid.counts),
        "state_id": "q * S + l: l the configuration's flat index (members' row-major cells, "
        "lexicographic in the members), q the automaton state before reading l's label",
        "configurations": S,
        "automaton_states": aut.n_states,
        "sink": N - 1,
        "inputs": offsets.tolist(),
        "acceptance": aut.acceptance.value,
        "solver": "solve_reachability_game"
        if aut.acceptance is Acceptance.REACH
        else "solve_invariance_game",
        ("target" if aut.acceptance is Acceptance.REACH else "safe"): np.flatnonzero(
            good.reshape(-1)
        ).tolist(),
        "initial_automaton_state": aut.initial,
        "transitions": T,
        "rests_on": [e.obligation.id for e in game.envelopes]
        + [f"agent.{game.agent}.planning"]
        + (["synthesis.contracts"] if any(R is not None for R in game.regions) else []),
        "envelopes": [e.to_json() for e in game.envelopes],
        # contract regions (docs/synthesis.md "Contracts"): the own one kept, the members'
        # moves restricted to them; a game with contracts also rests on synthesis.contracts
        "contracts": {
            a: int(np.count_nonzero(R))
            for a, R in zip(game.order, game.regions, strict=False)
            if R is not None
        },
    }

    def tf(tmp: Path) -> None:
        with open(tmp, "wb") as fh:
            write_transition_function(fh, N, M, arrays, encode)

    atomic_write(out / "tf.scs", tf)
    atomic_write(out / "game.json", lambda tmp: tmp.write_text(json.dumps(meta) + "\n"))
    return {"transitions": out / "tf.scs", "game": out / "game.json"}
