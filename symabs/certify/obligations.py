"""Obligations: one checked claim each, with its premises (Definition 3.14, Theorems 5.1/5.5).

An :class:`Obligation` carries its own verdict (a :class:`~symabs.core.status.Status`: proved,
refuted with a counterexample, unknown; sampling and simulation give at most ``passed``) and
the ids of the obligations it rests on (its *premises*: declared constants, hypotheses, other
obligations).  :func:`resolve` computes, in one place, the status every obligation reports: the
weakest of its own verdict and the reported statuses of its premises (refuted < unknown <
passed < proved).  A premise that is missing counts as unknown.

Examples
--------
>>> a = Obligation(id="bounds.M", label="dynamics:bound", claim="|f| <= M",
...                verdict=Status.PASSED, method="sampling")
>>> b = Obligation(id="agent.1.control", label="controler:consistency", claim="...",
...                verdict=Status.PROVED, method="z3", premises=("bounds.M",))
>>> [o.status.value for o in resolve([a, b])]
['passed', 'passed']
>>> b.to_json()["own_status"]
'proved'
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any

from ..core.display import one_line
from ..core.exact import Surd, dec_ceil, dec_floor, frac_of_mpf, fraction_str
from ..core.status import Status, weakest

__all__ = [
    "Obligation",
    "resolve",
    "root_causes",
    "exact_obligation",
    "margin_str",
    "enclosure_str",
    "Status",
]


@dataclass(kw_only=True)
class Obligation:
    """One checked claim (keyword arguments only: twelve fields, most optional).

    Attributes
    ----------
    id, label, claim : identifier, paper label, statement.
    verdict : the obligation's own verdict (before its premises are taken into account).
    method : exact | z3 | interval | sympy | sampling | simulation | graph | assumption (an
        undecided premise the argument needs, e.g. synthesis.exogenous.i.j).
    premises : ids of the obligations this one rests on.
    status : the reported status, set by :func:`resolve` (the verdict until then).
    """

    id: str
    label: str
    claim: str
    verdict: Status
    method: str
    margin: str | None = None
    detail: str = ""
    counterexample: dict[str, Any] | None = None
    agent: str | None = None
    seconds: float = 0.0
    premises: tuple[str, ...] = ()
    budget: str | None = None
    status: Status = field(init=False)
    weakened_by: tuple[str, ...] = field(init=False, default=())

    def __repr__(self) -> str:
        own = "" if self.verdict is self.status else f" (own {self.verdict.value})"
        parts = [self.id, f"{self.status.value}{own}", self.label, self.method]
        if self.margin is not None:
            parts.append(f"margin {self.margin}")
        return one_line("Obligation", parts)

    def __post_init__(self) -> None:
        self.verdict = Status(self.verdict)
        self.status = self.verdict

    def to_json(self) -> dict[str, Any]:
        return {
            "id": self.id,
            "label": self.label,
            "claim": self.claim,
            "status": self.status.value,
            "own_status": self.verdict.value,
            "method": self.method,
            "margin": self.margin,
            "detail": self.detail,
            "counterexample": self.counterexample,
            "agent": self.agent,
            "premises": list(self.premises),
            "weakened_by": list(self.weakened_by),
            "budget": self.budget,
            "ms": round(self.seconds * 1000, 3),
        }


def resolve(obligations: Sequence[Obligation]) -> list[Obligation]:
    """Set every obligation's reported status to the weakest of its verdict and its premises'
    reported statuses (a missing premise is unknown; a cycle is unknown).  Returns the list."""
    by_id = {o.id: o for o in obligations}
    done: dict[str, Status] = {}
    active: set[str] = set()

    def status_of(oid: str) -> Status:
        if oid in done:
            return done[oid]
        o = by_id.get(oid)
        if o is None or oid in active:
            return Status.UNKNOWN
        active.add(oid)
        prem = {p: status_of(p) for p in o.premises}
        active.discard(oid)
        st = weakest(o.verdict, prem.values())
        o.weakened_by = tuple(p for p, s in prem.items() if s.rank < o.verdict.rank)
        done[oid] = st
        o.status = st
        return st

    for o in obligations:
        status_of(o.id)
    return list(obligations)


def root_causes(obligations: Sequence[Obligation]) -> dict[str, tuple[str, ...]]:
    """The obligations refuted by their *own* check, each with the obligations it weakens.

    A root cause is an obligation whose own verdict is refuted; it weakens every obligation
    reported refuted whose own verdict is not, and that reaches it through its premises
    (transitively).  Call after :func:`resolve`.  Returns ``{root id: (weakened ids...)}`` in
    the obligations' order.

    Examples
    --------
    >>> a = Obligation(id="bounds.1.L1", label="dynamics:bound1", claim="L1",
    ...                verdict=Status.REFUTED, method="exact")
    >>> b = Obligation(id="agent.1.tube", label="xi:consistency:bounds", claim="tube",
    ...                verdict=Status.PROVED, method="exact", premises=("bounds.1.L1",))
    >>> root_causes(resolve([a, b]))
    {'bounds.1.L1': ('agent.1.tube',)}
    """
    by_id = {o.id: o for o in obligations}
    roots: dict[str, list[str]] = {o.id: [] for o in obligations if o.verdict is Status.REFUTED}
    for o in obligations:
        if o.status is not Status.REFUTED or o.verdict is Status.REFUTED:
            continue
        seen: set[str] = set()
        todo = list(o.premises)
        while todo:
            p = todo.pop()
            if p in seen or p not in by_id:
                continue
            seen.add(p)
            if p in roots:
                roots[p].append(o.id)
            todo.extend(by_id[p].premises)
    return {r: tuple(w) for r, w in roots.items()}


def margin_str(x: Surd | Fraction | float | None, digits: int = 17) -> str | None:
    """A margin for reports: exact ``p/q`` for rationals, a decimal otherwise; never
    ``nan``/``inf`` (None instead)."""
    if x is None:
        return None
    if isinstance(x, Fraction):
        return fraction_str(x)
    if isinstance(x, Surd):
        if x.is_rational():
            return fraction_str(x.rational())
        return dec_floor(Fraction(float(x)), digits)
    if not math.isfinite(x):
        return None
    return f"{x:.{min(digits, 9)}g}"


def enclosure_str(x: Surd, digits: int = 20) -> list[str]:
    """A rigorous decimal enclosure ``[lo, hi]`` of an exact surd."""
    e = x.interval(40)
    return [dec_floor(frac_of_mpf(e.a), digits), dec_ceil(frac_of_mpf(e.b), digits)]


def exact_obligation(
    oid: str,
    label: str,
    claim: str,
    ok: bool | None,
    margin: Surd | Fraction | None = None,
    detail: str = "",
    cex: dict[str, Any] | None = None,
    agent: str | None = None,
    premises: Iterable[str] = (),
) -> Obligation:
    """An obligation decided in exact arithmetic: proved, refuted (with ``cex``) or, for
    ``ok=None``, unknown."""
    st = Status.from_fuzzy(ok)
    return Obligation(
        id=oid,
        label=label,
        claim=claim,
        verdict=st,
        method="exact",
        margin=margin_str(margin),
        detail=detail,
        counterexample=(cex or {}) if st is Status.REFUTED else None,
        agent=agent,
        premises=tuple(premises),
    )
