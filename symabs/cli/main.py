"""The ``symabs`` command line: a thin layer over the library.

Commands: ``neighbors``, ``formulas``, ``verify``, ``prove``, ``post``, ``table``, ``run``.
Exit codes: 0 success (verify: every obligation proved or passed), 1 a
refuted obligation (or a simulated violation), 3 some unknown and none refuted, 2 bad input
(nothing is written), 4 an internal error (any other exception: "internal error: please
report", the traceback in a log file; :func:`internal_error`); the console script adds
141 when the reader of its output leaves early (``symabs ... | head``) and 120 when its
output cannot be flushed (:func:`entry`), and 143 (128 + SIGTERM) when a SIGTERM ends
a command: it is raised as :class:`Terminated` where the command is, so every ``finally``
runs, the partial files of the atomic writers are removed, and children are ended.
Every error is one line on stderr,
``symabs <cmd>: error: <field or flag>: <problem>; got <value>``; requests whose cost grows
with an input are estimated first and refused over a budget (docs/spec.md "Limits and
budgets"; ``--budget F`` multiplies the default budgets).
"""

from __future__ import annotations

import argparse
import atexit
import contextlib
import gc
import os
import re
import signal
import sys
import threading
import warnings
from collections.abc import Sequence
from typing import Any, NoReturn

from ..core.errors import BadArgument, SpecError, SymabsError
from ..core.status import ExitCode
from . import commands
from . import network as network_commands
from . import plan as plan_commands
from . import run as run_commands
from . import synthesis as synthesis_commands
from . import table as table_commands
from . import warmup as warmup_commands
from .output import fit_table
from .output import print_json as _print_json
from .output import table as _table

__all__ = ["main", "entry", "build_parser", "error_line", "internal_error", "Terminated"]

_MAX_MESSAGE = 600  # characters of an error line
_MAX_VALUE = 120  # characters of the offending value in it
_SIGPIPE_EXIT = 141  # 128 + SIGPIPE: the status a shell reports for a closed pipe
_FLUSH_FAILED_EXIT = 120  # what Python exits with when flushing at shutdown fails


class Terminated(BaseException):
    """A SIGTERM, raised in the main thread where the command is (not an ``Exception``:
    nothing that catches those swallows it); :func:`main` returns ``code`` (143)."""

    def __init__(self, signum: int) -> None:
        super().__init__(f"terminated by signal {signum}")
        self.code = 128 + signum


def _terminate(signum: int, frame: object) -> NoReturn:
    _stop_kernels()
    _FIRST[:] = [128 + signum]
    _later_signals()
    raise Terminated(signum)


def _interrupt(signum: int, frame: object) -> NoReturn:
    """SIGINT (Ctrl-C): Python's KeyboardInterrupt, after the kernels are told to stop."""
    _stop_kernels()
    _FIRST[:] = [128 + signum]
    _later_signals()
    raise KeyboardInterrupt


def _later_signals() -> None:
    """After the first SIGTERM or SIGINT the command is ending and its ``finally`` blocks
    remove its partial files: a second signal (Ctrl-C pressed twice) is noted on stderr and
    otherwise ignored, so that it cannot cut that cleanup short and leave a partial file; a
    third ends the process at once with the first one's status (a cleanup that hangs, e.g.
    on a frozen cluster worker, can still be left; its partial files may then remain).
    :func:`main` restores the caller's handlers; :func:`entry` keeps these until the exit
    (:func:`_ignore_signals` for its last part)."""
    _SIGNALS.clear()
    signal.signal(signal.SIGTERM, _during_cleanup)
    signal.signal(signal.SIGINT, _during_cleanup)
    if _ENTRY:  # the interpreter's teardown puts the default handlers back: ignore from there
        atexit.register(_ignore_signals)


def _ignore_signals() -> None:
    """At the exit of a command ended by a signal (an ``atexit`` function: after the wait for
    the other threads, before the interpreter's teardown resets Python's handlers to the
    default; SIG_IGN it keeps): a second signal then ends the process with its own status
    rather than the first one's (review r9: 3 of 5 double signals did)."""
    with contextlib.suppress(ValueError, OSError):
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        signal.signal(signal.SIGINT, signal.SIG_IGN)


#: The signals seen since the first of a command (:func:`_during_cleanup`), the first one's
#: status, and whether :func:`main` runs under :func:`entry` (the console script).
_SIGNALS: list[int] = []
_FIRST: list[int] = []
_ENTRY: list[bool] = []


