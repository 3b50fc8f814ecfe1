"""The premises every conclusion rests on: the constants M, L1, L2 of the dynamics.

Theorems 5.1/5.5 take as given that every f_i satisfies (dynamics:bound), (dynamics:bound1)
and (dynamics:bound2) globally on R^n.  Per agent, ``bounds.<i>.M``, ``bounds.<i>.L1`` and
``bounds.<i>.L2`` check the constants the design uses against f_i:

* *proved* when the bound-and-Lipschitz calculus (:mod:`symabs.rigorous.calculus`) certifies a value
  at most the constant (exact comparison);
* *refuted* when an adversarial search finds a violation confirmed by interval evaluation
  (:func:`symabs.rigorous.calculus.search_violations`), with the counterexample;
* *unknown* otherwise (e.g. ``x1**2`` is not globally Lipschitz, or NaN-producing dynamics).

The aggregate ``bounds`` obligation is their conjunction; every obligation that uses M, L1 or
L2 lists it as a premise, so a false constant makes ``verify`` exit 1.
"""

from __future__ import annotations

import time
from fractions import Fraction
from typing import TYPE_CHECKING, Any

from ..core.exact import Surd, fraction_str
from ..core.status import Status
from ..rigorous.calculus import certify_bounds, search_violations
from ..spec.model import CONSTANT_LABELS
from .budget import Clock, not_checked
from .obligations import Obligation, margin_str

if TYPE_CHECKING:  # pragma: no cover
    from ..theory.design import Design

__all__ = ["bounds_obligations", "class_bounds_obligations"]

SEARCH_BUDGET_S = 0.5


def bounds_obligations(D: Design, *, seed: int = 0, clock: Clock | None = None) -> list[Obligation]:
    """``bounds.<i>.{M,L1,L2}`` for every agent and their conjunction ``bounds``; those the
    ``clock``'s budget does not reach are unknown (:func:`symabs.certify.budget.not_checked`)."""
    spec = D.spec
    out: list[Obligation] = []
    for i, ag in spec.agents.items():
        if ag.dynamics is None:
            out += [_untrusted(i, k) for k in CONSTANT_LABELS]
            continue
        out += _agent_bounds(D, i, seed, clock)
    return out + [_conjunction(D, tuple(o.id for o in out))]


def class_bounds_obligations(
    D: Design, classes: Any, *, seed: int = 0, clock: Clock | None = None
) -> list[Obligation]:
    """``bounds.<i>.{M,L1,L2}`` once per dynamics (up to renaming): for the representative
    ``i`` of the first class with that dynamics; the claim names how many agents it covers
    (:mod:`symabs.model.agent_classes`)."""
    reps: dict[tuple, list[int]] = {}
    for c, key in enumerate(classes.keys):
        reps.setdefault((key["neighbours"], key["dynamics"]), []).append(c)
    out: list[Obligation] = []
    for cs in reps.values():
        i = classes.representative(cs[0])
        size = sum(classes.size(c) for c in cs)
        if D.spec.network is None and D.spec.agents[i].dynamics is None:  # (a template: never)
            got = [_untrusted(i, k) for k in CONSTANT_LABELS]
        else:
            got = _agent_bounds(D, i, seed, clock)
        for o in got:
            o.claim += (
                f" (and so for all {size:,} agents of class(es) {', '.join(map(str, cs))}: the "
                "same f up to renaming)"
            )
        out += got
    return out + [_conjunction(D, tuple(o.id for o in out))]


def _conjunction(D: Design, ids: tuple[str, ...]) -> Obligation:
    src = D.constants.source
    return Obligation(
        id="bounds",
        label="dynamics:bound",
        claim="every f_i satisfies (dynamics:bound), (dynamics:bound1), (dynamics:bound2) with "
        f"M = {fraction_str(D.bounds.M)}, L1 = {fraction_str(D.bounds.L1)}, "
        f"L2 = {fraction_str(D.bounds.L2)}",
        verdict=Status.PROVED,
        method="conjunction",
        margin=None,
        detail="constants: " + ", ".join(f"{k} {v}" for k, v in src.items()),
        premises=ids,
    )


def _untrusted(i: str, key: str) -> Obligation:
    return Obligation(
        id=f"bounds.{i}.{key}",
        label=CONSTANT_LABELS[key],
        claim=f"agent {i}: the constant {key} bounds f_i",
        verdict=Status.UNKNOWN,
        method="none",
        detail="the spec gives no dynamics for this agent: the constant is taken on trust",
        agent=i,
    )


