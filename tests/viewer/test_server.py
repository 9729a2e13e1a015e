"""The server: loopback binding, ports in use, bad hosts."""

from __future__ import annotations

import os
import socket

import pytest

from posture.exceptions import InvalidInput
from posture.viewer.commands import build_viewer
from posture.viewer.server import PortInUse, check_bind


def _listening_address(port: int) -> set[str]:
    """Local addresses of the sockets listening on ``port``, from /proc/net/tcp{,6}."""
    found = set()
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        if not os.path.exists(table):
            continue
        with open(table) as stream:
            next(stream)
            for line in stream:
                fields = line.split()
                address, state = fields[1], fields[3]
                host, hex_port = address.rsplit(":", 1)
                if int(hex_port, 16) == port and state == "0A":  # 0A: LISTEN
                    found.add(host)
    return found


@pytest.mark.skipif(not os.path.exists("/proc/net/tcp"), reason="reads Linux's /proc/net/tcp")
def test_binds_loopback_only(full_app):
    assert full_app.url == f"http://127.0.0.1:{full_app.port}"
    assert _listening_address(full_app.port) == {"0100007F"}  # 127.0.0.1, nothing else


def test_port_in_use_is_refused():
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        with pytest.raises(PortInUse, match=f"port {port} .* in use"):
            check_bind("127.0.0.1", port)
        with pytest.raises(PortInUse):
            build_viewer("reach_right_hand", port=port)
    with pytest.raises(InvalidInput, match="--port"):
        check_bind("127.0.0.1", 70000)
    with pytest.raises(InvalidInput, match="--host"):
        check_bind("203.0.113.7", 0)  # TEST-NET-3: not an address of this machine
