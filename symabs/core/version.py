"""The package version, single-sourced: ``pyproject.toml`` through :mod:`importlib.metadata`.

Examples
--------
>>> import symabs
>>> package_version() == symabs.__version__
True
"""

from __future__ import annotations

import platform
import sys
from typing import Any

__all__ = ["package_version", "code_fingerprint", "source_fingerprint", "FLOAT_DEPENDENCIES"]


def package_version() -> str:
    """The installed distribution's version (``0+unknown`` for a tree never installed)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("symabs")
    except PackageNotFoundError:
        return "0+unknown"


_FINGERPRINT: list[str] = []


#: The distributions whose versions can change a stored float (numpy's and numba's
#: arithmetic and libm calls, llvmlite's code generation, mpmath's outward-rounded
#: exponential): part of :func:`code_fingerprint`.
FLOAT_DEPENDENCIES = ("numpy", "numba", "llvmlite", "mpmath")


def code_fingerprint() -> str:
    """The installed package's version, a sha256 of its Python sources
    (:func:`source_fingerprint` of the package's directory), the Python version and the
    versions of :data:`FLOAT_DEPENDENCIES` ("-" where one is not installed), read once per
    process, when first asked: two processes with the same fingerprint run the same symabs
    on the same arithmetic, an editable install's edits included (a store build compares
    its workers' with the client's, :mod:`symabs.engine.store`; a worker with another numba
    could store other floats).

    Examples
    --------
    >>> code_fingerprint() == code_fingerprint() and code_fingerprint().count("+") >= 1
    True
    >>> import numpy
    >>> f"+numpy-{numpy.__version__}+" in code_fingerprint()
    True
    """
    if not _FINGERPRINT:
        from pathlib import Path

        digest = source_fingerprint(Path(__file__).resolve().parent.parent)
        deps = "+".join(f"{name}-{_version_of(name)}" for name in FLOAT_DEPENDENCIES)
        python = f"{sys.implementation.name}-{platform.python_version()}"
        _FINGERPRINT.append(f"{package_version()}+sha256:{digest}+{python}+{deps}")
    return _FINGERPRINT[0]


def _version_of(name: str) -> str:
    """An installed distribution's version, "-" when it is not installed."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version(name)
    except PackageNotFoundError:
        return "-"


def source_fingerprint(root: Any) -> str:
    """The first 16 hex digits of a sha256 of the ``*.py`` files under ``root`` (each path
    relative to ``root`` and its bytes, in sorted order); hidden names (an editor's
    ``.#store.py`` lock) and what is not a regular file (a dangling link) are skipped: they
    are never imported."""
    import hashlib
    from pathlib import Path

    root = Path(root)
    h = hashlib.sha256()
    for path in sorted(root.rglob("*.py")):
        rel = path.relative_to(root)
        if any(part.startswith(".") for part in rel.parts) or not path.is_file():
            continue
        h.update(rel.as_posix().encode() + b"\0")
        h.update(path.read_bytes() + b"\0")
    return h.hexdigest()[:16]
