"""Readable results: one-line reprs, HTML summaries for Jupyter, pandas tables.

Every result and model object has a ``__repr__`` of one line of at most :data:`MAX_REPR`
characters (:func:`one_line`: the class name and its few defining facts; the full content is
in ``to_json()``), a ``_repr_html_`` summary table (:func:`html_summary`) and, where it has
rows (obligations, study rows), ``to_pandas()`` (:func:`to_dataframe`; pandas is the optional
extra ``symabs[pandas]``, imported only when asked for).

Examples
--------
>>> one_line("Certificate", ["theorem 5.5", "55 obligations"])
'Certificate(theorem 5.5, 55 obligations)'
>>> len(one_line("X", ["y" * 500]))
200
>>> print(html_summary("Design", [("theorem", "5.5"), ("dt", "3/14")]))
<table><caption>Design</caption><tr><th>theorem</th><td>5.5</td></tr><tr><th>dt</th><td>3/14</td></tr></table>
"""

from __future__ import annotations

import html
from collections.abc import Iterable, Sequence
from typing import Any

__all__ = [
    "MAX_REPR",
    "one_line",
    "html_summary",
    "to_dataframe",
    "agent_list",
    "count_str",
    "flatten",
    "facts_repr",
    "facts_html",
]

MAX_REPR = 200  #: characters of a repr (issue 26: one line, <= 200)
_MAX_AGENTS = 6  #: agent ids named in a repr before "..."


def one_line(name: str, parts: Iterable[str], limit: int = MAX_REPR) -> str:
    """``name(part, part, ...)`` on one line, cut to ``limit`` characters with ``...)``."""
    body = ", ".join(" ".join(str(p).split()) for p in parts)
    text = f"{name}({body})"
    return text if len(text) <= limit else text[: limit - 4] + "...)"


def agent_list(ids: Sequence[str], most: int = _MAX_AGENTS) -> str:
    """``1, 2, 3`` or ``1, 2, ..., 40`` (the first ``most`` ids and the count)."""
    ids = [str(i) for i in ids]
    if len(ids) <= most:
        return ", ".join(ids)
    return ", ".join(ids[:most]) + f", ... ({len(ids):,} agents)"


def count_str(n: int) -> str:
    """A count with thousands separators, or ``~1.2e+45`` beyond 10^15 (huge configuration
    counts are exact ints; no float overflow).

    Examples
    --------
    >>> count_str(27_900_000), count_str(10**60 + 7)
    ('27,900,000', '~1.0e+60')
    """
    n = int(n)
    if abs(n) < 10**15:
        return f"{n:,}"
    digits = len(str(abs(n))) - 1
    lead = int(str(abs(n))[:2]) / 10
    return f"~{'-' if n < 0 else ''}{lead:.1f}e+{digits}"


def flatten(d: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested dicts as one level of ``a.b`` keys; lists as their string (a table cell).

    Examples
    --------
    >>> flatten({"m": 1, "agents": {"1": {"r": ["3/7", "3/7"]}}})
    {'m': 1, 'agents.1.r': "['3/7', '3/7']"}
    """
    out: dict[str, Any] = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(flatten(v, f"{key}."))
        elif isinstance(v, list | tuple):
            out[key] = str(list(v))
        else:
            out[key] = v
    return out


def html_summary(title: str, rows: Iterable[tuple[str, Any]]) -> str:
    """A two-column HTML table (escaped), the ``_repr_html_`` of result objects."""
    cells = "".join(
        f"<tr><th>{html.escape(str(k))}</th><td>{html.escape(str(v))}</td></tr>" for k, v in rows
    )
    return f"<table><caption>{html.escape(title)}</caption>{cells}</table>"


def facts_repr(name: str, facts: Iterable[tuple[str, str]]) -> str:
    """The one-line repr of an object's ``_facts()``: (label, text) pairs, the texts shown."""
    return one_line(name, [text for _, text in facts])


def facts_html(title: str, facts: Iterable[tuple[str, str]]) -> str:
    """The HTML summary of an object's ``_facts()`` (label and text per row)."""
    return html_summary(title, facts)


def to_dataframe(records: list[dict[str, Any]], what: str) -> Any:
    """A :class:`pandas.DataFrame` of ``records`` (one row each).

    Raises
    ------
    ModuleNotFoundError
        When pandas is not installed, naming the extra that installs it.
    """
    try:
        import pandas as pd
    except ImportError:
        raise ModuleNotFoundError(
            f"{what}.to_pandas() needs pandas, an optional dependency: "
            "pip install 'symabs[pandas]' (or pip install pandas)",
            name="pandas",
        ) from None
    return pd.DataFrame.from_records(records)
