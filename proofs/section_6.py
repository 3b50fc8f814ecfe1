"""Section 6 (Example and Simulation Results): the example, its printed formulas, its
parameter choice and its own statements about the scenario, each a :class:`Claim`.

The printed numbers of Section 6 are transcribed below (``PRINTED_*``) from the sentences
the claims quote; :func:`scenario_claim` checks that ``examples/paper_section6.toml`` encodes
them, so the claims computed from the spec speak about the paper's scenario.  Statements that
the mathematics disproves as printed are ``expected=Status.REFUTED`` and have an entry in
docs/errata.md (the initial distance of agents 2, 3: errata §11; the missing figure: §12).

``quick=False`` (``symabs prove --thorough``) adds the whole scenario of ``symabs run``:
agent 4's reachable cells given agent 3's realised discrete trajectory and the closed loop.
"""

from __future__ import annotations

import dataclasses
import math
from fractions import Fraction as F
from pathlib import Path

import numpy as np
import sympy as sp

from proofs import Claim, certificate_status
from proofs._util import fuzzy_all, vanishes
from symabs.certify.verify import verify
from symabs.core.status import Status
from symabs.model.neighbors import n_max, network, theorem_5_5_applies
from symabs.rigorous.calculus import certify_bounds
from symabs.rigorous.integrate import rk4
from symabs.spec.model import Spec
from symabs.spec.parse import load_spec
from symabs.theory.bounds import TheoremBounds
from symabs.theory.design import design

SECTION6 = Path(__file__).resolve().parent.parent / "examples" / "paper_section6.toml"

# -- the numbers Section 6 prints ----------------------------------------------------------
PRINTED_INITIAL = {"1": (9, 4), "2": (4, 4), "3": (-6, 6), "4": (-9, -4)}
PRINTED_V2 = (-1, -4)
PRINTED_NEIGHBORS = {"1": ("2",), "2": (), "3": ("2",), "4": ("3",)}
RHO, HORIZON, LAMBDA_LOW = F(10), F(2), F(2, 5)
VMAX = RHO / 2
WORKSPACE = ((F(-10), F(10)), (F(-10), F(10)))
PAIRS = (("1", "2"), ("2", "3"))  # "the distance between agents 1, 2, and agents 2, 3"

Q_INITIAL = (
    '"select the initial conditions of the agents 1, 2, 3 and 4 at (9,4), (4,4), (-6,6) and '
    "(-9,-4), respectively, which respect the desired initial bound on the distance between "
    'agents 1, 2, and agents 2, 3"'
)
Q_VMAX = (
    '"The constant rho>0 above represents a bound on the distance between agents 1, 2, and '
    "agents 2, 3, that we will require the system to satisfy during its evolution. It is not "
    'hard to show that this is possible if we select v_max := rho/2"'
)


def _sq(u) -> F:
    """The squared Euclidean norm of a rational vector, exactly."""
    return sum((F(x) * F(x) for x in u), F(0))


def _pt(p) -> str:
    return "(" + ", ".join(str(x) for x in p) + ")"


def _diff(a, b) -> tuple[F, ...]:
    return tuple(F(x) - F(y) for x, y in zip(a, b, strict=True))


def printed_formulas() -> bool | None:
    """With N_max = 1, L1 = L2 = 1, v = rho/2, lambda_high = 1: dt < (1-l)/(1+l), the two d_max
    bounds, and at dt = (1-l)/(2(1+l)) the bound (1-l)^2 rho / (4(1+l))."""
    lam, rho, dt = sp.symbols("lam rho dt", positive=True)
    v, K, L2, lh = rho / 2, 1, 1, 1
    Q = K * lh * v + lam * L2 * v
    left = 2 * (1 - lam) * v * dt / (1 + (K + L2) * dt)
    right = 2 * (1 - lam) * v * dt - 2 * Q * dt**2
    d0 = (1 - lam) / (2 * (1 + lam))
    return fuzzy_all(
        vanishes(e)
        for e in (
            (1 - lam) * v / Q - (1 - lam) / (1 + lam),
            left - (1 - lam) * dt * rho / (1 + 2 * dt),
            right - ((1 - lam) * dt - (1 + lam) * dt**2) * rho,
            right.subs(dt, d0) - (1 - lam) ** 2 * rho / (4 * (1 + lam)),
            left.subs(dt, d0) - (1 - lam) ** 2 * rho / 4,
        )
    )


