"""The total time budget of ``verify`` (issue 24 item 5): one clock for the whole run.

Every procedure of :func:`symabs.certify.verify.verify` -- the derivation of the design
(:func:`symabs.theory.design.design`) included -- asks the :class:`Clock` before it starts (and
the long ones between their chunks); once the budget is spent, what is left is reported
*unknown* with the budget stated (:func:`not_checked`), never skipped silently and never
passed.  A progress callback hears what runs, after the first few seconds.

The budget counts the **CPU time of this process** (:func:`time.process_time`: every thread,
not the children), not the wall clock: a verdict must not depend on how busy the machine is
(docs/spec.md "Time budget").  So that a starved process still ends, the clock also stops at
:data:`WALL_FACTOR` times the budget in wall time.

Examples
--------
>>> c = Clock(0.0)
>>> c.expired(), c.describe()
(True, 'the verify time budget of 0 s')
>>> o = not_checked(c, "agent.1.workspace", "remark:post:nonempty", "claim", agent="1")
>>> o.verdict.value, o.budget
('unknown', '0 s total')
>>> Clock(None).expired()
False
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

from ..core.status import Status
from .obligations import Obligation

__all__ = ["Clock", "not_checked", "TIME_BUDGET_S", "PROGRESS_AFTER_S", "WALL_FACTOR"]

#: The default total budget of ``symabs verify`` in CPU seconds (``--time-budget``).
TIME_BUDGET_S = 6.0
#: Progress lines start after this many (wall) seconds, then follow at most once per this period.
PROGRESS_AFTER_S = 3.0
#: The clock also stops once the wall time exceeds this many times the budget (a starved run).
WALL_FACTOR = 20.0


class Clock:
    """A total budget of ``seconds`` of CPU time (None: unbounded) started at construction.

    Parameters
    ----------
    seconds : the budget in CPU seconds of this process, or None for no limit.
    progress : called with a short text (what runs, seconds used) after
        :data:`PROGRESS_AFTER_S` seconds of wall time, at most once per that period.
    """

    def __init__(
        self, seconds: float | None, progress: Callable[[str], None] | None = None
    ) -> None:
        self.seconds = None if seconds is None else float(seconds)
        self.progress = progress
        self.t0 = time.process_time()
        self.wall0 = time.perf_counter()
        self._said = 0.0

    @staticmethod
    def now() -> float:
        """The clock's time: CPU seconds of this process (rates compare with
        :meth:`remaining` only in this unit)."""
        return time.process_time()

    def elapsed(self) -> float:
        """CPU seconds used since the start."""
        return time.process_time() - self.t0

    def wall(self) -> float:
        """Wall seconds since the start."""
        return time.perf_counter() - self.wall0

    def remaining(self) -> float:
        """CPU seconds left (``inf`` without a budget, 0 once spent, or once the wall time
        exceeds :data:`WALL_FACTOR` times the budget)."""
        if self.seconds is None:
            return math.inf
        if self.wall() > WALL_FACTOR * self.seconds:
            return 0.0
        return max(0.0, self.seconds - self.elapsed())

    def expired(self) -> bool:
        return self.remaining() <= 0.0

    def describe(self) -> str:
        if self.seconds is None:
            return "no time budget"
        return f"the verify time budget of {self.seconds:g} s"

    def note(self, what: str) -> None:
        """Tell the progress callback what runs now (rate-limited, after a few seconds)."""
        t = self.wall()
        if self.progress is None or t < PROGRESS_AFTER_S or t - self._said < PROGRESS_AFTER_S:
            return
        self._said = t
        left = "" if self.seconds is None else f" of {self.seconds:g} s"
        self.progress(f"verify: {self.elapsed():.0f} CPU s{left} ({t:.0f} s wall): {what}")


def not_checked(
    clock: Clock, oid: str, label: str, claim: str, *, agent: str | None = None, what: str = ""
) -> Obligation:
    """The obligation ``oid`` reported unknown because ``clock``'s budget was spent first."""
    return Obligation(
        id=oid,
        label=label,
        claim=claim,
        verdict=Status.UNKNOWN,
        method="budget",
        detail=f"not checked: {clock.describe()} was spent before it"
        + (f" ({what})" if what else "")
        + "; raise it with --time-budget",
        agent=agent,
        budget=f"{clock.seconds:g} s total" if clock.seconds is not None else None,
    )
