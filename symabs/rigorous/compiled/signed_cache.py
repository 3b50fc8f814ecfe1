"""numba's on-disk cache, loaded only from files this user's symabs wrote (issue 24 item 6).

numba keeps a compiled function as an index (``*.nbi``) and data files (``*.nbc``), both
pickles: whoever can replace one runs code in the next process that loads it.  The owner
and mode checks of :func:`symabs.rigorous.compiled.tapes._cache_dir` keep other users out
of the tape directory; this module checks the *content*:

* every cache file a process writes through :func:`signed_jit` is recorded with the sha256
  of the bytes written in a signed index, ``numba-index.json`` in the cache directory
  (:func:`symabs.core.signing.cache_base`; signed with :func:`symabs.core.signing.user_key`,
  updated under a lock);
* before numba unpickles a cache file, its bytes are read once, hashed and compared with
  the index: a file that is not in the index, or whose hash differs, is never unpickled
  (numba compiles the function again and the new files replace it);
* without a usable key (an unsafe ``SYMABS_CACHE_DIR``) nothing is loaded from disk and
  nothing is saved: the functions are compiled in every process.

:func:`signed_jit` is ``numba.njit(cache=True)`` with this cache; the kernels of
:mod:`symabs.rigorous.compiled` and the generated tape modules
(:mod:`symabs.rigorous.compiled.tapes`) use it.  It relies on numba's ``Cache`` /
``IndexDataCacheFile`` classes (``numba.core.caching``, numba 0.68): their file format is
read and written exactly as numba does.
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import json
import os
import pickle
import tempfile
from pathlib import Path
from typing import Any

from numba import njit
from numba.core.caching import (
    CompileResultCacheImpl,
    FunctionCache,
    IndexDataCacheFile,
    InTreeCacheLocator,
)

from ...core.errors import SpecError
from ...core.signing import cache_base, sign, user_key
from .cache_index import (
    COMPILE_SECONDS,
    KERNELS,
    index_path,
    name_cached,
    read_index,
    uncached,
    unusable_reason,
)

__all__ = [
    "signed_jit",
    "index_path",
    "recorded",
    "SignedFunctionCache",
    "is_cached",
    "uncached",
    "unusable_reason",
    "KERNELS",
    "COMPILE_SECONDS",
]


def _key() -> bytes | None:
    try:
        return user_key()
    except SpecError:
        return None


_SEEN: dict[str, str] = {}  # path -> sha256 recorded or verified by this process


def recorded(path: str | os.PathLike[str]) -> str | None:
    """The sha256 the signed index records for the cache file ``path``, or None."""
    key = _key()
    if key is None:
        return None
    p = os.path.abspath(path)
    return _SEEN.get(p) or read_index(key).get(p)


def _record(path: str, data: bytes) -> None:
    """Add ``path`` (its bytes ``data``) to the signed index, under the index's lock."""
    key = _key()
    if key is None:
        return
    p, digest = os.path.abspath(path), hashlib.sha256(data).hexdigest()
    _SEEN[p] = digest
    import fcntl

    where = index_path()
    fd = os.open(where.with_suffix(".lock"), os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW, 0o600)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        files = read_index(key)
        files[p] = digest
        files = {k: v for k, v in files.items() if os.path.lexists(k)}  # forget removed files
        body = json.dumps(files, sort_keys=True)
        text = json.dumps({"files": files, "signature": sign(key, "numba-index", body)})
        tfd, tmp = tempfile.mkstemp(dir=where.parent, prefix=".numba-index-")
        with os.fdopen(tfd, "w") as f:
            f.write(text)
        os.replace(tmp, where)
    finally:
        os.close(fd)


