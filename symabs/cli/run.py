"""``symabs run``: the main job on a spec (verify, build, reach, closed loop, report and
figures), a thin layer over :func:`symabs.apps.main_job.run_job`."""

from __future__ import annotations

import argparse
import math
import os
from pathlib import Path
from typing import Any

from ..core.errors import BadArgument, SpecError
from .commands import (
    _budget_flag,
    _check_agent_work,
    _check_falsifier,
    _check_integration,
    _grid_or_refusal,
    _limit,
)
from .network import add_trust_store, check_trust_flag, open_cli_store
from .output import check_out_dir, json_text, write_file
from .output import say as _say

__all__ = ["cmd_run", "register"]


def _check_run_steps(spec: Any, compare: bool, factor: float) -> None:
    """floor(horizon / dt) steps for the spec's design and, with the comparison, for the
    tool-chosen designs of m = 1 and the spec's m (as :func:`symabs.apps.main_job.run_job`)."""

    from ..core.errors import SymabsError
    from ..core.exact import fraction_str
    from ..spec.model import budget_refusal
    from ..theory.design import design

    if spec.scenario is None:  # the default scenario runs 4 steps
        return
    from ..apps.main_job import comparison_specs

    designs = [("the spec's design", spec)]
    if compare:
        designs += [(f"the tool-chosen design of m = {m}", s) for m, s in comparison_specs(spec)]
    limit, h = _limit("run_steps", factor), spec.scenario.horizon
    for name, s in designs:
        try:
            dt = design(s).dt
        except SymabsError:
            if s is spec:
                raise
            continue  # run reports a design the theorems cannot give
        steps = math.floor(h / dt)
        if steps > limit:
            raise budget_refusal(
                "scenario.horizon",
                fraction_str(h),
                f"simulating floor(horizon / dt) steps of {name} (dt = {fraction_str(dt)})",
                steps,
                limit,
                "steps",
                hint="raise it with --budget, or --no-compare",
            )


def _load_matplotlib() -> None:
    """Import the figures' library (about 0.5 s) while ``run``'s child works: the child that
    draws control.png is then forked with it loaded."""
    from ..plot import new_figure

    try:
        new_figure()
    except ImportError as exc:  # installed but broken
        raise BadArgument(
            "--out", None, f"symabs run draws figures: matplotlib does not import ({exc})"
        ) from None


def _control_figure(job: tuple) -> Path:
    """control.png of ``symabs run`` (a module-level function: it may run in a child)."""
    from ..plot import control_bounds_figure

    control_bounds_figure(*job)  # the Figure stays in the child: only the path comes back
    return Path(job[1])


def _figures(job: Any, out: Path) -> None:
    """figure.png and control.png of ``run``, two cores (control.png in a forked child when
    there is one); drawn under temporary names and renamed once both are complete, so a
    failure leaves neither."""
    from ..core.scheduling import Background
    from ..plot import section6_figure

    tmp = {name: out / f".{name}.partial.png" for name in ("figure", "control")}
    for path in tmp.values():  # left by a run killed while drawing
        path.unlink(missing_ok=True)
    second = Background(_control_figure, (job.certificate, tmp["control"]))
    try:
        section6_figure(job.panels, tmp["figure"])
        second.result()
        for name, path in tmp.items():
            os.replace(path, out / f"{name}.png")
    finally:
        second.cancel()
        for path in tmp.values():
            path.unlink(missing_ok=True)


def _quiet(text: str) -> None:
    """``run --quiet``: no stage lines on stderr (errors and the summary stay)."""


