"""CPU per trial step of agent 4's compiled validated RK4, variants of the kernel source
alternated in one process (issue 27 item 1; not a test: the machine is shared and noisy).

``python benchmarks/trial_step.py [--n 100000] [--rounds 3] [--against REV] [--compare]``

A fixed random sample of agent 4's orbit representatives (``tiers.representatives``, seed
7) is integrated by ``OffsetIntegrator.integrate(rep, tiers=((2, 1, 0, 6),))`` (the first
tier, then the tight tier for what it leaves) with each variant's straight-line module in
turn; per variant and round, one JSON line: process CPU and wall of the kernel calls
(``compiled.rk4.run``) per trial step, the trial steps, and ``machine_py_loop_1e6_s``; the
order of the variants is reversed every other round (A B, B A, ...).

A variant is the source text of ``symabs/rigorous/compiled/kernels.py`` at a git revision
(``--against REV``, e.g. ``main``; or a file) or in this checkout (``HEAD``: the working
tree), made into a module with the unrolled tape of ``tapes.along_source``/``field_source``
at the same revision (this checkout's for a file, REV's for ``FILE@REV``) appended, as
``tapes.module_source`` does, and loaded through the tape cache (numba compiles each
variant once per machine; time a variant only once it is cached: code compiled in the
timing process measured 3-17 % slower than the same code loaded from the cache).  With
``--compare`` the variants' results (X, eps, accepted steps, trials) on the sample are
compared bit for bit (``np.array_equal`` of the ``.view(np.int64)``) for every tier of
``offset_integrator.COARSE`` and the tight tier.
"""

from __future__ import annotations

import argparse
import hashlib
import importlib.util
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))


