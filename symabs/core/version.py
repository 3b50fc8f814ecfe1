"""The package version, single-sourced: ``pyproject.toml`` through :mod:`importlib.metadata`.

Examples
--------
>>> import symabs
>>> package_version() == symabs.__version__
True
"""

from __future__ import annotations

__all__ = ["package_version", "code_fingerprint"]


def package_version() -> str:
    """The installed distribution's version (``0+unknown`` for a tree never installed)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("symabs")
    except PackageNotFoundError:
        return "0+unknown"


_FINGERPRINT: list[str] = []


def code_fingerprint() -> str:
    """The installed package's version and a sha256 of its Python sources (their paths and
    bytes, in sorted order), computed once per process: two processes with the same
    fingerprint run the same symabs, an editable install's edits included (a store build
    compares its workers' with the client's, :mod:`symabs.engine.store`).

    Examples
    --------
    >>> code_fingerprint() == code_fingerprint() and code_fingerprint().count("+") >= 1
    True
    """
    if not _FINGERPRINT:
        import hashlib
        from pathlib import Path

        root = Path(__file__).resolve().parent.parent
        h = hashlib.sha256()
        for path in sorted(root.rglob("*.py")):
            h.update(path.relative_to(root).as_posix().encode() + b"\0")
            h.update(path.read_bytes() + b"\0")
        _FINGERPRINT.append(f"{package_version()}+sha256:{h.hexdigest()[:16]}")
    return _FINGERPRINT[0]
