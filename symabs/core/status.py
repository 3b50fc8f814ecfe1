"""Verdicts and exit codes shared by obligations, ``proofs/`` claims, the falsifier and the CLI.

A :class:`Status` is three-valued logic extended by ``passed`` (sampling or simulation found
nothing wrong), ordered from weakest to strongest::

    refuted < unknown < passed < proved

The status an obligation reports is the weakest of its own verdict and those of its premises
(:func:`weakest`), so nothing rests on a weaker claim than it says.  ``None`` from a decision
procedure (sympy's fuzzy ``is_zero``, z3's ``unknown``) means undecided and maps to
``unknown``, never to ``refuted`` (:meth:`Status.from_fuzzy`).

Examples
--------
>>> weakest(Status.PROVED, Status.PASSED)
<Status.PASSED: 'passed'>
>>> weakest(Status.PROVED, Status.REFUTED, Status.UNKNOWN).value
'refuted'
>>> Status.from_fuzzy(None), Status.from_fuzzy(True)
(<Status.UNKNOWN: 'unknown'>, <Status.PROVED: 'proved'>)
>>> int(ExitCode.BAD_INPUT)
2
"""

from __future__ import annotations

from collections.abc import Iterable
from enum import IntEnum, StrEnum

__all__ = ["Status", "ExitCode", "weakest", "exit_code_for"]


class Status(StrEnum):
    """The verdict of one obligation or claim (a ``str`` so that JSON shows the word)."""

    REFUTED = "refuted"
    UNKNOWN = "unknown"
    PASSED = "passed"
    PROVED = "proved"

    @property
    def rank(self) -> int:
        """0 for refuted up to 3 for proved."""
        return _RANK[self]

    @classmethod
    def from_fuzzy(cls, value: bool | None, *, sampled: bool = False) -> Status:
        """Map a fuzzy boolean to a status: True is proved (passed when ``sampled``),
        False refuted, None (undecided) unknown."""
        if value is None:
            return cls.UNKNOWN
        if not value:
            return cls.REFUTED
        return cls.PASSED if sampled else cls.PROVED


_RANK = {Status.REFUTED: 0, Status.UNKNOWN: 1, Status.PASSED: 2, Status.PROVED: 3}


def weakest(*statuses: Status | str | Iterable[Status | str]) -> Status:
    """The weakest of the given statuses (refuted < unknown < passed < proved); proved for none.

    Accepts statuses, their string values, or iterables of them.
    """
    flat: list[Status] = []
    for s in statuses:
        if isinstance(s, Status | str):
            flat.append(Status(s))
        else:
            flat.extend(Status(x) for x in s)
    return min(flat, key=lambda s: s.rank, default=Status.PROVED)


class ExitCode(IntEnum):
    """Exit statuses of the CLI: 0 every claim holds (proved or passed), 1 one is refuted
    (or a simulation violates v_max or misses a cell), 2 bad input (nothing is written),
    3 some stay unknown and none is refuted, 4 an internal error (a defect of symabs: the
    traceback goes to a log file; never a verdict)."""

    OK = 0
    REFUTED = 1
    BAD_INPUT = 2
    UNKNOWN = 3
    INTERNAL = 4


def exit_code_for(statuses: Iterable[Status | str]) -> ExitCode:
    """The exit code for a set of verdicts: refuted beats unknown beats ok."""
    w = weakest(statuses)
    if w is Status.REFUTED:
        return ExitCode.REFUTED
    if w is Status.UNKNOWN:
        return ExitCode.UNKNOWN
    return ExitCode.OK
