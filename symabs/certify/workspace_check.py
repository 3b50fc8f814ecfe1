"""The rows of the workspace check (``agent.i.workspace``, remark:post:nonempty) and their
three-way decision (:mod:`symabs.certify.workspace`): each row's validated endpoint, whether
the engine's one rule selects a cell of W at every own cell (*has a successor*), whether a
configuration provably blocks, and the count of the undecided ones, as the engine counts them
(:func:`symabs.model.cells.empty_posts`).

Decisions are exact: floats decide only where an outward-rounded bound separates them from
the threshold (:meth:`WorkspaceCheck.sd_upper`), the rest is decided in rationals.
"""

from __future__ import annotations

import contextlib
import itertools
import math
import os
import weakref
from collections.abc import Iterator
from dataclasses import dataclass
from fractions import Fraction
from typing import TYPE_CHECKING

import numpy as np

from ..core.exact import frac_of_mpf
from ..model.ball_cells import ball_cells, local_ball_cells
from ..model.cell_counts import EmptyPosts, beyond, empty_posts, landing
from ..model.symmetry import SignedPermutation, symmetry_group
from ..model.trajectories import ReferenceSystem
from ..rigorous.integrate import reference_margin
from ..rigorous.lattice import lattice_error
from .budget import Clock

if TYPE_CHECKING:  # pragma: no cover
    from ..theory.design import Design

__all__ = [
    "WorkspaceCheck",
    "WorkspaceRows",
    "COARSE_TOL",
    "kernel_choice",
    "NUMPY_FOR_RUN",
]

#: the first pass's tolerance, relative to the smallest cell side (margins matter near W only)
COARSE_TOL = 1e-3
_BAND = 1e-9  # rows the interval test leaves this close (relative) to r_i - eps: decided exactly


@dataclass
class WorkspaceRows:
    """Own-cell boxes lo..hi (R, n) and centres: ``c = x_G + delta`` for the exact centre
    x_G of each own cell (translation invariant), or ``c = delta`` absolute (then lo = hi)."""

    lo: np.ndarray
    hi: np.ndarray
    delta: np.ndarray
    eps: np.ndarray
    relative: bool

    def take(self, k: np.ndarray) -> WorkspaceRows:
        """The rows ``k``."""
        return WorkspaceRows(self.lo[k], self.hi[k], self.delta[k], self.eps[k], self.relative)


