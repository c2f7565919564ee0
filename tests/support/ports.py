"""Free ports on 127.0.0.1, for tests that start a listener or need an address nobody serves.

The port is bound to port 0 and released, so the kernel picks one nothing holds; the program
under test binds it a moment later. Keep the gap small: ask right before starting the listener.
"""

from __future__ import annotations

import socket


def _free_port(kind: int) -> int:
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def free_udp_port() -> int:
    """A UDP port on 127.0.0.1 that nothing is bound to right now."""
    return _free_port(socket.SOCK_DGRAM)


def free_tcp_port() -> int:
    """A TCP port on 127.0.0.1 that nothing is bound to (so nothing listens on) right now."""
    return _free_port(socket.SOCK_STREAM)
