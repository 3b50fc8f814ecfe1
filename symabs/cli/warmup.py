"""``symabs warmup``: compile and cache the numba kernels a verify calls
(:func:`symabs.certify.warmup.compile_kernels`), with progress on stderr.  A run
with a finite time budget on a cold cache uses the numpy path instead of compiling inside
its budget; after ``symabs warmup`` it runs compiled."""

from __future__ import annotations

import argparse
import sys

__all__ = ["register", "cmd_warmup"]


def _say(text: str) -> None:
    if text:
        sys.stderr.write(f"[symabs] warmup: {text}\n")
        sys.stderr.flush()


def cmd_warmup(args: argparse.Namespace) -> int:
    from ..certify.warmup import compile_kernels

    left = compile_kernels(None if args.quiet else _say)
    if left:
        sys.stderr.write(f"symabs warmup: still not cached after compiling: {', '.join(left)}\n")
        return 3
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    q = sub.add_parser(
        "warmup",
        help="compile and cache the numba kernels (once per machine; runs with a time "
        "budget use the numpy path until then)",
    )
    q.add_argument("--quiet", action="store_true", help="no progress on stderr")
    q.set_defaults(func=cmd_warmup)
