"""Support code of the simulator tests: free local ports, and reading a tlog with pymavlink."""

from __future__ import annotations

import socket
from pathlib import Path

from pymavlink import mavutil


def free_port(kind: int = socket.SOCK_DGRAM) -> int:
    """A port on 127.0.0.1 that was free a moment ago."""
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def read_tlog(path: Path, **match) -> list:
    """Every message of a tlog, read by pymavlink's own ``mavlink_connection(...).recv_match``."""
    conn = mavutil.mavlink_connection(str(path), dialect="ardupilotmega")
    out = []
    try:
        while True:
            msg = conn.recv_match(**match)
            if msg is None:
                return out
            out.append(msg)
    finally:
        conn.close()