def _agent_bounds(D: Design, i: str, seed: int, clock: Clock | None = None) -> list[Obligation]:
    """``bounds.<i>.{M,L1,L2}``: free when the design's certificate proves all three (also
    once the budget is spent); else the calculus and, for what it cannot prove, the
    adversarial search -- unknown (the budget named) when the clock has run out first."""
    values = {"M": D.bounds.M, "L1": D.bounds.L1, "L2": D.bounds.L2}
    cert = _made_certificate(D, i)
    decided = cert is not None and all(_at_most(getattr(cert, k), values[k]) for k in values)
    if clock is not None and clock.expired() and not decided:
        return [
            not_checked(
                clock, f"bounds.{i}.{k}", CONSTANT_LABELS[k], f"agent {i}: {_CLAIM[k]}", agent=i
            )
            for k in CONSTANT_LABELS
        ]
    t0 = time.perf_counter()
    found: dict[str, dict[str, Any]] = {}
    if not decided:
        ag = D.spec.agents[i]
        assert ag.dynamics is not None  # an agent without dynamics takes its constants on trust
        if cert is None:
            cert = certify_bounds(ag.dynamics, i, ag.neighbors)
        if not all(_at_most(getattr(cert, k), values[k]) for k in values):
            for c in search_violations(
                ag.dynamics,
                i,
                ag.neighbors,
                M=values["M"],
                L1=values["L1"],
                L2=values["L2"],
                seed=seed,
                budget_s=SEARCH_BUDGET_S,
            ):
                found.setdefault(c["bound"], c)
    assert cert is not None
    dur = time.perf_counter() - t0
    out = []
    for k in CONSTANT_LABELS:
        out.append(_one(i, k, values[k], getattr(cert, k), cert.reasons.get(k, ""), found.get(k)))
        out[-1].seconds = dur / 3
    return out


def _made_certificate(D: Design, i: str) -> Any:
    """The calculus's certificate of f_i that the design made
    (:func:`symabs.theory.design.constants`: per agent, or per degree of a ``[network]``
    template -- the same expression up to renaming), None when it made none (its budget ran
    out first).  A network agent is not parsed for it: its degree is in the neighbour file."""
    net = D.spec.network
    if net is None:
        return D.constants.certified.get(i)
    k = D.spec.agents.index(i)  # type: ignore[attr-defined]  # symabs.spec.network.LazyAgents
    return None if k is None else D.constants.certified.get(f"degree {int(net.degrees[k])}")


def _at_most(c: Any, declared: Fraction) -> bool:
    return c is not None and c <= declared


def _one(
    i: str, key: str, value: Fraction, cert: Fraction | Surd | None, reason: str, cex: Any
) -> Obligation:
    claim = f"agent {i}: {_CLAIM[key]} with {key} = {fraction_str(value)}"
    oid, label = f"bounds.{i}.{key}", CONSTANT_LABELS[key]
    if cert is not None and _at_most(cert, value):
        return Obligation(
            id=oid,
            label=label,
            claim=claim,
            verdict=Status.PROVED,
            method="calculus",
            margin=margin_str(value - cert),
            detail=f"certified {key}_i = {margin_str(cert)} by the bound-and-Lipschitz calculus "
            "(docs/bounds-calculus.md)",
            agent=i,
        )
    if cex is not None:
        return Obligation(
            id=oid,
            label=label,
            claim=claim,
            verdict=Status.REFUTED,
            method="search+interval",
            margin=None,
            detail="adversarial search; the violation is confirmed by interval evaluation"
            + ("" if cert is None else f"; certified {key}_i = {margin_str(cert)}"),
            counterexample=cex if cert is None else {**cex, "certified": margin_str(cert)},
            agent=i,
        )
    why = reason or (
        f"the calculus certifies only {key}_i <= {margin_str(cert)} > {fraction_str(value)}"
        if cert is not None
        else "the calculus cannot bound it"
    )
    return Obligation(
        id=oid,
        label=label,
        claim=claim,
        verdict=Status.UNKNOWN,
        method="calculus",
        margin=None,
        detail=f"{why}; no violation found by the adversarial search",
        agent=i,
    )


_CLAIM = {
    "M": "|f_i(x_i, x_j)| <= M on R^n (dynamics:bound)",
    "L1": "|f_i(x_i, x_j) - f_i(x_i, y_j)| <= L1 |x_j - y_j| (dynamics:bound1)",
    "L2": "|f_i(x_i, x_j) - f_i(y_i, x_j)| <= L2 |x_i - y_i| (dynamics:bound2)",
}
