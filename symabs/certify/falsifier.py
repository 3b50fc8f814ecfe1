"""Adversarial falsification of the Consistency Condition (Definition 3.14, conditionCC).

For the spec's actual f_i, search the worst case the Consistency Condition allows: initial
states at (just inside) the corners of the cell, targets on the boundary of
B(chi_i(dt), r_i), disturbances d_l(t) on the boundary of B(chi_l^[i](t), alpha_i(t) + beta(t))
(disturbance:bounds) pushed in several adversarial directions.

Under the hybrid law (feedback:ki) the solution of (system:disturbances) is known in closed
form (Step 1 of the proof of Theorem 5.1, proved by sympy in ``symabs prove``)::

    x_i(t) = chi_i(t) + (1 - t/dt)(x_i0 - x_G) + w_i Z_i(t),    |w_i| = v_max,

so no closed-loop integration is needed: the landing (xi:in:finalcell) and the tube are exact,
and the falsifier attacks (controler:consistency) on the actual dynamics,
``|k_i(t)| = |f_i(chi_i, chi_j) - f_i(x_i, d_j) + (x_G - x_i0)/dt + zeta_i(t) w_i|`` at the
nodes of the reference trajectory.  The result is a ``simulation`` obligation: it is
*refuted* only when a violation is confirmed by outward-rounded interval evaluation with the
reference trajectory enclosed by its proven error bound (so float noise never refutes), it is
*unknown* when a float excess is not confirmed or a value is NaN/inf, and otherwise *passed*
(sampling never proves).
"""

from __future__ import annotations

import itertools
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from ..core.status import Status
from ..model.trajectories import ReferenceSystem
from ..rigorous.enclosures import enclose_expression
from ..rigorous.interval_arithmetic import enclose_fraction, iadd, imul, isub
from ..rigorous.lattice import lattice_error
from ..theory.bounds import beta
from .workspace_check import kernel_choice

if TYPE_CHECKING:  # pragma: no cover
    from ..theory.design import Design
    from .budget import Clock
    from .obligations import Obligation

__all__ = ["falsify"]

_SHRINK = 1 - 1e-9  # keeps float corners, directions and disturbances strictly admissible
MAX_ELEMENTS = 4_000_000


@dataclass
class _Scenarios:
    """Sampled configurations (S) x scenarios (P): corner, target direction, pattern."""

    cfg: np.ndarray  # (S, A, n) cell indices
    corners: np.ndarray  # (P, n) x_i0 - x_G
    dirs: np.ndarray  # (P, n) unit target directions, |w_i| = v_max
    pattern: np.ndarray  # (P,) disturbance pattern index
    names: list[str]


