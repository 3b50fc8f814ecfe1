"""The degree-m trade-off of the paper, measured: ``symabs study SPEC --m 1..4``.

For each degree of decentralization m, :func:`study` derives the design with tool-chosen dt
and d_max (:func:`symabs.theory.design.design`): which theorem applies (5.1 or 5.5), the certified
sup of dt and d_max, the chosen dt and d_max, each agent's planning radius r_i, the grid, and
per agent the size of its transition system: configurations (cells^|m-neighbour set|), offset
patterns for translation-invariant agents, and, when the table fits the budget
(:data:`PATTERN_BUDGET` offset patterns, times ``budget``), the time and memory of building
it (the pattern table with its proven margins and exact counts): ``table_MiB``, the bytes the
table holds, and ``peak_MiB``, the process's peak resident memory after the build.

Agents whose reference IVPs are the same up to renaming (same members' dynamics in the same
order, same frozen agents, same radius) share one pattern table
(:func:`symabs.engine.transys.shared_groups`); the report lists the groups.

Examples
--------
>>> from symabs.spec.parse import load_spec
>>> rows = study(load_spec("examples/paper_section6.toml"), [2], build=False).rows
>>> rows[0]["theorem"], rows[0]["dt"], rows[0]["agents"]["4"]["patterns"]  # 81^4 on 41 x 41
('5.5', '3/13', 43046721)
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import resource
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from decimal import ROUND_FLOOR, Decimal
from fractions import Fraction
from typing import Any

from ..certify.obligations import enclosure_str
from ..core.display import flatten, html_summary, one_line, to_dataframe
from ..core.errors import ResourceRefusal, SymabsError
from ..core.exact import Surd, fraction_str
from ..core.scheduling import Runner
from ..engine.pattern_table import TIME_LIMIT_S
from ..engine.transys import AgentAbstraction, shared_groups
from ..spec.model import Spec
from ..theory.design import design

__all__ = ["Study", "study", "study_task", "sweep_points", "PATTERN_BUDGET"]

PATTERN_BUDGET = 200_000


@dataclass
class Study:
    """One row per degree m (see the module doc)."""

    rows: list[dict[str, Any]] = field(default_factory=list)

    def __repr__(self) -> str:
        ms = ", ".join(str(r["m"]) for r in self.rows[:10]) + (
            " ..." if len(self.rows) > 10 else ""
        )
        bad = sum("error" in r for r in self.rows)
        parts = [f"{len(self.rows)} rows", f"m = {ms}"]
        if bad:
            parts.append(f"{bad} without a design")
        return one_line("Study", parts)

    def _repr_html_(self) -> str:
        rows = [
            (
                f"m = {r['m']}",
                r.get("error") or f"theorem {r['theorem']}, dt {r['dt']}, d_max {r['dmax']}",
            )
            for r in self.rows
        ]
        return html_summary("Study (symabs study)", rows)

    def to_pandas(self) -> Any:
        """One row per study row, nested keys flattened (``agents.1.build_s``)."""
        return to_dataframe([flatten(r) for r in self.rows], "Study")

    def to_json(self) -> dict[str, Any]:
        return {"rows": self.rows}

    def table_rows(self) -> list[list[str]]:
        """Rows for a plain table (:data:`HEADER`): m, theorem, the certified sups and the
        chosen dt and d_max, grid, r_i, patterns, build s and MiB held per built table."""
        out = []
        for r in self.rows:
            label = str(r["m"]) + "".join(f" {k}={v}" for k, v in r.get("swept", {}).items())
            if "error" in r:  # the reason is printed in full under the table
                out.append([label, "-", "-", "-", "-", "-", "-", "-", "no design", "", ""])
                continue
            ag = r["agents"]
            same = r.get("same_neighbour_sets_as")
            out.append(
                [
                    label + ("" if same is None else f" (sets of m={same})"),
                    r["theorem"],
                    _short(r["dt_sup"]),
                    r["dt"],
                    _short(r["dmax_sup"]),
                    r["dmax"] + ("" if r.get("dmax_admissible", True) else " (beyond sup)"),
                    "x".join(map(str, r["grid"])) if r["grid"] else "refused",
                    ", ".join(f"{i}: {a['r'][0]}" for i, a in ag.items()),
                    ", ".join(
                        f"{i}: {a['patterns'] or a['configurations']:,}" for i, a in ag.items()
                    ),
                    ", ".join(
                        f"{i}: {a['build_s']}"
                        for i, a in ag.items()
                        if a.get("build_s") is not None
                    ),
                    ", ".join(
                        f"{i}: {a['table_MiB']}"
                        for i, a in ag.items()
                        if a.get("table_MiB") is not None
                    ),
                ]
            )
        return out


HEADER = [
    "m",
    "theorem",
    "dt_sup",
    "dt",
    "d_max sup",
    "d_max",
    "grid",
    "r_i",
    "patterns (or configurations)",
    "build s",
    "MiB",
]


def _short(enclosure: list[str] | None) -> str:
    """The lower end of a decimal enclosure ``[lo, hi]`` rounded down to 6 significant
    digits (still a lower bound of the sup; the JSON has both ends in full)."""
    if not enclosure:
        return "-"
    lo = Decimal(enclosure[0])
    if not lo.is_finite() or lo == 0:
        return str(lo)
    q = Decimal(1).scaleb(lo.adjusted() - 5)
    return str(lo.quantize(q, rounding=ROUND_FLOOR))


def _agent_row(ab: AgentAbstraction, build: bool, budget: float = 1.0) -> dict[str, Any]:
    A = ab.n_members
    P = math.prod([2 * c - 1 for c in ab.grid.counts]) ** (A - 1) if ab.use_patterns else None
    row: dict[str, Any] = {
        "members": list(ab.order),
        "configurations": ab.n_configurations(),
        "patterns": P,
        "r": ab.design.agents[ab.agent].radius_json(),
        "translation_invariant": ab.use_patterns,
        "build_s": None,
        "table_MiB": None,  # the bytes the built table holds
        "peak_MiB": None,  # the process's peak resident memory after the build
        "transitions": None,
    }
    if not build:
        return row
    cap = PATTERN_BUDGET * budget
    if P is None or P > cap:
        row["over_study_budget"] = P is not None
        row["refused"] = (
            "no pattern table (not translation invariant)"
            if P is None
            else f"{P:,} patterns > {cap:,.0f} (the study's budget; --budget F multiplies it)"
        )
        return row
    t0 = time.perf_counter()
    try:
        tab = ab.table(time_limit_s=TIME_LIMIT_S * budget)
    except ResourceRefusal as exc:
        row["refused"] = str(exc)
        return row
    row.update(
        build_s=round(time.perf_counter() - t0, 3),
        table_MiB=round(tab.bytes_per_configuration * tab.n_configurations / 2**20, 2),
        peak_MiB=round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1),
        transitions=tab.transitions,
        eps_max=tab.to_json()["eps_max"],
    )
    return row


def _same_sets_as(spec: Spec, m: int) -> int | None:
    """The least k < m whose k-neighbour sets and Definition 3.4 cases are those of m for
    every agent (then m changes nothing of the abstractions' structure), or None; for specs
    with an explicit agents table (a [network] spec's graph is not walked here)."""
    if spec.network is not None or m <= 1:
        return None
    from ..model.neighbors import layers, network, reference_case

    g = network(spec)

    def sets(k: int) -> list:  # the non-empty ordered layers and the case, per agent
        return [
            (tuple(x for x in layers(g, i, k) if x), reference_case(g, i, k)) for i in spec.agents
        ]

    top, k = sets(m), m
    while k > 1 and sets(k - 1) == top:
        k -= 1
    return k if k < m else None


def _point_row(
    spec: Spec, point: dict[str, Any], build: bool, budget: float = 1.0
) -> dict[str, Any]:
    """The row of one design point (m, and optionally lambda_low, lambda_high, d_max)."""
    m = int(point["m"])
    changes: dict[str, Any] = {"m": m, "dt": None, "dmax": point.get("dmax")}
    for k in ("lambda_low", "lambda_high"):
        if point.get(k) is not None:
            changes[k] = point[k]
    var = dataclasses.replace(spec, design=dataclasses.replace(spec.required_design, **changes))
    swept = {k: fraction_str(v) for k, v in point.items() if k != "m" and v is not None}
    head: dict[str, Any] = {"m": m, "swept": swept} if swept else {"m": m}
    try:
        var.check_hypotheses()
        D = design(var)
    except SymabsError as exc:
        return {**head, "error": str(exc)}
    tb = D.bounds
    abs_ = {i: AgentAbstraction(D, i) for i in D.spec.agents} if D.grid else {}
    groups = shared_groups(abs_) if abs_ else []
    done: dict[str, dict[str, Any]] = {}
    for g in groups:  # agents that share a pattern table are built once
        first = _agent_row(abs_[g[0]], build, budget)
        for i in g:
            done[i] = {**first, "members": list(abs_[i].order), "shares_with": g}
    return {
        **head,
        "theorem": D.theorem,
        "dt_sup": None if tb.dt_cap is None else enclosure_str(tb.dt_cap),
        "t_bar": tb.tbar.to_json() if tb.tbar else None,
        "dt": fraction_str(D.dt),
        "dmax_sup": enclosure_str(tb.dmax_sup(D.dt)),
        "dmax": fraction_str(D.dmax),
        "dmax_admissible": bool(Surd.of(D.dmax, tb.K.n) < tb.dmax_sup(D.dt)),  # exact
        "grid": list(D.grid.counts) if D.grid else None,
        "grid_note": D.grid_note or None,
        "same_neighbour_sets_as": _same_sets_as(var, m),
        "shared_pattern_tables": [g for g in groups if len(g) > 1],
        "agents": {i: done[i] for i in D.spec.agents if i in done},
    }


def study_task(job: dict[str, Any]) -> dict[str, Any]:
    """One design point of a sweep, on any worker: the spec travels as text."""
    from ..spec.parse import parse_spec

    spec = parse_spec(job["spec_text"], source="<study>", network_arrays=job["arrays"])
    return _point_row(spec, job["point"], job["build"], job.get("budget", 1.0))


def _or_none(values: Sequence[Fraction] | None) -> Sequence[Fraction | None]:
    """The swept values, or [None] (the spec's value, or a tool-chosen d_max)."""
    return list(values) if values else [None]


def sweep_points(
    ms: Sequence[int],
    lambda_low: Sequence[Fraction] | None = None,
    lambda_high: Sequence[Fraction] | None = None,
    dmax: Sequence[Fraction] | None = None,
) -> list[dict[str, Any]]:
    """The cartesian product of the swept values (None: the spec's, or tool-chosen d_max)."""
    return [
        {"m": int(m), "lambda_low": a, "lambda_high": b, "dmax": d}
        for m, a, b, d in itertools.product(
            ms, _or_none(lambda_low), _or_none(lambda_high), _or_none(dmax)
        )
    ]


def study(
    spec: Spec,
    ms: Sequence[int],
    *,
    build: bool = True,
    progress: Callable[[str], None] | None = None,
    lambda_low: Sequence[Fraction] | None = None,
    lambda_high: Sequence[Fraction] | None = None,
    dmax: Sequence[Fraction] | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    budget: float = 1.0,
) -> Study:
    """The design and abstraction sizes for each design point of the sweep: every m in
    ``ms`` (dt tool-chosen; d_max tool-chosen unless swept), times the swept lambdas.

    With ``workers`` (Dask's process pool) or ``scheduler`` (a ``distributed`` cluster)
    each point is a task (:mod:`symabs.core.scheduling`); the rows are the same, in the same
    order, except the measured times and memory.  ``budget`` multiplies the study's
    pattern budget (:data:`PATTERN_BUDGET` per table) and the engine's time limit."""
    say = progress or (lambda s: None)
    points = sweep_points(ms, lambda_low, lambda_high, dmax)
    arrays = None if spec.network is None else (spec.network.indptr, spec.network.indices)
    if workers is None and scheduler is None:
        rows = []
        for p in points:
            rows.append(_point_row(spec, p, build, budget))
            r = rows[-1]
            say(
                f"m = {r['m']}: "
                + (
                    r["error"]
                    if "error" in r
                    else f"Theorem {r['theorem']}, dt = {r['dt']}, d_max = {r['dmax']}"
                )
            )
        return Study(rows)
    runner = Runner(workers, scheduler)
    try:
        jobs = [
            {"spec_text": spec.text, "arrays": arrays, "point": p, "build": build, "budget": budget}
            for p in points
        ]
        rows = runner.run(study_task, jobs, lambda f: say(f"{f:.0%} of {len(jobs)} points"))
    finally:
        runner.close()
    return Study(rows)
