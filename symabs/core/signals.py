"""SIGTERM and SIGINT held back across a few renames that must all happen or none
(the outputs of :mod:`symabs.apps.bulk_io`, the swap of a finished store into place in
:func:`symabs.engine.store_files.swap_in`).

Examples
--------
>>> with signals_held():  # nothing arrives: the block runs as it is
...     1 + 1
2
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator

__all__ = ["signals_held"]


@contextlib.contextmanager
def signals_held() -> Iterator[None]:
    """SIGTERM and SIGINT held back for the block and delivered at its end, so that a set
    of renames is not cut in the middle.  Python runs signal handlers in the main thread
    only (whichever thread the signal reaches), so there the handlers are swapped for a
    recorder and the first signal recorded is raised again after the old ones are back; a
    block in another thread cannot be interrupted by them and runs as it is."""
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return
    got: list[int] = []
    old = {
        s: signal.signal(s, lambda n, _f: got.append(n)) for s in (signal.SIGTERM, signal.SIGINT)
    }
    try:
        yield
    finally:
        for s, handler in old.items():  # a handler installed outside Python reads as None
            signal.signal(s, signal.SIG_DFL if handler is None else handler)
        if got:
            signal.raise_signal(got[0])