def _configs(D: Design, ref: ReferenceSystem, rng: np.random.Generator, S: int) -> np.ndarray:
    grid = D.required_grid()
    counts = np.array(grid.counts)
    A = len(ref.order)
    h = grid.h_float
    reach = np.maximum(1, np.ceil(float(D.bounds.M) / 2 / h).astype(np.int64))
    reach = np.minimum(reach, counts)
    base = rng.integers(0, counts, size=(S, 1, grid.dimension))
    offs = rng.integers(-reach, reach + 1, size=(S, A, grid.dimension))
    offs[:, 0, :] = 0
    cfg = np.clip(base + offs, 0, counts - 1)
    uni = rng.integers(0, counts, size=(S // 4 + 1, A, grid.dimension))
    return np.concatenate([cfg, uni])[:S]


def _scenarios(D: Design, ref: ReferenceSystem, rng: np.random.Generator, S: int, T: int):
    grid = D.required_grid()
    n = grid.dimension
    h = grid.h_float
    corners = np.array(list(itertools.product(*[(-0.5, 0.5)] * n))) * h * _SHRINK
    if n == 2:
        ang = np.linspace(0, 2 * np.pi, 8, endpoint=False)
        dirs = np.stack([np.cos(ang), np.sin(ang)], axis=1)
    else:
        dirs = np.concatenate([np.eye(n), -np.eye(n)])
    names = ["toward", "away", "rotate"] + [f"axis{k}" for k in range(2 * n)]
    combos = np.array(
        list(itertools.product(range(len(corners)), range(len(dirs)), range(len(names))))
    )
    nb = max(1, len(D.spec.agents[ref.agent].neighbors))
    keep = max(8, MAX_ELEMENTS // max(1, S * T * nb * n))
    if len(combos) > keep:  # many neighbours: fewer scenarios per configuration
        combos = combos[rng.choice(len(combos), size=keep, replace=False)]
    cfg = _configs(D, ref, rng, S)
    return _Scenarios(cfg, corners[combos[:, 0]], dirs[combos[:, 1]] * _SHRINK, combos[:, 2], names)


def _directions(sc: _Scenarios, x: np.ndarray, chi_l: np.ndarray, t: np.ndarray, dt: float):
    """Unit directions u (T, S, P, L, n) of the disturbances of the L neighbours."""
    n = x.shape[-1]
    L = chi_l.shape[3]
    rel = x[:, :, :, None, :] - chi_l  # (T, S, P, L, n)
    nr = np.linalg.norm(rel, axis=-1, keepdims=True)
    axes = np.concatenate([np.eye(n), -np.eye(n)])
    tow = np.where(nr > 0, rel / np.where(nr > 0, nr, 1.0), axes[0])
    u = np.empty(np.broadcast_shapes(rel.shape, x.shape[:3] + (L, n)))
    p = sc.pattern
    u[:, :, p == 0] = tow[:, :, p == 0]
    u[:, :, p == 1] = -tow[:, :, p == 1]
    ang = 2 * np.pi * t[:, None] / dt + np.arange(L)[None, :]  # (T, L)
    rot = np.zeros((len(t), L, n))
    rot[..., 0] = np.cos(ang)
    rot[..., -1] = np.sin(ang) if n > 1 else np.cos(ang)
    rot /= np.linalg.norm(rot, axis=-1, keepdims=True)
    u[:, :, p == 2] = rot[:, None, None, :, :]
    for q in range(2 * n):
        u[:, :, p == 3 + q] = axes[(q + np.arange(L)) % (2 * n)][None, None, None]
    return u * _SHRINK


def _controls(D: Design, agent: str, sc: _Scenarios, traj: np.ndarray, t: np.ndarray):
    """|k_i(t)| (T, S, P) along the Step 1 solution, and the pieces to confirm a witness."""
    a, spec = D.agents[agent], D.spec
    dt, v = float(D.dt), float(D.constants.vmax)
    nbrs = list(spec.agents[agent].neighbors)
    order = list(_order(D, agent))
    idx = [order.index(x) for x in nbrs]
    chi_i = traj[:, :, 0, :]  # (T, S, n)
    chi_l = traj[:, :, idx, :][:, :, None]  # (T, S, 1, L, n)
    zeta = a.zeta.zeta_float(t)
    Z = a.zeta.Z_float(t)
    w = v * sc.dirs  # (P, n)
    x = (
        chi_i[:, :, None, :]
        + (1 - t / dt)[:, None, None, None] * sc.corners[None, None]
        + Z[:, None, None, None] * w[None, None]
    )  # (T, S, P, n)
    rho = float(a.cM) * t + beta(t, dt, float(D.dmax), float(D.parameters.lambda_high), v)
    u = _directions(sc, x, np.broadcast_to(chi_l, x.shape[:3] + chi_l.shape[3:]), t, dt)
    d = chi_l + rho[:, None, None, None, None] * u  # (T, S, P, L, n)
    f = spec.agents[agent].dynamics
    assert f is not None  # verify needs the dynamics
    with np.errstate(all="ignore"):
        f_ref = f.evaluate(
            {agent: chi_i, **{j: traj[:, :, k, :] for j, k in zip(nbrs, idx, strict=True)}}
        )
        f_act = f.evaluate({agent: x, **{j: d[:, :, :, k, :] for k, j in enumerate(nbrs)}})
        k = f_ref[:, :, None, :] - f_act - sc.corners[None, None] / dt
        k = k + zeta[:, None, None, None] * w[None, None]
        mag = np.linalg.norm(k, axis=-1)
    return mag, {"x": x, "d": d, "u": u, "rho": rho, "w": w, "idx": idx, "nbrs": nbrs}


def _order(D: Design, agent: str) -> tuple[str, ...]:
    from ..model.neighbors import neighborhood, network

    return neighborhood(network(D.spec), agent, D.parameters.m).order


def _confirm(D, agent, sc, traj, eps, t, parts, cand) -> float | None:
    """A rigorous lower bound of |k_i| at the witness ``cand = (T, S, P)``, or None."""
    kt, s, p = cand
    a, spec = D.agents[agent], D.spec
    f = spec.agents[agent].dynamics
    e = float(eps[s])
    if not np.isfinite(e):
        return None

    def box(c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return np.nextafter(c - e, -np.inf), np.nextafter(c + e, np.inf)

    chi_i = box(traj[kt, s, 0])
    tq = D.dt * kt / (len(t) - 1)
    Zi = a.zeta.Z_iv_point(tq)
    zi = a.zeta.zeta_iv_point(tq)
    one = enclose_fraction(1 - tq / D.dt)
    c0, w = sc.corners[p], parts["w"][p]
    x = iadd(iadd(chi_i, imul(one, (c0, c0))), imul((Zi[0], Zi[1]), (w, w)))
    rho = enclose_fraction(
        a.cM * tq + beta(tq, D.dt, D.dmax, D.parameters.lambda_high, D.constants.vmax)
    )
    ref = {agent: chi_i}
    act = {agent: x}
    for k, j in enumerate(parts["nbrs"]):
        cl = box(traj[kt, s, parts["idx"][k]])
        ref[j] = cl
        uu = parts["u"][kt, s, p, k]
        act[j] = iadd(cl, imul(rho, (uu, uu)))
    fr, fa = enclose_expression(f, ref, jacobian=False), enclose_expression(f, act, jacobian=False)
    k2 = (-c0 / float(D.dt),) * 2
    k2 = (np.nextafter(k2[0], -np.inf) * 1.0, np.nextafter(k2[1], np.inf) * 1.0)
    kk = iadd(iadd(isub((fr.lo, fr.hi), (fa.lo, fa.hi)), _widen(k2)), imul(zi, (w, w)))
    mig = np.where((kk[0] <= 0) & (kk[1] >= 0), 0.0, np.minimum(np.abs(kk[0]), np.abs(kk[1])))
    low = float(np.sqrt(np.sum(mig * mig)))
    low = np.nextafter(low * (1 - 1e-15), -np.inf)
    return float(low) if np.isfinite(low) else None


def _widen(p: tuple[np.ndarray, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Enclose (x_G - x_i0)/dt: the float division is within one ulp (and dt's rounding)."""
    lo, hi = p
    return np.nextafter(lo - np.abs(lo) * 4e-16, -np.inf), np.nextafter(
        hi + np.abs(hi) * 4e-16, np.inf
    )


def falsify(
    D: Design,
    agent: str,
    seed: int = 0,
    samples: int = 16,
    steps: int = 16,
    clock: Clock | None = None,
) -> Obligation:
    """Search for a violation of (controler:consistency) for ``agent`` (module doc); under
    ``clock``'s finite budget on a cold numba cache, on the numpy path
    (:func:`symabs.certify.workspace_check.kernel_choice`)."""
    if clock is not None:
        with kernel_choice(clock):
            return _falsify(D, agent, seed, samples, steps)
    return _falsify(D, agent, seed, samples, steps)


def _falsify(D: Design, agent: str, seed: int, samples: int, steps: int) -> Obligation:
    """:func:`falsify`."""
    from .obligations import Obligation

    t0 = time.perf_counter()
    rng = np.random.default_rng(seed)
    ref = ReferenceSystem.build(D.spec, agent, D.parameters.m)
    sc = _scenarios(D, ref, rng, samples, steps + 1)
    grid = D.required_grid()
    X0 = grid.centers(sc.cfg)
    x0_err = lattice_error(
        X0, [a + h / 2 for a, h in zip(grid.lo, grid.h, strict=True)], grid.h, sc.cfg
    )
    _, eps, traj = ref.integrate_validated(X0, D.dt, steps, L_F=D.field_lipschitz(), x0_err=x0_err)
    assert traj is not None  # nodes=True (the default) keeps the trajectory
    t = np.linspace(0.0, float(D.dt), steps + 1)
    mag, parts = _controls(D, agent, sc, traj, t)
    v = float(D.constants.vmax)
    finite = np.isfinite(mag)
    worst = float(np.max(np.where(finite, mag, -np.inf))) if finite.any() else float("nan")
    status, cex, note = _verdict(D, agent, sc, traj, eps, t, parts, mag, v)
    S, P = sc.cfg.shape[0], len(sc.pattern)
    return Obligation(
        id=f"agent.{agent}.falsifier",
        label="conditionCC",
        claim=f"agent {agent}: adversarial scenarios of (system:disturbances) under (feedback:ki)",
        verdict=status,
        method="simulation",
        margin=f"{v - worst:.6g}" if np.isfinite(worst) else None,
        detail=f"{S} configurations x {P} scenarios (cell corners x boundary targets x disturbance "
        f"patterns) x {steps + 1} times, closed-form Step 1 solution; largest |v_i| = "
        f"{worst:.9g} (v_max = {v:g}); reference error <= {float(np.max(eps)):.3g}; " + note,
        counterexample=cex,
        agent=agent,
        seconds=time.perf_counter() - t0,
    )


def _verdict(D, agent, sc, traj, eps, t, parts, mag, v) -> tuple[Status, Any, str]:
    if not np.all(np.isfinite(mag)) or not np.all(np.isfinite(eps)):
        return Status.UNKNOWN, None, "NaN or inf in the control or the reference error: unknown"
    over = np.argwhere(mag > v)
    if not len(over):
        return Status.PASSED, None, "no violation found (sampling can only pass)"
    order = np.argsort(-mag[tuple(over.T)])[:8]
    for kt, s, p in over[order]:
        low = _confirm(D, agent, sc, traj, eps, t, parts, (kt, s, p))
        if low is not None and low > v:
            cex = {
                "configuration": sc.cfg[s].tolist(),
                "t": str(D.dt * int(kt) / (len(t) - 1)),
                "x0_minus_xG": sc.corners[p].tolist(),
                "w": parts["w"][p].tolist(),
                "disturbance": sc.names[int(sc.pattern[p])],
                "max_abs_v": float(mag[kt, s, p]),
                "certified_lower_bound": low,
                "v_max": v,
            }
            return Status.REFUTED, cex, "violation confirmed by interval evaluation"
    return (
        Status.UNKNOWN,
        {"max_abs_v": float(mag.max()), "v_max": v},
        "a float excess over v_max was not confirmed by interval evaluation (within the "
        "simulation's own error): unknown",
    )