def _during_cleanup(signum: int, frame: object) -> None:
    _SIGNALS.append(signum)
    name = signal.Signals(signum).name
    if len(_SIGNALS) >= 2:
        _say(f"symabs: {name} again: ending now, without the cleanup (partial files may remain)")
        os._exit(_FIRST[0] if _FIRST else 128 + signum)
    _say(f"symabs: {name} ignored while the command ends and removes its partial files")


def _say(line: str) -> None:
    """A line on stderr from a signal handler: dropped, never raised, when stderr is closed
    or the handler interrupted another write to it."""
    with contextlib.suppress(OSError, ValueError, RuntimeError, AttributeError):
        sys.stderr.write(line + "\n")
        sys.stderr.flush()


def _clear_stop() -> None:
    """The kernels' stop lifted, after the ranges queued behind it have ended
    (``rk4.clear_stop``: the library's later calls in this process run)."""
    if (kernels := _kernels()) is not None:
        kernels.clear_stop()


def _stop_kernels() -> None:
    """Tell the running validated RK4 kernels to stop (they release the GIL and see no
    signal: a chunk of a long table ran for minutes after a SIGTERM before the handler's
    exception could end the command); their calls raise ``Stopped`` in their threads."""
    if (kernels := _kernels()) is not None:
        kernels.request_stop()


def _kernels() -> Any:
    """The validated RK4 kernels' module if imported (if not, none has run)."""
    return sys.modules.get("symabs.rigorous.compiled.rk4")


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser whose usage errors are one line, ``<flag>: <problem>; got <value>``."""

    def error(self, message: str) -> NoReturn:
        sys.stderr.write(f"{self.prog}: error: {_usage_message(message)}\n")
        raise SystemExit(int(ExitCode.BAD_INPUT))


def _usage_message(message: str) -> str:
    """argparse's wording rewritten to name the flag first."""
    m = re.match(r"argument ([^:]+): (.*)$", message, re.S)
    if m:
        flag, rest = m.group(1).split("/")[-1], m.group(2)
        v = re.match(r"(invalid \w+ value|invalid choice): '(.*?)'(.*)$", rest, re.S)
        if v:
            return f"{flag}: {v.group(1)}{v.group(3)}; got {v.group(2)!r}"
        if rest.startswith("expected one argument"):
            nxt = _after(flag)
            if nxt is not None and nxt.startswith("-"):  # argparse read it as an option
                return (
                    f"{flag}: {rest}: a value that starts with '-' is written "
                    f"{flag}={nxt}; got {nxt!r}"
                )
        if rest.startswith("expected at least one argument"):
            nxt = _after(flag)
            if nxt is not None and re.match(r"-\d", nxt):  # a negative value, read as a flag
                return f"{flag}: values are non-negative (a word starting with '-' is a flag); got {nxt!r}"
        return f"{flag}: {rest}" + ("" if "; got" in rest else "; got nothing")
    m = re.match(r"the following arguments are required: (.*)$", message)
    if m:
        return f"{m.group(1).split(',')[0].strip()}: this argument is required; got nothing"
    m = re.match(r"unrecognized arguments: (.*)$", message)
    if m:
        word = m.group(1).split()[0]
        if re.match(r"-\d", word):  # e.g. --cells 30,30 -1,0: a negative value
            return f"{word}: a negative value where values are non-negative; got {m.group(1)!r}"
        return f"{word}: unrecognized argument; got {m.group(1)!r}"
    return f"{message}; got {' '.join(_WORDS)!r}"


#: The words of the command line being parsed (:func:`main`).
_WORDS: list[str] = []


def _after(flag: str) -> str | None:
    """The command-line word after ``flag`` (None when it is last or absent)."""
    return next((_WORDS[k + 1] for k, w in enumerate(_WORDS[:-1]) if w == flag), None)


def _short(value: object) -> str:
    r = repr(value)
    return r if len(r) <= _MAX_VALUE else f"{r[: _MAX_VALUE - 30]}... ({len(r)} characters)"


_LONG_NUMBER = re.compile(r"(?<![\w/.])\d{13,}(?:\.\d+)?(?![\w/])")


def _compact_number(m: re.Match) -> str:
    """A run of 13 or more digits (e.g. a GiB estimate) as a short decimal."""
    from ..spec.model import approx

    digits = m.group(0).split(".")[0]
    return approx(int(digits)) if len(digits) < 4000 else f"a number of {len(digits)} digits"


