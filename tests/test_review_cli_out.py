"""Review 1, item 1: an output directory that cannot be made is refused before any work.

``--out`` naming a symlink to nothing (or lying under one), or a place where no directory
can be created (``/proc/x``, even for root), exits 2 naming ``--out`` before the spec is
read; the one check is :func:`symabs.cli.output.check_out_dir`, used by ``run``, ``plan``,
``synthesize`` and ``table --export D --format scs``.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from symabs.cli.output import check_out_dir
from symabs.core.errors import BadArgument
from tests.inprocess import cli

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
COMMANDS = {
    "run": ["run", str(EXAMPLES / "line1d.toml")],
    "plan": ["plan", str(EXAMPLES / "section6_plan.toml")],
    "synthesize": ["synthesize", str(EXAMPLES / "synthesis_1d_safe.toml")],
}


@pytest.fixture
def no_work(monkeypatch: pytest.MonkeyPatch) -> None:
    """Reading a spec fails the test: the refusal must come first."""
    import symabs.apps.planner as planner
    import symabs.spec.parse as parse

    def forbidden(*a: object, **k: object) -> None:
        raise AssertionError("the spec was read before --out was checked")

    monkeypatch.setattr(parse, "load_spec", forbidden)
    monkeypatch.setattr(planner, "load_plan_spec", forbidden)


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_dangling_symlink_refused_before_work(tmp_path: Path, command: str, no_work: None) -> None:
    link = tmp_path / "d"
    os.symlink(tmp_path / "nowhere", link)
    code, out, err = cli(*COMMANDS[command], "--out", str(link))
    assert code == 2, err
    assert "--out" in err and "symlink to nothing" in err
    assert os.path.islink(link) and not (tmp_path / "nowhere").exists()


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_under_dangling_symlink_refused(tmp_path: Path, command: str, no_work: None) -> None:
    os.symlink(tmp_path / "nowhere", tmp_path / "d")
    code, out, err = cli(*COMMANDS[command], "--out", str(tmp_path / "d" / "sub"))
    assert code == 2 and "--out" in err and "symlink to nothing" in err, err


@pytest.mark.skipif(not Path("/proc/self").exists(), reason="needs /proc")
@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_proc_refused_before_work(command: str, no_work: None) -> None:
    code, out, err = cli(*COMMANDS[command], "--out", "/proc/symabs-no-such-dir")
    assert code == 2 and "--out" in err, err
    assert "cannot be created" in err or "not writable" in err
    assert not os.path.lexists("/proc/symabs-no-such-dir")


def test_symlink_to_a_directory_is_accepted(tmp_path: Path) -> None:
    (tmp_path / "real").mkdir()
    os.symlink(tmp_path / "real", tmp_path / "link")
    assert check_out_dir(str(tmp_path / "link")) == tmp_path / "link"
    assert sorted(os.listdir(tmp_path / "real")) == []  # the probe is removed


def test_probe_leaves_nothing(tmp_path: Path) -> None:
    check_out_dir(str(tmp_path / "a" / "b"))
    check_out_dir(str(tmp_path))
    assert os.listdir(tmp_path) == []


def test_flag_is_named(tmp_path: Path) -> None:
    (tmp_path / "f").write_text("x")
    with pytest.raises(BadArgument, match="--export: exists and is not a directory"):
        check_out_dir(str(tmp_path / "f"), "--export")
    with pytest.raises(BadArgument, match="is not a directory"):
        check_out_dir(str(tmp_path / "f" / "sub"))


def test_file_where_a_listed_output_goes(tmp_path: Path) -> None:
    (tmp_path / "report.json").mkdir()
    with pytest.raises(BadArgument, match="report.json"):
        check_out_dir(str(tmp_path), files=("report.json",))


def _snapshot(root: Path) -> list[str]:
    return sorted(str(p.relative_to(root)) for p in root.rglob("*"))


@settings(max_examples=60, deadline=None)
@given(
    st.lists(st.sampled_from(["dir", "linkdir"]), max_size=3),
    st.sampled_from(["dir", "linkdir", "file", "dangling", "none"]),
    st.integers(min_value=0, max_value=2),
)
def test_accepted_iff_mkdir_succeeds(prefix: list[str], last: str, missing: int) -> None:
    """Property: check_out_dir accepts a path exactly when ``mkdir -p`` of it succeeds
    (the oracle: the real mkdir, run after the check), and its probe leaves nothing."""
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        (root / "targets").mkdir()
        path = root / "work"
        path.mkdir()
        for k, kind in enumerate([*prefix, last]):
            path = path / f"c{k}"
            if kind == "dir":
                path.mkdir()
            elif kind == "linkdir":
                (root / "targets" / f"t{k}").mkdir()
                path.symlink_to(root / "targets" / f"t{k}")
            elif kind == "file":
                path.write_text("x")
            elif kind == "dangling":
                path.symlink_to(root / "targets" / "nowhere")
        for k in range(missing):
            path = path / f"m{k}"
        before = _snapshot(root)
        try:
            check_out_dir(str(path))
            accepted = True
        except BadArgument:
            accepted = False
        assert _snapshot(root) == before  # nothing left behind
        try:
            path.mkdir(parents=True, exist_ok=True)
            made = True
        except OSError:
            made = False
        assert accepted == made
