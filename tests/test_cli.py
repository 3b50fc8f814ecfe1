"""The CLI: formulas, verify exit codes and --plot, prove.  Commands whose result is tested run
in process (``run_main``: the same exit code and output as the console script, without an
interpreter start each); the console entry's own exit paths run in a fresh process
(``run_cli``)."""

from __future__ import annotations

import json

import pytest
from support import run_cli, run_main

from symabs.certify.obligations import Obligation
from symabs.certify.verify import Certificate


def test_formulas_m6_reproduces_appendix():
    r = run_main("formulas", "--m", "6", "--json")
    assert r.returncode == 0
    d = json.loads(r.stdout)
    assert d["ok"] and [f["agrees_with_appendix"] for f in d["formulas"]] == [True] * 6
    assert run_main("formulas", "--m", "3", "--latex").stdout.count("H_{") == 3


def test_verify_plot(tmp_path):
    p = tmp_path / "c.png"
    r = run_main("verify", "examples/paper_section6.toml", "--plot", str(p), "--time-budget", "0")
    assert r.returncode == 0 and p.read_bytes()[:4] == b"\x89PNG"  # artists: test_figures.py


def test_verify_refuted_exit_1():
    r = run_main("verify", "examples/errata/section6_corollary_paper.toml")
    assert r.returncode == 1 and "counterexample" in r.stdout


def test_exit_code_mapping(section6_design):
    c = Certificate(
        section6_design,
        [Obligation(id="a", label="l", claim="c", verdict="proved", method="exact")],
    )
    assert c.exit_code == 0
    c.obligations.append(
        Obligation(id="b", label="l", claim="c", verdict="unknown", method="interval")
    )
    assert c.exit_code == 3 and not c.ok
    c.obligations.append(
        Obligation(id="c", label="l", claim="c", verdict="refuted", method="exact")
    )
    assert c.exit_code == 1
    c2 = Certificate(
        section6_design,
        [Obligation(id="f", label="l", claim="c", verdict="passed", method="simulation")],
    )
    assert c2.exit_code == 0 and c2.ok


def test_bad_arguments_exit_2():
    assert (
        run_main(
            "neighbors", "examples/paper_example22.toml", "--agent", "99", "--m", "2"
        ).returncode
        == 2
    )
    assert run_main("verify", "does/not/exist.toml").returncode == 2
    assert run_main("formulas", "--m", "0").returncode == 2


@pytest.mark.slow
def test_prove_json():
    r = run_main("prove", "--json")  # in process: the claims the proof modules' tests read
    assert r.returncode == 0, r.stdout[-2000:]
    d = json.loads(r.stdout)
    labels = {c["label"] for c in d["claims"]}
    for lab in (
        "lemma:mneighbor:contains:mmin1",
        "lemma:zero:deviation",
        "reftraj:deviation:all",
        "lemma:mhatneighbors:empty",
        "neighbor:rt:deviation",
        "discrete:transitions:result",
        "deltat:interval",
        "deltat:interval2",
        "corollary:planning",
        "corollary:planning2",
        "functions:Hkappa",
        "tildexi:difference:ineq",
    ):
        assert lab in labels
    assert all(c["as_expected"] for c in d["claims"])


def test_numeric_flags_exit_2():
    s = "examples/paper_section6.toml"
    for args, flag in (
        (("verify", s, "--width", "0"), "--width"),
        (("verify", s, "--samples", "0"), "--samples"),
        (("verify", s, "--steps", "-3"), "--steps"),
        (("table", s, "--agent", "1", "--limit", "-1"), "--limit"),
    ):
        r = run_main(*args)
        assert r.returncode == 2 and flag in r.stderr, (args, r.stderr)


def test_run_refuses_bad_out_and_exogenous_leaving(tmp_path):
    f = tmp_path / "file"
    f.write_text("x")
    r = run_main("run", "examples/paper_section6.toml", "--out", str(f))
    assert r.returncode == 2 and "--out" in r.stderr
    spec = tmp_path / "exo.toml"
    spec.write_text(
        open("examples/paper_section6.toml").read().replace("2 = [-1, -4]", "2 = [-1, -9]")
    )
    out = tmp_path / "out"
    r = run_main("run", str(spec), "--out", str(out), "--no-compare")
    assert r.returncode == 2 and "scenario.exogenous.2" in r.stderr and not out.exists()


