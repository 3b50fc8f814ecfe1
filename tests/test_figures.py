"""The figures in every dimension (symabs.plot; issue 26 item 4), checked by their drawn
artists -- collections of cells, lines, legend texts, axis labels -- never by file sizes:
Section 6's figure (sec:example) in the plane, as a space-time plot (n = 1) and as
projections (n = 3); the control bounds (fig:control:bounds) one panel per class of
identical agents; study.png; plan.png and plan.gif; ``--figures`` of run and plan."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("matplotlib")

from inprocess import cli
from matplotlib.collections import PolyCollection
from matplotlib.colors import to_rgba
from matplotlib.figure import Figure

from symabs import plot
from symabs.apps.main_job import run_job
from symabs.plot.plan import _plan_label
from symabs.spec.parse import load_spec, parse_spec

ROOT = Path(__file__).resolve().parent.parent
EX = ROOT / "examples"
PLAN_1D = Path(__file__).resolve().parent / "specs" / "plan_1d_crash.toml"


def _spec(name: str, **replace: str):
    text = (EX / name).read_text()
    for old, new in replace.items():
        assert old in text, old
        text = text.replace(old, new)
    return parse_spec(text)


@pytest.fixture(scope="module")
def job2():
    return run_job(load_spec(EX / "paper_section6.toml"), compare=False, parallel=False)


@pytest.fixture(scope="module")
def job1():
    return run_job(load_spec(EX / "line1d.toml"), compare=False, parallel=False)


@pytest.fixture(scope="module")
def job3():
    spec = _spec("leader3d.toml", **{"horizon = 2": 'horizon = "1/2"'})
    return run_job(spec, compare=False, parallel=False)


def _same(a, b) -> bool:
    return np.allclose(to_rgba(a)[:3], to_rgba(b)[:3])


def _cells_of(ax, color, chosen: bool = False) -> int:
    """Cells drawn in ``color`` on ``ax``: filled (face colour) or as outlines (edges); the
    chosen cells of ``run``'s figure (filled in the agent's colour, edged black) only with
    ``chosen``."""
    total = 0
    for c in ax.collections:
        if not isinstance(c, PolyCollection) or not len(c.get_paths()):
            continue
        face, edge = c.get_facecolor(), c.get_edgecolor()
        black = len(edge) and edge[0][3] > 0 and _same(edge[0], "k")
        if black != chosen:
            continue
        filled = len(face) and face[0][3] > 0 and _same(face[0], color)
        outlined = len(edge) and edge[0][3] > 0 and _same(edge[0], color)
        total += len(c.get_paths()) if filled or outlined else 0
    return total


def _legend(ax) -> list[str]:
    return [t.get_text() for t in ax.get_legend().get_texts()]


def _legend_outside(ax) -> None:
    """The legend lies beside the axes (review: it covered data), not over them."""
    r = ax.figure.canvas.get_renderer()
    box, leg = ax.get_window_extent(r), ax.get_legend().get_window_extent(r)
    assert leg.x0 >= box.x1, (leg, box)


def _texts_inside(fig: Figure) -> None:
    """Everything drawn lies inside the canvas (the fixed margins of plot.canvas.place_panels)."""
    tight = fig.get_tightbbox(fig.canvas.get_renderer())
    w, h = fig.get_size_inches()
    assert -0.01 <= tight.x0 and tight.x1 <= w + 0.01, (tight, w)
    assert -0.01 <= tight.y0 and tight.y1 <= h + 0.01, (tight, h)


def test_agent_styles_colour_and_glyph_per_agent():
    s = plot.agent_styles(["1", "2", "3", "4"], {"3": "blue", "1": "magenta"})
    assert s["3"].color == "blue" and s["1"].color == "magenta"
    assert "tab:blue" not in {s["2"].color, s["4"].color}  # never a second blue
    assert len({x.glyph for x in s.values()}) == 4
    many = plot.agent_styles([str(k) for k in range(25)])  # beyond 10: a colormap
    assert len({x.color for x in many.values()}) == 25
    assert all(isinstance(x.color, tuple) for x in many.values())


def test_section6_plane_every_agent_drawn_and_labelled(job2, tmp_path):
    fig = plot.section6_figure(job2.panels, tmp_path / "f.png")
    assert (tmp_path / "f.png").read_bytes()[:4] == b"\x89PNG"
    ((title, r),) = job2.panels
    (ax,) = fig.axes
    assert ax.get_xlabel() == "x_1 (spec units)" and ax.get_ylabel() == "x_2 (spec units)"
    styles = plot.scenario_styles(r)
    reach = {**r.reach, **r.dependent}
    for i, rr in reach.items():  # shared cells outlined, the others filled: each cell once
        assert _cells_of(ax, styles[i].color) == len(rr.union), i
    assert {len(rr.union) for rr in reach.values()} == {154, 208, 187}
    p = r.plan_agent  # review: agent 3's chosen cells were red while agent 3 is blue
    assert _cells_of(ax, styles[p].color, chosen=True) == len({tuple(c) for c in r.plan_cells})
    assert _cells_of(ax, "red", chosen=True) == 0
    (patch,) = [h for h in ax.get_legend().legend_handles if h.get_label().endswith("chosen cells")]
    assert _same(patch.get_facecolor(), styles[p].color)
    texts = _legend(ax)
    assert [t.split(":")[0] for t in texts[:4]] == ["agent 1", "agent 2", "agent 3", "agent 4"]
    assert "agent 2: exogenous, sampled positions" in texts and "agent 3: chosen cells" in texts
    assert "{" not in ax.get_title() and "154" in ax.get_title() and "3/14" in ax.get_title()
    exo = [ln for ln in ax.lines if ln.get_linestyle() == "None" and len(ln.get_xdata()) > 1]
    assert len(exo) == 1 and len(exo[0].get_xdata()) == r.steps + 1
    _texts_inside(fig)


@pytest.mark.slow
def test_twenty_agents_a_colormap_and_a_legend_entry_each():
    """The formation of 20 agents: 20 distinct colours (turbo), 20 legend entries beside
    the panel, every reachable cell drawn once in its agent's colour."""
    job = run_job(load_spec(EX / "formation20.toml"), compare=False, parallel=False)
    fig = plot.section6_figure(job.panels)
    ((_, r),) = job.panels
    (ax,) = fig.axes
    styles = plot.scenario_styles(r)
    assert len({s.color for s in styles.values()}) == 20
    assert [t.split(":")[0] for t in _legend(ax)] == [f"agent {i}" for i in styles]
    for i, rr in {**r.reach, **r.dependent}.items():
        assert _cells_of(ax, styles[i].color) == len(rr.union)
    _texts_inside(fig)


