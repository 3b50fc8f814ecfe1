"""Spec files (TOML): loading, exact numbers and validation.

The format is documented in ``docs/spec.md``.  Numbers are read exactly:
TOML decimals through :class:`decimal.Decimal` (``0.4`` is 2/5), ints, and
``"p/q"`` strings.  Malformed input raises :class:`~symabs.errors.SpecError`
naming the field and the value; the CLI exits 2 and writes nothing.

Examples
--------
>>> spec = load_spec("examples/paper_section6.toml")
>>> spec.design.dt, spec.design.dmax, spec.design.lambda_low
(Fraction(3, 14), Fraction(9, 14), Fraction(2, 5))
"""

from __future__ import annotations

import re
import tomllib
from dataclasses import dataclass, field
from decimal import Decimal
from fractions import Fraction
from pathlib import Path
from typing import Any

from .errors import HypothesisViolation, SpecError
from .exact import fraction_str, to_fraction
from .expressions import Expression, parse_expression

__all__ = [
    "Spec",
    "System",
    "Agent",
    "Bounds",
    "DesignParameters",
    "load_spec",
    "parse_spec",
    "ZETA_RULES",
    "Scenario",
]

ZETA_RULES = ("theorem", "corollary", "corollary-paper", "optimal")
_ID = re.compile(r"^[A-Za-z0-9_]+$")
_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


@dataclass(frozen=True)
class System:
    """``[system]``: the dimension n and the workspace box (one [lo, hi] per axis)."""

    dimension: int
    workspace: tuple[tuple[Fraction, Fraction], ...] | None


@dataclass(frozen=True)
class Agent:
    """One agent: its id, neighbour set N_i (in spec order) and dynamics f_i."""

    id: str
    neighbors: tuple[str, ...]
    dynamics: Expression | None
    order: tuple[str, ...] = ()


@dataclass(frozen=True)
class Bounds:
    """``[bounds]``: M (dynamics:bound), L1, L2 (dynamics:bound1/2), vmax (input:bound).

    M, L1 and L2 may be omitted (None): ``verify`` then derives them from the dynamics with
    the certified calculus of :mod:`symabs.calculus`."""

    M: Fraction | None
    L1: Fraction | None
    L2: Fraction | None
    vmax: Fraction

    def to_json(self) -> dict[str, str | None]:
        return {
            k: None if getattr(self, k) is None else fraction_str(getattr(self, k))
            for k in ("M", "L1", "L2", "vmax")
        }


@dataclass(frozen=True)
class DesignParameters:
    """``[design]``: degree m, lambdas (zeta:and:lambdas), cbar (time:tbar), dt, dmax, zeta."""

    m: int
    lambda_low: Fraction
    lambda_high: Fraction
    cbar: Fraction | None = None
    dt: Fraction | None = None
    dmax: Fraction | None = None
    zeta: str = "theorem"

    def to_json(self) -> dict[str, Any]:
        def f(x: Fraction | None) -> str | None:
            return None if x is None else fraction_str(x)

        return {
            "m": self.m,
            "lambda_low": f(self.lambda_low),
            "lambda_high": f(self.lambda_high),
            "cbar": f(self.cbar),
            "dt": f(self.dt),
            "dmax": f(self.dmax),
            "zeta": self.zeta,
        }


@dataclass(frozen=True)
class Scenario:
    """``[scenario]`` (optional): what ``symabs run`` simulates.

    initial : positions of the agents at t = 0
    horizon : the time horizon; the run takes floor(horizon / dt) steps
    exogenous : agents moving with a prescribed constant velocity (not abstracted)
    plan_agent : the agent whose discrete trajectory is chosen and realised in
        closed loop before the reachable cells of the agents depending on it
    plan_goal : the point the plan agent's greedy discrete trajectory heads for
        (default: the workspace centre)
    goal : the point the sample plan of every agent heads for (default: the centre)
    colors : matplotlib colours of the agents' reachable cells in the figure
    """

    initial: dict[str, tuple[Fraction, ...]]
    horizon: Fraction
    exogenous: dict[str, tuple[Fraction, ...]] = field(default_factory=dict)
    plan_agent: str | None = None
    plan_goal: tuple[Fraction, ...] | None = None
    goal: tuple[Fraction, ...] | None = None
    colors: dict[str, str] = field(default_factory=dict)


