"""Obligations and certificates: Definition 3.14, Theorems 5.1/5.5, Corollaries 5.3/5.6.

:func:`verify` turns a spec into a :class:`Certificate`: a list of
:class:`Obligation` objects, each citing its paper label, each three-valued
(``proved`` / ``refuted`` with a counterexample / ``unknown``; the falsifier
adds ``passed`` or ``refuted``).  Nothing proved rests on a float comparison:
decisions use exact arithmetic in Q(sqrt(N_max)) (:class:`symabs.exact.Surd`),
z3, sympy or mpmath interval arithmetic.

The control bound (controler:consistency) is derived from the primitives, not
copied from (condition:dmax:vmax:plan): along the exact solution of Step 1 of
the proof of Theorem 5.1, ``x_i(t) = chi_i(t) + (1 - t/dt)(x_i0 - x_G) + w_i
Z_i(t)`` with ``|w_i| <= v_max``, the three terms of (feedback:ki) are bounded
by the Lipschitz constants and (disturbance:bounds):

    |k_1| <= L1 sqrt(N_max) (alpha_i(t) + beta(t)) + L2 (d (dt-t)/(2 dt) + v Z_i(t))
    |k_2| <= d / (2 dt),      |k_3| <= v zeta_i(t)

and the obligation is ``sup_t (sum) <= v_max`` on [0, dt].
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any

from .bounds import TheoremBounds, alpha_coefficient
from .cells import Grid
from .consistency import control_bound_exact, corollary_control, hm_obligation, theorem_control
from .errors import HypothesisViolation
from .exact import Surd, fraction_str
from .neighbors import n_max, network, theorem_5_5_applies, zero_deviation_applies
from .obligations import PASSED, PROVED, REFUTED, UNKNOWN, Obligation, _enc, _exact_obl, _s
from .planning import Zeta, make_zeta
from .roots import dec_ceil, dec_floor, frac_of_mpf, g_sign
from .spec import Spec

__all__ = [
    "Obligation",
    "Certificate",
    "AgentDesign",
    "Design",
    "design",
    "verify",
    "control_bound_exact",
]


@dataclass(frozen=True)
class AgentDesign:
    """Per-agent data: alpha_i slope (0 under Lemma 3.7), zeta_i and r_i."""

    agent: str
    zero_deviation: bool
    cM: Fraction
    zeta: Zeta
    A_right: Surd | None

    def radius_json(self) -> list[str]:
        r = self.zeta.radius_exact()
        if r is not None:
            return [fraction_str(r), fraction_str(r)]
        e = self.zeta.radius_iv(40)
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
    agents: dict[str, AgentDesign]
    nmax: int


def design(spec: Spec, width: float = 1e-15) -> Design:
    """Derive the design of a spec (Sections 4-5)."""
    spec.require("bounds", "design")
    b, d = spec.bounds, spec.design
    assert b is not None and d is not None
    g = network(spec)
    nmax = n_max(g)
    zero_all = theorem_5_5_applies(g, d.m)
    if not zero_all and d.cbar is None:
        raise HypothesisViolation(
            "Theorem 5.1 applies (some N_i^{m+1} is nonempty) and needs cbar in (0, 1) "
            "(time:tbar); design.cbar is missing",
            label="time:tbar",
            field="design.cbar",
        )
    if d.cbar is not None and not 0 < d.cbar < 1:
        raise HypothesisViolation(
            f"(time:tbar) requires cbar in (0, 1); got cbar={fraction_str(d.cbar)}",
            label="time:tbar",
            field="design.cbar",
        )
    tb = TheoremBounds.build(
        b.M,
        b.L1,
        b.L2,
        b.vmax,
        nmax,
        d.m,
        d.lambda_low,
        d.lambda_high,
        d.cbar,
        zero_dev=zero_all,
        width=width,
    )
    dt, dmax, rule = tb.choose(d.dt, d.dmax)
    grid = None
    if spec.system is not None and spec.system.workspace is not None:
        grid = Grid.from_dmax(spec.system.workspace, dmax)
    agents = {}
    for i in spec.agents:
        zd = zero_deviation_applies(g, i, d.m)
        cM = alpha_coefficient(d.cbar, d.m, b.M, zd)
        AR = tb.A_right(dt, dmax, cM)
        zeta = make_zeta(
            d.zeta, d.lambda_low, d.lambda_high, b.vmax, dt, tb.A_left(dt, dmax), AR, b.L2
        )
        agents[i] = AgentDesign(i, zd, cM, zeta, AR)
    return Design(spec, tb.theorem, tb, dt, dmax, rule, grid, agents, nmax)


@dataclass
class Certificate:
    """The result of :func:`verify`."""

    design: Design
    obligations: list[Obligation] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return all(o.status in (PROVED, PASSED) for o in self.obligations)

    @property
    def exit_code(self) -> int:
        st = {o.status for o in self.obligations}
        if REFUTED in st:
            return 1
        if UNKNOWN in st:
            return 3
        return 0

    def to_json(self) -> dict[str, Any]:
        D = self.design
        tb = D.bounds
        dt_sup = tb.dt_cap
        dt_sup_enc = _enc(dt_sup)
        if tb.tbar is not None and Surd.of(tb.tbar.hi, dt_sup.n) < dt_sup:
            dt_sup_enc = tb.tbar.to_json()
        return {
            "ok": self.ok,
            "theorem": tb.theorem,
            "t_star": tb.tstar.to_json() if tb.tstar else None,
            "t_bar": tb.tbar.to_json() if tb.tbar else None,
            "dt": fraction_str(D.dt),
            "dt_sup": dt_sup_enc,
            "dmax": fraction_str(D.dmax),
            "dmax_sup": _enc(tb.dmax_sup(D.dt)),
            "chosen": D.rule or None,
            "zeta": D.spec.design.zeta if D.spec.design else None,
            "grid": D.grid.to_json() if D.grid else None,
            "agents": {
                i: {
                    "r": a.radius_json(),
                    "zero_deviation": a.zero_deviation,
                    "alpha_slope": fraction_str(a.cM),
                }
                for i, a in D.agents.items()
            },
            "obligations": [o.to_json() for o in self.obligations],
            "summary": {
                s: sum(o.status == s for o in self.obligations)
                for s in (PROVED, REFUTED, UNKNOWN, PASSED)
            },
        }


# ---------------------------------------------------------------------------
def verify(
    spec: Spec,
    *,
    width: float = 1e-15,
    falsify: bool = True,
    seed: int = 0,
    samples: int = 16,
    steps: int = 16,
) -> Certificate:
    """Prove or refute every obligation behind the spec's parameter set."""
    D = design(spec, width)
    cert = Certificate(D)
    out = cert.obligations
    b, d = spec.bounds, spec.design
    tb = D.bounds
    # -- hypotheses -----------------------------------------------------------
    out.append(
        _exact_obl(
            "hyp.vmax_lt_M",
            "input:bound",
            "v_max < M",
            b.vmax < b.M,
            b.M - b.vmax,
            cex={"vmax": fraction_str(b.vmax), "M": fraction_str(b.M)},
        )
    )
    ok = 0 <= d.lambda_low <= d.lambda_high < 1
    out.append(
        _exact_obl(
            "hyp.lambdas",
            "zeta:and:lambdas",
            "0 <= lambda_low <= lambda_high < 1",
            ok,
            1 - d.lambda_high,
            cex={
                "lambda_low": fraction_str(d.lambda_low),
                "lambda_high": fraction_str(d.lambda_high),
            },
        )
    )
    if d.cbar is not None:
        out.append(
            _exact_obl(
                "hyp.cbar",
                "time:tbar",
                "0 < cbar < 1",
                0 < d.cbar < 1,
                min(d.cbar, 1 - d.cbar),
                cex={"cbar": fraction_str(d.cbar)},
            )
        )
    out.append(_exact_obl("hyp.m", "mneighbor:set:ordering", "m >= 1", d.m >= 1, Fraction(d.m)))
    out.append(
        _exact_obl(
            "hyp.dt",
            "deltat:interval",
            "dt > 0",
            D.dt > 0,
            D.dt,
            detail=D.rule if d.dt is None else "from the spec",
        )
    )
    out.append(_exact_obl("hyp.dmax", "dmax:interval", "d_max > 0", D.dmax > 0, D.dmax))
    out.append(
        _exact_obl(
            "beta.property",
            "beta:property",
            "beta(0) = d_max/2 >= d_max/2 and beta(dt) = lambda_high v dt <= v dt",
            d.lambda_high * b.vmax * D.dt <= b.vmax * D.dt,
            (1 - d.lambda_high) * b.vmax * D.dt,
        )
    )
    if D.grid is not None:
        diam2 = D.grid.diameter_sq()
        out.append(
            _exact_obl(
                "cells.reference_points",
                "reference:points",
                f"grid {list(D.grid.counts)}: |x_G - x| <= d_max/2 for the cell centres "
                "(cell diameter <= d_max)",
                diam2 <= D.dmax**2,
                D.dmax**2 - diam2,
                detail=f"squared cell diameter {fraction_str(diam2)} vs d_max^2 = "
                f"{fraction_str(D.dmax**2)}",
            )
        )
    else:
        out.append(
            Obligation(
                "cells.reference_points",
                "reference:points",
                "reference points within d_max/2 of their cells",
                UNKNOWN,
                "exact",
                detail="the spec has no [system] workspace, so there is no grid",
            )
        )
    # -- Theorem 5.1 timing conditions ----------------------------------------------
    label_dt = "deltat:interval" if tb.theorem == "5.1" else "deltat:interval2"
    label_dm = "dmax:interval" if tb.theorem == "5.1" else "dmax:interval2"
    if tb.theorem == "5.1":
        ts, tbar = tb.tstar, tb.tbar
        ok = tbar.lo > 0 and tbar.hi < ts.lo
        out.append(
            Obligation(
                "tbar.below_tstar",
                "tbar:vs:tstar",
                "0 < t_bar < t*",
                PROVED if ok else UNKNOWN,
                "interval",
                dec_floor(ts.lo - tbar.hi, 17),
                f"t_bar in {tbar.to_json()}, t* in {ts.to_json()}",
            )
        )
        t0 = time.perf_counter()
        sg, enc = g_sign(D.dt, b.L1, b.L2, D.nmax, d.cbar)
        st = {-1: PROVED, 1: REFUTED, None: UNKNOWN}[sg]
        out.append(
            Obligation(
                "dt.below_tbar",
                "time:tbar",
                "dt < t_bar, i.e. g(dt) < 0 (g convex, g(0) = 0)",
                st,
                "interval",
                dec_floor(-frac_of_mpf(enc.b), 17) if sg == -1 else None,
                f"g(dt) in [{float(enc.a):.17g}, {float(enc.b):.17g}]",
                None if sg != 1 else {"dt": fraction_str(D.dt), "g_dt_lower": str(float(enc.a))},
                seconds=time.perf_counter() - t0,
            )
        )
        out.append(hm_obligation(D))
    # -- dt and dmax intervals (exact) -----------------------------------------------
    ok = D.dt < tb.dt_cap
    out.append(
        _exact_obl(
            "dt.interval",
            label_dt,
            f"dt < (1-lambda_low) v / (L1 sqrt(N_max)(cM + lambda_high v) + "
            f"lambda_low L2 v) = {_s(tb.dt_cap)}",
            ok,
            tb.dt_cap - D.dt,
            cex={"dt": fraction_str(D.dt), "bound": _s(tb.dt_cap)},
        )
    )
    sup = tb.dmax_sup(D.dt)
    out.append(
        _exact_obl(
            "dmax.interval",
            label_dm,
            f"d_max <= {_s(sup)} (the min of the two bounds at this dt)",
            D.dmax <= sup,
            sup - D.dmax,
            cex={"dmax": fraction_str(D.dmax), "bound": _s(sup)},
        )
    )
    # -- per agent ----------------------------------------------------------------------
    for i, a in D.agents.items():
        _agent_obligations(D, i, a, out)
    if (
        falsify
        and spec.system is not None
        and all(ag.dynamics is not None for ag in spec.agents.values())
    ):
        from .falsify import falsify as run_falsifier

        for i in D.agents:
            out.append(run_falsifier(D, i, seed=seed, samples=samples, steps=steps))
    return cert


