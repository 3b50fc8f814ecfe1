"""docs/paper-map.md: the equation numbers beside the LaTeX labels are the paper's.

The numbering is derived here from the LaTeX source, independently of the page: ``amsart`` with
``\\numberwithin{equation}{section}``, so each numbered ``equation`` and each row of an
``align`` without ``\\nonumber``/``\\notag`` takes the next number of its section.  Every
``label (N.k)`` of the page must be what the source gives, and every equation label named in the
page's first column must carry its number.  The paper is read from ``$SYMABS_PAPER`` (default:
the shared copy of the LaTeX source); without it the test is skipped.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

import pytest

MAP = Path(__file__).resolve().parent.parent / "docs" / "paper-map.md"
PAPER = Path(os.environ.get("SYMABS_PAPER", "/work/shared/paper/000_6dd1fd7c97e1a781.txt"))
_ENVS = r"equation\*?|align\*?|alignat\*?|gather\*?|multline\*?"
_TOKEN = re.compile(rf"\\section\*?\{{|\\begin\{{({_ENVS})\}}")
_LABEL = re.compile(r"\\label\{([^}]*)\}")


def _rows(body: str) -> list[str]:
    """The rows of an align body: split at ``\\\\`` outside braces and inner environments."""
    rows, cur, depth, inner, i = [], [], 0, 0, 0
    while i < len(body):
        if body.startswith("\\begin{", i):
            inner += 1
        elif body.startswith("\\end{", i):
            inner -= 1
        c = body[i]
        depth += (c == "{") - (c == "}")
        if body.startswith("\\\\", i) and depth == 0 and inner == 0:
            rows.append("".join(cur))
            cur, i = [], i + 2
            continue
        cur.append(c)
        i += 1
    return [*rows, "".join(cur)]


def equation_numbers(tex: str) -> dict[str, list[str]]:
    """label -> the numbers it is defined at (usually one)."""
    tex = re.sub(r"(?<!\\)%.*", "", tex)
    body = tex[tex.index("\\begin{document}") :]
    out: dict[str, list[str]] = {}
    sec = eq = pos = 0
    while (m := _TOKEN.search(body, pos)) is not None:
        pos = m.end()
        if m.group(0).startswith("\\section"):
            if not m.group(0).startswith("\\section*"):
                sec, eq = sec + 1, 0
            continue
        env = m.group(1)
        end = body.index(f"\\end{{{env}}}", m.end())
        content, pos = body[m.end() : end], end
        if env.endswith("*"):
            continue
        rows = [content] if env in ("equation", "multline") else _rows(content)
        for r in rows:
            if "\\nonumber" in r or "\\notag" in r or (env != "equation" and not r.strip()):
                continue
            eq += 1
            for label in _LABEL.findall(r):
                out.setdefault(label, []).append(f"{sec}.{eq}")
    return out


@pytest.fixture(scope="module")
def numbers() -> dict[str, list[str]]:
    if not PAPER.exists():
        pytest.skip(f"the LaTeX source is not at {PAPER} (set SYMABS_PAPER)")
    return equation_numbers(PAPER.read_text(encoding="utf-8"))


def _first_cells() -> list[str]:
    return [
        line.split("|")[1]
        for line in MAP.read_text().splitlines()
        if line.startswith("| ") and not line.startswith("| label")
    ]


def test_known_numbers(numbers):
    """Fixed cases read off the paper: Theorem 5.1's (deltat:interval), (dmax:interval)."""
    assert numbers["general:feedback:law"] == ["3.1"]
    assert numbers["deltat:interval"] == ["5.1"] and numbers["dmax:interval"] == ["5.2"]
    assert numbers["planning:condition"] == ["5.3", "5.13"]  # defined twice in the source


def test_every_number_on_the_page_is_the_papers(numbers):
    given = re.compile(r"([A-Za-z][A-Za-z0-9]*(?::[A-Za-z0-9]+)*) \((\d+\.\d+)[;)]")
    found = [(lab, num) for cell in _first_cells() for lab, num in given.findall(cell)]
    assert len(found) >= 40
    wrong = [
        (lab, num, numbers.get(lab)) for lab, num in found if num != (numbers.get(lab) or [""])[0]
    ]
    assert not wrong, wrong


def test_every_equation_label_named_has_its_number(numbers):
    word = re.compile(r"(?<![\w`(/:])([A-Za-z][A-Za-z0-9]*(?::[A-Za-z0-9]+)*)(?![\w:])( \(\d)?")
    bare = [
        m.group(1)
        for cell in _first_cells()
        for m in word.finditer(cell)
        if m.group(1) in numbers and not m.group(2)
    ]
    assert not bare, f"equation labels without their number: {bare}"


def test_the_numbering_sees_nonumber_rows():
    tex = (
        "\\begin{document}\\section{A}\\begin{align} a \\label{x} \\\\ b \\nonumber \\\\ "
        "c \\label{y} \\end{align}\\begin{equation*} d \\end{equation*}"
        "\\begin{equation} e \\label{z} \\end{equation}"
    )
    assert equation_numbers(tex) == {"x": ["1.1"], "y": ["1.2"], "z": ["1.3"]}
