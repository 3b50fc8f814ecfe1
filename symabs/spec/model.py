"""The spec's dataclasses: System, Agent, Bounds, DesignParameters, Scenario, Spec.

The format is documented in ``docs/spec.md``.  Numbers are read exactly:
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
from dataclasses import dataclass, field
from fractions import Fraction
from typing import TYPE_CHECKING, Any

from ..core.errors import ResourceRefusal, SpecError
from ..core.exact import fraction_str
from .expressions import Expression
from .hypotheses import HYPOTHESES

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
    "Scenario",
    "budget_refusal",
    "approx",
    "MAX_SPEC_BYTES",
    "MAX_DIMENSION",
]

ZETA_RULES = ("theorem", "corollary", "corollary-paper", "optimal")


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

    @property
    def required_bounds(self) -> Bounds:
        """The ``[bounds]`` section (SpecError naming it when the spec has none)."""
        self.require("bounds")
        assert self.bounds is not None
        return self.bounds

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


#: Input limits of a spec (docs/spec.md "Limits and budgets").
MAX_SPEC_BYTES = 2**20  #: a spec file or text is at most 1 MiB
MAX_DIMENSION = 4  #: system.dimension (the engine's work grows steeply with n; see docs)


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
