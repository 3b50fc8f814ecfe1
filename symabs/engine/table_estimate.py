"""The time estimate of a pattern table, from a sample's trial steps (Definition 3.15
individual:ts; the integration of Definition 3.4 reference:system).

:func:`symabs.engine.offset_patterns.pattern_seconds` assumes Section 6's cost per orbit: about
3.5 validated RK4 trial steps per pattern at dt = 3/14.  A table whose patterns need far
more steps (a long dt, a stiff field: a ring of 6 with dt = 10 takes about 890 per pattern)
was estimated at a second and ran for minutes, with no refusal and no unrolled tape.

:func:`estimate_table` integrates a small sample of the table's realizable patterns through
the same tiers (:meth:`symabs.engine.offset_integrator.OffsetIntegrator.integrate`) and reads
how many trial steps they took (:attr:`symabs.rigorous.integrate.Validated.trials`).  A
*count*, not a time: the numpy path and the compiled kernels take the same steps bit for
bit, so the sample says the same on every machine, on a cold cache as on a warm one (the
withdrawn pilot timed its calls, and a first call that compiled the kernels made it refuse
Section 6's agent 4).  The estimate is then

    orbits x (trial steps per sampled pattern) x (seconds per trial step)

with the seconds per step measured on agent 4 of Section 6 (:data:`COMPILED_TRIAL_SECONDS`,
:data:`TRIAL_SECONDS`), scaled by the moving members and by (dimension / 2)^2, over the
cores the kernels use, and by :data:`INTERPRETER_FACTOR` when the build will run the
interpreted tape.  Tables the formula puts between :data:`PROBE_FROM_S` and
:data:`SAMPLE_FROM_S` get a probe of 8 patterns first, and the whole sample only when the
probe's patterns take more than twice Section 6's steps.  The table's estimate is the
larger of this and the formula's, so no table the formula let through before is refused
unless its sample takes more steps.  The sample's own work is bounded: the first 8 patterns
whole, then batches while under :data:`SAMPLE_TRIALS` steps; it does not touch the table's
values (``integrate`` keeps no state).  A measurement model, not a verdict: nothing is
proved or refuted by it.

Examples
--------
>>> from symabs.theory.design import design
>>> from symabs.spec.parse import load_spec
>>> from symabs.engine.transys import AgentAbstraction
>>> oi = AgentAbstraction(design(load_spec("examples/paper_section6.toml")), "4").integrator
>>> est = estimate_table(oi, 4_031_380, 127.7)
>>> est.sampled, 2.5 < est.trials_per_pattern < 4.5   # the full table: 3.45 per orbit
(256, True)
>>> round(est.sampled_s) in range(10, 30)    # the build: 16-18 s on 2 cores
True
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from .offset_patterns import digit_offsets, realizable

if TYPE_CHECKING:
    from .offset_integrator import OffsetIntegrator

__all__ = [
    "TableEstimate",
    "estimate_table",
    "sample_patterns",
    "SAMPLE_FROM_S",
    "PROBE_FROM_S",
    "PROBE_STEPS",
    "LOAD_FROM_S",
    "SAMPLE_SIZES",
    "SAMPLE_TRIALS",
    "COMPILED_TRIAL_SECONDS",
    "TRIAL_SECONDS",
    "INTERPRETER_FACTOR",
]

#: Tables the formula estimates under this many seconds are not sampled at all (Section 6's
#: agent 1, 0.03 s by the formula, takes 29-47 ms in all; 8 patterns cost about 10 ms).
PROBE_FROM_S = 0.1
#: Tables the formula estimates at this many seconds or more get the whole sample; below, the
#: probe's first batch decides: a whole sample only if its steps per pattern exceed
#: :data:`PROBE_STEPS` (review r8: a ring with dt = 10 estimated at 0.6 s ran 60 s).
SAMPLE_FROM_S = 1.0
#: Twice Section 6's steps per pattern (about 3.5).
PROBE_STEPS = 7.0
#: A table whose probe says it takes this long loads the compiled kernels for the rest of
#: its sample (loading them costs about 0.6 s; the build would load them anyway).
LOAD_FROM_S = 5.0
#: The sample's batches (cumulative 256 patterns), integrated one after another; the first
#: is the probe ...
SAMPLE_SIZES = (8, 24, 64, 160)
#: ... until their trial steps reach this many (about 1 s on the numpy path of small
#: batches).  The first batch is always integrated whole: 8 patterns of a ring with
#: dt = 2000 took about 34,000 steps (1.6 s).
SAMPLE_TRIALS = 20_000
#: CPU seconds per trial step of the compiled kernels with the unrolled tape, decided test
#: and bookkeeping included: agent 4 of Section 6's build, 30-34.5 s of CPU for 13,924,901
#: trial steps (2.2-2.5 us), for its two moving members in 2-D.
COMPILED_TRIAL_SECONDS = 2.4e-6
#: The same on the numpy path (one thread): 7.0 us per trial step of agent 4 in batches of
#: 20,000 patterns.
TRIAL_SECONDS = 7.0e-6
#: The interpreter's trial step against the unrolled tape's (agent 4: 5.0 against 1.64 us
#: of CPU in batches of 100,000): a build runs unrolled when the interpreter's estimate is
#: long (:func:`symabs.rigorous.compiled.rk4.specialize_for`).
INTERPRETER_FACTOR = 3.0
#: A trial step's cost against its moving members, relative to agent 4's two: a chain of
#: sat couplings with 1, 2 and 3 moving members took 0.78, 1.29 and 1.31 us (tier (2, 1, 0));
#: the ring of slow_dt10_ring6_wide.toml (one moving member) 1.3 us of CPU in its build.
_FIXED, _PER_MOVING = 0.3, 0.35


@dataclass(frozen=True)
class TableEstimate:
    """A pattern table's time estimate: the formula's (:func:`pattern_seconds`), and, when
    it was sampled, the patterns sampled, their trial steps per pattern and the estimate
    they give (``sampled_s``).  :attr:`seconds` is the larger of the two."""

    formula_s: float
    sampled: int = 0
    trials_per_pattern: float | None = None
    sampled_s: float | None = None
    interpreted_s: float | None = None

    @property
    def seconds(self) -> float:
        """The estimate used for the time budget: the larger one."""
        if self.sampled_s is None:
            return self.formula_s
        return max(self.formula_s, self.sampled_s)

    @property
    def work_s(self) -> float:
        """What :func:`symabs.rigorous.compiled.rk4.specialize_for` weighs: the larger of
        the formula and the sample's time with the tape interpreted (``interpreted_s``)."""
        if self.interpreted_s is None:
            return self.seconds
        return max(self.formula_s, self.interpreted_s)

    def note(self) -> str:
        """What the sample found, for a refusal's message ("" when none was taken)."""
        if self.trials_per_pattern is None:
            return ""
        return (
            f"{self.sampled} sampled patterns took {self.trials_per_pattern:,.1f} validated "
            "RK4 steps each (Section 6: about 3.5)"
        )


