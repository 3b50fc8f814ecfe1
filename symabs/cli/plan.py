"""CLI commands ``plan`` and ``study`` (registered by :mod:`symabs.cli.main`; thin over
:mod:`symabs.apps.planner` and :mod:`symabs.apps.study`)."""

from __future__ import annotations

import argparse
import functools
import math
import os
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from ..core.errors import BadArgument, SpecError
from .network import add_trust_store, check_trust_flag, open_cli_store
from .output import (
    budget_factor,
    fit_table,
    json_text,
    print_json,
    replace_file,
    say,
    write_file,
)

__all__ = ["register", "cmd_plan", "cmd_study", "parse_ms"]


#: ``plan``'s budgets (``--budget F`` multiplies each): steps of the plan (as ``run``'s
#: ``run_steps``), regions per agent (waypoints and the goal: one cost-to-go each per step),
#: and RK4 steps of the whole simulated closed loop (steps x --cl-steps x agents).
PLAN_BUDGETS = {"regions": 200, "closed_loop_rk4": 2_000_000}
MAX_CL_STEPS = 100_000  #: --cl-steps: RK4 steps of one simulated step
PLAN_FILES = ("plan.json", "plan.png", "plan.gif")


def cmd_plan(args: argparse.Namespace) -> int:
    """``symabs plan SPEC --out DIR``: plan.json and the figures of ``--figures`` (png:
    plan.png, all: plan.png and plan.gif); exit 0 reached, 1 proved infeasible or a
    simulated step that breaks v_max or misses its cell, 3 gave up, 2 bad input (nothing
    written); a failure while drawing after plan.json is written is an internal error
    (exit 4, :func:`symabs.cli.main.internal_error`), never a verdict."""
    from ..apps.planner import load_plan_spec, plan
    from ..certify.verify import verify
    from .output import check_out_dir

    out = check_out_dir(args.out)
    for name in PLAN_FILES:
        if os.path.lexists(out / name) and not (out / name).is_file():
            raise BadArgument("--out", args.out, f"{str(out / name)!r} exists and is not a file")
    if not 1 <= args.cl_steps <= MAX_CL_STEPS:
        raise BadArgument("--cl-steps", args.cl_steps, f"expected 1 <= N <= {MAX_CL_STEPS:,}")
    if args.horizon is not None and args.horizon < 1:
        raise BadArgument("--horizon", args.horizon, "expected a number of steps >= 1")
    check_trust_flag(args)
    if args.figures != "none":
        _need_matplotlib()
    t0 = time.perf_counter()
    spec, tasks = load_plan_spec(args.spec)
    steps = _check_plan_budget(spec, tasks, args)
    say("verifying the design (the plan rests on agent.i.planning)")
    cert = verify(spec, falsify=not args.no_falsify)
    kw: dict[str, Any] = {"cl_steps": args.cl_steps, "progress": say, "horizon": steps}
    if getattr(args, "store", None) is not None:
        st = open_cli_store(args)
        st.check_spec(spec)
        kw["abstractions"] = st.abstractions()
    res = plan(cert, tasks, **kw)
    out.mkdir(parents=True, exist_ok=True)
    js = res.to_json()
    write_file(out / "plan.json", json_text(js))
    written = ["plan.json", *_plan_figures(res, out, args.figures)]
    summary = {
        "status": js.get("status"),
        "exit_code": int(res.exit_code),
        "ok": js["ok"],
        "simulation_ok": js["simulation_ok"],
        "steps_taken": len(res.steps),
        "agents": js.get("agents"),
        "seconds": round(time.perf_counter() - t0, 2),
        "out": str(out),
        "written": written,
    }
    if args.json:
        print_json(summary)
    else:
        loop = "closed loop simulated" if res.steps else "before any step: no closed loop"
        on_ts = "" if res.simulation_ok else " on the abstractions TS_i, but NOT in the closed loop"
        print(
            f"plan: {summary['status']}{on_ts} in {summary['steps_taken']} steps "
            f"({loop}; wrote {out}/{', '.join(written)})"
        )
        if not res.simulation_ok:
            v = res.violations()
            print(
                f"plan: VIOLATED (simulation): over v_max = {res.design.constants.vmax}: "
                f"{ {i: round(x, 4) for i, x in v['over_vmax'].items()} }; "
                f"steps with agents outside their chosen cells: {v['missed']}"
            )
    return int(res.exit_code)


