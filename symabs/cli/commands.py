"""CLI commands ``verify``, ``prove``, ``post``, ``table`` (its body in
:mod:`symabs.cli.table`) and ``formulas --constraints`` (registered by :mod:`symabs.cli.main`).

Every path a command writes is checked before any work starts (:func:`check_out_file`,
:func:`check_out_dir`), and every request whose cost grows with an input is estimated first
and refused over a budget (:data:`BUDGETS`, docs/spec.md "Limits and budgets"; ``--budget F``
multiplies them) with a :class:`~symabs.core.errors.ResourceRefusal` naming the field or flag.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path
from typing import Any

from ..certify.budget import TIME_BUDGET_S
from ..core.errors import BadArgument, SpecError, UnknownAgent, agents_named
from ..core.status import ExitCode, Status
from .network import add_trust_store, check_trust_flag
from .output import (
    budget_factor,
    check_out_dir,
    fit_table,
    obligation_summary,
    root_cause_lines,
    try_writing,
)
from .output import print_json as _print_json
from .output import say as _say
from .output import table as _table

__all__ = [
    "register",
    "BUDGETS",
    "PLOT_SUFFIXES",
    "budget_factor",
    "check_out_file",
    "check_out_dir",
    "check_budget_m",
    "formulas_constraints",
]

#: Default budgets of the CLI (docs/spec.md "Limits and budgets"); ``--budget F`` multiplies
#: each.  ``agent_work``: sum over the agents of the size of their m-neighbour sets (the
#: reference systems verify integrates and bounds; about 0.2 s each); ``falsifier``: array
#: elements of the adversarial simulation, samples x (steps + 1) x n x sum_i (|N_i| + 1);
#: ``run_steps``: floor(horizon / dt) of each simulated design; ``formulas_m``: formulas --m;
#: ``table_rows``: table --limit, the configurations written explicitly by --dot / --export.
BUDGETS = {
    "agent_work": 500,
    "falsifier": 4_000_000,
    "run_steps": 400,
    "formulas_m": 60,
    "table_rows": 100_000,
}
#: The validated integration over [0, dt] carries the Gronwall factor e^(L_F dt): beyond
#: this L_F dt it overflows the float range and bounds nothing (docs/spec.md).
MAX_LIPSCHITZ_DT = 700
PLOT_SUFFIXES = (".png", ".svg", ".pdf")
TABLE_LIMIT = 200  #: ``table --limit``: configurations written by --dot / --export
MAX_SEED = 2**63 - 1


def _limit(key: str, factor: float) -> int:
    return max(1, int(BUDGETS[key] * factor))


def check_plot_file(flag: str, text: str | None) -> Path | None:
    """A figure file (``--plot``), checked before any work: as :func:`check_out_file`, with
    a figure suffix, and matplotlib installed (the ``plot`` extra)."""
    import importlib.util

    p = check_out_file(flag, text, PLOT_SUFFIXES)
    if p is not None and importlib.util.find_spec("matplotlib") is None:
        raise BadArgument(flag, text, "drawing needs matplotlib (pip install 'symabs[plot]')")
    return p


def check_out_file(flag: str, text: str | None, suffixes: tuple[str, ...] = ()) -> Path | None:
    """An output file given by ``flag``, checked before any work: not empty, not a directory,
    the suffix among ``suffixes`` (if any), in an existing writable directory."""
    if text is None:
        return None
    if not text.strip():
        raise BadArgument(flag, text, "expected a file path")
    p = Path(text)
    if p.is_dir():
        raise BadArgument(flag, text, "is a directory; expected a file path")
    if p.exists() and not p.is_file():
        raise BadArgument(flag, text, "exists and is not a regular file")
    if suffixes and p.suffix.lower() not in suffixes:
        raise BadArgument(flag, text, f"expected a file name ending in {', '.join(suffixes)}")
    parent = p.parent
    if not parent.is_dir():
        problem = "does not exist" if not parent.exists() else "is not a directory"
        raise BadArgument(flag, text, f"the directory {str(parent)!r} {problem}")
    if not os.access(parent, os.W_OK) or (p.exists() and not os.access(p, os.W_OK)):
        raise BadArgument(flag, text, "not writable")
    try_writing(flag, text, parent)  # tried, not only asked: root in /proc is refused too
    return p


def check_budget_m(m: int, factor: float) -> None:
    """``formulas --m``: H_1 .. H_m by sympy, whose cost grows about as m^2."""
    from ..spec.model import budget_refusal

    limit = _limit("formulas_m", factor)
    if m > limit:
        raise budget_refusal(
            "--m",
            m,
            "regenerating and checking H_1 .. H_m with sympy",
            m,
            limit,
            "formulas",
            hint="the cost grows about as m^2, m = 60 takes about 20 s; raise it with --budget",
        )


def _check_agent_work(spec: Any, factor: float) -> None:
    """verify integrates and bounds one reference system per agent, over its m-neighbour set:
    refuse when the sizes add up to more than the budget (counted up to the limit only)."""
    from ..model.neighbors import neighbor_set, network
    from ..spec.model import budget_refusal

    limit, m = _limit("agent_work", factor), spec.design.m
    g, total = network(spec), 0
    for i in spec.agents:
        total += len(neighbor_set(g, i, m))
        if total > limit:
            raise budget_refusal(
                "agents",
                f"{len(spec.agents):,} agents, m = {m}",
                f"verifying {len(spec.agents):,} agents over their m-neighbour sets (sizes "
                "summed up to the limit)",
                total,
                limit,
                "agent units",
                hint="about 0.2 s each; raise it with --budget",
            )


def _check_falsifier(spec: Any, samples: int, steps: int, factor: float) -> None:
    """The falsifier's arrays: samples x (steps + 1) x n x sum_i (|N_i| + 1) elements."""
    from ..spec.model import budget_refusal

    n = spec.system.dimension
    units = samples * (steps + 1) * n * sum(len(a.neighbors) + 1 for a in spec.agents.values())
    limit = _limit("falsifier", factor)
    if units > limit:
        flag, value = ("--samples", samples) if samples >= steps else ("--steps", steps)
        raise budget_refusal(
            flag,
            value,
            "the falsifier (samples x (steps + 1) x n x sum_i (|N_i| + 1))",
            units,
            limit,
            "array elements",
            hint="raise it with --budget, or --no-falsify",
        )


