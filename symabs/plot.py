"""All drawing (matplotlib, optional extra ``plot``).

* :func:`control_bounds_figure` -- per agent, the worst-case control
  magnitude over [0, dt] split into its terms against v_max: Figures
  fig:control:bounds and fig:remaining:control with the spec's numbers.
* :func:`section6_figure` -- the figure Section 6 describes: agent 2's sampled
  trajectory as circles, reachable cells of agent 3 blue, of agent 1 magenta,
  the chosen cells of agent 3 red, the reachable cells of agent 4 yellow;
  one panel per design (e.g. m = 1 and m = 2 side by side).
* :func:`plot_admissible_region` -- the admissible (dt, d_max) region of a design from the
  derived constraints of :mod:`symabs.theory.derivations` (deltat:interval, dmax:interval).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from .apps.reach import ScenarioResult
from .certify.verify import Certificate

__all__ = ["new_figure", "control_bounds_figure", "section6_figure", "plot_admissible_region"]


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def new_figure(**kw):
    """``(fig, axes)`` as ``plt.subplots(**kw)`` makes them, on an Agg canvas without
    importing pyplot (a fifth of a second at startup); nothing to close afterwards."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=kw.pop("figsize", None))
    FigureCanvasAgg(fig)
    return fig, fig.subplots(**kw)


def _place(
    fig, ncols: int, *, left: float, right: float, bottom: float, top: float, gap: float
) -> None:
    """``subplots_adjust`` with the margins and the gap between panels in inches.

    The figures of ``symabs run`` have fixed font sizes, so their text needs fixed room;
    ``tight_layout`` measures it by drawing the figure once more, which took about half of
    each figure's time (0.6-0.7 s of 1.2-1.6 s on the 2-core machine)."""
    w, h = fig.get_size_inches()
    panel = (w - left - right - gap * (ncols - 1)) / ncols
    fig.subplots_adjust(
        left=left / w, right=1 - right / w, bottom=bottom / h, top=1 - top / h, wspace=gap / panel
    )


_TERM_LABELS = {
    "k1_neighbours": "k1: L1 sqrt(Nmax) (alpha_i + beta)",
    "k1_self": "k1: L2 |x_i - chi_i|",
    "k2": "k2: d_max / (2 dt)",
    "k3": "k3: zeta_i v_max",
}


def control_terms(cert: Certificate, agent: str, t: np.ndarray) -> dict[str, np.ndarray]:
    """The worst-case bounds of the terms of (feedback:ki) along [0, dt], from the one
    :class:`~symabs.theory.control_bound.ControlBound` evaluated in floats (for drawing only)."""
    D = cert.design
    cb = D.control_bound(agent).convert(float)
    zeta = D.agents[agent].zeta.zeta_float(t)
    Z = np.concatenate([[0.0], np.cumsum((zeta[1:] + zeta[:-1]) / 2 * np.diff(t))])
    terms = cb.terms(t, zeta, Z)
    return {_TERM_LABELS[k]: np.broadcast_to(v, t.shape) for k, v in terms.items()}


def control_bounds_figure(cert: Certificate, path: str | Path) -> Path:
    """Stacked worst-case control terms per agent against v_max (fig:control:bounds)."""
    D = cert.design
    ids = list(D.agents)
    fig, axes = new_figure(nrows=1, ncols=len(ids), figsize=(4 * len(ids), 3.6), squeeze=False)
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
    _place(fig, len(ids), left=0.8, right=0.15, bottom=0.55, top=0.7, gap=0.55)
    out = Path(path)
    fig.savefig(out, dpi=120)
    return out


def _cells(ax, grid, cells, color, alpha, zorder):
    """The cells as one :class:`~matplotlib.collections.PolyCollection` (one artist, its
    vertices computed at once) with the corners a ``Rectangle(x0, w, h)`` gets from its
    patch transform, ``x0`` and ``x0 + ((x0 + w) - x0)`` per axis: the same picture as a
    PatchCollection of rectangles, without building a patch per cell."""
    from matplotlib.collections import PolyCollection

    h = np.array([float(x) for x in grid.h[:2]])
    lo = np.array([float(x) for x in grid.lo[:2]])
    p0 = lo + np.array([list(c) for c in cells], dtype=np.int64).reshape(-1, 2) * h
    p1 = p0 + ((p0 + h) - p0)
    corners = [(p0, p0), (p1, p0), (p1, p1), (p0, p1)]  # unit_rectangle order
    verts = np.stack([np.stack([a[:, 0], b[:, 1]], axis=-1) for a, b in corners], axis=1)
    ax.add_collection(
        PolyCollection(verts, facecolor=color, edgecolor="none", alpha=alpha, zorder=zorder)
    )


