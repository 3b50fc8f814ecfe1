"""Exception hierarchy of symabs.

Every error a user can trigger is a :class:`SymabsError`.  Errors caused by
bad input are ``ValueError`` subclasses, so library callers can catch them
either way; the CLI maps every :class:`SymabsError` to exit status 2.

* :class:`SpecError` -- a spec file is malformed (a field has the wrong type,
  an agent id is unknown, ...).  The message names the field and the value.
* :class:`HypothesisViolation` -- the input is well formed but breaks a
  hypothesis of the paper; the message cites the paper label, e.g.
  ``"Theorem 5.1 requires 0 <= lambda_low <= lambda_high < 1
  (zeta:and:lambdas); got lambda_high=1"``.
* :class:`ExpressionError` -- a dynamics expression uses a name or construct
  outside the whitelist of the restricted parser.
* :class:`ResourceRefusal` -- a request would not fit in memory or time; the message
  carries the estimate and the limit.
* :class:`UnknownAgent` -- an agent id that the spec does not have (networkx's
  ``NodeNotFound`` style; also a ``KeyError``).
* :class:`BadArgument` -- a command-line flag with a bad value (raised by the CLI only; the
  library names spec fields, never flags).
"""

from __future__ import annotations

import math
from collections.abc import Iterable

__all__ = [
    "SymabsError",
    "SpecError",
    "HypothesisViolation",
    "ExpressionError",
    "ResourceRefusal",
    "UnknownAgent",
    "BadArgument",
    "agents_named",
]


def _rebuild(cls: type, args: tuple, state: dict) -> SymabsError:
    err: SymabsError = Exception.__new__(cls)
    err.args = args
    err.__dict__.update(state)
    return err


class SymabsError(Exception):
    """Base class of every error raised on purpose by symabs.

    Errors pickle whatever their constructor's signature (they cross process boundaries:
    :class:`symabs.core.scheduling.Background`, Dask workers)."""

    def __reduce__(self):
        return _rebuild, (type(self), self.args, dict(self.__dict__))


class SpecError(SymabsError, ValueError):
    """A spec field is malformed; the message names the field and the value."""

    def __init__(self, field: str, value: object, problem: str) -> None:
        self.field = field
        self.value = value
        self.problem = problem
        super().__init__(f"{field}: {problem}; got {value!r}")


class HypothesisViolation(SymabsError, ValueError):
    """The input breaks a hypothesis of the paper (the message cites its label)."""

    def __init__(self, message: str, *, label: str = "", field: str = "") -> None:
        self.label = label
        self.field = field
        super().__init__(message)


class ExpressionError(SymabsError, ValueError):
    """A dynamics expression is outside the restricted expression language."""


def _gib(n: float) -> str:
    """Bytes in GiB; an order of magnitude beyond a float's range.

    Examples
    --------
    >>> _gib(3 * 2**30), _gib(10**400)
    ('3.00 GiB', '10^391 GiB')
    """
    try:
        return f"{n / 2**30:.2f} GiB"
    except OverflowError:
        return f"10^{int((int(n).bit_length() - 31) * math.log10(2)) + 1} GiB"


class ResourceRefusal(SymabsError, MemoryError):
    """A request was refused because it would not fit in memory (or in its time budget);
    the message carries the estimate and the limit."""

    def __init__(
        self,
        what: str,
        needed_bytes: int,
        limit_bytes: int,
        message: str | None = None,
        *,
        seconds: float | None = None,
        limit_s: float | None = None,
    ) -> None:
        self.needed_bytes = needed_bytes
        self.limit_bytes = limit_bytes
        self.seconds, self.limit_s = seconds, limit_s  # a refusal over a time budget
        super().__init__(
            message
            or f"refusing {what}: it needs about {_gib(needed_bytes)}, "
            f"above the limit of {_gib(limit_bytes)}"
        )

    @classmethod
    def time(cls, what: str, seconds: float, limit_s: float) -> ResourceRefusal:
        """A refusal over a time budget, with the estimate."""
        return cls(
            what,
            0,
            0,
            f"refusing {what}: it would take about {_duration(seconds)}, above the budget "
            f"of {_duration(limit_s)}",
            seconds=seconds,
            limit_s=limit_s,
        )

    def for_budget(self, flag: str, factor: float) -> ResourceRefusal:
        """This refusal as the CLI reports it: naming ``flag`` (which multiplied the
        default time budget by ``factor``), the factor that would allow the work, and the
        value given; a refusal over memory is returned unchanged."""
        if self.seconds is None or not self.limit_s:
            return self
        need = self.seconds / (self.limit_s / factor)  # the factor whose budget = the estimate
        step = 10.0 ** (math.floor(math.log10(need)) - 1)  # rounded up to 2 digits
        need = math.ceil(need / step * (1 - 1e-12)) * step
        msg = f"{flag}: {self}; {flag} {need:.2g} would allow it; got {factor:g}"
        return ResourceRefusal("", 0, 0, msg, seconds=self.seconds, limit_s=self.limit_s)


def agents_named(ids: Iterable[str], limit: int = 20) -> str:
    """Agent ids for an error message: all of them, or the first ``limit`` and how many more
    (a message stays one readable line on a network of 100,000 agents)."""
    ids = list(ids)
    return str(ids) if len(ids) <= limit else f"{ids[:limit]} and {len(ids) - limit:,} more"


def _duration(seconds: float) -> str:
    """Seconds for a person: ``4.2 s`` under 90 s, else minutes (``2.1 min``)."""
    return f"{seconds:.2g} s" if seconds < 90 else f"{seconds / 60:,.1f} min"


class UnknownAgent(SymabsError, KeyError):
    """An agent id that the spec does not have."""

    def __init__(self, field: str, agent: object, known: list[str] | None = None) -> None:
        self.field = field
        self.agent = agent
        extra = "" if known is None else f"; the spec has {agents_named(known)}"
        self.message = f"{field}: unknown agent {agent!r}{extra}"
        super().__init__(self.message)

    def __str__(self) -> str:
        return self.message


class BadArgument(SymabsError, ValueError):
    """A command-line flag with a bad value; the message names the flag and the value."""

    def __init__(self, flag: str, value: object, problem: str) -> None:
        self.flag = flag
        self.value = value
        super().__init__(f"{flag}: {problem}; got {value!r}")
