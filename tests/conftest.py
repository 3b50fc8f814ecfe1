from __future__ import annotations

import pytest
from hypothesis import settings
from support import EXAMPLES

settings.register_profile("symabs", deadline=None, max_examples=25, derandomize=True)
settings.load_profile("symabs")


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