SECTION6_COLORS = {"3": "blue", "1": "magenta", "4": "gold"}


def section6_figure(
    results: Sequence[tuple[str, ScenarioResult]],
    path: str | Path,
    colors: dict[str, str] | None = None,
) -> Path:
    """The Section 6 figure, one panel per (title, result).

    ``colors`` maps agent ids to the colour of their reachable cells (default: the spec's
    ``[scenario] colors``, else :data:`SECTION6_COLORS`, the paper's blue / magenta / yellow
    for agents 3 / 1 / 4); agents without a colour are grey."""
    from matplotlib.collections import LineCollection

    fig, axes = new_figure(
        nrows=1, ncols=len(results), figsize=(6 * len(results), 6), squeeze=False
    )
    for ax, (title, r) in zip(axes[0], results, strict=True):
        grid = r.design.grid
        if grid.dimension != 2:
            ax.text(0.5, 0.5, "figure needs dimension 2", ha="center")
            continue
        reach = {**r.reach, **r.dependent}
        sc = r.design.spec.scenario
        cols = colors or (sc.colors if sc is not None and sc.colors else SECTION6_COLORS)
        for i, rr in reach.items():
            if i in cols:
                _cells(ax, grid, rr.union, cols[i], 0.45, 1)
            else:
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
        paths = [step.path[:, k, :2] for step in r.sample_plan for k in range(step.path.shape[1])]
        if paths:  # one artist for all the closed-loop paths
            ax.add_collection(LineCollection(paths, colors="k", linewidths=0.6, zorder=3))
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
    _place(fig, len(results), left=0.7, right=0.25, bottom=0.45, top=0.75, gap=0.7)
    out = Path(path)
    fig.savefig(out, dpi=110)
    return out


_REGION_STYLE = {"5.5": "tab:green", "5.1": "tab:orange"}


def plot_admissible_region(result, path: str | Path) -> Path:
    """The admissible (dt, d_max) region of a design, one curve family per theorem.

    ``result`` is a :class:`~symabs.theory.derivations.ConstraintsReport` made with a design
    (``constraints_report(spec=design(spec))``) or its ``.spec``.  Per theorem: the d_max
    bounds at t = 0 and t = dt (dmax:interval), their min shaded where dt < dt_sup
    (deltat:interval) and, for Theorem 5.1, dt < t_bar (time:tbar); the design's point.  For a
    Theorem 5.5 design the Theorem 5.1 region (the spec's cbar, else 1/2) is drawn too, so
    the gain of the zero-deviation case shows.  Floats only for drawing: membership of a
    point is decided exactly by :meth:`~symabs.theory.derivations.SpecRegion.contains`."""
    import sympy as sp

    from .theory.derivations import SYMBOLS

    sc = getattr(result, "spec", result)
    if sc is None or not hasattr(sc, "regions"):
        raise ValueError("plot_admissible_region needs constraints_report(spec=design(spec))")
    plt = _plt()
    fig, ax = plt.subplots(figsize=(10, 5.2))
    caps = [float(r.dt_sup) for r in sc.regions.values() if r.dt_sup is not None]
    hi = 1.1 * max([*caps, 1.5 * float(sc.dt)])
    dt = np.linspace(hi / 4000, hi, 1200)
    top = float(sc.dmax)
    lines = []
    for name, r in sc.regions.items():
        col = _REGION_STYLE.get(name, "tab:blue")
        left, right = (
            np.broadcast_to(sp.lambdify(SYMBOLS.dt, e, "numpy")(dt), dt.shape).astype(float)
            for e in (r.dmax_left, r.dmax_right)
        )
        lim = np.inf if r.dt_sup is None else float(r.dt_sup)
        if r.t_bar is not None:
            lim = min(lim, float(r.t_bar.lo))
            if float(r.t_bar.lo) <= hi:
                ax.axvline(float(r.t_bar.lo), color=col, ls=(0, (1, 3)), label=f"{name}: t_bar")
        low = np.minimum(left, right)
        ok = (dt < lim) & (low > 0)
        tag = f"Thm {name}" + (f" (cbar = {r.cbar}, {r.cbar_source})" if r.cbar else "")
        ax.plot(dt, left, color=col, ls="--", lw=1, label=f"{tag}: d_max bound at t = 0")
        ax.plot(dt, right, color=col, ls=":", lw=1.3, label=f"{tag}: d_max bound at t = dt")
        ax.fill_between(dt, 0, low, where=ok, color=col, alpha=0.3, label=f"{tag}: admissible")
        if r.dt_sup is not None:
            ax.axvline(float(r.dt_sup), color=col, ls="-.", lw=1, label=f"{name}: dt < {r.dt_sup}")
        if ok.any():
            top = max(top, float(low[ok].max()))
        sup = r.dmax_sup(sc.dt)
        tb = "" if r.t_bar is None else f" and dt < t_bar = {float(r.t_bar):.6g}"
        lines.append(f"Thm {name}: dt < {r.dt_sup}{tb}, d_max <= {sup} at dt = {sc.dt}")
    inside = "inside" if sc.in_region else "outside"
    ax.plot(
        [float(sc.dt)],
        [float(sc.dmax)],
        "k*",
        ms=12,
        zorder=5,
        label=f"design ({sc.dt}, {sc.dmax}), {inside}",
    )
    ax.set_xlim(0, hi)
    ax.set_ylim(0, 1.25 * top)
    ax.set_xlabel("dt")
    ax.set_ylabel("d_max")
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    ax.set_title("\n".join(lines), fontsize=9)
    fig.tight_layout()
    out = Path(path)
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return out


