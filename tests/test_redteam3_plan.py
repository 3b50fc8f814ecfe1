"""Red team 3 (issue 24 items 3 and 6): ``plan`` and ``run`` verdicts count every violation,
``plan``'s requests are checked and budgeted, its outputs never follow a planted symlink,
and an exception after the work is an internal error (exit 4), never a verdict.

Reproducers: ``redteam3/repro_plan_vmax.sh``, ``repro_plan_flags.sh``, ``repro_plan_hangs.sh``
and ``plan_1d_crash.toml`` (copied to ``tests/specs/redteam3/``).  A simulated closed loop
can show a violation of v_max (``input:bound``) or a missed cell; it never proves a step."""

from __future__ import annotations

import json
import os
import re
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from inprocess import cli

from symabs.apps.plan_result import PlanOutcome
from symabs.core.status import ExitCode

SPECS = Path(__file__).parent / "specs" / "redteam3"
pytestmark = pytest.mark.filterwarnings("ignore::UserWarning")


def test_plan_exits_1_when_its_closed_loop_breaks_vmax(tmp_path) -> None:
    """``plan_vmax_reached.toml``: an exogenous agent at |v| = 45 drags agent 1 over
    v_max = 5; the plan reaches its goals on TS_i, the simulation violates input:bound."""
    code, out, err = cli("plan", str(SPECS / "plan_vmax_reached.toml"), "--out", str(tmp_path))
    assert code == ExitCode.REFUTED, err
    assert "VIOLATED (simulation)" in out
    first = out.splitlines()[0]  # the first line does not read as a success
    assert first.startswith("plan: reached on the abstractions TS_i, but NOT in the closed loop")
    js = json.loads((tmp_path / "plan.json").read_text())
    assert js["status"] == "reached" and js["exit_code"] == 1
    assert js["ok"] is False and js["simulation_ok"] is False and js["all_within_vmax"] is False
    vmax = 5.0
    over = [s for s in js["steps"] if any(v > vmax for v in s["max_abs_v"].values())]
    assert over and all(s["ok"] is False and s["within_vmax"] is False for s in over)
    assert js["max_abs_v"] > vmax  # the oracle: the numbers themselves


def test_run_report_ok_is_the_runs_verdict(tmp_path) -> None:
    """``run`` on the same system: exit 1, and report.json's ``ok`` says so; verify alone
    holds (``verify_ok``), the simulation does not (``simulation_ok``)."""
    spec = str(SPECS / "plan_vmax_reached.toml")
    code, out, err = cli("run", spec, "--out", str(tmp_path), "--no-compare", "--quiet")
    assert code == ExitCode.REFUTED, err
    rep = json.loads((tmp_path / "report.json").read_text())
    assert (rep["ok"], rep["verify_ok"], rep["simulation_ok"]) == (False, True, False)
    assert rep["verify"]["ok"] is True
    vmax = float(rep["simulation"]["v_max"])
    assert max(rep["simulation"]["max_abs_v"].values()) > vmax
    assert "VIOLATED (simulation)" in out and "verify: ok" in out


def test_plan_ok_when_nothing_is_violated(tmp_path) -> None:
    """The untampered planning example with a short horizon: every step ``ok``, exit code
    and ``ok`` agree with the outcome on TS_i."""
    spec = str(SPECS / "plan_section6.toml")
    code, _, err = cli("plan", spec, "--out", str(tmp_path), "--no-falsify", "--horizon", "2")
    js = json.loads((tmp_path / "plan.json").read_text())
    assert code == js["exit_code"], err
    assert js["simulation_ok"] is all(s["ok"] for s in js["steps"])
    assert js["ok"] is (code == 0)
    if js["simulation_ok"]:
        assert code == {"reached": 0, "infeasible": 1, "gave_up": 3}[js["status"]]


