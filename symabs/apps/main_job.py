"""The main job of ``symabs run``: verify, build the abstractions, reach, closed loop, report.

:func:`run_job` verifies the spec (:func:`symabs.certify.verify.verify`), builds every agent's
TS_i (:class:`symabs.engine.transys.AgentAbstraction`), runs the ``[scenario]`` (Section 6 by
default, :func:`symabs.apps.reach.run_scenario`) and, unless told not to, the same scenario with
tool-chosen designs for m = 1 and the spec's m.  The report separates what is *proved*
(``verify``, ``verify_ok``) from what is *simulated* (``simulation``, ``simulation_ok``: the
closed loop's landings and largest |v_i|); ``ok`` is the run's verdict, true only when both
hold and the exit status is 0.  A simulated violation of v_max (``input:bound``) or a missed
cell is reported as violated and makes the job's exit status 1, and no sentence of the
summary claims more than the numbers say.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any

from ..certify.verify import Certificate, verify
from ..core.display import one_line
from ..core.errors import SpecError, SymabsError
from ..core.scheduling import Background
from ..core.status import ExitCode
from ..engine.transys import AgentAbstraction, shared_groups
from ..spec.model import Scenario, Spec
from ..theory.design import Design, design
from .reach import ScenarioResult, run_scenario

__all__ = [
    "JobReport",
    "run_job",
    "default_scenario",
    "comparison_specs",
    "comparison_designs",
    "comparison_results",
]


@dataclass
class JobReport:
    """What ``symabs run`` writes: the report, the panels of the figure, the certificate."""

    report: dict[str, Any]
    certificate: Certificate
    panels: list[tuple[str, ScenarioResult]] = field(default_factory=list)
    exit_code: ExitCode = ExitCode.OK

    def __repr__(self) -> str:
        return one_line(
            "JobReport",
            [
                "ok" if self.report.get("ok") else "NOT ok",
                f"exit {int(self.exit_code)}",
                f"{len(self.panels)} panels",
                repr(self.certificate),
            ],
        )

    def summary(self) -> list[str]:
        """Plain sentences for people, each true of the numbers in the report."""
        r, D = self.report, self.certificate.design
        if r["verify_ok"]:
            lines = [
                f"verify: ok (Theorem {D.theorem}, dt = {D.dt}, d_max = {D.dmax}; proved "
                "and passed obligations only)"
            ]
        else:
            lines = [
                f"verify: NOT ok (Theorem {D.theorem}, dt = {D.dt}, d_max = {D.dmax}; an "
                "obligation is refuted or unknown: symabs verify lists it)"
            ]
        if "simulation" not in r:
            if not r["verify_ok"]:
                lines.append(
                    "the report holds verify only (no abstraction, reachability or "
                    "closed loop rests on a refuted design)"
                )
            return lines
        sim, v = r["simulation"], r["simulation"]["v_max"]
        over = {i: round(x, 4) for i, x in sim["max_abs_v"].items() if x > float(Fraction(v))}
        within = {i: round(x, 4) for i, x in sim["max_abs_v"].items() if i not in over}
        lines.append(f"reachable cells {r['reachable_cells']}")
        if r.get("shared_pattern_tables"):
            lines.append(f"agents sharing one pattern table: {r['shared_pattern_tables']}")
        land = (
            "every agent landed in its chosen cell"
            if sim["all_landed"]
            else ("NOT every agent landed in its chosen cell")
        )
        lines.append(f"closed loop (simulation): {land}")
        if within:
            lines.append(f"  max |v_i| = {within} <= v_max = {v}")
        if over:
            lines.append(f"  max |v_i| = {over} > v_max = {v}: VIOLATED (simulation)")
        for note in r.get("notes", []):
            lines.append(f"  note: {note}")
        for c in r.get("comparison", []):
            lines.append(
                f"  {c['design']}: "
                + (
                    c.get("error")
                    or (
                        f"dt = {c['dt']}, d_max = {c['dmax']}, grid {c['grid']}, reachable cells "
                        f"{c['reachable_cells']}, {_MEASURE.get(len(c['grid']), 'volume')} "
                        f"{c['reachable_area']}"
                    )
                )
            )
        return lines


def default_scenario(spec: Spec) -> Spec:
    """A scenario when the spec has none: agents on a circle around the workspace centre."""
    ws = spec.required_system.workspace
    if ws is None:
        raise SpecError("system.workspace", None, "a default scenario needs the workspace")
    c = [(a + b) / 2 for a, b in ws]
    rad = min(b - a for a, b in ws) / 3
    init = {}
    for k, i in enumerate(spec.agents):
        ang = 2 * math.pi * k / len(spec.agents)
        p = [c[0] + rad * Fraction(math.cos(ang)).limit_denominator(100)]
        if len(ws) > 1:
            p.append(c[1] + rad * Fraction(math.sin(ang)).limit_denominator(100))
        init[i] = tuple(p + c[2:])
    dt = spec.required_design.dt
    horizon = 4 * dt if dt else Fraction(1)
    return dataclasses.replace(spec, scenario=Scenario(init, horizon))


_MEASURE = {1: "length", 2: "area"}  #: the word for cells x cell measure, by dimension


def _areas(D: Design, result: ScenarioResult) -> dict[str, float]:
    """Reachable volume per agent: cells x cell volume (comparable across grids)."""
    vol = float(math.prod(D.required_grid().h))
    return {i: round(c * vol, 4) for i, c in result.to_json()["reachable_cells"].items()}


def _row(name: str, D: Design, res: ScenarioResult) -> dict[str, Any]:
    return {
        "design": name,
        "theorem": D.theorem,
        "dt": str(D.dt),
        "dmax": str(D.dmax),
        "grid": list(D.required_grid().counts),
        "reachable_cells": res.to_json()["reachable_cells"],
        "reachable_area": _areas(D, res),
    }


def _abstractions(D: Design) -> tuple[dict[str, AgentAbstraction], list[list[str]]]:
    """Every agent's TS_i, and the groups of agents with the same reference IVP up to
    renaming, which share one table of offset patterns (:func:`symabs.engine.transys.shared_groups`;
    groups of one agent included)."""
    abs_ = {i: AgentAbstraction(D, i) for i in D.spec.agents}
    return abs_, shared_groups(abs_)


def comparison_specs(spec: Spec) -> list[tuple[int, Spec]]:
    """The comparison designs of ``run``: the spec with tool-chosen dt and d_max (both
    omitted) for m = 1 and for the spec's m, as ``(m, spec)`` (the one home of the list;
    the CLI's step budget checks the same designs)."""
    d = spec.required_design
    return [
        (m, dataclasses.replace(spec, design=dataclasses.replace(d, m=m, dt=None, dmax=None)))
        for m in sorted({1, d.m})
    ]


