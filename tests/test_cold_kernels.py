"""A cold numba cache under a finite verify budget (review of issue 24, review/cold_spec.sh:
28.7 CPU s against the 6 s budget and no progress line, compiling inside the workspace check).
Before calling a compiled kernel under a finite budget, the run asks the signed cache whether
its machine code is cached (:func:`symabs.rigorous.compiled.cache_index.name_cached`, read without importing numba); if not,
and the time left is below the compile-time estimate, the run uses the numpy path (the same
values bit for bit) and says so in one progress line; an unsafe ``SYMABS_CACHE_DIR`` says why
nothing is cached; ``symabs warmup`` compiles them."""

from __future__ import annotations

import json
import os

import pytest
from inprocess import cli

pytest.importorskip("numba")

from symabs.certify import workspace_check as wc  # noqa: E402
from symabs.certify.budget import Clock  # noqa: E402
from symabs.certify.warmup import WARMUP_SPEC  # noqa: E402
from symabs.core import signing  # noqa: E402
from symabs.rigorous.compiled import cache_index as ci  # noqa: E402
from symabs.rigorous.compiled import signed_cache as sc  # noqa: E402


@pytest.fixture
def fresh(tmp_path, monkeypatch):
    monkeypatch.setenv("SYMABS_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.delenv("SYMABS_KERNEL", raising=False)
    monkeypatch.setattr(signing, "_KEYS", {})
    monkeypatch.setattr(wc, "_SAID", set())
    return tmp_path


def test_is_cached_reads_the_signed_index(fresh) -> None:
    @sc.signed_jit()
    def twice(x):
        return 2 * x

    assert not sc.is_cached(twice)
    assert twice(3) == 6  # compiled, saved, recorded in the signed index
    assert sc.is_cached(twice)
    index = twice._cache._cache_file._index_path  # numba's index file of the function
    with open(index, "ab") as f:
        f.write(b"planted")  # changed after it was recorded: numba would not load it
    assert not sc.is_cached(twice)


def test_a_short_budget_on_a_cold_cache_uses_numpy(fresh, monkeypatch) -> None:
    monkeypatch.setattr(ci, "uncached", lambda names=ci.KERNELS: list(names))
    said: list[str] = []
    clock = Clock(6.0, said.append)
    with wc.kernel_choice(clock) as numpy_path:
        assert numpy_path and os.environ["SYMABS_KERNEL"] == "numpy"
    assert "SYMABS_KERNEL" not in os.environ  # restored after the block
    with wc.kernel_choice(clock) as again:  # decided once per run, said once
        assert again
    assert said == [wc.NUMPY_FOR_RUN]
    unbounded: list[str] = []
    with wc.kernel_choice(Clock(None, unbounded.append)) as numpy_path:
        assert not numpy_path and "SYMABS_KERNEL" not in os.environ
    assert len(unbounded) == 1 and unbounded[0].startswith("compiling the numba kernels")


def test_without_a_budget_or_a_listener_the_index_is_not_read(fresh, monkeypatch) -> None:
    """``run``'s verify (no budget, no progress line): the decision is the compiled path and
    nothing is said, on a cold cache as on a warm one, so the signed index is not read (a
    1.1 MB index took 20-30 ms per read on the project's machine: issue 27 item 3)."""
    asked: list[tuple] = []
    monkeypatch.setattr(ci, "uncached", lambda names=ci.KERNELS: asked.append(names) or [*names])
    with wc.kernel_choice(Clock(None)) as numpy_path:
        assert not numpy_path and "SYMABS_KERNEL" not in os.environ
    assert asked == []
    said: list[str] = []  # with a listener the same cold cache is read, and said
    with wc.kernel_choice(Clock(None, said.append)) as numpy_path:
        assert not numpy_path
    assert len(asked) == 1 and said[0].startswith("compiling the numba kernels")
    with wc.kernel_choice(Clock(6.0)) as numpy_path:  # a short budget: read, and numpy
        assert numpy_path
    assert len(asked) == 2


def test_an_unsafe_cache_says_why(fresh, monkeypatch) -> None:
    d = fresh / "open"
    d.mkdir()
    os.chmod(d, 0o777)
    monkeypatch.setenv("SYMABS_CACHE_DIR", str(d))
    said: list[str] = []
    with wc.kernel_choice(Clock(6.0, said.append)) as numpy_path:
        assert numpy_path
    assert len(said) == 1 and "every run compiles the kernels again" in said[0]
    assert "SYMABS_CACHE_DIR" in said[0] and "writable by group or others" in said[0]
    code, _, err = cli("warmup")
    assert code == 2 and err.startswith("symabs warmup: error: SYMABS_CACHE_DIR"), err


def test_verify_on_a_cold_cache_fits_its_budget(fresh) -> None:
    """The review's spec, a fresh cache, the default budget (6 CPU s): every obligation
    decided (before: 11 unknown, the budget spent compiling), the numpy line on stderr."""
    spec = fresh / "net9.toml"
    spec.write_text(WARMUP_SPEC)
    code, out, err = cli("verify", str(spec), "--by-class", "--json")
    assert code == 1, err  # agent a6's workspace is refuted (as per agent)
    assert json.loads(out)["summary"]["unknown"] == 0
    assert wc.NUMPY_FOR_RUN in err


def test_warmup_compiles_what_run_calls(fresh, monkeypatch) -> None:
    """``symabs warmup`` compiles a verify's kernels and the closed loop's dense RK4
    (WARMUP_KERNELS; measured: a first ``symabs run`` after a warmup of the verify kernels
    alone compiled dense_rk4 for 4 s more), and reports what is still not cached."""
    from symabs.certify import verify as verify_mod
    from symabs.certify.warmup import compile_kernels
    from symabs.rigorous.compiled import rk4

    assert "kernels.dense_rk4" in ci.WARMUP_KERNELS and set(ci.KERNELS) < set(ci.WARMUP_KERNELS)
    calls: list[str] = []
    cached: set[str] = set()
    monkeypatch.setattr(
        ci, "uncached", lambda names=ci.KERNELS: [n for n in names if n not in cached]
    )

    def fake_verify(*_a, **_k):
        calls.append("verify")
        cached.add("kernels.validated_range")

    def fake_warm_up():
        calls.append("warm_up")
        cached.add("kernels.dense_rk4")
        return 0.0

    monkeypatch.setattr(verify_mod, "verify", fake_verify)
    monkeypatch.setattr(rk4, "warm_up", fake_warm_up)
    said: list[str] = []
    assert compile_kernels(said.append) == []
    assert calls == ["verify", "warm_up"]
    assert "kernels.dense_rk4" in said[0] and said[-1].startswith("compiled and cached")
    said.clear()
    assert compile_kernels(said.append) == [] and said[0].startswith("already compiled")
