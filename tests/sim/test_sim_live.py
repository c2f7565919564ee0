"""The live autopilot over real sockets on 127.0.0.1, talking to a real pymavlink GCS."""

from __future__ import annotations

import _thread
import socket
import threading
import time
from collections import Counter
from pathlib import Path

import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from mavframes.sim import ServeResult, SimConfig, serve

from support.ports import free_tcp_port, free_udp_port
from support.proc import READY_TIMEOUT_S, bound, wait_until
from support.sim import read_tlog


class Gcs:
    """A pymavlink ground station (MAVLink 2 ardupilotmega dialect) on a real socket."""

    def __init__(self, connection: str):
        self.conn = mavutil.mavlink_connection(connection, source_system=255, source_component=190)
        self.conn.mav = mavlink2.MAVLink(self.conn, srcSystem=255, srcComponent=190)
        self.conn.first_byte = False
        self.received: list = []

    def recv(self, timeout: float = 0.2):
        msg = self.conn.recv_match(blocking=True, timeout=timeout)
        if msg is not None:
            self.received.append(msg)
        return msg

    def close(self) -> None:
        self.conn.close()


def _run(**kwargs) -> tuple[threading.Thread, dict]:
    out: dict = {}
    th = threading.Thread(target=lambda: out.update(result=serve(**kwargs)), daemon=True)
    th.start()
    return th, out


def test_udp_stream_and_set_message_interval(tmp_path: Path):
    port = free_udp_port()
    gcs = Gcs(f"udpin:127.0.0.1:{port}")
    stop = threading.Event()
    th, out = _run(
        connection=f"udpout:127.0.0.1:{port}",
        config=SimConfig(),
        speedup=4.0,
        duration_s=30.0,
        tlog=tmp_path / "live.tlog",
        stop_event=stop,
    )
    ack = None
    ack_boot_ms = None
    requested = said_hello = False
    deadline = time.monotonic() + 60.0  # a failure bound: the flight ends in 7.5 s
    try:
        while th.is_alive() and time.monotonic() < deadline:
            msg = gcs.recv()
            if msg is None:
                continue
            if msg.get_type() == "HEARTBEAT" and not said_hello:
                assert (msg.type, msg.autopilot) == (
                    mavlink2.MAV_TYPE_FIXED_WING,
                    mavlink2.MAV_AUTOPILOT_ARDUPILOTMEGA,
                )
                assert (msg.get_srcSystem(), msg.get_srcComponent()) == (1, 1)
                gcs.conn.mav.heartbeat_send(
                    mavlink2.MAV_TYPE_GCS, mavlink2.MAV_AUTOPILOT_INVALID, 0, 0, 0
                )
                said_hello = True
            if msg.get_type() == "ATTITUDE" and not requested and msg.time_boot_ms >= 90_000 + 2000:
                gcs.conn.mav.command_long_send(
                    1,
                    1,
                    mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL,
                    0,
                    mavlink2.MAVLINK_MSG_ID_ATTITUDE,
                    40_000,
                    0,
                    0,
                    0,
                    0,
                    0,
                )
                requested = True
            if msg.get_type() == "COMMAND_ACK":
                ack = msg
            if msg.get_type() == "ATTITUDE" and ack is not None and ack_boot_ms is None:
                ack_boot_ms = msg.time_boot_ms
            if (
                ack_boot_ms is not None
                and msg.get_type() == "ATTITUDE"
                and (msg.time_boot_ms > ack_boot_ms + 4000)
            ):
                stop.set()
        th.join(5.0)
    finally:
        stop.set()
        gcs.close()
    assert not th.is_alive()
    result: ServeResult = out["result"]
    assert result.stopped_by == "stop_event"
    assert ack is not None and ack.command == mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL
    assert ack.result == mavlink2.MAV_RESULT_ACCEPTED and ack.target_system == 255
    att = [m.time_boot_ms for m in gcs.received if m.get_type() == "ATTITUDE"]
    before = [t for t in att if t < ack_boot_ms - 200]
    after = [t for t in att if ack_boot_ms + 200 <= t < ack_boot_ms + 3200]
    assert len(before) >= 10
    # 10 Hz before, 25 Hz for the 3 s of flight time after the request
    assert (before[-1] - before[0]) / (len(before) - 1) == pytest.approx(100.0, abs=1.0)
    assert len(after) == pytest.approx(75, abs=2)
    kinds = Counter(m.get_type() for m in gcs.received)
    assert {"VFR_HUD", "GLOBAL_POSITION_INT", "WIND", "AOA_SSA", "SYSTEM_TIME"} <= set(kinds)
    assert result.gcs_heartbeats == 1 and result.gcs_sysid == 255
    assert result.received["COMMAND_LONG"] == 1
    assert result.rates_hz["ATTITUDE"] == 25.0
    # the tlog holds exactly what was sent
    logged = Counter(m.get_type() for m in read_tlog(tmp_path / "live.tlog"))
    assert dict(logged) == result.sent
    assert kinds["ATTITUDE"] <= result.sent["ATTITUDE"]