def comparison_results(
    spec: Spec, which: Sequence[int] | None = None
) -> list[tuple[str, ScenarioResult | None, dict[str, Any]]]:
    """The scenario again with tool-chosen dt and d_max for m = 1 and the spec's m:
    (panel title, result, report row) per design; a design the theorems cannot give has
    no result and an ``error`` row.  ``which``: only the designs of these m (in the order of
    :func:`comparison_specs`)."""
    return [_result(m, d) for m, d in comparison_designs(spec) if which is None or m in which]


def comparison_designs(spec: Spec) -> list[tuple[int, Design | SymabsError]]:
    """The comparison designs (:func:`comparison_specs`) as ``(m, design)``, the design
    replaced by its error where the theorems cannot give it (the CLI's step budget reads
    their dt, and hands them to :func:`run_job`: derived once)."""
    out: list[tuple[int, Design | SymabsError]] = []
    for m, var in comparison_specs(spec):
        try:
            out.append((m, design(var)))
        except SymabsError as exc:  # a design the theorems cannot give
            out.append((m, exc))
    return out


_Row = tuple[str, ScenarioResult | None, dict[str, Any]]  #: (panel title, result, report row)


def _result(m: int, Dv: Design | SymabsError) -> _Row:
    """:func:`comparison_results`' entry of the design ``Dv`` of m (or its error)."""
    if isinstance(Dv, SymabsError):
        return ("", None, {"design": f"m = {m} (chosen)", "error": str(Dv)})
    rv = run_scenario(Dv, _abstractions(Dv)[0])
    return (f"m = {m} (tool-chosen dt, d_max)", rv, _row(f"m = {m} (chosen)", Dv, rv))