def scenario_claim(spec: Spec) -> Claim:
    """The bundled spec encodes the printed system and scenario of Section 6.

    Parameters
    ----------
    spec : Spec
        ``examples/paper_section6.toml``.

    Returns
    -------
    Claim
        Exact; refuted (unexpectedly) when any field differs from the printed value.
    """
    sc = spec.scenario
    checks = {
        "initial": {i: tuple(sc.initial[i]) for i in sc.initial} == PRINTED_INITIAL,
        "v_2": tuple(sc.exogenous.get("2", ())) == PRINTED_V2 and set(sc.exogenous) == {"2"},
        "horizon": sc.horizon == HORIZON,
        "workspace": tuple(spec.system.workspace) == WORKSPACE,
        "rho": spec.parameters.get("rho") == RHO,
        "v_max": spec.bounds.vmax == VMAX,
        "lambda_low": spec.design.lambda_low == LAMBDA_LOW,
        "m": spec.design.m == 2,
        "neighbors": {i: a.neighbors for i, a in spec.agents.items()} == PRINTED_NEIGHBORS,
    }
    bad = [k for k, ok in checks.items() if not ok]
    return Claim(
        "Section 6: the spec is the printed scenario",
        "general:feedback:law",
        "examples/paper_section6.toml has the printed initial states, v_2 = (-1,-4), the "
        "horizon [0, 2], the workspace [-10,10]x[-10,10], rho = 10, v_max = rho/2, "
        "lambda_low = 0.4, m = 2 and N_1 = {2}, N_2 = {}, N_3 = {2}, N_4 = {3}",
        "exact",
        Status.from_fuzzy(not bad),
        "differs: " + ", ".join(bad) if bad else "every field equals the printed value",
        counterexample=bad or None,
    )


def initial_distance_claims() -> list[Claim]:
    """|x_1(0) - x_2(0)| and |x_2(0) - x_3(0)| against rho, exactly (squared, Euclidean).

    Returns
    -------
    list of Claim
        Pair (1, 2): proved (25 <= 100).  Pair (2, 3): refuted as printed (104 > 100,
        docs/errata.md §11); in the sup norm the distance is 10 = rho, on the bound.
    """
    out = []
    for a, b in PAIRS:
        e = _diff(PRINTED_INITIAL[b], PRINTED_INITIAL[a])
        d2, sup = _sq(e), max(abs(x) for x in e)
        ok = d2 <= RHO * RHO
        out.append(
            Claim(
                f"Section 6: initial distance of agents {a}, {b}",
                "general:feedback:law",
                f"{Q_INITIAL}: |x_{a}(0) - x_{b}(0)| <= rho = 10 (the Euclidean norm |.| of the "
                "Notation; rho is the bound of the sentence after the saturation)",
                "exact",
                Status.from_fuzzy(ok),
                f"|x_{a}(0) - x_{b}(0)|^2 = {d2} {'<=' if ok else '>'} rho^2 = {RHO * RHO}; "
                f"sup norm {sup}",
                expected=Status.PROVED if (a, b) == ("1", "2") else Status.REFUTED,
                counterexample=None
                if ok
                else {
                    "pair": [a, b],
                    "difference": [str(x) for x in e],
                    "distance_sq": str(d2),
                    "rho_sq": str(RHO * RHO),
                    "sup_norm": str(sup),
                },
            )
        )
    return out


def saturation_regime(spec: Spec) -> Claim:
    """Which branch of sat_rho (read |x| < rho, errata §2) each coupled agent starts in.

    The branch is decided exactly (|e|^2 against rho^2); symabs's evaluation of the spec's
    dynamics at the initial states is compared with the branch's formula.

    Parameters
    ----------
    spec : Spec
        ``examples/paper_section6.toml``.

    Returns
    -------
    Claim
        Proved when agent 1 is linear and agents 3, 4 are saturated at t = 0 and symabs's
        evaluation agrees.
    """
    x0 = {i: np.array([float(v) for v in PRINTED_INITIAL[i]]) for i in PRINTED_INITIAL}
    want = {"1": "linear", "3": "saturated", "4": "saturated"}
    got, agree, parts = {}, True, []
    for i, (j,) in ((i, PRINTED_NEIGHBORS[i]) for i in ("1", "3", "4")):
        e = _diff(PRINTED_INITIAL[j], PRINTED_INITIAL[i])
        d2 = _sq(e)
        got[i] = "linear" if d2 < RHO * RHO else "saturated"
        ef = np.array([float(x) for x in e])
        branch = ef if got[i] == "linear" else float(RHO) * ef / math.sqrt(float(d2))
        val = spec.agents[i].dynamics.evaluate({i: x0[i], j: x0[j]})
        agree &= bool(np.allclose(val, branch, rtol=0, atol=1e-12))
        parts.append(f"agent {i}: |x_{j} - x_{i}|^2 = {d2} -> {got[i]}")
    ok = got == want and agree
    return Claim(
        "Section 6: saturation regime at t = 0",
        "general:feedback:law",
        '"sat_rho(x) := x, if x<rho; rho x/|x|, if x>=rho" at the printed initial states: '
        "linear for agent 1 (|x_2 - x_1| = 5 < rho), saturated for agents 3 and 4",
        "exact",
        Status.from_fuzzy(ok),
        "; ".join(parts) + f"; symabs's evaluation {'agrees' if agree else 'DISAGREES'}",
    )


