"""The derived design of a spec (Sections 4-5): which theorem applies, dt, d_max, the grid and
the per-agent data (alpha_i slope, zeta_i, r_i).

:func:`design` is the one place where the spec's ``[design]`` parameters
(:class:`symabs.spec.model.DesignParameters`) become the design every later layer uses:
Theorem 5.5 (discretizations:for:planning:zero:dev) when every N_i^{m+1} is empty, else
Theorem 5.1 (discretizations:for:planning); dt and d_max from the spec or chosen by
:meth:`symabs.theory.bounds.TheoremBounds.choose`; the grid of (dmax:dfn); per agent the slope of
alpha (alpha:dfn, 0 under Lemma 3.7 lemma:zero:deviation) and the planning profile zeta_i.

Examples
--------
Section 6: Theorem 5.5 applies (m = 2), dt = 3/14, d_max = 9/14 and a 44 x 44 grid.

>>> from symabs.spec.parse import load_spec
>>> D = design(load_spec("examples/paper_section6.toml"))
>>> D.theorem, D.dt, D.dmax, D.grid.counts
('5.5', Fraction(3, 14), Fraction(9, 14), (44, 44))
>>> D.agents["1"].radius_json()
['3/7', '3/7']
"""

from __future__ import annotations

import functools
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from fractions import Fraction
from typing import Any, Protocol

import numpy as np

from ..core.display import facts_html, facts_repr, one_line
from ..core.errors import HypothesisViolation, ResourceRefusal, SpecError
from ..core.exact import Surd, dec_ceil, dec_floor, frac_of_mpf, fraction_str
from ..model.agent_classes import AgentClasses, agent_classes, csr_of, zero_deviation_vector
from ..model.cells import Grid
from ..rigorous.calculus import certify_bounds
from ..rigorous.integrate import lipschitz_upper
from ..spec.hypotheses import hypothesis
from ..spec.model import CONSTANT_LABELS, ZETA_RULES, DesignParameters, Spec
from .bounds import Constants, TheoremBounds, alpha_coefficient
from .control_bound import ControlBound
from .profiles import Zeta, make_zeta, optimal_zeta

__all__ = [
    "AgentDesign",
    "AgentDesigns",
    "Design",
    "design",
    "constants",
    "Deadline",
    "DesignOutOfTime",
]


class Deadline(Protocol):
    """What :func:`design` asks of a time budget (:class:`symabs.certify.budget.Clock`)."""

    def expired(self) -> bool: ...

    def note(self, what: str) -> None: ...

    def describe(self) -> str: ...


@functools.lru_cache(maxsize=64)
def _lipschitz_upper(L1: Fraction, L2: Fraction, nmax: int) -> float:
    """:func:`symabs.rigorous.integrate.lipschitz_upper`, remembered: every agent of a network
    has the network's L1, L2 and N_max (a store build asked 2,000 times, 0.2 s)."""
    return lipschitz_upper(L1, L2, nmax)


class DesignOutOfTime(Exception):
    """The time budget was spent before an omitted constant could be certified: the design
    (dt, d_max, the grid) cannot be derived, so no obligation can be stated (issue 24 item 5).
    ``field`` names the constant, ``label`` its paper label, ``done``/``total`` the agents (or
    degrees) certified before the budget ran out."""

    def __init__(self, field: str, label: str, done: int, total: int, budget: str) -> None:
        self.field, self.label, self.done, self.total = field, label, done, total
        super().__init__(
            f"{field} is omitted and {budget} was spent certifying it ({label}): "
            f"{done:,} of {total:,} dynamics certified; raise --time-budget or declare {field}"
        )


