"""``symabs table``: the full transition table TS_i of one agent (Definition 3.15,
individual:ts) with its exports (:mod:`symabs.apps.export`): DOT, JSON, networkx and
SCOTS v0.2.  Every output (``--dot``, ``--export``; the scs export is a directory) and
every size that grows with an input (``--limit``, the SCOTS export of every neighbour
configuration) is checked before the table is built."""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

from ..core.errors import BadArgument, ResourceRefusal, SpecError
from .commands import (
    TABLE_LIMIT,
    _budget_flag,
    _count,
    _limit,
    _parse_cells,
    _print_post,
    _spec_abstraction,
    check_out_file,
)
from .output import Progress, check_out_dir, json_text
from .output import print_json as _print_json
from .output import say as _say

__all__ = ["cmd_table", "register"]


def cmd_table(args: argparse.Namespace) -> int:
    """``symabs table SPEC --agent i``: build TS_i, then ``--cells`` (Post from the table),
    ``--dot`` and ``--export``, every output and size checked first (exit 2, nothing
    written); ``--store DIR`` and ``--format scs-game`` go to their own commands."""
    if args.format == "scs-game":  # the robust game of agent i's task (docs/synthesis.md)
        from .scs_game import table_scs_game

        return table_scs_game(args)
    if args.store is not None:
        from .network import table_into_store

        return table_into_store(args)
    if args.agent is None:
        raise BadArgument("--agent", None, "required (or --store DIR to build every agent)")
    for flag in ("workers", "scheduler"):
        if getattr(args, flag) is not None:
            raise BadArgument(f"--{flag}", getattr(args, flag), "needs --store DIR")
    dot, export, fmt = _table_outputs(args)
    neighbours = _json_flag("--neighbours", args.neighbours)
    configs = [_parse_cells(c) for c in args.cells or []]
    ab = _spec_abstraction(args.spec, args.agent)
    for c in configs:  # before the build: nothing is computed for a bad configuration
        _check_cells(ab, c)
    if fmt == "scs":
        _check_scots_size(args, ab)
    progress = Progress(f"table of agent {args.agent}", quiet=args.quiet)
    t0 = time.perf_counter()
    from ..engine.pattern_table import TIME_LIMIT_S

    try:
        tab = ab.table(progress=progress, time_limit_s=TIME_LIMIT_S * args.budget)
    except ResourceRefusal as exc:
        raise exc.for_budget("--budget", args.budget) from exc
    info = {**tab.to_json(), "seconds": round(time.perf_counter() - t0, 3)}
    posts = [ab.post(c) for c in configs]  # from the table just built
    if posts:
        info["post"] = [p.to_json() for p in posts]
    if dot is not None:
        _write_dot(args, tab, dot)
    if export is not None and fmt is not None:
        _export_table(args, ab, tab, info, export, fmt, neighbours)
    if args.json:
        _print_json(info)
    else:
        print(
            f"TS_{args.agent}: {info['configurations']:,} configurations, "
            f"{info['transitions']:,} transitions ({info['dropped_outside_workspace']:,} "
            f"successors outside the workspace dropped, {info['blocking_configurations']:,} "
            "configurations without a successor inside it, "
            f"{info['undecided_configurations']:,} undecided: Post empty under the margin eps, "
            "yet not provably outside it), "
            f"{info['bytes_per_configuration']:g} "
            f"bytes/configuration, {info['seconds']} s"
        )
        for p in posts:
            _print_post(args, p)
        ex = info.get("export")
        if ex is not None and "seconds" in ex:
            print(
                f"exported TS_{args.agent} as {ex['format']} to {ex['path']} in {ex['seconds']} s"
            )
    return 0