def test_section6_one_dimension_is_a_space_time_plot(job1):
    """n = 1: x against t, the cells reachable at t = k dt as bands around k dt, one band
    per (step, cell) and agent; the closed loop as x(t) lines."""
    fig = plot.section6_figure(job1.panels)
    ((_, r),) = job1.panels
    (ax,) = fig.axes
    assert ax.get_xlabel() == plot.TIME_LABEL and ax.get_ylabel() == "x_1 (spec units)"
    styles = plot.scenario_styles(r)
    reach = {**r.reach, **r.dependent}
    assert set(reach) == {"1", "2", "3", "4"}
    dt = float(r.design.dt)
    for i, rr in reach.items():
        bands = sum(len(cells) for cells in rr.steps)
        assert _cells_of(ax, styles[i].color) == bands
        (line,) = [
            ln
            for ln in ax.lines
            if ln.get_linestyle() == "-" and _same(ln.get_color(), styles[i].color)
        ]
        t = np.asarray(line.get_xdata())
        assert t[0] == 0 and t[-1] == pytest.approx(r.steps * dt)
    first = ax.collections[0].get_paths()[0].vertices
    assert np.ptp(first[:, 0]) == pytest.approx(0.6 * dt)  # a band of 0.6 dt
    assert np.ptp(first[:, 1]) == pytest.approx(float(r.design.grid.h[0]))
    assert len(_legend(ax)) == 4
    _texts_inside(fig)


def test_section6_three_dimensions_as_projections(job3):
    fig = plot.section6_figure(job3.panels)
    ((_, r),) = job3.panels
    assert len(fig.axes) == 3
    pairs = [(0, 1), (0, 2), (1, 2)]
    styles = plot.scenario_styles(r)
    reach = {**r.reach, **r.dependent}
    for ax, (a, b) in zip(fig.axes, pairs, strict=True):
        assert ax.get_xlabel() == f"x_{a + 1} (spec units)"
        assert ax.get_ylabel() == f"x_{b + 1} (spec units)"
        assert f"projection on (x_{a + 1}, x_{b + 1})" in ax.get_title()
        for i, rr in reach.items():
            assert _cells_of(ax, styles[i].color) == len({(c[a], c[b]) for c in rr.union})
        assert len(_legend(ax)) == 5  # four agents and the chosen cells
    _texts_inside(fig)