def _lipschitz_dt(D: Any) -> float:
    """L_F dt with L_F = L2 + L1 sqrt(N_max): the exponent of the Gronwall factor of the
    validated integration of the reference IVPs over [0, dt]."""
    return D.field_lipschitz() * float(D.dt)


def _check_integration(D: Any) -> None:
    """Post sets and tables need the validated integration over [0, dt]: refuse when its
    Gronwall factor e^(L_F dt) overflows (it could bound nothing, after a long refinement)."""
    from ..core.exact import fraction_str
    from ..spec.model import budget_refusal

    work = _lipschitz_dt(D)
    if not work <= MAX_LIPSCHITZ_DT:
        raise budget_refusal(
            "design.dt",
            fraction_str(D.dt) if D.dt.denominator < 10**12 else float(D.dt),
            f"the validated integration over [0, dt] with L_F = L2 + L1 sqrt(N_max) = "
            f"{D.field_lipschitz():.4g}",
            work,
            MAX_LIPSCHITZ_DT,
            "units of L_F dt",
            hint="its error factor e^(L_F dt) overflows; such a dt is far outside "
            "(deltat:interval)",
        )


def _without_grid(spec: Any, D: Any) -> Any:
    """The spec for verify when L_F dt is beyond the integrator (no grid-based obligations)."""
    import dataclasses

    _say(
        f"L_F dt = {_lipschitz_dt(D):.3g} > {MAX_LIPSCHITZ_DT}: the error factor e^(L_F dt) of "
        "the validated integration overflows, so the falsifier and the workspace obligations "
        "are skipped (the grid-based obligations stay unknown)"
    )
    return dataclasses.replace(spec, system=dataclasses.replace(spec.system, workspace=None))


