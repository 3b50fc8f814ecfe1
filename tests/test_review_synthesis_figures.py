"""Review finding 4: ``winning.png`` in workspace units with labels, a colour bar in every
panel (1-D too), the objective's regions and the initial configuration drawn, a visible
note when nothing wins; ``synthesize --figures none|png|all`` (``--no-plot`` kept as the
alias of ``none``).  The figures are captured by wrapping ``symabs.plot.canvas.new_figure``,
where every figure is made."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from inprocess import cli

import symabs.plot.canvas as canvas

ROOT = Path(__file__).resolve().parent.parent
EX = ROOT / "examples"
BAND = (EX / "synthesis_1d_safe.toml").read_text()


@pytest.fixture
def figures(monkeypatch):
    made = []
    real = canvas.new_figure

    def capture(**kw):
        fig, axes = real(**kw)
        made.append(fig)
        return fig, axes

    monkeypatch.setattr(canvas, "new_figure", capture)
    return made


def _spec(tmp_path, text: str) -> str:
    path = tmp_path / "spec.toml"
    path.write_text(text)
    return str(path)


@pytest.mark.parametrize(
    "flags, files",
    [
        (("--figures", "none"), set()),
        (("--no-plot",), set()),
        ((), {"winning.png"}),
        (("--figures", "png"), {"winning.png"}),
        (("--figures", "all"), {"winning.png", "closed_loop.png"}),
    ],
)
def test_the_figures_flag(tmp_path, flags, files):
    out = tmp_path / "o"
    code, stdout, err = cli(
        "synthesize", str(EX / "synthesis_1d_safe.toml"), "--out", str(out), "--no-falsify", *flags
    )
    assert code == 0, err
    assert {p.name for p in out.glob("*.png")} == files


def test_a_bad_figures_value_is_bad_input(tmp_path):
    code, _, err = cli(
        "synthesize",
        str(EX / "synthesis_1d_safe.toml"),
        "--out",
        str(tmp_path / "o"),
        "--figures",
        "pdf",
    )
    assert code == 2 and "--figures" in err and not (tmp_path / "o").exists()


def test_a_1d_panel_in_workspace_units_with_colour_bar_region_and_initial(tmp_path, figures):
    out = tmp_path / "o"
    code, _, err = cli(
        "synthesize",
        str(EX / "synthesis_1d_safe.toml"),
        "--out",
        str(out),
        "--no-falsify",
        "--no-simulate",
    )
    assert code == 0, err
    (fig,) = figures
    panel, bar = fig.axes  # the agent's panel and its colour bar
    assert "spec units" in panel.get_xlabel() and "spec units" in panel.get_ylabel()
    assert panel.get_xlim() == (0.0, 20.0)  # workspace [[0, 20]], not cell indices
    assert bar.get_ylabel().startswith("winning")
    labels = panel.get_legend_handles_labels()[1]
    assert "initial" in labels and "target" in labels  # safe = "band": the band [6, 14]
    xs = sorted(
        {
            round(float(line.get_xdata()[0]), 6)
            for line in panel.lines
            if line.get_linestyle() == "--"
        }
    )
    assert xs[0] >= 6 and xs[-1] <= 14 and len(xs) == 2
    assert not [t for t in panel.texts if "no winning" in t.get_text()]


def test_nothing_winning_says_so(tmp_path, figures):
    # line1d: both robust agents lose everywhere (0 winning states): the panels were a
    # single purple with no colour bar and read as blank.
    code, _, err = cli(
        "synthesize",
        str(EX / "line1d.toml"),
        "--out",
        str(tmp_path / "o"),
        "--no-falsify",
        "--no-simulate",
    )
    js = json.loads((tmp_path / "o" / "synthesis.json").read_text())
    assert all(a["winning_states"] == 0 for a in js["agents"].values()), err
    (fig,) = figures
    panels = [ax for ax in fig.axes if ax.get_title()]
    assert len(panels) == 2 and len(fig.axes) == 4  # two colour bars
    for ax in panels:
        assert any("no winning configuration" in t.get_text() for t in ax.texts)
        assert ax.get_xlim() == (-5.0, 5.0)


def test_an_ltl_panel_outlines_the_regions_the_formula_names(tmp_path, figures):
    text = BAND.replace("band = ", "band2 = ").replace('safe = "band"', 'ltl = "G band2"')
    code, _, err = cli(
        "synthesize",
        _spec(tmp_path, text),
        "--out",
        str(tmp_path / "o"),
        "--no-falsify",
        "--figures",
        "all",
    )
    assert code == 0, err
    winning, loop = figures
    assert "ltl: band2" in winning.axes[0].get_legend_handles_labels()[1]
    ax = loop.axes[0]
    assert ax.get_xlabel() == "step" and "spec units" in ax.get_ylabel()
    assert "simulated" in ax.get_title()
