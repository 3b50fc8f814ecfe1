"""CLI commands for networks at scale: ``generate`` (registered by :mod:`symabs.cli.main`; thin
over :mod:`symabs.spec.generate`)."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..core.errors import BadArgument, ResourceRefusal, agents_named
from .output import Progress, budget_factor, print_json, say

__all__ = [
    "register",
    "cmd_generate",
    "table_into_store",
    "store_abstraction",
    "add_trust_store",
    "open_cli_store",
    "check_trust_flag",
    "MAX_GENERATE_AGENTS",
    "MAX_GENERATE_EDGES",
]

MAX_GENERATE_AGENTS = 2_000_000  #: ``generate rgg --agents`` (about 1 GiB of work at the top)
MAX_RING_AGENTS = 10_000  #: ``generate ring`` writes an explicit [agents] table (< 1 MiB)
#: ``generate rgg``: N x mean degree (about 64 bytes of work each: 2e7 is about 1.3 GiB, 20 s)
MAX_GENERATE_EDGES = 20_000_000


def _out_file(text: str) -> Path:
    p = Path(text)
    if p.suffix != ".toml":
        raise BadArgument("--out", text, "expected a .toml file name")
    if p.exists() and not p.is_file():
        raise BadArgument("--out", text, "exists and is not a regular file")
    if not p.parent.is_dir():
        what = "is not a directory" if p.parent.exists() else "does not exist"
        raise BadArgument("--out", text, f"its directory {what}")
    npz = p.with_suffix(".npz")
    if npz.exists() and not npz.is_file():
        raise BadArgument("--out", text, f"{npz} exists and is not a regular file")
    return p


def cmd_generate(args: argparse.Namespace) -> int:
    """``symabs generate rgg|ring --agents N --out FILE.toml``: write a network spec."""
    from ..spec.generate import random_geometric, ring, write_network

    out = _out_file(args.out)
    _check_generate(args)
    if args.kind == "rgg":
        text, arrays = random_geometric(args.agents, degree=args.degree, m=args.m, seed=args.seed)
    else:
        text = ring(
            args.agents, m=args.m, heterogeneous=not args.homogeneous, half_width=args.half_width
        )
        arrays = None
    try:
        files = write_network(out, text, arrays)
    except ValueError as exc:  # a name a TOML string cannot hold
        raise BadArgument("--out", args.out, str(exc)) from None
    except OSError as exc:
        raise BadArgument("--out", args.out, f"cannot write ({exc.strerror or exc})") from None
    js = {"kind": args.kind, "agents": args.agents, "m": args.m, "files": [str(f) for f in files]}
    if arrays is not None:
        js["mean_degree"] = float(arrays["degree_mean"])
        js["max_degree"] = int(max(0, (arrays["indptr"][1:] - arrays["indptr"][:-1]).max()))
    if args.json:
        print_json(js)
    else:
        say(f"wrote {', '.join(js['files'])}")
    return 0


def _check_generate(args: argparse.Namespace) -> None:
    """Every flag of ``generate`` in its range, and the work (N x mean degree neighbour
    entries) within :data:`MAX_GENERATE_EDGES` times ``--budget``, before any work."""
    import math

    from ..spec.model import budget_refusal

    if args.m is None:
        args.m = 2 if args.kind == "rgg" else 1
    limit = MAX_GENERATE_AGENTS if args.kind == "rgg" else MAX_RING_AGENTS
    least = 2 if args.kind == "ring" else 1  # a ring of one agent would follow itself
    if not least <= args.agents <= limit:
        why = f"expected {least} <= N <= {limit:,} for {args.kind}"
        if args.kind == "ring" and args.agents == 1:
            why += " (a ring of one agent is a self-loop: N_i excludes i, Section 2)"
        raise BadArgument("--agents", args.agents, why)
    if not 1 <= args.half_width <= 1000:
        raise BadArgument("--half-width", args.half_width, "expected 1 <= w <= 1000")
    if not 1 <= args.m <= 20:
        raise BadArgument("--m", args.m, "expected 1 <= m <= 20")
    if not 0 <= args.seed < 2**63:
        raise BadArgument("--seed", args.seed, "expected 0 <= seed < 2^63")
    if args.kind == "rgg":
        if not (math.isfinite(args.degree) and 1e-6 <= args.degree <= 100):
            raise BadArgument("--degree", args.degree, "expected a mean degree in [1e-6, 100]")
        work = args.agents * max(1.0, args.degree)
        cap = MAX_GENERATE_EDGES * args.budget
        if work > cap:
            raise budget_refusal(
                "--agents",
                args.agents,
                f"a random geometric graph of mean degree {args.degree:g} (N x degree)",
                int(work),
                int(cap),
                "neighbour entries",
                bytes_per_unit=64,
                hint="raise it with --budget F",
            )


def register(sub: argparse._SubParsersAction) -> None:
    q = sub.add_parser("generate", help="write a network spec (random geometric graph, ring)")
    q.add_argument(
        "kind", choices=["rgg", "ring"], help="rgg: random geometric graph; ring: a ring"
    )
    q.add_argument("--agents", type=int, required=True, help="number of agents N")
    q.add_argument("--out", required=True, metavar="FILE.toml", help="the spec (and .npz)")
    q.add_argument("--m", type=int, help="degree of decentralization m (rgg: 2, ring: 1)")
    q.add_argument("--degree", type=float, default=6.0, help="rgg: mean degree")
    q.add_argument("--seed", type=int, default=0, help="rgg: random seed")
    q.add_argument("--homogeneous", action="store_true", help="ring: one rho for all agents")
    q.add_argument("--half-width", type=int, default=3, help="ring: workspace [-w, w]^2")
    q.add_argument("--json", action="store_true", help="print the report as JSON on stdout")

    q.add_argument(
        "--budget",
        type=budget_factor,
        default=1.0,
        metavar="F",
        help="multiply the budget (N x mean degree <= 2e7 neighbour entries) by F",
    )
    q.set_defaults(func=cmd_generate)


def _store_dir(text: str) -> Path:
    """A store path: new, or an existing symabs store (rebuilt); never other data."""
    from ..engine.store import is_store

    if not text.strip():
        raise BadArgument("--store", text, "expected a directory name")
    p = Path(text)
    if p.exists() or p.is_symlink():
        if not p.is_dir():
            raise BadArgument("--store", text, "exists and is not a directory")
        if any(p.iterdir()) and not is_store(p):  # never overwrite other data
            raise BadArgument(
                "--store",
                text,
                "a non-empty directory that is not a symabs store (it would be overwritten)",
            )
    elif not p.parent.is_dir():
        what = "is not a directory" if p.parent.exists() else "does not exist"
        raise BadArgument("--store", text, f"its parent directory {what}")
    return p


def table_into_store(args: argparse.Namespace) -> int:
    """``symabs table SPEC --store DIR [--agent i] [--workers N | --scheduler ADDRESS]``."""
    from ..engine.store import build_store
    from ..spec.parse import load_spec

    for flag in ("dot", "export", "cells"):
        if getattr(args, flag, None) is not None:
            hint = "; post --store DIR --cells answers from the store" if flag == "cells" else ""
            raise BadArgument(f"--{flag}", getattr(args, flag), f"not with --store{hint}")
    if args.workers is not None and args.scheduler is not None:
        raise BadArgument("--workers", args.workers, "give --workers or --scheduler, not both")
    if args.workers is not None and not 1 <= args.workers <= 256:
        raise BadArgument("--workers", args.workers, "expected 1 <= N <= 256")
    path = _store_dir(args.store)
    spec = load_spec(args.spec)
    spec.check_hypotheses()
    agents = None
    if args.agent is not None:
        if args.agent not in spec.agents:
            raise BadArgument(
                "--agent", args.agent, f"unknown agent; the spec has {agents_named(spec.agents)}"
            )
        agents = [args.agent]
    progress = Progress(f"store {path}", quiet=getattr(args, "quiet", False))
    budget = getattr(args, "budget", 1.0)
    try:
        res = build_store(
            spec,
            path,
            agents=agents,
            workers=args.workers,
            scheduler=args.scheduler,
            progress=progress,
            budget=budget,
        )
    except ResourceRefusal as exc:
        raise exc.for_budget("--budget", budget) from exc
    js = res.to_json()
    if args.json:
        print_json(js)
    else:
        print(
            f"store {js['store']}: {js['tables']} tables for {js['agents']} agents "
            f"({len(js['shared'])} shared), {js['transitions']:,} transitions, "
            f"{js['seconds']} s ({js['scheduler']})"
        )
        for a, why in js["refused"].items():
            print(f"agent {a} left out (Post on the fly only): {why}")
    return 0


def add_trust_store(q: argparse.ArgumentParser) -> None:
    """The ``--trust-store`` flag of a command reading ``--store DIR``."""
    q.add_argument(
        "--trust-store",
        action="store_true",
        help="with --store: trust a store built by another user or machine (every chunk "
        "read against its sha256, random rows recomputed) and sign it with your key; a "
        "store you signed already is read whole against its signatures each time (about "
        "1 s per 1,000-agent ring on a 2-core machine): give it once, not on every command",
    )


def check_trust_flag(args: argparse.Namespace) -> None:
    """``--trust-store`` only with ``--store DIR``."""
    if getattr(args, "trust_store", False) and getattr(args, "store", None) is None:
        raise BadArgument("--trust-store", True, "needs --store DIR")


def open_cli_store(args: argparse.Namespace):
    """``open_store(args.store)``; with ``--trust-store`` first :func:`trust_store`, whose
    report goes to stderr."""
    from ..engine.store_read import open_store, trust_store

    check_trust_flag(args)
    if getattr(args, "trust_store", False):
        say(f"store {args.store}: {trust_store(args.store).message()}")
    return open_store(args.store)


def store_abstraction(args: argparse.Namespace):
    """``symabs post [SPEC] --store DIR --agent i``: TS_i whose Post is read from the store
    (checked against SPEC when given)."""
    st = open_cli_store(args)
    if args.spec is not None:
        st.check_spec_file(args.spec)
    if args.agent not in st.tables:
        named = agents_named(list(st.tables))
        raise BadArgument("--agent", args.agent, f"not in the store; it has agents {named}")
    return st.abstraction(args.agent)
