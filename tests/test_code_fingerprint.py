"""The code fingerprint a store build compares between its client and its workers
(:func:`symabs.core.version.code_fingerprint`): the package's version and sources, and the
versions that can change a stored float (Python, numpy, numba, llvmlite, mpmath), so a
worker on another numba is refused like one on other sources."""

from __future__ import annotations

import platform
from importlib.metadata import version

import pytest

from symabs.core import version as v


@pytest.fixture
def fresh(monkeypatch):
    monkeypatch.setattr(v, "_FINGERPRINT", [])
    return monkeypatch


def test_the_fingerprint_names_the_arithmetic_it_runs_on(fresh) -> None:
    got = v.code_fingerprint()
    assert got.startswith(v.package_version() + "+sha256:")
    assert f"+cpython-{platform.python_version()}" in got or "+pypy-" in got
    for name in v.FLOAT_DEPENDENCIES:
        assert f"+{name}-{version(name)}" in got


def test_another_numba_is_another_fingerprint(fresh) -> None:
    before = v.code_fingerprint()
    real = v._version_of
    fresh.setattr(v, "_version_of", lambda name: "0.0" if name == "numba" else real(name))
    fresh.setattr(v, "_FINGERPRINT", [])
    after = v.code_fingerprint()
    assert after != before and "+numba-0.0+" in after
    assert after.replace("+numba-0.0+", "+numba-" + version("numba") + "+") == before


def test_a_missing_distribution_is_a_dash(fresh) -> None:
    assert v._version_of("no-such-distribution-symabs") == "-"
