"""Certificates: every obligation behind a parameter set (Definition 3.14, Theorems 5.1/5.5,
Corollaries 5.3/5.6).

:func:`verify` derives the design (:func:`symabs.theory.design.design`) and checks, each as an
:class:`~symabs.certify.obligations.Obligation` citing its paper label and listing its premises:

* the declared constants M, L1, L2 against the dynamics (``bounds.*``);
* the hypotheses (``hyp.*``, beta:property, reference:points);
* the timing conditions of Theorem 5.1 (tbar:vs:tstar, time:tbar, function:Hm:bound);
* the intervals (deltat:interval, dmax:interval or their Theorem 5.5 versions);
* per agent: the deviation bound alpha_i, the control bound (controler:consistency), the tube
  (xi:consistency:bounds), the endpoint (xi:in:finalcell) and the planning condition
  (planning:condition), plus an adversarial simulation (conditionCC) that can only refute or
  pass.

Reported statuses are resolved once (:func:`symabs.certify.obligations.resolve`): the weakest of an
obligation's own verdict and its premises'.  Nothing proved rests on a float comparison.

Examples
--------
>>> from symabs.spec.parse import load_spec
>>> cert = verify(load_spec("examples/paper_section6.toml"), falsify=False)
>>> cert.exit_code, cert.to_json()["dt"], cert.to_json()["dmax"]
(<ExitCode.OK: 0>, '3/14', '9/14')
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from ..core.display import html_summary, one_line, to_dataframe
from ..core.exact import Surd, dec_floor, frac_of_mpf, fraction_str
from ..core.status import ExitCode, Status, exit_code_for
from ..spec.hypotheses import HYPOTHESES
from ..spec.model import Spec
from ..theory.design import AgentDesign, Design, design
from ..theory.profiles import OptimalZeta, ZeroZeta
from ..theory.times import g_sign
from .budget import Clock, not_checked
from .by_class import lookup, reference_checks, reference_key, shared_workspace
from .consistency import corollary_control, hm_obligation, optimal_control, theorem_control
from .obligations import (
    Obligation,
    enclosure_str,
    exact_obligation,
    margin_str,
    resolve,
    root_causes,
)
from .premises import bounds_obligations, class_bounds_obligations
from .workspace import workspace_obligation, workspace_rows

__all__ = ["Certificate", "verify", "CLASS_AGENTS", "default_by_class", "agent_kinds"]

#: above this many agents (and always for a ``[network]`` spec) verify checks once per class
CLASS_AGENTS = 1000


def default_by_class(spec: Spec) -> bool:
    """Whether :func:`verify` checks once per class when not told: for a ``[network]`` spec
    and above :data:`CLASS_AGENTS` agents (the one home of the default; the CLI uses it)."""
    return spec.network is not None or len(spec.agents) > CLASS_AGENTS


@dataclass
class Certificate:
    """The result of :func:`verify`: the design and its resolved obligations."""

    design: Design
    obligations: list[Obligation] = field(default_factory=list)
    classes: Any = None  # symabs.model.agent_classes.AgentClasses
    by_class: bool = False  # obligations checked once per class (symabs.certify.by_class)
    reference: Any = None  # symabs.certify.by_class.ReferenceClasses (by class)
    time_budget: float | None = None  # the total budget in seconds (None: unbounded)

    def __repr__(self) -> str:
        """One line: theorem, dt, d_max, the counts per status and the first root causes."""
        D, counts = self.design, self._counts()
        roots = [o.id for o in self.obligations if o.verdict is Status.REFUTED]
        parts = [
            f"theorem {D.theorem}",
            f"dt={fraction_str(D.dt)}",
            f"dmax={fraction_str(D.dmax)}",
            f"{len(self.obligations)} obligations: "
            + ", ".join(f"{n} {s.value}" for s, n in counts.items() if n),
        ]
        if roots:
            parts.append("root causes " + " ".join(roots[:3]) + (" ..." if len(roots) > 3 else ""))
        return one_line("Certificate", parts)

    def _repr_html_(self) -> str:
        counts = self._counts()
        roots = [o.id for o in self.obligations if o.verdict is Status.REFUTED]
        rows = [
            ("verdict", "ok" if self.ok else self.exit_code.name.lower()),
            ("theorem", self.design.theorem),
            ("dt", fraction_str(self.design.dt)),
            ("d_max", fraction_str(self.design.dmax)),
            *((s.value, n) for s, n in counts.items()),
            ("root causes", ", ".join(roots[:20]) + (" ..." if len(roots) > 20 else "") or "none"),
        ]
        return html_summary("Certificate (symabs verify)", rows)

    def to_pandas(self) -> Any:
        """The obligations as a :class:`pandas.DataFrame` (the keys of ``to_json()``)."""
        return to_dataframe([o.to_json() for o in self.obligations], "Certificate")

    def _counts(self) -> dict[Status, int]:
        return {s: sum(o.status is s for o in self.obligations) for s in Status}

    @property
    def ok(self) -> bool:
        """True when every obligation is proved or passed."""
        return self.exit_code is ExitCode.OK

    @property
    def exit_code(self) -> ExitCode:
        """OK, REFUTED (some obligation refuted) or UNKNOWN (some unknown, none refuted)."""
        return exit_code_for(o.status for o in self.obligations)

    def obligation(self, oid: str) -> Obligation:
        """The obligation with id ``oid``; by class, the one that decides a per-agent id
        such as ``agent.7.workspace`` (:func:`symabs.certify.by_class.lookup`)."""
        return lookup(self, oid)

    def to_json(self) -> dict[str, Any]:
        """The report of ``symabs verify --json``."""
        D = self.design
        tb = D.bounds
        dt_sup = tb.dt_cap
        dt_sup_enc = enclosure_str(dt_sup) if dt_sup is not None else None
        if tb.tbar is not None and (dt_sup is None or Surd.of(tb.tbar.hi, tb.K.n) < dt_sup):
            dt_sup_enc = tb.tbar.to_json()
        return {
            "ok": self.ok,
            "theorem": tb.theorem,
            "t_star": tb.tstar.to_json() if tb.tstar else None,
            "t_bar": tb.tbar.to_json() if tb.tbar else None,
            "dt": fraction_str(D.dt),
            "dt_sup": dt_sup_enc,
            "dmax": fraction_str(D.dmax),
            "dmax_sup": enclosure_str(tb.dmax_sup(D.dt)),
            "chosen": D.rule or None,
            "zeta": D.parameters.zeta,
            "constants": D.constants.to_json(),
            "grid": D.grid.to_json() if D.grid else None,
            "agents": self._agents_json(),
            "mode": "classes" if self.by_class else "agents",
            "classes": self.classes.to_json() if self.classes is not None else None,
            "reference_classes": self.reference.to_json() if self.reference is not None else None,
            "time_budget_s": self.time_budget,
            "obligations": [o.to_json() for o in self.obligations],
            "root_causes": [
                {"id": r, "weakens": list(w)} for r, w in root_causes(self.obligations).items()
            ],
            "summary": {s.value: sum(o.status is s for o in self.obligations) for s in Status},
        }

    def _agents_json(self) -> dict[str, Any]:
        """Per agent (by class: per representative) its design's JSON, made once per
        distinct design: :class:`~symabs.theory.design.AgentDesigns` shares one zeta_i and one
        set of profiles among all agents of a case (zero deviation or not), and their
        enclosures of r_i cost milliseconds each (10,000 classes: seconds)."""
        D = self.design
        ids = (
            list(D.agents)
            if not self.by_class
            else [self.classes.representative(c) for c in range(self.classes.n_classes)]
        )
        made: dict[tuple, dict[str, Any]] = {}
        out = {}
        for i in ids:
            a = D.agents[i]
            key = (a.zero_deviation, a.cM, id(a.zeta), id(a.profiles))  # a.to_json reads these
            if key not in made:
                made[key] = a.to_json()
            out[i] = dict(made[key])
        return out


def verify(
    spec: Spec,
    *,
    width: float = 1e-15,
    falsify: bool = True,
    seed: int = 0,
    samples: int = 16,
    steps: int = 16,
    by_class: bool | None = None,
    derived: Design | None = None,
    time_budget: float | None = None,
    progress: Callable[[str], None] | None = None,
    clock: Clock | None = None,
) -> Certificate:
    """Prove or refute every obligation behind the spec's parameter set.

    Parameters
    ----------
    spec : a validated spec with ``[bounds]`` and ``[design]``.
    width : enclosure width of t* and t_bar (time:tstar, time:tbar).
    falsify : run the adversarial simulation (conditionCC) per agent.
    seed, samples, steps : the falsifier's seed, configurations per agent and RK4 steps.
    by_class : check the exact per-agent obligations once per class and the falsifier and
        the workspace check once per reference IVP up to renaming
        (:mod:`symabs.certify.by_class`; the same verdicts as per agent).  Default: for
        ``[network]`` specs and above :data:`CLASS_AGENTS` agents.
    derived : the design of ``spec`` when the caller has it already (same width).
    time_budget : seconds for the whole run (None: unbounded); what is left when it is
        spent is reported unknown with the budget (:mod:`symabs.certify.budget`).
    progress : called with a line of progress after the first few seconds.
    clock : a running :class:`~symabs.certify.budget.Clock` to use instead of
        ``time_budget`` and ``progress`` (the CLI starts it before parsing the spec).

    Returns
    -------
    Certificate
        The design and its obligations, statuses resolved against their premises.
    """
    clock = clock if clock is not None else Clock(time_budget, progress)
    D = derived if derived is not None and derived.spec is spec else design(spec, width, clock)
    classes = D.classes()
    if by_class is None:
        by_class = default_by_class(spec)
    sim = dict(seed=seed, samples=samples, steps=steps)
    if by_class:
        cert = _verify_by_class(D, classes, falsify, sim, clock)
    else:
        cert = _verify_per_agent(D, classes, falsify, sim, clock)
    cert.time_budget = clock.seconds
    return cert


def _verify_per_agent(D: Design, classes: Any, falsify: bool, sim: dict, clock: Clock):
    from .falsifier import falsify as run_falsifier

    spec = D.spec
    out: list[Obligation] = []
    out += bounds_obligations(D, seed=sim["seed"], clock=clock)
    hyps = _hypotheses(D)
    out += hyps
    out += _timing(D)
    out += _intervals(D)
    premises = ("bounds", *(o.id for o in hyps))
    for i, a in D.agents.items():
        if clock.expired():
            out += _agent_not_checked(D, i, clock)
            continue
        clock.note(f"agent {i}")
        out += _agent_obligations(D, i, a, premises)
    dynamics = all(ag.dynamics is not None for ag in spec.agents.values())
    if D.grid is not None and dynamics:  # the exact workspace checks first, the smallest first
        out += _workspace_per_agent(D, classes, sim["seed"], clock)
        for i in D.agents if falsify else ():
            if clock.expired():
                out.append(not_checked(clock, f"agent.{i}.falsifier", "conditionCC", "", agent=i))
            else:
                clock.note(f"falsifier of agent {i}")
                out.append(run_falsifier(D, i, **sim, clock=clock))
    return Certificate(D, resolve(out), classes)


def _workspace_per_agent(D: Design, classes: Any, seed: int, clock: Clock) -> list[Obligation]:
    """``agent.i.workspace`` for every agent, the smallest first (issue 27 item 2): an agent
    whose reference IVP (Definition 3.4, reference:trajectories) equals an earlier one's up
    to renaming (:func:`symabs.certify.by_class.reference_key`: the same class, the same
    signature, the same planning radius) takes its verdict when that one is *proved* or
    *passed* without a counterexample -- the check reads the agent through nothing else
    (remark:post:nonempty), so it would decide the same rows the same way."""
    out: list[Obligation] = []
    done: dict[tuple, Obligation] = {}
    for i in sorted(D.agents, key=lambda i: workspace_rows(D, i)):
        key = reference_key(D, classes, i)
        got = done.get(key)
        if got is not None:
            out.append(shared_workspace(got, i))
            continue
        o = workspace_obligation(D, i, seed=seed, clock=clock)
        if o.counterexample is None and o.verdict in (Status.PROVED, Status.PASSED):
            done[key] = o
        out.append(o)
    return out


def _verify_by_class(D: Design, classes: Any, falsify: bool, sim: dict, clock: Clock):
    """verify once per class of :mod:`symabs.model.agent_classes` (network scale).

    The exact obligations of a class's representative hold for every member: they read the
    agent only through the class key.  The falsifier and the workspace check read the whole
    reference IVP: they run on every reference class (:mod:`symabs.certify.by_class`)."""
    out: list[Obligation] = class_bounds_obligations(D, classes, seed=sim["seed"], clock=clock)
    hyps = _hypotheses(D)
    out += hyps + _timing(D) + _intervals(D)
    premises = ("bounds", *(o.id for o in hyps))
    for c in range(classes.n_classes):
        i = classes.representative(c)
        if clock.expired():
            out += _agent_not_checked(D, i, clock, f"class {c}: {classes.size(c):,} agents")
            continue
        got = _agent_obligations(D, i, D.agents[i], premises)
        for o in got:
            o.detail += f" [checked once for class {c}: {classes.size(c):,} agents]"
        out += got
    ref = None
    spec = D.spec
    if D.grid is not None and (
        spec.network is not None or all(a.dynamics is not None for a in spec.agents.values())
    ):
        more, ref = reference_checks(D, classes, falsify=falsify, sim=sim, clock=clock)
        out += more
    return Certificate(D, resolve(out), classes, by_class=True, reference=ref)


def _hypotheses(D: Design) -> list[Obligation]:
    b, d = D.constants, D.parameters
    # the design's numbers: M as used (declared or certified), dt and dmax as chosen
    values = D.spec.hypothesis_values() | {"M": D.bounds.M, "dt": D.dt, "dmax": D.dmax}
    out = []
    for h in HYPOTHESES:  # the one list (symabs.spec.model), also checked on the spec
        decided = h.decide(values)
        if decided is None:  # e.g. no cbar under Theorem 5.5
            continue
        cex = {k: fraction_str(values[k]) for k in h.reads}
        detail = ""
        if h.id == "hyp.dt":
            detail = D.rule if d.dt is None else "from the spec"
        out.append(exact_obligation(h.id, h.label, h.statement, *decided, cex=cex, detail=detail))
    out += [
        exact_obligation(
            "beta.property",
            "beta:property",
            "beta(0) = d_max/2 >= d_max/2 and beta(dt) = lambda_high v dt <= v dt",
            d.lambda_high * b.vmax * D.dt <= b.vmax * D.dt,
            (1 - d.lambda_high) * b.vmax * D.dt,
        ),
        _reference_points(D),
    ]
    return out


def _reference_points(D: Design) -> Obligation:
    if D.grid is None:
        return Obligation(
            id="cells.reference_points",
            label="reference:points",
            claim="reference points within d_max/2 of their cells",
            verdict=Status.UNKNOWN,
            method="exact",
            detail=D.grid_note or "the spec has no [system] workspace, so there is no grid",
        )
    diam2 = D.grid.diameter_sq()
    return exact_obligation(
        "cells.reference_points",
        "reference:points",
        f"grid {list(D.grid.counts)}: |x_G - x| <= d_max/2 for the cell centres "
        "(cell diameter <= d_max)",
        diam2 <= D.dmax**2,
        D.dmax**2 - diam2,
        detail=f"squared cell diameter {fraction_str(diam2)} vs d_max^2 = "
        f"{fraction_str(D.dmax**2)}",
    )


def _timing(D: Design) -> list[Obligation]:
    """Theorem 5.1 only: 0 < t_bar < t*, dt < t_bar and (function:Hm:bound)."""
    tb, d, b = D.bounds, D.parameters, D.constants
    if tb.theorem != "5.1":
        return []
    ts, tbar = tb.tstar, tb.tbar
    assert ts is not None and tbar is not None and d.cbar is not None  # Theorem 5.1
    ok = tbar.lo > 0 and tbar.hi < ts.lo
    out = [
        Obligation(
            id="tbar.below_tstar",
            label="tbar:vs:tstar",
            claim="0 < t_bar < t*",
            verdict=Status.PROVED if ok else Status.UNKNOWN,
            method="interval",
            margin=dec_floor(ts.lo - tbar.hi, 17),
            detail=f"t_bar in {tbar.to_json()}, t* in {ts.to_json()}",
            premises=("bounds",),
        )
    ]
    t0 = time.perf_counter()
    sg, enc = g_sign(D.dt, tb.L1, tb.L2, D.nmax, d.cbar)
    st = {-1: Status.PROVED, 1: Status.REFUTED, None: Status.UNKNOWN}[sg]
    out.append(
        Obligation(
            id="dt.below_tbar",
            label="time:tbar",
            claim="dt < t_bar, i.e. g(dt) < 0 (g convex, g(0) = 0)",
            verdict=st,
            method="interval",
            margin=dec_floor(-frac_of_mpf(enc.b), 17) if sg == -1 else None,
            detail=f"g(dt) in [{float(enc.a):.17g}, {float(enc.b):.17g}]",
            counterexample=None
            if sg != 1
            else {"dt": fraction_str(D.dt), "g_dt_lower": str(float(enc.a))},
            seconds=time.perf_counter() - t0,
            premises=("bounds",),
        )
    )
    out.append(hm_obligation(D))
    del b
    return out


def _intervals(D: Design) -> list[Obligation]:
    """(deltat:interval), (dmax:interval) or their Theorem 5.5 versions, exactly."""
    tb = D.bounds
    five_one = tb.theorem == "5.1"
    label_dt = "deltat:interval" if five_one else "deltat:interval2"
    label_dm = "dmax:interval" if five_one else "dmax:interval2"
    out = []
    if tb.dt_cap is None:
        out.append(
            Obligation(
                id="dt.interval",
                label=label_dt,
                claim="dt < (1-lambda_low) v / (L1 sqrt(N_max)(cM + lambda_high v) + lambda_low L2 v)",
                verdict=Status.PROVED,
                method="exact",
                margin=None,
                detail="the denominator is 0 (lambda_low = 0 and no coupling term): no bound on dt",
                premises=("bounds",),
            )
        )
    else:
        out.append(
            exact_obligation(
                "dt.interval",
                label_dt,
                f"dt < (1-lambda_low) v / (L1 sqrt(N_max)(cM + lambda_high v) + "
                f"lambda_low L2 v) = {margin_str(tb.dt_cap)}",
                D.dt < tb.dt_cap,
                tb.dt_cap - D.dt,
                cex={"dt": fraction_str(D.dt), "bound": margin_str(tb.dt_cap)},
                premises=("bounds",),
            )
        )
    sup = tb.dmax_sup(D.dt)
    out.append(
        exact_obligation(
            "dmax.interval",
            label_dm,
            f"d_max <= {margin_str(sup)} (the min of the two bounds at this dt)",
            D.dmax <= sup,
            sup - D.dmax,
            cex={"dmax": fraction_str(D.dmax), "bound": margin_str(sup)},
            premises=("bounds",),
        )
    )
    return out


def agent_kinds(D: Design, i: str) -> list[tuple[str, str]]:
    """The ``(id, paper label)`` of every obligation :func:`_agent_obligations` states for
    agent i, in its order (the one list of them: a run whose budget ends first still lists
    every id, unknown; tests/test_verify_budget_ids.py checks it against full runs)."""
    a = D.agents[i]
    out = [(f"agent.{i}.alpha", "lemma:zero:deviation" if a.zero_deviation else "alpha:property")]
    if D.parameters.zeta.startswith("corollary"):
        out.append((f"agent.{i}.corollary", "ALeft"))
    out.append((f"agent.{i}.control", "controler:consistency"))
    if isinstance(a.zeta, ZeroZeta):
        out.append((f"agent.{i}.control.endpoints", "condition:dmax:vmax:plan"))
    out += [
        (f"agent.{i}.tube", "xi:consistency:bounds"),
        (f"agent.{i}.endpoint", "xi:in:finalcell"),
        (f"agent.{i}.planning", "planning:condition"),
    ]
    return out


def _agent_not_checked(D: Design, i: str, clock: Clock, what: str = "") -> list[Obligation]:
    """Every obligation of agent i (:func:`agent_kinds`), unknown: the budget was spent."""
    return [
        not_checked(clock, oid, label, f"agent {i}: ({label})", agent=i, what=what)
        for oid, label in agent_kinds(D, i)
    ]


def _agent_obligations(
    D: Design, i: str, a: AgentDesign, premises: tuple[str, ...]
) -> list[Obligation]:
    """alpha, (corollary), control, tube, endpoint and planning obligations of agent i; the
    planning condition rests on all of them and on ``premises`` (constants, hypotheses)."""
    out = [_alpha_obligation(D, i, a)]
    if D.parameters.zeta.startswith("corollary"):
        out.append(_corollary_applies(D, i, a))
    if isinstance(a.zeta, ZeroZeta):
        out += theorem_control(D, i)
    elif isinstance(a.zeta, OptimalZeta):
        out += optimal_control(D, i)
    else:
        out += corollary_control(D, i)
    out.append(_tube_obligation(D, i, a))
    out.append(_endpoint_obligation(D, i))
    for o in out:  # every per-agent claim rests on the hypotheses and the constants
        if o.id != f"agent.{i}.alpha" or o.premises:
            o.premises = tuple(dict.fromkeys((*o.premises, *premises)))
    mine = tuple(o.id for o in out)
    r0 = a.zeta.radius_exact() == 0
    how = (
        "r_i = 0 (lambda_low = 0 with zeta_i = lambda_low): the only target is chi_i(dt), "
        "reached with w_i = 0 (docs/errata.md #13); the engine lists a cell only when it "
        "contains B(c, eps), so a configuration whose ball crosses a face lists none "
        f"(undecided, counted by agent.{i}.workspace)"
        if r0
        else "r_i = v_max Z_i(dt) (distance:r); |w_i| = |x - chi_i(dt)|/Z_i(dt) <= v_max, "
        "so w_i in W (set:W)"
    )
    out.append(
        Obligation(
            id=f"agent.{i}.planning",
            label="planning:condition",
            claim=f"agent {i}: every cell meeting B(chi_i(dt), r_i) with r_i in {a.radius_json()} is a "
            "successor (well posed transition)",
            verdict=Status.PROVED,
            method="exact",
            margin=None,
            detail=f"{how}; zeta rule '{a.zeta.rule}'; rests on this agent's obligations, the "
            "constants and the hypotheses (premises)",
            agent=i,
            premises=(*premises, *mine),
        )
    )
    return out


def _alpha_obligation(D: Design, i: str, a: AgentDesign) -> Obligation:
    if a.zero_deviation:
        return Obligation(
            id=f"agent.{i}.alpha",
            label="lemma:zero:deviation",
            claim=f"agent {i}: N_i^(m+1) and N_l^(m+1) empty for l in N_i, so alpha_i = 0 satisfies "
            "(alpha:property)",
            verdict=Status.PROVED,
            method="graph",
            margin="0",
            detail="graph check (Lemma 3.7)",
            agent=i,
        )
    return Obligation(
        id=f"agent.{i}.alpha",
        label="alpha:property",
        claim=f"agent {i}: alpha_i(t) = cbar^(m-1) M t bounds the estimate deviation",
        verdict=Status.PROVED,
        method="exact",
        margin=None,
        detail="by Proposition 3.10 (neighbor:rt:deviation) and (function:Hm:bound), given its premises",
        agent=i,
        premises=("bounds", "tbar.below_tstar", "dt.below_tbar", "Hm.bound"),
    )


def _corollary_applies(D: Design, i: str, a: AgentDesign) -> Obligation:
    AL, AR = D.bounds.A_left(D.dt, D.dmax), a.A_right
    return exact_obligation(
        f"agent.{i}.corollary",
        "ALeft",
        f"agent {i}: A^L = {margin_str(AL)} >= 0 and A^R_i = {margin_str(AR)} >= 0 "
        "(Corollary 5.3 applies)",
        AL.sign() >= 0 and AR.sign() >= 0,
        AL if AL <= AR else AR,
        cex={"A_left": margin_str(AL), "A_right": margin_str(AR)},
        agent=i,
        premises=("bounds",),
    )


def _tube_obligation(D: Design, i: str, a: AgentDesign) -> Obligation:
    """(xi:consistency:bounds): by Step 1, |x_i(t) - chi_i(t)| < d (dt - t)/(2 dt) + v Z_i(t)
    for t < dt (x_i0 interior), and v Z_i(t) <= lambda_high v t iff sup zeta_i <= lambda_high;
    at t = dt the targets lie within r_i - eps < beta(dt) (or at chi_i(dt) when r_i = 0)."""
    lam_h = D.parameters.lambda_high
    zsup = a.zeta.sup_exact()
    ok = zsup <= lam_h and lam_h > 0
    why = "strict at t = dt because successors are taken from B(chi_i(dt), r_i - eps), eps > 0"
    if not lam_h > 0:
        why = "beta(dt) = lambda_high v_max dt = 0, so |x_i(dt) - chi_i(dt)| < beta(dt) is false"
    elif a.zeta.lam == lam_h:
        why += " (lambda_low = lambda_high: r_i = beta(dt), so the margin is needed)"
    return exact_obligation(
        f"agent.{i}.tube",
        "xi:consistency:bounds",
        f"agent {i}: |x_i(t) - chi_i(t)| < beta(t) on [0, dt]: sup zeta_i = {margin_str(zsup)} "
        "<= lambda_high and beta(dt) > 0",
        ok,
        lam_h - zsup,
        why,
        {"sup_zeta": margin_str(zsup), "lambda_high": fraction_str(lam_h), "reason": why},
        agent=i,
    )


def _endpoint_obligation(D: Design, i: str) -> Obligation:
    """(xi:in:finalcell) for agent i.  The Step 1 identity x_i(dt) = chi_i(dt) + w_i Z_i(dt)
    is a general fact, proved by sympy in proofs/theorem_5_1.py (symabs prove).  When
    Z_i(dt) > 0, w_i = (x_i' - chi_i(dt))/Z_i(dt) has |w_i| <= r_i / Z_i(dt) = v_max (set:W);
    when Z_i(dt) = 0 (lambda_low = 0 with zeta = lambda_low), r_i = 0 and the only target is
    x_i' = chi_i(dt), reached with w_i = 0, which is in W."""
    z = D.agents[i].zeta
    zlow = z.lam * z.dt
    if zlow > 0:
        det = "Z_i(dt) >= lambda_low dt > 0 exactly; the Step 1 identity is proved symbolically"
    else:
        det = (
            "Z_i(dt) = 0 and r_i = 0: B(chi_i(dt), 0) = {chi_i(dt)} is reached with w_i = 0 "
            "(k_3 = 0), so (vector:wi)'s division is not needed"
        )
        if not isinstance(z, ZeroZeta):
            det = "Z_i(dt) >= int_0^dt xi_i > 0 (interval enclosure); Step 1 identity as above"
    return Obligation(
        id=f"agent.{i}.endpoint",
        label="xi:in:finalcell",
        claim=f"agent {i}: x_i(dt) = x_i' for w_i = (x_i' - chi_i(dt))/Z_i(dt) (w_i = 0 if r_i = 0), "
        "|w_i| <= v_max",
        verdict=Status.PROVED,
        method="exact",
        margin=margin_str(zlow),
        detail=det,
        agent=i,
    )