def distance_invariance() -> tuple[bool | None, sp.Expr]:
    """The computation behind "this is possible if we select v_max := rho/2".

    For e = x_j - x_i with x_j' = v_j (agent 2: f_2 = 0) and x_i' = sat_rho(e) + v_i:
    where |e| >= rho, d|e|/dt = e.(v_j - v_i)/|e| - rho (sympy identity), and
    e.w <= |e||w| (Lagrange's identity), |w| <= |v_j| + |v_i| <= 2 v_max = rho; so |e| does not
    increase outside B(rho) and the closed ball is forward invariant.  For the printed pair
    (2, 3), which starts outside, |v_2| = sqrt(17) gives d|e|/dt <= sqrt(17) + v_max - rho < 0,
    so |e| <= rho from T = (sqrt(104) - 10)/(5 - sqrt(17)) on.

    Returns
    -------
    (bool, sympy.Expr)
        Whether every step holds, and T.
    """
    a, b, w1, w2 = sp.symbols("a b w1 w2", real=True)
    rho, v = sp.symbols("rho v", positive=True)
    s = sp.sqrt(a**2 + b**2)
    e, w = sp.Matrix([a, b]), sp.Matrix([w1, w2])
    rate = e.dot(w - rho * e / s) / s  # d|e|/dt = e.e'/|e| with e' = w - rho e/|e|
    identities = fuzzy_all(
        vanishes(x)
        for x in (
            rate - (e.dot(w) / s - rho),
            (a**2 + b**2) * w.dot(w) - e.dot(w) ** 2 - (a * w2 - b * w1) ** 2,  # Lagrange
            (2 * v - rho).subs(v, rho / 2),
        )
    )
    v2sq = sum(x * x for x in PRINTED_V2)
    T = (sp.sqrt(_sq(_diff(PRINTED_INITIAL["2"], PRINTED_INITIAL["3"]))) - RHO) / (
        sp.Rational(VMAX) - sp.sqrt(v2sq)
    )
    exact = bool(v2sq < VMAX**2) and bool(T > 0) and bool(T < sp.Rational(HORIZON))
    return fuzzy_all([identities, exact]), T


