"""The package version, single-sourced: ``pyproject.toml`` through :mod:`importlib.metadata`.

Examples
--------
>>> import symabs
>>> package_version() == symabs.__version__
True
"""

from __future__ import annotations

__all__ = ["package_version"]


def package_version() -> str:
    """The installed distribution's version (``0+unknown`` for a tree never installed)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("symabs")
    except PackageNotFoundError:
        return "0+unknown"