def test_control_one_panel_per_class_on_a_grid(job2):
    from symabs.certify.verify import verify

    fig = plot.control_bounds_figure(job2.certificate)
    (ax,) = fig.axes  # Section 6: the four agents have the same bounds
    assert ax.get_title().startswith("agents 1, 2, 3 and 4: proved")
    assert ax.get_xlabel() == plot.TIME_LABEL and "spec units per time unit" in ax.get_ylabel()
    assert "4 agents in 1 class of identical bounds" in fig._suptitle.get_text()  # singular
    _texts_inside(fig)
    m1 = _spec("paper_section6.toml", **{"m = 2": "m = 1", 'dt = "3/14"': "", 'dmax = "9/14"': ""})
    fig = plot.control_bounds_figure(verify(m1, falsify=False))
    titles = [a.get_title().split(":")[0] for a in fig.axes if a.axison]
    assert titles == ["agents 1, 2 and 3", "agent 4"]  # agent 4 follows agent 3, not 2
    ring = verify(load_spec(EX / "formation20.toml"), falsify=False)
    fig = plot.control_bounds_figure(ring)  # 20 identical agents: one panel, not 20
    (ax,) = fig.axes
    assert ax.get_title().startswith("agents 1, 2, 3, 4 and 16 more: proved")
    assert fig.get_size_inches()[0] < 10


def test_study_series_units_and_not_built(tmp_path):
    from fractions import Fraction

    from symabs.apps.study import study

    spec = load_spec(EX / "paper_section6.toml")
    res = study(spec, [1, 2], lambda_low=[Fraction(2, 5), Fraction(1, 2)], build=False)
    fig = plot.study_figure(res, tmp_path / "s.png")
    dt_ax, len_ax, cost, seconds = fig.axes
    assert "time units" in dt_ax.get_ylabel() and "spec units" in len_ax.get_ylabel()
    assert seconds.get_ylabel().endswith("(s)")
    labels = [ln.get_label() for a in fig.axes for ln in a.lines]
    assert len(labels) == len(set(labels))  # every series distinct
    styles = {
        (ln.get_color(), ln.get_marker(), ln.get_linestyle()) for a in fig.axes for ln in a.lines
    }
    assert len(styles) == len(labels)
    colours = [ln.get_color() for a in fig.axes for ln in a.lines]
    assert len(set(colours)) == len(colours)  # review: every series was the same blue
    marks = [ln for ln in seconds.lines if ln.get_label().startswith("tables not built")]
    assert len(marks) == 2 and all(list(ln.get_xdata()) == [1, 2] for ln in marks)
    for ln in marks:  # on the top edge in axes coordinates: no value, never 0 s
        assert list(ln.get_ydata()) == [1.0, 1.0] and ln.get_transform() != seconds.transData
    assert not [
        ln for ln in seconds.lines if ln.get_label().startswith("build s") and len(ln.get_xdata())
    ]
    assert not seconds.texts  # one note below the axes, no labels that overlap
    (note,) = fig.texts
    assert note.get_text().count("not built (lambda_low=") == 2
    fig.canvas.draw()
    r = fig.canvas.get_renderer()
    for a in (dt_ax, len_ax, cost):  # the legends below the axes, inside the figure
        box, leg = a.get_window_extent(r), a.get_legend().get_window_extent(r)
        assert leg.y1 < box.y0 and leg.y0 >= 0
    nb = note.get_window_extent(r)
    assert nb.x1 <= fig.bbox.x1 and all(
        nb.y1 <= a.get_legend().get_window_extent(r).y0 + 1 for a in (dt_ax, len_ax, cost)
    )


