"""Connection strings, link configuration and the stream-request plan (no sockets)."""

from __future__ import annotations

import dataclasses
import math
import pickle

import pytest
from pymavlink.dialects.v20 import ardupilotmega as apm

from mavframes.ingest.link.link import (
    DEFAULT_STREAM_RATES_HZ,
    ConnectionStringError,
    Link,
    LinkConfig,
    parse_connection,
)
from mavframes.ingest.link.requests import plan_requests, request_messages


@pytest.mark.parametrize(
    ("text", "kind", "host", "port"),
    [
        ("udpin:0.0.0.0:14550", "udpin", "0.0.0.0", 14550),
        ("udp:127.0.0.1:14551", "udpin", "127.0.0.1", 14551),
        ("udpout:192.168.1.10:14550", "udpout", "192.168.1.10", 14550),
        ("tcp:localhost:5760", "tcp", "localhost", 5760),
        ("TCPIN:0.0.0.0:5762", "tcpin", "0.0.0.0", 5762),
    ],
)
def test_network_forms(text, kind, host, port):
    spec = parse_connection(text, 57600)
    assert (spec.kind, spec.host, spec.port) == (kind, host, port)
    assert spec.mavutil_device == f"{kind}:{host}:{port}"


@pytest.mark.parametrize(
    ("text", "baud", "device", "want_baud"),
    [
        ("/dev/ttyUSB0", 57600, "/dev/ttyUSB0", 57600),
        ("/dev/ttyACM0,115200", 57600, "/dev/ttyACM0", 115200),
        # a by-path name holds ':' (pymavlink would open it as UDP)
        (
            "/dev/serial/by-path/pci-0000:00:14.0-usb-0:1:1.0-port0",
            921600,
            "/dev/serial/by-path/pci-0000:00:14.0-usb-0:1:1.0-port0",
            921600,
        ),
        ("COM3", 57600, "COM3", 57600),
        ("COM12,9600", 57600, "COM12", 9600),
    ],
)
def test_serial_forms(text, baud, device, want_baud):
    spec = parse_connection(text, baud)
    assert (spec.kind, spec.device, spec.baud) == ("serial", device, want_baud)
    assert spec.mavutil_device == device


@pytest.mark.parametrize(
    ("text", "says"),
    [
        ("", "empty"),
        ("localhost:14550", "did you mean udpin:localhost:14550"),
        ("14550", "not a link type"),
        ("udpin:14550", "HOST:PORT"),
        ("udpin:0.0.0.0:port", "not a number"),
        ("tcp:127.0.0.1:70000", "outside 1..65535"),
        ("tcp:127.0.0.1:0", "outside 1..65535"),
        ("tcp::5760", "host"),
        ("udpin:[::1]:14550", "HOST:PORT"),
        ("mcast:239.255.145.50:14550", "not supported"),
        ("/data/flight.tlog", "log file"),
        ("/dev/ttyUSB0,fast", "baud 'fast'"),
        ("/dev/ttyUSB0,0", "must be positive"),
        ("flight", "not a link type"),
    ],
)
def test_malformed_strings_are_refused_in_one_line(text, says):
    with pytest.raises(ConnectionStringError) as info:
        parse_connection(text, 57600)
    message = str(info.value)
    assert isinstance(info.value, ValueError)
    assert "\n" not in message
    assert says in message
    assert "udpin:HOST:PORT" in message and "serial device path" in message


def test_config_refuses_bad_values():
    with pytest.raises(ConnectionStringError):
        LinkConfig("localhost:14550")
    with pytest.raises(ValueError, match="dialect 'nosuch'"):
        LinkConfig("udpin:127.0.0.1:14550", dialect="nosuch")
    with pytest.raises(ValueError, match="unknown message 'NOT_A_MESSAGE'"):
        LinkConfig("udpin:127.0.0.1:14550", stream_rates_hz={"NOT_A_MESSAGE": 1.0})
    with pytest.raises(ValueError, match="finite number >= 0"):
        LinkConfig("udpin:127.0.0.1:14550", stream_rates_hz={"ATTITUDE": -1.0})
    with pytest.raises(ValueError, match="finite number >= 0"):
        LinkConfig("udpin:127.0.0.1:14550", stream_rates_hz={"ATTITUDE": math.nan})
    with pytest.raises(ValueError, match="source_system"):
        LinkConfig("udpin:127.0.0.1:14550", source_system=0)
    with pytest.raises(ValueError, match="heartbeat_hz"):
        LinkConfig("udpin:127.0.0.1:14550", heartbeat_hz=0.0)
    with pytest.raises(ValueError, match="reconnect_max_s"):
        LinkConfig("tcp:127.0.0.1:5760", reconnect_initial_s=2.0, reconnect_max_s=1.0)
    with pytest.raises(ValueError, match="passive udpout"):
        LinkConfig("udpout:127.0.0.1:14550", passive=True)


