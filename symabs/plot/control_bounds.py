"""The worst-case control over [0, dt] split into the terms of (feedback:ki) against v_max
(fig:control:bounds, fig:remaining:control): one panel per class of agents with identical
bounds, on a grid (``symabs run``'s control.png)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from ..certify.verify import Certificate
from . import canvas
from .canvas import SPEED_UNIT, TIME_LABEL, place_panels, save_figure
from .styles import agent_names

__all__ = ["control_terms", "control_bounds_figure"]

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


def control_bounds_figure(cert: Certificate, path: str | Path | None = None):
    """Stacked worst-case control terms against v_max (fig:control:bounds): one panel per
    class of agents whose drawn bounds and obligation status are identical (the formation
    of 20 agents: a few panels, not 20), the panels on a grid of at most four columns."""
    D = cert.design
    t = np.linspace(0, float(D.dt), 401)
    v = float(D.constants.vmax)
    status = {o.id: o.status for o in cert.obligations}
    classes: dict[Any, tuple[list[str], dict[str, np.ndarray]]] = {}
    for i in D.agents:
        terms = control_terms(cert, i, t)
        key = (tuple(np.asarray(x).tobytes() for x in terms.values()), status[f"agent.{i}.control"])
        classes.setdefault(key, ([], terms))[0].append(i)
    ncols = min(4, math.ceil(math.sqrt(len(classes))))
    nrows = math.ceil(len(classes) / ncols)
    fig, axes = canvas.new_figure(
        nrows=nrows, ncols=ncols, figsize=(max(6.5, 4.2 * ncols), 3.3 * nrows + 1.1), squeeze=False
    )
    flat = list(axes.ravel())
    for ax, ((_, st), (ids, terms)) in zip(flat, classes.items(), strict=False):
        ax.stackplot(t, *terms.values(), labels=list(terms), alpha=0.8)
        total = np.sum(list(terms.values()), axis=0)
        ax.plot(t, np.full_like(t, v), "k--", label="v_max")
        over = total > v
        if over.any():
            ax.fill_between(t, v, total, where=over, color="red", alpha=0.5, label="excess")
        ax.set_title(f"{agent_names(ids, 4)}: {st} (margin {v - total.max():.3g})", fontsize=9)
        ax.set_xlabel(TIME_LABEL, fontsize=8)
        ax.set_ylabel(f"|k_i| bound ({SPEED_UNIT})", fontsize=7)
        ax.set_ylim(0, max(v, total.max()) * 1.1)
    for ax in flat[len(classes) :]:
        ax.set_axis_off()
    flat[0].legend(fontsize=6, loc="lower right")
    k = len(classes)
    fig.suptitle(
        f"worst-case control over [0, dt], Theorem {D.bounds.theorem}\ndt = {D.dt}, "
        f"d_max = {D.dmax}, zeta = {D.parameters.zeta}\n{len(D.agents)} agents in "
        f"{k} {'class' if k == 1 else 'classes'} of identical bounds",
        fontsize=10,
    )
    place_panels(fig, ncols, left=0.8, right=0.15, bottom=0.55, top=1.1, gap=0.75)
    if nrows > 1:
        fig.subplots_adjust(hspace=0.6)
    save_figure(fig, path, 120)
    return fig