def error_line(command: str, exc: SymabsError) -> str:
    """The one stderr line of a refused request: ``symabs <cmd>: error: <field or flag>:
    <problem>; got <value>`` (long values shortened, line breaks removed)."""
    if isinstance(exc, SpecError | BadArgument):
        name = exc.field if isinstance(exc, SpecError) else exc.flag
        problem = exc.problem if isinstance(exc, SpecError) else str(exc).split(": ", 1)[-1]
        if isinstance(exc, BadArgument):
            problem = problem.rsplit("; got ", 1)[0]
        msg = f"{name}: {problem}; got {_short(exc.value)}"
    else:
        msg = str(exc)
        field = getattr(exc, "field", "")
        if field and not msg.startswith(f"{field}:"):
            msg = f"{field}: {msg}"
    msg = _LONG_NUMBER.sub(_compact_number, " ".join(msg.split()))
    if len(msg) > _MAX_MESSAGE:
        msg = f"{msg[: _MAX_MESSAGE - 40]}... ({len(msg)} characters)"
    return f"symabs {command}: error: {msg}"


def cmd_neighbors(args: argparse.Namespace) -> int:
    from ..model.neighbors import effective_m, neighborhood, network
    from ..spec.parse import load_spec

    if args.m < 1:
        raise BadArgument("--m", args.m, "the degree of decentralization m must be >= 1")
    spec = load_spec(args.spec)
    g = network(spec)
    if args.agent not in g:
        known = list(spec.agents)[:20]
        raise BadArgument("--agent", args.agent, f"unknown agent; the spec has {known}")
    m = effective_m(g, args.m)  # m above the number of agents N is read as N
    nb = neighborhood(g, args.agent, m)
    if args.json:
        _print_json({**nb.to_json(), **({"requested_m": args.m} if m != args.m else {})})
        return 0
    print(f"agent {nb.agent}, m = {nb.m} (Section 2, Definition 2.1)")
    if m != args.m:
        print(
            f"(--m {args.m} is read as m = {m}, the number of agents: the layers beyond are empty)"
        )
    rows = [
        [f"N_{nb.agent}^{k}", ", ".join(layer) or "(empty)"] for k, layer in enumerate(nb.layers)
    ]
    rows.append([f"N_{nb.agent}^{nb.m + 1}", ", ".join(nb.next_layer) or "(empty)"])
    print(fit_table(rows, ["layer", "agents"], wide=args.wide))
    print("order: " + " < ".join(nb.order))
    print(
        f"Definition 3.4 case ({nb.case})"
        + (f"; frozen: {', '.join(nb.frozen)}" if nb.frozen else "")
    )
    return 0


def cmd_formulas(args: argparse.Namespace) -> int:
    if args.constraints:
        return commands.formulas_constraints(args)
    for flag, given in (("--theorem", args.theorem), ("SPEC", args.spec), ("--plot", args.plot)):
        if given is not None:
            raise BadArgument(flag, given, "only with --constraints")
    if args.m < 1:
        raise BadArgument("--m", args.m, "must be >= 1")
    commands.check_budget_m(args.m, args.budget)
    return _formulas_m(args)


def _formulas_m(args: argparse.Namespace) -> int:
    import sympy as sp

    from ..theory.formulas import formulas_report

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


def _add_formulas(sub: argparse._SubParsersAction) -> None:
    q = sub.add_parser(
        "formulas",
        help="the Appendix formulas of H_m (--m K), or the derived dt / d_max constraints "
        "of Theorems 5.1, 5.5 and Corollaries 5.3, 5.6 (--constraints)",
    )
    mode = q.add_mutually_exclusive_group(required=True)
    mode.add_argument("--m", type=int, help="regenerate H_1 .. H_m (functions:Hkappa)")
    mode.add_argument(
        "--constraints",
        action="store_true",
        help="derive the constraints and compare them with the paper",
    )
    q.add_argument(
        "--theorem",
        choices=("5.1", "5.5", "5.3", "5.6"),
        help="one family only (with --constraints)",
    )
    q.add_argument(
        "spec",
        nargs="?",
        metavar="SPEC",
        help="substitute this spec's constants (with --constraints)",
    )
    q.add_argument(
        "--plot", metavar="FILE", help="the spec's admissible (dt, d_max) region (PNG/SVG/PDF)"
    )
    q.add_argument(
        "--budget",
        type=commands.budget_factor,
        default=1.0,
        metavar="F",
        help="multiply the default budget (formulas --m <= 60) by F",
    )
    g = q.add_mutually_exclusive_group()
    g.add_argument("--latex", action="store_true", help="print H_k(t) as LaTeX")
    g.add_argument("--json", action="store_true", help="print the report as JSON on stdout")
    q.set_defaults(func=cmd_formulas)


