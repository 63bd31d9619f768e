"""The helper the network tests use for a port nothing answers on (tests/ports.py)."""

from __future__ import annotations

import socket

import pytest
from ports import refusing_port


def test_the_port_refuses_and_no_one_else_can_take_it():
    with refusing_port() as port:
        assert 0 < port < 65536
        with pytest.raises(ConnectionRefusedError):
            socket.create_connection(("127.0.0.1", port), timeout=30).close()
        with socket.socket() as other, pytest.raises(OSError):
            other.bind(("127.0.0.1", port))  # held: no server can start there meanwhile
