"""The cost-to-go of one controlled agent on its own abstraction TS_i (Definition 3.15),
under :data:`symabs.apps.plan_result.PLANNER_ASSUMPTION`: (a) "time-expanded", the exact least
number of steps to visit the remaining regions within the horizon when the other members are
exogenous (:func:`time_costs`, dynamic programming over time); (b) "neighbours frozen", the BFS
distance with the other members in their current cells; (c) "distance" between cell centres.
:func:`candidate_keys` ranks an agent's successors in Post_i by them."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..engine.transys import AgentAbstraction
from ..spec.tasks import AgentTask
from .frozen_posts import frozen_graph
from .grid_graphs import bfs_distances, csr_min

__all__ = ["WINDOW", "INF", "PlanningAgent", "time_costs", "candidate_keys"]

WINDOW = 4
INF = math.inf


def _advance(usable: list[np.ndarray], N: int) -> np.ndarray:
    """adv[p, s]: the phase after landing in cell s in phase p (regions in order; a cell in
    several consecutive regions visits them all)."""
    adv = np.full((len(usable) + 1, N), len(usable), dtype=np.int64)
    for p in range(len(usable) - 1, -1, -1):
        adv[p] = np.where(usable[p], adv[p + 1], p)
    return adv


@dataclass
class PlanningAgent:
    """The planning state of one controlled agent."""

    ab: AgentAbstraction
    task: AgentTask | None
    obs: np.ndarray  # cells meeting an obstacle
    usable: list[np.ndarray]  # per region: cells inside it, outside obstacles
    mode: str
    phase: int = 0
    V: np.ndarray | None = None  # time-expanded costs (K + 1, P + 1, N)
    hopeless: bool = False
    reached: int | None = None
    stay: bool = True  # a goal is kept (reach and stay) unless the task is reach_only
    left: list[int] = field(default_factory=list)  # steps at which it left its goal

    def __post_init__(self) -> None:
        grid = self.ab.grid
        self.adv = _advance(self.usable, grid.n_cells)
        self.centers = [grid.centers(grid.unravel(np.flatnonzero(u))) for u in self.usable]

    @property
    def P(self) -> int:
        return len(self.usable)

    @property
    def done(self) -> bool:
        return self.task is None or self.phase >= self.P

    def distance(self, q: int, flat: np.ndarray) -> np.ndarray:
        """Euclidean distance of cell centres to the nearest usable cell of region q."""
        c, t = self.ab.grid.centers(self.ab.grid.unravel(flat)), self.centers[min(q, self.P - 1)]
        if not len(t):
            return np.full(len(flat), INF)
        return np.sqrt(((c[:, None, :] - t[None]) ** 2).sum(-1)).min(axis=1)

    def depth(self, flat: np.ndarray) -> np.ndarray:
        """Euclidean distance of cell centres to the centroid of the goal's usable cells
        (holding in the goal: the smaller, the deeper inside)."""
        c, t = self.ab.grid.centers(self.ab.grid.unravel(flat)), self.centers[self.P - 1]
        if not len(t):
            return np.full(len(flat), INF)
        return np.sqrt(((c - t.mean(axis=0)) ** 2).sum(-1))

    def cells_of(self, cells: Mapping[str, Any]) -> list:
        return [cells[a] for a in self.ab.order[1:]]


def time_costs(
    ag: PlanningAgent, known: Mapping[str, list], K: int, k0: int, cell: int
) -> np.ndarray:
    """V[t, p, c], t = k0..K (earlier rows inf): the least number of steps to visit the
    remaining regions from cell c in phase p at step t within the horizon, on TS_i with the
    other members' known cells, over the cells reachable from ``cell`` at step k0."""
    N, P = ag.ab.grid.n_cells, ag.P
    graphs, reach = {}, np.array([cell])
    for t in range(k0, K):  # forward: the cells reachable at each step
        cur = {a: known[a][t] for a in ag.ab.order[1:]}
        graphs[t] = frozen_graph(ag.ab, ag.cells_of(cur), reach, ag.obs)
        reach = np.unique(graphs[t][1])
    V = np.full((K + 1, P + 1, N), INF)
    V[k0:, P, :] = 0.0
    for t in range(K - 1, k0 - 1, -1):  # backward: dynamic programming
        indptr, idx = graphs[t]
        for p in range(P):
            V[t, p] = 1.0 + csr_min(V[t + 1][ag.adv[p][idx], idx], indptr)
    return V


def candidate_keys(
    ag: PlanningAgent, k: int, cells: Mapping, cand: np.ndarray
) -> tuple[list, list, float]:
    """Sort keys of the candidate cells -- (cost, regions left, distance) for the exact
    time-expanded cost, else (regions left, cost, distance) --, their costs, and the
    cost-to-go of the agent's own cell."""
    grid = ag.ab.grid
    cur = int(grid.ravel(np.asarray(cells[ag.ab.agent])))
    if ag.done:  # hold: goal cells first, the deepest (nearest the goal cells' centroid)
        goal, dist = ag.usable[-1], ag.depth(cand)
        cost = [float(not goal[s]) for s in cand]
        return [(0, c, x) for c, x in zip(cost, dist, strict=True)], cost, float(not goal[cur])
    ph = ag.adv[ag.phase][cand]
    costs: np.ndarray
    if ag.mode == "time-expanded":
        assert ag.V is not None  # computed at set-up for this mode
        costs, now = ag.V[k + 1][ph, cand], float(ag.V[k, ag.phase, cur])
    elif ag.mode == "neighbours frozen":
        indptr, idx = frozen_graph(ag.ab, ag.cells_of(cells), _window(ag, cur, cand), ag.obs)
        d = {
            q: bfs_distances(indptr, idx, ag.usable[q])
            for q in {*map(int, ph), ag.phase}
            if q < ag.P
        }
        costs = np.array([d[q][s] if q < ag.P else 0.0 for s, q in zip(cand, ph, strict=True)])
        now = float(d[ag.phase][cur])
    else:
        costs, now = np.full(len(cand), INF), INF
    h = [float(ag.distance(int(q), np.array([s]))[0]) for s, q in zip(cand, ph, strict=True)]
    cost, left = [float(c) for c in costs], [ag.P - int(q) for q in ph]
    if ag.mode == "time-expanded":
        return list(zip(cost, left, h, strict=True)), cost, now
    return list(zip(left, cost, h, strict=True)), cost, now


def _window(ag: PlanningAgent, cur: int, cand: np.ndarray) -> np.ndarray:
    """The cells of the box spanned by the agent's cell and the remaining regions' cells,
    widened by WINDOW cells plus the longest jump to a candidate."""
    grid = ag.ab.grid
    pts = np.concatenate(
        [grid.unravel(np.array([cur]))]
        + [grid.unravel(np.flatnonzero(u)) for u in ag.usable[ag.phase :]]
    )
    jump = int(np.abs(grid.unravel(cand) - pts[0]).max(initial=0))
    lo = np.maximum(pts.min(axis=0) - WINDOW - jump, 0)
    hi = np.minimum(pts.max(axis=0) + WINDOW + jump, np.array(grid.counts) - 1)
    axes = np.meshgrid(*[np.arange(a, b + 1) for a, b in zip(lo, hi, strict=True)], indexing="ij")
    return grid.ravel(np.stack([x.reshape(-1) for x in axes], axis=-1))
