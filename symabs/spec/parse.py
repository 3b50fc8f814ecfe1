"""Spec files (TOML): loading, exact numbers and validation.

The format is documented in ``docs/spec.md``; the dataclasses are in
:mod:`symabs.spec.model`.  Numbers are read exactly: TOML decimals through
:class:`decimal.Decimal` (``0.4`` is 2/5), ints, and ``"p/q"`` strings.  Malformed input raises
:class:`~symabs.core.errors.SpecError` naming the field and the value; the CLI exits 2 and
writes nothing.

Examples
--------
>>> spec = load_spec("examples/paper_section6.toml")
>>> spec.design.dt, spec.design.dmax, spec.design.lambda_low
(Fraction(3, 14), Fraction(9, 14), Fraction(2, 5))
"""

from __future__ import annotations

import re
import stat
import tomllib
from decimal import Decimal
from fractions import Fraction
from pathlib import Path
from typing import Any

from ..core.errors import SpecError
from ..core.exact import exact_box, to_fraction
from .expressions import CONSTANTS, FUNCTIONS, parse_expression
from .model import (
    MAX_DIMENSION,
    MAX_SPEC_BYTES,
    ZETA_RULES,
    Agent,
    Bounds,
    DesignParameters,
    Scenario,
    Spec,
    System,
)

__all__ = ["load_spec", "parse_spec"]

_ID = re.compile(r"^[A-Za-z0-9_]+$")
_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


def load_spec(path: str | Path) -> Spec:
    """Read and validate a spec file: a regular file of at most 1 MiB of UTF-8 text."""
    p = Path(path)
    try:
        st = p.stat()
    except (OSError, ValueError) as exc:
        raise SpecError("spec", str(path), f"cannot read the file ({_reason(exc)})") from None
    if not stat.S_ISREG(st.st_mode):
        what = "a directory" if stat.S_ISDIR(st.st_mode) else "not a regular file"
        raise SpecError("spec", str(path), f"{what}; expected a TOML file")
    if st.st_size > MAX_SPEC_BYTES:
        raise SpecError(
            "spec",
            str(path),
            f"the file has {st.st_size:,} bytes, above the limit of {MAX_SPEC_BYTES:,} (1 MiB)",
        )
    try:
        with p.open("rb") as fh:
            data = fh.read(MAX_SPEC_BYTES + 1)
    except OSError as exc:
        raise SpecError("spec", str(path), f"cannot read the file ({_reason(exc)})") from None
    if len(data) > MAX_SPEC_BYTES:
        raise SpecError("spec", str(path), f"more than {MAX_SPEC_BYTES:,} bytes (1 MiB)")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data[: exc.start].count(b"\n") + 1
        raise SpecError(
            "spec",
            str(path),
            f"not UTF-8 text: byte 0x{data[exc.start]:02x} at offset "
            f"{exc.start} (line {line}); TOML files are UTF-8",
        ) from None
    return parse_spec(text, source=str(path), base=p.resolve().parent)


def _reason(exc: BaseException) -> str:
    return getattr(exc, "strerror", None) or type(exc).__name__