@pytest.mark.parametrize(
    ("argv", "flag"),
    [
        (["--cl-steps", "0"], "--cl-steps"),
        (["--cl-steps", "-1"], "--cl-steps"),
        (["--cl-steps", "100000000"], "--cl-steps"),
        (["--horizon", "0"], "--horizon"),
        (["--horizon", "-3"], "--horizon"),
        (["--horizon", "100000"], "--horizon"),
        (["--horizon", "300", "--cl-steps", "100000"], "--cl-steps"),  # the closed loop's RK4
    ],
)
def test_plan_flags_are_checked_before_any_work(tmp_path, argv, flag) -> None:
    out = tmp_path / "o"
    code, _, err = cli("plan", str(SPECS / "plan_section6.toml"), "--out", str(out), *argv)
    assert code == ExitCode.BAD_INPUT
    assert re.match(rf"symabs plan: error: {flag}: ", err), err
    assert not out.exists()  # nothing written


@pytest.mark.parametrize(
    ("spec", "field"),
    [
        ("plan_horizon_1e300.toml", "scenario.horizon"),
        ("plan_horizon_1e5.toml", "scenario.horizon"),
        ("plan_5000_waypoints.toml", "tasks.1.waypoints"),
    ],
)
def test_plan_requests_over_the_budget_are_refused(tmp_path, spec, field) -> None:
    """``repro_plan_hangs.sh``: each ran unbounded; now refused at once, naming the field,
    the estimate and the limit (``--budget F`` raises it)."""
    code, _, err = cli("plan", str(SPECS / spec), "--out", str(tmp_path / "o"))
    assert code == ExitCode.BAD_INPUT
    assert f"error: {field}: " in err and "above the limit" in err and "--budget" in err


def test_plan_budget_flag_raises_the_limit(tmp_path) -> None:
    """--budget 0.001 lowers the step limit below the example's 14 steps."""
    spec = str(SPECS / "plan_section6.toml")
    code, _, err = cli("plan", spec, "--out", str(tmp_path / "o"), "--budget", "0.001")
    assert code == ExitCode.BAD_INPUT and "scenario.horizon" in err


def test_plan_output_that_is_a_directory_is_refused(tmp_path) -> None:
    (tmp_path / "plan.json").mkdir()
    code, _, err = cli("plan", str(SPECS / "plan_section6.toml"), "--out", str(tmp_path))
    assert code == ExitCode.BAD_INPUT and "plan.json' exists and is not a file" in err


def test_plan_and_run_never_write_through_a_planted_symlink(tmp_path) -> None:
    """``repro_plan_flags.sh`` (o5): plan.json, plan.png and report.json planted as
    symlinks to a file outside --out; the file keeps its content, the links are replaced."""
    victim = tmp_path / "outside.json"
    victim.write_text("ORIGINAL")
    out = tmp_path / "o"
    out.mkdir()
    for name in ("plan.json", "plan.png", "plan.gif", "report.json"):
        os.symlink(victim, out / name)
    spec = str(SPECS / "plan_section6.toml")
    cli("plan", spec, "--out", str(out), "--no-falsify", "--horizon", "2")
    cli("run", str(SPECS / "plan_vmax_reached.toml"), "--out", str(out), "--no-compare", "--quiet")
    assert victim.read_text() == "ORIGINAL"
    for name in ("plan.json", "report.json"):
        assert not (out / name).is_symlink() and json.loads((out / name).read_text())
    assert not list(out.glob(".plan*")) and not list(out.glob(".report*"))  # no temporaries


def test_drawing_failure_after_the_work_is_an_internal_error(tmp_path, monkeypatch) -> None:
    """A failure in the figures after plan.json is written: exit 4 with the traceback in a
    log file and a note of what was written, never 1 ("proved infeasible")."""
    import symabs.plot

    def broken(*a, **k):
        raise ValueError("cannot reshape array of size 1 into shape (2)")

    monkeypatch.setattr(symabs.plot, "plan_figure", broken)
    spec = str(SPECS / "plan_section6.toml")
    code, _, err = cli("plan", spec, "--out", str(tmp_path), "--no-falsify", "--horizon", "2")
    assert code == ExitCode.INTERNAL == 4
    assert "internal error: please report (ValueError: cannot reshape" in err
    log = re.search(r"the traceback is in (\S+\.log)", err)
    assert log and "Traceback" in Path(log.group(1)).read_text()
    assert "plan.json is written" in err and json.loads((tmp_path / "plan.json").read_text())
    Path(log.group(1)).unlink()


