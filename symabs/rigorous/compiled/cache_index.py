"""Whether numba's machine code of a kernel is cached, read without importing numba: the
signed index of :mod:`symabs.rigorous.compiled.signed_cache` (``numba-index.json``, signed
with :func:`symabs.core.signing.user_key`) and numba's file names (``<module>.<function>-
<line>.py<version>.nbi`` under ``numba/<dir>_<sha1 of dir>/`` of the cache directory, as
numba's ``_CacheLocator.get_suitable_cache_subpath`` names them).  A verify asks this before
it would compile a kernel inside its time budget (:func:`symabs.certify.workspace_check.kernel_choice`).
"""

from __future__ import annotations

import hashlib
import json
import os
import sys
from pathlib import Path

from ...core.errors import SpecError
from ...core.signing import cache_base, user_key, verify_tag

__all__ = [
    "INDEX",
    "KERNELS",
    "WARMUP_KERNELS",
    "COMPILE_SECONDS",
    "index_path",
    "read_index",
    "unusable_reason",
    "name_cached",
    "uncached",
]

INDEX = "numba-index.json"  #: the signed index, in the cache directory
#: The compiled entry point a verify calls (the validated RK4 of the workspace check and of
#: the falsifier, :mod:`symabs.rigorous.compiled.kernels`): the kernels it calls compile with
#: it; the closed loop's dense RK4 (``kernels.dense_rk4``) is not called by a verify.
KERNELS = ("kernels.validated_range",)
#: What ``symabs warmup`` compiles: a verify's kernels and the closed loop's dense RK4
#: (``symabs run`` simulates the closed loops; without it a first run after warmup compiled
#: for 4 s more: 5.5 s against 1.6 s warm).
WARMUP_KERNELS = (*KERNELS, "kernels.dense_rk4")
#: CPU seconds to compile :data:`KERNELS` on a cold cache (measured on this 2-core machine
#: with the event location of the driver, 2026-12-24: ``symabs warmup`` 32.9 CPU s, a cold
#: ``symabs run`` of Section 6 33.6 CPU s; before it 23.1 to 28.7 CPU s).
COMPILE_SECONDS = 40.0


def index_path() -> Path:
    """The signed index of cache files (``numba-index.json`` of the cache directory)."""
    return cache_base() / INDEX


#: The last index this process verified: (key, the sha256 of its bytes), its entries.
_VERIFIED: list[tuple[tuple[bytes, bytes], dict[str, str]]] = []


def read_index(key: bytes) -> dict[str, str]:
    """The index's entries (path -> sha256), or {} when absent, unreadable or not signed
    with ``key``.

    A fresh dict each call.  The entries of the last index verified in this process are
    kept with the key and the sha256 of the bytes they were parsed from: the same bytes
    under the same key give them again without parsing the JSON and verifying its
    signature again (a ``symabs run`` read the 1 MB index 6-7 times, 20-70 ms each, round
    11; the hash of the bytes is about 2 ms).  Any other bytes are parsed and verified:
    the memo's entries are always those of the file as read, verified under ``key``."""
    try:
        fd = os.open(index_path(), os.O_RDONLY | os.O_NOFOLLOW)
        with os.fdopen(fd, "rb") as f:
            data = f.read(64 * 2**20)
        ident = (key, hashlib.sha256(data).digest())
        memo = _VERIFIED[0] if _VERIFIED else None  # read once: another thread may store
        if memo is not None and memo[0] == ident:
            return dict(memo[1])
        js = json.loads(data)
        files = js["files"]
        body = json.dumps(files, sort_keys=True)
        ok = isinstance(files, dict) and verify_tag(key, js["signature"], "numba-index", body)
    except (OSError, ValueError, KeyError, TypeError):
        return {}
    if not ok:
        return {}
    entries = {str(k): str(v) for k, v in files.items()}
    _VERIFIED[:] = [(ident, entries)]
    return dict(entries)


def unusable_reason() -> str | None:
    """Why nothing can be cached (an unsafe ``SYMABS_CACHE_DIR``: every process compiles
    the kernels again), or None when the cache is usable."""
    try:
        user_key()
    except SpecError as exc:
        return str(exc)
    return None


def name_cached(name: str) -> bool:
    """True when the kernel ``name`` of this package (e.g. ``"kernels.validated_range"``)
    has a numba index file in this user's cache that the signed index records with the
    sha256 of its bytes and that is newer than the kernel's source (numba compiles again
    after the source changes).

    Examples
    --------
    >>> name_cached("kernels.no_such_kernel")
    False
    """
    try:
        key = user_key()
    except SpecError:
        return False
    module, _, func = name.rpartition(".")
    src = Path(__file__).resolve().parent / f"{module}.py"
    where = str(src.parent)
    sub = f"{os.path.basename(where)}_{hashlib.sha1(where.encode()).hexdigest()}"
    folder = cache_base() / "numba" / sub
    tag = f"py{sys.version_info[0]}{sys.version_info[1]}.nbi"
    try:
        mtime = src.stat().st_mtime
        names = [f for f in os.listdir(folder) if f.startswith(f"{module}.{func}-")]
    except OSError:
        return False
    files = read_index(key)
    for f in names:
        p = folder / f
        if not f.endswith(tag) or str(p) not in files:
            continue
        try:
            fd = os.open(p, os.O_RDONLY | os.O_NOFOLLOW)
            with os.fdopen(fd, "rb") as fh:
                st, data = os.fstat(fh.fileno()), fh.read()
        except OSError:
            continue
        if st.st_mtime >= mtime and hashlib.sha256(data).hexdigest() == files[str(p)]:
            return True
    return False


def uncached(names: tuple[str, ...] = KERNELS) -> list[str]:
    """The kernels of ``names`` whose machine code is not cached (:func:`name_cached`)."""
    return [n for n in names if not name_cached(n)]
