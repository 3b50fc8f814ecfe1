"""CLI commands ``verify``, ``prove``, ``post`` and ``run`` (registered by :mod:`symabs.cli`)."""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path
from typing import Any

from .cli import _print_json
from .errors import SpecError

__all__ = ["register"]


def _say(msg: str) -> None:
    sys.stderr.write(f"[symabs] {msg}\n")
    sys.stderr.flush()


def _obligation_table(obls: list[dict[str, Any]]) -> str:
    from .cli import _table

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
        from .cli import _table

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
            raise SpecError("--cells", it, 'expected comma-separated integers like "3,4"') from None
    return out


def cmd_post(args: argparse.Namespace) -> int:
    from .certificates import design
    from .spec import load_spec
    from .transys import AgentAbstraction

    spec = load_spec(args.spec)
    spec.check_hypotheses()
    D = design(spec)
    ab = AgentAbstraction(D, args.agent)
    res = ab.post(_parse_cells(args.cells))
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
    from .certificates import design
    from .spec import load_spec
    from .transys import AgentAbstraction

    spec = load_spec(args.spec)
    spec.check_hypotheses()
    D = design(spec)
    ab = AgentAbstraction(D, args.agent)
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
        Path(args.export).write_text(json.dumps({**info, "explicit": rows}) + "\n")
    if args.json:
        _print_json(info)
    else:
        print(
            f"TS_{args.agent}: {info['configurations']:,} configurations, "
            f"{info['transitions']:,} transitions ({info['dropped_outside_workspace']:,} "
            f"successors outside the workspace dropped), {info['bytes_per_configuration']:g} "
            f"bytes/configuration, {info['seconds']} s"
        )
    return 0


def _variant(spec, **changes):  # noqa: ANN001, ANN003, ANN202
    return dataclasses.replace(spec, design=dataclasses.replace(spec.design, **changes))


def _default_scenario(spec):  # noqa: ANN001, ANN202
    import math
    from fractions import Fraction

    from .spec import Scenario

    ws = spec.system.workspace
    c = [(a + b) / 2 for a, b in ws]
    rad = min(b - a for a, b in ws) / 3
    init = {}
    for k, i in enumerate(spec.agents):
        ang = 2 * math.pi * k / len(spec.agents)
        p = [c[0] + rad * Fraction(math.cos(ang)).limit_denominator(100)]
        if len(ws) > 1:
            p.append(c[1] + rad * Fraction(math.sin(ang)).limit_denominator(100))
        p += c[2:]
        init[i] = tuple(p)
    return dataclasses.replace(
        spec, scenario=Scenario(init, 4 * spec.design.dt if spec.design.dt else Fraction(1))
    )


def _areas(D, result) -> dict[str, float]:  # noqa: ANN001
    """Reachable volume per agent: cells x cell volume (comparable across grids)."""
    import math

    vol = float(math.prod(D.grid.h))
    return {i: round(c * vol, 4) for i, c in result.to_json()["reachable_cells"].items()}


