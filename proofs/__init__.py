"""Machine-checked claims of the paper, one module per lemma, proposition,
theorem and corollary.  Each module exposes ``obligations(quick=True)``
returning :class:`Claim` objects; ``symabs prove`` runs them all and the
tests in ``tests/`` run the same obligations.

A claim's ``expected`` status is ``"proved"`` or ``"passed"`` for the
mathematics as verified, and ``"refuted"`` for a statement as printed in the
paper that the tool disproves (each such claim is in docs/errata.md).

Statuses are :class:`symabs.core.status.Status`.  A claim whose method is sampling (``random``,
``simulation``, ``sampling``) is at most ``passed``: sampling can refute or pass, never prove.
A bounded exhaustive check (``exhaustive``) is proved only for its bound, which its statement
says ("for every digraph with <= 3 agents").
"""

from __future__ import annotations

import importlib
import time
from dataclasses import asdict, dataclass
from typing import Any

from symabs.core.status import Status, weakest

__all__ = ["Claim", "MODULES", "run_all", "run_module", "certificate_status"]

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
    status: Status
    detail: str = ""
    expected: Status = Status.PROVED
    counterexample: Any = None

    def __post_init__(self) -> None:
        self.status = Status(self.status)
        self.expected = Status(self.expected)
        if self.method in SAMPLING and self.status is Status.PROVED:
            self.status = Status.PASSED
        if self.method == "exhaustive" and "<=" not in self.statement:
            raise ValueError(f"claim {self.claim!r}: an exhaustive check must state its bound")

    @property
    def as_expected(self) -> bool:
        return self.status == self.expected

    def to_json(self) -> dict[str, Any]:
        d = asdict(self)
        d["status"], d["expected"] = self.status.value, self.expected.value
        d["as_expected"] = self.as_expected
        return d


SAMPLING = ("random", "simulation", "sampling")


def certificate_status(cert: Any) -> Status:
    """The weakest status of a certificate's obligations: a claim that rests on a verify run
    is no stronger than its weakest obligation (a falsifier that only passed makes it passed)."""
    return weakest(o.status for o in cert.obligations)


def run_module(name: str, quick: bool = True) -> list[Claim]:
    mod = importlib.import_module(f"proofs.{name}")
    return list(mod.obligations(quick=quick))


def run_all(quick: bool = True) -> list[dict[str, Any]]:
    """Every module's claims as JSON rows (module, seconds per claim added).

    The compiled kernels are loaded first (:func:`symabs.rigorous.compiled.rk4.warm_up`, about 1-2 s;
    about 40 s the first time on a machine, when numba compiles them):
    the simulations of Lemmas 3.7, 3.8 and Proposition 3.10 make many small integrations
    that run compiled only once a kernel is loaded (the same values bit for bit); measured
    on the 2-core machine they then take 13 s instead of 85 s."""
    from symabs.rigorous.compiled import rk4 as compiled_rk4

    compiled_rk4.warm_up()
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
