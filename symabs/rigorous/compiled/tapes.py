"""Straight-line kernels per tape: the interpreter of :mod:`symabs.rigorous.compiled.kernels`
(``_jets``/``_along`` and ``_field``) unrolled for one :class:`symabs.rigorous.compiled.rk4.Program`.

Why
---
The validated RK4 of a pattern table evaluates the same tape millions of times; in the
interpreter each evaluation walks the nodes, branches on the opcode, the widths and the
tangent flags, and moves every interval end through the work array ``J``.  For agent 4 of
Section 6 one evaluation along a box (two ``sat`` jets) took about 1.7-3.7 us, about ten
times the arithmetic it performs.  Here the generator walks the tape once, in Python, and
writes a numba function with one local variable per ``J`` entry, in which only the
data-dependent branches remain (``sat``: inside, outside or straddling; the exceptions of
the interval helpers).

Why the results are the same bit for bit
----------------------------------------
The generator is a symbolic run of the interpreter: each helper of
:mod:`symabs.rigorous.compiled.kernels` (``_jadd``, ``_jmul``, ``_jdiv``, ``_jsum``, ``_jnorm``,
``_select``, ``_jsat``, ``_field``) has a mirror here that emits, in the same order, the
same calls of the same scalar helpers (``_imul``, ``_idiv``, ``_lo``, ``_hi``, ``_min``,
``_max``, ``_isqr``, ``_isqrt``, imported from there) on the same operands, with the static
facts (widths, tangent flags, the order ``top``) decided at generation.  A read of a ``J``
entry the interpreter would not have written in this evaluation stops the generation
(:class:`Unsupported`; the interpreter is used), so no stale value is ever replaced by
another.  The driver (``_defect``, ``_rk4_node``, ``_locate``, ``_event_end``, ``_chunk``,
``validated_range``) is the source text of :mod:`symabs.rigorous.compiled.kernels`,
compiled again beside the generated ``_along``, ``_field`` and ``_branches`` (the field
with the branch of every ``sat``, for event location; :func:`module_source`).
``tests/test_compiled_tapes.py`` checks both the evaluations and whole validated runs bit
for bit against the interpreter.

Cost: compiling one tape's module takes about 30-60 s on the 2-core machine, more for a larger
tape (numba caches it on disk; the module's name is the hash of its source, of
:mod:`symabs.rigorous.compiled.kernels`' source and of numba's version), so
:func:`symabs.rigorous.compiled.rk4.specialize_for` uses it only for large work.
"""

from __future__ import annotations

import hashlib
import importlib.util
import inspect
import math
import os
import sys
import tempfile
from pathlib import Path
from typing import Any

from ...core.signing import cache_base, unsafe_reason

__all__ = [
    "Unsupported",
    "along_source",
    "field_source",
    "module_source",
    "load",
    "cached",
    "unsafe_reason",
]

CONST, POS, ADD, SUB, NEG, MUL, DIV, DOT, NORM, SAT, COMP, VEC = range(12)
_DRIVER = ("_defect", "_rk4_node", "_locate", "_event_end", "_chunk", "validated_range")
_HELPERS = (  # imported by the generated module from kernels
    *("_lo", "_hi", "_min", "_max", "_imul", "_idiv", "_isqr", "_isqrt", "_sqrt", "_ball"),
    *("_row_norm", "_inline", "_copy", "_finite", "_rk4_stage", "_borrow", "_keep"),
    *("_merged", "_work"),
    *("_NAN", "_INF", "_IMAX", "_GROW", "_FLOOR"),
)


_WARNED: set[str] = set()


class Unsupported(Exception):
    """The tape has a case the generator does not mirror; the interpreter is used."""


