"""The faster ``symabs run`` and ``symabs verify`` (issue 27 items 2 and 3) give what they gave.

``run`` now splits the comparison designs between two cores (the first, m = 1, in a forked
child; the others in process after the spec's own scenario), draws figure.png panel by panel
as each design's result is known (:class:`symabs.plot.section6.Section6Figure`), and a
command runs with its garbage collector frozen and a larger first threshold
(``symabs.cli.main._collector``); design's search of N_i^{m+1} (Lemma 3.7,
``lemma:zero:deviation``) no longer calls ``np.unique``.  None of it may change a report,
a figure's bytes or the state a command leaves behind; each test here compares with an
independent version (the in-process job, numpy's own ``unique``, the figure drawn in order).
"""

from __future__ import annotations

import contextlib
import gc
import io
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from symabs.apps.main_job import comparison_results, run_job
from symabs.model.agent_classes import _sorted_unique
from symabs.spec.parse import load_spec

EX = Path(__file__).resolve().parent.parent / "examples"


def _timeless(d):
    """A report without its timings (``seconds``, ``ms``): the rest must be equal."""
    if isinstance(d, dict):
        return {k: _timeless(v) for k, v in d.items() if k not in ("seconds", "ms")}
    if isinstance(d, list):
        return [_timeless(x) for x in d]
    return d


@pytest.fixture(scope="module")
def section6_jobs():
    """Section 6's main job with the comparison split over two processes (and the panels
    it announced), and the same job in process, the independent version."""
    spec = load_spec(EX / "paper_section6.toml")
    got: list[tuple[int, int, str, object]] = []
    split = run_job(spec, parallel=True, panel=lambda k, n, t, r: got.append((k, n, t, r)))
    alone = run_job(spec, parallel=False)
    return split, alone, got


@pytest.mark.slow  # two whole Section 6 jobs (3-5 s on the 2-core machine)
def test_the_split_comparison_reports_what_the_job_in_process_reports(section6_jobs):
    split, alone, _ = section6_jobs
    assert _timeless(split.report) == _timeless(alone.report)
    assert (
        [t for t, _ in split.panels]
        == [t for t, _ in alone.panels]
        == [
            "m = 2 (spec)",
            "m = 1 (tool-chosen dt, d_max)",
            "m = 2 (tool-chosen dt, d_max)",
        ]
    )
    assert split.report["reachable_cells"] == {"1": 154, "3": 208, "4": 187}  # Section 6
    rows = [r["design"] for r in split.report["comparison"]]
    assert rows == ["m = 2 (spec)", "m = 1 (chosen)", "m = 2 (chosen)"]


@pytest.mark.slow  # shares the jobs above
def test_every_panel_is_announced_once_with_the_count_the_spec_own_first(section6_jobs):
    split, _, got = section6_jobs
    assert got[0][0] == 0  # the spec's own panel, before any comparison is known
    assert sorted(k for k, *_ in got) == list(range(len(split.panels)))
    assert {n for _, n, _, _ in got} == {len(split.panels)}
    for k, _, title, result in got:
        assert (title, result) == split.panels[k]


def test_comparison_results_of_some_designs_are_those_of_all():
    spec = load_spec(EX / "line1d.toml")
    every = comparison_results(spec)
    assert [row for _, _, row in comparison_results(spec, (1,))] == [
        row for _, _, row in every if row["design"] == "m = 1 (chosen)"
    ]
    assert comparison_results(spec, ()) == []


@pytest.fixture(scope="module")
def line_panels():
    pytest.importorskip("matplotlib")
    spec = load_spec(EX / "line1d.toml")
    return [("spec", run_job(spec, compare=False, parallel=False).panels[0][1])] + [
        (t, r) for t, r, _ in comparison_results(spec) if r is not None
    ]


def test_panels_drawn_in_any_order_give_the_same_png(line_panels, tmp_path):
    from symabs.plot import section6_figure
    from symabs.plot.section6 import Section6Figure

    section6_figure(line_panels, tmp_path / "in_order.png")
    n = line_panels[0][1].design.required_grid().dimension
    fig = Section6Figure(len(line_panels), n)
    for k in reversed(range(len(line_panels))):
        fig.panel(k, *line_panels[k])
    fig.save(tmp_path / "reversed.png")
    assert len(line_panels) >= 2
    a, b = (tmp_path / "in_order.png").read_bytes(), (tmp_path / "reversed.png").read_bytes()
    assert a[:4] == b"\x89PNG" and a == b


