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
:data:`TRIAL_SECONDS`), scaled by the field's tape length and by (dimension / 2)^2, over
the cores the kernels use, and by :data:`INTERPRETER_FACTOR` when the build will run the
interpreted tape.  The table's estimate is the larger of this and the formula's,
so no table the formula let through before is refused unless its sample takes more steps.
The sample's own work is bounded (:data:`SAMPLE_TRIALS`); it does not touch the table's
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
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from .offset_patterns import realizable

if TYPE_CHECKING:
    from .offset_integrator import OffsetIntegrator

__all__ = [
    "TableEstimate",
    "estimate_table",
    "sample_patterns",
    "SAMPLE_FROM_S",
    "SAMPLE_SIZES",
    "SAMPLE_TRIALS",
    "COMPILED_TRIAL_SECONDS",
    "TRIAL_SECONDS",
    "INTERPRETER_FACTOR",
]

#: Tables the formula estimates under this many seconds are not sampled (the sample of a
#: table like Section 6's agent 1, 29-47 ms in all, would cost as much as the table).
SAMPLE_FROM_S = 1.0
#: The sample's batches (cumulative 256 patterns), integrated one after another ...
SAMPLE_SIZES = (32, 64, 160)
#: ... until their trial steps reach this many (about 1 s on the numpy path of small
#: batches, where 32 patterns of the ring with dt = 10 take 28,000).
SAMPLE_TRIALS = 20_000
#: CPU seconds per trial step of the compiled kernels with the unrolled tape, decided test
#: and bookkeeping included: agent 4 of Section 6's build, 30-34.5 s of CPU for 13,924,901
#: trial steps (2.2-2.5 us), for its tape of 16 nodes in 2-D.
COMPILED_TRIAL_SECONDS = 2.4e-6
#: The same on the numpy path (one thread): 7.0 us per trial step of agent 4 in batches of
#: 20,000 patterns.
TRIAL_SECONDS = 7.0e-6
#: The interpreter's trial step against the unrolled tape's (agent 4: 5.0 against 1.64 us
#: of CPU in batches of 100,000): a build runs unrolled when the interpreter's estimate is
#: long (:func:`symabs.rigorous.compiled.rk4.specialize_for`) or the module is on disk.
INTERPRETER_FACTOR = 3.0
_REFERENCE_NODES = 16  # agent 4's tape: the two sat of Section 6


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
    :data:`SAMPLE_FROM_S`.  Deterministic: the sample is drawn with a fixed seed."""
    if not formula_s >= SAMPLE_FROM_S or orbits <= 0:  # nan and inf are not sampled
        return TableEstimate(formula_s)
    rng = np.random.default_rng(0)
    patterns = trials = 0
    for size in SAMPLE_SIZES:
        rel = sample_patterns(oi, size, rng)
        if not len(rel):
            break
        stats: list = []
        oi.integrate(rel, profile=stats)
        patterns += len(rel)
        trials += sum(s.trials for s in stats)
        if trials >= SAMPLE_TRIALS:
            break
    if not patterns:
        return TableEstimate(formula_s)
    per = trials / patterns
    from ..rigorous.compiled import rk4 as compiled

    prog = oi.program
    nodes = len(prog.op) if prog is not None and hasattr(prog, "op") else _REFERENCE_NODES
    scale = max(1, nodes) / _REFERENCE_NODES * (max(1, oi.grid.dimension) / 2) ** 2
    if not compiled.available():
        return TableEstimate(formula_s, patterns, per, orbits * per * TRIAL_SECONDS * scale)
    unrolled = orbits * per * COMPILED_TRIAL_SECONDS * scale / max(1, compiled.cores())
    interpreted = unrolled * INTERPRETER_FACTOR
    if prog is None or max(formula_s, interpreted) >= compiled.SPECIALIZE_SECONDS:
        took = unrolled if prog is not None else interpreted
    else:  # unrolled only if the module is on disk already
        took = unrolled if _tape_cached(prog) else interpreted
    return TableEstimate(formula_s, patterns, per, took, interpreted)


def _tape_cached(prog: object) -> bool:
    """The field's unrolled module is compiled on this machine (then the build uses it)."""
    from ..rigorous.compiled import tapes

    return bool(tapes.cached(prog))


def sample_patterns(oi: OffsetIntegrator, k: int, rng: np.random.Generator) -> np.ndarray:
    """Up to ``k`` offset patterns (k, A, n) drawn uniformly from the realizable ones
    (:func:`symabs.engine.offset_patterns.realizable`), by rejection from uniform keys (at
    most 64 rounds); ``k`` patterns unless realizable ones are rarer than about 1 in
    64 k.  Drawn from ``rng``; keys may repeat."""
    P = math.prod(oi.spans)
    got: list[np.ndarray] = []
    have = 0
    for _ in range(64):
        if have >= k:
            break
        rel = oi.patterns_of(rng.integers(0, P, size=4 * k))
        rel = rel[realizable(rel, oi.grid.counts)]
        got.append(rel[: k - have])
        have += len(got[-1])
    A, n = oi.n_members, oi.grid.dimension
    return np.concatenate(got) if got else np.zeros((0, A, n), dtype=np.int64)