def test_progress_is_one_bar_on_a_terminal_and_plain_lines_in_a_log() -> None:
    import io

    from symabs.cli.output import Progress

    class Terminal(io.StringIO):
        def isatty(self) -> bool:
            return True

    tty, log = Terminal(), io.StringIO()
    for stream in (tty, log):
        p = Progress("table of agent 1", stream=stream)
        for f in (0.1, 0.3, 0.6, 1.0):
            p(f)
    assert tty.getvalue().count("\n") == 1 and "\r" in tty.getvalue()  # one updating bar
    assert "100%" in tty.getvalue()
    assert log.getvalue().splitlines() == [
        "[symabs] table of agent 1: 25%",
        "[symabs] table of agent 1: 50%",
        "[symabs] table of agent 1: 100%",
    ]
    quiet = io.StringIO()
    Progress("x", quiet=True, stream=quiet)(1.0)
    assert quiet.getvalue() == ""


def test_progress_on_a_terminal_of_no_size_is_plain_lines(monkeypatch) -> None:
    """A terminal that reports 0 columns or 0 rows (``script`` without ``stty``) shows no
    tqdm bar at all, so it gets the plain lines of a log."""
    import io
    import os

    from symabs.cli.output import Progress

    class Terminal(io.StringIO):
        def isatty(self) -> bool:
            return True

        def fileno(self) -> int:
            return 2

    for cols, rows, bar in ((0, 0, False), (80, 0, False), (0, 24, False), (80, 24, True)):
        size = os.terminal_size((cols, rows))
        monkeypatch.setattr(os, "get_terminal_size", lambda fd, size=size: size)
        out = Terminal()
        p = Progress("table of agent 1", stream=out)
        for f in (0.3, 1.0):
            p(f)
        text = out.getvalue()
        assert ("\r" in text) is bar, (cols, rows, text)
        if not bar:
            assert text.splitlines() == [
                "[symabs] table of agent 1: 25%",
                "[symabs] table of agent 1: 100%",
            ]


def test_console_entry_exit_codes_and_complete_output():
    """The console script (:func:`symabs.cli.main.entry`, skipping the interpreter's teardown)
    keeps main's exit codes and flushes its whole output first."""
    ok = run_cli("formulas", "--m", "4", "--json")
    assert ok.returncode == 0 and json.loads(ok.stdout)["ok"]
    bad = run_cli("verify", "no/such/spec.toml")
    assert bad.returncode == 2 and bad.stdout == "" and "spec" in bad.stderr
    assert run_cli("verify", "examples/errata/section6_corollary_paper.toml").returncode == 1


def test_console_entry_with_stdout_closed():
    """A closed stdout (``symabs ... >&-``) is not a crash of the exit path."""
    import subprocess
    import sys

    from support import ROOT

    r = subprocess.run(
        [sys.executable, "-m", "symabs.cli.main", "formulas", "--m", "2"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        cwd=ROOT,
        text=True,
    )
    assert r.returncode == 0 and "Traceback" not in r.stderr
    r = subprocess.run(
        [
            sys.executable,
            "-c",
            "import sys, os; os.close(1); sys.stdout = None; "
            "from symabs.cli.main import entry; entry(['formulas', '--m', '2'])",
        ],
        stderr=subprocess.PIPE,
        cwd=ROOT,
        text=True,
    )
    assert r.returncode in (0, 141) and "AttributeError" not in r.stderr


def test_console_entry_closed_pipe_is_sigpipe_status():
    """``symabs ... | head``: a reader that leaves early ends the command with 141 (as
    SIGPIPE would), without a traceback."""
    import subprocess
    import sys

    from support import ROOT

    p = subprocess.Popen(
        [sys.executable, "-m", "symabs.cli.main", "formulas", "--m", "12", "--latex"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        cwd=ROOT,
    )
    p.stdout.close()  # the reader is gone before the first line
    err = p.stderr.read().decode()
    assert p.wait() == 141 and "Traceback" not in err


def test_table_answers_post_of_chosen_configurations_from_the_table():
    """``table --cells`` answers Post of configurations from the table just built, the same
    cells as ``post`` (which integrates on the fly when no table is built)."""
    from inprocess import cli

    cfgs = (["3,4", "5,6"], ["40,2", "10,30"])
    args = [a for c in cfgs for a in ("--cells", *c)]
    code, out, _ = cli(
        "table", "examples/paper_section6.toml", "--agent", "1", "--json", "--quiet", *args
    )
    assert code == 0
    posts = json.loads(out)["post"]
    assert len(posts) == 2
    for c, p in zip(cfgs, posts, strict=True):
        code, one, _ = cli(
            "post", "examples/paper_section6.toml", "--agent", "1", "--json", "--cells", *c
        )
        assert code == 0 and json.loads(one)["successors"] == p["successors"]
        assert p["successors"]  # the true endpoint's cell is among them (soundness)
