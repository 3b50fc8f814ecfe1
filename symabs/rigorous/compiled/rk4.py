"""A compiled (numba) run of :func:`symabs.rigorous.integrate.validated_rk4`, bit for bit.

The validated integration of the reference trajectories chi^[i] (Definition 3.4,
reference:trajectories) is the engine's inner loop: the offset-pattern tables of
:mod:`symabs.engine.pattern_table` make one validated RK4 run per orbit of patterns.  In numpy
each interval operation is a pass over a batch, and a pattern costs about 70 us; here the
same arithmetic runs per configuration in compiled loops, in parallel over the cores.

What is compiled, and why the results are the same
--------------------------------------------------
This module is a second implementation of *exactly* the operations of
:func:`symabs.rigorous.integrate.validated_rk4` (RK4 stages, Hermite balls, the defect bound,
refinement) and of the interval Taylor mode of :func:`symabs.rigorous.enclosures.enclose_along`,
for a subset of the expression language: positions, constants, ``+ - * /``, unary minus,
``dot``, ``norm``, ``sat``, components and vector literals, in dimension <= 4.  Every
floating-point operation is the one numpy performs, on the same operands, in the same
order (IEEE binary64, round to nearest; numba compiles without fast-math, so no
contraction into fused multiply-adds), the NaN rules of ``np.minimum``/``np.maximum`` are
kept, and constant subtrees are computed once by the numpy code itself.  Hence ``X``,
``eps``, the accepted steps and the trial count equal those of the numpy path bit for bit
(``tests/test_compiled_rk4.py`` checks it on random expressions and states), and every
premise and proof of :mod:`symabs.rigorous.integrate` (``docs/integration-margin.md``) applies
unchanged: nothing here is a new bound.  Expressions outside the subset (libm functions,
powers, min/max, abs), dimension > 4, a missing numba, or ``SYMABS_KERNEL=numpy`` in the
environment use the numpy path.

The first use on a machine compiles the kernels (30-45 s; numba caches them on disk, next to
the module when that directory is writable, else in the user cache); when they cannot load,
:func:`ready` records it and numpy is used.
"""

from __future__ import annotations

import functools
import os
import threading
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import Any

import numpy as np

from ...spec.tree import Node, Op

__all__ = [
    "FALLBACK_OPS",
    "Program",
    "program",
    "available",
    "ready",
    "worthwhile",
    "pays_off",
    "loaded",
    "warm_up",
    "run",
    "ranges_in_threads",
    "cores",
    "request_stop",
    "clear_stop",
    "stop_requested",
    "tapes_enabled",
    "Stopped",
    "dense_rk4",
    "no_law",
    "specialize",
    "specialize_for",
    "MIN_TRIAL_STEPS",
    "SPECIALIZE_SECONDS",
]

#: A call of validated_rk4 runs compiled when the kernel is loaded in this process or when
#: it makes at least this many trial steps: loading the cached kernel (with numba's
#: import) takes about 0.6 s, which the numpy path spends on about 20,000 trial steps.
MIN_TRIAL_STEPS = 20_000
_LOADED = False
_BROKEN = False

# opcodes of the tape
CONST, POS, ADD, SUB, NEG, MUL, DIV, DOT, NORM, SAT, COMP, VEC = range(12)
_BINARY = {Op.ADD: ADD, Op.SUB: SUB, Op.MUL: MUL, Op.DIV: DIV, Op.DOT: DOT, Op.SAT: SAT}
_UNARY = {Op.NEG: NEG, Op.NORM: NORM}
#: The operations outside the compiled subset: a field using one runs on the numpy path
#: (:func:`program` returns None).
FALLBACK_OPS = frozenset({Op.F1, Op.POW, Op.MIN, Op.MAX})
MAX_WIDTH = 4
_SCRATCH = 6  # scratch rows after the tape (sat uses them)