def _check_plan_budget(spec: Any, tasks: Any, args: argparse.Namespace) -> int:
    """The plan's number of steps (``--horizon``, else floor(scenario.horizon / dt)),
    refused over the budgets before any work (docs/spec.md "Limits and budgets")."""
    from ..core.exact import fraction_str
    from ..spec.model import budget_refusal
    from ..theory.design import design
    from .commands import _limit

    factor = args.budget
    if spec.scenario is None:
        raise SpecError("[scenario]", None, "planning needs [scenario] initial and a horizon")
    dt = design(spec).dt
    if args.horizon is None:
        field, value = "scenario.horizon", fraction_str(spec.scenario.horizon)
        steps = max(1, math.floor(spec.scenario.horizon / dt))
    else:
        field, value, steps = "--horizon", args.horizon, args.horizon
    limit = _limit("run_steps", factor)
    hint = "raise it with --budget F"
    if steps > limit:
        what = f"planning {'floor(horizon / dt) ' if args.horizon is None else ''}steps"
        raise budget_refusal(field, value, what, steps, limit, "steps", hint=hint)
    cap = max(1, int(PLAN_BUDGETS["regions"] * factor))
    for i, task in tasks.agents.items():
        if len(task.regions) > cap:
            what = f"agent {i}'s waypoints and goal (one cost-to-go each, every step)"
            raise budget_refusal(
                f"tasks.{i}.waypoints",
                len(task.waypoints),
                what,
                len(task.regions),
                cap,
                "regions",
                hint=hint,
            )
    rk4 = steps * args.cl_steps * len(spec.agents)
    cap = max(1, int(PLAN_BUDGETS["closed_loop_rk4"] * factor))
    if rk4 > cap:
        what = f"the closed loop ({steps:,} steps x --cl-steps x {len(spec.agents)} agents)"
        raise budget_refusal("--cl-steps", args.cl_steps, what, rk4, cap, "RK4 steps", hint=hint)
    return steps


FIGURES = ("none", "png", "all")  #: ``--figures`` of run and plan (default png)


def _need_matplotlib() -> None:
    """``--figures png|all`` needs matplotlib: checked before any work."""
    import importlib.util

    if importlib.util.find_spec("matplotlib") is None:
        raise BadArgument(
            "--figures", "png", "needs matplotlib (pip install 'symabs[plot]'), or --figures none"
        )


def _plan_figures(res: Any, out: Any, which: str) -> list[str]:
    """plan.png (``png``, ``all``) and plan.gif (``all``), each drawn under a new private
    name and renamed when complete (:func:`symabs.cli.output.replace_file`: never through a
    planted symlink); the names written.  Figures of an earlier plan that this one does not
    draw are removed (they would not belong to it).  A failure here comes after the work
    and says so (main turns it into exit 4, never a verdict)."""
    wanted = {"none": [], "png": ["plan.png"], "all": ["plan.png", "plan.gif"]}[which]
    for name in ("plan.png", "plan.gif"):
        if name not in wanted:
            (out / name).unlink(missing_ok=True)
    if not wanted:
        return []
    from ..plot import plan_animation, plan_figure

    draw: dict[str, Callable[[Any, Path], Any]] = {
        "plan.png": plan_figure,
        "plan.gif": plan_animation,
    }
    try:
        for name in wanted:
            replace_file(out / name, functools.partial(draw[name], res))
    except Exception as exc:
        exc.add_note(
            f"after the work: {out / 'plan.json'} is written (status {res.status.value}, "
            f"exit code {int(res.exit_code)}); drawing the figures failed"
        )
        raise
    return wanted