@dataclass(frozen=True)
class Spec:
    """A validated spec."""

    agents: dict[str, Agent]
    system: System | None = None
    parameters: dict[str, Fraction] = field(default_factory=dict)
    bounds: Bounds | None = None
    design: DesignParameters | None = None
    source: str = "<string>"
    scenario: Scenario | None = None

    @property
    def ids(self) -> list[str]:
        return list(self.agents)

    def neighbor_map(self) -> dict[str, tuple[str, ...]]:
        return {i: a.neighbors for i, a in self.agents.items()}

    def require(self, *parts: str) -> None:
        """Raise SpecError when a section needed by a command is missing."""
        for p in parts:
            if p == "dynamics":
                missing = [i for i, a in self.agents.items() if a.dynamics is None]
                if missing:
                    raise SpecError(
                        f"agents.{missing[0]}.dynamics", None, "this command needs the dynamics f_i"
                    )
            elif getattr(self, p) is None:
                raise SpecError(f"[{p}]", None, "this command needs this section")

    def check_hypotheses(self) -> None:
        """Raise :class:`HypothesisViolation` if the design breaks a hypothesis.

        Checked: v_max < M (below input:bound), 0 <= lambda_low <= lambda_high < 1
        (zeta:and:lambdas), cbar in (0, 1) (time:tbar), dt > 0, dmax > 0, m >= 1.
        """
        b, d = self.bounds, self.design
        if b is not None and b.M is not None and not b.vmax < b.M:
            raise HypothesisViolation(
                f"the paper requires v_max < M (below input:bound); got "
                f"vmax={fraction_str(b.vmax)},"
                f" M={fraction_str(b.M)}",
                label="input:bound",
                field="bounds.vmax",
            )
        if d is None:
            return
        if not (0 <= d.lambda_low <= d.lambda_high < 1):
            bad = "lambda_high" if not d.lambda_high < 1 else "lambda_low"
            raise HypothesisViolation(
                "Theorem 5.1 requires 0 <= lambda_low <= lambda_high < 1 (zeta:and:lambdas); got "
                f"{bad}={fraction_str(getattr(d, bad))}",
                label="zeta:and:lambdas",
                field=f"design.{bad}",
            )
        if d.cbar is not None and not (0 < d.cbar < 1):
            raise HypothesisViolation(
                f"(time:tbar) requires cbar in (0, 1); got cbar={fraction_str(d.cbar)}",
                label="time:tbar",
                field="design.cbar",
            )
        for name in ("dt", "dmax"):
            v = getattr(d, name)
            if v is not None and not v > 0:
                raise HypothesisViolation(
                    f"Theorem 5.1 requires {name} > 0 (deltat:interval, dmax:interval); got "
                    f"{name}={fraction_str(v)}",
                    label="deltat:interval" if name == "dt" else "dmax:interval",
                    field=f"design.{name}",
                )