def _export_format(args: argparse.Namespace) -> str | None:
    """The format of ``--export`` (None without it): ``--format``, else from the suffix
    (.scs -> scs, .gpickle -> networkx; .json with --neighbours -> networkx), else json."""
    if args.export is None:
        return None
    if args.format is not None:
        return str(args.format)
    suffix = Path(args.export).suffix
    if suffix == ".json" and args.neighbours:
        return "networkx"
    return {".scs": "scs", ".gpickle": "networkx"}.get(suffix, "json")


def _table_outputs(args: argparse.Namespace) -> tuple[Path | None, Path | None, str | None]:
    """``--dot``, ``--export`` and the export format, checked before any work: the scs
    export is a directory (:func:`~symabs.cli.output.check_out_dir`), the others files;
    ``--format`` needs ``--export``, and ``--limit`` a DOT or JSON export it bounds."""
    if args.format is not None and args.export is None:
        raise BadArgument("--format", args.format, "needs --export (the file or directory)")
    fmt = _export_format(args)
    if args.limit is not None and args.dot is None and fmt != "json":
        why = "bounds only --dot and the JSON --export" if fmt else "needs --dot or --export"
        raise BadArgument("--limit", args.limit, why)
    dot = check_out_file("--dot", args.dot)
    export: Path | None
    if fmt == "scs":  # SCOTS's three files go into a directory
        from ..apps.scots import SCOTS_FILES

        export = check_out_dir(args.export, "--export", files=tuple(SCOTS_FILES.values()))
    else:
        export = check_out_file("--export", args.export)
    _check_table_limit(args, (dot or export) is not None)
    return dot, export, fmt


def _check_scots_size(args: argparse.Namespace, ab: Any) -> None:
    """``--format scs`` exports every neighbour configuration: refused from the counts
    (:func:`symabs.apps.scots.check_scots_size`), before the table is built."""
    from ..apps.scots import check_scots_size

    try:
        check_scots_size(ab)
    except ResourceRefusal as exc:
        msg = f"--export: {exc} (each configuration of the other members is an input); "
        raise ResourceRefusal(
            "", exc.needed_bytes, exc.limit_bytes, f"{msg}got {args.export!r}"
        ) from exc


def _write_dot(args: argparse.Namespace, tab: Any, path: Path) -> None:
    """``--dot FILE``: the first ``--limit`` configurations; when that is not all of them a
    DOT comment in the file and a line on the terminal say so (as the JSON export)."""
    from ..apps.bulk_io import complete_files

    text = tab.to_dot(limit=args.limit)
    written = min(args.limit, tab.n_configurations)
    if written < tab.n_configurations:
        cut = f"the first {written:,} of {tab.n_configurations:,} configurations"
        head, rest = text.split("\n", 1)
        text = f"{head}\n  // truncated: {cut} (raise --limit for more)\n{rest}"
        _say(f"{path}: {cut} (truncated: raise --limit for more)")
    with complete_files(path) as (tmp,):
        tmp.write_text(text + "\n")


def _check_table_limit(args: argparse.Namespace, writes: bool) -> None:
    """``table --limit``: its default binds only the exports it serves (``writes``); a
    value over the budget is refused before any work."""
    given = args.limit is not None
    args.limit = TABLE_LIMIT if args.limit is None else args.limit
    if (given or writes) and args.limit > _limit("table_rows", args.budget):
        from ..spec.model import budget_refusal

        raise budget_refusal(
            "--limit",
            args.limit,
            "writing the successors of the first --limit configurations",
            args.limit,
            _limit("table_rows", args.budget),
            "configurations",
            hint="raise it with --budget",
        )


def _check_cells(ab: Any, cells: list[list[int]]) -> None:
    """``--cells``: one grid cell per member of the agent's m-neighbour set."""
    try:
        ab.check_configuration(cells)
    except SpecError as exc:
        raise BadArgument("--cells", cells, exc.problem) from exc


def _json_flag(flag: str, text: str | None) -> Any:
    """A flag whose value is JSON, parsed before any work."""
    if text is None:
        return None
    try:
        return json.loads(text)
    except ValueError as exc:
        raise BadArgument(flag, text, f"expected JSON ({exc})") from None