def parse_ms(text: str) -> list[int]:
    """``--m 1..4`` or ``--m 1,2,4``: distinct degrees 1 <= m <= 16, in the order given."""
    shape = f"expected a range like 1..4 or a list 1,2,4; got {text!r}"
    try:
        if ".." in text:
            a, b = (int(x) for x in text.split("..", 1))
            if a > b:
                raise argparse.ArgumentTypeError(
                    f"the range {a}..{b} is empty ({a} > {b}); got {text!r}"
                )
            ms = list(range(a, b + 1))
        else:
            items = [x.strip() for x in text.split(",")]
            if not text.strip() or any(x == "" for x in items):
                raise argparse.ArgumentTypeError(shape)
            ms = [int(x) for x in items]
    except ValueError:
        raise argparse.ArgumentTypeError(shape) from None
    if any(not 1 <= m <= 16 for m in ms):
        raise argparse.ArgumentTypeError(f"each m must be in 1..16; got {text!r}")
    if len(set(ms)) < len(ms):
        twice = next(m for m in ms if ms.count(m) > 1)
        raise argparse.ArgumentTypeError(f"m = {twice} is given twice; got {text!r}")
    return ms


def cmd_study(args: argparse.Namespace) -> int:
    """``symabs study SPEC --m 1..4``: the degree-m trade-off as a table, JSON or a plot."""
    from ..apps.study import HEADER, study
    from ..spec.parse import load_spec
    from .commands import check_plot_file

    check_plot_file("--plot", args.plot)  # before any work
    spec = load_spec(args.spec)
    spec.require("bounds", "design")
    if args.workers is not None and not 1 <= args.workers <= 256:
        raise BadArgument("--workers", args.workers, "expected 1 <= N <= 256")
    if args.workers is not None and args.scheduler is not None:
        raise BadArgument("--workers", args.workers, "give --workers or --scheduler, not both")
    _check_study_points(args)
    res = study(
        spec,
        args.m,
        build=not args.no_build,
        progress=None if args.quiet else say,
        lambda_low=args.lambda_low,
        lambda_high=args.lambda_high,
        dmax=args.dmax,
        workers=args.workers,
        scheduler=args.scheduler,
        budget=args.budget,
    )
    if args.plot:
        from ..plot import study_figure

        try:
            study_figure(res, args.plot)
        except OSError as exc:  # checked before the work; the file system may still refuse
            why = f"cannot write ({exc.strerror or exc})"
            raise BadArgument("--plot", args.plot, why) from None
    if args.json:
        print_json(res.to_json())
    else:
        print(fit_table(res.table_rows(), HEADER, wide=args.wide))
        for r in res.rows:
            if r.get("shared_pattern_tables"):
                print(
                    f"{_point(r)}: agents sharing one pattern table: {r['shared_pattern_tables']}"
                )
            if "error" in r:
                print(f"{_point(r)}: no design: {r['error']}")
            if not args.no_build:
                _print_refused(r)
    return 0


MAX_STUDY_POINTS = 64  #: design points of one study (m x swept values), times --budget F


def _check_study_points(args: argparse.Namespace) -> None:
    """The sweep's design points (the product of the swept lists) within the budget, before
    any work: each point designs, and builds its tables unless --no-build."""
    from ..spec.model import budget_refusal

    sizes = {"--m": len(args.m)}
    for flag in ("lambda_low", "lambda_high", "dmax"):
        vals = getattr(args, flag)
        if vals:
            sizes[f"--{flag.replace('_', '-')}"] = len(vals)
    points = math.prod(sizes.values())
    cap = max(1, int(MAX_STUDY_POINTS * args.budget))
    if points > cap:
        largest = max(sizes, key=lambda k: sizes[k])
        what = "the sweep (" + " x ".join(f"{n} {f}" for f, n in sizes.items()) + ")"
        raise budget_refusal(
            largest,
            sizes[largest],
            what,
            points,
            cap,
            "design points",
            hint="raise it with --budget F",
        )


def _print_refused(row: dict[str, Any]) -> None:
    """The agents of one m whose table the study did not build, one line per reason kind
    (the full reasons are in ``--json``, per agent, as ``refused``)."""
    over = [i for i, a in row.get("agents", {}).items() if a.get("over_study_budget")]
    if over:
        print(f"{_point(row)}: not built, over the study's budget (--budget F): agents {over}")
    for i, a in row.get("agents", {}).items():
        why = a.get("refused", "")
        if why and i not in over:
            print(f"{_point(row)}: agent {i} not built: {why}")


