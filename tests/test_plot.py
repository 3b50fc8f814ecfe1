"""The figures of ``symabs run`` (symabs.plot): what Section 6's figure shows, and the fixed
layout (no ``tight_layout``) keeps every text inside the canvas."""

from __future__ import annotations

import pytest

pytest.importorskip("matplotlib")

from matplotlib.collections import LineCollection, PolyCollection
from matplotlib.figure import Figure

from symabs import plot
from symabs.apps.main_job import run_job
from symabs.spec.parse import load_spec


@pytest.fixture(scope="module")
def job():
    return run_job(load_spec("examples/paper_section6.toml"), compare=False, parallel=False)


def _drawn(monkeypatch, draw, *args) -> Figure:
    """The Figure a plot function saves (its savefig still runs)."""
    seen = []
    original = Figure.savefig

    def spy(self, *a, **k):
        seen.append(self)
        return original(self, *a, **k)

    monkeypatch.setattr(Figure, "savefig", spy)
    draw(*args)
    assert len(seen) == 1
    return seen[0]


def _texts_inside(fig: Figure) -> None:
    """All that is drawn (titles, tick labels, axis labels, legends) lies inside the canvas:
    the fixed margins of plot._place leave room for it (get_tightbbox measures what
    tight_layout would; inches)."""
    tight = fig.get_tightbbox(fig.canvas.get_renderer())
    w, h = fig.get_size_inches()
    assert -0.01 <= tight.x0 and tight.x1 <= w + 0.01, (tight, w)
    assert -0.01 <= tight.y0 and tight.y1 <= h + 0.01, (tight, h)
    titles = [ax.title.get_window_extent() for ax in fig.axes]
    assert all(t.y1 <= fig.bbox.y1 for t in titles)


def test_section6_figure_shows_the_scenario(job, tmp_path, monkeypatch):
    fig = _drawn(monkeypatch, plot.section6_figure, job.panels, tmp_path / "f.png")
    ((title, r),) = job.panels
    (ax,) = fig.axes
    polys = [c for c in ax.collections if isinstance(c, PolyCollection)]
    reach = {**r.reach, **r.dependent}
    # one collection of cells per agent with reachable cells (Section 6: 1, 3, 4), then the plan
    sizes = sorted(len(c.get_paths()) for c in polys)
    expected = sorted([len(rr.union) for rr in reach.values()] + [len(r.plan_cells)])
    assert sizes == expected and {154, 208, 187} <= set(sizes)
    (lines,) = [c for c in ax.collections if isinstance(c, LineCollection)]
    assert len(lines.get_segments()) == sum(s.path.shape[1] for s in r.sample_plan) > 0
    assert "154" in ax.get_title() and "3/14" in ax.get_title()
    _texts_inside(fig)
    assert (tmp_path / "f.png").stat().st_size > 10_000


def test_control_figure_layout(job, tmp_path, monkeypatch):
    fig = _drawn(monkeypatch, plot.control_bounds_figure, job.certificate, tmp_path / "c.png")
    assert len(fig.axes) == 4  # agents 1-4 of Section 6
    assert all("proved" in ax.get_title() for ax in fig.axes)
    _texts_inside(fig)


def test_study_figure_one_series_per_sweep_and_shared_tables_timed_once(tmp_path, monkeypatch):
    """``study --plot``: one line per swept value (not one line through every point), and the
    build seconds of a row count a table shared by agents 1 and 3 once (Section 6: the
    distinct tables are those of 1 (= 3), 2 and, at m = 1, 4)."""
    from fractions import Fraction

    from symabs.apps.study import study

    res = study(
        load_spec("examples/paper_section6.toml"),
        [1, 2],
        lambda_low=[Fraction(2, 5), Fraction(1, 2)],
    )
    fig = _drawn(monkeypatch, plot.study_figure, res, tmp_path / "s.png")
    design, cost, seconds = fig.axes
    dt = {
        ln.get_label(): list(ln.get_xdata()) for ln in design.lines if ln.get_label()[:3] == "dt "
    }
    assert dt == {"dt lambda_low=2/5": [1, 2], "dt lambda_low=1/2": [1, 2]}
    for ln in seconds.lines:
        lam = ln.get_label().split("=")[1]
        rows = [r for r in res.rows if r["swept"]["lambda_low"] == lam]
        want = []
        for r in rows:
            a = r["agents"]
            distinct = ["1", "2"] + (["4"] if a["4"]["build_s"] is not None else [])
            assert a["1"]["shares_with"] == ["1", "3"]
            want.append(sum(a[i]["build_s"] for i in distinct))
        assert list(ln.get_ydata()) == pytest.approx(want, rel=0, abs=1e-12)