class WorkspaceCheck:
    """One agent's rows and the three-way decision of the module docstring."""

    def __init__(self, D: Design, i: str, clock: Clock) -> None:
        self.D, self.i, self.clock = D, i, clock
        self.grid = D.required_grid()
        self.ref = ReferenceSystem.build(D.spec, i, D.parameters.m)
        self.A, self.n = len(self.ref.order), self.grid.dimension
        self.N = np.array(self.grid.counts, dtype=np.int64)
        self.h = np.array([float(x) for x in self.grid.h])
        self.L_F = D.field_lipschitz()
        z = D.agents[i].zeta
        self.r_lo = z.radius_lower()
        exact = z.radius_exact()
        self.r_hi = exact if exact is not None else frac_of_mpf(z.radius_iv(40).b)
        r_up = float(self.r_hi)
        self.r_up = r_up if Fraction(r_up) >= self.r_hi else math.nextafter(r_up, math.inf)
        r = float(self.r_lo)
        self.r = r if Fraction(r) <= self.r_lo else math.nextafter(r, -math.inf)
        self.group = self._group() if self.ref.translation_invariant else []
        self.fast = True  # the cheap first pass (_first_pass) pays off
        self.step_s = 0.0  # the slowest (CPU) seconds per row and RK4 step integrated so far
        self.pick = np.array(list(itertools.product(range(2), repeat=self.n)))  # (V, n)
        self.h_iv = _enclose(self.grid.h)
        self.lo_iv = _enclose(self.grid.lo)

    def _group(self) -> list[SignedPermutation]:
        """The proved coordinate symmetries of the reference IVP on this grid
        (:func:`symabs.model.symmetry.symmetry_group`, identity first): each permutes only
        axes of equal cell side and count, so it maps the grid, W and the own-cell boxes of
        the patterns onto themselves (a negated axis reflects c -> N - 1 - c), and
        chi(Q p) = Q chi(p): every decision of this check (exact) is the same on an orbit."""
        dyn = self.ref.dyn
        roots = [
            dyn.exprs[a].root
            for a, mv in zip(self.ref.order, self.ref.moving, strict=True)
            if mv and dyn.exprs[a] is not None and not dyn.exprs[a].is_zero
        ]
        return symmetry_group(roots, self.n, self.grid.h, self.grid.counts)

    def orbits(self, rel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(indices of the patterns of ``rel`` (P, A, n) that represent their orbit -- the
        least key among the images Q p --, the orbit sizes of those): an orbit meets the
        enumeration of all patterns once, at its representative."""
        if len(self.group) <= 1 or self.A == 1 or not len(rel):
            return np.arange(len(rel)), np.ones(len(rel), dtype=np.int64)
        spans = tuple(np.tile(2 * self.N - 1, self.A - 1))
        keys = np.stack(
            [
                np.ravel_multi_index(
                    tuple((q.apply(rel)[:, 1:, :] + (self.N - 1)).reshape(len(rel), -1).T), spans
                )
                for q in self.group
            ],
            axis=1,
        )
        rep = np.flatnonzero(keys[:, 0] == keys.min(axis=1))
        k = np.sort(keys[rep], axis=1)
        sizes = 1 + np.count_nonzero(k[:, 1:] != k[:, :-1], axis=1)
        return rep, sizes.astype(np.int64)

    # -- integration ------------------------------------------------------------------
    def integrate(
        self,
        cfg_or_rel: np.ndarray,
        relative: bool,
        tol: float | None,
        steps: int | None = None,
        depth: int | None = None,
    ):
        """``(delta, eps)``: the validated endpoint of each row (offsets from the own cell's
        centre, or absolute centres) and its proven margin; ``depth`` caps the halvings of
        :func:`symabs.rigorous.integrate.validated_rk4` (None: its default)."""
        X0 = (
            cfg_or_rel * self.h
            if relative
            else self.grid.centers(cfg_or_rel)  # absolute configurations
        )
        off = (
            [0] * self.n
            if relative
            else [a + h / 2 for a, h in zip(self.grid.lo, self.grid.h, strict=True)]
        )
        err = lattice_error(X0, off, self.grid.h, cfg_or_rel)
        steps = steps if steps is not None else 16 if tol is None else 64
        t0 = self.clock.now()  # in the budget's unit (CPU seconds)
        tol = COARSE_TOL * float(min(self.h)) if tol is None else tol
        with np.errstate(all="ignore"):
            if depth is None:
                X, eps, _ = self.ref.integrate_validated(
                    X0, self.D.dt, steps, L_F=self.L_F, x0_err=err, nodes=False, tol=tol
                )
            else:
                X, eps = reference_margin(
                    self.ref, X0, self.D.dt, steps, self.L_F, x0_err=err, tol=tol, max_depth=depth
                )
        delta = X[:, 0, :] - X0[:, 0, :] if relative else X[:, 0, :]
        if len(X0):
            self.step_s = max(self.step_s, (self.clock.now() - t0) / (len(X0) * steps))
        return delta, np.asarray(eps, dtype=float)

    def affords(self, rows: int, steps: int, depth: int) -> bool:
        """Whether ``rows`` rows of ``steps`` RK4 steps with up to ``depth`` halvings fit in
        the time left, at the slowest rate per row and step seen so far (:attr:`step_s`)."""
        return rows * steps * (1 + depth) * self.step_s <= self.clock.remaining()

    # -- the three-way decision -----------------------------------------------------------
    def corners(self, rows: WorkspaceRows) -> np.ndarray:
        """Centres relative to W's lower corner at the 2^n corners of each own-cell box
        (R, V, n); the signed distance to W is convex, so its largest value over the box
        is at a corner."""
        if not rows.relative:
            lo = np.array([float(x) for x in self.grid.lo])
            return (rows.delta - lo)[:, None, :]
        ends = np.stack([rows.lo, rows.hi], axis=1)  # (R, 2, n)
        pick = np.array(list(itertools.product(range(2), repeat=self.n)))  # (V, n)
        cells = ends[:, pick, np.arange(self.n)]  # (R, V, n)
        return (cells + 0.5) * self.h + rows.delta[:, None, :]

    def signed_distance(self, y: np.ndarray) -> np.ndarray:
        """dist(y, W) outside W, minus the depth inside (..., n) -> (...)."""
        L = self.N * self.h
        with np.errstate(invalid="ignore"):
            e = np.maximum(np.maximum(-y, y - L), 0.0)
            out = np.sqrt(np.sum(e * e, axis=-1))
            depth = np.min(np.minimum(y, L - y), axis=-1)
        return np.where(out > 0, out, -depth)

    def has_successor(self, rows: WorkspaceRows) -> np.ndarray:
        """The engine's one rule (radius rho = r_i - eps, :func:`symabs.model.cells.ball_cells`)
        selects a cell of W at every own cell of the row; such a cell meets B(chi_i(dt), r_i)
        for every chi_i within eps of c, so it is a successor (planning:condition).

        * rho > 0 (cells meeting B(c, rho)): the cells tile W, so a cell of W is selected iff
          dist(c, W) <= rho; decided with outward-rounded float intervals of the signed
          distance at the corners of the own-cell box (:meth:`sd_upper`), the rows the
          intervals leave within :data:`_BAND` of the bound in exact rationals
          (:meth:`succeeds`), so no row is cleared by a float comparison.
        * rho <= 0 (cells containing B(c, -rho)): the rule's cells themselves, exactly, in the
          own cell's frame (:func:`symabs.model.ball_cells.local_ball_cells`, offsets landing
          inside the grid for every own cell: :func:`symabs.model.cells.landing`) or in the
          grid (absolute rows).  A ball in W across a cell face is *not* cleared: no single
          cell is certain (issue 24 item 4)."""
        rho = _dn(self.r - rows.eps)  # <= r_lo - eps: r <= r_lo, one rounding
        ok = np.isfinite(rows.eps) & np.all(np.isfinite(rows.delta), axis=1)
        clear = np.zeros(len(rows.eps), dtype=bool)
        meet = np.flatnonzero(ok & (rho > 0))
        if len(meet):
            sub = rows.take(meet)
            sd = np.max(self.sd_upper(sub), axis=1)
            with np.errstate(invalid="ignore"):
                got = np.isfinite(sd) & (sd <= rho[meet])
                band = np.isfinite(sd) & ~got & (sd - rho[meet] <= _BAND * (1.0 + rho[meet]))
            for k in np.flatnonzero(band):
                got[k] = self.succeeds(sub, int(k))
            clear[meet] = got
        contain = np.flatnonzero(ok & (rho <= 0))
        if len(contain):
            clear[contain] = self.contained(rows.take(contain), rho[contain])
        return clear

    def contained(self, rows: WorkspaceRows, rho: np.ndarray) -> np.ndarray:
        """rho <= 0: does the rule select a cell of W at every own cell of each row?"""
        if rows.relative:
            rc = local_ball_cells(self.grid, rows.delta, rho, self.r_lo)
            size = np.prod(np.maximum(rows.hi - rows.lo + 1, 0), axis=1)
            return landing(rows.lo, rows.hi, rc, self.N) == size
        return ball_cells(self.grid, rows.delta, rho).totals()[0] > 0

    def empties(self, rows: WorkspaceRows) -> EmptyPosts:
        """The configurations of ``rows`` whose Post inside W is empty under the rule, and of
        those the blocking ones (:func:`symabs.model.cells.empty_posts`, the engine's
        count), for rows not cleared by :meth:`has_successor`."""
        if not rows.relative:
            far = _up(self.r_up + rows.eps)
            rho = _dn(self.r - rows.eps)
            ins = np.zeros(len(rho), dtype=np.int64)
            ok = np.flatnonzero(np.isfinite(rows.eps) & np.all(np.isfinite(rows.delta), axis=1))
            if len(ok):
                ins[ok] = ball_cells(self.grid, rows.delta[ok], rho[ok]).totals()[0]
            empty = np.flatnonzero(ins == 0)
            blocking = beyond(self.grid, rows.delta[empty], far[empty])
            return EmptyPosts(len(empty), int(np.count_nonzero(blocking)))
        rho = _dn(self.r - rows.eps)
        far = _up(self.r_up + rows.eps)
        with np.errstate(invalid="ignore"):
            rc = local_ball_cells(self.grid, rows.delta, rho, self.r_lo)
        return empty_posts(self.grid, rows.lo, rows.hi, rows.delta, rho, far, rc)

    def sd_upper(self, rows: WorkspaceRows) -> np.ndarray:
        """Upper bounds (R, V) of the signed distance to W at the corners of each own-cell
        box (:meth:`corners`), every float operation rounded outward (one ulp of
        :func:`numpy.nextafter` encloses a round-to-nearest result; the cell sides enter as
        enclosures of the rationals h)."""
        h_lo, h_hi = self.h_iv
        L_lo = _dn(self.N * h_lo)
        with np.errstate(all="ignore"):
            if rows.relative:
                ends = np.stack([rows.lo, rows.hi], axis=1)
                cells = ends[:, self.pick, np.arange(self.n)] + 0.5  # exact: small integers
                d = rows.delta[:, None, :]
                y_lo, y_hi = _dn(_dn(cells * h_lo) + d), _up(_up(cells * h_hi) + d)
            else:
                lo_lo, lo_hi = self.lo_iv
                y_lo = _dn(rows.delta - lo_hi)[:, None, :]
                y_hi = _up(rows.delta - lo_lo)[:, None, :]
            e = np.maximum(np.maximum(-y_lo, _up(y_hi - L_lo)), 0.0)
            s = np.zeros(e.shape[:-1])
            for a in range(self.n):
                s = _up(s + _up(e[..., a] * e[..., a]))
            out = np.where(np.any(e > 0, axis=-1), _up(np.sqrt(s)), 0.0)  # 0 is exact
            depth = np.minimum(np.min(y_lo, axis=-1), np.min(_dn(L_lo - y_hi), axis=-1))
            return np.where(out > 0, out, -depth)

    def succeeds(self, rows: WorkspaceRows, k: int) -> bool:
        """rho = r_i - eps > 0 and dist(c, W) <= rho at every corner of row k's own-cell box,
        in exact rationals (the fallback of :meth:`has_successor`; rho is the rule's radius,
        :meth:`symabs.engine.post_rule.PostRule.radius`: r_lo - eps rounded down)."""
        rho = Fraction(float(_dn(self.r - rows.eps[k])))
        if rho <= 0:
            return False
        g = self.grid
        for corner in self.pick:
            e2 = Fraction(0)
            for a in range(self.n):
                L = int(self.N[a]) * Fraction(g.h[a])
                d = Fraction(float(rows.delta[k, a]))
                if rows.relative:
                    cell = int((rows.lo, rows.hi)[int(corner[a])][k, a])
                    y = (cell + Fraction(1, 2)) * Fraction(g.h[a]) + d
                else:
                    y = d - Fraction(g.lo[a])
                e = max(-y, y - L, Fraction(0))
                e2 += e * e
            if e2 > rho * rho:
                return False
        return True

    def worst_cell(self, rows: WorkspaceRows, k: int) -> np.ndarray:
        """The own cell of row k farthest from W (the corner of largest signed distance)."""
        if not rows.relative:
            return rows.lo[k]
        sl = slice(k, k + 1)
        one = WorkspaceRows(rows.lo[sl], rows.hi[sl], rows.delta[sl], rows.eps[sl], True)
        sd = self.signed_distance(self.corners(one))[0]
        pick = np.array(list(itertools.product(range(2), repeat=self.n)))[int(np.argmax(sd))]
        return np.where(pick == 0, rows.lo[k], rows.hi[k])

    def candidates(self, rows: WorkspaceRows, todo: np.ndarray) -> np.ndarray:
        """Rows of ``todo`` whose float signed distance exceeds r_i + eps, farthest first
        (the exact test :meth:`blocks` decides)."""
        if not len(todo):
            return todo
        sub = WorkspaceRows(
            rows.lo[todo], rows.hi[todo], rows.delta[todo], rows.eps[todo], rows.relative
        )
        sd = np.max(self.signed_distance(self.corners(sub)), axis=1)
        with np.errstate(invalid="ignore"):
            far = np.isfinite(sd) & (sd > float(self.r_hi) + sub.eps)
        idx = np.flatnonzero(far)
        return todo[idx[np.argsort(-sd[idx])]]

    def blocks(self, rows: WorkspaceRows, k: int) -> bool:
        """dist(c, W) > r_i + eps at the worst own cell of row k, in exact arithmetic."""
        if not (np.isfinite(rows.eps[k]) and np.all(np.isfinite(rows.delta[k]))):
            return False
        cell = self.worst_cell(rows, k)
        g = self.grid
        d2 = Fraction(0)
        for a in range(self.n):
            lo, h = Fraction(g.lo[a]), Fraction(g.h[a])
            if rows.relative:
                y = (int(cell[a]) + Fraction(1, 2)) * h + Fraction(float(rows.delta[k, a]))
            else:
                y = Fraction(float(rows.delta[k, a])) - lo
            top = int(self.N[a]) * h
            e = max(-y, y - top, Fraction(0))
            d2 += e * e
        bound = self.r_hi + Fraction(float(rows.eps[k]))
        return d2 > bound * bound

    def configuration(self, rows: WorkspaceRows, k: int, rel: np.ndarray | None) -> list:
        if not rows.relative:
            return rel[k].tolist() if rel is not None else []
        own = self.worst_cell(rows, k)
        assert rel is not None  # relative rows come with their offset patterns
        return (own[None, :] + rel[k]).tolist()


def _up(x):
    return np.nextafter(x, np.inf)


def _dn(x):
    return np.nextafter(x, -np.inf)


def _enclose(qs) -> tuple[np.ndarray, np.ndarray]:
    """Float arrays lo <= q <= hi for the rationals ``qs`` (equal when q is a double)."""
    f = np.array([float(q) for q in qs])
    exact = np.array([Fraction(x) == q for x, q in zip(f, qs, strict=True)])
    return np.where(exact, f, _dn(f)), np.where(exact, f, _up(f))


#: The progress line of a run that uses the numpy path because the kernels are not cached.
NUMPY_FOR_RUN = (
    "numba kernels not compiled yet on this machine: using the numpy path (same results, "
    "bit for bit); `symabs warmup` or any run without a budget compiles them"
)
_CHOICE: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()  # clock -> numpy only?
_SAID: set = set()  # the unsafe-cache reasons already printed by this process


def _decide_kernels(clock: Clock) -> bool:
    """Whether the run of ``clock`` uses the numpy path: the compiled kernels are installed
    but their machine code is not cached (:func:`symabs.rigorous.compiled.cache_index.name_cached`)
    and the time left is below the compile-time estimate
    (:data:`~symabs.rigorous.compiled.cache_index.COMPILE_SECONDS`).  Says why once, on the
    clock's progress callback: an unsafe ``SYMABS_CACHE_DIR`` (nothing is ever cached, so every
    run compiles), or the numpy path, or a compilation about to start (no budget)."""
    from ..rigorous.compiled.rk4 import available

    if not available():
        return False
    from ..rigorous.compiled import cache_index as sc

    if clock.progress is None and not clock.remaining() < sc.COMPILE_SECONDS:
        return False  # what follows would decide False and say nothing (e.g. run's verify):
        # the signed index it reads is 1.1 MB on a machine of many checkouts (20-30 ms)
    todo = sc.uncached()
    if not todo:
        return False
    say = clock.progress or (lambda _text: None)
    why = sc.unusable_reason()
    short = clock.remaining() < sc.COMPILE_SECONDS
    if why is not None and why not in _SAID:
        _SAID.add(why)
        then = "using the numpy path (same results, bit for bit)" if short else "compiling"
        say(f"numba's cache is not used, so every run compiles the kernels again ({why}): {then}")
        return short
    if short:
        say(NUMPY_FOR_RUN)
        return True
    say(
        f"compiling the numba kernels ({', '.join(todo)}: about {sc.COMPILE_SECONDS:g} CPU s, "
        "once per machine when the cache is usable)"
    )
    return False


@contextlib.contextmanager
def kernel_choice(clock: Clock) -> Iterator[bool]:
    """Run the block on the numpy path when :func:`_decide_kernels` says so for ``clock``'s
    run (decided once per clock): ``SYMABS_KERNEL=numpy`` for the block's duration, then
    restored.  Yields whether the numpy path is used."""
    if clock not in _CHOICE:
        _CHOICE[clock] = _decide_kernels(clock)
    if not _CHOICE[clock]:
        yield False
        return
    old = os.environ.get("SYMABS_KERNEL")
    os.environ["SYMABS_KERNEL"] = "numpy"
    try:
        yield True
    finally:
        if old is None:
            os.environ.pop("SYMABS_KERNEL", None)
        else:
            os.environ["SYMABS_KERNEL"] = old
