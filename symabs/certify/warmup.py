"""``symabs warmup`` (:func:`compile_kernels`): compile and cache the numba kernels a verify
calls and the closed loop's (what ``symabs run`` calls besides), once per machine.  Until
then a verify with a finite time budget runs on the numpy path
(:func:`symabs.certify.workspace_check.kernel_choice`: the same values bit for bit) rather
than compile inside its budget (review of issue 24: 28.7 CPU s against a 6 s budget)."""

from __future__ import annotations

from collections.abc import Callable

__all__ = ["compile_kernels", "WARMUP_SPEC"]


#: A small spec whose verify runs every compiled kernel a verify calls (the review's
#: ``cold_compile_net9.toml``: about 25 CPU s to compile them cold, 0.7 s warm).
WARMUP_SPEC = """
[system]
dimension = 1
workspace = [[0, 1]]
[agents]
a0 = { neighbors = ["a2", "a3"], dynamics = "0" }
a1 = { neighbors = ["a6"], dynamics = "0.4*sat(xa6 - xa1, 1)" }
a2 = { neighbors = ["a4", "a5", "a6"], dynamics = "0.5" }
a3 = { neighbors = ["a2"], dynamics = "0.4*sat(xa3 - xa2, 1)" }
a4 = { neighbors = ["a1", "a2"], dynamics = "-0.5" }
a5 = { neighbors = ["a3", "a6"], dynamics = "0.4*tanh(xa3 - xa5) + 0.4*tanh(xa6 - xa5)" }
a6 = { neighbors = ["a3", "a4"], dynamics = "0.4*sat(xa6 - xa3, 1) + 0.4*sat(xa6 - xa4, 1)" }
[bounds]
M = 4
L1 = 2
L2 = 3
vmax = 1
[design]
m = 1
lambda_low = "2/5"
lambda_high = "9/10"
zeta = "theorem"
cbar = "1/2"
"""


def compile_kernels(progress: Callable[[str], None] | None = None, tick: float = 5.0) -> list[str]:
    """Compile and cache the kernels a verify calls
    (:data:`symabs.rigorous.compiled.cache_index.KERNELS`) by verifying :data:`WARMUP_SPEC`
    without a budget, and the closed loop's dense RK4
    (:func:`symabs.rigorous.compiled.rk4.warm_up`; together
    :data:`~symabs.rigorous.compiled.cache_index.WARMUP_KERNELS`); ``progress`` hears a line
    at the start and every ``tick`` seconds while it runs.
    Returns the kernels still not cached (empty: done).

    Raises
    ------
    SpecError
        naming ``SYMABS_CACHE_DIR`` when nothing can be cached there (the rule it breaks).
    """
    import threading
    import time

    from ..core.signing import user_key
    from ..rigorous.compiled import cache_index as sc
    from ..rigorous.compiled.rk4 import available, warm_up
    from ..spec.parse import parse_spec
    from .verify import verify

    say = progress or (lambda _text: None)
    if not available():
        say("nothing to compile: numba is not installed, or SYMABS_KERNEL=numpy")
        return []
    if sc.unusable_reason() is not None:
        user_key()  # raises its SpecError: SYMABS_CACHE_DIR and the rule it breaks
    todo = sc.uncached(sc.WARMUP_KERNELS)
    if not todo:
        say(f"already compiled and cached: {', '.join(sc.WARMUP_KERNELS)}")
        return []
    say(f"compiling {', '.join(todo)} (about {sc.COMPILE_SECONDS:g} CPU s, once per machine)")
    done = threading.Event()
    t0 = time.perf_counter()

    def ticker() -> None:
        while not done.wait(tick):
            say(f"still compiling ({time.perf_counter() - t0:.0f} s)")

    th = threading.Thread(target=ticker, daemon=True)
    th.start()
    try:
        verify(parse_spec(WARMUP_SPEC, source="<warmup>"), time_budget=None, by_class=True)
        warm_up()  # the closed loop's dense RK4 (and the validated RK4 again: loaded)
    finally:
        done.set()
        th.join()
    left = sc.uncached(sc.WARMUP_KERNELS)
    say(f"compiled and cached in {time.perf_counter() - t0:.1f} s" if not left else "")
    return left
