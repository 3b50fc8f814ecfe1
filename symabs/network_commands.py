"""CLI commands for networks at scale: ``generate`` (registered by :mod:`symabs.cli`; thin
over :mod:`symabs.generate`)."""

from __future__ import annotations

import argparse
from pathlib import Path

from ._output import print_json, say
from .errors import BadArgument

__all__ = ["register", "cmd_generate", "MAX_GENERATE_AGENTS"]

MAX_GENERATE_AGENTS = 2_000_000  #: ``generate rgg --agents`` (about 1 GiB of work at the top)
MAX_RING_AGENTS = 10_000  #: ``generate ring`` writes an explicit [agents] table (< 1 MiB)


def _out_file(text: str) -> Path:
    p = Path(text)
    if p.suffix != ".toml":
        raise BadArgument("--out", text, "expected a .toml file name")
    if p.exists() and not p.is_file():
        raise BadArgument("--out", text, "exists and is not a regular file")
    if not p.parent.is_dir():
        raise BadArgument("--out", text, "its directory does not exist")
    return p


def cmd_generate(args: argparse.Namespace) -> int:
    """``symabs generate rgg|ring --agents N --out FILE.toml``: write a network spec."""
    from .generate import random_geometric, ring, write_network

    out = _out_file(args.out)
    limit = MAX_GENERATE_AGENTS if args.kind == "rgg" else MAX_RING_AGENTS
    if not 1 <= args.agents <= limit:
        raise BadArgument("--agents", args.agents, f"expected 1 <= N <= {limit:,} for {args.kind}")
    if not 1 <= args.m <= 20:
        raise BadArgument("--m", args.m, "expected 1 <= m <= 20")
    if args.kind == "rgg":
        if not 0 < args.degree <= 100:
            raise BadArgument("--degree", args.degree, "expected a mean degree in (0, 100]")
        text, arrays = random_geometric(args.agents, degree=args.degree, m=args.m, seed=args.seed)
    else:
        text, arrays = ring(args.agents, m=args.m, heterogeneous=not args.homogeneous), None
    files = write_network(out, text, arrays)
    js = {"kind": args.kind, "agents": args.agents, "m": args.m, "files": [str(f) for f in files]}
    if arrays is not None:
        js["mean_degree"] = float(arrays["degree_mean"])
        js["max_degree"] = int(max(0, (arrays["indptr"][1:] - arrays["indptr"][:-1]).max()))
    if args.json:
        print_json(js)
    else:
        say(f"wrote {', '.join(js['files'])}")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    q = sub.add_parser("generate", help="write a network spec (random geometric graph, ring)")
    q.add_argument("kind", choices=["rgg", "ring"])
    q.add_argument("--agents", type=int, required=True, help="number of agents N")
    q.add_argument("--out", required=True, metavar="FILE.toml", help="the spec (and .npz)")
    q.add_argument("--m", type=int, default=2, help="degree of decentralization m")
    q.add_argument("--degree", type=float, default=6.0, help="rgg: mean degree")
    q.add_argument("--seed", type=int, default=0, help="rgg: random seed")
    q.add_argument("--homogeneous", action="store_true", help="ring: one rho for all agents")
    q.add_argument("--json", action="store_true")
    q.set_defaults(func=cmd_generate)