def _has_grid(spec: Any) -> bool:
    return spec.system is not None and spec.system.workspace is not None


def _by_class(spec: Any, args: argparse.Namespace) -> bool:
    from ..certify.verify import default_by_class

    if args.per_agent and spec.network is not None:
        raise BadArgument(
            "--per-agent",
            getattr(args, "spec", None),
            f"not available for a [network] spec ({len(spec.agents):,} agents): it is "
            "verified once per class of agents, with the same verdicts (docs/spec.md "
            '"Verify by class"); drop --per-agent, or write the agents out under [agents]',
        )
    if args.by_class or args.per_agent:
        return bool(args.by_class)
    return default_by_class(spec)


def _verify_spec(spec: Any, args: argparse.Namespace, clock: Any = None) -> tuple[Any, bool, Any]:
    """The spec verify runs on and whether the falsifier runs, after the budgets: without a
    usable grid (no workspace, or L_F dt beyond the integrator) the grid-based obligations
    are skipped, with a note on stderr.  By class, the per-agent work is bounded by the
    total time budget (``--time-budget``; ``network.unchecked`` names what it left)."""
    from ..theory.design import design

    spec.require("bounds", "design")
    by_class = _by_class(spec, args)
    if not by_class:
        _check_agent_work(spec, args.budget)
    if _has_grid(spec):
        D = design(spec, args.width, clock)
        if not _lipschitz_dt(D) <= MAX_LIPSCHITZ_DT:
            return _without_grid(spec, D), False, None
        if not args.no_falsify and not by_class:
            _check_falsifier(spec, args.samples, args.steps, args.budget)
        return spec, not args.no_falsify, D
    if not args.no_falsify and spec.system is not None:
        _say(
            "the spec has no [system] workspace: the falsifier (conditionCC) and the workspace "
            "obligations (remark:post:nonempty) need a grid and are skipped"
        )
    return spec, False, None


def cmd_verify(args: argparse.Namespace) -> int:
    from ..certify.budget import Clock
    from ..certify.verify import verify
    from ..spec.parse import load_spec
    from ..theory.design import DesignOutOfTime

    clock = Clock(args.time_budget, None if args.quiet else _say)  # the whole command
    plot = check_plot_file("--plot", args.plot)
    try:
        spec, falsify, D = _verify_spec(load_spec(args.spec), args, clock)
        cert = verify(
            spec,
            width=args.width,
            falsify=falsify,
            seed=args.seed,
            samples=args.samples,
            steps=args.steps,
            by_class=_by_class(spec, args),
            derived=D,
            clock=clock,
        )
    except DesignOutOfTime as exc:  # no design: no obligation can be stated (exit 3)
        return _out_of_time(exc, clock, args.json)
    if getattr(cert.design, "grid_note", ""):
        _say(f"no grid ({cert.design.grid_note}): the obligations that need it stay unknown")
    if plot is not None:
        from ..plot import control_bounds_figure

        control_bounds_figure(cert, plot)
    js = cert.to_json()
    if args.json:
        _print_json(js)
    else:
        _print_verify(js, wide=args.wide)
    return cert.exit_code


#: classes listed in verify's text report (the largest first; ``--wide``/``--json``: all)
CLASS_ROWS = 20


