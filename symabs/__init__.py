"""symabs: executable, machine-checked abstractions of varying decentralization degree.

Boskos & Dimarogonas, *Abstractions of Varying Decentralization Degree for Coupled
Multi-Agent Systems*.  Public names grouped by paper section.
"""

from __future__ import annotations

import importlib
import sys
import types
from typing import Any

# Public names grouped by paper section; modules load lazily (PEP 562) so that
# `symabs verify` does not pay for sympy or matplotlib it does not use.
_SECTIONS: dict[str, tuple[tuple[str, tuple[str, ...]], ...]] = {
    "input: errors, verdicts, exact numbers, spec files, expressions": (
        (
            "core.errors",
            (
                "SymabsError",
                "SpecError",
                "HypothesisViolation",
                "ExpressionError",
                "ResourceRefusal",
                "UnknownAgent",
                "BadArgument",
            ),
        ),
        ("core.status", ("Status", "ExitCode", "weakest")),
        ("core.exact", ("Surd", "to_fraction")),
        (
            "spec.model",
            (
                "Spec",
                "System",
                "Agent",
                "Bounds",
                "DesignParameters",
                "Scenario",
            ),
        ),
        ("spec.parse", ("load_spec", "parse_spec")),
        ("spec.write", ("spec_to_dict", "spec_to_toml")),
        ("spec.graph", ("spec_from_graph",)),
        ("spec.sympy_text", ("expression_text",)),
        ("rigorous.calculus", ("CertifiedBounds", "certify_bounds", "search_violations")),
        ("spec.templates", ("DynamicsTemplate",)),
        ("spec.network", ("Network",)),
        ("spec.temporal_logic", ("Formula", "DFA", "parse_ltl", "to_dfa")),
    ),
    "Section 2: m-neighbour sets (Definition 2.1, Lemmas 3.2, 3.9)": (
        (
            "model.neighbors",
            (
                "Digraph",
                "Neighborhood",
                "network",
                "neighborhood",
                "neighbor_set",
                "ordering",
                "project",
                "consistent",
                "reference_case",
                "theorem_5_5_applies",
                "zero_deviation_applies",
                "n_max",
                "all_layers",
            ),
        ),
        (
            "model.agent_classes",
            (
                "AgentClasses",
                "agent_classes",
                "zero_deviation_vector",
                "local_spec",
                "csr_of",
                "reference_signature",
            ),
        ),
        ("spec.generate", ("random_geometric", "ring", "rgg_edges", "write_network")),
    ),
    "Section 3: dynamics, cells, reference trajectories (Definitions 3.1, 3.4)": (
        ("model.dynamics", ("Dynamics",)),
        ("model.cells", ("Grid", "ball_cells")),
        ("rigorous.integrate", ("rk4", "validated_rk4", "reference_margin")),
        ("model.trajectories", ("ReferenceSystem",)),
    ),
    "Sections 3-5, Appendix: bounds (Proposition 3.10, Theorems 5.1/5.5, Corollaries 5.3/5.6)": (
        ("theory.times", ("Enclosure", "t_star", "t_bar")),
        (
            "theory.bounds",
            ("H_closed_form", "H_appendix", "H_float", "H_interval", "TheoremBounds", "Constants"),
        ),
        ("theory.formulas", ("formulas_report",)),
        ("theory.theorem_derivations", ("derive",)),
        ("theory.derivations", ("constraints_report",)),
        (
            "theory.profiles",
            (
                "Zeta",
                "ConstantZeta",
                "ZeroZeta",
                "FractionZeta",
                "OptimalZeta",
                "make_zeta",
                "optimal_zeta",
            ),
        ),
        ("theory.control_bound", ("ControlBound",)),
        ("theory.design", ("Design", "AgentDesign", "design")),
    ),
    "certification (Definition 3.14, Theorems 5.1/5.5)": (
        ("certify.obligations", ("Obligation", "resolve")),
        ("certify.verify", ("Certificate", "verify")),
        ("certify.falsifier", ("falsify",)),
        ("certify.workspace", ("workspace_obligation",)),
        ("certify.by_class", ("ReferenceClasses", "reference_checks")),
        ("certify.budget", ("Clock",)),
    ),
    "abstraction and control (Definition 3.15, Section 4, Proposition 3.18, Section 6)": (
        ("engine.transys", ("AgentAbstraction", "PostResult", "TransitionTable", "PatternTable")),
        ("apps.closed_loop", ("StepResult", "closed_loop_step", "execute_plan")),
        ("apps.reach", ("Reach", "ScenarioResult", "reachable", "run_scenario")),
        ("apps.main_job", ("JobReport", "run_job")),
        ("apps.study", ("Study", "study")),
        ("engine.store", ("Store", "StoreBuild", "build_store", "open_store", "trust_store")),
        ("core.scheduling", ("Runner",)),
    ),
    "synthesis on the abstractions (Definition 3.15, Proposition 3.18; docs/synthesis.md)": (
        ("synthesis.synthesize", ("synthesize",)),
        ("synthesis.result", ("SynthesisResult", "AgentSynthesis")),
        ("spec.tasks", ("ObjectiveKind", "SynthesisMode")),
    ),
}
_WHERE = {name: mod for group in _SECTIONS.values() for mod, names in group for name in names}


__all__ = [name for group in _SECTIONS.values() for _, names in group for name in names]


# Functions named like their module (``symabs.design()`` in ``symabs/theory/design.py``,
# ``symabs.falsify()`` in ``symabs/certify/falsifier.py``): the package attribute stays the function even
# after the submodule is imported (``from symabs.theory.design import design`` imports the module).
_SHADOWED = {name for name, mod in _WHERE.items() if name == mod}


class _Package(types.ModuleType):
    def __setattr__(self, name: str, value: Any) -> None:
        if name in _SHADOWED and isinstance(value, types.ModuleType):
            return
        super().__setattr__(name, value)


sys.modules[__name__].__class__ = _Package


def __getattr__(name: str) -> Any:
    if name == "__version__":  # read when asked: importlib.metadata costs 25-30 ms of a start
        from .core.version import package_version

        globals()[name] = value = package_version()
        return value
    mod = _WHERE.get(name)
    if mod is None:
        raise AttributeError(f"module 'symabs' has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{mod}", __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(__all__)
