"""The admissible (dt, d_max) region of a design (deltat:interval, dmax:interval,
time:tbar), one curve family per theorem (``symabs formulas --constraints --plot``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from . import canvas
from .canvas import save_figure

__all__ = ["plot_admissible_region"]


_REGION_STYLE = {"5.5": "tab:green", "5.1": "tab:orange"}


def plot_admissible_region(result, path: str | Path | None = None):
    """The admissible (dt, d_max) region of a design, one curve family per theorem.

    ``result`` is a :class:`~symabs.theory.derivations.ConstraintsReport` made with a design
    (``constraints_report(spec=design(spec))``) or its ``.spec``.  Per theorem: the d_max
    bounds at t = 0 and t = dt (dmax:interval), their min shaded where dt < dt_sup
    (deltat:interval) and, for Theorem 5.1, dt < t_bar (time:tbar); the design's point.  For a
    Theorem 5.5 design the Theorem 5.1 region (the spec's cbar, else 1/2) is drawn too, so
    the gain of the zero-deviation case shows.  Floats only for drawing: membership of a
    point is decided exactly by :meth:`~symabs.theory.spec_constraints.SpecRegion.contains`."""
    sc = getattr(result, "spec", result)
    if sc is None or not hasattr(sc, "regions"):
        raise ValueError("plot_admissible_region needs constraints_report(spec=design(spec))")
    fig, ax = canvas.new_figure(figsize=(10, 5.2))
    caps = [float(r.dt_sup) for r in sc.regions.values() if r.dt_sup is not None]
    hi = 1.1 * max([*caps, 1.5 * float(sc.dt)])
    dt = np.linspace(hi / 4000, hi, 1200)
    top = float(sc.dmax)
    lines = []
    for name, r in sc.regions.items():
        line, most = _draw_theorem(ax, name, r, dt, hi, sc.dt)
        lines.append(line)
        if most is not None:
            top = max(top, most)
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
    ax.set_xlabel("dt (time units of the spec)")
    ax.set_ylabel("d_max (spec units)")
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    ax.set_title("\n".join(lines), fontsize=9)
    fig.tight_layout()
    save_figure(fig, path, 120)
    return fig


def _draw_theorem(
    ax, name: str, r, dt: np.ndarray, hi: float, design_dt
) -> tuple[str, float | None]:
    """One theorem's curves of :func:`plot_admissible_region` on the samples ``dt``: the
    d_max bounds at t = 0 and t = dt, the admissible band, the dt_sup and t_bar lines;
    returns its title line and the highest admissible d_max drawn (None: none); ``hi`` is
    the right end of the dt axis."""
    import sympy as sp

    from ..theory.printed_equations import SYMBOLS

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
    sup = r.dmax_sup(design_dt)
    tb = "" if r.t_bar is None else f" and dt < t_bar = {float(r.t_bar):.6g}"
    line = f"Thm {name}: dt < {r.dt_sup}{tb}, d_max <= {sup} at dt = {design_dt}"
    return line, float(low[ok].max()) if ok.any() else None
