"""The ``contract`` field of ``[tasks.ID]``: the region an agent commits to stay in for ever
(an assume-guarantee contract of the robust games, docs/synthesis.md "Contracts").

Agent j's contract R_j is a set of its own cells.  Its game adds "always in R_j" to its
objective (the guarantee); every agent i that has j in its m-neighbour set restricts j's
envelope moves to E_j(l_j) ∩ R_j (the assumption).  Soundness is an induction over the
time steps (:mod:`symabs.synthesis.contracts`).  Forms:

* ``contract = REGION`` -- a name of ``[tasks.regions]`` or an inline region (box, ball, a
  list of cells): R_j is the set of cells lying *inside* it (every point of the closed
  cell), exact (:meth:`symabs.spec.tasks.Region.mask`);
* ``contract = { corridor = k }`` -- the cells within k cells (Chebyshev distance of the
  multi-indices) of a nominal plan of the agent (its plan on TS_j with its members held at
  their initial cells, :func:`symabs.synthesis.contracts.nominal_plan`), k an integer in
  0..:data:`MAX_CORRIDOR`;
* ``contract = false`` -- no contract: none is derived for this agent;
* absent -- in robust and auto mode, derived when a plain game is lost (corridors of growing
  k, :data:`symabs.synthesis.contracts.DERIVED_CORRIDORS`); ``synthesis.json`` says which.

Examples
--------
>>> c = parse_contract({"corridor": 2}, "tasks.1.contract", lambda v, name: None)
>>> c.kind.value, c.corridor
('corridor', 2)
>>> parse_contract(False, "tasks.1.contract", lambda v, name: None).kind.value
'none'
>>> try:
...     parse_contract({"corridor": -1}, "tasks.1.contract", lambda v, name: None)
... except Exception as exc:
...     print(exc.field)
tasks.1.contract.corridor
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from enum import StrEnum
from typing import Any

from ..core.errors import SpecError

__all__ = ["Contract", "ContractKind", "parse_contract", "MAX_CORRIDOR"]

#: The widest corridor a spec may ask for (cells either side of the nominal plan).
MAX_CORRIDOR = 1000


class ContractKind(StrEnum):
    """Where an agent's contract region comes from."""

    REGION = "region"  # the cells inside a region of the spec
    CORRIDOR = "corridor"  # the cells within k cells of the agent's nominal plan
    NONE = "none"  # no contract (never derived)


@dataclass(frozen=True)
class Contract:
    """An agent's contract as the spec gives it (``field`` names it for messages;
    ``region`` a :class:`symabs.spec.tasks.Region`, which imports this module)."""

    kind: ContractKind
    field: str
    region: Any = None
    corridor: int | None = None

    def to_json(self) -> Any:
        """As ``[tasks.ID] contract`` would give it (parsing it again gives the same)."""
        if self.kind is ContractKind.NONE:
            return False
        if self.kind is ContractKind.CORRIDOR:
            return {"corridor": self.corridor}
        assert self.region is not None
        return self.region.to_json()


def parse_contract(v: Any, name: str, region: Callable[[Any, str], Any]) -> Contract:
    """The contract of ``[tasks.ID] contract`` (``region(v, name)`` parses a region: a name of
    ``[tasks.regions]`` or inline).  Bad input raises :class:`SpecError` naming the field."""
    if v is False:
        return Contract(ContractKind.NONE, name)
    if isinstance(v, dict) and "corridor" in v:
        if set(v) != {"corridor"}:
            raise SpecError(name, v, "expected { corridor = k } (k cells around the nominal plan)")
        k = v["corridor"]
        if isinstance(k, bool) or not isinstance(k, int) or not 0 <= k <= MAX_CORRIDOR:
            raise SpecError(
                f"{name}.corridor",
                k,
                f"expected an integer number of cells in 0..{MAX_CORRIDOR} (the corridor's "
                "half-width around the nominal plan)",
            )
        return Contract(ContractKind.CORRIDOR, name, corridor=k)
    if v is True:
        raise SpecError(
            name, v, "expected a region, { corridor = k } or false (absent: derived if needed)"
        )
    return Contract(ContractKind.REGION, name, region=region(v, name))