def simulate_distances(runs: int = 24, steps: int = 400, seed: int = 0) -> dict[str, float]:
    """Agents 1, 2, 3 from the printed states, agent 2 at v_2 = (-1, -4), over [0, 2] (RK4).

    Run 0 takes the fleeing inputs v_i = -v_max e/|e| (e = x_2 - x_i); the others random
    admissible feedbacks v_i = s v_max R(theta) (-e/|e|) or random constant inputs, |v_i| <=
    v_max.

    Returns
    -------
    dict
        ``max_d12``, ``max_d23_after`` (the largest |x_2 - x_3| from t = T on), ``worst_rise``
        (the largest increase of |x_2 - x_3| between samples while it exceeds rho) and ``T``.
    """
    rng = np.random.default_rng(seed)
    th = rng.uniform(-np.pi, np.pi, (runs, 2))
    th[0] = 0.0
    sc = np.sqrt(rng.uniform(0, 1, (runs, 2)))
    sc[0] = 1.0
    R = np.stack(
        [np.stack([np.cos(th), -np.sin(th)], -1), np.stack([np.sin(th), np.cos(th)], -1)], -2
    )  # (runs, 2, 2, 2)
    const = rng.uniform(-1, 1, (runs, 2, 2))
    const *= (float(VMAX) * np.sqrt(rng.uniform(0, 1, (runs, 2))))[..., None] / np.linalg.norm(
        const, axis=-1, keepdims=True
    )
    feedback = np.arange(runs) % 2 == 0
    v2, rho, vmax = np.array(PRINTED_V2, float), float(RHO), float(VMAX)

    def rhs(t: float, X: np.ndarray) -> np.ndarray:
        e = X[:, 1:2, :] - X[:, 0::2, :]  # (runs, 2, 2): x_2 - x_1, x_2 - x_3
        n = np.linalg.norm(e, axis=-1, keepdims=True)
        sat = np.where(n < rho, e, rho * e / np.maximum(n, 1e-300))
        u = -np.einsum("rkij,rkj->rki", R, e / np.maximum(n, 1e-300)) * sc[..., None] * vmax
        u = np.where(feedback[:, None, None], u, const)
        d = np.empty_like(X)
        d[:, 0::2, :], d[:, 1, :] = sat + u, v2
        return d

    X0 = np.tile(np.array([PRINTED_INITIAL[i] for i in ("1", "2", "3")], float), (runs, 1, 1))
    _, traj = rk4(rhs, X0, float(HORIZON), steps, dense=True)
    d12 = np.linalg.norm(traj[:, :, 1] - traj[:, :, 0], axis=-1)
    d23 = np.linalg.norm(traj[:, :, 1] - traj[:, :, 2], axis=-1)
    T = float(distance_invariance()[1])
    t = np.linspace(0.0, float(HORIZON), len(traj))
    outside = d23[:-1] > rho
    rise = np.where(outside, np.diff(d23, axis=0), -np.inf)
    return {
        "max_d12": float(d12.max()),
        "max_d23_after": float(d23[t >= T].max()),
        "worst_rise": float(rise.max()),
        "T": T,
    }


def invariance_claims(quick: bool) -> list[Claim]:
    """The distance bound kept during the evolution: the computation (sympy) and simulated
    runs of the printed scenario (simulation, at most passed).

    Parameters
    ----------
    quick : bool
        Fewer simulated runs.

    Returns
    -------
    list of Claim
    """
    ok, T = distance_invariance()
    sim = simulate_distances(runs=24 if quick else 200, steps=400 if quick else 1600)
    rho = float(RHO)
    sim_ok = sim["max_d12"] <= rho and sim["max_d23_after"] <= rho and sim["worst_rise"] <= 1e-9
    return [
        Claim(
            "Section 6: v_max = rho/2 keeps the distance bound",
            "input:bound",
            f"{Q_VMAX}: for |x_j - x_i| >= rho and |v_i|, |v_j| <= v_max = rho/2, "
            "d|x_j - x_i|/dt <= 2 v_max - rho = 0 (pairs (1, 2), (2, 3); x_2' = v_2), so "
            "|x_j - x_i| <= rho stays true once true",
            "sympy",
            Status.from_fuzzy(ok),
            f"pair (2, 3) starts outside (errata §11) and is inside from T = {T} "
            f"~ {float(T):.4f} on",
        ),
        Claim(
            "Section 6: distances along simulated runs",
            "input:bound",
            f"{Q_VMAX}: from the printed states with v_2 = (-1,-4) and admissible inputs of "
            "agents 1, 3 (fleeing, random feedbacks, random constants), |x_2 - x_1| <= rho on "
            "[0, 2], |x_2 - x_3| does not increase while > rho and is <= rho from T on",
            "simulation",
            Status.from_fuzzy(sim_ok, sampled=True),
            f"max |x_2 - x_1| = {sim['max_d12']:.4f}, max |x_2 - x_3| on [T, 2] = "
            f"{sim['max_d23_after']:.4f}, largest rise outside B(rho) = {sim['worst_rise']:.2e}",
            expected=Status.PASSED,
        ),
    ]


