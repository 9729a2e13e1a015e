"""The viewer's viser server: starting it on exactly the address asked for, and stopping it.

viser would silently move to the next free port; :func:`open_server` refuses instead (one
line naming the option), so the URL the viewer prints is the one asked for.
"""

from __future__ import annotations

import contextlib
import errno
import io
import socket
from typing import Any

from posture.exceptions import InvalidInput, PostureError


class PortInUse(InvalidInput):
    """The viewer's port is taken by another program."""


class ViewerNotAvailable(PostureError):
    """viser, which the viewer needs, is not installed."""


def check_bind(host: str, port: int) -> None:
    """Fail early, with one line, if the viewer cannot listen on ``host:port``.

    viser would silently move to the next free port; the viewer refuses instead, so the URL
    it prints is the one asked for.

    Raises:
        InvalidInput: Bad port number or a host that is not an address of this machine.
        PortInUse: Another program listens on the port.
    """
    if isinstance(port, bool) or not isinstance(port, int) or not 0 <= port <= 65535:
        raise InvalidInput(f"--port: {port!r} is not a port number (0-65535)")
    # Port 0 is probed too: it checks that the host is an address of this machine (viser
    # would otherwise retry forever).
    try:
        infos = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM)
    except socket.gaierror as exc:
        raise InvalidInput(f"--host: cannot resolve '{host}': {exc.strerror}") from None
    family, _, _, _, address = infos[0]
    with socket.socket(family, socket.SOCK_STREAM) as probe:
        # Like the server itself: a port left in TIME_WAIT by a previous run is free.
        probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            probe.bind(address)
        except OSError as exc:
            if exc.errno == errno.EADDRINUSE:
                raise PortInUse(
                    f"--port: port {port} on {host} is already in use; stop the program "
                    "using it or give another --port"
                ) from None
            raise InvalidInput(
                f"--host: cannot listen on {host}:{port}: {exc.strerror or exc}"
            ) from None


def require_viser() -> Any:
    """The viser module.

    Raises:
        ViewerNotAvailable: viser is not installed.
    """
    try:
        import viser
    except ImportError:
        raise ViewerNotAvailable(
            "the viewer needs viser; install it with: pip install 'posture[viewer]'"
        ) from None
    return viser


def open_server(host: str, port: int, label: str) -> Any:
    """Start a ``viser.ViserServer`` on ``host:port`` (port 0: any free port), banner muted.

    Raises:
        InvalidInput: Bad port number or host.
        PortInUse: The port is taken.
    """
    viser = require_viser()
    check_bind(host, port)
    with contextlib.redirect_stdout(io.StringIO()):  # viser's banner: the viewer prints the URL
        server = viser.ViserServer(host=host, port=port, label=label, verbose=False)
    if port and server.get_port() != port:
        server.stop()
        raise PortInUse(f"--port: port {port} on {host} is already in use; give another")
    return server


def stop_server(server: Any) -> None:
    """Stop a viser server without its messages on stdout."""
    with contextlib.redirect_stdout(io.StringIO()):
        server.stop()