# -- planning (symabs.apps.planner) -------------------------------------------------------------------
__all__ += ["plan_figure", "plan_animation"]

_PLAN_COLORS = (
    "tab:blue",
    "tab:red",
    "tab:green",
    "tab:purple",
    "tab:orange",
    "tab:brown",
    "tab:pink",
    "tab:olive",
    "tab:cyan",
    "tab:gray",
)


def _plan_axes(ax, result, colors) -> None:
    """Grid frame, obstacles (cells meeting them grey, shapes outlined), goal and waypoint
    cells per agent (light), for :func:`plan_figure` and :func:`plan_animation`."""
    from matplotlib.patches import Circle, Rectangle

    grid = result.design.grid
    obst = np.zeros(grid.n_cells, dtype=bool)
    for m in result.masks.values():
        obst |= m["obstacles"]
    _cells(ax, grid, grid.unravel(np.flatnonzero(obst)).tolist(), "0.55", 0.6, 1)
    for o in (
        *result.tasks.obstacles,
        *(o for t in result.tasks.agents.values() for o in t.obstacles),
    ):
        if o.kind == "box":
            (a, b), (c, d) = ((float(x), float(y)) for x, y in o.box)
            ax.add_patch(Rectangle((a, c), b - a, d - c, fill=False, ec="k", lw=1.2, zorder=5))
        elif o.kind == "ball":
            ax.add_patch(
                Circle(
                    tuple(float(x) for x in o.center),
                    float(o.radius),
                    fill=False,
                    ec="k",
                    lw=1.2,
                    zorder=5,
                )
            )
    for i, m in result.masks.items():
        for q, u in enumerate(m["regions"]):
            last = q == len(m["regions"]) - 1
            _cells(
                ax,
                grid,
                grid.unravel(np.flatnonzero(u)).tolist(),
                colors[i],
                0.35 if last else 0.18,
                2,
            )
    lo, hi = [float(x) for x in grid.lo], [float(x) for x in grid.hi]
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal")


def _plan_colors(result) -> dict[str, str]:
    return {a: _PLAN_COLORS[k % len(_PLAN_COLORS)] for k, a in enumerate(result.initial)}


