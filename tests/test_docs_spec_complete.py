"""docs/spec.md lists every field the parser accepts, with its default (issue 26 item 6).

The accepted fields are the validation's own tables (``symabs.spec.model.FIELDS``,
``network.NETWORK_FIELDS``, ``tasks.TASK_KEYS`` and ``tasks.AGENT_TASK_KEYS``); an independent
check by behaviour confirms that these are what the parser accepts (each listed field is not
refused as unknown, any other name is).  The page's tables must list exactly these fields, each
in a row with a non-empty "default" cell.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from symabs.core.errors import SpecError
from symabs.spec.model import FIELDS, SECTIONS, Spec
from symabs.spec.network import NETWORK_FIELDS
from symabs.spec.tasks import AGENT_TASK_KEYS, TASK_KEYS

PAGE = Path(__file__).resolve().parent.parent / "docs" / "spec.md"


def accepted() -> set[str]:
    out = {f"{sec}.{f}" for sec, fields in FIELDS.items() for f in fields}
    out |= {f"network.{f}" for f in NETWORK_FIELDS}
    out |= {f"tasks.{f}" for f in TASK_KEYS} | {f"tasks.ID.{f}" for f in AGENT_TASK_KEYS}
    return out | {"parameters.NAME"}


def documented(text: str | None = None) -> dict[str, str]:
    """field -> its default cell, from every Markdown table with a "default" column."""
    rows: dict[str, str] = {}
    header: list[str] = []
    for line in (PAGE.read_text() if text is None else text).splitlines():
        if not line.startswith("|"):
            header = []
            continue
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if not header:
            header = cells
            continue
        if set(line) <= set("|-: ") or "default" not in header:
            continue
        m = re.fullmatch(r"`([A-Za-z_][A-Za-z0-9_]*(?:\.[A-Za-z_][A-Za-z0-9_]*)+)`", cells[0])
        if m:
            rows[m.group(1)] = cells[header.index("default")]
    return rows


def test_every_accepted_field_is_documented_with_a_default():
    doc = documented()
    missing = sorted(accepted() - set(doc))
    assert not missing, f"docs/spec.md does not list {missing}"
    assert all(doc[f] for f in accepted()), [f for f in accepted() if not doc[f]]


def test_a_missing_row_is_seen():
    text = PAGE.read_text()
    row = next(line for line in text.splitlines() if line.startswith("| `design.zeta` |"))
    assert "design.zeta" not in documented(text.replace(row + "\n", ""))
    assert "design.zeta" in documented(text)


def test_the_page_lists_no_field_the_parser_refuses():
    stale = sorted(set(documented()) - accepted())
    assert not stale, f"docs/spec.md lists fields the parser refuses: {stale}"


def test_every_section_is_described():
    text = PAGE.read_text()
    assert all(f"[{s}]" in text for s in SECTIONS)


BASE = {
    "system": {"dimension": 1, "workspace": [[-2, 2]]},
    "agents": {"1": {"neighbors": ["2"], "dynamics": "x2 - x1"}, "2": {"dynamics": "0"}},
    "bounds": {"vmax": "1/2"},
    "design": {"m": 1, "lambda_low": "1/5", "lambda_high": "9/10"},
    "scenario": {"initial": {"1": [0], "2": [1]}},
    "tasks": {"1": {"goal": {"box": [[-1, 1]]}}},
}


def _with(path: str, value):
    """BASE with ``value`` at the dotted ``path`` (ID is agent 1)."""
    import copy

    d = copy.deepcopy(BASE)
    keys = [k if k != "ID" else "1" for k in path.split(".")]
    node = d
    if keys[0] == "network":
        d.pop("agents")
        d.pop("scenario")
        d.pop("tasks")
        d["network"] = {"agents": 2, "neighbors": "none.npz", "dynamics": "0 * x_i"}
        node = d["network"]
        node[keys[1]] = value
        return d
    for k in keys[:-1]:
        node = node.setdefault(k, {})
    node[keys[-1]] = value
    return d


def _unknown(exc: SpecError) -> bool:
    return "unknown field" in exc.problem or "unknown agent id" in exc.problem


_VALUES = {"zeta": "optimal", "dimension": 1, "colors": {"1": "red"}, "plan_agent": "1"}


@pytest.mark.parametrize("field", sorted(accepted() - {"parameters.NAME"}))
def test_the_parser_accepts_each_listed_field(field):
    value = _VALUES.get(field.rsplit(".", 1)[1], [])
    try:
        Spec.from_dict(_with(field, value))
    except SpecError as exc:
        assert not _unknown(exc), f"{field} refused as unknown: {exc}"


_SECTION_OF = ["system", "agents.ID", "bounds", "design", "scenario", "network", "tasks.ID"]


@settings(max_examples=60, deadline=None)
@given(
    section=st.sampled_from(_SECTION_OF), name=st.from_regex(r"[a-z][a-z_]{0,10}", fullmatch=True)
)
def test_the_parser_refuses_any_other_name(section, name):
    if f"{section}.{name}" in accepted():
        return
    with pytest.raises(SpecError) as exc:
        Spec.from_dict(_with(f"{section}.{name}", 1))
    assert _unknown(exc.value), exc.value
