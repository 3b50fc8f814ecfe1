"""Fixed points of a robust game on its product with a task automaton (vectorised numpy).

A product state is ``(q, s)``: configuration s, automaton state q before reading s's label
(:mod:`symabs.synthesis.objectives`); its post-state is ``p = delta[q, label(s)]`` and every
successor is ``(p, s')``.  Hence the product's robust predecessor is
``Pre(W)[q, s] = CPre(W[p])[s]`` with the game's :meth:`~symabs.synthesis.game.RobustGame.cpre`
(an erosion over the members' cell axes, a union over i's successors), computed once per
automaton state p whose row changed.  With ``G[q, s] = allowed[s] and p accepting``:

* reach: the least fixed point X = (G & S) | (allowed & Pre(X)), the attractor of the
  accepting states inside the safe set S = nu Y. allowed & Pre(Y) (obstacles and kept
  predicates hold at every step, after the goal too; a configuration without a successor
  is not in S when some configuration is not allowed; S is everything when every
  configuration is allowed); ``rank`` is the round a state joined it (0: accepting now,
  and the run can stay in S);
* safe: the greatest fixed point X = G & Pre(X) (rank 0 on it);
* co-Buchi (reach and stay): mu X. nu Y. (G & Pre(Y)) | (allowed & Pre(X)); ``rank`` is the
  outer round (the level: it never increases along the controller's runs and stays
  constant only inside G);
* Buchi (patrol): nu Z. mu X. (G & Pre(Z)) | (allowed & Pre(X)); ``rank`` is the attractor
  rank of the last inner fixed point (0: G & Pre(Z)).

Losing states have rank -1.  The controller (:mod:`symabs.synthesis.controller`) allows, at a
winning state of rank r, the successors whose worst envelope move has rank < r (reach, Buchi
r > 0, co-Buchi), <= r inside G (co-Buchi), or is winning (safe, Buchi r = 0, reach r = 0:
the accepting states of a reach automaton are closed under its transitions, so the run
stays at rank 0 inside S).

Examples
--------
A 1-D chain 0 - 1 - 2 - 3 where agent i moves one cell left or right (no members), target
cell 3:

>>> import numpy as np
>>> class Chain:
...     n_states = 4
...     successors = np.array([[1, 4], [0, 2], [1, 3], [2, 4]])
...     def eroded(self, W):                       # no members: nothing to erode
...         return np.concatenate([W, [False]])
>>> from symabs.synthesis.objectives import Acceptance
>>> delta = np.array([[0, 1], [1, 1]])
>>> sol = solve(Chain(), np.array([0, 0, 0, 1]), np.ones(4, bool), delta, np.array([False, True]),
...             Acceptance.REACH)
>>> sol.rank[0].tolist(), sol.iterations
([3, 2, 1, 0], 4)
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol, cast

import numpy as np
import numpy.typing as npt

from .objectives import Acceptance

__all__ = ["Solution", "solve", "ProductPre", "MAX_ROUNDS", "live_states"]

#: Rounds of any one fixed-point loop before it stops as unknown (budget).
MAX_ROUNDS = 100_000


class _Game(Protocol):
    @property
    def n_states(self) -> int: ...

    successors: np.ndarray

    def eroded(self, W: np.ndarray) -> np.ndarray: ...


@dataclass
class Solution:
    """Winning product states, their ranks (-1 losing), rounds of Pre and seconds;
    ``complete`` False when :data:`MAX_ROUNDS` stopped a loop (then nothing is winning)."""

    win: np.ndarray  # (n_q, S) bool
    rank: np.ndarray  # (n_q, S) int32
    iterations: int
    cpre_calls: int
    seconds: float
    complete: bool = True


class ProductPre:
    """Pre on the product: per automaton state q and post-state p, the states s with
    ``delta[q, label(s)] = p`` (indices computed once) get CPre(W[p]) there; the erosion of a
    row is computed once per change of the row; ``only`` restricts the states computed
    (the others are False)."""

    def __init__(self, game: _Game, labels: np.ndarray, delta: np.ndarray) -> None:
        from .kernels import any_successor

        self.game, self._any, self.delta = game, any_successor, delta
        lab = labels.astype(np.intp)
        present = np.flatnonzero(np.bincount(lab))  # the labels that occur
        small = np.int8 if delta.max(initial=0) < 127 else np.int64
        self.post = cast("npt.NDArray[np.signedinteger[Any]]", delta.astype(small)[:, lab])
        self.groups = [
            [(int(p), np.flatnonzero(row == p)) for p in np.unique(delta[q, present])]
            for q, row in enumerate(self.post)
        ]
        self._eroded: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        self.calls = 0

    def _ext(self, W: np.ndarray, p: int) -> np.ndarray:
        got = self._eroded.get(p)
        if got is not None and np.array_equal(got[0], W[p]):
            return got[1]
        self.calls += 1
        ext = self.game.eroded(W[p])
        self._eroded[p] = (W[p].copy(), ext)
        return ext

    def __call__(self, W: np.ndarray, only: np.ndarray | None = None) -> np.ndarray:
        out = np.zeros_like(W)
        for q, groups in enumerate(self.groups):
            for p, idx in groups:
                if not W[p].any():
                    continue
                sel = idx if only is None else idx[only[q][idx]]
                if len(sel):
                    out[q, sel] = self._any(self._ext(W, p), self.game.successors, sel)
        return out


def solve(
    game: _Game,
    labels: np.ndarray,
    allowed: np.ndarray,
    delta: np.ndarray,
    accepting: np.ndarray,
    acceptance: Acceptance,
    max_rounds: int = MAX_ROUNDS,
) -> Solution:
    """The winning product states of ``acceptance`` (module docstring) and their ranks."""
    t0 = time.perf_counter()
    fp = _FixedPoints(ProductPre(game, labels, delta), allowed, accepting, max_rounds)
    try:
        win = fp.winning(acceptance)
    except _Budget:
        z = np.zeros(fp.G.shape, dtype=bool)
        no_rank = np.full(fp.G.shape, -1, np.int32)
        return Solution(z, no_rank, fp.rounds, fp.pre.calls, time.perf_counter() - t0, False)
    fp.rank[~win] = -1
    return Solution(win, fp.rank, fp.rounds, fp.pre.calls, time.perf_counter() - t0)


class _FixedPoints:
    """The fixed points of one product game; ``rank`` filled as they go, every round of
    every loop counted against ``max_rounds``."""

    def __init__(
        self, pre: ProductPre, allowed: np.ndarray, accepting: np.ndarray, max_rounds: int
    ) -> None:
        self.pre, self.max_rounds, self.rounds = pre, max_rounds, 0
        self.unconstrained = bool(np.all(allowed))  # nothing to keep after a reach goal
        # a product state whose post-state cannot reach an accepting automaton state never
        # wins (whatever the acceptance): left out of every round
        self.allowed = (
            np.broadcast_to(allowed, pre.post.shape) & live_states(pre.delta, accepting)[pre.post]
        )
        self.G = self.allowed & accepting[pre.post]
        self.rank = np.full(self.G.shape, -1, dtype=np.int32)

    def winning(self, acceptance: Acceptance) -> np.ndarray:
        pre, allowed, G = self.pre, self.allowed, self.G
        if acceptance is Acceptance.REACH:
            if self.unconstrained:  # nothing to keep after the goal
                return self.attractor(G)
            safe = self.greatest(lambda Y: pre(Y, Y), allowed.copy())  # obstacles: forever
            return self.attractor(G & safe)
        if acceptance is Acceptance.SAFE:
            win = self.greatest(lambda Y: pre(Y, Y), G.copy())
            self.rank[win] = 0
            return win
        if acceptance is Acceptance.BUCHI:
            Z = allowed.copy()
            while True:
                win = self.attractor(pre(Z, G & Z))
                if np.array_equal(win, Z):
                    return win
                Z = win
        return self.co_buchi()

    def attractor(self, base: np.ndarray) -> np.ndarray:
        """Least fixed point of X = base | CPre(X) (allowed states), ``rank`` the round.

        Each round tests only the candidates left (allowed, not yet in X), kept per
        (automaton state, post-state) group as index arrays that shrink as states join:
        the work of a round is its candidates, not the product."""
        X = base.copy()
        self.rank[:] = np.where(X, 0, -1)
        pre, succ = self.pre, self.pre.game.successors
        left = self.allowed & ~X
        cands = [
            (q, p, idx[left[q, idx]]) for q, groups in enumerate(pre.groups) for p, idx in groups
        ]
        r = 0
        while self.rounds < self.max_rounds:
            self.rounds += 1
            ext: dict[int, np.ndarray] = {}
            joined = []
            for k, (q, p, idx) in enumerate(cands):
                if not len(idx):
                    continue
                if p not in ext:
                    if not X[p].any():
                        continue
                    pre.calls += 1
                    ext[p] = pre.game.eroded(X[p])
                hit = pre._any(ext[p], succ, idx)
                if hit.any():
                    joined.append((q, idx[hit]))
                    cands[k] = (q, p, idx[~hit])
            if not joined:
                return X
            r += 1
            for q, idx in joined:  # every state of the round joins from the X before it
                X[q, idx] = True
                self.rank[q, idx] = r
        raise _Budget

    def greatest(self, step: Callable[[np.ndarray], np.ndarray], start: np.ndarray) -> np.ndarray:
        """Greatest fixed point of ``step`` from ``start`` (decreasing)."""
        Y = start
        while self.rounds < self.max_rounds:
            self.rounds += 1
            Y2 = step(Y)
            if np.array_equal(Y2, Y):
                return Y
            Y = Y2
        raise _Budget

    def co_buchi(self) -> np.ndarray:
        """Reach and stay by levels: X_{k+1} = nu Y. (CPre(Y) & G) | CPre(X_k); ``rank`` the level."""
        pre, G = self.pre, self.G
        X = np.zeros(G.shape, dtype=bool)
        level = 0
        while True:
            PX = pre(X, self.allowed)

            def step(Y: np.ndarray, PX: np.ndarray = PX) -> np.ndarray:
                return pre(Y, G & Y) | PX

            Y = self.greatest(step, G | PX)
            if np.array_equal(Y, X):
                return X
            self.rank[Y & ~X] = level
            level += 1
            X = Y


def live_states(delta: np.ndarray, accepting: np.ndarray) -> np.ndarray:
    """The automaton states from which an accepting state is reachable (bool per state).

    Examples
    --------
    >>> live_states(np.array([[0, 1], [1, 1], [2, 2]]), np.array([False, True, False])).tolist()
    [True, True, False]
    """
    live = np.asarray(accepting, dtype=bool).copy()
    while True:
        grown = live | live[delta].any(axis=1)
        if np.array_equal(grown, live):
            return live
        live = grown


class _Budget(Exception):
    """A fixed-point loop reached :data:`MAX_ROUNDS`."""
