"""CLI commands ``verify``, ``prove``, ``post`` and ``run`` (registered by :mod:`symabs.cli`)."""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

from ._output import json_text
from ._output import print_json as _print_json
from ._output import say as _say
from ._output import table as _table
from .errors import BadArgument, SpecError, UnknownAgent

__all__ = ["register"]


def _obligation_table(obls: list[dict[str, Any]]) -> str:
    rows = [
        [o["status"], o["id"], o["label"], o["method"], str(o["margin"] or ""), (o["claim"][:70])]
        for o in obls
    ]
    return _table(rows, ["status", "obligation", "label", "method", "margin", "claim"])


def cmd_verify(args: argparse.Namespace) -> int:
    from .certificates import verify
    from .spec import load_spec

    spec = load_spec(args.spec)
    cert = verify(
        spec,
        width=args.width,
        falsify=not args.no_falsify,
        seed=args.seed,
        samples=args.samples,
        steps=args.steps,
    )
    if args.plot:
        from .plot import control_bounds_figure

        control_bounds_figure(cert, args.plot)
    js = cert.to_json()
    if args.json:
        _print_json(js)
    else:
        print(
            f"Theorem {js['theorem']}: dt = {js['dt']} (sup in {js['dt_sup']}), "
            f"d_max = {js['dmax']} (sup in {js['dmax_sup']})"
        )
        if js["chosen"]:
            print(f"chosen by the tool: {js['chosen']}")
        if js["t_star"]:
            print(f"t* in {js['t_star']}" + (f", t_bar in {js['t_bar']}" if js["t_bar"] else ""))
        print(_obligation_table(js["obligations"]))
        for o in js["obligations"]:
            if o["counterexample"]:
                print(f"counterexample for {o['id']}: {json.dumps(o['counterexample'])}")
        s = js["summary"]
        print(
            f"{s['proved']} proved, {s['passed']} passed, {s['refuted']} refuted, "
            f"{s['unknown']} unknown"
        )
    return cert.exit_code


def cmd_prove(args: argparse.Namespace) -> int:
    from proofs import run_all

    t0 = time.perf_counter()
    results = run_all(quick=not args.thorough)
    ok = all(r["as_expected"] for r in results)
    if args.json:
        _print_json({"ok": ok, "claims": results, "seconds": round(time.perf_counter() - t0, 2)})
    else:
        rows = [
            [
                r["status"],
                r["claim"],
                r["label"],
                r["method"],
                "" if r["as_expected"] else "UNEXPECTED",
                r["statement"][:60],
            ]
            for r in results
        ]
        print(_table(rows, ["status", "claim", "label", "method", "", "statement"]))
        n = {
            s: sum(r["status"] == s for r in results)
            for s in ("proved", "refuted", "unknown", "passed")
        }
        print(
            f"{n['proved']} proved, {n['passed']} passed, {n['refuted']} refuted (errata, "
            f"see docs/errata.md), {n['unknown']} unknown"
        )
    return 0 if ok else 1


def _parse_cells(items: list[str]) -> list[list[int]]:
    out = []
    for it in items:
        try:
            out.append([int(x) for x in it.replace(" ", "").split(",") if x != ""])
        except ValueError:
            raise BadArgument("--cells", it, 'expected comma-separated integers like "3,4"') from (
                None
            )
    return out


def _abstraction(D, agent: str):  # noqa: ANN001, ANN202
    """The agent's TS_i; an unknown agent is reported against the --agent flag."""
    from .transys import AgentAbstraction

    try:
        return AgentAbstraction(D, agent)
    except UnknownAgent as exc:
        raise BadArgument("--agent", agent, f"unknown agent; the spec has {list(D.agents)}") from (
            exc
        )


def cmd_post(args: argparse.Namespace) -> int:
    from .design import design
    from .spec import load_spec

    spec = load_spec(args.spec)
    spec.check_hypotheses()
    D = design(spec)
    ab = _abstraction(D, args.agent)
    try:
        res = ab.post(_parse_cells(args.cells))
    except SpecError as exc:
        if exc.field != "cells":
            raise
        raise BadArgument("--cells", args.cells, exc.problem) from exc
    if args.json:
        _print_json(res.to_json())
    else:
        print(f"Post_{res.agent}(l_{res.agent}; configuration in order {list(res.order)})")
        print(
            f"centre chi_{res.agent}(dt) = {res.center}, radius r_i - eps = "
            f"{float(res.radius):.9g} (r_i = {res.to_json()['r']}, eps = {res.eps:.3g})"
        )
        print(f"{len(res.successors)} successors: {res.successors}")
        if res.dropped:
            print(f"{res.dropped} cells outside the workspace dropped")
    return 0