class _Version(argparse.Action):
    """``--version``: the installed distribution's version, read only when asked
    (importlib.metadata costs 25-30 ms of every start)."""

    def __init__(self, option_strings: Sequence[str], dest: str, **kw: object) -> None:
        super().__init__(option_strings, argparse.SUPPRESS, nargs=0, help=str(kw.get("help")))

    def __call__(self, parser: argparse.ArgumentParser, *args: object) -> NoReturn:
        from ..core.version import package_version

        sys.stdout.write(f"symabs {package_version()}\n")
        parser.exit()


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="symabs", description=__doc__.split("\n")[0])
    p.add_argument(
        "--version",
        action=_Version,
        help="print the version (of the installed distribution) and exit",
    )
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    q = sub.add_parser("neighbors", help="m-neighbour layers and order of one agent (Section 2)")
    q.add_argument("spec", help="the spec file (TOML, docs/spec.md)")
    q.add_argument("--agent", required=True, help="the agent id i")
    q.add_argument("--m", type=int, required=True, help="m > N (agents) is read as N")
    q.add_argument(
        "--wide",
        action="store_true",
        help="print every agent of each layer (default: cut to the terminal's width)",
    )
    q.add_argument("--json", action="store_true", help="print the report as JSON on stdout")
    q.set_defaults(func=cmd_neighbors)

    _add_formulas(sub)
    commands.register(sub)
    table_commands.register(sub)
    run_commands.register(sub)
    plan_commands.register(sub)
    network_commands.register(sub)
    synthesis_commands.register(sub)
    warmup_commands.register(sub)
    return p


#: The cyclic garbage collector's first threshold during a command (Python's default: 700).
#: A command allocates many short-lived containers (Fractions' tuples, numpy views, the
#: engine's lists), and each collection of the youngest generation walks them: with the
#: default, ``symabs run`` on Section 6 made about 500 collections per process, 0.2-0.4 s
#: of CPU per process on the 2-core machine (issue 27 item 3).  Garbage without cycles is
#: freed by reference counting either way; cycles are still collected, only later.
_GC_THRESHOLD = 50_000


@contextlib.contextmanager
def _collector() -> Any:
    """A command's garbage collection: the objects alive when it starts (the modules and
    their tables) are frozen (``gc.freeze``: never walked again, nor copied into a forked
    child's memory by the walk), and the youngest generation is collected every
    :data:`_GC_THRESHOLD` allocations; both are undone when the command ends (the caller
    may be a long-lived process, e.g. a test session).  Only in the main thread, and only
    when the caller collects automatically and froze nothing itself: a caller's own
    ``gc.freeze`` or disabled collection is left as it is, and two commands in threads at
    once cannot restore each other's settings (review rvr, lows)."""
    old = gc.get_threshold()
    mine = threading.current_thread() is threading.main_thread()
    if not (mine and gc.isenabled() and old[0] > 0 and gc.get_freeze_count() == 0):
        yield
        return
    try:  # a signal's exception at any point still restores (review rlead L1): nothing
        gc.freeze()  # was frozen before, so a thaw without this freeze thaws nothing
        gc.set_threshold(max(old[0], _GC_THRESHOLD), *old[1:])
        yield
    finally:
        gc.set_threshold(*old)
        gc.unfreeze()


