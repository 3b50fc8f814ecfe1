"""Red team 3 (issue 24 item 6), ``redteam3/repro_hangs_misc.sh``: requests that ran over
90 s without an estimate or a refusal are now estimated first and refused over their
budget (exit 2, naming the flag, the estimate and the --budget that would allow them)."""

from __future__ import annotations

from pathlib import Path

import pytest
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


def test_a_long_scots_export_is_refused_with_its_estimate(tmp_path) -> None:
    """Agent 1 of Section 6 with all 1,936 inputs: 27.9 M transitions, 238 s measured; the
    estimate (transitions x SCS_SECONDS_PER_TRANSITION) is over the 60 s budget."""
    out = tmp_path / "scs"
    code, _, err = cli(
        "table", S6, "--agent", "1", "--export", str(out), "--format", "scs", "--quiet"
    )
    assert code == 2 and "refusing SCOTS export of agent 1" in err
    assert "--budget" in err and not out.exists()


@pytest.mark.parametrize("k", [2, 3])
def test_a_scots_export_with_few_inputs_runs(tmp_path, k) -> None:
    """The estimate scales with the inputs: an export of a few configurations is allowed
    (the library entry point, as ``table --export`` calls it)."""
    from symabs.apps.export import EXPORT_TIME_LIMIT_S, export
    from symabs.engine.transys import AgentAbstraction
    from symabs.spec.parse import load_spec
    from symabs.theory.design import design

    ab = AgentAbstraction(design(load_spec(S6)), "1")
    inputs = [{"2": [c, c]} for c in range(k)]
    files = export(ab, tmp_path / "scs", "scs", inputs=inputs, time_limit_s=EXPORT_TIME_LIMIT_S)
    assert {p.name for p in files} == {"grid.scs", "tf.scs", "inputs.json"}