def test_a_panel_twice_out_of_range_or_missing_is_refused(line_panels):
    from symabs.plot.section6 import Section6Figure

    fig = Section6Figure(2, 1)
    fig.panel(1, *line_panels[0])
    with pytest.raises(ValueError, match="drawn already"):
        fig.panel(1, *line_panels[0])
    with pytest.raises(ValueError, match="out of range"):
        fig.panel(2, *line_panels[0])
    with pytest.raises(ValueError, match="1 of 2 panels not drawn"):
        fig.save(None)


def test_a_command_leaves_the_collector_as_it_found_it():
    from symabs.cli.main import _GC_THRESHOLD, _collector, main

    before = gc.get_threshold(), gc.get_freeze_count()
    with _collector():
        if before[1] == 0 and gc.isenabled():  # else a caller's own settings: left alone
            assert gc.get_threshold()[0] == max(before[0][0], _GC_THRESHOLD)
            assert gc.get_freeze_count() > before[1]  # what was alive at the start is frozen
        assert gc.get_threshold()[1:] == before[0][1:]
    assert (gc.get_threshold(), gc.get_freeze_count()) == before
    with contextlib.redirect_stdout(io.StringIO()):
        assert main(["formulas", "--m", "2"]) == 0  # a whole command
    assert (gc.get_threshold(), gc.get_freeze_count()) == before
    with contextlib.redirect_stderr(io.StringIO()):
        assert main(["verify", str(EX / "no_such_spec.toml")]) == 2  # and a refused one
    assert (gc.get_threshold(), gc.get_freeze_count()) == before


_CALLER = """
import gc, threading
from symabs.cli.main import _collector

before = gc.get_threshold(), gc.get_freeze_count()
assert before[1] == 0, before
gc.freeze()
frozen = gc.get_freeze_count()
with _collector():
    assert gc.get_threshold() == before[0] and gc.get_freeze_count() == frozen
assert gc.get_freeze_count() == frozen  # the caller's freeze is kept
gc.unfreeze()
gc.disable()
with _collector():
    assert not gc.isenabled() and gc.get_threshold() == before[0]
gc.enable()
seen = []

def other():
    with _collector():
        seen.append((gc.get_threshold(), gc.get_freeze_count()))

t = threading.Thread(target=other)
t.start()
t.join()
assert seen == [before] and (gc.get_threshold(), gc.get_freeze_count()) == before, seen
with _collector():  # and the main thread of a plain caller: frozen and raised
    assert gc.get_freeze_count() > 0 and gc.get_threshold()[0] > before[0][0]
assert (gc.get_threshold(), gc.get_freeze_count()) == before
print("ok")
"""


def test_a_callers_own_collector_settings_are_left_alone():
    """A caller that froze objects itself, or turned automatic collection off, or runs the
    command outside the main thread (two at once could restore each other's settings):
    the command changes nothing of the collector (review rvr, lows).  In a fresh
    interpreter: this test process may hold objects frozen by others."""
    import subprocess
    import sys

    r = subprocess.run([sys.executable, "-c", _CALLER], capture_output=True, text=True)
    assert r.returncode == 0 and r.stdout.strip() == "ok", r.stderr


@settings(max_examples=200, deadline=None)
@given(st.lists(st.integers(-(2**62), 2**62), max_size=60))
def test_sorted_unique_is_numpy_unique(values):
    a = np.array(values, dtype=np.int64)
    got, want = _sorted_unique(a), np.unique(a)  # numpy's own: the independent version
    assert got.dtype == want.dtype and got.tolist() == want.tolist()


@pytest.mark.parametrize(
    ("horizon", "named"),
    [("50", "the tool-chosen design of m = 1 (dt = 1/11)"), ("100", "the spec's design")],
)
def test_the_step_budget_reads_the_designs_derived_once(tmp_path, horizon, named):
    """``run``'s step budget (floor(horizon / dt) <= 400 per design) on the comparison
    designs the job then runs (``comparison_designs``, derived once): refused before any
    work, exit 2, nothing written; 50 / (3/14) = 233 steps pass, 50 / (1/11) = 550 do not."""
    from inprocess import cli

    text = (EX / "paper_section6.toml").read_text().replace("horizon = 2", f"horizon = {horizon}")
    assert f"horizon = {horizon}" in text
    spec = tmp_path / "long.toml"
    spec.write_text(text)
    out = tmp_path / "out"
    code, _, err = cli("run", str(spec), "--out", str(out))
    assert code == 2 and "scenario.horizon" in err and named in err, err
    assert not out.exists()
