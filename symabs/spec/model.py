"""The spec's dataclasses (System, Agent, Bounds, DesignParameters, Scenario, Spec) and their
validation (:func:`from_raw`: a table of the TOML's shape to a :class:`Spec`).

The validation lives beside the dataclasses so that :meth:`Spec.from_dict` needs no import of
:mod:`symabs.spec.parse` (which reads files and TOML text and imports this module); modules of
one package import without cycles (``tests/test_architecture.py``).  The format is documented in
``docs/spec.md``; :data:`FIELDS` is the table of the fields each section accepts.  Numbers are read exactly:
TOML decimals through :class:`decimal.Decimal` (``0.4`` is 2/5), ints, and
``"p/q"`` strings.  Malformed input raises :class:`~symabs.core.errors.SpecError`
naming the field and the value; the CLI exits 2 and writes nothing.

Limits (docs/spec.md "Limits and budgets"): a spec is a regular file of at most 1 MiB of UTF-8
text; numbers obey :func:`symabs.core.exact.to_fraction` (x = 0 or 1e-300 <= |x| <= 1e300, at most
1000 significant digits); ``system.dimension <= 4``; parameter names are not names of the
expression language (``x...``, ``pi``, ``e``, any of :data:`symabs.spec.expressions.FUNCTIONS`);
``design.dt`` and ``design.dmax`` are positive when given.  ``design.m`` above the number of
agents N is read as N: a shortest path visits each agent at most once, so N_i^k is empty for
k >= N and every m >= N gives the same layers, the same Definition 3.4 case and Theorem 5.5.

Examples
--------
>>> from symabs.spec.parse import load_spec
>>> spec = load_spec("examples/paper_section6.toml")
>>> spec.design.dt, spec.design.dmax, spec.design.lambda_low
(Fraction(3, 14), Fraction(9, 14), Fraction(2, 5))
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field, replace
from fractions import Fraction
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..core.display import agent_list, html_summary, one_line
from ..core.errors import ExpressionError, ResourceRefusal, SpecError
from ..core.exact import exact_box, fraction_str, to_fraction
from .expressions import CONSTANTS, FUNCTIONS, Expression, parse_expression
from .hypotheses import HYPOTHESES, SECTION_CONTENTS
from .plain import plain_copy

if TYPE_CHECKING:  # the optional sections, parsed by their own modules
    from .network import Network
    from .tasks import Tasks

__all__ = [
    "CONSTANT_LABELS",
    "Spec",
    "System",
    "Agent",
    "Bounds",
    "DesignParameters",
    "ZETA_RULES",
    "SECTIONS",
    "FIELDS",
    "Scenario",
    "budget_refusal",
    "approx",
    "MAX_SPEC_BYTES",
    "MAX_DIMENSION",
    "from_raw",
]

#: Input limits of a spec (docs/spec.md "Limits and budgets").
MAX_SPEC_BYTES = 2**20  #: a spec file or text is at most 1 MiB
MAX_DIMENSION = 4  #: system.dimension (the engine's work grows steeply with n; see docs)
_ID = re.compile(r"^[A-Za-z0-9_]+$")
_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")

ZETA_RULES = ("theorem", "corollary", "corollary-paper", "optimal")
#: The sections of a spec, and the fields the validation accepts in each (``agents.ID``: one
#: agent's entry; ``parameters`` takes any identifier; ``[network]`` and ``[tasks]``:
#: :data:`symabs.spec.network.NETWORK_FIELDS`, :data:`symabs.spec.tasks.TASK_KEYS` and
#: :data:`symabs.spec.tasks.AGENT_TASK_KEYS`).  docs/spec.md lists every one with its default
#: (tests/test_docs_spec_complete.py).
SECTIONS = ("system", "parameters", "agents", "network", "bounds", "design", "scenario", "tasks")
FIELDS: dict[str, tuple[str, ...]] = {
    "system": ("dimension", "workspace"),
    "agents.ID": ("neighbors", "dynamics", "order"),
    "bounds": ("M", "L1", "L2", "vmax"),
    "design": ("m", "lambda_low", "lambda_high", "cbar", "dt", "dmax", "zeta"),
    "scenario": ("initial", "horizon", "exogenous", "plan_agent", "plan_goal", "goal", "colors"),
}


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

    def __repr__(self) -> str:
        f = "no dynamics" if self.dynamics is None else f"f = {self.dynamics.text}"
        return one_line("Agent", [repr(self.id), f"N_i = {agent_list(self.neighbors)}", f])


#: The paper's label of each constant of ``[bounds]`` (the one home of the mapping).
CONSTANT_LABELS = {"M": "dynamics:bound", "L1": "dynamics:bound1", "L2": "dynamics:bound2"}


@dataclass(frozen=True)
class Bounds:
    """``[bounds]``: M (dynamics:bound), L1, L2 (dynamics:bound1/2), vmax (input:bound).

    M, L1 and L2 may be omitted (None): ``verify`` then derives them from the dynamics with
    the certified calculus of :mod:`symabs.rigorous.calculus`."""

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

    Attributes
    ----------
    initial : dict
        Positions of the agents at t = 0.
    horizon : Fraction
        The time horizon; the run takes floor(horizon / dt) steps.
    exogenous : dict
        Agents moving with a prescribed constant velocity (not abstracted); not every
        agent, and not the plan agent.
    plan_agent : str or None
        The agent whose discrete trajectory is chosen and realised in closed loop before
        the reachable cells of the agents depending on it.
    plan_goal : tuple or None
        The point the plan agent's greedy discrete trajectory heads for (default: the
        workspace centre).
    goal : tuple or None
        The point the sample plan of every agent heads for (default: the centre).
    colors : dict
        Matplotlib colours of the agents' reachable cells in the figure.
    """

    initial: dict[str, tuple[Fraction, ...]]
    horizon: Fraction
    exogenous: dict[str, tuple[Fraction, ...]] = field(default_factory=dict)
    plan_agent: str | None = None
    plan_goal: tuple[Fraction, ...] | None = None
    goal: tuple[Fraction, ...] | None = None
    colors: dict[str, str] = field(default_factory=dict)

    def __repr__(self) -> str:
        parts = [f"{len(self.initial):,} agents", f"horizon {fraction_str(self.horizon)}"]
        if self.exogenous:
            parts.append(f"exogenous {agent_list(list(self.exogenous))}")
        if self.plan_agent is not None:
            parts.append(f"plan agent {self.plan_agent}")
        return one_line("Scenario", parts)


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
    tasks: Tasks | None = None  #: the optional [tasks] section (goals, obstacles)
    network: Network | None = None  #: the optional [network] section
    text: str = ""  # the TOML text the spec was read from (stores and remote builds keep it)

    def __repr__(self) -> str:
        n = self.system.dimension if self.system is not None else 1
        parts = [self.source, f"{len(self.agents):,} agents", f"n={n}"]
        if self.design is not None:
            parts.append(f"m={self.design.m}")
        parts += [f"[{k}]" for k in ("bounds", "scenario", "tasks") if getattr(self, k) is not None]
        return one_line("Spec", parts)

    def _repr_html_(self) -> str:
        rows = [
            ("source", self.source),
            ("agents", agent_list(list(self.agents))),
            ("dimension n", self.system.dimension if self.system is not None else 1),
            ("degree m", self.design.m if self.design is not None else "-"),
            ("sections", ", ".join(k for k in SECTIONS if getattr(self, k, None))),
        ]
        return html_summary("Spec", rows)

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
                need = f"the spec has no [{p}] section and this command needs it"
                raise SpecError(f"[{p}]", self.source, need + SECTION_CONTENTS.get(p, ""))

    @property
    def required_bounds(self) -> Bounds:
        """The ``[bounds]`` section (SpecError naming it when the spec has none)."""
        self.require("bounds")
        assert self.bounds is not None
        return self.bounds

    @classmethod
    def from_dict(cls, d: Any, *, source: str = "<dict>", base: str | Path | None = None) -> Spec:
        """Validate a spec given in the TOML's shape, as Python values (docs/spec.md).

        The same validation as a TOML file (:func:`from_raw`), after a plain copy: tuples are
        lists, integer keys strings (``{1: {...}}`` is agent ``"1"``), numbers exact (ints,
        Fractions, ``"p/q"`` strings; a float is read as its shortest decimal, 0.1 is 1/10), a
        sympy expression becomes text of the restricted language
        (:func:`symabs.spec.sympy_text.expression_text`, never ``sympify``).  ``base`` is the
        directory of ``network.neighbors``.  :attr:`text` is :meth:`to_toml` of the result,
        so stores and remote builds work as for a file.

        Examples
        --------
        >>> s = Spec.from_dict({"agents": {1: {"neighbors": [2], "dynamics": "x2 - x1"},
        ...                                2: {"dynamics": "0"}}, "bounds": {"vmax": 0.25}})
        >>> s.ids, s.bounds.vmax, s.agents["1"].neighbors
        (['1', '2'], Fraction(1, 4), ('2',))
        """
        raw = plain_copy(d)
        spec = from_raw(raw, source, base=None if base is None else Path(base))
        return replace(spec, text=spec.to_toml())

    def to_dict(self) -> dict[str, Any]:
        """The spec in the TOML's shape (exact numbers as ints or ``"p/q"`` strings):
        ``Spec.from_dict(s.to_dict())`` is ``s`` again (:func:`symabs.spec.write.spec_to_dict`)."""
        from .write import spec_to_dict

        return spec_to_dict(self)

    def to_toml(self) -> str:
        """The spec as TOML text that :func:`symabs.spec.parse.parse_spec` reads back equal
        (:func:`symabs.spec.write.spec_to_toml`)."""
        from .write import spec_to_toml

        return spec_to_toml(self)

    @property
    def required_design(self) -> DesignParameters:
        """The ``[design]`` section (SpecError naming it when the spec has none)."""
        self.require("design")
        assert self.design is not None
        return self.design

    @property
    def required_system(self) -> System:
        """The ``[system]`` section (SpecError naming it when the spec has none)."""
        self.require("system")
        assert self.system is not None
        return self.system

    @property
    def required_scenario(self) -> Scenario:
        """The ``[scenario]`` section (SpecError naming it when the spec has none)."""
        self.require("scenario")
        assert self.scenario is not None
        return self.scenario

    def hypothesis_values(self) -> dict[str, Any]:
        """The numbers the :data:`~symabs.spec.hypotheses.HYPOTHESES` read, as declared (None
        when omitted)."""
        b, d = self.bounds, self.design
        out: dict[str, Any] = {}
        if b is not None:
            out |= {"vmax": b.vmax, "M": b.M}
        if d is not None:
            out |= {
                k: getattr(d, k) for k in ("lambda_low", "lambda_high", "cbar", "m", "dt", "dmax")
            }
        return out

    def check_hypotheses(self) -> None:
        """Raise :class:`~symabs.core.errors.HypothesisViolation` if the declared numbers break
        one of the :data:`~symabs.spec.hypotheses.HYPOTHESES`: v_max < M (below input:bound),
        0 <= lambda_low <= lambda_high < 1 (zeta:and:lambdas), cbar in (0, 1) (time:tbar),
        m >= 1, dt > 0, dmax > 0.
        """
        values = self.hypothesis_values()
        for h in HYPOTHESES:
            err = h.violation(values)
            if err is not None:
                raise err