def _agent_obligations(D: Design, i: str, a: AgentDesign, out: list[Obligation]) -> None:
    d = D.spec.design
    if a.zero_deviation:
        out.append(
            Obligation(
                f"agent.{i}.alpha",
                "lemma:zero:deviation",
                f"agent {i}: N_i^(m+1) and N_l^(m+1) empty for l in N_i, so "
                "alpha_i = 0 satisfies (alpha:property)",
                PROVED,
                "exact",
                "0",
                "graph check (Lemma 3.7)",
                agent=i,
            )
        )
    else:
        out.append(
            Obligation(
                f"agent.{i}.alpha",
                "alpha:property",
                f"agent {i}: alpha_i(t) = cbar^(m-1) M t bounds the estimate deviation",
                _conjunction(out, ALPHA_PREMISES, weak=True),
                "exact",
                None,
                "by Proposition 3.10 (neighbor:rt:deviation), given the obligations "
                + ", ".join(ALPHA_PREMISES)
                + "; unknown unless all of them are proved",
                agent=i,
            )
        )
    if d.zeta != "theorem":
        AL = D.bounds.A_left(D.dt, D.dmax)
        AR = a.A_right
        out.append(
            _exact_obl(
                f"agent.{i}.corollary",
                "ALeft",
                f"agent {i}: A^L = {_s(AL)} >= 0 and A^R_i = {_s(AR)} >= 0 (Corollary 5.3 applies)",
                AL.sign() >= 0 and AR.sign() >= 0,
                AL if AL <= AR else AR,
                cex={"A_left": _s(AL), "A_right": _s(AR)},
                agent=i,
            )
        )
    if a.zeta.kind == "zero":
        theorem_control(D, i, out)
    else:
        corollary_control(D, i, out)
    z = a.zeta
    # (xi:consistency:bounds): by Step 1, |x_i(t) - chi_i(t)| < d (dt - t)/(2 dt) + v Z_i(t), and
    # v Z_i(t) <= lambda_high v t, i.e. <= the second term of beta, iff sup zeta_i <= lambda_high
    zsup = z.sup_exact()
    ok = zsup <= d.lambda_high
    strict = z.lam < d.lambda_high
    out.append(
        _exact_obl(
            f"agent.{i}.tube",
            "xi:consistency:bounds",
            f"agent {i}: |x_i(t) - chi_i(t)| < beta(t) on [0, dt]: sup zeta_i = {_s(zsup)} "
            "<= lambda_high",
            ok,
            d.lambda_high - zsup,
            "strict at t = dt because successors are taken from B(chi_i(dt), r_i - eps), eps > 0"
            + (
                ""
                if strict
                else " (lambda_low = lambda_high: r_i = beta(dt), so the margin is needed)"
            ),
            agent=i,
        )
    )
    out.append(_endpoint_obligation(D, i))
    out.append(
        Obligation(
            f"agent.{i}.planning",
            "planning:condition",
            f"agent {i}: every cell meeting B(chi_i(dt), r_i) with r_i in {a.radius_json()} is a "
            "successor (well posed transition)",
            PROVED,
            "exact",
            None,
            "r_i = v_max Z_i(dt) (distance:r); |w_i| = |x - chi_i(dt)|/Z_i(dt) <= v_max, "
            "so w_i in W (set:W); status is the conjunction of this agent's obligations and of "
            "the hypotheses (hyp.*, beta.property, cells.reference_points)",
            agent=i,
        )
    )
    # the planning obligation stands or falls with the agent's obligations and the hypotheses
    mine = [o.id for o in out if o.agent == i and o.id != f"agent.{i}.planning"]
    mine += [o.id for o in out if o.agent is None and o.id.startswith(PLANNING_PREMISES)]
    out[-1].status = _conjunction(out[:-1], mine)
    if out[-1].status == REFUTED:
        out[-1].counterexample = {
            "refuted_by": [o.id for o in out[:-1] if o.id in mine and o.status == REFUTED]
        }