def load_spec(path: str | Path) -> Spec:
    """Read and validate a spec file."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise SpecError("spec", str(path), f"cannot read the file ({exc.strerror})") from None
    return parse_spec(text, source=str(path))


def parse_spec(text: str, source: str = "<string>") -> Spec:
    """Validate a spec given as TOML text."""
    try:
        raw = tomllib.loads(text, parse_float=Decimal)
    except tomllib.TOMLDecodeError as exc:
        raise SpecError("spec", source, f"not valid TOML ({exc})") from None
    known = {"system", "parameters", "agents", "bounds", "design", "scenario"}
    for key in raw:
        if key not in known:
            raise SpecError(
                key,
                raw[key] if not isinstance(raw[key], dict) else key,
                f"unknown section; expected one of {sorted(known)}",
            )
    system = _system(raw.get("system"))
    dim = system.dimension if system else 1
    params = _parameters(raw.get("parameters", {}))
    agents = _agents(raw.get("agents"), dim, params, has_system=system is not None)
    bounds = _bounds(raw["bounds"]) if "bounds" in raw else None
    design = _design(raw["design"]) if "design" in raw else None
    scenario = _scenario(raw["scenario"], agents, dim, system) if "scenario" in raw else None
    return Spec(
        agents=agents,
        system=system,
        parameters=params,
        bounds=bounds,
        design=design,
        source=source,
        scenario=scenario,
    )


def _vector(v: Any, dim: int, field_name: str) -> tuple[Fraction, ...]:
    if not isinstance(v, list) or len(v) != dim:
        raise SpecError(field_name, v, f"expected a list of {dim} numbers (dimension mismatch)")
    return tuple(to_fraction(x, f"{field_name}[{k}]") for k, x in enumerate(v))


_SCENARIO_FIELDS = ("initial", "horizon", "exogenous", "plan_agent", "plan_goal", "goal", "colors")
_COLOR = re.compile(r"^(#[0-9A-Fa-f]{6}|[a-z]{3,20})$")


def _colors(raw: Any, agents: dict[str, Agent]) -> dict[str, str]:
    out = {}
    for aid, col in _table(raw, "scenario.colors").items():
        if aid not in agents:
            raise SpecError(f"scenario.colors.{aid}", col, "unknown agent id")
        if not isinstance(col, str) or not _COLOR.match(col):
            raise SpecError(
                f"scenario.colors.{aid}", col, "expected a colour name or '#rrggbb'"
            )
        out[aid] = col
    return out


def _scenario(raw: Any, agents: dict[str, Agent], dim: int, system: System | None) -> Scenario:
    raw = _table(raw, "scenario")
    for key in raw:
        if key not in _SCENARIO_FIELDS:
            raise SpecError(f"scenario.{key}", raw[key], "unknown field")
    init = _table(raw.get("initial", {}), "scenario.initial")
    initial = {}
    for aid in agents:
        if aid not in init:
            raise SpecError(f"scenario.initial.{aid}", None, "every agent needs an initial state")
        initial[aid] = _vector(init[aid], dim, f"scenario.initial.{aid}")
        if (
            system is not None
            and system.workspace is not None
            and not all(
                lo <= x <= hi for x, (lo, hi) in zip(initial[aid], system.workspace, strict=True)
            )
        ):
            raise SpecError(
                f"scenario.initial.{aid}",
                init[aid],
                "outside the workspace (system.workspace); cells are never clipped",
            )
    for aid in init:
        if aid not in agents:
            raise SpecError(f"scenario.initial.{aid}", init[aid], "unknown agent id")
    horizon = to_fraction(raw.get("horizon", 1), "scenario.horizon")
    if not horizon > 0:
        raise SpecError("scenario.horizon", raw.get("horizon"), "expected a positive number")
    exo_raw = _table(raw.get("exogenous", {}), "scenario.exogenous")
    exo = {}
    for aid, vel in exo_raw.items():
        if aid not in agents:
            raise SpecError(f"scenario.exogenous.{aid}", vel, "unknown agent id")
        exo[aid] = _vector(vel, dim, f"scenario.exogenous.{aid}")
    pa = raw.get("plan_agent")
    if pa is not None and str(pa) not in agents:
        raise SpecError("scenario.plan_agent", pa, "unknown agent id")
    goals = {
        k: (_vector(raw[k], dim, f"scenario.{k}") if k in raw else None)
        for k in ("plan_goal", "goal")
    }
    return Scenario(
        initial,
        horizon,
        exo,
        None if pa is None else str(pa),
        goals["plan_goal"],
        goals["goal"],
        _colors(raw.get("colors", {}), agents),
    )


def _table(raw: Any, field_name: str) -> dict[str, Any]:
    if not isinstance(raw, dict):
        raise SpecError(field_name, raw, "expected a table")
    return raw


def _system(raw: Any) -> System | None:
    if raw is None:
        return None
    raw = _table(raw, "system")
    for key in raw:
        if key not in ("dimension", "workspace"):
            raise SpecError(f"system.{key}", raw[key], "unknown field")
    dim = raw.get("dimension")
    if isinstance(dim, bool) or not isinstance(dim, int) or dim < 1:
        raise SpecError("system.dimension", dim, "expected an integer >= 1")
    ws = raw.get("workspace")
    if ws is None:
        return System(dim, None)
    if not isinstance(ws, list) or len(ws) != dim:
        raise SpecError(
            "system.workspace",
            ws,
            f"expected {dim} pairs [lo, hi], one per coordinate (dimension mismatch)",
        )
    box = []
    for j, pair in enumerate(ws):
        if not isinstance(pair, list) or len(pair) != 2:
            raise SpecError(f"system.workspace[{j}]", pair, "expected a pair [lo, hi]")
        lo = to_fraction(pair[0], f"system.workspace[{j}][0]")
        hi = to_fraction(pair[1], f"system.workspace[{j}][1]")
        if not lo < hi:
            raise SpecError(f"system.workspace[{j}]", pair, "expected lo < hi")
        box.append((lo, hi))
    return System(dim, tuple(box))


def _parameters(raw: Any) -> dict[str, Fraction]:
    raw = _table(raw, "parameters")
    out: dict[str, Fraction] = {}
    for name, value in raw.items():
        if not _NAME.match(name):
            raise SpecError(f"parameters.{name}", name, "a parameter name must be an identifier")
        if name.startswith("x") or name in ("pi", "e", "sat", "norm", "dot", "min", "max"):
            raise SpecError(
                f"parameters.{name}",
                name,
                "clashes with a reserved name (x<id>, pi, e or a function)",
            )
        out[name] = to_fraction(value, f"parameters.{name}")
    return out


def _agents(raw: Any, dim: int, params: dict[str, Fraction], has_system: bool) -> dict[str, Agent]:
    if raw is None:
        raise SpecError("agents", None, "the [agents] table is required")
    raw = _table(raw, "agents")
    if not raw:
        raise SpecError("agents", raw, "at least one agent is required")
    ids = list(raw)
    for aid in ids:
        if not _ID.match(aid):
            raise SpecError(f"agents.{aid}", aid, "an agent id must be letters, digits or _")
    idset = set(ids)
    out: dict[str, Agent] = {}
    for aid in ids:
        entry = raw[aid]
        if not isinstance(entry, dict):
            raise SpecError(
                f"agents.{aid}", entry, 'expected { neighbors = [...], dynamics = "..." }'
            )
        for key in entry:
            if key not in ("neighbors", "dynamics", "order"):
                raise SpecError(f"agents.{aid}.{key}", entry[key], "unknown field")
        nb = entry.get("neighbors", [])
        if not isinstance(nb, list):
            raise SpecError(f"agents.{aid}.neighbors", nb, "expected a list of agent ids")
        nbs: list[str] = []
        for x in nb:
            if isinstance(x, bool) or not isinstance(x, int | str):
                raise SpecError(
                    f"agents.{aid}.neighbors", x, "expected agent ids (ints or strings)"
                )
            s = str(x)
            if s == aid:
                raise SpecError(
                    f"agents.{aid}.neighbors",
                    x,
                    "self-loop: N_i is a subset of N minus {i} (Section 2)",
                )
            if s not in idset:
                raise SpecError(f"agents.{aid}.neighbors", x, "unknown neighbour id")
            if s in nbs:
                raise SpecError(f"agents.{aid}.neighbors", x, "duplicate neighbour id")
            nbs.append(s)
        order = entry.get("order", [])
        if not isinstance(order, list) or any(str(o) not in idset for o in order):
            raise SpecError(f"agents.{aid}.order", order, "expected a list of known agent ids")
        dyn = entry.get("dynamics")
        expr = None
        if dyn is not None:
            if not isinstance(dyn, str):
                raise SpecError(f"agents.{aid}.dynamics", dyn, "expected an expression string")
            from .errors import ExpressionError

            try:
                expr = parse_expression(dyn, dim, params, {aid, *nbs}, all_agents=idset)
            except ExpressionError as exc:
                raise SpecError(f"agents.{aid}.dynamics", dyn, str(exc)) from None
        out[aid] = Agent(aid, tuple(nbs), expr, tuple(str(o) for o in order))
    return out


def _positive(raw: dict[str, Any], key: str, section: str) -> Fraction:
    if key not in raw:
        raise SpecError(f"{section}.{key}", None, "missing")
    v = to_fraction(raw[key], f"{section}.{key}")
    if not v > 0:
        raise SpecError(f"{section}.{key}", raw[key], "expected a positive number")
    return v


def _bounds(raw: Any) -> Bounds:
    raw = _table(raw, "bounds")
    for key in raw:
        if key not in ("M", "L1", "L2", "vmax"):
            raise SpecError(f"bounds.{key}", raw[key], "unknown field")
    opt = {k: (_positive(raw, k, "bounds") if k in raw else None) for k in ("M", "L1", "L2")}
    return Bounds(**opt, vmax=_positive(raw, "vmax", "bounds"))


def _design(raw: Any) -> DesignParameters:
    raw = _table(raw, "design")
    allowed = ("m", "lambda_low", "lambda_high", "cbar", "dt", "dmax", "zeta")
    for key in raw:
        if key not in allowed:
            raise SpecError(f"design.{key}", raw[key], "unknown field")
    m = raw.get("m")
    if isinstance(m, bool) or not isinstance(m, int) or m < 1:
        raise SpecError("design.m", m, "the degree of decentralization m must be an integer >= 1")
    for key in ("lambda_low", "lambda_high"):
        if key not in raw:
            raise SpecError(f"design.{key}", None, "missing (zeta:and:lambdas)")
    opt = {
        k: (to_fraction(raw[k], f"design.{k}") if k in raw else None)
        for k in ("cbar", "dt", "dmax")
    }
    zeta = raw.get("zeta", "theorem")
    if zeta not in ZETA_RULES:
        raise SpecError("design.zeta", zeta, f"expected one of {list(ZETA_RULES)}")
    return DesignParameters(
        m=m,
        lambda_low=to_fraction(raw["lambda_low"], "design.lambda_low"),
        lambda_high=to_fraction(raw["lambda_high"], "design.lambda_high"),
        cbar=opt["cbar"],
        dt=opt["dt"],
        dmax=opt["dmax"],
        zeta=zeta,
    )