def _read_verified(path: str) -> bytes | None:
    """The bytes of the cache file ``path`` when the signed index records their sha256
    (read once: what is hashed is what is unpickled), else None."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NOFOLLOW)
    except OSError:
        return None
    with os.fdopen(fd, "rb") as f:
        data = f.read()
    want = recorded(path)
    if want is None or hashlib.sha256(data).hexdigest() != want:
        return None  # planted, changed, or written by numba without this module
    _SEEN[os.path.abspath(path)] = want
    return data


class _SignedCacheFile(IndexDataCacheFile):
    """numba's index and data files, each checked against the signed index before it is
    unpickled and recorded there when written."""

    def _load_index(self) -> dict[Any, Any]:
        data = _read_verified(self._index_path)
        if data is None:
            return {}
        f = io.BytesIO(data)
        if pickle.load(f) != self._version:
            return {}
        stamp, overloads = pickle.loads(f.read())
        return overloads if stamp == self._source_stamp else {}

    def _save_index(self, overloads: dict[Any, Any]) -> None:
        data = pickle.dumps(self._version, protocol=-1) + self._dump(
            (self._source_stamp, overloads)
        )
        self._write(self._index_path, data)

    def _load_data(self, name: str) -> Any:
        data = _read_verified(self._data_path(name))
        if data is None:  # numba's load() treats OSError as a missing entry
            raise OSError(f"{name} is not in the signed cache index")
        return pickle.loads(data)

    def _save_data(self, name: str, data: Any) -> None:
        self._write(self._data_path(name), self._dump(data))

    def _write(self, path: str, data: bytes) -> None:
        with self._open_for_write(path) as f:
            f.write(data)
        _record(path, data)


class _PrivateLocator(InTreeCacheLocator):
    """Cache files of a module in the cache directory (generated tape modules there: their
    ``__pycache__``) or, for any other module, under ``numba/`` of the cache directory,
    created 0700 (never beside an installed package, where others may write)."""

    def __init__(self, py_func: Any, py_file: str) -> None:
        super().__init__(py_func, py_file)
        base = cache_base().resolve()
        if not Path(py_file).resolve().is_relative_to(base):
            self._cache_path = str(base / "numba" / self.get_suitable_cache_subpath(py_file))

    def ensure_cache_path(self) -> None:
        path = Path(self._cache_path)
        for d in (path.parent, path):  # numba/ and its entry, 0700 (makedirs' mode is the leaf's)
            if not d.exists():
                d.mkdir(mode=0o700, parents=True)
        super().ensure_cache_path()

    @classmethod
    def from_function(cls, py_func: Any, py_file: str) -> Any:
        try:
            return super().from_function(py_func, py_file)
        except RuntimeError:  # no home directory
            return None


class _SignedImpl(CompileResultCacheImpl):
    _locator_classes = [_PrivateLocator]


class SignedFunctionCache(FunctionCache):
    """numba's ``FunctionCache`` whose files go through :class:`_SignedCacheFile`; without
    a usable signing key it neither loads nor saves."""

    _impl_class = _SignedImpl

    def __init__(self, py_func: Any) -> None:
        super().__init__(py_func)
        self._cache_file = _SignedCacheFile(
            cache_path=self._cache_path,
            filename_base=self._impl.filename_base,
            source_stamp=self._impl.locator.get_source_stamp(),
        )

    def load_overload(self, sig: Any, target_context: Any) -> Any:
        if _key() is None:
            return None
        with contextlib.suppress(OSError, EOFError, pickle.UnpicklingError):
            return super().load_overload(sig, target_context)
        return None

    def save_overload(self, sig: Any, data: Any) -> None:
        if _key() is not None:
            with contextlib.suppress(OSError):  # a read-only cache: compiled, not saved
                super().save_overload(sig, data)


def signed_jit(**options: Any) -> Any:
    """``numba.njit(cache=True, **options)`` with :class:`SignedFunctionCache`."""

    def wrap(func: Any) -> Any:
        disp = njit(**options)(func)
        try:
            disp._cache = SignedFunctionCache(func)  # what Dispatcher.enable_caching sets
        except RuntimeError:  # numba finds no cache directory for it: compiled each time
            pass
        return disp

    return wrap


def is_cached(fn: Any) -> bool:
    """True when the machine code of ``fn`` (a dispatcher of :func:`signed_jit`, or its
    name in this package, e.g. ``"kernels.validated_range"``:
    :func:`symabs.rigorous.compiled.cache_index.name_cached`, without importing the kernel)
    is in this user's cache and would be loaded, not compiled: its numba index file exists
    and the signed index records the sha256 of its bytes (:func:`recorded`).

    Examples
    --------
    >>> is_cached(signed_jit()(lambda x: x))  # a fresh function: never cached
    False
    """
    if isinstance(fn, str):
        return name_cached(fn)
    cache = getattr(fn, "_cache", None)
    if not isinstance(cache, SignedFunctionCache) or _key() is None:
        return False
    path = cache._cache_file._index_path
    want = recorded(path)
    if want is None:
        return False
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NOFOLLOW)
    except OSError:
        return False
    with os.fdopen(fd, "rb") as f:
        return hashlib.sha256(f.read()).hexdigest() == want
