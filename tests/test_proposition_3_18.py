"""Proposition 3.18 (discrete:transitions:result) and Definition 3.14 (conditionCC).

Random transitions of Post are checked against the definition by simulation written here,
not by the engine's controller: the hybrid law (feedback:ki) is assembled from its terms,
the system with disturbances (system:disturbances) is integrated with disturbances on the
boundary of (disturbance:bounds), and the agent must land exactly at a point of the chosen
successor cell with |v_i| <= v_max (controler:consistency) and stay in the beta tube
(xi:consistency:bounds)."""

from __future__ import annotations

import numpy as np

from proofs import run_module
from symabs.engine.transys import AgentAbstraction
from symabs.model.dynamics import Dynamics


def _rk4_ref(dyn, order, nbrs, X0, T, n):
    """The reference IVP of Definition 3.4 (Case (i) here: nobody frozen), plain RK4."""
    pos = {a: k for k, a in enumerate(order)}

    def F(X):
        out = np.zeros_like(X)
        for k, a in enumerate(order):
            out[k] = dyn.f(a, {a: X[k], **{j: X[pos[j]] for j in nbrs[a]}})
        return out

    h = T / n
    X = X0.copy()
    traj = [X.copy()]
    for _ in range(n):
        k1 = F(X)
        k2 = F(X + h / 2 * k1)
        k3 = F(X + h / 2 * k2)
        k4 = F(X + h * k3)
        traj.append(X + h * (5 * k1 + 4 * k2 + 4 * k3 - k4) / 24)
        X = X + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        traj.append(X.copy())
    return np.array(traj)


def test_random_post_transitions_satisfy_definition_3_14(section6, section6_design):
    D = section6_design
    spec = section6
    dyn = Dynamics(spec)
    nbrs = {a: spec.agents[a].neighbors for a in spec.agents}
    rng = np.random.default_rng(314)
    v = float(spec.bounds.vmax)
    dt, dm, lh = float(D.dt), float(D.dmax), float(spec.design.lambda_high)
    lam = float(spec.design.lambda_low)
    checked = 0
    for agent in ("1", "3", "4"):
        ab = AgentAbstraction(D, agent)
        for _ in range(3):
            cfg = [rng.integers(4, 40, size=2).tolist()]
            cfg += [
                (np.array(cfg[0]) + rng.integers(-12, 13, size=2)).clip(0, 43).tolist()
                for _ in ab.order[1:]
            ]
            post = ab.post(cfg)
            assert post.successors, "Remark 3.16: Post must be nonempty"
            target_cell = post.successors[int(rng.integers(len(post.successors)))]
            n = 200
            X0 = D.grid.centers(np.array(cfg))
            chi = _rk4_ref(dyn, ab.order, nbrs, X0, dt, n)  # (2n+1, A, 2)
            c_end = chi[-1, 0]
            lo, hi = (np.array([float(x) for x in b]) for b in D.grid.box(target_cell))
            xp = np.clip(c_end, lo + 1e-9, hi - 1e-9)  # a point of the target cell
            assert np.linalg.norm(xp - c_end) <= float(ab.r_lower)  # (planning:condition)
            w = (xp - c_end) / (lam * dt)  # (vector:wi)
            assert np.linalg.norm(w) <= v * (1 + 1e-12)  # w in W (set:W)
            h = np.array([float(x) for x in D.grid.h])
            x0 = X0[0] + rng.choice([-0.5, 0.5], size=2) * h * (1 - 1e-9)
            xG = X0[0]
            nb = list(nbrs[agent])
            dirs = {j: rng.normal(size=2) for j in nb}

            def field(k, t, x):
                rho = dm * (dt - t) / (2 * dt) + lh * v * t  # alpha_i = 0 (Lemma 3.7) + beta
                d = {
                    j: chi[k, ab.order.index(j)] + rho * dirs[j] / np.linalg.norm(dirs[j])
                    for j in nb
                }
                f_act = dyn.f(agent, {agent: x, **d})
                k1 = (
                    dyn.f(agent, {agent: chi[k, 0], **{j: chi[k, ab.order.index(j)] for j in nb}})
                    - f_act
                )
                k2 = (xG - x0) / dt
                k3 = lam * w
                return f_act + k1 + k2 + k3, np.linalg.norm(k1 + k2 + k3)

            x = x0.copy()
            hs = dt / n
            vmax_seen = 0.0
            for s in range(n):
                t = s * hs
                f1, a1 = field(2 * s, t, x)
                f2, a2 = field(2 * s + 1, t + hs / 2, x + hs / 2 * f1)
                f3, a3 = field(2 * s + 1, t + hs / 2, x + hs / 2 * f2)
                f4, a4 = field(2 * s + 2, t + hs, x + hs * f3)
                vmax_seen = max(vmax_seen, a1, a2, a3, a4)
                beta = dm * (dt - t) / (2 * dt) + lh * v * t
                assert np.linalg.norm(x - chi[2 * s, 0]) < beta + 1e-9  # (xi:consistency:bounds)
                x = x + hs / 6 * (f1 + 2 * f2 + 2 * f3 + f4)
            assert np.linalg.norm(x - xp) < 1e-8  # (xi:in:finalcell)
            assert np.all(x >= lo) and np.all(x <= hi)
            assert vmax_seen <= v * (1 + 1e-9)  # (controler:consistency)
            checked += 1
    assert checked == 9


def test_closed_loop_claim():
    (c,) = run_module("proposition_3_18")
    assert c.as_expected, c.to_json()


def test_engine_closed_loop_and_plan(section6, section6_design):
    from symabs.apps.closed_loop import execute_plan

    D = section6_design
    abs_ = {i: AgentAbstraction(D, i) for i in section6.agents}
    x0 = {"1": [9.0, 4.0], "2": [4.0, 4.0], "3": [-6.0, 6.0], "4": [-9.0, -4.0]}
    plan, x = [], {k: np.array(v) for k, v in x0.items()}
    cells = {i: D.grid.cell_of(x[i]).tolist() for i in x}
    targets = {i: ab.post([cells[a] for a in ab.order]).successors[0] for i, ab in abs_.items()}
    plan.append(targets)
    res = execute_plan(D, abs_, x0, plan, steps=48)
    assert res[0].ok and max(res[0].max_v.values()) <= float(section6.bounds.vmax)
