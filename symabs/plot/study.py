"""The degree-m trade-off of ``symabs study --plot``: dt, d_max and the least planning
radius, and the build cost, against the degree of decentralization m."""

from __future__ import annotations

from pathlib import Path

from . import canvas
from .canvas import save_figure
from .styles import agent_names

__all__ = ["study_figure"]


def study_figure(result, path: str | Path | None = None):
    """The degree-m trade-off (``symabs study --plot``), m on the x-axis of three panels:
    dt (time units); d_max and the least planning radius r_i (spec units); the build cost:
    the size of the largest transition system (offset patterns or configurations, log
    scale) and the summed seconds of the distinct tables built (right axis).  Every
    (quantity, swept value) is its own series with its own colour, marker and line style.
    Build seconds are drawn only where every table of the design point was built; a point
    with tables not built is a hollow marker on the top edge (no value, never 0 s), and one
    note below the axes says which agents were not built at which m."""
    from fractions import Fraction

    fig, (ax, lx, bx) = canvas.new_figure(nrows=1, ncols=3, figsize=(14, 5.0))
    cx = bx.twinx()
    ms = sorted({r["m"] for r in result.rows if "error" not in r})
    series = _study_series(result.rows)
    notes: list[str] = []
    for k, (name, rows) in enumerate(series):
        x, tag = [r["m"] for r in rows], f", {name}" if name else ""
        c = [f"C{(5 * k + q) % 10}" for q in range(5)]  # a colour per quantity and sweep
        dts = [float(Fraction(r["dt"])) for r in rows]
        ax.plot(x, dts, "o-", color=c[0], label="dt" + tag)
        for m, r, y in zip(x, rows, dts, strict=True):
            ax.annotate(
                f"Thm {r['theorem']}",
                (m, y),
                textcoords="offset points",
                xytext=(4, -10),
                fontsize=7,
                color=c[0],
            )
        lx.plot(
            x, [float(Fraction(r["dmax"])) for r in rows], "D--", color=c[1], label="d_max" + tag
        )
        rmin = [min(float(Fraction(a["r"][0])) for a in r["agents"].values()) for r in rows]
        lx.plot(x, rmin, "s:", color=c[2], label="min r_i" + tag)
        size = [
            max((a["patterns"] or a["configurations"]) for a in r["agents"].values()) for r in rows
        ]
        bx.semilogy(x, size, ":", marker="^", color=c[3], label="largest table" + tag)
        notes += _study_seconds(cx, x, rows, c[4], tag, name)
    _study_axes(ax, lx, bx, cx, ms, len(series))
    if notes:
        fig.text(0.01, 0.01, "\n".join(notes), fontsize=7, ha="left", va="bottom")
    fig.tight_layout(rect=(0, 0.03 * (len(notes) + 1), 1, 1))
    save_figure(fig, path, 110)
    return fig


def _study_axes(ax, lx, bx, cx, ms: list, n_series: int) -> None:
    """The labels, ticks (the degrees ``ms``) and legends below the three panels of
    :func:`study_figure` (``cx``: the build seconds' right axis of ``bx``)."""
    ax.set_ylabel("dt (time units of the spec)")
    lx.set_ylabel("d_max, min r_i (spec units)")
    bx.set_ylabel("largest table (patterns or configurations)")
    cx.set_ylabel("build time of the distinct tables (s)")
    cx.set_ylim(bottom=0)
    for a, title in ((ax, "time step"), (lx, "lengths"), (bx, "build cost")):
        a.set_xlabel("degree of decentralization m")
        a.set_title(title, fontsize=9)
        a.set_xticks(ms)
        a.margins(x=0.12)
    below = {"loc": "upper center", "bbox_to_anchor": (0.5, -0.14), "fontsize": 7}
    ax.legend(ncols=min(3, max(1, n_series)), **below)
    lx.legend(ncols=2, **below)
    h1, l1 = bx.get_legend_handles_labels()
    h2, l2 = cx.get_legend_handles_labels()
    bx.legend(h1 + h2, l1 + l2, ncols=2, **below)


def _study_seconds(cx, x: list, rows: list, c: str, tag: str, name: str) -> list[str]:
    """The build seconds of one series of :func:`study_figure`: a line through the points
    whose every table was built; a hollow marker on the top edge (axes coordinates, no
    value) where some or all were not; returns the note lines naming those agents."""
    from matplotlib.transforms import blended_transform_factory

    full = [(m, _distinct_build_s(r)) for m, r in zip(x, rows, strict=True) if not _unbuilt(r)]
    full = [(m, b) for m, b in full if b is not None]
    if full:
        cx.plot(*zip(*full, strict=True), "h-", color=c, alpha=0.8, label="build s" + tag)
    missing = [(m, _unbuilt(r)) for m, r in zip(x, rows, strict=True) if _unbuilt(r)]
    if not missing:
        return []
    edge = blended_transform_factory(cx.transData, cx.transAxes)
    cx.plot(
        [m for m, _ in missing],
        [1.0] * len(missing),
        "v",
        color=c,
        mfc="none",
        ms=8,
        mew=1.5,
        transform=edge,
        clip_on=False,
        label="tables not built (note below)" + tag,
    )
    where = "; ".join(f"m = {m}: {agent_names(left, 4)}" for m, left in missing)
    return [f"not built{' (' + name + ')' if name else ''}, build s not drawn: {where}"]


def _study_series(rows: list) -> list[tuple[str, list]]:
    """The study's rows with a design, grouped by their swept values (one line each)."""
    out: dict[str, list] = {}
    for r in rows:
        if "error" not in r:
            name = ", ".join(f"{k}={v}" for k, v in r.get("swept", {}).items())
            out.setdefault(name, []).append(r)
    return list(out.items())


def _unbuilt(row: dict) -> list[str]:
    """The agents of a study row whose table was not built (nor shared with a built one)."""
    done = set()
    for i, a in row["agents"].items():
        if a.get("build_s") is not None:
            done |= {i, *(a.get("shares_with") or [])}
    return [i for i in row["agents"] if i not in done]


def _distinct_build_s(row: dict) -> float | None:
    """Build seconds of one study row, each shared table counted once; None when no table
    of the row was built (``--no-build``, or every agent over the study's budget)."""
    seen, total = set(), 0.0
    for i, a in row["agents"].items():
        key = tuple(a.get("shares_with") or [i])
        if a.get("build_s") is not None and key not in seen:
            seen.add(key)
            total += a["build_s"]
    return total if seen else None
