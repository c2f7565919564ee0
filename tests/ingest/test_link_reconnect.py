"""Dropped links come back: TCP server killed and restarted, tcpin client gone and back, serial
pseudo-terminal unplugged and plugged in again behind a symlink."""

from __future__ import annotations

import logging
import re
import socket
import time

import pytest

from mavframes.ingest.link import Link, LinkConfig

from peers import (
    LOCALHOST,
    AutopilotPeer,
    PtyEndpoint,
    TcpClientEndpoint,
    TcpServerEndpoint,
    UdpEndpoint,
    free_port,
    run_link,
)

FAST = {"reconnect_initial_s": 0.05, "reconnect_max_s": 0.2}
GROUPS = 6  # REQUEST_DATA_STREAM messages per request with the default rates


def _attitude_times(got):
    return [y.t_recv_unix_s for y in got if y.type == "ATTITUDE"]


def _check_one_disconnect_gap(link, down_t, up_t, says, max_backoff_s=0.2):
    assert len(link.gaps) == 1, link.gaps
    gap = link.gaps[0]
    assert gap.kind == "disconnect"
    assert says in gap.reason
    assert down_t <= gap.start_unix_s < down_t + 0.15
    assert up_t <= gap.end_unix_s < up_t + max_backoff_s + 0.15
    return gap


def test_tcp_server_killed_and_restarted(caplog):
    caplog.set_level(logging.INFO, logger="mavframes.ingest.link")
    server = TcpServerEndpoint()
    cfg = LinkConfig(f"tcp:{LOCALHOST}:{server.port}", heartbeat_hz=5.0, **FAST)
    with Link(cfg) as link, AutopilotPeer(server, sysid=3, heartbeat_hz=5.0) as peer:
        got, done = run_link(link, 1.8, ((0.5, server.kill), (1.0, server.restart)))
        time.sleep(0.1)
    down_t, up_t = done["kill"], done["restart"]
    times = _attitude_times(got)
    assert sum(t < down_t for t in times) >= 5
    assert sum(t > up_t for t in times) >= 5  # messages flow again
    assert not any(down_t + 0.01 < t < up_t for t in times)
    _check_one_disconnect_gap(link, down_t, up_t, "closed by the peer")
    assert link.stats.reconnects == 1
    assert "disconnect gap started" in caplog.text and "reconnected" in caplog.text
    # the new connection gets heartbeats and a fresh set of stream requests
    for connection in (1, 2):
        hbs = [r for r in peer.of_type("HEARTBEAT") if r.connection == connection]
        rds = [r for r in peer.of_type("REQUEST_DATA_STREAM") if r.connection == connection]
        assert len(hbs) >= 2 and len(rds) == GROUPS


def test_tcp_server_not_up_yet_is_retried_until_it_is():
    port = free_port(socket.SOCK_STREAM)
    cfg = LinkConfig(f"tcp:{LOCALHOST}:{port}", **FAST)
    with Link(cfg) as link:
        assert not link.connected
        assert list(link.messages(duration_s=0.4)) == []  # refused, retried, no exception
        assert len(link.gaps) == 1 and link.gaps[0].end_unix_s is None
        assert "refused" in link.gaps[0].reason.lower()
        server = TcpServerEndpoint(port)
        up_t = time.time()
        with AutopilotPeer(server, heartbeat_hz=5.0):
            got, _ = run_link(link, 0.8)
    assert sum(y.type == "ATTITUDE" for y in got) >= 5
    gap = link.gaps[0]
    assert up_t <= gap.end_unix_s < up_t + 0.2 + 0.15
    assert link.stats.reconnects == 0  # the first connection is not a reconnect