def bounds_claim(spec: Spec) -> Claim:
    """M = rho, L1 = L2 = 1 for every f_i, certified by the bound-and-Lipschitz calculus.

    Parameters
    ----------
    spec : Spec
        ``examples/paper_section6.toml``.

    Returns
    -------
    Claim
        Proved when every agent's certified constants are <= (rho, 1, 1), decided exactly.
    """
    declared = {"M": RHO, "L1": F(1), "L2": F(1)}
    parts, ok = [], True
    for i, ag in spec.agents.items():
        cb = certify_bounds(ag.dynamics, i, ag.neighbors)
        ok &= all(cb.proves(k, v) for k, v in declared.items())
        parts.append(f"agent {i}: M = {cb.M}, L1 = {cb.L1}, L2 = {cb.L2}")
    return Claim(
        "Section 6: M = rho, L1 = L2 = 1",
        "dynamics:bound",
        '"Hence we obtain the dynamics bounds and Lipschitz constants M := rho, L_1 := 1 and '
        'L_2 := 1 for all agents": (dynamics:bound), (dynamics:bound1), (dynamics:bound2) '
        "hold globally for every f_i of examples/paper_section6.toml",
        "calculus",
        Status.from_fuzzy(ok),
        "; ".join(parts) + " (symabs.rigorous.calculus.certify_bounds, exact)",
    )


def network_claim(spec: Spec) -> Claim:
    """N_max = 1 for the printed neighbour sets (and the spec's graph is the printed one)."""
    g = network(spec)
    nm = n_max(g)
    printed = max(len(v) for v in PRINTED_NEIGHBORS.values())
    same = {i: tuple(sorted(g.predecessors(i))) for i in g} == {
        i: tuple(sorted(v)) for i, v in PRINTED_NEIGHBORS.items()
    }
    return Claim(
        "Section 6: N_max = 1",
        "deltat:interval2",
        '"(notice also that N_max=1)" for "N_1={2}, N_2=empty, N_3={2}, N_4={3}"',
        "exact",
        Status.from_fuzzy(nm == printed == 1 and same),
        f"N_max = {nm} (symabs.model.neighbors.n_max); the largest printed |N_i| = {printed}",
    )


def agent2_claims() -> list[Claim]:
    """Agent 2's printed motion: an admissible input, and inside the workspace on [0, 2].

    x_2(t) = x_2(0) + t v_2 is affine and the workspace a box (convex), so the segment lies
    in it iff both ends do; decided exactly.

    Returns
    -------
    list of Claim
    """
    v2sq = _sq(PRINTED_V2)
    ends = [
        tuple(F(x) + t * F(v) for x, v in zip(PRINTED_INITIAL["2"], PRINTED_V2, strict=True))
        for t in (F(0), HORIZON)
    ]
    inside = all(lo <= x <= hi for p in ends for x, (lo, hi) in zip(p, WORKSPACE, strict=True))
    quote = (
        '"agent 2, which is unaffected by the coupled constraints has constant velocity '
        'v_2=(-1,-4)"'
    )
    return [
        Claim(
            "Section 6: v_2 is an admissible input",
            "input:bound",
            f"{quote}: |v_2| <= v_max = rho/2 = 5",
            "exact",
            Status.from_fuzzy(v2sq <= VMAX * VMAX),
            f"|v_2|^2 = {v2sq} <= v_max^2 = {VMAX * VMAX} (|v_2| = sqrt(17) > lambda_low v_max "
            "= 2: its motion is not a run of TS_2, see the errata's Note)",
        ),
        Claim(
            "Section 6: agent 2 stays in the workspace on [0, 2]",
            "cell:decomposition",
            f"{quote} over the time interval [0,2]: x_2(t) in [-10,10]x[-10,10] for t in [0, 2]",
            "exact",
            Status.from_fuzzy(inside),
            f"x_2(0) = {_pt(ends[0])}, x_2(2) = {_pt(ends[1])} (affine path in a convex box)",
        ),
    ]


def grid_claim(spec: Spec) -> Claim:
    """The squares of the partition: the coarsest square grid of diameter <= d_max = 9/14."""
    D = design(spec)
    c = D.grid.counts
    side = [(hi - lo) / n for (lo, hi), n in zip(WORKSPACE, c, strict=True)]
    fits = 2 * side[0] ** 2 <= D.dmax**2
    coarser = 2 * ((WORKSPACE[0][1] - WORKSPACE[0][0]) / (c[0] - 1)) ** 2 > D.dmax**2
    ok = c[0] == c[1] and fits and coarser
    return Claim(
        "Section 6: the partition into squares",
        "dmax:dfn",
        '"We partition the workspace [-10,10]x[-10,10] into squares" of diameter <= d_max = '
        "9/14 (the maximum acceptable value): the coarsest such grid",
        "exact",
        Status.from_fuzzy(ok),
        f"grid {c[0]} x {c[1]}, side {side[0]}, diameter^2 = {2 * side[0] ** 2} <= "
        f"d_max^2 = {D.dmax**2}; {c[0] - 1} per axis would give {2 * (20 / F(c[0] - 1)) ** 2}",
    )


