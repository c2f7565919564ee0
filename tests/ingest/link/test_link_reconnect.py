"""Dropped links come back: TCP server killed and restarted, tcpin client gone and back, serial
pseudo-terminal unplugged and plugged in again behind a symlink.

Every step waits for what it needs (a count of messages, the gap being recorded), never for a
time: the link is unplugged after 5 attitudes have arrived, plugged in again once it has
noticed, and the test ends once 5 more have arrived and the autopilot was asked again.
"""

from __future__ import annotations

import logging
import re
import socket
import time

import pytest

from mavframes.ingest.link.link import Link, LinkConfig

from support.peers import (
    LOCALHOST,
    AutopilotPeer,
    PtyEndpoint,
    TcpClientEndpoint,
    TcpServerEndpoint,
    UdpEndpoint,
    attitudes,
    pump,
)
from support.ports import free_tcp_port

FAST = {"reconnect_initial_s": 0.05, "reconnect_max_s": 0.2}
GROUPS = 6  # REQUEST_DATA_STREAM messages per request with the default rates


def _asked(peer, connection: int, heartbeats: int = 2) -> bool:
    """The peer got ``heartbeats`` GCS heartbeats and one set of stream requests there."""
    hbs = [r for r in peer.of_type("HEARTBEAT") if r.connection == connection]
    rds = [r for r in peer.of_type("REQUEST_DATA_STREAM") if r.connection == connection]
    return len(hbs) >= heartbeats and len(rds) >= GROUPS


def _unplug_and_back(link, peer, unplug, plug):
    """5 attitudes; ``unplug``; the gap recorded; ``plug``; 5 attitudes and a new request."""
    got: list = []
    pump(link, lambda: attitudes(got) >= 5 and _asked(peer, 1), "5 attitudes", got)
    down_t = time.time()
    unplug()
    pump(link, lambda: len(link.gaps) == 1, "the link to notice", got)
    up_t = time.time()
    plug()
    pump(link, lambda: attitudes(got, up_t) >= 5 and _asked(peer, 2), "5 more attitudes", got)
    peer.settle()
    return got, down_t, up_t


def _check_one_disconnect_gap(link, got, down_t, up_t, says):
    """One gap: noticed after the unplug, before the plug-in; ended by the new connection."""
    assert len(link.gaps) == 1, link.gaps
    gap = link.gaps[0]
    assert gap.kind == "disconnect"
    assert says in gap.reason
    assert down_t <= gap.start_unix_s <= up_t <= gap.end_unix_s
    # the gap ends when the link is back, before the first message of the new connection
    first_after = min(y.t_yield_unix_s for y in got if y.t_recv_unix_s > up_t)
    assert gap.end_unix_s <= first_after
    # nothing arrived during the gap: every message is from before it or after the plug-in
    assert all(y.t_recv_unix_s <= gap.start_unix_s or y.t_recv_unix_s > up_t for y in got)
    return gap


def _asked_once_per_connection(peer, target_system=None):
    for connection in (1, 2):
        hbs = [r for r in peer.of_type("HEARTBEAT") if r.connection == connection]
        rds = [r for r in peer.of_type("REQUEST_DATA_STREAM") if r.connection == connection]
        assert len(hbs) >= 2 and len(rds) == GROUPS
        if target_system is not None:
            assert all(r.msg.target_system == target_system for r in rds)


def test_tcp_server_killed_and_restarted(caplog):
    caplog.set_level(logging.INFO, logger="mavframes.ingest.link.link")
    server = TcpServerEndpoint()
    cfg = LinkConfig(f"tcp:{LOCALHOST}:{server.port}", heartbeat_hz=5.0, **FAST)
    with Link(cfg) as link, AutopilotPeer(server, sysid=3, heartbeat_hz=5.0) as peer:
        got, down_t, up_t = _unplug_and_back(link, peer, server.kill, server.restart)
    assert attitudes(got) - attitudes(got, down_t) >= 5  # before the kill
    _check_one_disconnect_gap(link, got, down_t, up_t, "closed by the peer")
    assert link.stats.reconnects == 1
    assert "disconnect gap started" in caplog.text and "reconnected" in caplog.text
    # the new connection gets heartbeats and a fresh set of stream requests
    _asked_once_per_connection(peer)


def _open_failures(caplog) -> list[logging.LogRecord]:
    return [r for r in caplog.records if "open failed" in r.getMessage()]


def test_tcp_server_not_up_yet_is_retried_until_it_is(caplog):
    caplog.set_level(logging.DEBUG, logger="mavframes.ingest.link.link")
    port = free_tcp_port()
    cfg = LinkConfig(f"tcp:{LOCALHOST}:{port}", **FAST)
    with Link(cfg) as link:
        assert not link.connected
        got = pump(link, lambda: len(_open_failures(caplog)) >= 3, "3 refused attempts")
        assert got == []  # refused, retried, no exception
        assert len(link.gaps) == 1 and link.gaps[0].end_unix_s is None
        assert "refused" in link.gaps[0].reason.lower()
        server = TcpServerEndpoint(port)
        up_t = time.time()
        with AutopilotPeer(server, heartbeat_hz=5.0):
            pump(link, lambda: attitudes(got) >= 5, "5 attitudes", got)
    gap = link.gaps[0]
    assert up_t <= gap.end_unix_s <= min(y.t_yield_unix_s for y in got)
    assert link.stats.reconnects == 0  # the first connection is not a reconnect