def plan_figure(result, path: str | Path) -> Path:
    """Cells, obstacles, goals and the simulated closed-loop trajectories of a
    :class:`symabs.apps.planner.PlanResult` (dimension 2): obstacle cells grey with the shapes
    outlined, goal cells (waypoints lighter) in each agent's colour, the chosen cells
    outlined, the paths as lines from a circle (start) to a star (end)."""
    from matplotlib.patches import Rectangle

    plt = _plt()
    grid = result.design.grid
    fig, ax = plt.subplots(figsize=(8.5 if len(result.initial) > 6 else 7, 7))
    if grid.dimension != 2:
        ax.text(0.5, 0.5, "figure needs dimension 2", ha="center")
    else:
        colors = _plan_colors(result)
        _plan_axes(ax, result, colors)
        h = [float(x) for x in grid.h]
        for s in result.steps:
            for i, c in s.chosen.items():
                lo = [float(grid.lo[j]) + c[j] * h[j] for j in range(2)]
                ax.add_patch(Rectangle(lo, h[0], h[1], fill=False, ec=colors[i], lw=0.8, zorder=3))
        for i, p in result.trajectories().items():
            exo = result.agents[i].status == "exogenous"
            ax.plot(
                p[:, 0],
                p[:, 1],
                "--" if exo else "-",
                color=colors[i],
                lw=1.4,
                zorder=4,
                label=f"agent {i} ({result.agents[i].status})",
            )
            ax.plot(p[0, 0], p[0, 1], "o", color=colors[i], ms=6, zorder=6)
            ax.plot(p[-1, 0], p[-1, 1], "*", color=colors[i], ms=11, zorder=6)
        if len(colors) > 6:  # many agents: the legend beside the grid
            ax.legend(fontsize=6, loc="upper left", bbox_to_anchor=(1.01, 1.0))
        else:
            ax.legend(fontsize=7, loc="lower left")
    ax.set_title(
        f"plan: {result.status}, {len(result.steps)} steps of dt = {result.design.dt}, "
        f"grid {'x'.join(map(str, grid.counts))}\nclosed loop simulated "
        "(Proposition 3.18)",
        fontsize=9,
    )
    fig.tight_layout()
    out = Path(path)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def plan_animation(result, path: str | Path, fps: int = 12, frames_per_step: int = 6) -> Path:
    """A GIF (matplotlib.animation, pillow writer) of the agents moving over the grid along
    the simulated closed loop of a :class:`symabs.apps.planner.PlanResult`, with trails."""
    from matplotlib import animation

    plt = _plt()
    traj = result.trajectories()
    ids = list(traj)
    n = max(1, len(result.steps))
    per = (len(next(iter(traj.values()))) - 1) // n
    idx = sorted(
        {
            0,
            *[
                int(round(k * per / frames_per_step)) + s * per
                for s in range(n)
                for k in range(1, frames_per_step + 1)
            ],
        }
    )
    colors = _plan_colors(result)
    fig, ax = plt.subplots(figsize=(5.5, 5.5))
    _plan_axes(ax, result, colors)
    dots = {i: ax.plot([], [], "o", color=colors[i], ms=7, zorder=7)[0] for i in ids}
    trails = {i: ax.plot([], [], "-", color=colors[i], lw=1, zorder=6)[0] for i in ids}
    title = ax.set_title("", fontsize=9)
    dt = float(result.design.dt)

    def draw(f: int):
        k = idx[f]
        for i in ids:
            p = traj[i]
            dots[i].set_data([p[k, 0]], [p[k, 1]])
            trails[i].set_data(p[: k + 1, 0], p[: k + 1, 1])
        title.set_text(f"t = {k / max(per, 1) * dt:.3f} (simulated closed loop)")
        return [*dots.values(), *trails.values(), title]

    anim = animation.FuncAnimation(fig, draw, frames=len(idx), blit=False)
    out = Path(path)
    anim.save(out, writer=animation.PillowWriter(fps=fps))
    plt.close(fig)
    return out


def study_figure(result, path: str | Path) -> Path:
    """The degree-m trade-off (``symabs study --plot``), m on the x-axis of two panels: dt,
    d_max and the least planning radius r_i (left); the build cost (right): the summed build
    seconds of the tables the study built, and the size of the largest transition system
    (offset patterns or configurations, log scale)."""
    from fractions import Fraction

    plt = _plt()
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(10, 4))
    cx, ms = None, sorted({r["m"] for r in result.rows if "error" not in r})
    for k, (name, rows) in enumerate(_study_series(result.rows)):  # one series per sweep
        x, tag, c = [r["m"] for r in rows], f" {name}" if name else "", f"C{k % 10}"
        for key, lab, style in (("dt", "dt", "o-"), ("dmax", "d_max", "o--")):
            ax.plot(x, [float(Fraction(r[key])) for r in rows], style, color=c, label=lab + tag)
        rmin = [min(float(Fraction(a["r"][0])) for a in r["agents"].values()) for r in rows]
        ax.plot(x, rmin, "s:", color=c, label="min r_i" + tag)
        for m, r in zip(x, rows, strict=True):
            ax.annotate(f"Thm {r['theorem']}", (m, float(Fraction(r["dt"]))), fontsize=7)
        size = [
            max((a["patterns"] or a["configurations"]) for a in r["agents"].values()) for r in rows
        ]
        bx.semilogy(x, size, ":", marker="^", color=c, label="largest table" + tag)
        built = [_distinct_build_s(r) for r in rows]
        if any(built):
            cx = cx or bx.twinx()
            cx.plot(x, built, "o-", color=c, alpha=0.6, label="build s" + tag)
    ax.set_xlabel("degree of decentralization m")
    ax.set_title("design", fontsize=9)
    ax.legend(fontsize=6, loc="best")
    bx.set_ylabel("size (patterns or configurations)")
    bx.set_xlabel("degree of decentralization m")
    bx.set_title("build cost (o: seconds of the distinct tables built)", fontsize=9)
    handles, labels = bx.get_legend_handles_labels()
    if cx is not None:
        cx.set_ylabel("seconds")
        h, lab = cx.get_legend_handles_labels()
        handles, labels = handles + h, labels + lab
    bx.legend(handles, labels, fontsize=6, loc="center right")
    for a in (ax, bx):
        a.set_xticks(ms)
    fig.tight_layout()
    out = Path(path)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def _study_series(rows: list) -> list[tuple[str, list]]:
    """The study's rows with a design, grouped by their swept values (one line each)."""
    out: dict[str, list] = {}
    for r in rows:
        if "error" not in r:
            name = ", ".join(f"{k}={v}" for k, v in r.get("swept", {}).items())
            out.setdefault(name, []).append(r)
    return list(out.items())


