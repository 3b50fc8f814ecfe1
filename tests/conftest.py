from __future__ import annotations

import pytest
from hypothesis import settings
from support import EXAMPLES

settings.register_profile("symabs", deadline=None, max_examples=25, derandomize=True)
settings.load_profile("symabs")


def _memoize_proof_modules() -> None:
    """Each module of ``proofs/`` is checked once per session (issue 27 item 5): its test
    (``run_module("lemma_3_8")``) and ``symabs prove`` (``run_all``) read the same claims.
    The claims are deterministic (``quick`` mode; seeded sampling), so a second run could
    only repeat them; every caller gets a fresh list of the same claims (assertions unchanged).
    ``run_all`` and the tests' ``from proofs import run_module`` see the memoized function:
    it replaces ``proofs.run_module`` before any test module is imported."""
    import functools

    import proofs

    compute = proofs.run_module

    @functools.cache
    def claims(name: str, quick: bool) -> tuple:
        return tuple(compute(name, quick))

    @functools.wraps(compute)
    def run_module(name: str, quick: bool = True) -> list:
        return list(claims(name, quick))

    proofs.run_module = run_module


_memoize_proof_modules()


@pytest.fixture(scope="session")
def section6():
    from symabs.spec.parse import load_spec

    return load_spec(EXAMPLES / "paper_section6.toml")


@pytest.fixture(scope="session")
def section6_design(section6):
    from symabs.theory.design import design

    return design(section6)


@pytest.fixture(scope="session")
def example22():
    from symabs.spec.parse import load_spec

    return load_spec(EXAMPLES / "paper_example22.toml")


@pytest.fixture(autouse=True)
def _no_client_left_to_collect(request):
    """After a test that connects to a ``--scheduler`` (symabs.core.scheduling.connect): wait
    for the connecting threads, then collect in this thread the ``distributed.Client`` objects
    a failed connection left (its error's context holds the half-made Client).  Left to the
    garbage collector, such a Client's ``__del__`` can run inside the next Client's
    construction, which holds its loop runner's lock, and take that lock again: the thread
    deadlocks, and so does the interpreter's exit (distributed's atexit close); seen once at
    the end of a not-slow run (issue 27 item 5)."""
    yield
    name = request.node.name
    if request.node.module.__name__ != "test_redteam3_scheduler" and not (
        "scheduler" in name or "cluster" in name
    ):
        return
    import gc
    import threading

    for t in [t for t in threading.enumerate() if t.name == "symabs-connect"]:
        t.join(15)
    gc.collect()


@pytest.fixture(scope="session")
def local_cluster():
    """A distributed.LocalCluster on loopback with two worker processes (issue 11)."""
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(
        n_workers=2,
        threads_per_worker=1,
        processes=True,
        host="127.0.0.1",
        dashboard_address=None,
    ) as cluster:
        yield cluster


@pytest.fixture
def saved_figures(monkeypatch):
    """The matplotlib Figures saved while the test runs, in order (``Figure.savefig``
    wrapped, still writing the file): what a command drew, checked by its artists."""
    figure = pytest.importorskip("matplotlib.figure")
    seen: list = []
    original = figure.Figure.savefig

    def spy(self, *a, **k):
        seen.append(self)
        return original(self, *a, **k)

    monkeypatch.setattr(figure.Figure, "savefig", spy)
    return seen


@pytest.fixture(autouse=True)
def _signal_handlers_kept():
    """No test leaves the process's SIGINT or SIGTERM handler changed: a test that does
    fails here, by name, and the handler is put back for the tests after it (round 10: the
    swap_in signal test once failed in a full run because an earlier test of its process had
    left SIGINT ignored; which one was not found)."""
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return
    before = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    yield
    changed = {s: h for s, h in before.items() if signal.getsignal(s) != h}
    for s, h in changed.items():
        signal.signal(s, signal.SIG_DFL if h is None else h)
    assert not changed, (
        "the test left "
        + ", ".join(f"{signal.Signals(s).name}'s handler changed" for s in changed)
        + " (restored now)"
    )
