"""Red team 3 (issue 24 item 6), ``redteam3/repro_hangs_misc.sh``: requests that ran over
90 s without an estimate or a refusal are now estimated first and refused over their
budget (exit 2, naming the flag, the estimate and the --budget that would allow them).
(The SCOTS export of the reproducer, 238 s then, is now about 2 s: no budget needed.)"""

from __future__ import annotations

from pathlib import Path

from inprocess import cli

SPECS = Path(__file__).parent / "specs" / "redteam3"
S6 = str(SPECS / "section6.toml")


def test_a_study_sweep_over_the_budget_is_refused() -> None:
    """16 m x 64 lambda_low = 1,024 design points (each designs and builds) is refused."""
    ll = ",".join(f"{k}/200" for k in range(1, 65))
    code, out, err = cli("study", S6, "--m", "1..16", "--lambda-low", ll, "--quiet")
    assert code == 2 and out == ""
    assert "1,024 design points" in err and "--budget" in err


def test_a_small_sweep_is_within_the_budget() -> None:
    code, _, err = cli("study", S6, "--m", "1,2", "--lambda-low", "2/5,1/2", "--no-build")
    assert code == 0, err


def test_the_study_budget_scales(monkeypatch) -> None:
    code, _, err = cli(
        "study", S6, "--m", "1..4", "--lambda-low", "2/5,1/2", "--no-build", "--budget", "0.1"
    )
    assert code == 2 and "8 design points" in err
