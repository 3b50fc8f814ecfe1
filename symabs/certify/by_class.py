"""Verify by class (issue 24 item 1): which agents share which obligations, and the
simulation and workspace checks once per reference IVP up to renaming.

Two partitions of the agents, both exact (docs/spec.md "Verify by class"):

* the *classes* of :func:`symabs.model.agent_classes.agent_classes` -- the zero-deviation case
  (lemma:zero:deviation), |N_i| and f_i up to renaming -- carry the exact per-agent obligations
  (alpha, control, tube, endpoint, planning) and the constants ``bounds.<i>.*``: they read the
  agent through nothing else;
* the *reference classes* refine them by the reference IVP of Definition 3.4 up to renaming
  (:func:`symabs.model.agent_classes.reference_signature`): the falsifier
  (``agent.i.falsifier``, conditionCC) and the workspace check (``agent.i.workspace``,
  remark:post:nonempty) read the trajectories chi_l^[i] of every member, so they run once on
  *every* reference class (none sampled, none skipped), on its representative's sub-network.

What the time budget does not reach is one unknown obligation, ``network.unchecked``, that
names how many agents were not compared: by-class verify never passes what it did not run.

Examples
--------
>>> from symabs.spec.parse import load_spec
>>> from symabs.theory.design import design
>>> D = design(load_spec("examples/paper_section6.toml"))
>>> obls, ref = reference_checks(D, D.classes(), falsify=False, sim={"seed": 0})
>>> ref.n_classes, [o.id for o in obls]
(3, ['agent.2.workspace', 'agent.1.workspace', 'agent.4.workspace'])
>>> ref.representative_of(2)  # agent 3 has agent 1's reference IVP up to renaming
'1'
"""

from __future__ import annotations

import dataclasses
import re
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from ..core.status import Status
from ..model.agent_classes import reference_signature
from .budget import Clock, not_checked
from .obligations import Obligation
from .workspace import workspace_obligation, workspace_rows

if TYPE_CHECKING:  # pragma: no cover
    from ..theory.design import Design

__all__ = [
    "ReferenceClasses",
    "reference_checks",
    "reference_key",
    "shared_workspace",
    "lookup",
    "REFERENCE_KINDS",
]

#: the per-agent obligations keyed on the reference IVP (the others: on the class key)
REFERENCE_KINDS = ("falsifier", "workspace")
#: agents compared per batch before their new reference classes are checked
BATCH = 64
_AGENT_ID = re.compile(r"(agent|bounds)\.([A-Za-z0-9_]+)\.(.+)")


@dataclass
class ReferenceClasses:
    """``labels[k]``: the reference class of the k-th agent (spec order), -1 when the time
    budget ended before it was compared; ``reps[c]``: the representative of class c."""

    labels: np.ndarray
    reps: list[str] = field(default_factory=list)
    sizes: list[int] = field(default_factory=list)

    @property
    def n_classes(self) -> int:
        return len(self.reps)

    @property
    def unchecked(self) -> int:
        return int(np.count_nonzero(self.labels < 0))

    def representative_of(self, k: int) -> str | None:
        c = int(self.labels[k])
        return None if c < 0 else self.reps[c]

    def to_json(self, limit: int = 20) -> dict[str, Any]:
        order = np.argsort(-np.array(self.sizes, dtype=np.int64), kind="stable")[:limit]
        return {
            "count": self.n_classes,
            "agents_compared": int(len(self.labels) - self.unchecked),
            "agents_unchecked": self.unchecked,
            "largest": [{"representative": self.reps[c], "size": self.sizes[c]} for c in order],
        }


def reference_checks(
    D: Design, classes: Any, *, falsify: bool, sim: dict, clock: Clock | None = None
) -> tuple[list[Obligation], ReferenceClasses]:
    """The falsifier and the workspace check once per reference class (module doc), the
    agents compared in batches of :data:`BATCH` as far as the budget reaches."""
    clock = clock if clock is not None else Clock(None)
    ids, n, m = classes.ids, len(classes.ids), D.parameters.m
    ref = ReferenceClasses(np.full(n, -1, dtype=np.int64))
    seen: dict[tuple, int] = {}
    subs: list[Design] = []
    out: list[Obligation] = []
    for start in range(0, n, BATCH):  # agents in batches: compare, then check the new classes
        if clock.expired():
            break
        first = ref.n_classes
        for k in range(start, min(n, start + BATCH)):
            if clock.expired():
                break
            i = ids[k]
            clock.note(f"reference IVPs: agent {k + 1:,} of {n:,}, {ref.n_classes:,} classes")
            sig, sub = reference_signature(D.spec, i, m)
            key = (int(classes.labels[k]), sig)
            c = seen.get(key)
            if c is None:
                c = seen[key] = ref.n_classes
                ref.reps.append(i)
                ref.sizes.append(0)
                subs.append(dataclasses.replace(D, spec=sub))
            ref.labels[k] = c
            ref.sizes[c] += 1
        out += _check(subs, ref, range(first, ref.n_classes), falsify, sim, clock)
    for o in out:
        assert o.agent is not None  # a per-agent obligation of a representative
        size = ref.sizes[ref.reps.index(o.agent)]
        o.detail += f" [checked once for the {size:,} agents with this reference IVP]"
    if ref.unchecked:
        out.append(_unchecked(clock, ref, n))
    return out, ref