def test_study_one_series_per_sweep_and_shared_tables_timed_once():
    """``study --plot`` with builds: one line per swept value, and the build seconds of a row
    count a table shared by agents 1 and 3 once (Section 6: the distinct tables are those of
    1 (= 3), 2 and, at m = 1, 4; agent 4's table at m = 2 is over the study's budget and
    named as not built)."""
    from fractions import Fraction

    from symabs.apps.study import study

    res = study(
        load_spec(EX / "paper_section6.toml"), [1, 2], lambda_low=[Fraction(2, 5), Fraction(1, 2)]
    )
    fig = plot.study_figure(res)
    dt_ax, _, _, seconds = fig.axes
    dt = {ln.get_label(): list(ln.get_xdata()) for ln in dt_ax.lines}
    assert dt == {"dt, lambda_low=2/5": [1, 2], "dt, lambda_low=1/2": [1, 2]}
    for ln in (x for x in seconds.lines if x.get_label().startswith("build s")):
        lam = ln.get_label().split("=")[1]
        want = []
        for r in (r for r in res.rows if r["swept"]["lambda_low"] == lam):
            a = r["agents"]
            assert a["1"]["shares_with"] == ["1", "3"]
            if a["4"]["build_s"] is not None:  # only rows whose every table was built
                want.append(sum(a[i]["build_s"] for i in ("1", "2", "4")))
        assert list(ln.get_ydata()) == pytest.approx(want, rel=0, abs=1e-12)
    unbuilt = [r for r in res.rows if r["agents"]["4"]["build_s"] is None]
    note = " ".join(t.get_text() for t in fig.texts)
    assert note.count(": agent 4") == len(unbuilt) and not seconds.texts


@pytest.fixture(scope="module")
def plan1():
    from symabs.apps.planner import load_plan_spec, plan
    from symabs.certify.verify import verify

    spec, tasks = load_plan_spec(PLAN_1D)
    return plan(verify(spec, falsify=False), tasks, horizon=6)


def test_plan_one_dimension_space_time(plan1, tmp_path):
    """The reproducer plan_1d_crash.toml: a 1-D plan draws (x against t, goals labelled)."""
    fig = plot.plan_figure(plan1, tmp_path / "plan.png")
    (ax,) = fig.axes
    assert ax.get_xlabel() == plot.TIME_LABEL and ax.get_ylabel() == "x_1 (spec units)"
    assert _legend(ax)[:4] == [_plan_label(plan1, i) for i in "1234"]
    assert [t.split(" (")[0] for t in _legend(ax)[:4]] == [f"agent {i}" for i in "1234"]
    assert {t.get_text() for t in ax.texts} == {"goal 1", "goal 4"}
    _legend_outside(ax)
    _texts_inside(fig)
    traj = plan1.trajectories()
    lines = [ln for ln in ax.lines if ln.get_linestyle() in ("-", "--")]
    assert len(lines) == 4
    for ln, i in zip(lines, "1234", strict=True):
        assert np.allclose(ln.get_ydata(), traj[i][:, 0])
        assert ln.get_xdata()[-1] == pytest.approx(len(plan1.steps) * float(plan1.design.dt))


FOUR_D = """
[system]
dimension = 4
workspace = [[-1, 1], [-1, 1], [-1, 1], [-1, 1]]
[parameters]
rho = 1
[agents]
1 = { neighbors = [2], dynamics = "sat(x2 - x1, rho)" }
2 = { neighbors = [],  dynamics = "0" }
[bounds]
M = 2
L1 = 1
L2 = 1
vmax = 1
[design]
m = 1
lambda_low = "2/5"
lambda_high = "9/10"
cbar = "1/2"
[scenario]
initial = { 1 = ["1/2", "1/2", "1/2", "1/2"], 2 = [0, 0, 0, 0] }
horizon = 1
exogenous = { 2 = [0, 0, 0, 0] }
[tasks]
[tasks.1]
goal = { box = [[0, 1], [0, 1], [-1, 1], [-1, 1]] }
"""


def test_plan_four_dimensions_every_pair(tmp_path):
    """n = 4: plan.png projects on all 6 pairs of axes (review: it showed the 3 with x_1)."""
    from symabs.apps.planner import load_plan_spec, plan
    from symabs.certify.verify import verify

    path = tmp_path / "four.toml"
    path.write_text(FOUR_D)
    spec, tasks = load_plan_spec(path)
    res = plan(verify(spec, falsify=False), tasks)
    fig = plot.plan_figure(res)
    shown = [ax for ax in fig.axes if ax.axison]
    want = [f"projection on (x_{a}, x_{b})" for a in range(1, 5) for b in range(a + 1, 5)]
    assert [ax.get_title() for ax in shown] == want
    assert all({"goal 1"} <= {t.get_text() for t in ax.texts} for ax in shown)
    _texts_inside(fig)


