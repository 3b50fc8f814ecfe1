"""Reference trajectories chi^[i] (Definition 3.4, Remark 3.5), batched.

For agent i and an m-cell configuration, the agents of the m-neighbour set
start at their reference points; in Case (i) (N_i^{m+1} empty) all of them
follow their dynamics (reference:IVP1); in Case (ii) the agents of N_i^m are
frozen at their reference points (reference:IVP2:constant:terms) and the
others follow (reference:IVP2).

Integration is the package's one RK4 (:func:`symabs.rigorous.integrate.rk4`) over arrays of shape
(configurations, agents, n); :meth:`ReferenceSystem.integrate_validated` adds a proven bound
on the distance to the exact solution, floating point included
(:func:`symabs.rigorous.integrate.reference_margin`: a defect bound with interval arithmetic, whose
premise is the Lipschitz constant L_F = L2 + L1 sqrt(N_max) of the certified constants).
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction

import numpy as np

from ..core.display import one_line
from ..core.errors import HypothesisViolation
from ..rigorous.integrate import (
    lipschitz_bound,
    reference_field,
    reference_margin,
    rk4,
    validated_error,
)
from ..spec.model import Spec
from .dynamics import Dynamics
from .neighbors import Neighborhood, n_max, neighborhood, network

__all__ = ["ReferenceSystem"]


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

    def __repr__(self) -> str:
        order = ", ".join(self.nb.order[:8]) + (" ..." if len(self.nb.order) > 8 else "")
        return one_line("ReferenceSystem", [f"agent {self.agent}", f"m={self.m}", f"order {order}"])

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
                    raise HypothesisViolation(
                        f"neighbour {missing} of {a} outside the m-neighbour set of {agent} "
                        "(lemma:mneighbor:contains:mmin1)",
                        label="lemma:mneighbor:contains:mmin1",
                    )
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
            if self.dyn.exprs[a].is_zero:
                continue
            pos = {a: X[:, k, :]}
            for j, x in zip(self.dyn.neighbors[a], idx, strict=True):
                pos[j] = X[:, x, :]
            out[:, k, :] = self.dyn.f(a, pos)
        return out

    def integrate(
        self, X0: np.ndarray, dt: Fraction | float, steps: int, dense: bool = False
    ) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
        """RK4 from X0 (C, A, n) over [0, dt]; returns X(dt), or with ``dense`` also the
        states at every half step, shape (2 steps + 1, C, A, n).  No error bound: see
        :meth:`integrate_validated`."""
        return rk4(lambda t, X: self.rhs(X), X0, dt, steps, dense=dense)

    def integrate_validated(
        self,
        X0: np.ndarray,
        dt: Fraction,
        steps: int,
        *,
        L_F: float | None = None,
        x0_err: float | np.ndarray = 0.0,
        nodes: bool = True,
        tol: float | None = None,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """``(X(dt), eps, traj)`` from X0 (C, A, n) with a proven bound eps (C,) on
        max_a |X_num - X_exact| at dt (:func:`symabs.rigorous.integrate.reference_margin`, steps
        refined where needed).  With ``nodes`` the plain ``steps``-step RK4 is bounded instead
        (no refinement), and traj (steps + 1, C, A, n) holds its nodes, each within eps of
        the exact trajectory (the step-by-step Gronwall bound is nondecreasing).  ``L_F`` is
        the Lipschitz premise (default: from the spec's constants); ``x0_err`` bounds
        |X0 - exact X0|."""
        if not nodes:
            if tol is None:
                X, eps = reference_margin(self, X0, dt, steps, L_F, x0_err=x0_err)
            else:
                X, eps = reference_margin(self, X0, dt, steps, L_F, x0_err=x0_err, tol=tol)
            return X, np.asarray(eps, dtype=float), None
        L = lipschitz_bound(self) if L_F is None else L_F
        eps = validated_error(reference_field(self), X0, dt, steps, L, x0_err=x0_err)
        X, dense = self.integrate(X0, dt, steps, dense=True)
        return X, np.asarray(eps, dtype=float), dense[::2]
