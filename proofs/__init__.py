"""Machine-checked claims of the paper, one module per lemma, proposition,
theorem and corollary.  Each module exposes ``obligations(quick=True)``
returning :class:`Claim` objects; ``symabs prove`` runs them all and the
tests in ``tests/`` run the same obligations.

A claim's ``expected`` status is ``"proved"`` or ``"passed"`` for the
mathematics as verified, and ``"refuted"`` for a statement as printed in the
paper that the tool disproves (each such claim is in docs/errata.md).
"""

from __future__ import annotations

import importlib
import time
from dataclasses import asdict, dataclass
from typing import Any

__all__ = ["Claim", "MODULES", "run_all", "run_module"]

MODULES = [
    "example_2_2",
    "lemma_3_2",
    "lemma_3_7",
    "lemma_3_8",
    "lemma_3_9",
    "proposition_3_10",
    "proposition_3_18",
    "theorem_5_1",
    "corollary_5_3",
    "theorem_5_5",
    "corollary_5_6",
    "fact_1",
    "appendix",
    "section_6",
]


@dataclass
class Claim:
    claim: str
    label: str
    statement: str
    method: str  # exact | sympy | z3 | interval | exhaustive | random | simulation
    status: str  # proved | refuted | unknown | passed
    detail: str = ""
    expected: str = "proved"
    counterexample: Any = None

    @property
    def as_expected(self) -> bool:
        return self.status == self.expected

    def to_json(self) -> dict[str, Any]:
        d = asdict(self)
        d["as_expected"] = self.as_expected
        return d


def run_module(name: str, quick: bool = True) -> list[Claim]:
    mod = importlib.import_module(f"proofs.{name}")
    return list(mod.obligations(quick=quick))


def run_all(quick: bool = True) -> list[dict[str, Any]]:
    out = []
    for name in MODULES:
        t0 = time.perf_counter()
        claims = run_module(name, quick)
        dur = time.perf_counter() - t0
        for c in claims:
            d = c.to_json()
            d["module"] = f"proofs/{name}.py"
            d["seconds"] = round(dur / max(1, len(claims)), 3)
            out.append(d)
    return out