@dataclass(frozen=True)
class Program:
    """The moving agents' expressions as one postorder tape (see :func:`program`).

    ``op, a, b, k, width, has_t`` per node (``k``: the component of ``comp``, the start in
    ``vargs`` of ``vec``, the state row of ``pos``); ``cf, cj, cok``: float value, interval
    value and smoothness of constant nodes (computed by the numpy code);
    ``roots[j], rows[j]``: the root node of the j-th moving agent and its state row."""

    op: np.ndarray
    a: np.ndarray
    b: np.ndarray
    k: np.ndarray
    width: np.ndarray
    has_t: np.ndarray
    vargs: np.ndarray
    cf: np.ndarray
    cj: np.ndarray
    cok: np.ndarray
    roots: np.ndarray
    rows: np.ndarray
    n: int
    max_row: int = 0  # the largest state row the tape reads or writes


#: Values of ``SYMABS_KERNEL``: ``numpy`` turns the compiled paths off; empty or ``numba``
#: is the default (compiled where :func:`available`).
KERNEL_CHOICES = ("", "numba", "numpy")
_WARNED: set = set()  # values already warned about


def _kernel_setting() -> str:
    """``SYMABS_KERNEL``, lower case; an unknown value is warned about once (it names the
    variable, the value and the choices) and read as the default."""
    value = os.environ.get("SYMABS_KERNEL", "").strip().lower()
    if value in KERNEL_CHOICES:
        return value
    if value not in _WARNED:
        import warnings

        _WARNED.add(value)
        warnings.warn(
            f"SYMABS_KERNEL must be 'numpy' or 'numba' (or unset); got "
            f"{os.environ.get('SYMABS_KERNEL')!r}: using the default (numba where available)",
            UserWarning,
            stacklevel=2,
        )
    return ""


def available() -> bool:
    """True when numba is installed, ``SYMABS_KERNEL`` is not ``numpy`` and the kernels have
    not failed to load (checked without importing numba: see :func:`ready`)."""
    if _kernel_setting() == "numpy" or _BROKEN:
        return False
    return _numba_installed()


@functools.cache
def _numba_installed() -> bool:
    """numba is importable (looked up once per process: a store build asked 9,000 times, 0.9 s)."""
    import importlib.util

    return importlib.util.find_spec("numba") is not None


def ready() -> bool:
    """:func:`available`, and the kernels import (numba compiles or loads them; a package
    directory numba cannot cache in, with no writable user cache either, is a failure):
    then the compiled paths may run.  A failure is remembered, and numpy is used."""
    global _BROKEN
    if not available():
        return False
    try:
        from . import cells, kernels, orbits  # noqa: F401  (imported to compile them)
    except (ImportError, RuntimeError, OSError):
        _BROKEN = True
        return False
    return True


def worthwhile(configurations: int, steps: int) -> bool:
    """Run compiled: the kernel is loaded already, or the call makes at least
    :data:`MIN_TRIAL_STEPS` trial steps at its coarse step (``configurations * steps``, a
    lower bound of its trial steps), and :func:`ready`."""
    if not available() or not (_LOADED or configurations * steps >= MIN_TRIAL_STEPS):
        return False
    return ready()


def pays_off(numpy_seconds: float) -> bool:
    """Run another kernel (:mod:`symabs.rigorous.compiled.kernels`) compiled: the kernels are loaded
    already or the numpy path would take at least the 0.6 s that loading them costs, and
    :func:`ready`."""
    if not available() or not (_LOADED or numpy_seconds >= 0.6):
        return False
    return ready()


def loaded() -> bool:
    """A kernel has run in this process already (so another call costs no load) and
    :func:`ready`: the small calls of the closed loop (:mod:`symabs.apps.closed_loop`) run compiled
    then, and only then."""
    return _LOADED and available() and ready()