ALPHA_PREMISES = ("tbar.below_tstar", "dt.below_tbar", "Hm.bound")
PLANNING_PREMISES = ("hyp.", "beta.property", "cells.reference_points")


def _conjunction(out: list[Obligation], ids, weak: bool = False) -> str:  # noqa: ANN001
    """Status of a claim that holds when the obligations ``ids`` all hold: refuted if one is
    refuted (unknown when ``weak``: a failed premise does not refute the conclusion),
    unknown if one is unknown or missing, proved otherwise."""
    st = {o.id: o.status for o in out}
    vals = [st.get(k, UNKNOWN) for k in ids]
    if REFUTED in vals:
        return UNKNOWN if weak else REFUTED
    if UNKNOWN in vals:
        return UNKNOWN
    return PROVED


def _endpoint_obligation(D: Design, i: str) -> Obligation:
    """(xi:in:finalcell) for agent i.  The Step 1 identity x_i(dt) = chi_i(dt) + w_i Z_i(dt)
    is a general fact, proved by sympy in proofs/theorem_5_1.py (symabs prove); what depends on
    the spec is that Z_i(dt) > 0, so that w_i = (x_i' - chi_i(dt))/Z_i(dt) exists, and that
    |w_i| <= r_i / Z_i(dt) = v_max, so that w_i is in W (set:W)."""
    z = D.agents[i].zeta
    zlow = z.lam * z.dt  # Z_i(dt) >= lambda_low dt, xi_i >= 0
    r = z.radius_exact()
    ok = zlow > 0 or (r is not None and r > 0)
    return Obligation(
        f"agent.{i}.endpoint",
        "xi:in:finalcell",
        f"agent {i}: x_i(dt) = x_i' for w_i = (x_i' - chi_i(dt))/Z_i(dt), |w_i| <= v_max",
        PROVED if ok else REFUTED,
        "exact",
        _s(zlow),
        "Z_i(dt) >= lambda_low dt > 0 exactly; the Step 1 identity is proved "
        "symbolically by `symabs prove` (Theorem 5.1, Step 1)",
        None if ok else {"Z_i(dt)_lower": _s(zlow)},
        i,
    )