def cmd_table(args: argparse.Namespace) -> int:
    from .design import design
    from .spec import load_spec

    spec = load_spec(args.spec)
    spec.check_hypotheses()
    D = design(spec)
    ab = _abstraction(D, args.agent)
    last = [-1]

    def progress(frac: float) -> None:
        pct = int(frac * 100)
        if pct // 10 != last[0] // 10:
            sys.stderr.write(f"\r[symabs] table of agent {args.agent}: {pct}%")
            if pct >= 100:
                sys.stderr.write("\n")
            last[0] = pct

    t0 = time.perf_counter()
    tab = ab.table(progress=progress)
    info = {**tab.to_json(), "seconds": round(time.perf_counter() - t0, 3)}
    if args.dot:
        Path(args.dot).write_text(tab.to_dot(limit=args.limit) + "\n")
    if args.export:
        rows = [
            {"configuration": tab.configuration(k), "successors": tab.successors(k)}
            for k in range(min(args.limit, tab.n_configurations))
        ]
        Path(args.export).write_text(json_text({**info, "explicit": rows}, indent=None) + "\n")
    if args.json:
        _print_json(info)
    else:
        print(
            f"TS_{args.agent}: {info['configurations']:,} configurations, "
            f"{info['transitions']:,} transitions ({info['dropped_outside_workspace']:,} "
            f"successors outside the workspace dropped, {info['blocking_configurations']:,} "
            "configurations without a successor inside it), "
            f"{info['bytes_per_configuration']:g} "
            f"bytes/configuration, {info['seconds']} s"
        )
    return 0


def _check_out_dir(text: str) -> Path:
    """``--out`` must be a directory or creatable as one; checked before any work."""
    if not text:
        raise BadArgument("--out", text, "expected a directory path")
    out = Path(text)
    if out.exists() and not out.is_dir():
        raise BadArgument("--out", text, "exists and is not a directory")
    parent = out
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir():
        raise BadArgument("--out", text, f"{parent} is not a directory")
    return out


def cmd_run(args: argparse.Namespace) -> int:
    from .plot import control_bounds_figure, section6_figure
    from .report import run_job
    from .spec import load_spec

    out = _check_out_dir(args.out)
    spec = load_spec(args.spec)
    if spec.system is not None and spec.system.workspace is None:
        raise SpecError("system.workspace", None, "symabs run needs a workspace")
    job = run_job(spec, compare=not args.no_compare, force=args.force, progress=_say)
    out.mkdir(parents=True, exist_ok=True)
    job.report["spec"] = args.spec
    if job.panels:
        section6_figure(job.panels, out / "figure.png")
        control_bounds_figure(job.certificate, out / "control.png")
    (out / "report.json").write_text(json_text(job.report))
    _say(f"wrote {out / 'report.json'}" + (", figure.png and control.png" if job.panels else ""))
    if not job.panels:
        _say("verification refuted an obligation: the report holds verify only")
    print("\n".join(job.summary()))
    return int(job.exit_code)


def _count(lo: int):  # noqa: ANN202
    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected an integer; got {text!r}") from None
        if v < lo:
            raise argparse.ArgumentTypeError(f"must be >= {lo}; got {v}")
        return v

    return parse


def _width(text: str) -> float:
    """Enclosure width of t*, t_bar: a number in (0, 1e-3]."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number; got {text!r}") from None
    if not 0 < v <= 1e-3:
        raise argparse.ArgumentTypeError(f"must be in (0, 1e-3] (certified enclosures); got {text}")
    return v


def register(sub: argparse._SubParsersAction) -> None:
    q = sub.add_parser("verify", help="prove or refute every condition behind a parameter set")
    q.add_argument("spec")
    q.add_argument("--json", action="store_true")
    q.add_argument("--plot", metavar="FILE", help="draw the worst-case control terms (PNG/SVG)")
    q.add_argument("--width", type=_width, default=1e-15, help="enclosure width of t*, t_bar")
    q.add_argument(
        "--samples", type=_count(1), default=16, help="falsifier configurations per agent"
    )
    q.add_argument("--steps", type=_count(1), default=16, help="falsifier RK4 steps")
    q.add_argument("--seed", type=int, default=0)
    q.add_argument("--no-falsify", action="store_true")
    q.set_defaults(func=cmd_verify)

    q = sub.add_parser("prove", help="machine-check the claims of the paper (proofs/)")
    q.add_argument("--json", action="store_true")
    q.add_argument("--thorough", action="store_true", help="more random instances")
    q.set_defaults(func=cmd_prove)

    q = sub.add_parser("post", help="Post_i(l_i; configuration) of one agent (Definition 3.15)")
    q.add_argument("spec")
    q.add_argument("--agent", required=True)
    q.add_argument(
        "--cells",
        nargs="+",
        required=True,
        help="one multi-index per member of the m-neighbour set, e.g. 3,4 5,6",
    )
    q.add_argument("--json", action="store_true")
    q.set_defaults(func=cmd_post)

    q = sub.add_parser("table", help="the full transition table TS_i of one agent, with exports")
    q.add_argument("spec")
    q.add_argument("--agent", required=True)
    q.add_argument("--json", action="store_true")
    q.add_argument("--dot", metavar="FILE", help="DOT of the first --limit configurations")
    q.add_argument(
        "--export",
        metavar="FILE",
        help="JSON with explicit successors of the first --limit configurations",
    )
    q.add_argument("--limit", type=_count(0), default=200)
    q.set_defaults(func=cmd_table)

    q = sub.add_parser("run", help="the main job: verify, build, reach, closed loop, report")
    q.add_argument("spec")
    q.add_argument("--out", default="out")
    q.add_argument("--force", action="store_true", help="go on despite violated declared bounds")
    q.add_argument("--no-compare", action="store_true", help="skip the m = 1 / m comparison")
    q.set_defaults(func=cmd_run)