def warm_up() -> float:
    """Load (on the first use on a machine: compile, about 40 s, then cached on disk) the
    kernels of the validated RK4 and of the closed loop in this process; returns the
    seconds it took (0 when numba is unavailable).

    Examples
    --------
    >>> warm_up() >= 0.0
    True
    """
    import time

    from ...spec.expressions import parse_expression

    if not ready():
        return 0.0
    t0 = time.perf_counter()
    ex = parse_expression("sat(x2 - x1, 1)", 2, {}, {"1", "2"})
    prog = program([ex, None], [{"1": 0, "2": 1}, {}], 2)
    assert prog is not None
    X0 = np.zeros((1, 2, 2))
    X0[0, 1] = 3.0
    _one_plain_step(prog, X0)
    step = np.zeros((1, 3), np.int64)  # the closed loop's kernel too (one plain step)
    dense_rk4(prog, X0[0], 0.5, step, step, no_law(2))
    return time.perf_counter() - t0


def _one_plain_step(prog: Program, X0: np.ndarray) -> None:
    """:func:`run` of one plain step (no refinement) from X0: loads or compiles the kernel
    with the argument types of every later call."""
    cfg = (0.5, (0.5, 0.5), np.ones(1), 1.0, 0, 1, 256, 1, 0, None)
    run(prog, X0, np.zeros(len(X0)), cfg, (np.full((9, 1), 0.5), np.ones(1)))


class _Unsupported(Exception):
    pass


def program(exprs: list[Any], reads: list[dict[str, int]], n: int) -> Program | None:
    """The tape of the field ``F_a = exprs[a](positions)`` (see
    :func:`symabs.rigorous.integrate.expression_field`), or None when some expression uses an
    operation outside the compiled subset or ``n > 4``."""
    if n > MAX_WIDTH or n < 1:
        return None
    tape: dict[str, list] = {f: [] for f in ("op", "a", "b", "k", "width", "has_t")}
    consts: list[tuple[int, Any, Any, bool]] = []
    vargs: list[int] = []
    roots, rows = [], []
    try:
        for row, (ex, rd) in enumerate(zip(exprs, reads, strict=True)):
            if ex is None:
                continue
            root = _emit(ex.root, rd, tape, consts, vargs, n)
            if tape["width"][root] not in (1, n):
                raise _Unsupported
            roots.append(root)
            rows.append(row)
    except _Unsupported:
        return None
    N = len(tape["op"])
    cf = np.zeros((N + _SCRATCH, MAX_WIDTH))
    cj = np.zeros((N + _SCRATCH, 2, MAX_WIDTH))
    cok = np.ones(N + _SCRATCH, dtype=np.bool_)
    for i, fv, jv, ok in consts:
        w = tape["width"][i]
        cf[i, :w] = np.broadcast_to(fv, (w,))
        cj[i, 0, :w] = np.broadcast_to(jv[0], (w,))
        cj[i, 1, :w] = np.broadcast_to(jv[1], (w,))
        cok[i] = ok

    def arr(name: str, dt: Any) -> np.ndarray:
        return np.array(tape[name] + [0] * _SCRATCH, dtype=dt)

    return Program(
        arr("op", np.int64),
        arr("a", np.int64),
        arr("b", np.int64),
        arr("k", np.int64),
        arr("width", np.int64),
        arr("has_t", np.bool_),
        np.array(vargs + [0], dtype=np.int64),
        cf,
        cj,
        cok,
        np.array(roots, dtype=np.int64),
        np.array(rows, dtype=np.int64),
        n,
        max(
            [*rows, *(k for o, k in zip(tape["op"], tape["k"], strict=True) if o == POS)], default=0
        ),
    )


def _push(tape: dict[str, list], op: int, a: int, b: int, k: int, w: int, t: bool) -> int:
    for name, v in zip(("op", "a", "b", "k", "width", "has_t"), (op, a, b, k, w, t), strict=True):
        tape[name].append(v)
    return len(tape["op"]) - 1