def _out_of_time(exc: Any, clock: Any, as_json: bool) -> int:
    """``verify``'s report when the budget ends before the design is derived: one unknown
    obligation, the omitted constant, naming the budget; exit 3."""
    o = {
        "id": exc.field,
        "label": exc.label,
        "status": Status.UNKNOWN.value,
        "own_status": Status.UNKNOWN.value,
        "method": "budget",
        "detail": str(exc),
        "budget": f"{clock.seconds:g} s total",
    }
    if as_json:
        summary = {s.value: int(s is Status.UNKNOWN) for s in Status}
        _print_json(
            {"ok": False, "design": None, "time_budget_s": clock.seconds, "obligations": [o]}
            | {"summary": summary}
        )
    else:
        print(f"unknown  {exc.field} ({exc.label}): {exc}")
        print("0 proved, 0 passed, 0 refuted, 1 unknown (no design: the time budget was spent)")
    return int(ExitCode.UNKNOWN)


def _print_classes(js: dict[str, Any], *, wide: bool = False) -> None:
    """By class: the classes (the :data:`CLASS_ROWS` largest unless ``wide``) and the
    reference classes the falsifier and the workspace check ran on."""
    cl = js["classes"]
    print(f"{sum(c['size'] for c in cl):,} agents in {len(cl):,} classes, each checked once:")
    shown = cl if wide or len(cl) <= CLASS_ROWS else sorted(cl, key=lambda c: -c["size"])
    rows = [
        [
            str(c["class"]),
            f"{c['size']:,}",
            c["representative"],
            "yes" if c["key"]["zero_deviation"] else "no",
            str(c["key"]["neighbours"]),
            _clip(c["key"]["dynamics"], 60),
        ]
        for c in shown[: len(cl) if wide else CLASS_ROWS]
    ]
    header = ["class", "agents", "representative", "zero dev.", "|N_i|", "f"]
    print(fit_table(rows, header, wide=wide))
    if len(rows) < len(cl):
        rest = len(cl) - len(rows)
        print(f"... and {rest:,} smaller classes (--wide or --json lists them all)")
    ref = js.get("reference_classes")
    if ref:
        print(
            f"falsifier and workspace check once per reference IVP up to renaming: "
            f"{ref['count']:,} classes over the {ref['agents_compared']:,} agents compared"
            + (
                f"; {ref['agents_unchecked']:,} not reached within the time budget"
                if ref["agents_unchecked"]
                else ""
            )
        )


def _print_verify(js: dict[str, Any], *, wide: bool = False) -> None:
    print(
        f"Theorem {js['theorem']}: dt = {js['dt']} (sup in {js['dt_sup']}), "
        f"d_max = {js['dmax']} (sup in {js['dmax_sup']})"
    )
    if js["chosen"]:
        print(f"chosen by the tool: {js['chosen']}")
    if js["t_star"]:
        print(f"t* in {js['t_star']}" + (f", t_bar in {js['t_bar']}" if js["t_bar"] else ""))
    if js["mode"] == "classes":
        _print_classes(js, wide=wide)
    for line in root_cause_lines(js, wide=wide):  # the causes first (issue 26 item 3)
        print(line)
    print(obligation_summary(js["obligations"], wide=wide))
    roots = {r["id"] for r in js.get("root_causes") or []}
    for o in js["obligations"]:
        if o["counterexample"] and (wide or o["id"] not in roots):
            word = "counterexample" if o["status"] == "refuted" else "witness"
            print(f"{word} for {o['id']}: {json.dumps(o['counterexample'])}")
    s = js["summary"]
    spent = sum(o["method"] == "budget" for o in js["obligations"])
    print(
        f"{s['proved']} proved, {s['passed']} passed, {s['refuted']} refuted, "
        f"{s['unknown']} unknown"
        + (
            f" ({spent} not checked: the time budget of {js['time_budget_s']:g} s was spent; "
            "raise --time-budget, or 0 for none)"
            if spent and js.get("time_budget_s")
            else ""
        )
    )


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
        header = ["status", "claim", "label", "method", "", "statement"]
        print(fit_table(rows, header, wide=args.wide))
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


def _grid_or_refusal(D) -> None:
    """The abstractions need the grid: re-raise its refusal (naming ``design.dmax``, with
    the estimate and the limit) when the design could not build it."""
    ws = D.spec.system.workspace if D.spec.system is not None else None
    if D.grid is None and ws is not None:
        from ..model.cells import Grid

        Grid.from_dmax(ws, D.dmax)  # raises the ResourceRefusal the design recorded