def _export_table(
    args: argparse.Namespace, ab: Any, tab: Any, info: dict, path: Path, fmt: str, nb: Any
) -> None:
    """``--export FILE [--format json|networkx|scs]`` (default from the suffix, else json).

    The JSON export lists the first ``--limit`` configurations; when that is not all of
    them it says so (``"truncated": true``, ``written``, ``of``) and so does the terminal.
    Every file is written under a temporary name and renamed when complete."""
    from ..apps.bulk_io import complete_files

    if fmt == "json":
        written = min(args.limit, tab.n_configurations)
        rows = [
            {"configuration": tab.configuration(k), "successors": tab.successors(k)}
            for k in range(written)
        ]
        cut = {"truncated": written < tab.n_configurations, "written": written}
        cut["of"] = tab.n_configurations
        with complete_files(path) as (tmp,):
            tmp.write_text(json_text({**info, **cut, "explicit": rows}, indent=None) + "\n")
        info["export"] = {"path": str(path), "format": fmt, **cut}
        if cut["truncated"]:
            _say(
                f"{path}: the first {written:,} of {tab.n_configurations:,} configurations "
                "(truncated: raise --limit for more)"
            )
        return
    from ..apps.export import export

    t0, c0 = time.perf_counter(), time.process_time()
    progress = Progress(f"{fmt} export of agent {args.agent}", quiet=args.quiet)
    try:
        files = export(tab, path, fmt, neighbours=nb, progress=progress)
    except SpecError as exc:
        if exc.field in ("neighbours", "inputs", "format"):
            raise BadArgument(f"--{exc.field}", exc.value, exc.problem) from exc
        raise
    info["export"] = {
        "path": str(path),
        "format": fmt,
        "files": [str(f) for f in files],
        "seconds": round(time.perf_counter() - t0, 3),
        "cpu_seconds": round(time.process_time() - c0, 3),
    }


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``table`` to the CLI."""
    q = sub.add_parser("table", help="the full transition table TS_i of one agent, with exports")
    q.add_argument("spec", help="the spec file (TOML, docs/spec.md)")
    q.add_argument("--agent", help="the agent (required unless --store: then default all)")
    q.add_argument(
        "--store", metavar="DIR", help="build the tables into this zarr store (docs/cluster.md)"
    )
    q.add_argument("--workers", type=_count(1), help="with --store: Dask's local process pool")
    q.add_argument(
        "--scheduler", metavar="ADDRESS", help="with --store: a running distributed cluster"
    )
    q.add_argument("--json", action="store_true", help="print the report as JSON on stdout")
    q.add_argument("--dot", metavar="FILE", help="DOT of the first --limit configurations")
    q.add_argument(
        "--export",
        metavar="FILE",
        help="JSON with explicit successors of the first --limit configurations, or a "
        "networkx node-link graph / SCOTS v0.2 files (--format)",
    )
    q.add_argument(
        "--format",
        choices=["json", "networkx", "scs", "scs-game"],
        default=None,
        help="export format (default from the suffix: .scs -> scs, else json); scs-game: "
        "the robust game of the agent's [tasks] objective, into the directory --export",
    )
    q.add_argument(
        "--neighbours",
        metavar="JSON",
        help="the fixed neighbour cells of a networkx export, e.g. '{\"2\": [30, 30]}'",
    )
    q.add_argument("--limit", type=_count(0), default=None, help=f"(default {TABLE_LIMIT})")
    q.add_argument(
        "--cells",
        nargs="+",
        action="append",
        metavar="CELLS",
        help="after the build, Post of this configuration from the table (as post --cells: "
        "one multi-index per member, e.g. 3,4 5,6); repeat for more configurations",
    )
    q.add_argument("--quiet", action="store_true", help="no progress on stderr")
    _budget_flag(q)
    q.set_defaults(func=cmd_table)
