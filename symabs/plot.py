"""All drawing (matplotlib, optional extra ``plot``).

* :func:`control_bounds_figure` -- per agent, the worst-case control
  magnitude over [0, dt] split into its terms against v_max: Figures
  fig:control:bounds and fig:remaining:control with the spec's numbers.
* :func:`section6_figure` -- the figure Section 6 describes: agent 2's sampled
  trajectory as circles, reachable cells of agent 3 blue, of agent 1 magenta,
  the chosen cells of agent 3 red, the reachable cells of agent 4 yellow;
  one panel per design (e.g. m = 1 and m = 2 side by side).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from .certificates import Certificate
from .reach import ScenarioResult

__all__ = ["control_bounds_figure", "section6_figure"]


def _plt():  # noqa: ANN202
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def control_terms(cert: Certificate, agent: str, t: np.ndarray) -> dict[str, np.ndarray]:
    """The worst-case bounds of the terms of (feedback:ki) along [0, dt] (floats, for drawing)."""
    D = cert.design
    b, d = D.spec.bounds, D.spec.design
    a = D.agents[agent]
    dt, dm, v = float(D.dt), float(D.dmax), float(b.vmax)
    K = float(b.L1) * np.sqrt(max(D.nmax, 0))
    shrink = dm * (dt - t) / (2 * dt)
    zeta = a.zeta.zeta_float(t)
    Z = np.concatenate([[0.0], np.cumsum((zeta[1:] + zeta[:-1]) / 2 * np.diff(t))])
    return {
        "k1: L1 sqrt(Nmax) (alpha_i + beta)": K
        * (float(a.cM) * t + shrink + float(d.lambda_high) * v * t),
        "k1: L2 |x_i - chi_i|": float(b.L2) * (shrink + v * Z),
        "k2: d_max / (2 dt)": np.full_like(t, dm / (2 * dt)),
        "k3: zeta_i v_max": zeta * v,
    }


def control_bounds_figure(cert: Certificate, path: str | Path) -> Path:
    """Stacked worst-case control terms per agent against v_max (fig:control:bounds)."""
    plt = _plt()
    D = cert.design
    ids = list(D.agents)
    fig, axes = plt.subplots(1, len(ids), figsize=(4 * len(ids), 3.6), squeeze=False)
    t = np.linspace(0, float(D.dt), 401)
    v = float(D.spec.bounds.vmax)
    for ax, i in zip(axes[0], ids, strict=True):
        terms = control_terms(cert, i, t)
        ax.stackplot(t, *terms.values(), labels=list(terms), alpha=0.8)
        total = sum(terms.values())
        ax.plot(t, np.full_like(t, v), "k--", label="v_max")
        over = total > v
        if over.any():
            ax.fill_between(t, v, total, where=over, color="red", alpha=0.5, label="excess")
        status = next(o.status for o in cert.obligations if o.id == f"agent.{i}.control")
        ax.set_title(f"agent {i}: {status} (margin {v - total.max():.3g})", fontsize=9)
        ax.set_xlabel("t")
        ax.set_ylim(0, max(v, total.max()) * 1.1)
    axes[0][0].set_ylabel("|k_i| bound")
    axes[0][-1].legend(fontsize=6, loc="lower right")
    fig.suptitle(
        f"worst-case control over [0, dt], Theorem {D.bounds.theorem}, dt = {D.dt}, "
        f"d_max = {D.dmax}, zeta = {D.spec.design.zeta}",
        fontsize=10,
    )
    fig.tight_layout()
    out = Path(path)
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return out


def _cells(ax, grid, cells, color, alpha, zorder):  # noqa: ANN001, ANN202
    from matplotlib.patches import Rectangle

    h = [float(x) for x in grid.h]
    for c in cells:
        lo = [float(grid.lo[j]) + c[j] * h[j] for j in range(2)]
        ax.add_patch(
            Rectangle(lo, h[0], h[1], facecolor=color, edgecolor="none", alpha=alpha, zorder=zorder)
        )


def section6_figure(results: Sequence[tuple[str, ScenarioResult]], path: str | Path) -> Path:
    """The Section 6 figure, one panel per (title, result)."""
    plt = _plt()
    fig, axes = plt.subplots(1, len(results), figsize=(6 * len(results), 6), squeeze=False)
    for ax, (title, r) in zip(axes[0], results, strict=True):
        grid = r.design.grid
        if grid.dimension != 2:
            ax.text(0.5, 0.5, "figure needs dimension 2", ha="center")
            continue
        reach = {**r.reach, **r.dependent}
        colors = {"3": "blue", "1": "magenta", "4": "yellow"}
        for i, col in (("3", "blue"), ("1", "magenta"), ("4", "gold")):
            if i in reach:
                _cells(ax, grid, reach[i].union, col, 0.45, 1)
        for i, rr in reach.items():
            if i not in colors:
                _cells(ax, grid, rr.union, "gray", 0.3, 1)
        if r.plan_cells:
            _cells(ax, grid, r.plan_cells, "red", 0.9, 2)
        for a, pts in r.exo_positions.items():
            ax.plot(
                pts[:, 0],
                pts[:, 1],
                "o",
                mfc="none",
                mec="green",
                ms=8,
                mew=2,
                zorder=4,
                label=f"agent {a} (sampled)",
            )
        for step in r.sample_plan:
            p = step.path
            for k in range(p.shape[1]):
                ax.plot(p[:, k, 0], p[:, k, 1], "-", color="k", lw=0.6, zorder=3)
        lo = [float(x) for x in grid.lo]
        hi = [float(x) for x in grid.hi]
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        ax.set_aspect("equal")
        counts = {i: len(rr.union) for i, rr in reach.items()}
        ax.set_title(
            f"{title}\ndt = {r.design.dt}, d_max = {r.design.dmax}, grid "
            f"{grid.counts[0]}x{grid.counts[1]}\nreachable cells {counts}",
            fontsize=9,
        )
        ax.legend(fontsize=7, loc="lower left")
        ax.grid(False)
    fig.tight_layout()
    out = Path(path)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out