def _abstraction(D, agent: str):
    """The agent's TS_i; an unknown agent is reported against the --agent flag."""
    from ..engine.transys import AgentAbstraction

    try:
        if D.spec.network is not None and agent in D.spec.agents:  # its sub-network only
            from ..engine.store import local_abstraction

            return local_abstraction(D.spec, D, agent)
        return AgentAbstraction(D, agent)
    except UnknownAgent as exc:
        known = agents_named(list(D.agents))
        raise BadArgument("--agent", agent, f"unknown agent; the spec has {known}") from exc


def _spec_abstraction(path: str, agent: str):
    """The agent's TS_i for the spec file at ``path``, after the hypotheses, the grid and the
    integration range are checked (``post`` and ``table``)."""
    from ..spec.parse import load_spec
    from ..theory.design import design

    spec = load_spec(path)
    spec.check_hypotheses()
    D = design(spec)
    _grid_or_refusal(D)
    _check_integration(D)
    return _abstraction(D, agent)


def cmd_post(args: argparse.Namespace) -> int:

    check_trust_flag(args)
    if args.store is not None:
        from .network import store_abstraction

        ab = store_abstraction(args)
    elif args.spec is None:
        raise BadArgument("spec", None, "a spec is required (or --store DIR)")
    else:
        ab = _spec_abstraction(args.spec, args.agent)
    try:
        res = ab.post(_parse_cells(args.cells))
    except SpecError as exc:
        if exc.field != "cells":
            raise
        raise BadArgument("--cells", args.cells, exc.problem) from exc
    _print_post(args, res)
    return 0


def _print_post(args: argparse.Namespace, res: Any) -> None:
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


def _clip(text: str, width: int = 110) -> str:
    """A table cell of at most ``width`` characters, keeping both ends (the erratum pointer)."""
    return text if len(text) <= width else f"{text[: width - 50]} ... {text[-45:]}"


def _constraints_exit(rep: Any) -> int:
    """0 when every comparison agrees or points to an erratum, 1 when one disagrees without
    an erratum pointer, else 3 when one stays undecided without one."""
    open_ = [
        c.verdict
        for f in rep.families
        for c in f.comparisons
        if c.verdict != "agrees" and not c.erratum
    ]
    if "disagrees" in open_:
        return int(ExitCode.REFUTED)
    return int(ExitCode.UNKNOWN if open_ else ExitCode.OK)


def formulas_constraints(args: argparse.Namespace) -> int:
    """``symabs formulas --constraints [--theorem T] [--latex | --json] [SPEC] [--plot FILE]``:
    :func:`symabs.theory.derivations.constraints_report` (with ``design(load_spec(SPEC))``)."""
    from ..theory.derivations import TABLE_HEADER, constraints_report

    plot = check_plot_file("--plot", args.plot)
    if plot is not None and args.spec is None:
        raise BadArgument("--plot", args.plot, "needs a SPEC (the region of its design)")
    D = None
    if args.spec is not None:
        from ..spec.parse import load_spec
        from ..theory.design import design

        D = design(load_spec(args.spec))
    rep = constraints_report(args.theorem, spec=D)
    if args.json:
        _print_json(rep.to_json())
    elif args.latex:
        print(rep.latex())
    else:
        rows = [[*r[:4], _clip(r[4])] for r in rep.table_rows()]  # --json has every detail
        print(_table(rows, list(TABLE_HEADER)))
        for name, verdict in rep.verdicts().items():
            print(f"{name}: {verdict}")
    if plot is not None:
        from ..plot import plot_admissible_region

        plot_admissible_region(rep, plot)
    return _constraints_exit(rep)


def _count(lo: int):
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


