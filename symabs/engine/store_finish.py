"""The client's side of a store build (:mod:`symabs.engine.store`) once the tasks report:
each batch's results checked and signed as they arrive (:func:`take_batch`), then the
refusals the tasks found, the completeness check and the signed attributes (Definitions
3.4 and 3.16: TS_i's counts, the stored rows' checksums and their tags; issue 24).

A batch's chunk tags (HMAC-SHA256, :func:`symabs.engine.store_files.chunk_tag`) are
computed when its results arrive, not all after the last batch: on a cluster the client
signs while the workers still build the later batches, so what is left after the last one
(:func:`finish_attrs`) is the attributes' assembly, digest and write (a 1,000-table ring:
2,000 tags, about 0.025 s that were the serial tail's; in process the same work is done,
in the same amount, batch by batch).  The tags are those :func:`store_files._sign_into`
computes for a table without them, so the store is the same.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import Any

from ..core.errors import SpecError
from ..spec.model import Spec
from .store_files import FORMAT, _arrays, _sign_into, chunk_tag, spec_digest, table_key

__all__ = ["take_batch", "task_refusals", "finish_attrs", "check_files", "check_counts"]


def take_batch(
    results: list[dict[str, Any]],
    tables: dict[str, dict[str, Any]],
    spec_sha256: str,
    key: bytes,
    tmp: str,
    path: str,
) -> None:
    """One batch's ``results`` as they arrive: their chunk files checked
    (:func:`check_files`) and each chunk's tag added to its result (``hmac``, by array and
    chunk index, as ``sha256``).  ``tables`` is the plan by table id; a result whose table
    a task refused (``refused``) has no chunks.

    Examples
    --------
    >>> r = {"table": "0", "files": [], "sha256": {"eps": {"0": "ab"}}}
    >>> t = {"table": "0", "agents": ["1"], "kind": "patterns"}
    >>> take_batch([r], {"0": t}, "s", b"k" * 32, ".", "x.zarr")
    >>> from symabs.engine.store_files import chunk_tag
    >>> r["hmac"]["eps"]["0"] == chunk_tag(b"k" * 32, "s|0|1|patterns", "eps", 0, "ab")
    True
    """
    check_files(tmp, results, path)
    for r in results:
        if "refused" in r:
            continue
        tkey = table_key(spec_sha256, tables[r["table"]])
        r["hmac"] = {
            name: {c: chunk_tag(key, tkey, name, int(c), sha) for c, sha in by.items()}
            for name, by in r["sha256"].items()
        }


def task_refusals(
    grouped: dict[str, Any], results: list[dict[str, Any]]
) -> tuple[list[dict[str, Any]], dict[str, str], list[dict[str, Any]]]:
    """The plan, the refused agents and the results without the tables a task refused when
    it started them (agents not asked for: left out, listed as refused with the reason, as
    the plan's refusals are; the other tables keep their names)."""
    out = {r["table"]: r["refused"] for r in results if "refused" in r}
    refused = dict(grouped["refused"])
    for t in grouped["plan"]:
        if t["table"] in out:
            refused.update({a: out[t["table"]] for a in t["agents"]})
    plan = [t for t in grouped["plan"] if t["table"] not in out]
    return plan, refused, [r for r in results if r["table"] not in out]


def finish_attrs(
    root: Any,
    spec: Spec,
    design_json: dict[str, Any],
    plan: list[dict[str, Any]],
    refused: dict[str, str],
    results: list[dict[str, Any]],
    key: bytes,
    chunk_rows: Callable[[int], int],
) -> None:
    """The tables' counts, chunk checksums and chunk tags (those :func:`take_batch` added
    to the results), then the attributes, their digest and its signature
    (:mod:`symabs.engine.store_files`).  ``design_json`` is the design the tasks derived
    from the spec text (:func:`symabs.engine.store.group_task`), the one a reader derives
    again; ``chunk_rows(rows)`` is a table's rows per chunk."""
    by_table: dict[str, list[dict[str, Any]]] = {t["table"]: [] for t in plan}
    for r in results:
        by_table[r["table"]].append(r)
    for t in plan:
        mine = by_table[t["table"]]
        for k in ("transitions", "dropped", "blocking"):
            t[k] = sum(r[k] for r in mine)
        t["eps_max"] = max(r["eps_max"] for r in mine)
        t["seconds"] = round(sum(r["seconds"] for r in mine), 4)
        t["chunk"] = chunk_rows(t["rows"])
        t["sha256"] = _merged(mine, "sha256")
        if all("hmac" in r for r in mine):  # else _sign_into computes them
            t["hmac"] = _merged(mine, "hmac")
    _sign_into(
        root,
        {
            "format": FORMAT,
            "spec_text": spec.text,
            "spec_sha256": spec_digest(spec.text, _arrays(spec)),
            "design": design_json,
            "tables": plan,
            "refused": refused,
        },
        key,
        keep_tags=True,
    )


def _merged(results: list[dict[str, Any]], what: str) -> dict[str, list[str]]:
    """A table's ``what`` (``sha256`` or ``hmac``: by array, by chunk index) from its
    results, as lists in chunk order."""
    by_name: dict[str, dict[str, str]] = {}
    for r in results:
        for name, by in r[what].items():
            by_name.setdefault(name, {}).update(by)
    return {n: [by[str(c)] for c in range(len(by))] for n, by in by_name.items()}


def check_files(tmp: str, results: list[dict[str, Any]], path: str) -> None:
    """Every chunk file the tasks of ``results`` wrote (each task checked its own,
    :func:`symabs.engine.store._written`) is visible here: a store not on a file system
    shared with the workers has none of theirs.  One ``stat`` per chunk file."""
    for r in results:
        for rel in r["files"]:
            if not os.path.isfile(os.path.join(tmp, rel)):
                raise SpecError(
                    "--store",
                    path,
                    f"{rel} of table {r['table']} is missing after the build; is the store on "
                    "a file system the workers share (docs/cluster.md)?",
                )


def check_counts(
    plan: list[dict[str, Any]], results: list, path: str, chunk_rows: Callable[[int], int]
) -> None:
    """Every chunk of every table was written (and checked, :func:`check_files`)."""
    files: dict[Any, set[str]] = {t["table"]: set() for t in plan}
    for r in results:  # distinct files: a chunk built twice instead of another is missing
        files[r["table"]].update(r["files"])
    for t in plan:
        want = 2 * -(-int(t["rows"]) // chunk_rows(t["rows"]))
        if len(files[t["table"]]) != want:
            raise SpecError(
                "--store",
                path,
                f"table {t['table']}: {want - len(files[t['table']])} of {want} chunks missing "
                "after the build; is the store on a file system the workers share "
                "(docs/cluster.md)?",
            )