def _in_child(designs: list[tuple[int, Design | SymabsError]]) -> list[_Row]:
    """The entries of ``designs`` (the Background's one argument, given by the fork)."""
    return [_result(m, d) for m, d in designs]


#: ``run_job``'s ``panel``: (index, count, title, result) of a panel of the figure
PanelReady = Callable[[int, int, str, ScenarioResult], Any]


class _Comparison:
    """The comparison designs of :func:`run_job`, derived in process at once (so the
    figure's panel count is known), their scenarios split between two cores: the first
    design's (m = 1, the smallest dt, so the most steps) in a forked child from the start,
    the others' in process once the spec's own scenario is done (the parent would wait idle
    for the child otherwise: issue 27 item 3).  :meth:`results` lists them in
    :func:`comparison_specs`' order, the same rows and panels as :func:`comparison_results`
    in process."""

    def __init__(self, spec: Spec, parallel: bool, designs: list | None = None) -> None:
        self.designs = comparison_designs(spec) if designs is None else designs
        self.first, self.rest = self.designs[:1], self.designs[1:]
        self.pending = Background(_in_child, self.first, parallel)
        if not self.pending.forked:  # one core: everything in process, in the list's order
            self.first, self.rest = [], self.designs
        #: the figure's panel of each design with a result (the spec's own is panel 0)
        self.index: dict[int, int] = {}
        for m, d in self.designs:
            if not isinstance(d, SymabsError):
                self.index[m] = 1 + len(self.index)

    def results(self, ready: Callable[[int, str, ScenarioResult], Any]) -> list[_Row]:
        """Every entry; ``ready(index, title, result)`` as each panel's result is known."""
        got: dict[int, _Row] = {}
        try:
            for m, d in self.rest:
                got[m] = row = _result(m, d)
                if row[1] is not None:
                    ready(self.index[m], row[0], row[1])
        except Exception:  # the first design's error comes first, as in process
            if self.first:
                self.pending.result()
            raise
        if self.first:
            for (m, _), row in zip(self.first, self.pending.result(), strict=True):
                got[m] = row
                if row[1] is not None:
                    ready(self.index[m], row[0], row[1])
        return [got[m] for m, _ in self.designs]

    def cancel(self) -> None:
        self.pending.cancel()


def _comparison(
    pending: _Comparison, say: Callable[[str], None], job: JobReport, ready: Callable
) -> None:
    for title, rv, row in pending.results(ready):
        if rv is not None:
            say(
                f"comparison: {title.split(' (')[0]}, tool-chosen dt = {rv.design.dt}, "
                f"d_max = {rv.design.dmax}"
            )
            job.panels.append((title, rv))
        job.report["comparison"].append(row)


def _simulation(spec: Spec, sj: dict[str, Any]) -> dict[str, Any]:
    cl, v = sj["closed_loop"], spec.required_bounds.vmax
    return {
        "method": "simulation (RK4 of the closed loop; not a proof)",
        "max_abs_v": cl["max_abs_v"],
        "landed": cl["landed"],
        "all_landed": cl["all_landed"],
        "v_max": str(v),
        "all_within_vmax": all(x <= float(v) for x in cl["max_abs_v"].values()),
    }


