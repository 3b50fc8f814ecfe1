"""The dynamics f_i of (general:feedback:law), compiled to vectorised numpy, and a
sampling check of the declared bounds M (dynamics:bound), L1 (dynamics:bound1)
and L2 (dynamics:bound2).

Sampling cannot prove a global bound; it can refute one.  :func:`check_bounds`
reports every sample that breaks a declared constant, and engine commands
refuse such a spec unless forced.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any

import numpy as np

from .errors import HypothesisViolation
from .spec import Spec

__all__ = ["Dynamics", "BoundsCheck", "check_bounds"]


class Dynamics:
    """f_i for every agent of a spec, evaluated on arrays.

    ``f(i, positions)`` takes ``positions[id]`` of shape (..., n) for i and its
    neighbours and returns (..., n).

    Examples
    --------
    >>> from symabs.spec import load_spec
    >>> dyn = Dynamics(load_spec("examples/paper_section6.toml"))
    >>> dyn.f("1", {"1": np.array([9.0, 4.0]), "2": np.array([4.0, 4.0])}).tolist()
    [-5.0, 0.0]
    """

    def __init__(self, spec: Spec) -> None:
        spec.require("dynamics")
        self.spec = spec
        self.exprs = {i: a.dynamics for i, a in spec.agents.items()}
        self.neighbors = {i: a.neighbors for i, a in spec.agents.items()}
        self.dimension = spec.system.dimension if spec.system else 1

    def f(self, i: str, positions: dict[str, np.ndarray]) -> np.ndarray:
        return self.exprs[i].evaluate(positions)  # type: ignore[union-attr]

    def translation_invariant(self, agents: Any) -> bool:
        """True when every f_l (l in agents) depends on positions only through differences."""
        return all(self.exprs[a].translation_invariant or self.exprs[a].is_zero for a in agents)


@dataclass
class BoundsCheck:
    """Result of sampling the declared M, L1, L2 against the dynamics."""

    samples: int
    max_norm: float
    max_L1_ratio: float
    max_L2_ratio: float
    violations: list[dict[str, Any]] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return not self.violations

    def to_json(self) -> dict[str, Any]:
        return {
            "samples": self.samples,
            "max_norm": self.max_norm,
            "max_L1_ratio": self.max_L1_ratio,
            "max_L2_ratio": self.max_L2_ratio,
            "violations": self.violations[:10],
            "ok": self.ok,
        }

    def raise_if_violated(self) -> None:
        if self.violations:
            v = self.violations[0]
            raise HypothesisViolation(
                f"bounds.{v['bound']}: the dynamics break the declared bound ({v['label']}): agent "
                f"{v['agent']} at {v['where']} gives {v['value']:.6g} > {v['declared']}; "
                "fix [bounds] or pass --force",
                label=v["label"],
                field=f"bounds.{v['bound']}",
            )


def check_bounds(spec: Spec, samples: int = 4000, seed: int = 0, tol: float = 1e-9) -> BoundsCheck:
    """Sample f_i over (and far beyond) the workspace and compare with M, L1, L2."""
    spec.require("dynamics", "bounds")
    dyn = Dynamics(spec)
    b = spec.bounds
    n = dyn.dimension
    rng = np.random.default_rng(seed)
    if spec.system and spec.system.workspace:
        lo = np.array([float(a) for a, _ in spec.system.workspace])
        hi = np.array([float(c) for _, c in spec.system.workspace])
    else:
        lo, hi = -np.ones(n) * 10, np.ones(n) * 10
    span = hi - lo
    M, L1, L2 = float(b.M), float(b.L1), float(b.L2)
    res = BoundsCheck(samples, 0.0, 0.0, 0.0)

    def draw(k: int) -> np.ndarray:
        x = lo - span + rng.random((k, n)) * 3 * span
        far = rng.random(k) < 0.1
        x[far] *= 10
        return x

    def record(
        i: str,
        bound: str,
        label: str,
        ratio: np.ndarray,
        declared: Fraction,
        limit: float,
        pos: dict[str, np.ndarray],
    ) -> None:
        bad = np.flatnonzero(ratio > limit)
        if bad.size:
            k = int(bad[0])
            res.violations.append(
                {
                    "agent": i,
                    "bound": bound,
                    "label": label,
                    "value": float(ratio[k]),
                    "declared": str(declared),
                    "where": {a: pos[a][k].tolist() for a in pos},
                }
            )

    for i, nbs in dyn.neighbors.items():
        pos = {a: draw(samples) for a in (i, *nbs)}
        f0 = dyn.f(i, pos)
        nrm = np.linalg.norm(f0, axis=-1)
        res.max_norm = max(res.max_norm, float(nrm.max()))
        record(i, "M", "dynamics:bound", nrm, b.M, M * (1 + tol), pos)
        scale = rng.choice([1e-3, 1e-1, 1.0, 10.0], size=(samples, 1))
        # L2: move x_i only
        dx = rng.normal(size=(samples, n)) * scale
        r2 = np.linalg.norm(dyn.f(i, {**pos, i: pos[i] + dx}) - f0, axis=-1) / np.linalg.norm(
            dx, axis=-1
        )
        res.max_L2_ratio = max(res.max_L2_ratio, float(r2.max()))
        record(i, "L2", "dynamics:bound2", r2, b.L2, L2 * (1 + 1e-6) + tol, pos)
        if nbs:  # L1: move the neighbours only
            steps = {a: rng.normal(size=(samples, n)) * scale for a in nbs}
            moved = {**pos, **{a: pos[a] + s for a, s in steps.items()}}
            dn = np.sqrt(sum(np.sum(s * s, axis=-1) for s in steps.values()))
            r1 = np.linalg.norm(dyn.f(i, moved) - f0, axis=-1) / dn
            res.max_L1_ratio = max(res.max_L1_ratio, float(r1.max()))
            record(i, "L1", "dynamics:bound1", r1, b.L1, L1 * (1 + 1e-6) + tol, pos)
    return res