def _emit(node: Node, rd: dict[str, int], tape: dict, consts: list, vargs: list, n: int) -> int:
    """Append the subtree of ``node`` to the tape (postorder); returns its index."""
    from ...spec.evaluation import evaluate_node
    from ..enclosures import _ev

    op, args = node.op, node.args
    if node.const:
        fv = np.asarray(evaluate_node(node, {}), dtype=float)
        j = _ev(node, {}, 2)
        w = int(np.shape(fv)[-1]) if np.ndim(fv) else 1
        if w > MAX_WIDTH or np.shape(j.v[0])[-1:] != (w,):
            raise _Unsupported
        i = _push(tape, CONST, 0, 0, 0, w, False)
        consts.append((i, fv.reshape(-1), j.v, bool(np.all(j.ok))))
        return i
    if op == Op.POS:
        return _push(tape, POS, 0, 0, rd[args[0]], n, True)
    if op in _BINARY:
        x, y = (_emit(e, rd, tape, consts, vargs, n) for e in args)
        wx, wy = tape["width"][x], tape["width"][y]
        if wx != wy and 1 not in (wx, wy):
            raise _Unsupported
        w = 1 if op == Op.DOT else (wx if op == Op.SAT else max(wx, wy))
        if op == Op.SAT and wy != 1:
            raise _Unsupported
        t = tape["has_t"][x] or tape["has_t"][y]
        return _push(tape, _BINARY[op], x, y, 0, w, t)
    if op in _UNARY:
        x = _emit(args[0], rd, tape, consts, vargs, n)
        w = 1 if op == Op.NORM else tape["width"][x]
        return _push(tape, _UNARY[op], x, 0, 0, w, tape["has_t"][x])
    if op == Op.COMP:
        x = _emit(args[0], rd, tape, consts, vargs, n)
        return _push(tape, COMP, x, 0, int(args[1]), 1, tape["has_t"][x])
    if op == Op.VEC:
        parts = [_emit(e, rd, tape, consts, vargs, n) for e in args]
        if len(parts) > MAX_WIDTH or any(tape["width"][p] != 1 for p in parts):
            raise _Unsupported
        start = len(vargs)
        vargs.extend(parts)
        t = any(tape["has_t"][p] for p in parts)
        return _push(tape, VEC, 0, 0, start, len(parts), t)
    assert op in FALLBACK_OPS, op
    raise _Unsupported


