"""Messages that say what is wrong in words (review of issue 24): ``verify`` of a spec
without ``[bounds]`` ended with "got None"; ``verify --per-agent`` of a ``[network]`` spec
with "got ''"."""

from __future__ import annotations

from pathlib import Path

from inprocess import cli

ROOT = Path(__file__).resolve().parent.parent


def test_a_spec_without_bounds_names_the_section_and_the_file() -> None:
    spec = str(ROOT / "examples" / "paper_example22.toml")
    code, out, err = cli("verify", spec)
    assert code == 2 and out == "", err
    assert err.startswith("symabs verify: error: [bounds]: the spec has no [bounds] section")
    assert "(dynamics:bound)" in err and "(input:bound)" in err
    assert err.rstrip().endswith(f"got {spec!r}") and "got None" not in err


def test_per_agent_on_a_network_spec_says_why_and_what_to_do() -> None:
    spec = str(ROOT / "tests" / "specs" / "by_class" / "repulsion20_network.toml")
    code, out, err = cli("verify", spec, "--per-agent")
    assert code == 2 and out == "", err
    assert "--per-agent: not available for a [network] spec (20 agents)" in err
    assert "drop --per-agent" in err and "got ''" not in err
    assert err.rstrip().endswith(f"got {spec!r}")
