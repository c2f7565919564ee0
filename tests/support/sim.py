"""Support code of the simulator tests: reading a tlog with pymavlink."""

from __future__ import annotations

from pathlib import Path

from pymavlink import mavutil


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
