"""A port that refuses connections by construction, for the tests that need nothing to answer.

A port number that is merely believed free (9, or one the system picked and let go) can be
taken by another program at any time; this one is held by the test itself for as long as
it is used.
"""

from __future__ import annotations

import contextlib
import socket
from collections.abc import Iterator


@contextlib.contextmanager
def refusing_port(host: str = "127.0.0.1") -> Iterator[int]:
    """A TCP port of ``host`` that refuses every connection while the block runs: a socket of
    this process is bound to it (the system's pick) and never listens, so no other program
    can bind it and a connection to it is refused at once (no timeout to wait for)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as held:
        held.bind((host, 0))
        yield int(held.getsockname()[1])