def approx(x: float | int | Fraction) -> str:
    """A short decimal of a possibly huge number (no float overflow, no 4300-digit limit)."""
    if isinstance(x, Fraction):
        x = x.numerator // x.denominator if abs(x) >= 10**7 else float(x)
    if isinstance(x, int) and abs(x) >= 10**7:
        a = abs(x)
        e = len(str(a)) - 1 if a.bit_length() < 10_000 else int(math.log10(a))
        mant = a / 10**e if e < 300 else 10 ** (math.log10(a) - e)
        if round(mant, 2) >= 10:
            mant, e = mant / 10, e + 1
        return f"{'-' if x < 0 else ''}{mant:.2f}e+{e}"
    return f"{x:.3g}" if isinstance(x, float) else f"{x:,}"


def budget_refusal(
    field: str,
    value: object,
    what: str,
    needed: float | int,
    limit: float | int,
    unit: str,
    *,
    bytes_per_unit: int = 8,
    hint: str = "",
) -> ResourceRefusal:
    """A :class:`~symabs.core.errors.ResourceRefusal` whose message reads like every input error:
    ``<field>: <what> needs about <needed> <unit>, above the limit of <limit> <unit>
    [(hint)]; got <value>`` (``field`` is a spec field, or a flag when the CLI raises it)."""
    extra = f" ({hint})" if hint else ""
    message = (
        f"{field}: {what} needs about {approx(needed)} {unit}, above the limit of "
        f"{approx(limit)} {unit}{extra}; got {value!r}"
    )
    nbytes = [
        int(x) * bytes_per_unit if isinstance(x, int) or math.isfinite(x) else 0
        for x in (needed, limit)
    ]
    exc = ResourceRefusal(what, nbytes[0], nbytes[1], message=message)
    exc.field = field  # type: ignore[attr-defined]
    return exc


