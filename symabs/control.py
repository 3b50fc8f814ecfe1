"""Hybrid feedback laws and closed-loop execution (Section 4, Proposition 3.18).

For a cell configuration and a successor chosen for every agent, each agent i
gets the law (feedback:ki) ``k = k_1 + k_2 + k_3`` with
``k_1 = f_i(chi_i(t), chi_j(t)) - f_i(x_i, x_j)`` (feedback:ki1),
``k_2 = (x_G - x_i0)/dt`` (feedback:ki2), ``k_3 = zeta_i(t) w_i``
(feedback:ki3:plan) and ``w_i = (x_i' - chi_i(dt)) / Z_i(dt)`` (vector:wi).
The coupled closed loop of all agents is integrated at once with RK4;
exogenous agents (a prescribed motion, as agent 2 in Section 6) are not
controlled.  Each step reports whether every agent landed in its chosen
cell at dt and the largest |v_i(t)| seen (feedback:consistency).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .certificates import Design
from .errors import SpecError
from .transys import AgentAbstraction

__all__ = ["StepResult", "closed_loop_step", "execute_plan", "target_point"]

Exogenous = Mapping[str, Callable[[float], np.ndarray]]


@dataclass
class StepResult:
    """One closed-loop step of Proposition 3.18."""

    start: dict[str, list[float]]
    end: dict[str, list[float]]
    cells: dict[str, list[int]]
    targets: dict[str, list[int]]
    target_points: dict[str, list[float]]
    landed: dict[str, bool]
    landing_error: dict[str, float]
    max_v: dict[str, float]
    times: np.ndarray = field(repr=False, default_factory=lambda: np.zeros(0))
    path: np.ndarray = field(repr=False, default_factory=lambda: np.zeros(0))

    @property
    def ok(self) -> bool:
        return all(self.landed.values())

    def to_json(self) -> dict[str, Any]:
        return {
            "start": self.start,
            "end": self.end,
            "cells": self.cells,
            "targets": self.targets,
            "target_points": self.target_points,
            "landed": self.landed,
            "landing_error": self.landing_error,
            "max_abs_v": self.max_v,
        }


def target_point(ab: AgentAbstraction, center: np.ndarray, cell: Sequence[int]) -> np.ndarray:
    """The point x_i' of ``cell`` closest to chi_i(dt), pulled slightly into the cell's
    interior, or an error if the cell is not a successor (planning:condition)."""
    lo, hi = ab.grid.box(cell)
    lo_f = np.array([float(x) for x in lo])
    hi_f = np.array([float(x) for x in hi])
    p = np.clip(center, lo_f, hi_f)
    if np.linalg.norm(p - center) > ab.radius:
        raise SpecError(
            "target",
            list(cell),
            f"cell is not in Post_{ab.agent} for this configuration (distance "
            f"{np.linalg.norm(p - center):.6g} > radius {ab.radius:.6g})",
        )
    # pull the point slightly into the cell so that it lands inside despite round-off, as long
    # as it stays within r_i - eps of the numerical centre (hence within r_i of the exact one)
    q = p + 1e-7 * ((lo_f + hi_f) / 2 - p)
    return q if np.linalg.norm(q - center) <= float(ab.r_lower) - ab.eps else p


def closed_loop_step(
    design: Design,
    abstractions: Mapping[str, AgentAbstraction],
    x0: Mapping[str, Sequence[float]],
    targets: Mapping[str, Sequence[int]],
    *,
    exogenous: Exogenous | None = None,
    t0: float = 0.0,
    steps: int = 128,
    agents: Sequence[str] | None = None,
) -> StepResult:
    """Integrate the closed loop over one step [t0, t0 + dt].

    ``agents`` (default: all) must contain the neighbours of its controlled members.
    """
    spec = design.spec
    exo = dict(exogenous or {})
    ids = list(agents) if agents is not None else list(spec.agents)
    for i in ids:
        if i not in exo:
            missing = [j for j in spec.agents[i].neighbors if j not in ids]
            if missing:
                raise SpecError("agents", ids, f"agent {i} needs its neighbours {missing}")
    grid = design.grid
    dt = float(design.dt)
    h = dt / steps
    X = {i: np.asarray(x0[i], dtype=float) for i in ids}
    cells = {i: grid.cell_of(X[i]) for i in ids}
    controlled = [i for i in ids if i not in exo]
    plans: dict[str, dict[str, Any]] = {}
    for i in controlled:
        ab = abstractions[i]
        cfg = np.array([[cells[a] for a in ab.order]], dtype=np.int64)
        centers = grid.centers(cfg)
        _, _, traj = ab.ref.integrate(centers, design.dt, steps, dense=True)
        chi = traj[:, 0]  # (2 steps + 1, A, n)
        xp = target_point(ab, chi[-1, 0], targets[i])
        z = design.agents[i].zeta
        Z = (
            float(z.radius_iv().mid) / float(spec.bounds.vmax)
            if z.kind != "zero"
            else float(z.lam * design.dt)
        )
        plans[i] = {
            "chi": chi,
            "xp": xp,
            "w": (xp - chi[-1, 0]) / Z,
            "xG": centers[0, 0],
            "zeta": z,
            "pos": {a: k for k, a in enumerate(ab.order)},
        }
    dyn = abstractions[controlled[0]].ref.dyn if controlled else None
    x_start = {i: X[i].copy() for i in ids}
    max_v = {i: 0.0 for i in controlled}
    path = [np.stack([X[i] for i in ids])]
    times = [t0]

    def velocity(k_half: int, t: float, S: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        out = {}
        for i in ids:
            if i in exo:
                e = 1e-7 * dt
                out[i] = (exo[i](t0 + t + e) - exo[i](t0 + t - e)) / (2 * e)
                continue
            p = plans[i]
            chi = p["chi"][k_half]
            nbrs = spec.agents[i].neighbors
            act = {i: S[i], **{j: S[j] for j in nbrs}}
            ref = {i: chi[p["pos"][i]], **{j: chi[p["pos"][j]] for j in nbrs}}
            f_act = dyn.f(i, act)
            k = (
                dyn.f(i, ref)
                - f_act
                + (p["xG"] - x_start[i]) / dt
                + float(p["zeta"].zeta_float(np.array([t]))[0]) * p["w"]
            )
            max_v[i] = max(max_v[i], float(np.linalg.norm(k)))
            out[i] = f_act + k
        return out

    for s in range(steps):
        t = s * h
        kh = 2 * s
        k1 = velocity(kh, t, X)
        k2 = velocity(kh + 1, t + h / 2, {i: X[i] + h / 2 * k1[i] for i in ids})
        k3 = velocity(kh + 1, t + h / 2, {i: X[i] + h / 2 * k2[i] for i in ids})
        k4 = velocity(kh + 2, t + h, {i: X[i] + h * k3[i] for i in ids})
        X = {i: X[i] + h / 6 * (k1[i] + 2 * k2[i] + 2 * k3[i] + k4[i]) for i in ids}
        for i in exo:
            X[i] = np.asarray(exo[i](t0 + t + h), dtype=float)
        path.append(np.stack([X[i] for i in ids]))
        times.append(t0 + t + h)
    landed, err = {}, {}
    for i in controlled:
        c = grid.cell_of(X[i])
        landed[i] = bool(np.array_equal(c, np.asarray(targets[i])))
        err[i] = float(np.linalg.norm(X[i] - plans[i]["xp"]))
    return StepResult(
        start={i: x_start[i].tolist() for i in ids},
        end={i: X[i].tolist() for i in ids},
        cells={i: cells[i].tolist() for i in ids},
        targets={i: list(map(int, targets[i])) for i in controlled},
        target_points={i: plans[i]["xp"].tolist() for i in controlled},
        landed=landed,
        landing_error=err,
        max_v=max_v,
        times=np.array(times),
        path=np.stack(path),
    )


def execute_plan(
    design: Design,
    abstractions: Mapping[str, AgentAbstraction],
    x0: Mapping[str, Sequence[float]],
    plan: Sequence[Mapping[str, Sequence[int]]],
    *,
    exogenous: Exogenous | None = None,
    steps: int = 128,
    agents: Sequence[str] | None = None,
) -> list[StepResult]:
    """Execute a multi-step discrete plan: the state at the end of a step is the
    initial state of the next (contoler:compatibility)."""
    out = []
    x = {i: list(map(float, v)) for i, v in x0.items()}
    for k, targets in enumerate(plan):
        r = closed_loop_step(
            design,
            abstractions,
            x,
            targets,
            exogenous=exogenous,
            t0=k * float(design.dt),
            steps=steps,
            agents=agents,
        )
        out.append(r)
        x = r.end
    return out