def test_tcpin_client_leaves_and_comes_back():
    port = free_port(socket.SOCK_STREAM)
    client = TcpClientEndpoint(port)
    cfg = LinkConfig(f"tcpin:{LOCALHOST}:{port}", heartbeat_hz=5.0, **FAST)
    with Link(cfg) as link:
        client.connect()
        with AutopilotPeer(client, heartbeat_hz=5.0) as peer:
            got, done = run_link(link, 1.4, ((0.5, client.disconnect), (0.8, client.connect)))
            time.sleep(0.1)
    down_t, up_t = done["disconnect"], done["connect"]
    times = _attitude_times(got)
    assert sum(t < down_t for t in times) >= 5 and sum(t > up_t for t in times) >= 5
    gap = _check_one_disconnect_gap(link, down_t, up_t, "client disconnected", 0.0)
    assert gap.end_unix_s < up_t + 0.1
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
            got, done = run_link(link, 1.8, ((0.5, pty.unplug), (1.0, pty.plug)))
            time.sleep(0.1)
    down_t, up_t = done["unplug"], done["plug"]
    times = _attitude_times(got)
    assert sum(t < down_t for t in times) >= 5
    assert sum(t > up_t for t in times) >= 5
    gap = _check_one_disconnect_gap(link, down_t, up_t, "serial")
    assert "failed" in gap.reason
    assert link.stats.reconnects == 1
    for connection in (1, 2):
        hbs = [r for r in peer.of_type("HEARTBEAT") if r.connection == connection]
        rds = [r for r in peer.of_type("REQUEST_DATA_STREAM") if r.connection == connection]
        assert len(hbs) >= 2 and len(rds) == GROUPS
        assert all(r.msg.target_system == 5 for r in rds)


def test_serial_device_missing_at_start_is_retried(tmp_path):
    device = tmp_path / "ttyAP1"
    cfg = LinkConfig(str(device), **FAST)
    with Link(cfg) as link:
        assert list(link.messages(duration_s=0.3)) == []
        assert not link.connected and link.gaps[0].kind == "disconnect"
        assert str(device) in link.gaps[0].reason
        pty = PtyEndpoint(device)
        with AutopilotPeer(pty, heartbeat_hz=5.0):
            got, _ = run_link(link, 0.7)
    assert sum(y.type == "ATTITUDE" for y in got) >= 5
    assert link.gaps[0].end_unix_s is not None


@pytest.mark.parametrize("initial_s", [0.02, 0.05])
def test_back_off_doubles_up_to_the_limit(initial_s, caplog):
    caplog.set_level(logging.DEBUG, logger="mavframes.ingest.link")
    port = free_port(socket.SOCK_STREAM)
    cfg = LinkConfig(
        f"tcp:{LOCALHOST}:{port}", reconnect_initial_s=initial_s, reconnect_max_s=4 * initial_s
    )
    with Link(cfg) as link:
        list(link.messages(duration_s=20 * initial_s))
    delays = [
        float(re.search(r"retry in ([0-9.e-]+) s", r.getMessage()).group(1))
        for r in caplog.records
        if "open failed" in r.getMessage()
    ]
    # each failed attempt doubles the wait, up to the limit: 1x, 2x, 4x, 4x, ...
    want = [initial_s, 2 * initial_s] + [4 * initial_s] * (len(delays) - 2)
    assert delays == pytest.approx(want, rel=1e-3)
    # attempts at 0, 1, 3, 7, 11, 15, 19 x initial in 20 x initial (fewer on a busy machine)
    assert 4 <= len(delays) <= 7
    assert len(link.gaps) == 1  # one gap, however many attempts


def test_udpin_port_busy_at_start_is_retried_until_free():
    blocker = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    blocker.bind((LOCALHOST, 0))
    port = blocker.getsockname()[1]
    cfg = LinkConfig(f"udpin:{LOCALHOST}:{port}", **FAST)
    t_open = time.time()
    with Link(cfg) as link:
        assert not link.is_open
        got, done = run_link(link, 0.5, ((0.2, blocker.close),))
        assert link.is_open and got == []
        assert len(link.gaps) == 1
        gap = link.gaps[0]
        assert gap.kind == "disconnect" and "in use" in gap.reason
        assert t_open <= gap.start_unix_s < done["close"] < gap.end_unix_s < done["close"] + 0.35
        with AutopilotPeer(UdpEndpoint(remote=(LOCALHOST, port)), heartbeat_hz=5.0):
            got, _ = run_link(link, 0.5)
    assert gap.end_unix_s is not None and sum(y.type == "ATTITUDE" for y in got) >= 5