def test_tcpin_client_leaves_and_comes_back():
    port = free_tcp_port()
    client = TcpClientEndpoint(port)
    cfg = LinkConfig(f"tcpin:{LOCALHOST}:{port}", heartbeat_hz=5.0, **FAST)
    with Link(cfg) as link:
        client.connect()
        with AutopilotPeer(client, heartbeat_hz=5.0) as peer:
            got, down_t, up_t = _unplug_and_back(link, peer, client.disconnect, client.connect)
    assert attitudes(got) - attitudes(got, down_t) >= 5
    _check_one_disconnect_gap(link, got, down_t, up_t, "client disconnected")
    assert link.stats.reconnects == 1
    for connection in (1, 2):
        rds = [r for r in peer.of_type("REQUEST_DATA_STREAM") if r.connection == connection]
        assert len(rds) == GROUPS


def test_serial_unplugged_and_plugged_in_again(tmp_path):
    device = tmp_path / "ttyAP0"  # the link opens this symlink by path
    pty = PtyEndpoint(device)
    cfg = LinkConfig(str(device), baud=57600, heartbeat_hz=5.0, **FAST)
    with Link(cfg) as link:
        assert link.connected
        with AutopilotPeer(pty, sysid=5, heartbeat_hz=5.0) as peer:
            got, down_t, up_t = _unplug_and_back(link, peer, pty.unplug, pty.plug)
    assert attitudes(got) - attitudes(got, down_t) >= 5
    gap = _check_one_disconnect_gap(link, got, down_t, up_t, "serial")
    assert "failed" in gap.reason
    assert link.stats.reconnects == 1
    _asked_once_per_connection(peer, target_system=5)


def test_serial_device_missing_at_start_is_retried(tmp_path, caplog):
    caplog.set_level(logging.DEBUG, logger="mavframes.ingest.link.link")
    device = tmp_path / "ttyAP1"
    cfg = LinkConfig(str(device), **FAST)
    with Link(cfg) as link:
        got = pump(link, lambda: len(_open_failures(caplog)) >= 3, "3 failed attempts")
        assert got == []
        assert not link.connected and link.gaps[0].kind == "disconnect"
        assert str(device) in link.gaps[0].reason
        pty = PtyEndpoint(device)
        with AutopilotPeer(pty, heartbeat_hz=5.0):
            pump(link, lambda: attitudes(got) >= 5, "5 attitudes", got)
    assert link.gaps[0].end_unix_s is not None


class _MonotonicTimes(logging.Handler):
    """Records each "open failed" message with the monotonic time it was logged at."""

    def __init__(self) -> None:
        super().__init__(logging.DEBUG)
        self.failures: list[tuple[float, str]] = []

    def emit(self, record: logging.LogRecord) -> None:
        if "open failed" in record.getMessage():
            self.failures.append((time.monotonic(), record.getMessage()))


@pytest.mark.parametrize("initial_s", [0.02, 0.05])
def test_back_off_doubles_up_to_the_limit(initial_s):
    logger = logging.getLogger("mavframes.ingest.link.link")
    times = _MonotonicTimes()
    level = logger.level
    logger.addHandler(times)
    logger.setLevel(logging.DEBUG)
    port = free_tcp_port()
    cfg = LinkConfig(
        f"tcp:{LOCALHOST}:{port}", reconnect_initial_s=initial_s, reconnect_max_s=4 * initial_s
    )
    try:
        t_start = time.monotonic()
        with Link(cfg) as link:
            pump(link, lambda: len(times.failures) >= 6, "6 failed attempts")
    finally:
        logger.removeHandler(times)
        logger.setLevel(level)
    delays = [float(re.search(r"retry in ([0-9.e-]+) s", m)[1]) for _, m in times.failures]
    # each failed attempt doubles the wait, up to the limit: 1x, 2x, 4x, 4x, ...
    want = [initial_s, 2 * initial_s] + [4 * initial_s] * (len(delays) - 2)
    assert delays == pytest.approx(want, rel=1e-3)
    # and waits it: attempt k fails no sooner than the delays announced before it (a busy
    # machine only makes it later)
    for k, (t, _) in enumerate(times.failures):
        assert t - t_start >= sum(delays[:k]) - 1e-6, (k, t - t_start, delays)
    assert len(link.gaps) == 1  # one gap, however many attempts


def test_udpin_port_busy_at_start_is_retried_until_free():
    blocker = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    blocker.bind((LOCALHOST, 0))
    port = blocker.getsockname()[1]
    cfg = LinkConfig(f"udpin:{LOCALHOST}:{port}", **FAST)
    t_open = time.time()
    with Link(cfg) as link:
        assert not link.is_open
        got = pump(link, lambda: bool(link.gaps), "the gap")
        close_t = time.time()
        blocker.close()
        pump(link, lambda: link.is_open, "the port to be taken", got)
        open_t = time.time()
        assert got == []
        assert len(link.gaps) == 1
        gap = link.gaps[0]
        assert gap.kind == "disconnect" and "in use" in gap.reason
        assert t_open <= gap.start_unix_s < close_t < gap.end_unix_s <= open_t
        with AutopilotPeer(UdpEndpoint(remote=(LOCALHOST, port)), heartbeat_hz=5.0):
            pump(link, lambda: attitudes(got) >= 5, "5 attitudes", got)
    assert gap.end_unix_s is not None
