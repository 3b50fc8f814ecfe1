"""docs/tutorial.md runs (issue 26 item 6): every code block, in order, in a fresh directory.

Blocks: ```toml whose first line is ``# file: NAME`` are written to NAME; ```python blocks are
executed (one namespace per block); every ``$ symabs ...`` line of a ```console block runs the
CLI in-process and must exit with the code its ``# exit N`` comment gives (default 0), and each
``--out DIR`` must then hold files.  A command the code is known to break is listed in
:data:`KNOWN_BROKEN` with the issue that fixes it: the test then expects the failure (and
fails, asking for the entry's removal, once the command works).
"""

from __future__ import annotations

import re
import shlex
from pathlib import Path

import pytest
from inprocess import cli

TUTORIAL = Path(__file__).resolve().parent.parent / "docs" / "tutorial.md"
_BLOCK = re.compile(r"^```(\w+)\n(.*?)^```", re.S | re.M)

#: command -> why it fails today (the test xfails while it does, fails when it works)
KNOWN_BROKEN = {
    "symabs plan line1d.toml --out plan1d": (
        "issue 26 item 4 (figures engineer): plan_animation indexes a second axis on n = 1"
    ),
}


def blocks(text: str) -> list[tuple[str, str]]:
    """(language, body) of every fenced code block, in order."""
    return [(m.group(1), m.group(2)) for m in _BLOCK.finditer(text)]


def test_the_tutorial_has_what_the_issue_asks():
    text = TUTORIAL.read_text()
    langs = [lang for lang, _ in blocks(text)]
    assert langs.count("toml") >= 1 and langs.count("python") >= 2
    commands = [line for lang, b in blocks(text) if lang == "console" for line in b.splitlines()]
    for verb in ("verify", "run", "plan", "neighbors", "formulas"):
        assert any(c.startswith(f"$ symabs {verb} ") for c in commands), verb
    assert "dimension = 1" in text and "[-5, 5], [-2, 2]" in text  # 1-D and 2-D
    assert "tanh" in text


@pytest.mark.slow
def test_every_command_of_the_tutorial_runs(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    broken: list[str] = []
    for lang, body in blocks(TUTORIAL.read_text()):
        if lang == "toml" and body.startswith("# file: "):
            name, _, rest = body.partition("\n")
            Path(name.removeprefix("# file: ").strip()).write_text(rest)
        elif lang == "python":
            exec(compile(body, str(TUTORIAL), "exec"), {"__name__": "tutorial"})
        elif lang == "console":
            for line in body.splitlines():
                if line.startswith("$ "):
                    broken += _run(line[2:])
    if broken:
        pytest.xfail("; ".join(broken))


def _run(command: str) -> list[str]:
    words, _, comment = command.partition("#")
    argv = shlex.split(words)
    assert argv[0] == "symabs", command
    want = int(comment.split("exit", 1)[1]) if "exit" in comment else 0
    key = " ".join(argv)
    try:
        code, out, err = cli(*argv[1:])
    except Exception as exc:  # an internal error escapes main(); only a known one is expected
        if key not in KNOWN_BROKEN:
            raise
        return [f"{key}: {KNOWN_BROKEN[key]} ({type(exc).__name__})"]
    if key in KNOWN_BROKEN:
        assert code != want, f"{key} works now: remove it from KNOWN_BROKEN"
        return [f"{key}: {KNOWN_BROKEN[key]}"]
    assert code == want, f"{command}: exit {code}\n{out[-2000:]}\n{err[-2000:]}"
    if "--out" in argv:
        out_dir = Path(argv[argv.index("--out") + 1])
        assert out_dir.is_dir() and any(out_dir.iterdir()), f"{command} wrote nothing"
    return []