class _Gen:
    """Emits Python lines; ``J[(i, L, c)]`` is the name holding the interpreter's J[i, L, c]."""

    def __init__(self, prog: Any, top: int) -> None:
        self.p, self.top = prog, top
        self.N = len(prog.op) - 6
        self.W = [int(w) for w in prog.width]
        self.T = [bool(t) for t in prog.has_t]
        self.K: list[str] = ["True"] * len(prog.op)
        self.J: dict[tuple[int, int, int], str] = {}
        self.lines: list[str] = []
        self.ind = 1
        self.count = 0

    # -- emission -------------------------------------------------------------
    def emit(self, line: str) -> None:
        self.lines.append("    " * self.ind + line)

    def tmp(self) -> str:
        self.count += 1
        return f"t{self.count}"

    def columns(self, a: int, b: int) -> list[tuple[int, int, int]]:
        """(c, column of a, column of b) over the width of a binary node: a width-1 operand
        is broadcast (its column 0), as the interpreter's ``c if W[a] > 1 else 0``."""
        W = self.W
        return [(c, c if W[a] > 1 else 0, c if W[b] > 1 else 0) for c in range(max(W[a], W[b]))]

    def get(self, i: int, L: int, c: int) -> str:
        try:
            return self.J[(i, L, c)]
        except KeyError:
            raise Unsupported(f"read of J[{i}, {L}, {c}] before it is written") from None

    def put(self, i: int, L: int, c: int, expr: str) -> None:
        """J[i, L, c] = expr, into a fresh name (scratch rows and branches stay apart)."""
        name = self.tmp()
        self.emit(f"{name} = {expr}")
        self.J[(i, L, c)] = name

    def put2(self, i: int, L: int, c: int, expr: str) -> None:
        """J[i, L, c], J[i, L + 1, c] = expr (a pair)."""
        a, b = self.tmp(), self.tmp()
        self.emit(f"{a}, {b} = {expr}")
        self.J[(i, L, c)], self.J[(i, L + 1, c)] = a, b

    def pair(self, expr: str) -> tuple[str, str]:
        a, b = self.tmp(), self.tmp()
        self.emit(f"{a}, {b} = {expr}")
        return a, b

    def kflag(self, expr: str) -> str:
        if expr in ("True", "False"):
            return expr
        name = self.tmp()
        self.emit(f"{name} = {expr}")
        return name

    # -- the interpreter's helpers, mirrored --------------------------------------
    def comb(self, i, c, L, hx, xl, xh, hy, yl, yh, sign):
        if hy and sign < 0:
            yl, yh = self.pair(f"-{yh}, -{yl}")
        if not hx:
            self.J[(i, L, c)], self.J[(i, L + 1, c)] = yl, yh
        elif not hy:
            self.J[(i, L, c)], self.J[(i, L + 1, c)] = xl, xh
        else:
            self.put2(i, L, c, f"_lo({xl} + {yl}), _hi({xh} + {yh})")

    def jadd(self, x, y, i, sign):
        W, T, top = self.W, self.T, self.top
        w = max(W[x], W[y])
        for c, cx, cy in self.columns(x, y):
            if sign > 0:
                lo = f"_lo({self.get(x, 0, cx)} + {self.get(y, 0, cy)})"
                hi = f"_hi({self.get(x, 1, cx)} + {self.get(y, 1, cy)})"
            else:
                lo = f"_lo({self.get(x, 0, cx)} - {self.get(y, 1, cy)})"
                hi = f"_hi({self.get(x, 1, cx)} - {self.get(y, 0, cy)})"
            self.put2(i, 0, c, f"{lo}, {hi}")
            for L in range(2, top + 1, 2):
                self.comb(
                    i,
                    c,
                    L,
                    T[x],
                    self.get(x, L, cx),
                    self.get(x, L + 1, cx),
                    T[y],
                    self.get(y, L, cy),
                    self.get(y, L + 1, cy),
                    sign,
                )
        W[i], T[i] = w, T[x] or T[y]
        self.K[i] = self._and(self.K[x], self.K[y])

    def _and(self, a: str, b: str) -> str:
        if a == "False" or b == "False":
            return "False"
        if a == "True":
            return b
        if b == "True":
            return a
        return self.kflag(f"{a} and {b}")

    def jmul(self, a, b, i):
        W, T, top = self.W, self.T, self.top
        w = max(W[a], W[b])
        ha, hb = T[a], T[b]
        for c, ca, cb in self.columns(a, b):
            al, ah, bl, bh = (
                self.get(a, 0, ca),
                self.get(a, 1, ca),
                self.get(b, 0, cb),
                self.get(b, 1, cb),
            )
            self.put2(i, 0, c, f"_imul({al}, {ah}, {bl}, {bh})")
            for L in range(2, top + 1, 2):
                xl = xh = yl = yh = "0.0"
                if ha:
                    xl, xh = self.pair(
                        f"_imul({bl}, {bh}, {self.get(a, L, ca)}, {self.get(a, L + 1, ca)})"
                    )
                if hb:
                    yl, yh = self.pair(
                        f"_imul({al}, {ah}, {self.get(b, L, cb)}, {self.get(b, L + 1, cb)})"
                    )
                self.comb(i, c, L, ha, xl, xh, hb, yl, yh, 1)
            if ha and hb and top == 4:
                pl, ph = self.pair(
                    f"_imul({self.get(a, 2, ca)}, {self.get(a, 3, ca)}, "
                    f"{self.get(b, 2, cb)}, {self.get(b, 3, cb)})"
                )
                pl, ph = self.pair(f"_imul(2.0, 2.0, {pl}, {ph})")
                self.put2(
                    i, 4, c, f"_lo({self.get(i, 4, c)} + {pl}), _hi({self.get(i, 5, c)} + {ph})"
                )
        W[i], T[i] = w, ha or hb
        self.K[i] = self._and(self.K[a], self.K[b])

    def jdiv(self, a, b, i):
        W, T, top = self.W, self.T, self.top
        w = max(W[a], W[b])
        ha, hb = T[a], T[b]
        il, ih = self.pair(f"_idiv(1.0, 1.0, {self.get(b, 0, 0)}, {self.get(b, 1, 0)})")
        for c, ca, cb in self.columns(a, b):
            bl, bh = self.get(b, 0, cb), self.get(b, 1, cb)
            ql, qh = self.pair(f"_idiv({self.get(a, 0, ca)}, {self.get(a, 1, ca)}, {bl}, {bh})")
            self.J[(i, 0, c)], self.J[(i, 1, c)] = ql, qh
            if not (ha or hb):
                continue
            if cb > 0:
                il, ih = self.pair(f"_idiv(1.0, 1.0, {bl}, {bh})")
            tl = th = "0.0"
            if hb:
                tl, th = self.pair(f"_imul({ql}, {qh}, {self.get(b, 2, cb)}, {self.get(b, 3, cb)})")
            self.comb(i, c, 2, ha, self.get(a, 2, ca), self.get(a, 3, ca), hb, tl, th, -1)
            self.put2(i, 2, c, f"_imul({il}, {ih}, {self.get(i, 2, c)}, {self.get(i, 3, c)})")
            if top < 4:
                continue
            if hb:
                tl, th = self.pair(
                    f"_imul({self.get(i, 2, c)}, {self.get(i, 3, c)}, "
                    f"{self.get(b, 2, cb)}, {self.get(b, 3, cb)})"
                )
                tl, th = self.pair(f"_imul(2.0, 2.0, {tl}, {th})")
            self.comb(i, c, 4, ha, self.get(a, 4, ca), self.get(a, 5, ca), hb, tl, th, -1)
            if hb:
                tl, th = self.pair(f"_imul({ql}, {qh}, {self.get(b, 4, cb)}, {self.get(b, 5, cb)})")
                self.comb(i, c, 4, True, self.get(i, 4, c), self.get(i, 5, c), True, tl, th, -1)
            self.put2(i, 4, c, f"_imul({il}, {ih}, {self.get(i, 4, c)}, {self.get(i, 5, c)})")
        W[i], T[i] = w, ha or hb
        self.K[i] = self._and(self.K[a], self.K[b])

    def jsum(self, x, i):
        for L in range(0, self.top + 1, 2):
            if L > 0 and not self.T[x]:
                break
            lo, hi = self.get(x, L, 0), self.get(x, L + 1, 0)
            for c in range(1, self.W[x]):
                lo, hi = self.pair(
                    f"_lo({lo} + {self.get(x, L, c)}), _hi({hi} + {self.get(x, L + 1, c)})"
                )
            self.J[(i, L, 0)], self.J[(i, L + 1, 0)] = lo, hi
        self.W[i], self.T[i], self.K[i] = 1, self.T[x], self.K[x]

    def norm_value(self, x):
        lo, hi = self.pair(f"_isqr({self.get(x, 0, 0)}, {self.get(x, 1, 0)})")
        for c in range(1, self.W[x]):
            sl, sh = self.pair(f"_isqr({self.get(x, 0, c)}, {self.get(x, 1, c)})")
            lo, hi = self.pair(f"_lo({lo} + {sl}), _hi({hi} + {sh})")
        return self.pair(f"_isqrt(_max({lo}, 0.0), {hi})")

    def jnorm(self, x, i, floor, use_floor, nl, nh):
        if use_floor:
            nl, nh = self.pair(f"_max({nl}, {floor}), _max({nh}, {floor})")
        self.J[(i, 0, 0)], self.J[(i, 1, 0)] = nl, nh
        self.W[i] = 1
        if not self.T[x]:
            self.T[i], self.K[i] = False, self.K[x]
            return
        y1l = y1h = sl = sh = "0.0"
        for c in range(self.W[x]):
            ul, uh = self.pair(f"_idiv({self.get(x, 0, c)}, {self.get(x, 1, c)}, {nl}, {nh})")
            ul, uh = self.pair(f"_max({ul}, -1.0), _min({uh}, 1.0)")
            pl, ph = self.pair(f"_imul({ul}, {uh}, {self.get(x, 2, c)}, {self.get(x, 3, c)})")
            ql = qh = "0.0"
            if self.top == 4:
                ql, qh = self.pair(
                    f"_imul({self.get(x, 2, c)}, {self.get(x, 3, c)}, "
                    f"{self.get(x, 2, c)}, {self.get(x, 3, c)})"
                )
                rl, rh = self.pair(
                    f"_imul({self.get(x, 0, c)}, {self.get(x, 1, c)}, "
                    f"{self.get(x, 4, c)}, {self.get(x, 5, c)})"
                )
                ql, qh = self.pair(f"_lo({ql} + {rl}), _hi({qh} + {rh})")
            if c == 0:
                y1l, y1h, sl, sh = pl, ph, ql, qh
            else:
                y1l, y1h = self.pair(f"_lo({y1l} + {pl}), _hi({y1h} + {ph})")
                sl, sh = self.pair(f"_lo({sl} + {ql}), _hi({sh} + {qh})")
        self.J[(i, 2, 0)], self.J[(i, 3, 0)] = y1l, y1h
        self.T[i] = True
        self.K[i] = self._and(self.K[x], self.kflag(f"{nl} > 0"))
        if self.top < 4:
            return
        pl, ph = self.pair(f"_imul({y1l}, {y1h}, {y1l}, {y1h})")
        sl, sh = self.pair(f"_lo({sl} + -{ph}), _hi({sh} + -{pl})")
        il, ih = self.pair(f"_idiv(1.0, 1.0, {nl}, {nh})")
        self.put2(i, 4, 0, f"_imul({il}, {ih}, {sl}, {sh})")

    def select_into(self, a, b, i, outside):
        """_select(m_in=False, m_out=outside) written straight into node i's names."""
        W, T, top = self.W, self.T, self.top
        w = max(W[a], W[b])
        for c, ca, cb in self.columns(a, b):
            for L in range(0, top + 1, 2):
                if L > 0 and not (T[a] or T[b]):
                    break
                al, ah = (
                    (self.get(a, L, ca), self.get(a, L + 1, ca))
                    if (L == 0 or T[a])
                    else ("0.0", "0.0")
                )
                bl, bh = (
                    (self.get(b, L, cb), self.get(b, L + 1, cb))
                    if (L == 0 or T[b])
                    else ("0.0", "0.0")
                )
                lo, hi = _canon(i, L, c), _canon(i, L + 1, c)
                self.emit(f"if {outside}:")
                self.emit(f"    {lo}, {hi} = {bl}, {bh}")
                self.emit("else:")
                self.emit(f"    {lo}, {hi} = _min({al}, {bl}), _max({ah}, {bh})")
        return w

    def jsat(self, x, r, i):
        W, T, top, s = self.W, self.T, self.top, self.N
        pl, ph = self.norm_value(x)
        rl, rh = self.get(r, 0, 0), self.get(r, 1, 0)
        outside = self.kflag(f"{pl} > {rh}")
        Ti = T[x] or T[r]
        levels = range(top + 2) if Ti else range(2)
        before = dict(self.J)
        k = f"k{i}"
        self.emit(f"if {ph} < {rl}:")
        self.ind += 1
        for c in range(W[x]):
            for L in levels:
                v = self.get(x, L, c) if (L < 2 or T[x]) else "0.0"
                self.emit(f"{_canon(i, L, c)} = {v}")
        self.emit(f"{k} = {self.K[x]}")
        self.ind -= 1
        self.emit("else:")
        self.ind += 1
        self.jnorm(x, s, rl, True, pl, ph)
        self.jdiv(x, s, s + 1)
        for c in range(W[s + 1]):
            self.put(s + 1, 0, c, f"_max({self.get(s + 1, 0, c)}, -1.0)")
            self.put(s + 1, 1, c, f"_min({self.get(s + 1, 1, c)}, 1.0)")
        self.jmul(r, s + 1, s + 2)
        o = s + 2
        for c in range(W[o]):
            cx = c if W[x] > 1 else 0
            self.put(o, 0, c, f"_max({self.get(o, 0, c)}, _min({self.get(x, 0, cx)}, 0.0))")
            self.put(o, 1, c, f"_min({self.get(o, 1, c)}, _max({self.get(x, 1, cx)}, 0.0))")
        w = self.select_into(x, o, i, outside)
        if w != W[x] or (T[x] or T[o]) != Ti:
            raise Unsupported("sat: the branches disagree on width or tangents")
        self.emit(f"{k} = {outside} and {self.K[o]}")
        self.ind -= 1
        self.J = {key: v for key, v in before.items() if key[0] < self.N}  # scratch is stale
        for c in range(W[x]):
            for L in levels:
                self.J[(i, L, c)] = _canon(i, L, c)
        self.emit(f"if not {rl} > 0:")
        for c in range(W[x]):
            self.emit(f"    {_canon(i, 0, c)}, {_canon(i, 1, c)} = _NAN, _NAN")
        W[i], T[i], self.K[i] = W[x], Ti, k

    # -- the tape ---------------------------------------------------------------
    def node(self, i: int) -> None:
        p, W, T, top = self.p, self.W, self.T, self.top
        o, a, b, kk = int(p.op[i]), int(p.a[i]), int(p.b[i]), int(p.k[i])
        if o == CONST:
            for c in range(W[i]):
                self.J[(i, 0, c)] = _lit(p.cj[i, 0, c])
                self.J[(i, 1, c)] = _lit(p.cj[i, 1, c])
            for c in range(4):  # never written: the zeros of the work array
                for L in range(2, 6):
                    self.J[(i, L, c)] = "0.0"
            self.K[i] = "True" if bool(p.cok[i]) else "False"
        elif o == POS:
            for c in range(int(p.n)):
                for L in range(top + 2):
                    self.put(i, L, c, f"cur[{L}, {kk}, {c}]")
            self.K[i] = "True"
        elif o in (ADD, SUB):
            self.jadd(a, b, i, 1 if o == ADD else -1)
        elif o == NEG:
            for c in range(W[a]):
                for L in range(0, top + 1, 2):
                    if L == 0 or T[a]:
                        self.put2(i, L, c, f"-{self.get(a, L + 1, c)}, -{self.get(a, L, c)}")
            self.K[i] = self.K[a]
        elif o == MUL:
            self.jmul(a, b, i)
        elif o == DIV:
            self.jdiv(a, b, i)
        elif o == DOT:
            self.jmul(a, b, self.N)
            self.jsum(self.N, i)
            self.J = {key: v for key, v in self.J.items() if key[0] < self.N}
        elif o == NORM:
            nl, nh = self.norm_value(a)
            self.jnorm(a, i, "0.0", False, nl, nh)
        elif o == SAT:
            self.jsat(a, b, i)
        elif o == COMP:
            for L in range(top + 2):
                if L < 2 or T[a]:
                    self.J[(i, L, 0)] = self.get(a, L, kk)
            self.K[i] = self.K[a]
        elif o == VEC:
            ks = []
            for c in range(W[i]):
                q = int(p.vargs[kk + c])
                for L in range(top + 2):
                    self.J[(i, L, c)] = self.get(q, L, 0) if (L < 2 or T[q]) else "0.0"
                ks.append(self.K[q])
            ok = "True"
            for kq in ks:
                ok = self._and(ok, kq)
            self.K[i] = ok
        else:
            raise Unsupported(f"opcode {o}")
        if (int(p.width[i]), bool(p.has_t[i])) != (W[i], T[i]):
            raise Unsupported(f"node {i}: width or tangents differ from the tape's")

    def body(self) -> list[str]:
        p, top = self.p, self.top
        self.emit("g[:] = 0.0")  # first: fewer live values across the memset (g is not cur)
        for i in range(self.N):
            self.node(i)
        ok = "True"
        for rt, row in zip(p.roots.tolist(), p.rows.tolist(), strict=True):
            for c in range(int(p.n)):
                cc = c if self.W[rt] > 1 else 0
                for L in range(top + 2):
                    if L < 2 or self.T[rt]:
                        self.emit(f"g[{L}, {row}, {c}] = {self.get(rt, L, cc)}")
            ok = self._and(ok, self.K[rt])
        self.emit(f"return {ok}")
        return self.lines