def _certificates(spec: Spec, clock: Deadline | None) -> tuple[dict[str, Any], int]:
    """The calculus's certificate per agent (per degree for a ``[network]`` template) and
    how many dynamics the ``clock``'s budget left uncertified."""
    certified: dict[str, Any] = {}
    if spec.network is not None:  # one template: one certificate per number of neighbours
        from ..spec.templates import PLACEHOLDER_SELF, placeholder_ids

        degrees = np.unique(spec.network.degrees).tolist()
        for n, deg in enumerate(degrees):
            if clock is not None and clock.expired():
                return certified, len(degrees) - n
            if clock is not None:
                clock.note(f"certifying the constants: degree {deg} ({n + 1} of {len(degrees)})")
            expr = spec.network.parse_canonical(int(deg))
            key = f"degree {deg}"
            certified[key] = certify_bounds(expr, PLACEHOLDER_SELF, placeholder_ids(int(deg)))
        return certified, 0
    todo = [
        (i, ag.dynamics, ag.neighbors) for i, ag in spec.agents.items() if ag.dynamics is not None
    ]
    for n, (i, expr, nbs) in enumerate(todo):
        if clock is not None and clock.expired():
            return certified, len(todo) - n
        if clock is not None:
            clock.note(f"certifying the constants: agent {i} ({n + 1} of {len(todo)})")
        certified[i] = certify_bounds(expr, i, nbs)
    return certified, 0


def constants(spec: Spec, clock: Deadline | None = None) -> Constants:
    """The constants of (dynamics:bound*) for a spec: declared ones as given, omitted ones
    derived by the calculus (an omitted constant the calculus cannot bound is bad input).

    With a ``clock`` (a time budget), the certificates stop once it is spent: declared
    constants keep their values (``Constants.unchecked`` counts the dynamics left, whose
    ``bounds.*`` obligations verify reports unknown); an omitted one raises
    :class:`DesignOutOfTime`."""
    spec.require("bounds")
    b = spec.bounds
    assert b is not None  # spec.require
    certified, unchecked = _certificates(spec, clock)
    complete = spec.network is not None or len(certified) == len(spec.agents)
    source: dict[str, str] = {}
    values: dict[str, Fraction] = {}
    for k in ("M", "L1", "L2"):
        v = getattr(b, k)
        if v is not None:
            source[k], values[k] = "declared", v
            continue
        if unchecked:
            assert clock is not None  # only a budget leaves dynamics uncertified
            n = len(certified) + unchecked
            raise DesignOutOfTime(
                f"bounds.{k}", CONSTANT_LABELS[k], len(certified), n, clock.describe()
            )
        certifier = Constants(Fraction(0), Fraction(0), Fraction(0), b.vmax, {}, certified)
        c = certifier.certified_max(k) if complete else None
        if c is None:
            reasons = [r.reasons.get(k, "") for r in certified.values()]
            raise HypothesisViolation(
                f"bounds.{k} is omitted and the calculus cannot certify it "
                f"({CONSTANT_LABELS[k]}): {'; '.join(x for x in reasons if x) or 'no dynamics given'}",
                label=CONSTANT_LABELS[k],
                field=f"bounds.{k}",
            )
        if k != "M" and c == 0:
            c = Fraction(1, 10**6)  # the theorems need L1, L2 > 0; a larger constant is sound
        if k == "M" and not c > b.vmax:
            c = b.vmax + Fraction(1, 10**6)  # v_max < M (input:bound); a larger M is sound
        source[k], values[k] = "certified", c
    return Constants(values["M"], values["L1"], values["L2"], b.vmax, source, certified, unchecked)


@dataclass(frozen=True)
class AgentDesign:
    """Per-agent data: alpha_i slope (0 under Lemma 3.7), zeta_i and r_i."""

    agent: str
    zero_deviation: bool
    cM: Fraction
    zeta: Zeta
    A_right: Surd
    profiles: dict[str, Any]

    def __repr__(self) -> str:
        lo, hi = self.radius_json()
        r = lo if lo == hi else f"[{lo[:10]}, {hi[:10]}]"
        return one_line(
            "AgentDesign",
            [f"agent {self.agent}", f"zero deviation {self.zero_deviation}", f"r={r}"],
        )

    def to_json(self) -> dict[str, Any]:
        return {
            "r": self.radius_json(),
            "zero_deviation": self.zero_deviation,
            "alpha_slope": fraction_str(self.cM),
            "zeta": self.zeta.rule,
            "r_by_profile": {k: _radius(z) for k, z in self.profiles.items()},
        }

    def radius_json(self) -> list[str]:
        return _radius(self.zeta)