def kernels_text(rev: str) -> str:
    """kernels.py at ``rev`` (``HEAD``: this working tree's file; a path: that file)."""
    path = "symabs/rigorous/compiled/kernels.py"
    if Path(rev.split("@")[0]).is_file():  # a kernels.py elsewhere (FILE or FILE@REV)
        return Path(rev.split("@")[0]).read_text()
    if rev == "HEAD":
        return (ROOT / path).read_text()
    return subprocess.run(
        ["git", "-C", str(ROOT), "show", f"{rev}:{path}"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout


def generator(rev: str):
    """``symabs.rigorous.compiled.tapes`` at ``rev`` (this checkout's for ``HEAD`` or a path)."""
    from symabs.rigorous.compiled import tapes

    if "@" in rev:  # FILE@REV: the generator at REV
        rev = rev.rsplit("@", 1)[1]
    if rev == "HEAD" or Path(rev).is_file():
        return tapes
    name = f"symabs.rigorous.compiled._tapes_at_{hashlib.sha256(rev.encode()).hexdigest()[:8]}"
    if name not in sys.modules:
        text = subprocess.run(
            ["git", "-C", str(ROOT), "show", f"{rev}:symabs/rigorous/compiled/tapes.py"],
            capture_output=True, text=True, check=True,
        ).stdout  # fmt: skip
        path = Path(tempfile.mkdtemp()) / f"{name.rsplit('.', 1)[1]}.py"
        path.write_text(text)
        spec = importlib.util.spec_from_file_location(name, path)
        mod = importlib.util.module_from_spec(spec)
        sys.modules[name] = mod
        spec.loader.exec_module(mod)
    return sys.modules[name]


def variant_module(prog, text: str, rev: str = "HEAD"):
    """The straight-line module of ``prog`` with the driver and helpers of ``text`` and the
    unrolled tape of the generator at ``rev``."""
    tapes = generator(rev)

    text = text.replace(
        "from .signed_cache import", "from symabs.rigorous.compiled.signed_cache import"
    )
    src = (
        text
        + "\n\n# ---- the unrolled tape (symabs.rigorous.compiled.tapes)\n"
        + tapes.along_source(prog)
        + "\n"
        + tapes.field_source(prog)
        + "\n"
        + tapes.field_source(prog, branches=True)
    )
    import numba

    name = (
        "symabs_asmvar_"
        + hashlib.sha256(src.encode() + numba.__version__.encode()).hexdigest()[:20]
    )
    if name in sys.modules:
        return sys.modules[name]
    from symabs.rigorous.compiled.tapes import _cache_dir

    where = _cache_dir()
    assert where is not None, "no usable tape cache directory"
    path = where / f"{name}.py"
    if not path.exists() or path.read_text() != src:
        path.write_text(src)
    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    spec.loader.exec_module(mod)
    return mod


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=100_000)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--against", action="append", default=[])
    ap.add_argument("--compare", action="store_true")
    a = ap.parse_args()
    from run import machine_speed
    from tiers import representatives

    from symabs.engine.offset_integrator import COARSE
    from symabs.engine.transys import AgentAbstraction
    from symabs.rigorous.compiled import rk4 as crk4
    from symabs.spec.parse import load_spec
    from symabs.theory.design import design

    D = design(load_spec(ROOT / "examples" / "paper_section6.toml"))
    oi = AgentAbstraction(D, "4").integrator
    prog = oi.program
    rep = representatives(oi, D.grid.counts, a.n)
    revs = a.against + ["HEAD"]
    crk4.warm_up()  # the compiled path from the first call on (rk4.run's rule)
    mods = {}
    for rev in revs:
        t0 = time.perf_counter()
        mods[rev] = variant_module(prog, kernels_text(rev), rev)
        crk4._TAPES[id(prog)] = (prog, mods[rev])
        oi.integrate(rep[:2000], tiers=((2, 1, 0, 6),))  # compile or load outside the timing
        print(
            json.dumps({"variant": rev, "load_or_compile_s": round(time.perf_counter() - t0, 1)}),
            flush=True,
        )

    acc = {"cpu": 0.0, "wall": 0.0, "trials": 0}
    per: dict[str, list[float]] = {rev: [] for rev in revs}
    real_run = crk4.run

    def timed(*args, **kw):
        c0, w0 = time.process_time(), time.perf_counter()
        got = real_run(*args, **kw)
        acc["cpu"] += time.process_time() - c0
        acc["wall"] += time.perf_counter() - w0
        acc["trials"] += got[3]
        return got

    crk4.run = timed
    try:
        for rnd in range(a.rounds):
            for rev in revs if rnd % 2 == 0 else revs[::-1]:  # A B, B A, ...
                crk4._TAPES[id(prog)] = (prog, mods[rev])
                acc.update(cpu=0.0, wall=0.0, trials=0)
                oi.integrate(rep, tiers=((2, 1, 0, 6),))
                loop = machine_speed()
                per[rev].append(acc["cpu"] / acc["trials"] * 1e6)
                print(
                    json.dumps(
                        {
                            "case": "trial_step",
                            "variant": rev,
                            "round": rnd,
                            "patterns": len(rep),
                            "trials": acc["trials"],
                            "cpu_s": round(acc["cpu"], 3),
                            "cpu_us_per_trial": round(acc["cpu"] / acc["trials"] * 1e6, 4),
                            "wall_us_per_trial": round(acc["wall"] / acc["trials"] * 1e6, 4),
                            "machine_py_loop_1e6_s": loop,
                        }
                    ),
                    flush=True,
                )
    finally:
        crk4.run = real_run
    if a.rounds and len(revs) > 1:
        first, last = per[revs[0]], per["HEAD"]
        ok = all(h <= 0.95 * f for f, h in zip(first, last, strict=True))
        print(json.dumps({
            "case": "trial_step", "against": revs[0], "rounds": a.rounds,
            "cpu_us_per_trial": {rev: [round(x, 4) for x in v] for rev, v in per.items()},
            "ratio": round(sum(last) / sum(first), 3),
            "target": f"HEAD at least 5 % less CPU per trial step than {revs[0]} in every "
            "round: " + ("met" if ok else "NOT met"),
        }), flush=True)  # fmt: skip
    if a.compare:
        compare(oi, rep, mods, revs, COARSE, prog, crk4)


def compare(oi, rep, mods, revs, coarse, prog, crk4) -> None:
    """Every variant's (X, eps, accepted steps, trials) equal bit for bit (as int64 views) on
    every tier of ``coarse`` and the tight tier, each integrating the whole sample."""
    from symabs.engine.offset_integrator import TIGHT_SUBINTERVALS, TIGHT_TOL
    from symabs.rigorous.integrate import validated_rk4

    X0, x0_err = oi.start(rep)
    for tier in [*coarse, (oi.steps, TIGHT_SUBINTERVALS, 20)]:
        steps, m, depth, events = (*tier, 0)[:4]
        got = {}
        for rev in revs:
            crk4._TAPES[id(prog)] = (prog, mods[rev])
            r = validated_rk4(oi.field, X0, oi.dt, steps, oi.L_F, x0_err=x0_err, tol=TIGHT_TOL,
                              max_depth=depth, subintervals=m, events=events)  # fmt: skip
            got[rev] = (r.X, r.eps, r.steps, np.array([r.trials]))
        ref = got[revs[0]]
        same = {
            rev: all(
                np.array_equal(np.asarray(x).view(np.int64), np.asarray(y).view(np.int64))
                for x, y in zip(ref, g, strict=True)
            )
            for rev, g in got.items()
        }
        print(json.dumps({"case": "bit_for_bit", "tier": list(tier), "equal": same,
                          "patterns": len(rep), "trials": int(ref[3][0])}), flush=True)  # fmt: skip


if __name__ == "__main__":
    main()