def parse_spec(
    text: str, source: str = "<string>", *, base: Path | None = None, network_arrays: Any = None
) -> Spec:
    """Validate a spec given as TOML text (at most 1 MiB).

    ``base`` is the directory relative file names (``network.neighbors``) are read from;
    ``network_arrays`` = (indptr, indices) replaces that file (remote builds)."""
    if len(text) > MAX_SPEC_BYTES:
        raise SpecError("spec", source, f"more than {MAX_SPEC_BYTES:,} characters (1 MiB)")
    if text.startswith("\ufeff"):  # tomllib's word for it is "Invalid statement"
        why = "starts with a byte-order mark (U+FEFF): save it as UTF-8 without a BOM"
        raise SpecError("spec", source, why)
    try:
        raw = tomllib.loads(text, parse_float=Decimal)
    except tomllib.TOMLDecodeError as exc:
        raise SpecError("spec", source, f"not valid TOML ({exc})") from None
    except RecursionError:
        raise SpecError("spec", source, "not valid TOML (nested too deeply)") from None
    except ValueError as exc:  # e.g. an integer literal of more than 4300 digits
        raise SpecError("spec", source, f"not valid TOML ({str(exc).split(';')[0]})") from None
    known = {"system", "parameters", "agents", "network", "bounds", "design", "scenario", "tasks"}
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
    net = None
    if "network" in raw:
        from .network import LazyAgents, parse_network

        if "agents" in raw:
            raise SpecError("network", "[agents]", "give either [agents] or [network], not both")
        net = parse_network(raw["network"], dim, params, base, network_arrays)
        agents: Any = LazyAgents(net, Agent)
    else:
        agents = _agents(raw.get("agents"), dim, params, has_system=system is not None)
    bounds = _bounds(raw["bounds"]) if "bounds" in raw else None
    design = _design(raw["design"], len(agents)) if "design" in raw else None
    scenario = _scenario(raw["scenario"], agents, dim, system) if "scenario" in raw else None
    tasks = None
    if "tasks" in raw:
        from .tasks import parse_tasks

        ws = system.workspace if system is not None else None
        tasks = parse_tasks(raw["tasks"], list(agents), dim, ws)
    return Spec(
        agents=agents,
        system=system,
        parameters=params,
        bounds=bounds,
        design=design,
        source=source,
        scenario=scenario,
        tasks=tasks,
        network=net,
        text=text,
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
            raise SpecError(f"scenario.colors.{aid}", col, "expected a colour name or '#rrggbb'")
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
    if agents and set(exo) >= set(agents):
        raise SpecError(
            "scenario.exogenous",
            sorted(exo),
            "every agent is exogenous, so there is nothing "
            "to abstract or plan; leave at least one agent out of scenario.exogenous",
        )
    pa = raw.get("plan_agent")
    if pa is not None and str(pa) not in agents:
        raise SpecError("scenario.plan_agent", pa, "unknown agent id")
    if pa is not None and str(pa) in exo:
        raise SpecError(
            "scenario.plan_agent",
            pa,
            "the plan agent is exogenous (it moves with a "
            "prescribed velocity), so it has no discrete trajectory to choose",
        )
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
    if isinstance(dim, bool) or not isinstance(dim, int) or not 1 <= dim <= MAX_DIMENSION:
        raise SpecError(
            "system.dimension",
            dim,
            f"expected an integer in [1, {MAX_DIMENSION}] (the "
            "engine's work grows steeply with n: 2^n cell corners, (2 r/h)^(n-1) columns per "
            "ball)",
        )
    ws = raw.get("workspace")
    if ws is None:
        return System(dim, None)
    if not isinstance(ws, list) or len(ws) != dim:
        raise SpecError(
            "system.workspace",
            ws,
            f"expected {dim} pairs [lo, hi], one per coordinate (dimension mismatch)",
        )
    return System(dim, exact_box(ws, "system.workspace"))


def _parameters(raw: Any) -> dict[str, Fraction]:
    raw = _table(raw, "parameters")
    out: dict[str, Fraction] = {}
    for name, value in raw.items():
        if not _NAME.match(name):
            raise SpecError(f"parameters.{name}", name, "a parameter name must be an identifier")
        if name.startswith("x") or name in CONSTANTS or name in FUNCTIONS:
            raise SpecError(
                f"parameters.{name}",
                name,
                "clashes with a reserved name (x<id>, pi, e or a function name of the "
                f"expression language: {', '.join(sorted(FUNCTIONS))})",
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
            from ..core.errors import ExpressionError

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


def _design(raw: Any, n_agents: int) -> DesignParameters:
    """``[design]``; ``m`` above the number of agents N is read as N (module note)."""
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
    for k, label in (("dt", "deltat:interval"), ("dmax", "dmax:interval")):
        if opt[k] is not None and not opt[k] > 0:
            raise SpecError(
                f"design.{k}",
                raw[k],
                f"expected a positive number ({label} needs {k} > 0; "
                "omit it to let the tool choose)",
            )
    zeta = raw.get("zeta", "theorem")
    if zeta not in ZETA_RULES:
        raise SpecError("design.zeta", zeta, f"expected one of {list(ZETA_RULES)}")
    return DesignParameters(
        m=min(m, max(n_agents, 1)),  # N_i^k is empty for k >= N: m > N is m = N
        lambda_low=to_fraction(raw["lambda_low"], "design.lambda_low"),
        lambda_high=to_fraction(raw["lambda_high"], "design.lambda_high"),
        cbar=opt["cbar"],
        dt=opt["dt"],
        dmax=opt["dmax"],
        zeta=zeta,
    )