def _lit(x: float) -> str:
    """Python source of the float ``x`` exactly (repr round-trips; -0.0 keeps its sign), so
    a constant of the tape is compiled into the module instead of read from ``prog``."""
    v = float(x)
    if v != v:
        return "_NAN"
    if v in (math.inf, -math.inf):
        return "_INF" if v > 0 else "(-_INF)"
    return f"({v!r})"


def _canon(i: int, L: int, c: int) -> str:
    return f"n{i}_{L}_{c}"


def along_source(prog: Any) -> str:
    """``_along(prog, J, T, K, W, cur, g, top)`` of :mod:`symabs.rigorous.compiled.kernels` unrolled
    for ``prog`` (``top`` 2 or 4; ``J, T, K, W`` are not used)."""
    lines = [
        "@_inline",
        "def _along(prog, J, T, K, W, cur, g, top):  # noqa",
        "    if top == 2:",
    ]
    two, four = _Gen(prog, 2), _Gen(prog, 4)
    two.ind = four.ind = 2
    lines += two.body()
    lines.append("    else:")
    four.count = two.count
    lines += four.body()
    return "\n".join(lines) + "\n"


def field_source(prog: Any, branches: bool = False) -> str:
    """``_field(prog, F, X, out)`` of :mod:`symabs.rigorous.compiled.kernels` unrolled for ``prog``
    (``F`` is not used); with ``branches``, ``_branches(prog, F, X, out, M)`` (the same
    values, and ``M[i] = nv < r`` of every sat node i, as the kernels' ``_branches``)."""
    N, n = len(prog.op) - 6, int(prog.n)
    W = [int(w) for w in prog.width]
    head = "_branches(prog, F, X, out, M)" if branches else "_field(prog, F, X, out)"
    out = ["@_inline", f"def {head}:  # noqa", "    out[:] = 0.0"]  # first: out is not X

    def f(i: int, c: int) -> str:
        return f"f{i}_{c}"

    for i in range(N):
        o, a, b, kk, w = int(prog.op[i]), int(prog.a[i]), int(prog.b[i]), int(prog.k[i]), W[i]
        if o == CONST:
            out += [f"    {f(i, c)} = {_lit(prog.cf[i, c])}" for c in range(w)]
        elif o == POS:
            out += [f"    {f(i, c)} = X[{kk}, {c}]" for c in range(n)]
        elif o == NEG:
            out += [f"    {f(i, c)} = -{f(a, c)}" for c in range(w)]
        elif o == COMP:
            out.append(f"    {f(i, 0)} = {f(a, kk)}")
        elif o == VEC:
            out += [f"    {f(i, c)} = {f(int(prog.vargs[kk + c]), 0)}" for c in range(w)]
        elif o in (NORM, SAT):
            out.append(f"    s{i} = {f(a, 0)} * {f(a, 0)}")
            out += [f"    s{i} = s{i} + {f(a, c)} * {f(a, c)}" for c in range(1, W[a])]
            if o == NORM:
                out.append(f"    {f(i, 0)} = math.sqrt(s{i})")
            else:
                out += [
                    f"    nv{i} = math.sqrt(s{i})",
                    f"    rr{i} = {f(b, 0)}",
                    f"    sc{i} = 1.0 if nv{i} < rr{i} else rr{i} / (1.0 if nv{i} == 0 else nv{i})",
                ]
                if branches:
                    out.append(f"    M[{i}] = nv{i} < rr{i}")
                out += [f"    {f(i, c)} = {f(a, c)} * sc{i}" for c in range(w)]
        elif o in (ADD, SUB, MUL, DOT, DIV):
            sym = {ADD: "+", SUB: "-", MUL: "*", DOT: "*", DIV: "/"}[o]
            wab = max(W[a], W[b])
            for c in range(wab):
                x = f(a, c if W[a] > 1 else 0)
                y = f(b, c if W[b] > 1 else 0)
                out.append(f"    {f(i, c)} = {x} {sym} {y}")
            if o == DOT:
                out += [f"    {f(i, 0)} = {f(i, 0)} + {f(i, c)}" for c in range(1, wab)]
        else:
            raise Unsupported(f"opcode {o}")
    for rt, row in zip(prog.roots.tolist(), prog.rows.tolist(), strict=True):
        out += [f"    out[{row}, {c}] = {f(rt, c if W[rt] > 1 else 0)}" for c in range(n)]
    return "\n".join(out) + "\n"