def main(argv: Sequence[str] | None = None) -> int:
    _clear_stop()  # a command starts with the kernels free to run
    parser = build_parser()
    _WORDS[:] = list(sys.argv[1:] if argv is None else argv)  # for the usage messages
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # usage errors (one line, exit 2) and --help (exit 0)
        return int(exc.code or 0)
    main_thread = threading.current_thread() is threading.main_thread()
    old = signal.getsignal(signal.SIGTERM) if main_thread else None
    old_int = signal.getsignal(signal.SIGINT) if main_thread else None
    _FIRST.clear()
    try:
        if main_thread:  # inside the ``try``: a signal at once still gets the handlers back
            signal.signal(signal.SIGTERM, _terminate)
            signal.signal(signal.SIGINT, _interrupt)
        with warnings.catch_warnings(), _collector():  # numpy's float warnings: non-finite
            warnings.simplefilter("ignore", RuntimeWarning)  # values are handled (unknown verdicts)
            return int(args.func(args))
    except Terminated as exc:  # the ``finally`` blocks have run: no partial file is left
        sys.stderr.write(f"symabs {args.command}: terminated (SIGTERM); partial files removed\n")
        return exc.code
    except SymabsError as exc:
        sys.stderr.write(error_line(args.command, exc) + "\n")
        return int(ExitCode.BAD_INPUT)
    except KeyboardInterrupt:  # SIGINT (Ctrl-C): the ``finally`` blocks have run, as for SIGTERM
        sys.stderr.write(f"symabs {args.command}: interrupted (SIGINT); partial files removed\n")
        return 130
    except BrokenPipeError:  # the reader left (``symabs ... | head``): entry's status 141
        raise
    except Exception as exc:  # a defect of symabs: never a verdict (0-3)
        sys.stderr.write(internal_error(args.command, exc) + "\n")
        return int(ExitCode.INTERNAL)
    finally:
        if main_thread and not (_FIRST and _ENTRY):  # entry keeps _during_cleanup to the exit
            # a handler installed outside Python (None) is read as the default
            signal.signal(signal.SIGTERM, signal.SIG_DFL if old is None else old)
            signal.signal(signal.SIGINT, signal.default_int_handler if old_int is None else old_int)
        if main_thread:
            _clear_stop()  # once the kernel ranges queued behind a signal have stopped


def internal_error(command: str, exc: BaseException) -> str:
    """The stderr lines of an unexpected exception (exit 4, ``ExitCode.INTERNAL``): what it
    was, its notes (e.g. what was written before it), and the log file holding the traceback
    (a new file in the temporary directory, ``symabs-internal-*.log``)."""
    import tempfile
    import traceback

    text = "".join(traceback.format_exception(exc))
    try:
        fd, log = tempfile.mkstemp(prefix="symabs-internal-", suffix=".log")
        with os.fdopen(fd, "w") as f:
            f.write(f"symabs {command}: {' '.join(_WORDS)!r}\n{text}")
        where = f"the traceback is in {log}"
    except OSError as err:  # no temporary directory: the traceback goes to stderr
        where = f"the traceback could not be logged ({err}):\n{text}"
    what = " ".join(f"{type(exc).__name__}: {exc}".split())[:_MAX_MESSAGE]
    notes = "".join(f"\nsymabs {command}: note: {n}" for n in getattr(exc, "__notes__", ()))
    return f"symabs {command}: internal error: please report ({what}); {where}{notes}"


def entry(argv: Sequence[str] | None = None) -> NoReturn:
    """The ``symabs`` console script: :func:`main`, then the exit.

    Once the command is done, the exit handlers run and the output is flushed; then the
    process ends without the interpreter's teardown, which only frees memory (sympy's
    caches and every module: 0.2-0.8 s measured on this project's machine, a tenth of
    ``symabs run``).  With other threads still running (none of the commands leave any)
    it exits the ordinary way, which waits for them.  A reader that closes the pipe early
    (``symabs verify ... | head``) ends it with status 141, as SIGPIPE would, and no
    traceback."""
    _ENTRY[:] = [True]  # a command ended by a signal keeps ignoring the next one to the exit
    try:
        code = main(argv)
        if sys.stdout is not None:
            sys.stdout.flush()
    except BrokenPipeError:  # ``symabs ... | head``: the reader left; as if by SIGPIPE
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        code = _SIGPIPE_EXIT
    if threading.active_count() > 1:  # e.g. a live thread pool: its join needs the usual exit
        sys.exit(code)
    atexit._run_exitfuncs()  # multiprocessing's and weakref finalizers' handlers
    for stream in (sys.stdout, sys.stderr):
        try:
            if stream is not None:
                stream.flush()
        except BrokenPipeError:
            code = code or _SIGPIPE_EXIT
        except (OSError, ValueError):  # e.g. a full disk: Python's own status for it
            code = code or _FLUSH_FAILED_EXIT
    os._exit(code)


if __name__ == "__main__":  # pragma: no cover
    entry()