def _exogenous_notes(spec: Spec) -> list[str]:
    """An exogenous agent faster than lambda_high v_max leaves the tube of its neighbours'
    disturbances (disturbance:bounds, beta:dfn): Proposition 3.18 does not cover the run."""
    lam_h, v = spec.required_design.lambda_high, spec.required_bounds.vmax
    out = []
    for a, vel in spec.required_scenario.exogenous.items():
        speed2 = sum(x * x for x in vel)
        if speed2 > (lam_h * v) ** 2:
            out.append(
                f"exogenous agent {a} moves at |v| = {math.sqrt(speed2):.4g} > lambda_high v_max "
                f"= {float(lam_h * v):.4g}: its motion is not a run of its abstraction, so the "
                "disturbance tube (disturbance:bounds) of its neighbours may be left and "
                "Proposition 3.18 does not cover this run"
            )
    return out


def _load_kernels_before_fork() -> None:
    """Load the compiled kernels (:mod:`symabs.rigorous.compiled.rk4`) before the comparison's child
    is forked: the child inherits them, instead of loading them itself (numba's start-up,
    about as long as the load), and both processes use them: verification's workspace
    samples and every scenario's closed loops."""
    import numpy as np

    from ..rigorous.compiled import rk4 as compiled_rk4
    from ..rigorous.compiled.cache_index import name_cached
    from ..rigorous.lattice import lattice_error

    compiled_rk4.warm_up()  # nothing when numba is unavailable or turned off
    if compiled_rk4.loaded() and name_cached("kernels.lattice_error"):
        # and the kernel of the lattice error of 4,096 values and more, which Post_i calls
        # in the scenarios of Section 6: loaded once here, not in both processes (0.06-0.07 s
        # each on the 2-core machine, issue 27 item 3); the same values.  Only when cached:
        # it is not among `symabs warmup`'s kernels, and a spec that never calls it would
        # compile it for nothing
        idx = np.zeros((1024, 2, 2), dtype=np.int64)
        lattice_error(np.zeros(idx.shape), (0, 0), (1, 1), idx)


def run_job(
    spec: Spec,
    *,
    compare: bool = True,
    force: bool = False,
    progress: Callable[[str], None] | None = None,
    store: Any = None,
    parallel: bool = True,
    prepare: Callable[[], Any] | None = None,
    derived: Design | None = None,
    verified: Callable[[Certificate], Any] | None = None,
    panel: PanelReady | None = None,
    compared: list[tuple[int, Design | SymabsError]] | None = None,
) -> JobReport:
    """Verify, build, reach and simulate a spec (the main job of ``symabs run``).

    Stops after ``verify`` when an obligation is refuted (unless ``force``).  The exit code
    is REFUTED when verification refutes or the simulated closed loop violates v_max or
    misses a cell, UNKNOWN when an obligation stays unknown, OK otherwise.  With ``store``
    (a :class:`symabs.engine.store.Store` built from this spec) the agents it holds read Post_i
    from it (reachability and closed loop of the spec's design).  With ``parallel`` (and a
    second core) the comparison designs run in a forked child process meanwhile; the report
    is the same either way.  ``prepare`` is called once that child runs (the CLI imports its
    plotting library then, while the child works).  ``derived`` is the design of ``spec``
    when the caller has it (verify does not derive it again); ``verified`` is called with the
    certificate as soon as verification lets the job go on (the CLI's figure process draws
    control.png from it while the scenarios run); ``panel`` is called with ``(index, count,
    title, result)`` as each panel of the figure is known, the spec's own first (the CLI's
    figure process draws each while the next is computed; ``JobReport.panels`` holds them
    all in order at the end); ``compared`` is :func:`comparison_designs` of ``spec`` when
    the caller has it.
    """
    t0 = time.perf_counter()
    say = progress or (lambda s: None)
    spec.require("system", "bounds", "design", "dynamics")
    if spec.scenario is None:
        spec = default_scenario(spec)
    if compare:
        _load_kernels_before_fork()
    pending = _Comparison(spec, parallel, compared) if compare else None
    try:
        if prepare is not None:
            prepare()
        return _job(spec, force, say, store, pending, t0, derived, verified, panel)
    finally:  # every way out ends the child (a running one would keep the process alive)
        if pending is not None:
            pending.cancel()


