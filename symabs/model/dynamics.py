"""The dynamics f_i of (general:feedback:law), evaluated vectorised on numpy arrays.

The constants M (dynamics:bound), L1 (dynamics:bound1) and L2 (dynamics:bound2) are checked
against these expressions by the obligations of :mod:`symabs.certify.premises` (a certified
calculus and an adversarial search), not here.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..core.display import one_line
from ..spec.expressions import Expression
from ..spec.model import Spec

__all__ = ["Dynamics"]


class Dynamics:
    """f_i for every agent of a spec, evaluated on arrays.

    ``f(i, positions)`` takes ``positions[id]`` of shape (..., n) for i and its
    neighbours and returns (..., n).

    Examples
    --------
    >>> from symabs.spec.parse import load_spec
    >>> dyn = Dynamics(load_spec("examples/paper_section6.toml"))
    >>> dyn.f("1", {"1": np.array([9.0, 4.0]), "2": np.array([4.0, 4.0])}).tolist()
    [-5.0, 0.0]
    """

    def __repr__(self) -> str:
        return one_line("Dynamics", [f"{len(self.exprs):,} agents", f"n={self.dimension}"])

    def __init__(self, spec: Spec) -> None:
        spec.require("dynamics")
        self.spec = spec
        self.exprs: dict[str, Expression] = {}
        for i, a in spec.agents.items():
            assert a.dynamics is not None  # spec.require("dynamics")
            self.exprs[i] = a.dynamics
        self.neighbors = {i: a.neighbors for i, a in spec.agents.items()}
        self.dimension = spec.system.dimension if spec.system else 1

    def f(self, i: str, positions: dict[str, np.ndarray]) -> np.ndarray:
        return self.exprs[i].evaluate(positions)

    def translation_invariant(self, agents: Any) -> bool:
        """True when every f_l (l in agents) depends on positions only through differences."""
        return all(self.exprs[a].translation_invariant or self.exprs[a].is_zero for a in agents)