Q_FIGURE = (
    '"The sampled trajectory of agent 2 is visualized with the circles in the figure below, and '
    "the blue, magenta cells indicate the union of agent's 3 and 1 reachable cells over the "
    'time interval, respectively, given the trajectory of 2" (the figure is missing from the '
    "source, errata §12)"
)


def figure_reach(spec: Spec, agents: tuple[str, ...] = ("1", "3")) -> dict[str, object]:
    """Reachable cells of TS_i (agents depending on agent 2 only) given agent 2's cells.

    The steps are those of ``symabs run``: K = floor(horizon / dt) steps of dt, agent 2 in the
    cell of x_2(k dt) at step k, each agent starting in the cell of its initial state.

    Returns
    -------
    dict
        ``K``, and per agent ``per_step`` (cells at each step), ``union`` and ``dropped``.
    """
    from symabs.apps.reach import reachable
    from symabs.engine.transys import AgentAbstraction

    D = design(spec)
    K = max(1, math.floor(spec.scenario.horizon / D.dt))
    x2 = [
        np.array(
            [float(x + k * D.dt * v) for x, v in zip(PRINTED_INITIAL["2"], PRINTED_V2, strict=True)]
        )
        for k in range(K + 1)
    ]
    known = {"2": D.grid.cell_of(np.stack(x2)).tolist()}
    out: dict[str, object] = {"K": K, "dt": D.dt}
    for i in agents:
        ab = AgentAbstraction(D, i)
        start = D.grid.cell_of(np.array([float(x) for x in PRINTED_INITIAL[i]])).tolist()
        r = reachable(ab, start, known, K)
        out[i] = {
            "per_step": [len(s) for s in r.steps],
            "union": len(r.union),
            "dropped": r.dropped,
        }
    return out


def figure_claims(spec: Spec, quick: bool) -> list[Claim]:
    """What symabs reproduces of the (missing) figure of Section 6.

    Parameters
    ----------
    spec : Spec
        ``examples/paper_section6.toml``.
    quick : bool
        Agents 1 and 3 only; ``False`` adds the whole ``symabs run`` scenario (agent 4 given
        agent 3's realised discrete trajectory, and the closed loop).

    Returns
    -------
    list of Claim
    """
    r = figure_reach(spec)
    K, dt = r["K"], r["dt"]
    ok = all(min(r[i]["per_step"]) > 0 and r[i]["dropped"] == 0 for i in ("1", "3"))
    out = [
        Claim(
            "Section 6 figure: reachable cells of agents 1 and 3",
            "individual:ts",
            f"{Q_FIGURE}: TS_1 and TS_3 given agent 2's sampled cells have successors at every "
            f"step of [0, K dt], K = floor(2/dt) = {K}, and none outside the workspace",
            "exact",
            Status.from_fuzzy(ok),
            f"union of reachable cells: agent 1 {r['1']['union']}, agent 3 {r['3']['union']}; "
            f"per step agent 1 {r['1']['per_step']}, agent 3 {r['3']['per_step']}; "
            f"{K} steps of dt = {dt} cover [0, {K * dt}] of [0, 2]; agent 2's path is not a run "
            "of TS_2 (errata Note), so these are cells of the abstractions given its cells",
        )
    ]
    if not quick:
        out.append(_closed_loop_claim(spec))
    return out


def _closed_loop_claim(spec: Spec) -> Claim:
    """The rest of ``symabs run``: agent 4 given agent 3's realised plan, and the closed loop."""
    from symabs.apps.reach import run_scenario
    from symabs.engine.transys import AgentAbstraction

    D = design(spec)
    res = run_scenario(D, {i: AgentAbstraction(D, i) for i in D.spec.agents}).to_json()
    cl, vmax = res["closed_loop"], float(spec.bounds.vmax)
    ok = (
        res["plan_landed"] and cl["all_landed"] and all(v <= vmax for v in cl["max_abs_v"].values())
    )
    return Claim(
        "Section 6 figure: agent 4 and the closed loop",
        "discrete:transitions:result",
        '"given the trajectory of 2 and selecting the discrete trajectory of 3 which is depicted '
        "with the red cells in the figure, we obtain with yellow the corresponding reachable "
        "cells of agent 4\": agent 3's chosen cells are realised in closed loop, then TS_4 "
        "reaches cells at every step; every simulated agent lands in its cell with |v_i| <= v_max",
        "simulation",
        Status.from_fuzzy(ok, sampled=True),
        f"reachable cells {res['reachable_cells']}; agent 3's cells (the red cells) "
        f"{res['plan_cells']}, landed: {res['plan_landed']}; "
        f"closed loop max |v_i| = { {i: round(v, 4) for i, v in cl['max_abs_v'].items()} }",
        expected=Status.PASSED,
    )