def _seed(text: str) -> int:
    """``--seed``: an integer in [0, 2^63 - 1] (numpy's generators need a nonnegative seed)."""
    v = _count(0)(text)
    if v > MAX_SEED:
        raise argparse.ArgumentTypeError(f"must be <= {MAX_SEED}; got {v}")
    return v


def _time_budget(text: str) -> float | None:
    """``verify --time-budget``: seconds in [0, 10^6] (0: no limit)."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected seconds, e.g. 30; got {text!r}") from None
    if not 0 <= v <= 1e6:
        raise argparse.ArgumentTypeError(f"must be in [0, 1e6] seconds (0: no limit); got {text}")
    return None if v == 0 else v


def _budget_flag(q: argparse.ArgumentParser) -> None:
    q.add_argument(
        "--budget",
        type=budget_factor,
        default=1.0,
        metavar="F",
        help="multiply the default budgets (docs/spec.md 'Limits and budgets') by F",
    )


def _register_verify(sub: argparse._SubParsersAction) -> None:
    q = sub.add_parser("verify", help="prove or refute every condition behind a parameter set")
    q.add_argument("spec", help="the spec file (TOML, docs/spec.md)")
    q.add_argument("--json", action="store_true", help="print the report as JSON on stdout")
    q.add_argument("--plot", metavar="FILE", help="draw the worst-case control terms (PNG/SVG)")
    q.add_argument("--width", type=_width, default=1e-15, help="enclosure width of t*, t_bar")
    q.add_argument(
        "--samples", type=_count(1), default=16, help="falsifier configurations per agent"
    )
    q.add_argument("--steps", type=_count(1), default=16, help="falsifier RK4 steps")
    q.add_argument("--seed", type=_seed, default=0, help=f"falsifier seed in [0, {MAX_SEED}]")
    q.add_argument(
        "--no-falsify",
        action="store_true",
        help="skip the falsifier (its obligations are not reported)",
    )
    q.add_argument(
        "--wide",
        action="store_true",
        help="print the full table and every root cause (default: cut to the terminal's width)",
    )
    how = q.add_mutually_exclusive_group()
    how.add_argument(
        "--by-class",
        action="store_true",
        help="check once per class of agents with identical "
        "obligations (default for [network] specs and above 1000 agents)",
    )
    how.add_argument("--per-agent", action="store_true", help="check every agent on its own")
    q.add_argument(
        "--time-budget",
        type=_time_budget,
        default=TIME_BUDGET_S,
        metavar="SECONDS",
        help=f"total CPU seconds of the command, parsing and the design included (default "
        f"{TIME_BUDGET_S:g}; 0: no limit); what is left when they are spent is reported "
        "unknown (exit 3) with the budget",
    )
    q.add_argument("--quiet", action="store_true", help="no progress on stderr")
    _budget_flag(q)
    q.set_defaults(func=cmd_verify)


def register(sub: argparse._SubParsersAction) -> None:
    _register_verify(sub)

    q = sub.add_parser("prove", help="machine-check the claims of the paper (proofs/)")
    q.add_argument("--json", action="store_true", help="print the report as JSON on stdout")
    q.add_argument("--thorough", action="store_true", help="more random instances")
    q.add_argument(
        "--wide",
        action="store_true",
        help="print the full table (default: cut to the terminal's width)",
    )
    q.set_defaults(func=cmd_prove)

    q = sub.add_parser("post", help="Post_i(l_i; configuration) of one agent (Definition 3.15)")
    q.add_argument("spec", nargs="?", help="the spec (optional with --store: the stored one)")
    q.add_argument("--agent", required=True, help="the agent id i")
    q.add_argument("--store", metavar="DIR", help="answer from a store built by table --store")
    add_trust_store(q)
    q.add_argument(
        "--cells",
        nargs="+",
        required=True,
        help="one multi-index per member of the m-neighbour set, e.g. 3,4 5,6",
    )
    q.add_argument("--json", action="store_true", help="print the report as JSON on stdout")
    q.set_defaults(func=cmd_post)
