"""Reference trajectories chi^[i] (Definition 3.4, Remark 3.5), batched.

For agent i and an m-cell configuration, the agents of the m-neighbour set
start at their reference points; in Case (i) (N_i^{m+1} empty) all of them
follow their dynamics (reference:IVP1); in Case (ii) the agents of N_i^m are
frozen at their reference points (reference:IVP2:constant:terms) and the
others follow (reference:IVP2).

Integration is classical RK4 with a fixed step h over arrays of shape
(configurations, agents, n).  Its error is bounded soundly from the declared
constants alone (f need only be Lipschitz): in the max-over-agents norm the
vector field has Lipschitz constant L_F = L2 + L1 sqrt(N_max) and speed <= M,
each RK4 stage lies within M h of the step's start, so the local error is at
most L_F M h^2 and the global error at t = dt is at most

    eps = M h (exp(L_F dt) - 1)       (+ a floating-point allowance),

which :class:`ReferenceSystem` reports with every result and the engine uses
as a margin (successors from B(chi_i(dt), r_i - eps)).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction

import numpy as np

from .dynamics import Dynamics
from .neighbors import Neighborhood, n_max, neighborhood, network
from .spec import Spec

__all__ = ["ReferenceSystem", "error_bound", "rk4_steps_for"]


def error_bound(
    M: float, L1: float, L2: float, nmax: int, dt: float, steps: int, scale: float = 100.0
) -> float:
    """Sound bound on |chi_numeric(dt) - chi(dt)| for ``steps`` RK4 steps (see module doc)."""
    h = dt / steps
    LF = L2 + L1 * math.sqrt(max(nmax, 0))
    trunc = M * h * math.expm1(LF * dt) if LF > 0 else M * h * 0
    fp = steps * 64 * np.finfo(float).eps * (scale + M * dt)
    return trunc + fp


def rk4_steps_for(eps_target: float, M: float, L1: float, L2: float, nmax: int, dt: float) -> int:
    """Fewest steps whose truncation bound is below ``eps_target``."""
    LF = L2 + L1 * math.sqrt(max(nmax, 0))
    if LF == 0 or M == 0:
        return 1
    return max(1, math.ceil(M * dt * math.expm1(LF * dt) / eps_target))


@dataclass
class ReferenceSystem:
    """The initial value problem of Definition 3.4 for one agent.

    Attributes
    ----------
    nb : the agent's neighbourhood (its ``order`` is the axis-1 order of arrays)
    moving : boolean mask of agents that follow their dynamics
    """

    spec: Spec
    agent: str
    m: int
    nb: Neighborhood
    dyn: Dynamics
    moving: np.ndarray
    nbr_index: dict[int, list[int]]
    nmax: int

    @staticmethod
    def build(spec: Spec, agent: str, m: int, dyn: Dynamics | None = None) -> ReferenceSystem:
        g = network(spec)
        nb = neighborhood(g, agent, m)
        dyn = dyn or Dynamics(spec)
        order = nb.order
        pos = {a: k for k, a in enumerate(order)}
        frozen = set(nb.frozen)
        moving = np.array([a not in frozen for a in order])
        nbr_index = {}
        for k, a in enumerate(order):
            if moving[k]:
                missing = [x for x in dyn.neighbors[a] if x not in pos]
                if missing:  # would contradict Lemma 3.2 (ii)/(iii)
                    raise AssertionError(f"neighbour {missing} of {a} outside the m-neighbour set")
                nbr_index[k] = [pos[x] for x in dyn.neighbors[a]]
        return ReferenceSystem(spec, agent, m, nb, dyn, moving, nbr_index, n_max(g))

    @property
    def order(self) -> tuple[str, ...]:
        return self.nb.order

    @property
    def translation_invariant(self) -> bool:
        return self.dyn.translation_invariant(
            [a for a, mv in zip(self.order, self.moving, strict=True) if mv]
        )

    def rhs(self, X: np.ndarray) -> np.ndarray:
        """The vector field of the IVP on X of shape (C, A, n); frozen agents get 0."""
        out = np.zeros_like(X)
        order = self.order
        for k, idx in self.nbr_index.items():
            a = order[k]
            if self.dyn.exprs[a].is_zero:  # type: ignore[union-attr]
                continue
            pos = {a: X[:, k, :]}
            for j, x in zip(self.dyn.neighbors[a], idx, strict=True):
                pos[j] = X[:, x, :]
            out[:, k, :] = self.dyn.f(a, pos)
        return out

    def integrate(
        self, X0: np.ndarray, dt: Fraction | float, steps: int, dense: bool = False
    ) -> tuple[np.ndarray, float] | tuple[np.ndarray, float, np.ndarray]:
        """RK4 from X0 (C, A, n) over [0, dt]; returns (X(dt), eps) or with ``dense``
        also the states at every half step, shape (2 steps + 1, C, A, n)."""
        X = np.array(X0, dtype=float)
        h = float(dt) / steps
        traj = [X.copy()] if dense else None
        for _ in range(steps):
            k1 = self.rhs(X)
            k2 = self.rhs(X + 0.5 * h * k1)
            k3 = self.rhs(X + 0.5 * h * k2)
            k4 = self.rhs(X + h * k3)
            if dense:
                # the half step by the Hermite-free midpoint of the same stages
                traj.append(X + h * (5 * k1 + 4 * k2 + 4 * k3 - k4) / 24)
            X = X + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            if dense:
                traj.append(X.copy())
        b = self.spec.bounds
        eps = error_bound(
            float(b.M),
            float(b.L1),
            float(b.L2),
            self.nmax,
            float(dt),
            steps,
            scale=float(np.abs(X).max(initial=1.0)),
        )
        if dense:
            return X, eps, np.stack(traj)
        return X, eps
