"""CLI commands ``synthesize`` and ``simulate`` (registered by :mod:`symabs.cli.main`; thin
over :mod:`symabs.synthesis.synthesize` and :mod:`symabs.apps.synthesis_loop`).

Exit codes: 0 every task won from the initial configuration (simulate: no violation and
every task met in the run), 1 proved lost or a violation in the simulated closed loop
(simulate: a violation or a task not met), 3
unknown (a budget stopped it), 2 bad input (nothing written)."""

from __future__ import annotations

import argparse
import hashlib
import os
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..core.errors import BadArgument, SpecError
from .output import json_text, print_json, say

if TYPE_CHECKING:  # the library loads when a command runs
    from ..apps.synthesis_loop import SimulationResult

__all__ = ["register", "cmd_synthesize", "cmd_simulate", "spec_digest"]


def spec_digest(path: str) -> str:
    """The sha256 of the spec file's bytes (a controller is for one spec)."""
    try:
        return hashlib.sha256(Path(path).read_bytes()).hexdigest()
    except OSError as exc:
        raise SpecError("spec", path, f"cannot read the file ({exc.strerror})") from None


def _write(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def _load(args):
    from ..apps.planner import load_plan_spec
    from ..certify.verify import verify

    spec, tasks = load_plan_spec(args.spec)
    say("verifying the design (synthesis rests on agent.i.planning and agent.i.control)")
    return spec, tasks, verify(spec, falsify=not args.no_falsify)


def cmd_synthesize(args: argparse.Namespace) -> int:
    """``symabs synthesize SPEC --out DIR``: controller.npz/.json, synthesis.json, winning.png."""
    from ..spec.tasks import SynthesisMode
    from ..synthesis.controller import save_controllers
    from ..synthesis.synthesize import synthesize
    from .output import check_out_dir

    out = check_out_dir(args.out)
    if args.horizon is not None and args.horizon < 1:
        raise BadArgument("--horizon", args.horizon, "expected a number of steps >= 1")
    t0 = time.perf_counter()
    sha = spec_digest(args.spec)
    spec, tasks, cert = _load(args)
    res = synthesize(
        cert,
        tasks,
        SynthesisMode(args.mode),
        agents=args.agent or None,
        horizon=args.horizon,
        adversarial=args.exogenous == "adversarial",
        spec_sha256=sha,
        progress=say,
    )
    out.mkdir(parents=True, exist_ok=True)
    js = res.to_json()
    save_controllers(out, res.header, res.controllers)
    _write(out / "synthesis.json", json_text(js) + "\n")
    wrote = ["controller.npz", "controller.json", "synthesis.json"]
    loop = _closed_loop(args, cert, tasks, res, out, wrote)
    _figures(args, spec, cert, tasks, res, loop, out, wrote)
    # the verdict counts every violation the run saw: a simulated v_max breach or a missed
    # cell of the one closed-loop run makes it 1 whatever the games say (as `run` does)
    code = 1 if loop is not None and loop.violations else int(res.exit_code)
    if args.json:
        print_json(_summary(js, loop, code, round(time.perf_counter() - t0, 2), out, wrote))
    else:
        _print_synthesis(js, loop, out, wrote)
    return code


def _closed_loop(args, cert, tasks, res, out: Path, wrote: list[str]) -> SimulationResult | None:
    """One run of the closed loop (a simulation) into closed_loop.json, unless there is no
    controller or ``--no-simulate``."""
    if not res.controllers or args.no_simulate:
        return None
    from ..apps.synthesis_loop import simulate

    say("simulating one run of the closed loop (the hybrid laws, neighbours planned)")
    loop = simulate(cert, tasks, res.header, res.controllers, progress=say)
    _write(out / "closed_loop.json", json_text(loop.to_json()) + "\n")
    wrote.append("closed_loop.json")
    return loop


def _figures(args, spec, cert, tasks, res, loop, out: Path, wrote: list[str]) -> None:
    """winning.png (``--figures`` not none), closed_loop.png (``--figures all``, a run)."""
    figures = "none" if args.no_plot else args.figures
    if figures == "none":
        return
    from .. import plot

    initial = spec.scenario.initial if spec.scenario is not None else None
    grid = cert.design.grid
    plot.winning_figure(res, grid, out / "winning.png", tasks=tasks, initial=initial)
    wrote.append("winning.png")
    if figures == "all" and loop is not None:
        plot.closed_loop_figure(loop, grid, out / "closed_loop.png", initial=initial)
        wrote.append("closed_loop.png")


_AGENT_KEYS = ("mode", "mode_why", "status", "winning_from_initial", "reason", "rests_on")


def _summary(
    js: dict[str, Any],
    loop: SimulationResult | None,
    code: int,
    seconds: float,
    out: Path,
    wrote: list[str],
) -> dict[str, Any]:
    """The ``--json`` summary of ``synthesize``: verdicts per agent, the closed loop's."""
    closed = None
    if loop is not None:
        closed = {
            "status": loop.status.value,
            "violations": loop.violations,
            "outside_winning": loop.outside_winning,
            "stopped": loop.stopped,
            "method": "simulation",
        }
    return {
        "status": js["status"],
        "exit_code": code,
        "agents": {a: {k: s[k] for k in _AGENT_KEYS} for a, s in js["agents"].items()},
        "closed_loop": closed,
        "seconds": seconds,
        "out": str(out),
        "wrote": wrote,
    }


def _print_synthesis(
    js: dict[str, Any], loop: SimulationResult | None, out: Path, wrote: list[str]
) -> None:
    """The text summary of ``synthesize``: per agent its verdict, the closed loop's."""
    status = {o["id"]: o["status"] for o in js["obligations"]}
    for a, s in js["agents"].items():
        win = {True: "wins", False: "loses", None: "unknown"}[s["winning_from_initial"]]
        weak = [
            f"{p} {status[p]}"
            for p in s["rests_on"]
            if p in status and p != f"synthesis.{a}" and status[p] not in ("proved", "passed")
        ]
        print(
            f"agent {a}: {s['objective']} ({s['mode']}): {win} from the initial configuration"
            f" -> {s['status']}"
            + (f"; {s['reason']}" if s["reason"] and not s["winning_from_initial"] else "")
            + (f" (rests on {', '.join(weak)})" if weak and s["winning_from_initial"] else "")
            + _contract_note(s.get("contract"))
        )
    if loop is not None:
        print(
            f"closed loop (one simulated run): {loop.status.value}, {loop.violations} violations"
            + (" -> VIOLATED (simulation): exit 1" if loop.violations else "")
        )
    print(
        f"synthesize: {js['status']} (rests on synthesis.composition); wrote {out}/{', '.join(wrote)}"
    )


def _contract_note(c: dict[str, Any] | None) -> str:
    """The contract round of an agent, as the summary line says it (docs/synthesis.md)."""
    if c and c.get("ignored"):
        return f" [{c['ignored']}]"
    if not c or not c.get("round"):
        return ""
    reg = c.get("region")
    keeps = f": keeps to {reg['cells']} cells ({reg['source']})" if reg else ""
    return f" [contract round '{c['round']}'{keeps}; assumes {sorted(c['assumes'])}]"


def cmd_simulate(args: argparse.Namespace) -> int:
    """``symabs simulate SPEC --controller DIR``: the closed loop with the controllers."""
    from ..apps.synthesis_loop import simulate
    from ..synthesis.controller import load_controllers

    if args.steps is not None and not 1 <= args.steps <= 10_000:
        raise BadArgument("--steps", args.steps, "expected 1 <= steps <= 10000")
    if args.seed < 0:
        raise BadArgument("--seed", args.seed, "expected a seed >= 0")
    sha = spec_digest(args.spec)
    head, ctrls = load_controllers(args.controller, sha)
    spec, tasks, cert = _load(args)
    res = simulate(
        cert,
        tasks,
        head,
        ctrls,
        neighbours=args.neighbours,
        steps=args.steps,
        seed=args.seed,
        progress=say,
    )
    js = res.to_json()
    if args.out is not None:
        from .output import check_out_dir

        out = check_out_dir(args.out)
        out.mkdir(parents=True, exist_ok=True)
        _write(out / "simulation.json", json_text(js) + "\n")
    if args.json:
        print_json({k: v for k, v in js.items() if k != "steps"})
    else:
        for a, s in js["agents"].items():
            rounds = f", {s['rounds']} rounds" if "rounds" in s else ""
            print(
                f"agent {a}: {s['objective']}: {'met' if s['met'] else 'NOT met'} in the run "
                f"({s['violations']} violations{rounds}, {s['outside_winning']} steps outside "
                "the winning domain)"
            )
        print(
            f"simulate: {js['status']} over {js['steps_taken']} of {js['steps_asked']} steps "
            f"(a simulation; {js['violations']} violations, {js['outside_winning']} steps "
            "outside a winning domain)" + (f"; stopped: {js['stopped']}" if js["stopped"] else "")
        )
    return int(res.exit_code)


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``synthesize`` and ``simulate`` to the CLI."""
    q = sub.add_parser("synthesize", help="per-agent controllers for the [tasks] objectives")
    q.add_argument("spec", help="the spec file (TOML, docs/spec.md) with a [tasks] table")
    q.add_argument("--out", default="out", help="the output directory (default: out)")
    q.add_argument("--agent", action="append", metavar="ID", help="only these agents (repeatable)")
    q.add_argument(
        "--mode",
        choices=("auto", "robust", "cooperative"),
        default="auto",
        help='how each controller is synthesised (docs/synthesis.md "Modes"; default auto)',
    )
    q.add_argument(
        "--exogenous",
        choices=("prescribed", "adversarial"),
        default="prescribed",
        help="how exogenous members move in robust games",
    )
    q.add_argument(
        "--horizon", type=int, help="steps of cooperative plans (default: the scenario's)"
    )
    q.add_argument("--json", action="store_true", help="print the summary as JSON on stdout")
    q.add_argument(
        "--figures",
        choices=("none", "png", "all"),
        default="png",
        help="none; png: winning.png (the default); all: also closed_loop.png (the simulated run)",
    )
    q.add_argument("--no-plot", action="store_true", help="the same as --figures none")
    q.add_argument("--no-simulate", action="store_true", help="no closed_loop.json")
    q.add_argument(
        "--no-falsify", action="store_true", help="verify the design without the falsifier"
    )
    q.set_defaults(func=cmd_synthesize)

    q = sub.add_parser("simulate", help="replay synthesised controllers in closed loop")
    q.add_argument("spec", help="the spec file (TOML, docs/spec.md) with a [tasks] table")
    q.add_argument(
        "--controller", required=True, metavar="DIR", help="the directory synthesize wrote"
    )
    q.add_argument(
        "--neighbours",
        choices=("random", "adversarial", "planned"),
        default="planned",
        help="how the agents without a controller move (default: planned)",
    )
    q.add_argument(
        "--steps", type=int, help="steps to simulate, 1..10000 (default: the controller's horizon)"
    )
    q.add_argument("--seed", type=int, default=0, help="seed of the random neighbours (>= 0)")
    q.add_argument("--out", metavar="DIR", help="write simulation.json there")
    q.add_argument("--json", action="store_true", help="print the summary as JSON on stdout")
    q.add_argument(
        "--no-falsify", action="store_true", help="verify the design without the falsifier"
    )
    q.set_defaults(func=cmd_simulate)