def test_config_defaults_and_normalised_rates():
    cfg = LinkConfig("udpin:0.0.0.0:14550")
    assert (cfg.source_system, cfg.source_component, cfg.dialect) == (255, 190, "ardupilotmega")
    assert cfg.mavlink2 and not cfg.passive and cfg.heartbeat_hz == 1.0
    assert dict(cfg.stream_rates_hz) == dict(DEFAULT_STREAM_RATES_HZ)
    lower = LinkConfig("udpin:0.0.0.0:14550", stream_rates_hz={"attitude": 4})
    assert dict(lower.stream_rates_hz) == {"ATTITUDE": 4.0}
    with pytest.raises(TypeError, match="read-only"):
        lower.stream_rates_hz["ATTITUDE"] = 5.0
    with pytest.raises(TypeError, match="read-only"):
        lower.stream_rates_hz.update(WIND=1.0)
    # a plain frozen dataclass otherwise: asdict, replace, pickle
    assert dataclasses.asdict(lower)["stream_rates_hz"] == {"ATTITUDE": 4.0}
    assert dataclasses.replace(lower, passive=True).stream_rates_hz == {"ATTITUDE": 4.0}
    assert pickle.loads(pickle.dumps(lower)) == lower


def test_default_rates_name_the_messages_mavframes_reads():
    want = {
        "ATTITUDE": 25,
        "VFR_HUD": 10,
        "GLOBAL_POSITION_INT": 10,
        "LOCAL_POSITION_NED": 10,
        "GPS_RAW_INT": 5,
        "WIND": 5,
        "WIND_COV": 5,
        "AOA_SSA": 10,
        "SCALED_PRESSURE": 5,
        "SYSTEM_TIME": 1,
        "ATTITUDE_QUATERNION": 0,  # used when sent, not asked for (radio bandwidth)
    }
    assert dict(DEFAULT_STREAM_RATES_HZ) == want


def test_plan_maps_messages_to_ardupilot_stream_groups():
    # Hand-worked from ArduPlane's GCS_Mavlink.cpp stream tables: EXTRA1 holds ATTITUDE and
    # AOA_SSA (fastest 25 Hz), EXTRA2 VFR_HUD, EXTRA3 WIND and SYSTEM_TIME, POSITION both
    # position messages, EXTENDED_STATUS GPS_RAW_INT, RAW_SENSORS SCALED_PRESSURE.
    plan = plan_requests(dict(DEFAULT_STREAM_RATES_HZ), apm)
    assert dict(plan.groups) == {
        apm.MAV_DATA_STREAM_EXTRA1: 25,
        apm.MAV_DATA_STREAM_EXTRA2: 10,
        apm.MAV_DATA_STREAM_EXTRA3: 5,
        apm.MAV_DATA_STREAM_POSITION: 10,
        apm.MAV_DATA_STREAM_EXTENDED_STATUS: 5,
        apm.MAV_DATA_STREAM_RAW_SENSORS: 5,
    }
    intervals = dict(plan.intervals)
    assert intervals[30] == pytest.approx(40_000.0)  # ATTITUDE, id 30, 25 Hz
    assert intervals[231] == pytest.approx(200_000.0)  # WIND_COV, id 231, 5 Hz
    assert intervals[11020] == pytest.approx(100_000.0)  # AOA_SSA, id 11020, 10 Hz
    assert intervals[2] == pytest.approx(1_000_000.0)  # SYSTEM_TIME, id 2, 1 Hz
    assert len(intervals) == 10  # every default message but ATTITUDE_QUATERNION (rate 0)
    assert 31 not in intervals


def test_plan_rounds_group_rates_up_and_skips_zero_rates():
    plan = plan_requests({"ATTITUDE": 0.5, "VFR_HUD": 0.0, "WIND": 2.2}, apm)
    assert dict(plan.groups) == {apm.MAV_DATA_STREAM_EXTRA1: 1, apm.MAV_DATA_STREAM_EXTRA3: 3}
    assert dict(plan.intervals) == {30: pytest.approx(2e6), 168: pytest.approx(1e6 / 2.2)}
    assert plan.names == {"ATTITUDE", "WIND"}


def test_request_messages_encode_and_decode_with_pymavlink():
    plan = plan_requests({"ATTITUDE": 25.0, "WIND_COV": 4.0}, apm)
    sender = apm.MAVLink(None, srcSystem=255, srcComponent=190)
    receiver = apm.MAVLink(None)
    wire = b"".join(m.pack(sender) for m in request_messages(sender, plan, 7, 1))
    got = receiver.parse_buffer(wire)
    types = [m.get_type() for m in got]
    assert types == ["REQUEST_DATA_STREAM", "COMMAND_LONG", "COMMAND_LONG"]
    rds = got[0]
    assert (rds.target_system, rds.target_component) == (7, 1)
    assert (rds.req_stream_id, rds.req_message_rate, rds.start_stop) == (10, 25, 1)
    cmds = {
        (c.command, int(c.param1), c.param2, c.target_system, c.target_component) for c in got[1:]
    }
    assert cmds == {(511, 30, 40_000.0, 7, 1), (511, 231, 250_000.0, 7, 1)}


def test_link_construction_opens_nothing():
    # a port nobody listens on: constructing the link must not try to connect
    link = Link(LinkConfig("tcp:127.0.0.1:9", reconnect_initial_s=0.01, reconnect_max_s=0.02))
    assert not link.connected and link.gaps == []
    link.close()