def _radius(z: Any) -> list[str]:
    """A rigorous decimal enclosure of r_i = v_max Z_i(dt) (distance:r), exact when rational."""
    r = z.radius_exact()
    if r is not None:
        return [fraction_str(r), fraction_str(r)]
    e = z.radius_iv(40)
    return [dec_floor(frac_of_mpf(e.a), 20), dec_ceil(frac_of_mpf(e.b), 20)]


@dataclass(frozen=True)
class Design:
    """Everything derived from a spec before the obligations: the theorem that applies,
    its bounds, the chosen dt and dmax, the grid and the per-agent designs."""

    spec: Spec
    theorem: str
    bounds: TheoremBounds
    dt: Fraction
    dmax: Fraction
    rule: str
    grid: Grid | None
    agents: Mapping[str, AgentDesign]
    nmax: int
    constants: Constants
    grid_note: str = ""  # why there is no grid (e.g. it would not fit)
    zero_dev: Any = None  # per agent (spec order): Lemma 3.7's hypotheses hold

    def required_grid(self) -> Grid:
        """The grid of (dmax:dfn); a ResourceRefusal saying why when there is none (it would
        not fit: ``grid_note``) or a SpecError when the spec has no workspace."""
        if self.grid is not None:
            return self.grid
        if self.grid_note:
            raise ResourceRefusal("the grid", 0, 0, self.grid_note)
        raise SpecError("system.workspace", None, "this command needs the workspace (a grid)")

    def _facts(self) -> list[tuple[str, str]]:
        grid = "x".join(map(str, self.grid.counts)) if self.grid is not None else "no grid"
        return [
            ("theorem", f"theorem {self.theorem}"),
            ("degree", f"m={self.parameters.m}"),
            ("agents", f"{len(self.agents):,} agents"),
            ("dt", f"dt={fraction_str(self.dt)}"),
            ("d_max", f"dmax={fraction_str(self.dmax)}"),
            ("grid", f"grid {grid}"),
        ]

    def __repr__(self) -> str:
        return facts_repr("Design", self._facts())

    def _repr_html_(self) -> str:
        return facts_html("Design", [*self._facts(), ("chosen by the tool", self.rule or "-")])

    def classes(self) -> AgentClasses:
        """The equivalence classes of agents with identical obligations
        (:mod:`symabs.model.agent_classes`)."""
        return agent_classes(self.spec, self.zero_dev)

    @property
    def parameters(self) -> DesignParameters:
        """The spec's ``[design]`` section (present: :func:`design` requires it)."""
        d = self.spec.design
        assert d is not None
        return d

    def field_lipschitz(self) -> float:
        """A float upper bound of L_F = L2 + L1 sqrt(N_max), the Lipschitz constant of the
        reference IVP's field (max over agents of Euclidean norms), from the constants the
        design uses (a premise checked by the ``bounds.*`` obligations)."""
        c = self.constants
        return _lipschitz_upper(c.L1, c.L2, self.nmax)

    def control_bound(self, agent: str) -> ControlBound:
        """The exact worst-case control bound of (controler:consistency) for ``agent``."""
        return ControlBound(
            K=self.bounds.K,
            L2=self.bounds.L2,
            cM=self.agents[agent].cM,
            dt=self.dt,
            dmax=self.dmax,
            vmax=self.constants.vmax,
            lam_high=self.parameters.lambda_high,
        )


def _profiles(
    tb: TheoremBounds,
    b: Constants,
    d: DesignParameters,
    dt: Fraction,
    dmax: Fraction,
    cM: Fraction,
) -> dict[str, Zeta]:
    """zeta_i for every rule of :data:`symabs.spec.model.ZETA_RULES` (reported side by side)."""
    AR, AL = tb.A_right(dt, dmax, cM), tb.A_left(dt, dmax)
    cb = ControlBound(K=tb.K, L2=b.L2, cM=cM, dt=dt, dmax=dmax, vmax=b.vmax, lam_high=d.lambda_high)
    out: dict[str, Zeta] = {}
    for rule in ZETA_RULES:
        if rule == "optimal":
            out[rule] = optimal_zeta(cb, d.lambda_low, d.lambda_high, b.L2)
        else:
            out[rule] = make_zeta(rule, d.lambda_low, d.lambda_high, b.vmax, dt, AL, AR, b.L2)
    return out