def estimate_table(oi: OffsetIntegrator, orbits: int, formula_s: float) -> TableEstimate:
    """The estimate of integrating ``orbits`` orbit representatives with ``oi``: the
    formula's ``formula_s``, and a sample's (module docstring) when ``formula_s`` is at least
    :data:`PROBE_FROM_S` (under :data:`SAMPLE_FROM_S`, only when the probe's first batch
    takes more than :data:`PROBE_STEPS` steps a pattern).  Deterministic: the sample is
    drawn with a fixed seed, and the estimate does not read the numba cache.  When no
    realizable pattern is found (rarer than about 1 in 64 x 4 x 8), the formula's alone."""
    if not formula_s >= PROBE_FROM_S or orbits <= 0:  # nan and inf are not sampled
        return TableEstimate(formula_s)
    rng = np.random.default_rng(0)
    patterns = trials = 0
    for b, size in enumerate(SAMPLE_SIZES):
        rel = sample_patterns(oi, size, rng)
        if not len(rel):
            break
        stats: list = []
        oi.integrate(rel, profile=stats)
        patterns += len(rel)
        trials += sum(s.trials for s in stats)
        probe_only = b == 0 and formula_s < SAMPLE_FROM_S and trials <= PROBE_STEPS * patterns
        if trials >= SAMPLE_TRIALS or probe_only:
            break
        if b == 0 and trials > PROBE_STEPS * patterns:
            _compile_for(oi, orbits, formula_s, patterns, trials / patterns)
    if not patterns:
        return TableEstimate(formula_s)
    per = trials / patterns
    return _timed(oi, orbits, formula_s, patterns, per)


