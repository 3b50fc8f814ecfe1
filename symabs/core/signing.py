"""This user's signing key: HMAC-SHA256 tags for what symabs writes and later trusts.

A checksum kept beside the data it checks proves nothing against whoever can write both:
a store's chunk sha256s (:mod:`symabs.engine.store_files`) and a numba cache index
(:mod:`symabs.rigorous.compiled.signed_cache`) are therefore also *signed* with a per-user
secret key, which only this user can read.  The key (32 random bytes) is the file ``key``
of the cache directory (``SYMABS_CACHE_DIR``, else ``$XDG_CACHE_HOME/symabs`` or
``~/.cache/symabs``), created 0600 in a directory created 0700; it is used only when the
directory passes the rules of code caches (:func:`unsafe_reason`: a real directory, this
user's, writable by nobody else) and the key file is a regular file of this user's that
nobody else can read or write (:func:`key_reason`).  Otherwise :func:`user_key` raises
:class:`~symabs.core.errors.SpecError` naming ``SYMABS_CACHE_DIR`` and why.

Examples
--------
>>> key = bytes(32)
>>> tag = sign(key, "store", "table 0", b"chunk bytes")
>>> len(tag), verify_tag(key, tag, "store", "table 0", b"chunk bytes")
(64, True)
>>> verify_tag(key, tag, "store", "table 0", b"chunk bytez")
False
>>> sign(key, "ab", "c") == sign(key, "a", "bc")  # parts are length-prefixed
False
"""

from __future__ import annotations

import hashlib
import hmac
import os
import stat
import tempfile
from pathlib import Path

from .errors import SpecError

__all__ = [
    "KEY_BYTES",
    "cache_base",
    "unsafe_reason",
    "parent_reason",
    "key_reason",
    "user_key",
    "key_id",
    "sign",
    "verify_tag",
]

KEY_BYTES = 32  #: bytes of the secret key


def cache_base() -> Path:
    """``SYMABS_CACHE_DIR``, else ``$XDG_CACHE_HOME/symabs`` or ``~/.cache/symabs`` (not
    created; ``Path.home()`` raises RuntimeError without a home directory)."""
    root = os.environ.get("SYMABS_CACHE_DIR")
    if root:
        return Path(root)
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "symabs"


def unsafe_reason(path: Path) -> str | None:
    """Why the directory ``path`` may not hold code or keys of this user, or None when it
    may: a symlink, not a directory, not owned by this user, or writable by group or others.

    Examples
    --------
    >>> import tempfile, os
    >>> d = tempfile.mkdtemp(); unsafe_reason(Path(d)) is None
    True
    >>> os.chmod(d, 0o777); unsafe_reason(Path(d))
    'is writable by group or others (mode 0o777)'
    >>> os.rmdir(d)
    """
    st = os.lstat(path)
    if stat.S_ISLNK(st.st_mode):
        return "is a symbolic link"
    if not stat.S_ISDIR(st.st_mode):
        return "is not a directory"
    if st.st_uid != os.getuid():
        return f"is owned by uid {st.st_uid}, not this user ({os.getuid()})"
    if st.st_mode & 0o022:
        return f"is writable by group or others (mode {oct(stat.S_IMODE(st.st_mode))})"
    return parent_reason(path)


def parent_reason(path: Path) -> str | None:
    """Why a parent directory of ``path`` lets another user replace it, or None: every
    directory above it (its real path) must be owned by root or this user and not
    writable by others unless sticky (whoever can write a non-sticky parent can rename
    ``path`` away and put a directory of theirs in its place).

    Examples
    --------
    >>> import tempfile, os
    >>> top = tempfile.mkdtemp(); os.mkdir(os.path.join(top, "c"))
    >>> parent_reason(Path(top) / "c") is None
    True
    >>> os.chmod(top, 0o777); "writable by others and not sticky" in parent_reason(Path(top) / "c")
    True
    >>> os.chmod(top, 0o1777); parent_reason(Path(top) / "c") is None  # sticky, as /tmp
    True
    >>> os.rmdir(os.path.join(top, "c")); os.rmdir(top)
    """
    here = Path(os.path.realpath(os.path.dirname(os.path.abspath(path))))
    for d in (here, *here.parents):
        st = os.stat(d)
        mode = stat.S_IMODE(st.st_mode)
        if st.st_uid not in (0, os.getuid()):
            return f"its parent directory {d} is owned by uid {st.st_uid} (not root, not this user)"
        if mode & stat.S_IWOTH and not mode & stat.S_ISVTX:
            return (
                f"its parent directory {d} is writable by others and not sticky (mode "
                f"{oct(mode)}): another user could replace the directory"
            )
    return None