def test_request_data_stream_changes_a_group_rate():
    port = free_udp_port()
    gcs = Gcs(f"udpin:127.0.0.1:{port}")
    th, out = _run(connection=f"udpout:127.0.0.1:{port}", speedup=5.0, duration_s=8.0)
    requested_at = None
    try:
        while th.is_alive():
            msg = gcs.recv()
            if msg is not None and requested_at is None and msg.get_type() == "ATTITUDE":
                gcs.conn.mav.request_data_stream_send(1, 1, mavlink2.MAV_DATA_STREAM_POSITION, 2, 1)
                requested_at = msg.time_boot_ms
        th.join(5.0)
    finally:
        gcs.close()
    assert out["result"].stopped_by == "duration"
    assert out["result"].flight_time_s == pytest.approx(8.0)
    late = [
        m
        for m in gcs.received
        if m.get_type() == "GLOBAL_POSITION_INT" and m.time_boot_ms > requested_at + 500
    ]
    span_s = (late[-1].time_boot_ms - late[0].time_boot_ms) / 1000.0
    assert span_s > 4.0 and (len(late) - 1) / span_s == pytest.approx(2.0, abs=0.1)
    att = [
        m
        for m in gcs.received
        if m.get_type() == "ATTITUDE" and m.time_boot_ms > requested_at + 500
    ]
    assert len(att) / span_s > 9.0  # another group, untouched


def test_udpin_waits_for_the_gcs_to_talk_first():
    port = free_udp_port()
    stop = threading.Event()
    th, out = _run(connection=f"udpin:127.0.0.1:{port}", speedup=5.0, stop_event=stop)
    wait_until(lambda: bound(port), f"the autopilot's socket on port {port}")
    gcs = Gcs(f"udpout:127.0.0.1:{port}")
    try:
        assert gcs.recv(timeout=0.3) is None  # nothing sent before the GCS spoke
        gcs.conn.mav.heartbeat_send(mavlink2.MAV_TYPE_GCS, mavlink2.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        first = None
        deadline = time.monotonic() + READY_TIMEOUT_S
        while first is None and time.monotonic() < deadline:
            msg = gcs.recv()
            if msg is not None and msg.get_type() == "ATTITUDE":
                first = msg
        stop.set()
        th.join(5.0)
    finally:
        stop.set()
        gcs.close()
    assert first is not None
    assert first.time_boot_ms == 90_001  # the flight started when the GCS talked
    assert out["result"].gcs_heartbeats == 1 and out["result"].stopped_by == "stop_event"


def test_tcpin_serves_a_connecting_gcs():
    port = free_tcp_port()
    stop = threading.Event()
    th, out = _run(
        connection=f"tcpin:127.0.0.1:{port}",
        speedup=5.0,
        stop_event=stop,
        config=SimConfig(sysid=7),
    )
    # a bind probe, not a connection: the autopilot would take a probe for its ground station
    wait_until(lambda: bound(port, socket.SOCK_STREAM), f"the autopilot listening on {port}")
    gcs = Gcs(f"tcp:127.0.0.1:{port}")
    try:
        got = []
        deadline = time.monotonic() + READY_TIMEOUT_S
        while len(got) < 20 and time.monotonic() < deadline:
            msg = gcs.recv()
            if msg is not None and msg.get_type() == "ATTITUDE":
                got.append(msg)
        stop.set()
        th.join(5.0)
    finally:
        stop.set()
        gcs.close()
    assert len(got) == 20 and {m.get_srcSystem() for m in got} == {7}
    steps = {b.time_boot_ms - a.time_boot_ms for a, b in zip(got[:-1], got[1:], strict=True)}
    assert steps == {100}


def test_serve_is_cheap_and_stops_promptly():
    port = free_udp_port()
    stop = threading.Event()
    gcs = Gcs(f"udpin:127.0.0.1:{port}")
    th, out = _run(connection=f"udpout:127.0.0.1:{port}", speedup=1.0, stop_event=stop)
    try:
        got = 0
        while got < 10:  # 10 attitude samples heard (1 s of flight at 10 Hz), then stop
            msg = gcs.recv(timeout=READY_TIMEOUT_S)
            assert msg is not None, "the autopilot went quiet"
            got += msg.get_type() == "ATTITUDE"
        stop.set()
        th.join(READY_TIMEOUT_S)
    finally:
        stop.set()
        gcs.close()
    assert not th.is_alive()
    result = out["result"]
    assert result.stopped_by == "stop_event"
    # It stopped where it was told to: what it sent is what was heard, give or take the
    # samples in flight, and the flight time is the 10 Hz stream's.
    assert result.sent["ATTITUDE"] >= 10
    assert abs(result.sent["ATTITUDE"] - 10 * result.flight_time_s) <= 1.5


def test_ctrl_c_ends_the_run_cleanly(tmp_path: Path):
    port = free_udp_port()
    gcs = Gcs(f"udpin:127.0.0.1:{port}")
    heard: list = []

    def interrupt_after_5_attitudes() -> None:  # Ctrl-C once the flight is under way
        deadline = time.monotonic() + READY_TIMEOUT_S  # a failure bound
        while len(heard) < 5 and time.monotonic() < deadline:
            msg = gcs.recv()
            if msg is not None and msg.get_type() == "ATTITUDE":
                heard.append(msg)
        _thread.interrupt_main()

    watcher = threading.Thread(target=interrupt_after_5_attitudes, daemon=True)
    watcher.start()
    try:
        result = serve(f"udpout:127.0.0.1:{port}", speedup=2.0, tlog=tmp_path / "i.tlog")
    finally:
        watcher.join(READY_TIMEOUT_S)
        gcs.close()
    assert len(heard) == 5
    assert result.stopped_by == "interrupt"
    # at least the 5 attitudes heard (10 Hz, the first at 0 s) were flown
    assert result.flight_time_s >= 0.4 and result.sent["ATTITUDE"] >= 5
    assert sum(Counter(m.get_type() for m in read_tlog(tmp_path / "i.tlog")).values()) == sum(
        result.sent.values()
    )