def test_1d_plan_is_never_a_verdict_of_infeasibility(tmp_path) -> None:
    """``plan_1d_crash.toml``: a 1-D plan that is not infeasible (its goals are visited; kept
    goals give up, issue 25 item 1: agent 4's drift moves it out of its goal); whether the
    figures draw 1-D or not, the exit is the plan's verdict (3) or an internal error (4),
    never 1."""
    code, _, err = cli("plan", str(SPECS / "plan_1d_crash.toml"), "--out", str(tmp_path))
    js = json.loads((tmp_path / "plan.json").read_text())
    assert js["status"] == "gave_up" and js["exit_code"] == 3
    assert code in (ExitCode.UNKNOWN, ExitCode.INTERNAL), err
    if code == ExitCode.INTERNAL:
        assert "internal error: please report" in err and "plan.json is written" in err
        Path(re.search(r"the traceback is in (\S+\.log)", err).group(1)).unlink()


def test_any_unexpected_exception_exits_4(monkeypatch) -> None:
    """main around the dispatch: an exception that is not a SymabsError is exit 4."""
    import symabs.cli.main as climain

    def boom(args):
        raise KeyError("not a verdict")

    parser = climain.build_parser
    monkeypatch.setattr(
        climain,
        "build_parser",
        lambda: _with_func(parser(), "neighbors", boom),
    )
    code, out, err = cli("neighbors", "x.toml", "--agent", "1", "--m", "1")
    assert code == ExitCode.INTERNAL and out == ""
    assert err.startswith("symabs neighbors: internal error: please report (KeyError:")
    Path(re.search(r"the traceback is in (\S+\.log)", err).group(1)).unlink()


def _with_func(parser, command, func):
    sub = next(a for a in parser._actions if a.dest == "command")
    sub.choices[command].set_defaults(func=func)
    return parser


_V = st.one_of(st.floats(0, 10), st.just(float("nan")), st.just(float("inf")))


@settings(max_examples=200, deadline=None)
@given(
    st.sampled_from(list(PlanOutcome)),
    st.lists(
        st.tuples(st.dictionaries(st.sampled_from("123"), st.tuples(_V, st.booleans()))),
        max_size=5,
    ),
)
def test_the_exit_code_rule(outcome, steps) -> None:
    """PlanResult.exit_code against an oracle written here: 1 when any simulated step has
    an agent with |v| > v_max = 5 (NaN and inf included) or not landed, else the outcome's
    0 / 1 / 3; ``ok`` iff the exit code is 0; a step's ``ok`` is both checks."""
    from types import SimpleNamespace

    from symabs.apps.plan_result import PlanResult, PlanStep

    made = []
    for k, (agents,) in enumerate(steps):
        r = SimpleNamespace(
            max_v={a: v for a, (v, _) in agents.items()},
            landed={a: ok for a, (_, ok) in agents.items()},
        )
        r.ok = all(r.landed.values())
        made.append(PlanStep(k, {}, {}, {}, r, (), 0.0, 0.0, None, 5.0))
    res = PlanResult(None, None, outcome, {}, made, {}, len(made), {}, {})
    broken = any(not (v <= 5.0 and ok) for (agents,) in steps for v, ok in agents.values())
    want = 1 if broken else {"reached": 0, "infeasible": 1, "gave_up": 3}[outcome.value]
    assert int(res.exit_code) == want
    assert res.simulation_ok is (not broken)
    for s, (agents,) in zip(made, steps, strict=True):
        assert s.ok is all(v <= 5.0 and ok for v, ok in agents.values())