def from_raw(
    raw: Any,
    source: str = "<dict>",
    *,
    text: str = "",
    base: Path | None = None,
    network_arrays: Any = None,
) -> Spec:
    """Validate a spec given as a table of the TOML's shape (what :func:`tomllib.loads` with
    ``parse_float=Decimal`` returns): the one validation behind
    :func:`symabs.spec.parse.parse_spec` and :meth:`Spec.from_dict`.  ``text`` is kept as
    :attr:`Spec.text`; ``base`` and ``network_arrays`` are those of ``parse_spec``."""
    if not isinstance(raw, dict):
        raise SpecError("spec", type(raw).__name__, "expected a table (a dict of sections)")
    known = set(SECTIONS)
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
        if key not in FIELDS["scenario"]:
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
        if key not in FIELDS["system"]:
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
            if key not in FIELDS["agents.ID"]:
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
        if key not in FIELDS["bounds"]:
            raise SpecError(f"bounds.{key}", raw[key], "unknown field")
    opt = {k: (_positive(raw, k, "bounds") if k in raw else None) for k in ("M", "L1", "L2")}
    return Bounds(**opt, vmax=_positive(raw, "vmax", "bounds"))


def _design(raw: Any, n_agents: int) -> DesignParameters:
    """``[design]``; ``m`` above the number of agents N is read as N (module note)."""
    raw = _table(raw, "design")
    allowed = FIELDS["design"]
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
        v = opt[k]
        if v is not None and not v > 0:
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