def _distinct_build_s(row: dict) -> float:
    """Build seconds of one study row, each shared table counted once."""
    seen, total = set(), 0.0
    for i, a in row["agents"].items():
        key = tuple(a.get("shares_with") or [i])
        if a.get("build_s") is not None and key not in seen:
            seen.add(key)
            total += a["build_s"]
    return total


__all__ += ["study_figure"]


# == Synthesis (issue 25; symabs.synthesis): winning domains and simulated runs ==============
# This block is owned by the synthesis work; the figures above are not touched by it.


def winning_figure(result, grid, path: str | Path) -> Path:
    """``winning.png`` of :func:`symabs.synthesis.synthesize.synthesize`: one panel per
    agent.  Robust agents, n = 2: the own cells coloured by the fraction of the other
    members' configurations from which they win (initial automaton state); n = 1: the win
    over (own cell, first member's cell); n = 3: the fraction projected on the first two
    axes.  Cooperative agents: the planned cells over the grid.  Written to a temporary
    name, then renamed."""
    import os

    agents = list(result.agents)
    fig, axes = new_figure(ncols=max(1, len(agents)), figsize=(4.2 * max(1, len(agents)), 4.0))
    axes = np.atleast_1d(axes)
    counts, n = tuple(grid.counts), grid.dimension
    N = int(np.prod(counts))
    for ax, a in zip(axes, agents, strict=False):
        s, c = result.agents[a], result.controllers.get(a)
        ax.set_title(f"agent {a}: {s.objective}, {s.mode}, {s.status.value}", fontsize=9)
        if c is not None and c.rank is not None:
            q0 = int(c.header["automaton"]["initial"])
            win = c.rank[q0] >= 0
            rest = max(1, win.size // N)
            if n == 1 and rest > 1:
                members = np.prod([counts[0]] * (len(c.header["order"]) - 2), dtype=np.int64)
                img = win.reshape(N, counts[0], members).mean(axis=2)
                ax.imshow(img.T, origin="lower", aspect="auto", vmin=0, vmax=1, cmap="viridis")
                ax.set_xlabel(f"cell of agent {a}")
                ax.set_ylabel(f"cell of agent {c.header['order'][1]}")
                continue
            frac = win.reshape(N, rest).mean(axis=1).reshape(counts)
            if n == 1:
                frac = frac[:, None]
            elif n == 3:
                frac = frac.mean(axis=2)
            im = ax.imshow(frac.T, origin="lower", aspect="auto", vmin=0, vmax=1, cmap="viridis")
            fig.colorbar(im, ax=ax, fraction=0.046, label="fraction winning")
        elif s.plan and s.plan.get("cells"):
            cells = np.array(s.plan["cells"])
            x = cells[:, 0]
            y = cells[:, 1] if n >= 2 else np.arange(len(cells))
            ax.plot(x, y, "o-", ms=3)
            ax.set_xlim(-0.5, counts[0] - 0.5)
            ax.set_ylim(-0.5, (counts[1] if n >= 2 else len(cells)) - 0.5)
            ax.set_ylabel("cell axis 2" if n >= 2 else "step")
        ax.set_xlabel(ax.get_xlabel() or "cell axis 1")
    fig.tight_layout()
    out = Path(path)
    tmp = out.with_name(f".{out.name}.{os.getpid()}.tmp.png")
    fig.savefig(tmp, dpi=100)
    os.replace(tmp, out)
    return out


__all__ += ["winning_figure"]
