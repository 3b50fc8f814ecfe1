"""docs/errata.md: every entry quotes the source verbatim and shows a command.

Standards (issue 8): where the text and the mathematics disagree, the mathematics wins and
docs/errata.md records it, quoting the source lines it contradicts and the command that shows
it; no entry may claim that the source says (or omits) something without quoting it.

* every ```` ```latex ```` block's non-empty lines occur in the LaTeX source of the paper
  (whitespace-normalised: runs of blanks collapsed), each within one line of the source;
* every entry (``## `` heading) has at least one quote and one command block (a fenced block
  that is not ``latex`` and starts with ``$ ``), except a final section whose heading starts
  with "Note";
* entries are numbered 1, 2, ... and every ``errata.md #N`` / ``errata.md §N`` / ``errata §N``
  reference in the repository names an existing entry;
* entry 5's claim (the printed branches of (ARight) agree with ``TheoremBounds.A_right``) is
  checked by hand.

The paper is read from ``$SYMABS_PAPER`` (default: the shared copy of the LaTeX source).
"""

from __future__ import annotations

import os
import re
from fractions import Fraction as F
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
ERRATA = ROOT / "docs" / "errata.md"
PAPER = Path(os.environ.get("SYMABS_PAPER", "/work/shared/paper/000_6dd1fd7c97e1a781.txt"))
FENCE = re.compile(r"^(\s*)```(\S*)\s*$")
REF = re.compile(r"errata(?:\.md)?\s*(?:#|§)\s*(\d+)")


def _norm(s: str) -> str:
    return re.sub(r"\s+", " ", s).strip()


def _blocks(text: str) -> list[tuple[str, list[str]]]:
    """The fenced blocks of a markdown text as (info string, lines), indented fences too."""
    out, cur, info = [], None, ""
    for line in text.splitlines():
        m = FENCE.match(line)
        if m and cur is None:
            cur, info = [], m.group(2)
        elif m and cur is not None:
            out.append((info, cur))
            cur = None
        elif cur is not None:
            cur.append(line)
    assert cur is None, "unterminated code fence in docs/errata.md"
    return out


def _sections(text: str) -> list[tuple[str, str]]:
    """(heading, body) of every ``## `` section (fences respected)."""
    parts, head, body, inside = [], None, [], False
    for line in text.splitlines():
        if FENCE.match(line):
            inside = not inside
        if not inside and line.startswith("## "):
            if head is not None:
                parts.append((head, "\n".join(body)))
            head, body = line[3:].strip(), []
        elif head is not None:
            body.append(line)
    if head is not None:
        parts.append((head, "\n".join(body)))
    return parts


@pytest.fixture(scope="module")
def paper_lines() -> list[str]:
    if not PAPER.exists():
        pytest.skip(f"the LaTeX source is not at {PAPER} (set SYMABS_PAPER)")
    return [_norm(x) for x in PAPER.read_text(encoding="utf-8").splitlines() if x.strip()]


def test_every_quoted_line_is_in_the_source(paper_lines):
    quotes = [q for info, b in _blocks(ERRATA.read_text()) if info == "latex" for q in b]
    assert quotes
    missing = []
    for q in quotes:
        n = _norm(q)
        if n and not any(n in line for line in paper_lines):
            missing.append(q)
        assert not n or len(n) >= 10, f"a quote too short to identify its line: {q!r}"
    assert not missing, "quoted but not in the paper:\n" + "\n".join(missing)


def test_every_entry_quotes_and_shows_a_command():
    secs = _sections(ERRATA.read_text())
    assert len(secs) >= 12
    for k, (head, body) in enumerate(secs):
        if head.startswith("Note"):
            assert k == len(secs) - 1, "only a final section may be a note"
            continue
        blocks = _blocks(body)
        assert any(i == "latex" and any(x.strip() for x in b) for i, b in blocks), head
        cmds = [b for i, b in blocks if i != "latex"]
        assert any(b and b[0].strip().startswith("$ ") for b in cmds), f"no command: {head}"


def test_entries_are_numbered_and_references_resolve():
    heads = [h for h, _ in _sections(ERRATA.read_text()) if not h.startswith("Note")]
    nums = [int(re.match(r"(\d+)\. ", h).group(1)) for h in heads]
    assert nums == list(range(1, len(nums) + 1))
    bad = []
    for path in [
        ROOT / "README.md",
        *ROOT.glob("docs/*.md"),
        *ROOT.glob("symabs/*.py"),
        *ROOT.glob("proofs/*.py"),
        *ROOT.glob("examples/**/*.toml"),
    ]:
        for m in REF.finditer(path.read_text(encoding="utf-8")):
            if not 1 <= int(m.group(1)) <= len(nums):
                bad.append(f"{path.relative_to(ROOT)}: {m.group(0)}")
    assert not bad, bad


def test_aright_branches_agree():
    """Entry 5 by hand: Section 6 with m = 1 (Theorem 5.1): dt = 1/11, d_max = 3/11, c = cbar^0
    = 1, cM = 10; the first branch is 3 - 3/2 - 2/11 - 9/22 = 10/11, the second 10/11 - 10/11."""
    import dataclasses as dc

    from symabs.spec.parse import load_spec
    from symabs.theory.design import design

    s = load_spec(ROOT / "examples" / "paper_section6.toml")
    D = design(dc.replace(s, design=dc.replace(s.design, m=1, dt=F(1, 11), dmax=F(3, 11))))
    assert D.theorem == "5.1"
    lam, lamh, v, dt, d = F(2, 5), F(9, 10), F(5), F(1, 11), F(3, 11)
    first = (1 - lam) * v - d / (2 * dt) - lam * v * dt - lamh * v * dt  # L1 = L2 = N_max = 1
    second = first - 10 * dt
    assert (first, second) == (F(10, 11), F(0))
    # the printed case condition: N_i^2 and every N_l^2 (l in N_i) empty -- agents 1, 2, 3
    want = {"1": first, "2": first, "3": first, "4": second}
    for i, a in D.agents.items():
        assert a.zero_deviation == (i != "4")
        assert a.A_right == want[i], i


def test_corrected_entries_do_not_claim_missing_bodies():
    text = ERRATA.read_text()
    for head, _body in _sections(text):
        if head.startswith(("5.", "7.")):
            assert not any(bad in head for bad in ("is missing", "has no body", "is empty")), head
    assert "## 5. Corollary 5.3, (ARight): printed" in text
