"""Every verify bounded in time (issue 24 item 5): a total budget turns what is left into
unknown with the budget stated, never into a pass; progress on stderr after a few seconds.

No timed assertion here (the wall times are benchmarks/verify_budget.py's): a budget of 0 s
is spent before anything runs, so every check it governs must come out unknown, naming it.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from inprocess import cli

from symabs.certify import budget
from symabs.certify.budget import Clock, not_checked
from symabs.certify.verify import verify
from symabs.core.status import Status
from symabs.spec.parse import load_spec

SPECS = Path(__file__).resolve().parent / "specs"
ROOT = Path(__file__).resolve().parent.parent


def _spent() -> float:
    return 1e-9  # a budget spent before the first check


@pytest.mark.parametrize("by_class", [False, True])
def test_a_spent_budget_leaves_unknown_never_passed(by_class: bool) -> None:
    spec = load_spec("examples/paper_section6.toml")
    cert = verify(spec, by_class=by_class, time_budget=_spent())
    st = {o.id: o for o in cert.obligations}
    assert int(cert.exit_code) == 3 and not cert.ok
    governed = [o for o in cert.obligations if o.method == "budget"]
    assert governed, "nothing reported as left by the budget"
    for o in governed:
        assert o.status is Status.UNKNOWN and "time budget" in o.detail and o.budget
    for i in ("1", "2", "3", "4"):  # the per-agent conclusions and checks are unknown
        o = cert.obligation(f"agent.{i}.planning")
        assert o.status is Status.UNKNOWN
        ws = cert.obligation(f"agent.{i}.workspace")
        assert ws.status is Status.UNKNOWN, ws.detail
    assert not any(o.status is Status.PASSED for o in st.values() if o.method == "sampling")
    assert cert.to_json()["time_budget_s"] == pytest.approx(_spent())


def test_unbounded_is_the_library_default() -> None:
    cert = verify(load_spec(SPECS / "workspace_sampler_miss.toml"), falsify=False)
    assert cert.time_budget is None
    assert cert.obligation("agent.1.workspace").status is Status.REFUTED


def test_cli_time_budget_flag() -> None:
    path = str(SPECS / "workspace_sampler_miss.toml")
    code, out, err = cli("verify", path, "--json", "--time-budget", "1e-9", "--quiet")
    assert code == 3, err
    js = json.loads(out)
    assert js["time_budget_s"] == 1e-9 and not js["ok"]
    assert any(o["method"] == "budget" for o in js["obligations"])
    assert err == ""  # --quiet: no progress lines
    code, out, err = cli("verify", path, "--json", "--time-budget", "0", "--no-falsify")
    assert code == 1 and json.loads(out)["time_budget_s"] is None  # 0: no limit
    for bad in ("-1", "nan", "x", "1e7"):
        code, out, err = cli("verify", path, "--time-budget", bad)
        assert code == 2 and "--time-budget" in err and out == "", bad


def test_progress_after_a_few_seconds(monkeypatch) -> None:
    monkeypatch.setattr(budget, "PROGRESS_AFTER_S", 0.0)
    path = str(SPECS / "workspace_sampler_miss.toml")
    code, out, err = cli("verify", path, "--json", "--no-falsify")
    assert code == 1
    assert "[symabs] verify:" in err and "of 6 s" in err


def test_clock_and_not_checked() -> None:
    c = Clock(None)
    assert c.remaining() == float("inf") and not c.expired()
    o = not_checked(Clock(0), "agent.1.falsifier", "conditionCC", "claim", agent="1")
    assert o.verdict is Status.UNKNOWN and o.agent == "1" and "--time-budget" in o.detail
    heard: list[str] = []
    c = Clock(10, heard.append)
    c.note("early")  # within the first seconds: silent
    assert heard == []


def test_the_text_summary_says_the_budget_was_spent() -> None:
    """The table's last line names the spent budget and how to raise it (review of issue 24:
    the unknown rows said only 'budget')."""
    path = str(ROOT / "examples" / "line1d.toml")
    code, out, _ = cli("verify", path, "--time-budget", "1e-9", "--quiet", "--no-falsify")
    assert code == 3
    last = out.strip().splitlines()[-1]
    assert "not checked: the time budget of 1e-09 s was spent; raise --time-budget" in last
    code, out, _ = cli("verify", path, "--time-budget", "0", "--quiet", "--no-falsify")
    assert "time budget" not in out.strip().splitlines()[-1]
