"""docs/tutorial.md runs (issue 26 item 6): every code block, in order, in a fresh directory.

Blocks: ```toml whose first line is ``# file: NAME`` are written to NAME; ```python blocks are
executed (one namespace per block); every ``$ symabs ...`` line of a ```console block runs the
CLI in-process and must exit with the code its ``# exit N`` comment gives (default 0), and each
``--out DIR`` must then hold files, among them every figure the page names for it.
"""

from __future__ import annotations

import re
import shlex
from pathlib import Path

import pytest
from inprocess import cli

TUTORIAL = Path(__file__).resolve().parent.parent / "docs" / "tutorial.md"
_BLOCK = re.compile(r"^```(\w+)\n(.*?)^```", re.S | re.M)


def blocks(text: str) -> list[tuple[str, str]]:
    """(language, body) of every fenced code block, in order."""
    return [(m.group(1), m.group(2)) for m in _BLOCK.finditer(text)]


def test_the_tutorial_has_what_the_issue_asks():
    text = TUTORIAL.read_text()
    langs = [lang for lang, _ in blocks(text)]
    assert langs.count("toml") >= 1 and langs.count("python") >= 2
    commands = [line for lang, b in blocks(text) if lang == "console" for line in b.splitlines()]
    for verb in ("verify", "run", "plan", "synthesize", "simulate", "neighbors", "formulas"):
        assert any(c.startswith(f"$ symabs {verb} ") for c in commands), verb
    assert "dimension = 1" in text and "[-5, 5], [-2, 2]" in text  # 1-D and 2-D
    assert "tanh" in text


@pytest.mark.slow
def test_every_command_of_the_tutorial_runs(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    text = TUTORIAL.read_text()
    for lang, body in blocks(text):
        if lang == "toml" and body.startswith("# file: "):
            name, _, rest = body.partition("\n")
            Path(name.removeprefix("# file: ").strip()).write_text(rest)
        elif lang == "python":
            exec(compile(body, str(TUTORIAL), "exec"), {"__name__": "tutorial"})
        elif lang == "console":
            for line in body.splitlines():
                if line.startswith("$ "):
                    _run(line[2:])
    for figure in re.findall(r"`((?:out|plan|syn)[12]d/[\w.]+\.(?:png|gif|json|npz))`", text):
        assert Path(figure).is_file(), f"the tutorial names {figure}, which was not written"
    assert Path("region.png").is_file()


def _run(command: str) -> None:
    words, _, comment = command.partition("#")
    argv = shlex.split(words)
    assert argv[0] == "symabs", command
    want = int(comment.split("exit", 1)[1]) if "exit" in comment else 0
    code, out, err = cli(*argv[1:])
    assert code == want, f"{command}: exit {code}\n{out[-2000:]}\n{err[-2000:]}"
    if "--out" in argv:
        out_dir = Path(argv[argv.index("--out") + 1])
        assert out_dir.is_dir() and any(out_dir.iterdir()), f"{command} wrote nothing"