def module_source(prog: Any) -> str:
    """A module with the unrolled ``_along`` and ``_field`` of ``prog`` and the driver of
    :mod:`symabs.rigorous.compiled.kernels` (its source text, bound to them)."""
    from . import kernels as K

    head = [
        '"""Generated by symabs.rigorous.compiled.tapes for one tape; do not edit."""',
        "import math",
        "import numpy as np",
        "from symabs.rigorous.compiled.signed_cache import signed_jit",
        f"from symabs.rigorous.compiled.kernels import {', '.join(_HELPERS)}",
        '_jit = signed_jit(error_model="numpy", nogil=True)',
        "",
    ]
    driver = [inspect.getsource(getattr(K, name)) for name in _DRIVER]
    return (
        "\n".join(head)
        + "\n"
        + along_source(prog)
        + "\n"
        + field_source(prog)
        + "\n"
        + field_source(prog, branches=True)
        + "\n"
        + "\n".join(driver)
    )


def _cache_dir() -> Path | None:
    """Where generated modules live: ``SYMABS_CACHE_DIR``, else the user cache
    (``$XDG_CACHE_HOME`` or ``~/.cache``) under ``symabs/tapes``; None when not usable.

    numba loads its cache index (a pickle) from ``tapes/__pycache__``: whoever can write
    there runs code in the next build.  So a directory is used only when it and its
    ``__pycache__`` are real directories (no symlink) owned by this user and writable by
    nobody else, and every file in them is this user's; the directories are created 0700.
    Otherwise the build runs without unrolled tapes (same results, slower) and says why.
    The content of numba's files is checked too (:mod:`symabs.rigorous.compiled.signed_cache`:
    only files whose sha256 the signed index records are unpickled)."""
    root = os.environ.get("SYMABS_CACHE_DIR")
    base = Path(root) if root else None
    try:
        base = cache_base()  # Path.home() raises without a home directory
        path = base / "tapes"
        for d in (base, path):
            if not d.exists():
                d.mkdir(mode=0o700, parents=True)
        why = unsafe_reason(base) or unsafe_reason(path)
        pyc = path / "__pycache__"
        if why is None and os.path.lexists(pyc):
            why = unsafe_reason(pyc)
        for d in (path, pyc) if why is None and os.path.isdir(pyc) else (path,):
            why = why or next((f"{f} is not this user's" for f in d.iterdir() if _foreign(f)), None)
        if why is None and not os.access(path, os.W_OK):
            why = "is not a writable directory"
        numba_dir = os.environ.get("NUMBA_CACHE_DIR")  # numba then keeps its index there
        if why is None and numba_dir and os.path.lexists(numba_dir):
            bad = unsafe_reason(Path(numba_dir))
            why = None if bad is None else f"is not used: NUMBA_CACHE_DIR={numba_dir!r} {bad}"
    except (OSError, RuntimeError) as exc:  # not writable, or no home directory
        why = f"is not a writable directory ({exc})"
    if why is not None:
        key = root or str(base or "~/.cache/symabs")
        quiet = not root and why.startswith("is not a writable directory")  # e.g. no home
        if key not in _WARNED and not quiet:  # say why it is not used
            import warnings

            _WARNED.add(key)
            msg = (
                f"SYMABS_CACHE_DIR={key!r} {why}: long builds run without unrolled tapes"
                if root
                else f"the tape cache {key!r} {why}: long builds run without unrolled tapes"
            )
            warnings.warn(msg, UserWarning, stacklevel=2)
        return None
    return path


