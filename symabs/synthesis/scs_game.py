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
"""

from __future__ import annotations

import itertools
import json
from pathlib import Path
from typing import Any

import numpy as np

from ..core.errors import SpecError
from ..spec.model import budget_refusal
from .controller import atomic_write
from .game import RobustGame
from .objectives import Acceptance
from .scots_layout import plain_lines, scots_arrays, transition_parts, write_transition_function

__all__ = ["write_scs_game", "game_edges", "SCS_GAME_LIMIT"]

#: Transitions an scs-game export may write (about 10 bytes each as text).
SCS_GAME_LIMIT = 20_000_000


def _offsets(game: RobustGame) -> tuple[np.ndarray, np.ndarray]:
    """The own successor offsets as inputs: (offsets (K, n), input id per successor slot)."""
    S = game.n_states
    R = S // game.grid.n_cells
    succ = game.successors.astype(np.int64)
    valid = succ < S
    own = game.grid.unravel(np.arange(S) // R)
    u = game.grid.unravel(np.where(valid, succ, 0) // R)
    off = u - own[:, None, :]
    uniq, inv = np.unique(off[valid], axis=0, return_inverse=True)
    ids = np.full(succ.shape, -1, dtype=np.int64)
    ids[valid] = inv.reshape(-1)
    return uniq, ids


def game_edges(game: RobustGame) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, int]:
    """``(pre, input, post, offsets, n_states)`` of the product game (module docstring)."""
    aut = game.automaton
    S, nq, n = game.n_states, game.automaton.n_states, game.grid.dimension
    counts = np.array(game.grid.counts)
    offsets, ids = _offsets(game)
    sink = nq * S
    shape = game.shape
    A = len(game.order)
    succ = game.successors.astype(np.int64)
    s_idx, slot = np.nonzero(succ < S)
    live = game.allowed[s_idx]  # a configuration that is not allowed has no input
    s_idx, slot = s_idx[live], slot[live]
    t = succ[s_idx, slot]
    inp = ids[s_idx, slot]
    cfg = np.stack(np.unravel_index(t, shape), axis=-1).reshape(len(t), A, n)
    combos = list(itertools.product(*(range(len(e.offsets)) for e in game.envelopes)))
    parts: tuple[list[np.ndarray], list[np.ndarray], list[np.ndarray]] = ([], [], [])
    post_q = aut.delta[:, game.labels.astype(np.int64)]  # (nq, S)
    for combo in combos:
        land = cfg.copy()
        lost = np.zeros(len(t), dtype=bool)
        skip = np.zeros(len(t), dtype=bool)
        for m, (env, k) in enumerate(zip(game.envelopes, combo, strict=True), start=1):
            land[:, m, :] += env.offsets[k]
            out = ~np.all((land[:, m, :] >= 0) & (land[:, m, :] < counts), axis=1)
            (lost if env.leaves_loses else skip)[:] |= out
        keep = ~skip
        ok = keep & ~lost
        flat = np.zeros(len(t), dtype=np.int64)
        if ok.any():
            flat[ok] = np.ravel_multi_index(tuple(land[ok].reshape(int(ok.sum()), -1).T), shape)
        for q in range(nq):
            p = post_q[q, s_idx]
            dest = np.where(lost, sink, p * S + flat)
            parts[0].append(q * S + s_idx[keep])
            parts[1].append(inp[keep])
            parts[2].append(dest[keep])
    pre, inputs, post = (np.concatenate(x) if x else np.zeros(0, np.int64) for x in parts)
    # SCOTS lists each post of (state, input) once
    key = np.unique(np.stack([pre, inputs, post], axis=1), axis=0)
    return key[:, 0], key[:, 1], key[:, 2], offsets, nq * S + 1


def _safe_set(game: RobustGame) -> np.ndarray:
    """The product states from which agent i keeps the allowed configurations forever (the
    greatest fixed point of :mod:`symabs.synthesis.fixed_points`, as a reach game uses)."""
    from .fixed_points import solve

    aut = game.automaton
    every = np.ones(aut.n_states, dtype=bool)
    return solve(game, game.labels, game.allowed, aut.delta, every, Acceptance.SAFE).win


def write_scs_game(directory: str | Path, game: RobustGame, limit: int = SCS_GAME_LIMIT) -> dict:
    """Write ``tf.scs`` and ``game.json`` of the product game into ``directory`` (temporary
    names, renamed); refused over ``limit`` transitions (estimated first)."""
    aut = game.automaton
    if aut.acceptance not in (Acceptance.REACH, Acceptance.SAFE):
        raise SpecError(
            f"tasks.{game.agent}",
            aut.acceptance.value,
            "SCOTS solves reachability and invariance games only (a reach, reach_avoid, safe or "
            "ltl task)",
        )
    est = int(np.count_nonzero(game.successors < game.n_states)) * aut.n_states
    est *= int(np.prod([len(e.offsets) for e in game.envelopes]))
    if est > limit:
        raise budget_refusal(
            "--format",
            "scs-game",
            f"the scs-game export of agent {game.agent}",
            est,
            limit,
            "transitions",
            bytes_per_unit=10,
        )
    pre, inp, post, offsets, N = game_edges(game)
    M = max(1, len(offsets))
    arrays = scots_arrays(pre, inp, post, N, M)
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
        "transitions": int(len(pre)),
        "rests_on": [e.obligation.id for e in game.envelopes] + [f"agent.{game.agent}.planning"],
        "envelopes": [e.to_json() for e in game.envelopes],
    }
    parts = transition_parts(arrays)

    def tf(tmp: Path) -> None:
        with open(tmp, "wb") as fh:
            write_transition_function(fh, N, M, parts, plain_lines)

    atomic_write(out / "tf.scs", tf)
    atomic_write(out / "game.json", lambda tmp: tmp.write_text(json.dumps(meta) + "\n"))
    return {"transitions": out / "tf.scs", "game": out / "game.json"}