def _abstractions_report(
    abstractions: dict[str, AgentAbstraction], shared: list[list[str]]
) -> dict[str, dict[str, Any]]:
    """The report's ``abstractions``: per agent, its TS_i's order, size, r, eps and steps."""
    return {
        i: {
            "order": list(ab.order),
            "configurations": ab.n_configurations(),
            "r": str(ab.r_lower),
            "eps_max": ab.eps,
            "rk4_steps": ab.steps,
            "translation_invariant": ab.translation_invariant,
            "shares_pattern_table_with": next((g for g in shared if i in g), None),
        }
        for i, ab in abstractions.items()
    }


def _job(
    spec: Spec,
    force: bool,
    say: Callable[[str], None],
    store: Any,
    pending: _Comparison | None,
    t0: float,
    derived: Design | None = None,
    verified: Callable[[Certificate], Any] | None = None,
    panel: PanelReady | None = None,
) -> JobReport:
    say("verifying the design (symabs verify): constants, hypotheses, control bounds")
    cert = verify(spec, derived=derived)  # derived is used only when derived.spec is spec
    job = JobReport({"verify": cert.to_json()}, cert)
    job.report.update({"ok": False, "verify_ok": cert.ok, "simulation_ok": None})
    if cert.exit_code is ExitCode.REFUTED and not force:
        job.exit_code = ExitCode.REFUTED
        return job
    if verified is not None:
        verified(cert)
    D = cert.design
    say(f"building the per-agent abstractions on a {D.required_grid().counts} grid")
    abstractions, groups = _abstractions(D)
    if store is not None:
        store.check_spec(spec)
        abstractions.update(store.abstractions())
        say(f"TS_i of agents {sorted(store.tables)} read from the store {store.path}")
        groups = [[i for i in g if i not in store.tables] for g in groups]  # computed here
    shared = [g for g in groups if len(g) > 1]
    if shared:
        say(f"agents sharing one pattern table: {shared}")
    say("reachability and closed loop (the [scenario], Section 6)")
    main = run_scenario(D, abstractions, progress=say)
    job.panels.append((f"m = {D.parameters.m} (spec)", main))
    count = 1 + (len(pending.index) if pending is not None else 0)
    ready = (lambda k, t, r: panel(k, count, t, r)) if panel is not None else (lambda *_: None)
    ready(0, *job.panels[0])
    job.report["abstractions"] = _abstractions_report(abstractions, shared)
    job.report["shared_pattern_tables"] = shared
    job.report["comparison"] = [_row(f"m = {D.parameters.m} (spec)", D, main)]
    if pending is not None:
        _comparison(pending, say, job, ready)
    sj = main.to_json()
    sim = _simulation(spec, sj)
    job.report.update(
        {
            "reachable_cells": sj["reachable_cells"],
            "simulation": sim,
            "closed_loop": sim,
            "scenario": sj,
            "seconds": round(time.perf_counter() - t0, 2),
        }
    )
    job.report["notes"] = _exogenous_notes(spec)
    job.report["simulation_ok"] = bool(sim["all_within_vmax"] and sim["all_landed"])
    if not job.report["simulation_ok"]:
        job.exit_code = ExitCode.REFUTED
    elif cert.exit_code is not ExitCode.OK:
        job.exit_code = cert.exit_code
    job.report["ok"] = job.exit_code is ExitCode.OK  # the run's verdict: verify and simulation
    return job