def cmd_run(args: argparse.Namespace) -> int:
    from .certificates import design, verify
    from .dynamics import check_bounds
    from .plot import control_bounds_figure, section6_figure
    from .reach import run_scenario
    from .spec import load_spec
    from .transys import AgentAbstraction

    t0 = time.perf_counter()
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise SpecError("--out", args.out, "exists and is not a directory")
    spec = load_spec(args.spec)
    spec.require("system", "bounds", "design", "dynamics")
    if spec.system.workspace is None:
        raise SpecError("system.workspace", None, "symabs run needs a workspace")
    if spec.scenario is None:
        spec = _default_scenario(spec)
    _say("checking the declared bounds M, L1, L2 against the dynamics (sampling)")
    bc = check_bounds(spec)
    if not args.force:
        bc.raise_if_violated()
    _say("verifying the design (symabs verify)")
    cert = verify(spec)
    report: dict[str, Any] = {
        "spec": args.spec,
        "verify": cert.to_json(),
        "bounds_check": bc.to_json(),
    }
    if cert.exit_code == 1 and not args.force:
        out.mkdir(parents=True, exist_ok=True)
        report["ok"] = False
        (out / "report.json").write_text(json.dumps(report, indent=2, default=str))
        _say(f"verification refuted an obligation; wrote {out / 'report.json'} only")
        return 1
    D = cert.design
    _say(f"building the per-agent abstractions on a {D.grid.counts} grid")
    abstractions = {i: AgentAbstraction(D, i) for i in spec.agents}
    report["abstractions"] = {
        i: {
            "order": list(ab.order),
            "configurations": ab.n_configurations(),
            "r": str(ab.r_lower),
            "eps": ab.eps,
            "radius": ab.radius,
            "rk4_steps": ab.steps,
            "translation_invariant": ab.ref.translation_invariant,
        }
        for i, ab in abstractions.items()
    }
    _say("reachability and closed loop (Section 6 scenario)")
    main = run_scenario(D, abstractions, progress=_say)
    panels = [(f"m = {spec.design.m} (spec)", main)]
    comparison = [
        {
            "design": f"m = {spec.design.m} (spec)",
            "theorem": D.theorem,
            "dt": str(D.dt),
            "dmax": str(D.dmax),
            "grid": list(D.grid.counts),
            "reachable_cells": main.to_json()["reachable_cells"],
            "reachable_area": _areas(D, main),
        }
    ]
    if not args.no_compare:
        for m in sorted({1, spec.design.m} - {spec.design.m} | {spec.design.m}):
            var = _variant(spec, m=m, dt=None, dmax=None)
            try:
                Dv = design(var)
            except Exception as exc:  # a design the theorem cannot give
                comparison.append({"design": f"m = {m} (chosen)", "error": str(exc)})
                continue
            _say(f"comparison: m = {m}, tool-chosen dt = {Dv.dt}, d_max = {Dv.dmax}")
            abv = {i: AgentAbstraction(Dv, i) for i in var.agents}
            rv = run_scenario(Dv, abv)
            panels.append((f"m = {m} (tool-chosen dt, d_max)", rv))
            comparison.append(
                {
                    "design": f"m = {m} (chosen)",
                    "theorem": Dv.theorem,
                    "dt": str(Dv.dt),
                    "dmax": str(Dv.dmax),
                    "grid": list(Dv.grid.counts),
                    "reachable_cells": rv.to_json()["reachable_cells"],
                    "reachable_area": _areas(Dv, rv),
                }
            )
    sj = main.to_json()
    report.update(
        {
            "ok": cert.ok and bool(sj["closed_loop"]["all_landed"]),
            "reachable_cells": sj["reachable_cells"],
            "closed_loop": {
                "max_abs_v": sj["closed_loop"]["max_abs_v"],
                "landed": sj["closed_loop"]["landed"],
                "all_landed": sj["closed_loop"]["all_landed"],
                "v_max": str(spec.bounds.vmax),
                "all_within_vmax": all(
                    v <= float(spec.bounds.vmax) for v in sj["closed_loop"]["max_abs_v"].values()
                ),
            },
            "scenario": sj,
            "comparison": comparison,
            "seconds": round(time.perf_counter() - t0, 2),
        }
    )
    out.mkdir(parents=True, exist_ok=True)
    section6_figure(panels, out / "figure.png")
    control_bounds_figure(cert, out / "control.png")
    (out / "report.json").write_text(json.dumps(report, indent=2, default=str))
    _say(f"wrote {out / 'report.json'}, {out / 'figure.png'} and {out / 'control.png'}")
    cl = report["closed_loop"]
    print(
        f"verify: {'ok' if cert.ok else 'NOT ok'} (Theorem {D.theorem}, dt = {D.dt}, "
        f"d_max = {D.dmax}); reachable cells {report['reachable_cells']}; closed loop: all "
        f"landed = {cl['all_landed']}, max |v_i| = "
        f"{ {i: round(v, 4) for i, v in cl['max_abs_v'].items()} } <= v_max = {cl['v_max']}"
    )
    for c in comparison:
        print(
            f"  {c['design']}: "
            + (
                c.get("error")
                or f"dt = {c['dt']}, d_max = {c['dmax']}, grid {c['grid']}, "
                f"reachable cells {c['reachable_cells']}, area {c['reachable_area']}"
            )
        )
    return 0 if report["ok"] else 1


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
