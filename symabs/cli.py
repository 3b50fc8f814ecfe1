"""The ``symabs`` command line: a thin layer over the library.

Commands: ``neighbors``, ``formulas``, ``verify``, ``prove``, ``post``, ``run``.
Exit codes: 0 success (verify: every obligation proved or passed), 1 a
refuted obligation, 3 some unknown and none refuted, 2 bad input (nothing
is written).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from . import commands
from ._output import print_json as _print_json
from ._output import table as _table
from .errors import BadArgument, SymabsError
from .status import ExitCode

__all__ = ["main", "build_parser"]


def cmd_neighbors(args: argparse.Namespace) -> int:
    from .neighbors import neighborhood, network
    from .spec import load_spec

    spec = load_spec(args.spec)
    g = network(spec)
    if args.agent not in g:
        raise _bad("--agent", args.agent, f"unknown agent; the spec has {list(spec.agents)}")
    if args.m < 1:
        raise _bad("--m", args.m, "the degree of decentralization m must be >= 1")
    nb = neighborhood(g, args.agent, args.m)
    if args.json:
        _print_json(nb.to_json())
        return 0
    print(f"agent {nb.agent}, m = {nb.m} (Section 2, Definition 2.1)")
    rows = [
        [f"N_{nb.agent}^{k}", ", ".join(layer) or "(empty)"] for k, layer in enumerate(nb.layers)
    ]
    rows.append([f"N_{nb.agent}^{nb.m + 1}", ", ".join(nb.next_layer) or "(empty)"])
    print(_table(rows, ["layer", "agents"]))
    print("order: " + " < ".join(nb.order))
    print(
        f"Definition 3.4 case ({nb.case})"
        + (f"; frozen: {', '.join(nb.frozen)}" if nb.frozen else "")
    )
    return 0


def cmd_formulas(args: argparse.Namespace) -> int:
    import sympy as sp

    from .formulas import formulas_report

    if args.m < 1:
        raise _bad("--m", args.m, "must be >= 1")
    rep = formulas_report(args.m)
    if args.json:
        _print_json(rep.to_json())
    elif args.latex:
        for r in rep.rows:
            print(
                f"% H_{r.k}: recursion {'ok' if r.satisfies_recursion else 'FAILS'}, "
                f"Appendix {'agrees' if r.agrees_with_appendix else 'DISAGREES'}"
            )
            print(f"H_{{{r.k}}}(t) = {sp.latex(r.closed_form)}")
    else:
        rows = [
            [
                str(r.k),
                "yes" if r.satisfies_recursion else "NO",
                "agrees" if r.agrees_with_appendix else "DISAGREES",
                f"{r.derive_ms:.2f}",
                str(r.closed_form),
            ]
            for r in rep.rows
        ]
        print(_table(rows, ["k", "recursion", "Appendix", "ms", "H_k(t)  (functions:Hkappa)"]))
    return 0 if rep.ok else 1


def _bad(flag: str, value: object, problem: str) -> BadArgument:
    return BadArgument(flag, value, problem)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="symabs", description=__doc__.split("\n")[0])
    sub = p.add_subparsers(dest="command", required=True)

    q = sub.add_parser("neighbors", help="m-neighbour layers and order of one agent (Section 2)")
    q.add_argument("spec")
    q.add_argument("--agent", required=True)
    q.add_argument("--m", type=int, required=True)
    q.add_argument("--json", action="store_true")
    q.set_defaults(func=cmd_neighbors)

    q = sub.add_parser("formulas", help="regenerate the Appendix formulas of H_m")
    q.add_argument("--m", type=int, required=True)
    g = q.add_mutually_exclusive_group()
    g.add_argument("--latex", action="store_true")
    g.add_argument("--json", action="store_true")
    q.set_defaults(func=cmd_formulas)

    commands.register(sub)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse exits 2 on bad usage already
        return int(exc.code or 0)
    try:
        return int(args.func(args))
    except SymabsError as exc:
        sys.stderr.write(f"symabs {args.command}: error: {exc}\n")
        return int(ExitCode.BAD_INPUT)
    except KeyboardInterrupt:  # pragma: no cover
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