def reference_key(D: Design, classes: Any, i: str) -> tuple:
    """What ``agent.i.workspace`` reads of agent i (remark:post:nonempty): its class
    (:func:`symabs.model.agent_classes.agent_classes`), its reference IVP up to renaming
    (:func:`symabs.model.agent_classes.reference_signature`, Definition 3.4) and its planning
    radius r_i (distance:r) as exact rationals; the grid, dt and the field's Lipschitz
    bound are the design's.  Equal keys, equal workspace checks.

    Examples
    --------
    >>> from symabs.spec.parse import load_spec
    >>> from symabs.theory.design import design
    >>> D = design(load_spec("examples/paper_section6.toml"))
    >>> reference_key(D, D.classes(), "1") == reference_key(D, D.classes(), "3")
    True
    >>> reference_key(D, D.classes(), "1") == reference_key(D, D.classes(), "4")
    False
    """
    sig, _ = reference_signature(D.spec, i, D.parameters.m)
    z = D.agents[i].zeta
    return int(classes.labels[classes.ids.index(i)]), sig, z.radius_lower(), z.radius_exact()


def shared_workspace(o: Obligation, i: str) -> Obligation:
    """Agent i's ``agent.<i>.workspace``: the verdict ``o`` of an agent with the same
    :func:`reference_key` (its detail names that agent; no time spent here)."""
    return dataclasses.replace(
        o,
        id=f"agent.{i}.workspace",
        claim=o.claim.replace(f"agent {o.agent}:", f"agent {i}:", 1),
        agent=i,
        detail=f"{o.detail} [agent {o.agent}'s check: the same reference IVP up to renaming]",
        seconds=0.0,
    )


def _check(subs, ref: ReferenceClasses, new: range, falsify: bool, sim: dict, clock: Clock):
    """The workspace checks of the classes ``new`` (the exact ones first, the smallest
    first), then their falsifiers; what the budget leaves is unknown."""
    from .falsifier import falsify as run_falsifier

    out: list[Obligation] = []
    for c in sorted(new, key=lambda c: workspace_rows(subs[c], ref.reps[c])):
        out.append(workspace_obligation(subs[c], ref.reps[c], seed=sim["seed"], clock=clock))
    for c in new if falsify else ():
        i = ref.reps[c]
        if clock.expired():
            out.append(not_checked(clock, f"agent.{i}.falsifier", "conditionCC", "", agent=i))
        else:
            out.append(run_falsifier(subs[c], i, **_falsifier_args(sim), clock=clock))
    return out


def _falsifier_args(sim: dict) -> dict:
    return {k: sim[k] for k in ("seed", "samples", "steps") if k in sim}


def _unchecked(clock: Clock, ref: ReferenceClasses, n: int) -> Obligation:
    return Obligation(
        id="network.unchecked",
        label="conditionCC",
        claim=f"the falsifier and the workspace check of the {ref.unchecked:,} of {n:,} agents "
        "not compared with a checked reference IVP",
        verdict=Status.UNKNOWN,
        method="budget",
        detail=f"{clock.describe()} was spent after {n - ref.unchecked:,} agents "
        f"({ref.n_classes:,} reference classes checked); raise it with --time-budget",
        budget=f"{clock.seconds:g} s total" if clock.seconds is not None else None,
    )


def lookup(cert: Any, oid: str) -> Obligation:
    """The obligation that decides ``oid`` in a by-class certificate: ``agent.i.<kind>`` of
    agent i's class representative (reference class for :data:`REFERENCE_KINDS`, or
    ``network.unchecked``), ``bounds.i.<K>`` of the representative checked for f_i."""
    by_id = {o.id: o for o in cert.obligations}
    if oid in by_id:
        return by_id[oid]
    mt = _AGENT_ID.fullmatch(oid)
    if mt is None or not cert.by_class:
        raise KeyError(oid)
    what, i, kind = mt.groups()
    classes = cert.classes
    k = classes.ids.index(i)
    if what == "agent" and kind in REFERENCE_KINDS:
        rep = cert.reference.representative_of(k)
        return by_id[f"agent.{rep}.{kind}" if rep is not None else "network.unchecked"]
    c = int(classes.labels[k])
    if what == "agent":
        return by_id[f"{what}.{classes.representative(c)}.{kind}"]
    key = classes.keys[c]
    for cc, other in enumerate(classes.keys):  # the first class with the same f_i
        if (other["neighbours"], other["dynamics"]) == (key["neighbours"], key["dynamics"]):
            return by_id[f"bounds.{classes.representative(cc)}.{kind}"]
    raise KeyError(oid)
