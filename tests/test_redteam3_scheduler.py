"""Red team 3 (issue 24 item 6), ``redteam3/repro_scheduler.sh``: a ``--scheduler`` that
accepts and stays silent hung the build; one that sends a malformed frame ended in a
``struct.error`` traceback.  Both are now exit 2 naming ``--scheduler``
(:func:`symabs.core.scheduling.connect`, a hard deadline)."""

from __future__ import annotations

import socket
import struct
import threading

import pytest

pytest.importorskip("distributed")

from symabs.core.errors import SpecError  # noqa: E402
from symabs.core.scheduling import connect  # noqa: E402


def _fake_scheduler(mode: str):
    """A TCP endpoint on loopback: ``silent`` accepts and says nothing; ``hugeframe``
    announces a frame of 2^62 bytes; ``garbage`` sends 0xff bytes."""
    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen(8)
    stop = threading.Event()
    conns = []

    def serve() -> None:
        srv.settimeout(0.2)
        while not stop.is_set():
            try:
                c, _ = srv.accept()
            except OSError:
                continue
            conns.append(c)
            try:
                if mode == "hugeframe":
                    c.sendall(struct.pack("<Q", 1) + struct.pack("<Q", 2**62))
                elif mode == "garbage":
                    c.sendall(b"\xff" * 4096)
            except OSError:
                pass

    th = threading.Thread(target=serve, daemon=True)
    th.start()

    def close() -> None:
        stop.set()
        th.join()
        for c in conns:
            c.close()
        srv.close()

    return f"tcp://127.0.0.1:{srv.getsockname()[1]}", close


@pytest.mark.parametrize("mode", ["silent", "hugeframe", "garbage"])
def test_a_fake_scheduler_is_bad_input_not_a_hang(mode) -> None:
    address, close = _fake_scheduler(mode)
    try:
        with pytest.raises(SpecError) as info:
            connect(address, timeout=1.0)
    finally:
        close()
    assert info.value.field == "--scheduler" and info.value.value == address
    assert "no answer" in str(info.value) or "cannot connect" in str(info.value)


def test_nothing_listening_is_bad_input() -> None:
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()  # nobody listens there now
    with pytest.raises(SpecError, match="--scheduler|cannot connect|no answer"):
        connect(f"tcp://127.0.0.1:{port}", timeout=1.0)
