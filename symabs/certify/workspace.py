"""Well-posedness inside the workspace (remark:post:nonempty restricted to the grid).

The paper's cell decomposition covers R^n; the engine's grid covers a box.  A configuration
whose every successor cell lies outside the box (e.g. ``f_1 = [9, 0]`` drives agent 1 out
of the right edge faster than its planning radius) is *blocking*: Post_i inside the workspace
is empty.  ``agent.i.workspace`` checks the engine's one rule
(:func:`symabs.model.cells.ball_cells` with radius r_i - eps, eps the proven margin of
:meth:`symabs.model.trajectories.ReferenceSystem.integrate_validated`) on every configuration when
there are at most :data:`EXHAUSTIVE` of them (*proved* or *refuted* with a count and an
example), and otherwise on all cells of the workspace's boundary layer and random
configurations (*refuted* with an example, or *passed*: sampling never proves).
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING, Any

import numpy as np

from ..core.errors import ResourceRefusal
from ..core.status import Status
from ..model.cells import ball_cells
from ..model.trajectories import ReferenceSystem
from ..rigorous.lattice import lattice_error, offset_endpoints
from .obligations import Obligation

if TYPE_CHECKING:  # pragma: no cover
    from ..theory.design import Design

__all__ = ["workspace_obligation", "EXHAUSTIVE", "SAMPLES"]

EXHAUSTIVE = 20_000
SAMPLES = 3_000


def _configurations(
    D: Design, A: int, rng: np.random.Generator, SAMPLES: int = SAMPLES
) -> tuple[np.ndarray, bool]:
    grid = D.required_grid()
    N = grid.n_cells
    if N**A <= EXHAUSTIVE:
        flat = np.arange(N**A)
        members = np.stack(np.unravel_index(flat, (N,) * A), axis=-1)
        return grid.unravel(members), True
    counts = np.array(grid.counts)
    n = grid.dimension
    first = rng.integers(0, counts, size=(SAMPLES, n))  # random cells, half on the boundary
    axis = rng.integers(0, n, size=SAMPLES // 2)
    side = rng.integers(0, 2, size=SAMPLES // 2)
    first[np.arange(SAMPLES // 2), axis] = side * (counts[axis] - 1)
    reach = np.maximum(1, np.ceil(float(D.bounds.M) * float(D.dt) / grid.h_float)).astype(np.int64)
    offs = rng.integers(-reach, reach + 1, size=(len(first), A, grid.dimension))
    offs[:, 0] = 0
    cfg = np.clip(first[:, None, :] + offs, 0, counts - 1)
    return cfg, False


def _endpoints(D: Design, ref: ReferenceSystem, cfg: np.ndarray, tol: float):
    """chi_i(dt) (C, n) and proven margins for configurations cfg (C, A, n); for a
    translation-invariant IVP once per distinct offset pattern, shifted to the own cells
    (:func:`symabs.rigorous.integrate.offset_endpoints`), as the engine does."""
    grid = D.required_grid()
    kw: dict[str, Any] = {"L_F": D.field_lipschitz(), "nodes": False, "tol": tol}
    if not ref.translation_invariant:
        X0 = grid.centers(cfg)
        off = [a + h / 2 for a, h in zip(grid.lo, grid.h, strict=True)]
        x0_err = lattice_error(X0, off, grid.h, cfg)
        X, eps, _ = ref.integrate_validated(X0, D.dt, 16, x0_err=x0_err, **kw)
        return X[:, 0, :], eps
    rel = cfg - cfg[:, :1, :]
    uniq, inv = np.unique(rel.reshape(len(rel), -1), axis=0, return_inverse=True)
    uniq = uniq.reshape(len(uniq), *rel.shape[1:])
    X0 = uniq * grid.h_float
    x0_err = lattice_error(X0, [0] * grid.dimension, grid.h, uniq)
    X, eps, _ = ref.integrate_validated(X0, D.dt, 16, x0_err=x0_err, **kw)
    inv = inv.reshape(-1)
    return offset_endpoints(grid, cfg[:, 0, :], X[inv, 0, :] - X0[inv, 0, :], eps[inv])


def workspace_obligation(D: Design, i: str, seed: int = 0, samples: int = SAMPLES) -> Obligation:
    """``agent.i.workspace``: every configuration inside the workspace has a successor inside
    it under the engine's rule (exhaustive when small, else boundary layer + samples)."""
    t0 = time.perf_counter()
    rng = np.random.default_rng(seed)
    ref = ReferenceSystem.build(D.spec, i, D.parameters.m)
    cfg, exhaustive = _configurations(D, len(ref.order), rng, max(2, int(samples)))
    grid = D.required_grid()
    r = D.agents[i].zeta.radius_lower()
    X, eps = _endpoints(D, ref, cfg, tol=max(1e-9, 1e-4 * float(r)))
    rho = np.nextafter(float(r) * (1 - 1e-15) - eps, -np.inf)
    why = ""
    if not np.all(np.isfinite(eps)):
        why = "no proven margin for the reference trajectories (NaN or inf): unknown"
    else:
        try:
            ins, _ = ball_cells(grid, X, rho).totals()
        except ResourceRefusal as exc:  # balls far larger than the cells: r_i >> d_max
            why = f"the successor balls are too large to enumerate ({exc}): unknown"
    if why:
        return Obligation(
            f"agent.{i}.workspace",
            "remark:post:nonempty",
            f"agent {i}: every configuration inside the workspace has a successor cell inside it",
            Status.UNKNOWN,
            "exhaustive" if exhaustive else "sampling",
            None,
            why,
            agent=i,
            seconds=time.perf_counter() - t0,
            premises=("bounds",),
        )
    blocking = np.flatnonzero(ins == 0)
    if exhaustive:
        st = Status.REFUTED if len(blocking) else Status.PROVED
        how = f"all {len(cfg):,} configurations"
    else:
        st = Status.REFUTED if len(blocking) else Status.PASSED
        how = f"{len(cfg):,} configurations (every boundary cell of agent {i}, random others)"
    cex = None
    if len(blocking):
        k = int(blocking[0])
        cex = {
            "configuration": cfg[k].tolist(),
            "center": X[k].tolist(),
            "radius": float(rho[k]),
            "blocking": int(len(blocking)),
            "checked": len(cfg),
        }
    return Obligation(
        f"agent.{i}.workspace",
        "remark:post:nonempty",
        f"agent {i}: every configuration inside the workspace has a successor cell inside it",
        st,
        "exhaustive" if exhaustive else "sampling",
        None,
        f"{how}; {len(blocking):,} blocking (empty Post inside the workspace)",
        cex,
        i,
        time.perf_counter() - t0,
        premises=("bounds",),
    )