def test_plan_animation_one_dimension_ids_step_and_target(plan1, tmp_path):
    fig = plot.plan_animation(plan1, tmp_path / "plan.gif", frames_per_step=1)
    assert (tmp_path / "plan.gif").read_bytes()[:4] == b"GIF8"
    (ax,) = fig.axes
    ids = {t.get_text() for t in ax.texts}
    assert ids == {"1", "2", "3", "4"}
    assert ax.get_title().startswith(f"step {len(plan1.steps)} of {len(plan1.steps)}, t = ")
    outlined = [p for p in ax.patches if p.get_visible() and not p.get_fill()]
    assert len(outlined) == sum(1 for i in "1234" if i in plan1.steps[-1].chosen)
    assert [t.get_text() for t in ax.get_yticklabels()] == [f"agent {i}" for i in "1234"]


def test_plan_plane_zoomed_with_goals_labelled(tmp_path):
    from symabs.apps.planner import load_plan_spec, plan
    from symabs.certify.verify import verify

    spec, tasks = load_plan_spec(EX / "section6_plan.toml")
    res = plan(verify(spec, falsify=False), tasks, horizon=2)
    fig = plot.plan_figure(res)
    (ax,) = fig.axes
    assert {"goal 1", "goal 3", "goal 4", "waypoint 1 of 4"} <= {t.get_text() for t in ax.texts}
    lo, hi = ax.get_xlim()
    assert hi - lo < 20  # zoomed in from the workspace [-10, 10]
    legend = _legend(ax)
    assert len(legend) == 6 and ax.get_xlabel() == "x_1 (spec units)"
    assert legend[4:] == ["chosen cells (outlined)", "cells meeting an obstacle"]
    _legend_outside(ax)


@pytest.mark.slow
def test_cli_figures_flag(tmp_path):
    out = tmp_path / "p"
    code, stdout, err = cli(
        "plan", str(PLAN_1D), "--out", str(out), "--horizon", "3", "--figures", "none"
    )
    assert code in (0, 3), err  # reached or gave up within 3 steps: a verdict, no crash
    assert sorted(p.name for p in out.iterdir()) == ["plan.json"]
    assert "plan.png" not in stdout
    code, stdout, err = cli("plan", str(PLAN_1D), "--out", str(out), "--horizon", "3", "--json")
    assert sorted(p.name for p in out.iterdir()) == ["plan.json", "plan.png"]  # png by default
    assert json.loads(stdout)["written"] == ["plan.json", "plan.png"]
    code, stdout, err = cli(
        "plan", str(PLAN_1D), "--out", str(out), "--horizon", "3", "--figures", "all"
    )
    assert sorted(p.name for p in out.iterdir()) == ["plan.gif", "plan.json", "plan.png"]
    assert "plan.png, plan.gif" in stdout
    run = tmp_path / "r"
    code, stdout, err = cli(
        "run", str(EX / "line1d.toml"), "--out", str(run), "--no-compare", "--figures", "none"
    )
    assert code == 0, err
    assert sorted(p.name for p in run.iterdir()) == ["report.json"] and "figure.png" not in err


def test_figures_none_needs_no_matplotlib(tmp_path, monkeypatch):
    """``--figures none``: the report without matplotlib; png without it is bad input."""
    import sys

    for name in [m for m in sys.modules if m == "matplotlib" or m.startswith("matplotlib.")]:
        monkeypatch.delitem(sys.modules, name)
    monkeypatch.setitem(sys.modules, "matplotlib", None)
    out = tmp_path / "r"
    code, _, err = cli(
        "run", str(EX / "line1d.toml"), "--out", str(out), "--no-compare", "--figures", "none"
    )
    assert code == 0, err
    assert sorted(p.name for p in out.iterdir()) == ["report.json"]
    code, _, err = cli("plan", str(PLAN_1D), "--out", str(tmp_path / "p"), "--figures", "png")
    assert code == 2 and "--figures" in err and "matplotlib" in err
    assert not (tmp_path / "p").exists()


@pytest.mark.slow
def test_cli_run_draws_one_and_three_dimensions(tmp_path, monkeypatch, saved_figures):
    """``run`` on the 1-D and 3-D examples writes both figures, and they show the agents
    (the Figures drawn are caught as they are saved)."""
    seen: list[Figure] = saved_figures
    monkeypatch.setattr("symabs.core.scheduling.Background", _Inline)
    for name, panels in (("line1d.toml", 1), ("leader3d.toml", 3)):
        seen.clear()
        out = tmp_path / name
        code, stdout, err = cli("run", str(EX / name), "--out", str(out), "--no-compare")
        assert code == 0, err
        assert {"figure.png", "control.png", "report.json"} <= {p.name for p in out.iterdir()}
        figure = next(f for f in seen if any("reachable cells" in a.get_title() for a in f.axes))
        assert len(figure.axes) == panels
        assert all(len(_legend(a)) >= 4 for a in figure.axes)


