"""Review 1, items 3-5: ``symabs table``'s outputs are checked before the build.

* ``--export FILE --format scs``: the SCOTS export is a directory
  (:func:`symabs.cli.output.check_out_dir`), so an existing file is refused up front.
* ``--format scs`` exports every neighbour configuration of the agent's m-neighbour set
  (Definition 3.15, individual:ts): agent 4 of Section 6 (sec:example) has 1936^2 inputs,
  about 571 GiB, refused from the counts (:func:`symabs.apps.scots.check_scots_size`).
* ``--dot`` says when ``--limit`` truncates it (a DOT comment and a terminal line), and
  ``--format`` / ``--limit`` without an output they serve are refused naming the flag.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from symabs.engine.transys import AgentAbstraction
from tests.inprocess import cli

SECTION6 = str(Path(__file__).resolve().parent.parent / "examples" / "paper_section6.toml")


@pytest.fixture
def no_build(monkeypatch: pytest.MonkeyPatch) -> None:
    def forbidden(*a: object, **k: object) -> None:
        raise AssertionError("the table was built before the request was refused")

    monkeypatch.setattr(AgentAbstraction, "table", forbidden)


def test_scs_export_onto_a_file_is_refused_first(tmp_path: Path, no_build: None) -> None:
    target = tmp_path / "y.json"
    target.write_text("keep")
    code, out, err = cli(
        "table", SECTION6, "--agent", "1", "--export", str(target), "--format", "scs"
    )
    assert code == 2 and "--export" in err and "not a directory" in err, err
    assert target.read_text() == "keep"


def test_scs_export_under_a_dangling_link_is_refused_first(tmp_path: Path, no_build: None) -> None:
    (tmp_path / "d").symlink_to(tmp_path / "nowhere")
    code, out, err = cli(
        "table", SECTION6, "--agent", "1", "--export", str(tmp_path / "d"), "--format", "scs"
    )
    assert code == 2 and "--export" in err and "symlink to nothing" in err, err


def test_scs_export_with_a_directory_where_a_file_goes(tmp_path: Path, no_build: None) -> None:
    (tmp_path / "D" / "tf.scs").mkdir(parents=True)
    code, out, err = cli(
        "table", SECTION6, "--agent", "1", "--export", str(tmp_path / "D"), "--format", "scs"
    )
    assert code == 2 and "tf.scs" in err, err


def test_agent4_scots_export_refused_before_the_build(tmp_path: Path, no_build: None) -> None:
    code, out, err = cli(
        "table", SECTION6, "--agent", "4", "--export", str(tmp_path / "D"), "--format", "scs"
    )
    assert code == 2, err
    assert "--export" in err and "3,748,096 neighbour configurations" in err
    gib = float(err.split("about ")[1].split(" GiB")[0])
    # an independent oracle: 1936 states x 1936^2 inputs x (24 + 8 x mean |Post|) bytes,
    # |Post| of this design at least 1 (well-posed: planning:condition)
    assert gib >= 1936**3 * 32 / 2**30 > 1
    assert not (tmp_path / "D").exists()


@pytest.mark.parametrize(
    "extra, flag",
    [
        (("--format", "scs"), "--format"),
        (("--format", "json"), "--format"),
        (("--limit", "10"), "--limit"),
        (("--limit", "10", "--export", "D", "--format", "scs"), "--limit"),
    ],
)
def test_flags_without_their_output_are_refused(extra: tuple, flag: str, no_build: None) -> None:
    code, out, err = cli("table", SECTION6, "--agent", "1", *extra)
    assert code == 2 and err.startswith(f"symabs table: error: {flag}:"), err


def _dot_edges_of_first(text: str) -> set[str]:
    return {line.split('"')[1] for line in text.splitlines() if "->" in line}


def test_truncated_dot_says_so(tmp_path: Path) -> None:
    dot = tmp_path / "d.dot"
    code, out, err = cli(
        "table", SECTION6, "--agent", "2", "--dot", str(dot), "--limit", "10", "--quiet"
    )
    assert code == 0, err
    text = dot.read_text()
    lines = text.splitlines()
    assert lines[0] == 'digraph "TS_2" {' and lines[-1] == "}"
    assert lines[1].strip() == (
        "// truncated: the first 10 of 1,936 configurations (raise --limit for more)"
    )
    assert "the first 10 of 1,936 configurations (truncated" in err
    assert len(_dot_edges_of_first(text)) == 10  # one source cell per configuration of agent 2


def test_complete_dot_has_no_truncation_note(tmp_path: Path) -> None:
    dot = tmp_path / "d.dot"
    code, out, err = cli("table", SECTION6, "--agent", "2", "--dot", str(dot), "--limit", "5000")
    assert code == 0, err
    assert "truncated" not in dot.read_text() and "truncated" not in err
    assert len(_dot_edges_of_first(dot.read_text())) == 1936


@pytest.mark.skipif(not Path("/proc/self").exists(), reason="needs /proc")
@pytest.mark.parametrize("flag", ["--dot", "--export"])
def test_output_file_where_none_can_be_made_is_refused_first(flag: str, no_build: None) -> None:
    """A file in /proc: os.access says yes to root, the probe says no (before the build)."""
    code, out, err = cli("table", SECTION6, "--agent", "1", flag, "/proc/symabs-x.json")
    assert code == 2 and err.startswith(f"symabs table: error: {flag}:"), err
    assert "cannot be created" in err or "not writable" in err