def _scenario_note(sc: Any) -> str:
    """What ``run`` simulates when the spec has no ``[scenario]``
    (:func:`symabs.apps.main_job.default_scenario`)."""
    from ..core.exact import fraction_str

    ids = list(sc.initial)
    shown = ", ".join(
        f"{i} = [{', '.join(f'{float(x):.4g}' for x in sc.initial[i])}]" for i in ids[:20]
    )
    more = f", ... ({len(ids):,} agents)" if len(ids) > 20 else ""
    return (
        "no [scenario] in the spec: run simulates the agents starting on a circle around the "
        f"workspace centre (a third of its smallest side), horizon {fraction_str(sc.horizon)}, "
        f"no exogenous agent, no plan agent; initial {shown}{more} (add a [scenario] section "
        "to choose: docs/spec.md)"
    )


def cmd_run(args: argparse.Namespace) -> int:
    """``symabs run``; a SIGTERM ends it with status 143 (:func:`symabs.cli.main.main` turns
    it into an exception), so that its children are ended and its temporary figures removed
    (``finally`` blocks run)."""
    import importlib.util

    from ..apps.main_job import run_job
    from ..spec.parse import load_spec

    say = _quiet if args.quiet else _say
    out = check_out_dir(args.out, files=("report.json", "figure.png", "control.png"))
    draw = getattr(args, "figures", "png") != "none"
    if draw and importlib.util.find_spec("matplotlib") is None:
        raise BadArgument(
            "--figures",
            args.figures,
            "symabs run draws figures: needs matplotlib (pip install 'symabs[plot]'), "
            "or --figures none",
        )
    spec = load_spec(args.spec)
    if spec.system is not None and spec.system.workspace is None:
        raise SpecError("system.workspace", None, "symabs run needs a workspace")
    spec.require("system", "bounds", "design", "dynamics")
    chosen = None
    if spec.scenario is None:  # run simulates a scenario of its own: say which
        from ..apps.main_job import default_scenario

        spec = default_scenario(spec)
        chosen = _scenario_note(spec.scenario)  # printed with the summary: not on a refusal
    _check_agent_work(spec, args.budget)
    _check_falsifier(spec, 16, 16, args.budget)
    from ..theory.design import design

    D = design(spec)
    _grid_or_refusal(D)
    _check_integration(D)
    _check_run_steps(spec, not args.no_compare, args.budget)
    store = None
    check_trust_flag(args)
    if args.store is not None:
        store = open_cli_store(args)
        store.check_spec(spec)
    job = run_job(
        spec,
        compare=not args.no_compare,
        force=args.force,
        progress=say,
        store=store,
        prepare=_load_matplotlib if draw else None,
    )
    out.mkdir(parents=True, exist_ok=True)
    job.report["spec"] = args.spec
    if chosen is not None:
        job.report["scenario_chosen_by_the_tool"] = chosen
    if job.panels and draw:
        _figures(job, out)
    else:  # no figures, or a report of verify only: earlier figures would not belong to it
        for name in ("figure.png", "control.png"):
            (out / name).unlink(missing_ok=True)
    write_file(out / "report.json", json_text(job.report))  # never through a planted symlink
    drawn = ", figure.png and control.png" if job.panels and draw else ""
    say(f"wrote {out / 'report.json'}{drawn}")
    if not job.panels:
        say("verification refuted an obligation: the report holds verify only")
    print("\n".join(([chosen] if chosen else []) + job.summary()))
    return int(job.exit_code)


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``run`` to the CLI."""
    q = sub.add_parser("run", help="the main job: verify, build, reach, closed loop, report")
    q.add_argument("spec", help="the spec file (TOML, docs/spec.md)")
    q.add_argument("--out", default="out", help="the output directory (default: out)")
    q.add_argument("--force", action="store_true", help="go on despite violated declared bounds")
    q.add_argument("--no-compare", action="store_true", help="skip the m = 1 / m comparison")
    q.add_argument("--store", metavar="DIR", help="read TS_i from a store (table --store)")
    add_trust_store(q)
    q.add_argument("--quiet", action="store_true", help="no stage lines on stderr")
    q.add_argument(
        "--figures",
        choices=("none", "png", "all"),
        default="png",
        help="png (default) and all: figure.png and control.png; none: the report only",
    )
    _budget_flag(q)
    q.set_defaults(func=cmd_run)
