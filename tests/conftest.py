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