def _lambda_high_one(spec: Spec):
    """``hyp.lambdas`` of ``symabs verify`` for the paper's lambda_high = 1 (zeta:and:lambdas).

    Without the workspace, verify skips the (here irrelevant, and slow) ``agent.i.workspace``
    obligations; the hypotheses are the same.
    """
    paper = dataclasses.replace(
        spec,
        design=dataclasses.replace(spec.design, lambda_high=F(1)),
        system=dataclasses.replace(spec.system, workspace=None),
        scenario=None,
    )
    cp = verify(paper, falsify=False)
    return next(o for o in cp.obligations if o.id == "hyp.lambdas")


def _design_claims(spec: Spec) -> list[Claim]:
    """The claims on the printed formulas and the parameter choice (Theorem 5.5)."""
    applies = theorem_5_5_applies(network(spec), 2)
    tb = TheoremBounds.build(F(10), F(1), F(1), F(5), 1, 2, F(2, 5), F(1), None, zero_dev=True)
    nums = tb.dt_cap == F(3, 7) and tb.dt_cap / 2 == F(3, 14) and tb.dmax_sup(F(3, 14)) == F(9, 14)
    lam_obl = _lambda_high_one(spec)
    cert = verify(spec)
    return [
        Claim(
            "Section 6: Theorem 5.5 applies for m = 2",
            "discretizations:for:planning:zero:dev",
            '"By selecting the degree of decentralization m=2, it follows that the conditions of '
            'Theorem 5.5 are satisfied": N_i^3 is empty for every agent of Section 6',
            "exact",
            Status.from_fuzzy(applies),
        ),
        Claim(
            "Section 6: printed formulas",
            "deltat:interval2",
            "dt < (1-l)/(1+l), d_max <= min{(1-l) dt rho/(1+2dt), ((1-l)dt-(1+l)dt^2) rho}, and "
            "(1-l)^2 rho/(4(1+l)) at dt = (1-l)/(2(1+l))",
            "sympy",
            Status.from_fuzzy(printed_formulas()),
        ),
        Claim(
            "Section 6: dt = 3/14, d_max = 9/14",
            "dmax:interval2",
            '"we pick lambda_low=0.4, rho=10 and evaluate the corresponding value of dt above and '
            "the maximum acceptable value for the diameter d_max\": with the paper's lambda_high "
            "= 1, sup dt = 3/7, dt = 3/14 and sup d_max(3/14) = 9/14",
            "exact",
            Status.from_fuzzy(nums),
        ),
        Claim(
            "Section 6: lambda_high = 1",
            "zeta:and:lambdas",
            '"By choosing the constant lambda_high=1 in (zeta:and:lambdas)": the paper\'s choice '
            "satisfies 0 <= lambda_low <= lambda_high < 1",
            "exact",
            lam_obl.status,
            lam_obl.margin or "",
            expected=Status.REFUTED,
            counterexample=lam_obl.counterexample,
        ),
        Claim(
            "Section 6 with lambda_high = 9/10",
            "discretizations:for:planning:zero:dev",
            "examples/paper_section6.toml: symabs verify proves every obligation and the "
            "falsifier passes",
            "exact",
            certificate_status(cert),
            f"{cert.to_json()['summary']}; the weakest obligation status (the falsifier can "
            "only pass)",
            expected=Status.PASSED,
        ),
    ]


def obligations(quick: bool = True) -> list[Claim]:
    """Every claim of Section 6 (see the module docstring)."""
    spec = load_spec(SECTION6)
    return [
        *_design_claims(spec),
        scenario_claim(spec),
        network_claim(spec),
        bounds_claim(spec),
        *initial_distance_claims(),
        saturation_regime(spec),
        *invariance_claims(quick),
        *agent2_claims(),
        grid_claim(spec),
        *figure_claims(spec, quick),
    ]