def key_reason(path: Path) -> str | None:
    """Why the key file ``path`` may not be used, or None: a symlink or special file, not
    this user's, readable or writable by group or others, or not :data:`KEY_BYTES` long."""
    st = os.lstat(path)
    if not stat.S_ISREG(st.st_mode):
        return f"{path} is not a regular file"
    if st.st_uid != os.getuid():
        return f"{path} is owned by uid {st.st_uid}, not this user ({os.getuid()})"
    if st.st_mode & 0o077:
        return f"{path} is accessible by group or others (mode {oct(stat.S_IMODE(st.st_mode))})"
    if st.st_size != KEY_BYTES:
        return f"{path} has {st.st_size} bytes, not {KEY_BYTES}"
    return None


_KEYS: dict[str, bytes] = {}


def user_key() -> bytes:
    """This user's secret key (created on first use, see the module docstring).

    Raises
    ------
    SpecError
        naming ``SYMABS_CACHE_DIR`` when the directory or the key file breaks the rules.
    """
    try:
        base = cache_base()
    except RuntimeError as exc:  # no home directory
        raise SpecError("SYMABS_CACHE_DIR", None, f"unset and no home directory ({exc})") from None
    where = str(base)
    if where in _KEYS:
        return _KEYS[where]
    try:
        if not os.path.lexists(base):
            base.mkdir(mode=0o700, parents=True)
        why = unsafe_reason(base)
        path = base / "key"
        if why is None and not os.path.lexists(path):
            _create_key(base, path)
        why = why or key_reason(path)
        if why is None:
            key, why = _read_key(path)
    except OSError as exc:
        why = f"is not usable ({exc})"
    if why is not None:
        raise SpecError(
            "SYMABS_CACHE_DIR",
            where,
            f"the signing key of stores and caches needs a private directory of this "
            f"user's (0700) holding the key file 0600: {why}",
        )
    _KEYS[where] = key
    return key


def _read_key(path: Path) -> tuple[bytes, str | None]:
    """The key's bytes, read from a descriptor checked with ``fstat``: the file opened is
    the one :func:`key_reason` checked (same device and inode as ``lstat``), a regular file
    of this user's, mode 0600 or stricter, :data:`KEY_BYTES` long (opened non-blocking, so a
    FIFO swapped in meanwhile does not hang)."""
    before = os.lstat(path)
    fd = os.open(path, os.O_RDONLY | os.O_NOFOLLOW | os.O_NONBLOCK)
    with os.fdopen(fd, "rb") as f:
        st = os.fstat(fd)
        if (st.st_dev, st.st_ino) != (before.st_dev, before.st_ino):
            return b"", f"{path} was replaced while opened"
        if not stat.S_ISREG(st.st_mode) or st.st_uid != os.getuid() or st.st_mode & 0o077:
            return b"", f"{path} opened is not a private regular file of this user's"
        key = f.read(KEY_BYTES + 1)
    return key, None if len(key) == KEY_BYTES else f"{path} changed while read"


def _create_key(base: Path, path: Path) -> None:
    """Write a new random key at ``path`` atomically (a hard link of a complete 0600 file:
    of two processes creating it at once, one key wins and both read it)."""
    fd, tmp = tempfile.mkstemp(dir=base, prefix=".key-")  # mkstemp creates 0600
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(os.urandom(KEY_BYTES))
        try:
            os.link(tmp, path)
        except FileExistsError:
            pass
    finally:
        os.unlink(tmp)


def key_id(key: bytes) -> str:
    """A public name of ``key`` (16 hex digits; it reveals nothing of the key), recorded
    with a signature so that a mismatch can say "signed with another key"."""
    return hmac.new(key, b"symabs key id", hashlib.sha256).hexdigest()[:16]


def sign(key: bytes, *parts: str | bytes) -> str:
    """HMAC-SHA256 (hex) of ``parts``, each length-prefixed (no two lists of parts give
    the same message)."""
    h = hmac.new(key, b"symabs/1", hashlib.sha256)
    for p in parts:
        b = p.encode() if isinstance(p, str) else bytes(p)
        h.update(len(b).to_bytes(8, "little"))
        h.update(b)
    return h.hexdigest()


def verify_tag(key: bytes, tag: object, *parts: str | bytes) -> bool:
    """``tag`` is :func:`sign` of ``parts`` (compared in constant time)."""
    return isinstance(tag, str) and hmac.compare_digest(tag, sign(key, *parts))