def design(spec: Spec, width: float = 1e-15, clock: Deadline | None = None) -> Design:
    """Derive the design of a spec (Sections 4-5).

    ``clock``: a time budget (:class:`symabs.certify.budget.Clock`) the certificates of the
    constants stop at (:func:`constants`)."""
    spec.require("bounds", "design")
    d = spec.design
    assert d is not None  # spec.require
    b = constants(spec, clock)
    indptr, indices = csr_of(spec)
    nmax = int(np.diff(indptr).max(initial=0))  # (Nmax)
    zero_dev = zero_deviation_vector(indptr, indices, d.m)  # Lemma 3.7, vectorised
    zero_all = bool(zero_dev.all())  # Theorem 5.5: every N_i^{m+1} is empty
    if not zero_all and d.cbar is None:
        raise HypothesisViolation(
            "Theorem 5.1 applies (some N_i^{m+1} is nonempty) and needs cbar in (0, 1) "
            "(time:tbar); design.cbar is missing",
            label="time:tbar",
            field="design.cbar",
        )
    bad_cbar = hypothesis("hyp.cbar").violation({"cbar": d.cbar})
    if bad_cbar is not None:  # t_bar and the alpha slope need it; verify reports the others
        raise bad_cbar
    tb = TheoremBounds.of(
        b,
        nmax,
        d.m,
        d.lambda_low,
        d.lambda_high,
        d.cbar,
        zero_dev=zero_all,
        width=width,
    )
    dt, dmax, rule = tb.choose(d.dt, d.dmax)
    grid, grid_note = None, ""
    if spec.system is not None and spec.system.workspace is not None:
        try:
            grid = Grid.from_dmax(spec.system.workspace, dmax)
        except ResourceRefusal as exc:  # verify still decides everything that needs no grid
            grid_note = str(exc)
    by_case: dict[bool, tuple] = {}
    for zd in (False, True):
        if np.any(zero_dev == zd):
            cM = alpha_coefficient(d.cbar, d.m, b.M, zd)
            profiles = _profiles(tb, b, d, dt, dmax, cM)
            by_case[zd] = (cM, profiles[d.zeta], tb.A_right(dt, dmax, cM), profiles)
    agents = AgentDesigns(
        list(spec.agents) if spec.network is None else None, spec, zero_dev, by_case
    )
    return Design(spec, tb.theorem, tb, dt, dmax, rule, grid, agents, nmax, b, grid_note, zero_dev)


class AgentDesigns(Mapping[str, AgentDesign]):
    """``Design.agents``: the :class:`AgentDesign` of every agent, made when asked for (a
    network of 10^5 agents has two distinct ones: the zero-deviation case or not)."""

    def __init__(
        self,
        ids: list[str] | None,
        spec: Spec,
        zero_dev: np.ndarray,
        by_case: dict[bool, tuple[Fraction, Zeta, Surd, dict[str, Zeta]]],
    ) -> None:
        self._ids, self._spec, self._zd, self._case = ids, spec, zero_dev, by_case
        self._index = None if ids is None else {a: k for k, a in enumerate(ids)}
        self._made: dict[str, AgentDesign] = {}

    def _k(self, agent: object) -> int | None:
        if self._index is not None:
            return self._index.get(agent) if isinstance(agent, str) else None
        # a [network] spec's agents: the lazy map of symabs.spec.network (ids to positions)
        return self._spec.agents.index(agent)  # type: ignore[attr-defined]

    def __contains__(self, agent: object) -> bool:
        return self._k(agent) is not None

    def __getitem__(self, agent: str) -> AgentDesign:
        got = self._made.get(agent)
        if got is None:
            k = self._k(agent)
            if k is None:
                raise KeyError(agent)
            zd = bool(self._zd[k])
            got = AgentDesign(agent, zd, *self._case[zd])
            self._made[agent] = got
        return got

    def __iter__(self) -> Iterator[str]:
        return iter(self._ids) if self._ids is not None else iter(self._spec.agents)

    def __len__(self) -> int:
        return len(self._zd)