def _foreign(path: Path) -> bool:
    """``path`` (not followed) is not owned by this user, or is writable by others."""
    st = os.lstat(path)
    return st.st_uid != os.getuid() or bool(st.st_mode & 0o022)


def _name_and_source(prog: Any) -> tuple[str, str]:
    import numba

    from . import kernels as compiled_kernels

    src = module_source(prog)
    # the helpers are imported, not copied: a change to them must give another module (numba's
    # cache of a file is keyed on that file alone)
    kernels = Path(compiled_kernels.__file__).read_bytes()
    h = hashlib.sha256(src.encode() + kernels + numba.__version__.encode()).hexdigest()[:24]
    return f"symabs_tape_{h}", src


def cached(prog: Any) -> bool:
    """numba has compiled ``prog``'s module on this machine before (its cache index of
    ``validated_range`` is there), so :func:`load` and the first run cost no compilation."""
    try:
        name, _ = _name_and_source(prog)
    except (Unsupported, OSError):
        return False
    where = _cache_dir()
    if where is None:
        return False
    from .signed_cache import recorded  # numba loads only what the signed index records

    found = (where / "__pycache__").glob(f"{name}.validated_range-*.nbi")
    return any(recorded(f) is not None for f in found)


def load(prog: Any) -> Any:
    """The compiled module of ``prog`` (generated, written once under :func:`_cache_dir`,
    imported; numba compiles it on first use and caches it beside it), or None when the
    generator does not cover the tape or no cache directory is writable."""
    try:
        name, src = _name_and_source(prog)
    except Unsupported:
        return None
    if name in sys.modules:
        return sys.modules[name]
    where = _cache_dir()
    if where is None:
        return None
    path = where / f"{name}.py"
    if not path.exists() or path.read_bytes() != src.encode():  # absent or damaged: rewrite
        fd, tmp = tempfile.mkstemp(dir=where, prefix=f".{name}.", suffix=".tmp")
        with os.fdopen(fd, "w") as f:
            f.write(src)
        os.replace(tmp, path)
    spec = importlib.util.spec_from_file_location(name, path)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    try:
        spec.loader.exec_module(mod)
    except BaseException:
        del sys.modules[name]
        raise
    return mod