@pytest.mark.slow
def test_cli_plan_three_dimensions_shows_the_agents(tmp_path, saved_figures):
    """``plan`` on the 3-D example: reached (exit 0), plan.png with one projection per pair
    of axes, each with a legend entry per agent and each goal labelled."""
    seen: list[Figure] = saved_figures
    out = tmp_path / "p3"
    code, stdout, err = cli("plan", str(EX / "leader3d.toml"), "--out", str(out), "--no-falsify")
    assert code == 0 and "plan: reached" in stdout, err
    assert sorted(p.name for p in out.iterdir()) == ["plan.json", "plan.png"]
    (fig,) = seen
    assert len(fig.axes) == 3
    for ax in fig.axes:
        assert [t.split(" (")[0] for t in _legend(ax)][:4] == [f"agent {i}" for i in "1234"]
        assert {"goal 1", "goal 4"} <= {t.get_text() for t in ax.texts}
        _legend_outside(ax)
    _texts_inside(fig)


class _Inline:
    """:class:`symabs.core.scheduling.Background` run in this process (so the spy sees it)."""

    def __init__(self, fn, args):
        self.value = fn(args)

    def result(self):
        return self.value

    def cancel(self):
        pass


def _overlap(a, b) -> bool:
    return a.x0 < b.x1 and b.x0 < a.x1 and a.y0 < b.y1 and b.y0 < a.y1


def test_plan_animation_ids_clear_of_goal_labels(tmp_path):
    """leader3d (agents 1 and 4 end inside their goals): at the last frame of plan.gif no
    agent id overlaps a goal label (review: "goal 4" collided with the id "4")."""
    from symabs.apps.planner import load_plan_spec, plan
    from symabs.certify.verify import verify

    spec, tasks = load_plan_spec(EX / "leader3d.toml")
    res = plan(verify(spec, falsify=False), tasks, cl_steps=16)
    assert res.status == "reached"
    fig = plot.plan_animation(res, None, frames_per_step=1)
    (ax,) = fig.axes
    fig.canvas.draw()
    r = fig.canvas.get_renderer()
    goals = [t for t in ax.texts if t.get_text().startswith("goal")]
    ids = [t for t in ax.texts if t.get_text() in res.initial]
    assert len(goals) == 2 and len(ids) == 4
    for g in goals:
        for i in ids:
            assert not _overlap(g.get_window_extent(r), i.get_window_extent(r)), (g, i)


def test_formation20_goal_labels_do_not_collide():
    """formation20's plan.png: 20 goal labels (the agent ids), none overlapping another
    (review: "goal 7oal 6", goal 16 hidden), all inside the figure."""
    from symabs.apps.planner import load_plan_spec, plan
    from symabs.certify.verify import verify

    spec, tasks = load_plan_spec(EX / "formation20.toml")
    res = plan(verify(spec, falsify=False), tasks, cl_steps=8, horizon=3)
    fig = plot.plan_figure(res)
    (ax,) = fig.axes
    fig.canvas.draw()
    r = fig.canvas.get_renderer()
    labels = [t for t in ax.texts]
    assert sorted(t.get_text() for t in labels) == sorted(tasks.agents)
    boxes = [t.get_window_extent(r) for t in labels]
    for k, a in enumerate(boxes):
        assert all(not _overlap(a, b) for b in boxes[k + 1 :]), labels[k].get_text()
    assert "goals labelled by agent id" in fig._suptitle.get_text()
    _legend_outside(ax)
    _texts_inside(fig)


def test_run_summary_names_the_measure_by_dimension(job1, job2, job3):
    """The summary's reachable measure (cells x cell measure): length in 1-D, area in 2-D,
    volume in 3-D (review: the 3-D summary said "area")."""
    for job, word in ((job1, "length"), (job2, "area"), (job3, "volume")):
        rows = [s for s in job.summary() if ", reachable cells {" in s]
        assert rows and all(f", {word} {{" in s for s in rows), (word, rows)