def _point(row: dict[str, Any]) -> str:
    """A design point's name in the lines under the table: m and the swept values."""
    return f"m = {row['m']}" + "".join(f", {k} = {v}" for k, v in row.get("swept", {}).items())


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``plan`` and ``study`` to the CLI."""
    q = sub.add_parser("plan", help="goal-reaching plans on the abstractions, in closed loop")
    q.add_argument("spec", help="the spec file (TOML, docs/spec.md)")
    q.add_argument("--out", default="out", help="the output directory (default: out)")
    q.add_argument("--json", action="store_true", help="print the report as JSON on stdout")
    q.add_argument("--horizon", type=int, default=None, help="most steps (default: the tasks')")
    q.add_argument("--cl-steps", type=int, default=64, help="RK4 steps of the closed loop")
    q.add_argument("--no-falsify", action="store_true", help="verify without the falsifier")
    q.add_argument("--store", metavar="DIR", help="read TS_i from a store (table --store)")
    add_trust_store(q)
    q.add_argument(
        "--budget",
        type=budget_factor,
        default=1.0,
        metavar="F",
        help="multiply the plan's budgets (400 steps, 200 regions per agent, 2e6 RK4 steps "
        "of the closed loop) by F",
    )
    q.add_argument(
        "--figures",
        choices=FIGURES,
        default="png",
        help="png: plan.png (default); all: also the animation plan.gif; none: no figures",
    )
    q.set_defaults(func=cmd_plan)

    q = sub.add_parser("study", help="the degree-m trade-off: designs and sizes for each m")
    q.add_argument("spec", help="the spec file (TOML, docs/spec.md)")
    q.add_argument("--m", type=parse_ms, default=[1, 2, 3, 4], help="e.g. 1..4 or 1,2")
    q.add_argument("--json", action="store_true", help="print the report as JSON on stdout")
    q.add_argument("--plot", metavar="FILE", help="draw the design and build costs per m")
    q.add_argument("--no-build", action="store_true", help="sizes only, no tables")
    q.add_argument("--quiet", action="store_true", help="no progress on stderr")
    q.add_argument(
        "--wide",
        action="store_true",
        help="print the full table (default: cut to the terminal's width)",
    )

    q.add_argument(
        "--budget",
        type=budget_factor,
        default=1.0,
        metavar="F",
        help="multiply the study's budget (200,000 offset patterns per table) and the "
        "engine's time limit by F",
    )
    for flag, what in (
        ("--lambda-low", "lambda_low"),
        ("--lambda-high", "lambda_high"),
        ("--dmax", "d_max (default: tool-chosen)"),
    ):
        q.add_argument(flag, type=_rationals(flag), help=f"sweep {what}, e.g. 2/5,1/2")
    q.add_argument("--workers", type=int, help="each design point a task on Dask's process pool")
    q.add_argument("--scheduler", metavar="ADDRESS", help="... or on a distributed cluster")
    q.set_defaults(func=cmd_study)


def _rationals(flag: str):
    """A comma-separated list of exact rationals (``2/5,0.5``), never evaluated."""

    def parse(text: str) -> list:
        from ..core.errors import SpecError
        from ..core.exact import to_fraction

        items = [x.strip() for x in text.split(",")]
        if not text.strip() or any(x == "" for x in items) or len(items) > 64:
            raise argparse.ArgumentTypeError(
                f"expected 1 to 64 comma-separated values like 2/5,1/2; got {text!r}"
            )
        try:
            vals = [to_fraction(x, flag) for x in items]
        except SpecError as exc:
            raise argparse.ArgumentTypeError(f"{exc.problem}; got {exc.value!r}") from None
        for v in vals:  # the hypotheses, before any work (zeta:and:lambdas, dmax > 0)
            bad = not 0 < v if flag == "--dmax" else not 0 <= v < 1
            if bad:
                need = "d_max > 0" if flag == "--dmax" else "0 <= lambda < 1 (zeta:and:lambdas)"
                raise argparse.ArgumentTypeError(f"expected {need}; got {text!r}")
        twice = [v for k, v in enumerate(vals) if v in vals[:k]]
        if twice:
            raise argparse.ArgumentTypeError(f"{twice[0]} is given twice; got {text!r}")
        return vals

    return parse