def _compile_for(oi: OffsetIntegrator, orbits: int, formula_s: float, k: int, per: float) -> None:
    """Dear patterns (the probe's): when the table will take at least :data:`LOAD_FROM_S`,
    load the compiled kernels now (the build loads them anyway), so that the rest of the
    sample runs compiled; its small batches ran on the numpy path, about 180 us a step
    (review r8b: 5.7 s of sample for the ring on [-20, 20]^2).  The steps, and so the
    estimate, are the same on either path."""
    from ..rigorous.compiled import rk4 as compiled

    if compiled.available() and _timed(oi, orbits, formula_s, k, per).seconds >= LOAD_FROM_S:
        compiled.warm_up()


def _timed(oi: OffsetIntegrator, orbits: int, formula_s: float, k: int, per: float):
    """The sample's estimate: its steps times the path's cost per step, scaled by the
    moving members and by (dimension / 2)^2; with the compiled kernels, the unrolled tape's
    cost when the build will unroll it (the interpreter's estimate at least
    :data:`symabs.rigorous.compiled.rk4.SPECIALIZE_SECONDS`, tapes on, the tape supported),
    else the interpreter's.  A tape compiled already would be used for shorter builds
    too; the estimate does not look (the cache must not change a refusal)."""
    from ..rigorous.compiled import rk4 as compiled

    moving = int(np.count_nonzero(oi.ref.moving))
    scale = (_FIXED + _PER_MOVING * moving) / (_FIXED + 2 * _PER_MOVING)
    scale *= (max(1, oi.grid.dimension) / 2) ** 2
    if not compiled.available():
        return TableEstimate(formula_s, k, per, orbits * per * TRIAL_SECONDS * scale)
    unrolled = orbits * per * COMPILED_TRIAL_SECONDS * scale / max(1, compiled.cores())
    interpreted = unrolled * INTERPRETER_FACTOR
    prog = oi.program
    long = max(formula_s, interpreted) >= compiled.SPECIALIZE_SECONDS
    took = unrolled if long and compiled.tapes_enabled() and _supported(prog) else interpreted
    return TableEstimate(formula_s, k, per, took, interpreted)


def _supported(prog: object) -> bool:
    """The tape generator writes a module for ``prog`` (a field without a tape, or one it
    does not support, runs interpreted)."""
    if prog is None:
        return False
    from ..rigorous.compiled import tapes

    try:
        tapes.module_source(prog)
    except tapes.Unsupported:
        return False
    return True


def sample_patterns(oi: OffsetIntegrator, k: int, rng: np.random.Generator) -> np.ndarray:
    """Up to ``k`` offset patterns (k, A, n) drawn uniformly from the realizable ones
    (:func:`symabs.engine.offset_patterns.realizable`), by rejection from uniform digits of
    the pattern key (any number of patterns: no key is formed), at most 64 rounds of 4 k;
    ``k`` patterns unless realizable ones are rarer than about 1 in 256 k.  Drawn from
    ``rng``; patterns may repeat.  Uniform over patterns, not orbits (the build integrates
    one per orbit; most orbits have the group's size)."""
    A, n = oi.n_members, oi.grid.dimension
    if A < 2:  # one member: its one pattern
        return np.zeros((min(k, 1), A, n), dtype=np.int64)
    spans = np.asarray(oi.spans, dtype=np.int64)
    got: list[np.ndarray] = []
    have = 0
    for _ in range(64):
        if have >= k:
            break
        rel = digit_offsets(rng.integers(0, spans, size=(4 * k, len(spans))), oi.shift, A, n)
        got.append(rel[realizable(rel, oi.grid.counts)][: k - have])
        have += len(got[-1])
    return np.concatenate(got) if got else np.zeros((0, A, n), dtype=np.int64)
