"""The budget of :func:`symabs.rigorous.intervals.prove_nonpositive` (the branch-and-bound behind
lemma:zero:deviation's and (dynamics:bound) consistency checks) read from an injected clock:
deterministic, no measured time."""

from __future__ import annotations

from fractions import Fraction as F

from mpmath import iv

from symabs.core.status import Status
from symabs.rigorous.intervals import prove_nonpositive


class FakeClock:
    """Each reading advances the clock by ``step`` fake seconds."""

    def __init__(self, step: float) -> None:
        self.step, self.now, self.reads = step, 0.0, 0

    def __call__(self) -> float:
        self.now += self.step
        self.reads += 1
        return self.now


def _undecided(x):
    """An enclosure that never discharges a box ([-1, 1]) and points that never refute (-1)."""
    return iv.mpf([-1, 1]) if x.b - x.a > 1e-20 else iv.mpf(-1)


def test_the_budget_stops_the_search_in_fake_seconds():
    clock = FakeClock(step=0.1)
    res = prove_nonpositive(_undecided, None, F(0), F(1), budget_s=1.0, clock=clock)
    assert res.status is Status.UNKNOWN and "time budget of 1.0 s" in res.reason
    assert res.boxes == 11 and clock.now <= 1.0 + 2 * clock.step  # the 11th box is past it


def test_without_a_budget_the_box_limit_stops_it():
    clock = FakeClock(step=10.0)
    res = prove_nonpositive(_undecided, None, F(0), F(1), max_boxes=50, clock=clock)
    assert res.status is Status.UNKNOWN and res.reason == "more than 50 subintervals"
    assert res.boxes == 51


def test_a_provable_claim_is_proved_within_the_budget():
    clock = FakeClock(step=0.001)
    res = prove_nonpositive(
        lambda x: x - 2, lambda x: iv.mpf(1), F(0), F(1), budget_s=1.0, clock=clock
    )
    assert res.status is Status.PROVED and res.upper is not None and res.upper <= -1
