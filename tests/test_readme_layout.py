"""The README's layout map names exactly the packages of the tree (issue 23: the layout table is
generated from the folders or replaced by a short map that a test keeps true)."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _map_entries() -> list[str]:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    section = text.split("## Layout", 1)[1].split("\n## ", 1)[0]
    return re.findall(r"^\| `(symabs/[^`]*)` \|", section, flags=re.MULTILINE)


def _tree_entries() -> set[str]:
    pkg = ROOT / "symabs"
    found: set[str] = set()
    for init in pkg.glob("*/__init__.py"):
        found.add(f"symabs/{init.parent.name}/")
    return found


def test_readme_map_names_every_package() -> None:
    entries = _map_entries()
    assert entries, "README.md has no '## Layout' map"
    assert len(entries) == len(set(entries)), entries
    assert set(entries) == _tree_entries()


def test_map_checker_sees_a_missing_package() -> None:
    """The checker is not vacuous: a map without `symabs/core/` differs from the tree."""
    entries = [e for e in _map_entries() if e != "symabs/core/"]
    assert set(entries) != _tree_entries()
