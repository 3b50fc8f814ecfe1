"""The CLI explains itself (issue 26 item 2): ``--version`` and a help text on every flag.

The test walks the whole argparse tree (every subcommand, every argument and positional) and
fails on one without help, so a flag added later without help fails here.
"""

from __future__ import annotations

import argparse
from importlib.metadata import version
from pathlib import Path

import pytest
from inprocess import cli

import symabs
from symabs.cli import output
from symabs.cli.main import build_parser


def _walk(parser: argparse.ArgumentParser, path: tuple[str, ...]):
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            helped = {c.dest for c in action._choices_actions if c.help}
            for name, subparser in action.choices.items():
                yield (*path, name), "(the subcommand)", name in helped
                yield from _walk(subparser, (*path, name))
        elif not isinstance(action, argparse._HelpAction):
            flag = "/".join(action.option_strings) or action.dest
            ok = bool(action.help) and action.help != argparse.SUPPRESS
            yield path, flag, ok


ARGUMENTS = list(_walk(build_parser(), ("symabs",)))


def test_the_tree_is_walked():
    commands = {p[1] for p, _, _ in ARGUMENTS if len(p) > 1}
    assert {"verify", "run", "plan", "table", "post", "study", "generate"} <= commands
    assert len(ARGUMENTS) > 60


@pytest.mark.parametrize(
    "path, flag, ok", ARGUMENTS, ids=[" ".join(p) + " " + f for p, f, _ in ARGUMENTS]
)
def test_every_flag_has_help(path, flag, ok):
    assert ok, f"{' '.join(path)} {flag} has no help text"


def test_the_walker_sees_a_flag_without_help():
    p = argparse.ArgumentParser()
    sub = p.add_subparsers()
    q = sub.add_parser("x", help="x")
    q.add_argument("--bare")
    assert (("x",), "(the subcommand)", True) in list(_walk(p, ()))
    assert (("x",), "--bare", False) in list(_walk(p, ()))


def test_version_is_the_installed_distributions():
    code, out, _ = cli("--version")
    assert code == 0
    assert out.strip() == f"symabs {version('symabs')}" == f"symabs {symabs.__version__}"


def test_help_exits_0_and_lists_version():
    code, out, _ = cli("--help")
    assert code == 0 and "--version" in out


# the 1-D tanh line of the reproducer, without its [scenario] (what `run` then chooses)
LINE = (Path(__file__).resolve().parent / "specs" / "plan_1d_crash.toml").read_text()
LINE = LINE.split("[scenario]")[0]


def test_study_table_fits_the_terminal_and_wide_does_not_cut(tmp_path, monkeypatch):
    spec = tmp_path / "line.toml"
    spec.write_text(LINE)
    monkeypatch.setattr(output, "terminal_width", lambda: 90)
    code, out, _ = cli("study", str(spec), "--m", "1,2", "--no-build", "--quiet")
    assert code == 0
    table = out.splitlines()[:4]  # header, rule, m = 1, m = 2
    assert table[0].startswith("m ") and all(len(line) <= 90 for line in table)
    _, wide, _ = cli("study", str(spec), "--m", "1,2", "--no-build", "--quiet", "--wide")
    assert max(len(line) for line in wide.splitlines()) > 90
    assert "..." not in wide.splitlines()[2]


@pytest.mark.slow  # issue 27 item 5: 4-5 s on the loaded 2-core machine
def test_run_without_a_scenario_says_what_it_chose(tmp_path):
    spec = tmp_path / "line.toml"
    spec.write_text(LINE)
    code, out, _ = cli("run", str(spec), "--out", str(tmp_path / "out"), "--no-compare", "--quiet")
    assert code == 0
    first = out.splitlines()[0]
    assert first.startswith("no [scenario] in the spec: run simulates")
    assert "initial 1 = [" in first and "horizon" in first
    report = (tmp_path / "out" / "report.json").read_text()
    assert "scenario_chosen_by_the_tool" in report


def test_nothing_is_cut_when_stdout_is_not_a_terminal(capsys):
    assert output.terminal_width() is None  # pytest captures stdout: not a terminal
    rows = [["x" * 300]]
    assert output.fit_table(rows, ["claim"]) == output.table(rows, ["claim"])
