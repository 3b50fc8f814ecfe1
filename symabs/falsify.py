"""Adversarial falsification of the Consistency Condition (Definition 3.14, conditionCC).

For the spec's actual f_i, search for the worst case the Consistency
Condition allows and integrate the system with disturbances
(system:disturbances) under the hybrid law (feedback:ki): initial states at
the corners of the cell, disturbances d_l(t) on the boundary of
B(chi_l^[i](t), alpha_i(t) + beta(t)) (disturbance:bounds) pushed in several
adversarial directions, targets x' on the boundary of B(chi_i(dt), r_i).
The result is a ``simulation`` obligation: it can only refute; when nothing
breaks (controler:consistency), (xi:consistency:bounds) or (xi:in:finalcell)
it is ``passed`` and reports the largest |v_i| found.
"""

from __future__ import annotations

import itertools
import time
from typing import TYPE_CHECKING

import numpy as np

from .trajectories import ReferenceSystem

if TYPE_CHECKING:  # pragma: no cover
    from .certificates import Design, Obligation

__all__ = ["falsify"]


def _configs(D: Design, ref: ReferenceSystem, rng: np.random.Generator, S: int) -> np.ndarray:
    grid = D.grid
    counts = np.array(grid.counts)
    A = len(ref.order)
    h = np.array([float(x) for x in grid.h])
    reach = np.maximum(1, np.ceil(float(D.spec.bounds.M) / 2 / h).astype(int))
    base = rng.integers(0, counts, size=(S, 1, grid.dimension))
    offs = rng.integers(-reach, reach + 1, size=(S, A, grid.dimension))
    offs[:, 0, :] = 0
    cfg = np.clip(base + offs, 0, counts - 1)
    uni = rng.integers(0, counts, size=(S // 4 + 1, A, grid.dimension))
    return np.concatenate([cfg, uni])[:S]


def falsify(D: Design, agent: str, seed: int = 0, samples: int = 16, steps: int = 16) -> Obligation:
    """Search for a violation of the Consistency Condition for agent ``agent``."""
    from .certificates import Obligation

    t_start = time.perf_counter()
    spec = D.spec
    b, d = spec.bounds, spec.design
    a = D.agents[agent]
    rng = np.random.default_rng(seed)
    ref = ReferenceSystem.build(spec, agent, d.m)
    dyn = ref.dyn
    grid = D.grid
    n = grid.dimension
    cfg = _configs(D, ref, rng, samples)

    def run(cfg: np.ndarray, steps: int):  # noqa: ANN202
        S = len(cfg)
        X0 = grid.centers(cfg)
        _, _, traj = ref.integrate(X0, D.dt, steps, dense=True)  # (2 steps + 1, S, A, n)
        dt = float(D.dt)
        hstep = dt / steps
        v = float(b.vmax)
        dm = float(D.dmax)
        lam_h = float(d.lambda_high)
        r_iv = a.zeta.radius_iv()
        r = float(r_iv.a)
        Zdt = r / v
        K = float(b.L1) * np.sqrt(max(D.nmax, 0))  # noqa: F841 - documented for readers
        nbrs = list(spec.agents[agent].neighbors)
        pos = {x: k for k, x in enumerate(ref.order)}
        # scenario axes: corners x targets x disturbance patterns
        h = np.array([float(x) for x in grid.h])
        corners = np.array(list(itertools.product(*[(-0.5, 0.5)] * n))) * h  # relative to centre
        ndir = 8 if n == 2 else 2 * n
        if n == 2:
            ang = np.linspace(0, 2 * np.pi, ndir, endpoint=False)
            dirs = np.stack([np.cos(ang), np.sin(ang)], axis=1)
        else:
            dirs = np.concatenate([np.eye(n), -np.eye(n)])
        patterns = ["toward", "away", "rotate"] + [f"axis{k}" for k in range(2 * n)]
        combos = list(
            itertools.product(range(len(corners)), range(len(dirs)), range(len(patterns)))
        )
        P = len(combos)
        ci = np.array([c[0] for c in combos])
        di = np.array([c[1] for c in combos])
        pi = np.array([c[2] for c in combos])
        # state arrays (S, P, n)
        xG = X0[:, 0, :][:, None, :]
        x0 = xG + corners[ci][None, :, :]
        chi_end = traj[-1][:, 0, :][:, None, :]
        target = chi_end + r * dirs[di][None, :, :]
        w = (target - chi_end) / Zdt
        k2 = (xG - x0) / dt
        axes = np.concatenate([np.eye(n), -np.eye(n)])

        def chi_at(k: int) -> np.ndarray:
            return traj[k]

        def disturbances(k: int, t: float, x: np.ndarray) -> dict[str, np.ndarray]:
            rho = float(a.cM) * t + dm * (dt - t) / (2 * dt) + lam_h * v * t
            out = {}
            for li, ell in enumerate(nbrs):
                c = chi_at(k)[:, pos[ell], :][:, None, :]
                u = np.zeros((S, P, n))
                tow = x - c
                nt = np.linalg.norm(tow, axis=-1, keepdims=True)
                tow = np.where(nt > 0, tow / np.where(nt > 0, nt, 1), axes[0])
                u[:, pi == 0] = tow[:, pi == 0]
                u[:, pi == 1] = -tow[:, pi == 1]
                ang_ = 2 * np.pi * t / dt + li
                rot = np.zeros(n)
                rot[0], rot[-1] = np.cos(ang_), np.sin(ang_) if n > 1 else 0.0
                u[:, pi == 2] = rot
                for q in range(2 * n):
                    u[:, pi == 3 + q] = axes[(q + li) % (2 * n)]
                out[ell] = c + rho * u
            return out

        def control(k: int, t: float, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            chi = chi_at(k)
            dist = disturbances(k, t, x)
            p_ref = {agent: np.broadcast_to(chi[:, 0, :][:, None, :], x.shape)}
            p_act = {agent: x}
            for ell in nbrs:
                p_ref[ell] = np.broadcast_to(chi[:, pos[ell], :][:, None, :], x.shape)
                p_act[ell] = dist[ell]
            f_act = dyn.f(agent, p_act)
            k1 = dyn.f(agent, p_ref) - f_act
            zeta = float(a.zeta.zeta_float(np.array([t]))[0])
            kk = k1 + k2 + zeta * w
            return f_act + kk, kk

        x = x0.copy()
        vmax_seen = np.zeros((S, P))
        tube_excess = -np.inf
        for s_ in range(steps):
            t = s_ * hstep
            k0 = 2 * s_
            f1, c1 = control(k0, t, x)
            f2, c2 = control(k0 + 1, t + hstep / 2, x + hstep / 2 * f1)
            f3, c3 = control(k0 + 1, t + hstep / 2, x + hstep / 2 * f2)
            f4, c4 = control(k0 + 2, t + hstep, x + hstep * f3)
            for c in (c1, c2, c3, c4):
                vmax_seen = np.maximum(vmax_seen, np.linalg.norm(c, axis=-1))
            dev = np.linalg.norm(x - chi_at(k0)[:, 0, :][:, None, :], axis=-1)
            beta = dm * (dt - t) / (2 * dt) + lam_h * v * t
            tube_excess = max(tube_excess, float((dev - beta).max()))
            x = x + hstep / 6 * (f1 + 2 * f2 + 2 * f3 + f4)
        landing = float(np.linalg.norm(x - target, axis=-1).max())
        worst = float(vmax_seen.max())
        tol = 1e-9 * max(v, 1.0)
        land_tol = 1e-6 * max(1.0, float(np.abs(x).max()))
        bad_v = worst > v + tol
        bad_land = landing > land_tol
        bad_tube = tube_excess > 1e-9
        cex = None
        if bad_v or bad_land or bad_tube:
            s_i, p_i = np.unravel_index(int(np.argmax(vmax_seen)), vmax_seen.shape)
            cex = {
                "configuration": cfg[s_i].tolist(),
                "x0": x0[s_i, p_i].tolist(),
                "target": target[s_i, p_i].tolist(),
                "disturbance": patterns[pi[p_i]],
                "max_abs_v": worst,
                "v_max": v,
                "landing_error": landing,
                "tube_excess": tube_excess,
            }
        return worst, landing, tube_excess, cex, S, P

    worst, landing, tube_excess, cex, S, P = run(cfg, steps)
    v = float(b.vmax)
    confirm = ""
    if cex is not None:  # confirm on the worst configuration with 8x finer steps
        w2, l2, t2, cex2, _, _ = run(np.array([cex["configuration"]]), 8 * steps)
        if cex2 is None:
            confirm = f"; a violation at {steps} steps vanished at {8 * steps} steps"
            worst, landing, tube_excess, cex = w2, l2, t2, None
        else:
            cex = {**cex2, "confirmed_with_steps": 8 * steps}
            confirm = f"; confirmed with {8 * steps} RK4 steps"
    status = "refuted" if cex else "passed"
    return Obligation(
        f"agent.{agent}.falsifier",
        "conditionCC",
        f"agent {agent}: adversarial simulation of (system:disturbances) under (feedback:ki)",
        status,
        "simulation",
        f"{v - worst:.6g}",
        f"{S} configurations x {P} scenarios (cell corners x boundary targets x disturbance "
        f"patterns), RK4 {steps} steps; largest |v_i| = {worst:.9g} (v_max = {v:g}); "
        f"max |x_i(dt) - x'| = {landing:.3g}; max(|x_i - chi_i| - beta) = {tube_excess:.3g}"
        + confirm,
        cex,
        agent,
        time.perf_counter() - t_start,
    )
