"""``symabs table SPEC --agent i --export DIR --format scs-game`` (called by
:func:`symabs.cli.table.cmd_table`; thin over :mod:`symabs.synthesis.scs_game`)."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..core.errors import BadArgument, SpecError, UnknownAgent
from .output import print_json

__all__ = ["table_scs_game"]


def table_scs_game(args: argparse.Namespace) -> int:
    """``symabs table SPEC --agent i --export DIR --format scs-game``: the robust game of
    agent i's task in SCOTS v0.2's files (tf.scs, game.json); the design is not verified
    here (the game's premises are listed in game.json)."""
    from ..apps.bulk_io import decimal_lines
    from ..apps.planner import load_plan_spec
    from ..engine.pattern_table import TIME_LIMIT_S
    from ..engine.transys import AgentAbstraction
    from ..synthesis.contracts import spec_regions
    from ..synthesis.game import GAME_MEMORY
    from ..synthesis.problem import robust_game
    from ..synthesis.scs_game import write_scs_game
    from ..theory.design import design

    if args.agent is None:
        raise BadArgument("--agent", None, "required with --format scs-game")
    if args.export is None:
        raise BadArgument("--export", None, "required with --format scs-game (a directory)")
    out = Path(args.export)
    if out.exists() and not out.is_dir():
        raise BadArgument("--export", args.export, "with --format scs-game: a directory")
    try:
        spec, tasks = load_plan_spec(args.spec)
    except SpecError as exc:
        if exc.field != "[tasks]":
            raise
        raise SpecError(
            "[tasks]",
            None,
            f"--format scs-game exports agent {args.agent}'s robust game for its task: the "
            "spec has no [tasks] section (docs/synthesis.md)",
        ) from None
    D = design(spec)
    if args.agent not in tasks.agents:
        raise UnknownAgent("--agent", args.agent, list(tasks.agents))
    regions = spec_regions(tasks, AgentAbstraction(D, args.agent))  # contract = REGION
    game = robust_game(D, tasks, args.agent, regions=regions)
    files = write_scs_game(
        out,
        game,
        memory_limit=int(GAME_MEMORY * args.budget),
        time_limit_s=TIME_LIMIT_S * args.budget,
        encode=decimal_lines,
    )
    info = {
        "agent": args.agent,
        "configurations": game.n_states,
        "automaton_states": game.automaton.n_states,
        "files": {k: str(v) for k, v in files.items()},
    }
    if args.json:
        print_json(info)
    else:
        print(
            f"scs-game of agent {args.agent}: {game.n_states:,} configurations x "
            f"{game.automaton.n_states} automaton states; wrote {files['transitions']}, {files['game']}"
        )
    return 0