def run(
    prog: Program, X0: np.ndarray, e0: np.ndarray, cfg: tuple, sub: tuple
) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """``(X, E, accepted steps, trials)`` of :func:`symabs.rigorous.integrate.validated_rk4` for
    the configurations X0 (C, A, n) with initial errors e0; ``cfg`` and ``sub`` as
    built there (``sub = (theta, wf)``: the exact Hermite coefficients at the sub-interval
    midpoints, shape (9, m), and the widths as fractions of the step; ``cfg[-1]``: the
    event tables or None).  Ranges of configurations run in threads (the kernel releases the
    GIL); each configuration's values do not depend on the split."""
    from . import kernels as K

    global _LOADED
    _LOADED = True
    K = _tape(prog) or K  # the straight-line module when specialized
    hf, hq, eL, share, D, m, cap, total, kb, tb = cfg
    X0 = np.ascontiguousarray(X0, dtype=float)
    C = X0.shape[0]
    X, E = np.empty_like(X0), np.empty(C)
    nacc, tries = np.zeros(C, np.int64), np.full(C, -1, np.int64)  # -1: a row not made
    fields = ("op", "a", "b", "k", "width", "has_t", "vargs", "cf", "cj", "cok", "roots", "rows")
    tape = tuple(getattr(prog, f) for f in fields)
    e0 = np.ascontiguousarray(e0, dtype=float)
    theta = np.ascontiguousarray(sub[0].reshape(9, m), dtype=float)
    wf = np.ascontiguousarray(sub[1], float)
    tabs = (np.ascontiguousarray(eL, dtype=float), theta, wf, _STOP)
    sc = (float(hf), float(hq[1]), float(share), int(D), int(cap), int(total), int(kb))
    ev = _event_arrays(tb)
    steps = C * max(1, total >> (D + kb))  # a lower bound of the trial steps
    workers = max(1, min(_cores(), C, steps // 4096))  # >= 4096 steps each
    out = (X, E, nacc, tries)
    if workers == 1:
        K.validated_range(tape, X0, e0, out, 0, C, sc, tabs, ev)
    else:
        pieces = max(workers, min(workers * PIECES_PER_WORKER, C, steps // 4096))
        bounds = np.linspace(0, C, pieces + 1).astype(np.int64)
        go = lambda lo, hi: K.validated_range(tape, X0, e0, out, lo, hi, sc, tabs, ev)  # noqa: E731
        _in_pool(workers, go, bounds)
    if _STOP[0] or (tries < 0).any():  # a row not made (the stop may be lifted already)
        raise Stopped("the validated RK4 kernels were asked to stop (request_stop)")
    return X, E, nacc, int(tries.sum())


#: Read by the validated RK4 kernel before each configuration (:func:`request_stop`).
_STOP = np.zeros(1, dtype=np.int64)


class Stopped(BaseException):
    """Raised by :func:`run` when :func:`request_stop` ended its kernels early (a
    ``BaseException``, like the SIGTERM or SIGINT that asked for it: no ``except
    Exception`` turns it into a result)."""


def request_stop() -> None:
    """Ask every running validated RK4 kernel to stop before its next configuration (the
    CLI's SIGTERM and SIGINT handlers: the kernels release the GIL and see no signal, so a
    long chunk ran on for minutes after one); :func:`run` then raises :class:`Stopped`.
    Until :func:`clear_stop`, every call stops at once.

    Examples
    --------
    >>> request_stop(); stop_requested()
    True
    >>> clear_stop(); stop_requested()
    False
    """
    _STOP[0] = 1


def clear_stop(timeout: float = 60.0) -> None:
    """Let the kernels run again (after :func:`request_stop`), once the ranges already queued
    on the pool have ended (they end at their next configuration while the stop holds; a
    caller that left them, as a command ended by a SIGTERM does, would otherwise let them
    run whole), or after ``timeout`` seconds."""
    if _STOP[0]:
        with _IDLE:
            _IDLE.wait_for(lambda: _PENDING[0] <= 0, timeout=timeout)
    _STOP[0] = 0


def stop_requested() -> bool:
    """:func:`request_stop` was called and not cleared since."""
    return bool(_STOP[0])


def _event_arrays(tb: Any) -> tuple:
    """The kernel's event tables of :class:`symabs.rigorous.events.EventTables` (coef,
    (hmid, hlo, hhi), eL, the two graded subdivisions), or arrays of the same types when
    there are no events (never read then)."""
    if tb is None:
        z9, z1 = np.zeros((9, 1)), np.zeros(1)
        return (np.zeros((2, 3)), np.zeros((3, 2)), np.zeros((1, 2)), z9, z1, z9, z1)
    g = len(tb.sub_a[1])
    return (
        np.ascontiguousarray(tb.coef),
        np.ascontiguousarray(np.stack([tb.hmid, tb.hlo, tb.hhi])),
        np.ascontiguousarray(tb.eL),
        np.ascontiguousarray(tb.sub_a[0].reshape(9, g)),
        np.ascontiguousarray(tb.sub_a[1]),
        np.ascontiguousarray(tb.sub_b[0].reshape(9, len(tb.sub_b[1]))),
        np.ascontiguousarray(tb.sub_b[1]),
    )


#: Programs with a straight-line module (:func:`specialize`): id -> (program, module); the
#: program is kept so that its id is not reused while it is here.
_TAPES: dict[int, tuple[Program, Any]] = {}


def _tape(prog: Program) -> Any:
    """The straight-line module :func:`specialize` registered for ``prog``, or None."""
    got = _TAPES.get(id(prog))
    return got[1] if got is not None and got[0] is prog else None


def tapes_enabled() -> bool:
    """Long builds may run with a tape's unrolled module (not ``SYMABS_TAPES=0``)."""
    return not _tapes_off()


def _tapes_off() -> bool:
    """``SYMABS_TAPES=0``; any value other than 0, 1 or empty is warned about once (as
    ``SYMABS_KERNEL``) and read as the default (on)."""
    value = os.environ.get("SYMABS_TAPES", "").strip()
    if value not in ("", "0", "1") and ("SYMABS_TAPES", value) not in _WARNED:
        import warnings

        _WARNED.add(("SYMABS_TAPES", value))
        msg = (
            f"SYMABS_TAPES must be 0 or 1 (or unset); got {value!r}: using the default "
            "(unrolled tapes for long builds)"
        )
        warnings.warn(msg, UserWarning, stacklevel=3)
    return value == "0"


def specialize(prog: Program) -> bool:
    """Run :func:`run` for ``prog`` with its straight-line module (:mod:`symabs.rigorous.compiled.tapes`:
    the tape unrolled, the same values bit for bit; its first compilation on a machine takes
    30-60 s on the 2-core machine, more for a larger tape; then numba's disk cache loads it).
    False (nothing changes) when the tape is
    outside the generator, no cache directory is writable, ``SYMABS_TAPES=0`` or
    :func:`ready` fails."""
    if _tape(prog) is not None:
        return True
    if _tapes_off() or not ready():
        return False
    from . import tapes as compiled_tapes

    try:
        mod = compiled_tapes.load(prog)
    except (ImportError, OSError, RuntimeError, ValueError, SyntaxError):  # a damaged cache
        return False
    if mod is None:
        return False
    if len(_TAPES) >= 64:
        _TAPES.clear()
    _TAPES[id(prog)] = (prog, mod)
    try:  # compile (or load) it now
        _one_plain_step(prog, np.zeros((1, prog.max_row + 1, prog.n)))
    except Exception:
        del _TAPES[id(prog)]
        return False
    return True


#: Work (estimated seconds, compiled) from which :func:`specialize_for` builds a tape's
#: straight-line module: its first compilation takes 30-60 s on the 2-core machine and then
#: halves the time per pattern (agent 4 of Section 6: 59 -> 31 us per pattern, 2 threads).
SPECIALIZE_SECONDS = 60.0


def specialize_for(prog: Program | None, seconds: float, say: Any = None) -> bool:
    """:func:`specialize` ``prog`` for work estimated at ``seconds``: when it is at least
    :data:`SPECIALIZE_SECONDS`, or when the module is compiled on this machine already
    (:func:`symabs.rigorous.compiled.tapes.cached`: then it costs nothing).  ``say`` (a callable of
    one string) is told before a first compilation.  Work under 1 s is left to the
    interpreter: it would gain under 0.5 s, and finding the cached module (generating the
    source to hash it) costs about 20 ms, more than agent 1's whole table."""
    if prog is None or seconds < 1.0 or _tapes_off() or not available():
        return False
    from . import tapes as compiled_tapes

    if compiled_tapes.cached(prog):
        return specialize(prog)
    if seconds >= SPECIALIZE_SECONDS:
        if say is not None and _tape(prog) is None:
            say(
                "compiling the field's unrolled tape for this long build (once per machine, "
                "about a minute)"
            )
        return specialize(prog)
    return False


def ranges_in_threads(kernel: Any, start: int, stop: int, args: tuple, least: int) -> None:
    """``kernel(*args, lo, hi)`` over ranges ``lo .. hi - 1`` splitting ``start .. stop - 1``,
    in threads when every range has at least ``least`` rows (the kernel releases the GIL,
    and each row's outputs depend on that row only, not on the split)."""
    rows = stop - start
    workers = max(1, min(_cores(), rows // max(least, 1)))
    if workers == 1:
        kernel(*args, start, stop)
        return
    pieces = max(workers, min(workers * PIECES_PER_WORKER, rows // max(least, 1)))
    bounds = start + np.linspace(0, rows, pieces + 1).astype(np.int64)
    _in_pool(workers, lambda lo, hi: kernel(*args, lo, hi), bounds)


#: Ranges per worker thread (the threads take them in turn, so a core another process
#: slows does not hold the others up; no effect on values: each row depends on itself only).
PIECES_PER_WORKER = 4
_POOL: list[ThreadPoolExecutor] = []  # one per process, of _cores() threads


def _in_pool(workers: int, run: Any, bounds: np.ndarray) -> None:
    """``run(lo, hi)`` for the consecutive ranges of ``bounds`` on the process's thread pool
    (created once, with one thread per core: starting threads per call cost seconds on a
    loaded machine; ``workers``, at most the cores, only sized the ranges); the first error
    is raised."""
    if not _POOL:
        _POOL.append(ThreadPoolExecutor(_cores(), thread_name_prefix="symabs-kernel"))
    pool = _POOL[0]

    def piece(lo: int, hi: int) -> None:
        try:
            run(lo, hi)
        finally:
            with _IDLE:
                _PENDING[0] -= 1
                _IDLE.notify_all()

    jobs = []
    for lo, hi in zip(bounds[:-1], bounds[1:], strict=True):
        with _IDLE:
            _PENDING[0] += 1
        try:
            jobs.append(pool.submit(piece, int(lo), int(hi)))
        except BaseException:  # not submitted: not pending
            with _IDLE:
                _PENDING[0] -= 1
                _IDLE.notify_all()
            raise
    for j in jobs:
        j.result()


#: The pool's ranges submitted and not yet ended (:func:`clear_stop` waits for none).
_PENDING = [0]
_IDLE = threading.Condition()


def _forget_pool() -> None:
    """A forked child has none of its parent's threads: it makes its own pool, with no
    range pending, its own condition (the parent's lock may have been held) and no stop."""
    global _IDLE
    _POOL.clear()
    _PENDING[0] = 0
    _IDLE = threading.Condition()
    _STOP[0] = 0


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_forget_pool)


def cores() -> int:
    """The cores this process may run on (the threads of :func:`ranges_in_threads`)."""
    return _cores()


def _cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


def no_law(n: int) -> tuple:
    """The ``law`` of :func:`dense_rk4` without controlled or exogenous rows (the plain
    field), in dimension n."""
    z = np.zeros((0, n))
    return (
        np.zeros(0, np.int64),
        np.zeros((1, 0, n)),
        np.zeros((1, 0)),
        z,
        z,
        np.zeros(0, np.int64),
        z,
        np.zeros(0),
    )


def dense_rk4(
    prog: Program, X0: np.ndarray, h: float, zi: np.ndarray, fi: np.ndarray, law: tuple
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(X, path, peak)`` of :func:`symabs.rigorous.integrate.rk4` with ``dense=True`` (from t0 = 0, steps
    of h) for the tape's field from X0 (R, n), with the closed-loop law of
    :mod:`symabs.apps.closed_loop` on the rows ``law[0]``; the same values bit for bit.

    ``law = (ctrl, f_ref, zeta, c, w, exo, exo_v, peak)``: controlled rows (G,), f_i(chi)
    on the half steps (2 steps + 1, G, n), a zeta table (T, G), c and w (G, n), exogenous
    rows (E,) and their velocities (E, n), and the peak |k| per controlled row so far
    (G,), returned updated; ``zi``, ``fi`` (steps, 3): the rows of the zeta table and of f_ref
    at the stage times t, t + h/2 and t + h.  No controlled rows: the plain field."""
    from . import kernels as K

    global _LOADED
    _LOADED = True
    X0 = np.ascontiguousarray(X0, dtype=float)
    steps, (R, n) = len(zi), X0.shape
    X, path = np.empty_like(X0), np.empty((2 * steps + 1, R, n))
    law = tuple(
        np.ascontiguousarray(x, dtype=np.int64 if j in (0, 5) else float) for j, x in enumerate(law)
    )
    K.dense_rk4(
        prog.op,
        prog.a,
        prog.b,
        prog.k,
        prog.width,
        prog.vargs,
        prog.cf,
        prog.roots,
        prog.rows,
        prog.n,
        X0,
        float(h),
        np.ascontiguousarray(zi, dtype=np.int64),
        np.ascontiguousarray(fi, dtype=np.int64),
        law,
        X,
        path,
    )
    return X, path, law[7]
