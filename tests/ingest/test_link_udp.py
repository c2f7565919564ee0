"""The link over real UDP sockets on 127.0.0.1 against a real pymavlink autopilot stand-in."""

from __future__ import annotations

import logging
import os
import time

import pytest
from pymavlink.dialects.v20 import ardupilotmega as apm

from mavframes.ingest.link import DEFAULT_STREAM_RATES_HZ, Link, LinkConfig

from peers import LOCALHOST, AutopilotPeer, TcpServerEndpoint, UdpEndpoint, free_port, run_link

PEER_SYSID, PEER_COMPID = 7, 1

# ArduPilot stream groups (MAV_DATA_STREAM ids) and rates for the default rates, worked by hand
# from ArduPlane's stream tables: EXTRA1 (10) ATTITUDE 25 / AOA_SSA 10; EXTRA2 (11) VFR_HUD 10;
# EXTRA3 (12) WIND 5 / SYSTEM_TIME 1; POSITION (6) 10; EXTENDED_STATUS (2) GPS_RAW_INT 5;
# RAW_SENSORS (1) SCALED_PRESSURE 5.
DEFAULT_GROUPS = {10: 25, 11: 10, 12: 5, 6: 10, 2: 5, 1: 5}
# Message ids of the default rates (common.xml / ardupilotmega.xml).
DEFAULT_IDS = {
    "ATTITUDE": 30,
    "ATTITUDE_QUATERNION": 31,
    "VFR_HUD": 74,
    "GLOBAL_POSITION_INT": 33,
    "LOCAL_POSITION_NED": 32,
    "GPS_RAW_INT": 24,
    "WIND": 168,
    "WIND_COV": 231,
    "AOA_SSA": 11020,
    "SCALED_PRESSURE": 29,
    "SYSTEM_TIME": 2,
}


@pytest.fixture(scope="module")
def session():
    """A default ground-station link (udpin) and a peer sending for ~2.6 s."""
    port = free_port()
    link = Link(LinkConfig(f"udpin:{LOCALHOST}:{port}"))
    with link:
        peer = AutopilotPeer(
            UdpEndpoint(remote=(LOCALHOST, port)),
            sysid=PEER_SYSID,
            compid=PEER_COMPID,
            heartbeat_hz=2.0,
            attitude_hz=20.0,
        )
        t_start = time.time()
        with peer:
            got, _ = run_link(link, 2.6)
        t_end = time.time()
    return {"link": link, "peer": peer, "got": got, "t": (t_start, t_end)}


def test_gcs_heartbeats_at_1hz_with_gcs_ids(session):
    hbs = session["peer"].of_type("HEARTBEAT")
    # udpin: the first goes out when the peer is first heard from, then one a second (2.6 s)
    assert len(hbs) == 3
    assert session["link"].stats.heartbeats_sent == 3
    assert hbs[0].t_unix_s - session["peer"].heartbeat_times[0] < 0.1
    gaps = [b.t_unix_s - a.t_unix_s for a, b in zip(hbs, hbs[1:], strict=False)]
    assert all(abs(g - 1.0) < 0.1 for g in gaps), gaps
    for r in hbs:
        m = r.msg
        assert (m.type, m.autopilot) == (apm.MAV_TYPE_GCS, apm.MAV_AUTOPILOT_INVALID)
        assert (m.get_srcSystem(), m.get_srcComponent()) == (255, 190)
        assert r.version == 2


def test_stream_requests_follow_the_autopilot_heartbeat(session):
    peer = session["peer"]
    rds = peer.of_type("REQUEST_DATA_STREAM")
    cmds = peer.of_type("COMMAND_LONG")
    assert peer.heartbeat_times
    first_hb = peer.heartbeat_times[0]
    assert all(r.t_unix_s >= first_hb for r in rds + cmds)
    # asked once: data keeps arriving, nothing was lost
    assert {r.msg.req_stream_id: r.msg.req_message_rate for r in rds} == DEFAULT_GROUPS
    assert len(rds) == len(DEFAULT_GROUPS)
    for r in rds + cmds:
        assert (r.msg.target_system, r.msg.target_component) == (PEER_SYSID, PEER_COMPID)
        assert (r.msg.get_srcSystem(), r.msg.get_srcComponent()) == (255, 190)
    assert all(r.msg.start_stop == 1 for r in rds)
    assert all(r.msg.command == 511 for r in cmds)  # MAV_CMD_SET_MESSAGE_INTERVAL
    intervals = {int(r.msg.param1): r.msg.param2 for r in cmds}
    want = {DEFAULT_IDS[n]: 1e6 / hz for n, hz in DEFAULT_STREAM_RATES_HZ.items() if hz > 0}
    assert intervals == pytest.approx(want)
    assert len(cmds) == len(want)
    # the groups go first, so the exact per-message intervals are what the autopilot keeps
    assert max(r.t_unix_s for r in rds) <= min(r.t_unix_s for r in cmds)
    assert session["link"].stats.requests_sent == len(rds) + len(cmds)


def test_messages_arrive_intact_in_order_with_receive_times(session):
    got, peer = session["got"], session["peer"]
    t_start, t_end = session["t"]
    times = [y.t_recv_unix_s for y in got]
    assert times == sorted(times)
    assert t_start <= times[0] and times[-1] <= t_end
    sent = {a.time_boot_ms: a for a in peer.sent_attitudes}
    atts = [y.msg for y in got if y.type == "ATTITUDE"]
    # loopback loses nothing: every attitude the peer sent arrived, but for the few it may have
    # sent after the link stopped reading (a count, whatever the machine's speed)
    assert len(atts) >= 10 and len(atts) >= len(peer.sent_attitudes) - 3
    for m in atts:
        a = sent[m.time_boot_ms]
        assert (m.roll, m.pitch, m.yaw) == pytest.approx((a.roll, a.pitch, a.yaw), abs=1e-6)
        assert (m.get_srcSystem(), m.get_srcComponent()) == (PEER_SYSID, PEER_COMPID)
    assert sum(y.type == "HEARTBEAT" for y in got) >= 5
    stats = session["link"].stats
    assert stats.received == len(got) and stats.bad_frames == 0
    assert session["link"].gaps == []
    assert session["link"].autopilots == ((PEER_SYSID, PEER_COMPID),)


@pytest.mark.parametrize("transport", ["udpin", "tcp"])
def test_passive_link_sends_nothing(transport):
    if transport == "udpin":
        port = free_port()
        endpoint = UdpEndpoint(remote=(LOCALHOST, port))
    else:
        endpoint = TcpServerEndpoint()
        port = endpoint.port
    cfg = LinkConfig(
        f"{transport}:{LOCALHOST}:{port}", passive=True, heartbeat_hz=20.0, request_retry_s=0.1
    )
    with Link(cfg) as link, AutopilotPeer(endpoint, heartbeat_hz=5.0, attitude_hz=20.0) as peer:
        got, _ = run_link(link, 1.0)
        time.sleep(0.1)
    assert sum(y.type == "HEARTBEAT" for y in got) >= 3  # the peer was heard ...
    assert sum(y.type == "ATTITUDE" for y in got) >= 10
    assert peer.raw_bytes == 0  # ... and not one byte went back
    assert link.stats.bytes_sent == 0 and link.stats.heartbeats_sent == 0
    assert link.stats.requests_sent == 0


def test_active_link_over_same_setup_does_send():
    """The counter-check of the passive test: the same peer hears an active link."""
    port = free_port()
    cfg = LinkConfig(f"udpin:{LOCALHOST}:{port}", heartbeat_hz=20.0)
    endpoint = UdpEndpoint(remote=(LOCALHOST, port))
    with Link(cfg) as link, AutopilotPeer(endpoint, heartbeat_hz=5.0, attitude_hz=20.0) as peer:
        run_link(link, 0.5)
        time.sleep(0.1)
    assert peer.raw_bytes > 0 and len(peer.of_type("HEARTBEAT")) >= 5


def test_mavlink1_switch_sends_version1_frames():
    port = free_port()
    cfg = LinkConfig(f"udpin:{LOCALHOST}:{port}", mavlink2=False, heartbeat_hz=10.0)
    endpoint = UdpEndpoint(remote=(LOCALHOST, port))
    with Link(cfg) as link, AutopilotPeer(endpoint, heartbeat_hz=5.0, mavlink1=True) as peer:
        got, _ = run_link(link, 0.6)
        time.sleep(0.1)
    mine = peer.of_type("HEARTBEAT") + peer.of_type("REQUEST_DATA_STREAM")
    mine += peer.of_type("COMMAND_LONG")
    assert len(peer.of_type("HEARTBEAT")) >= 3 and len(mine) >= 3 + 6 + 11
    assert {r.version for r in mine} == {1}
    assert sum(y.type == "ATTITUDE" for y in got) >= 5  # MAVLink 1 from the peer parses too


def test_mavlink1_and_2_frames_both_parse():
    from pymavlink import mavutil

    before = (os.environ.get("MAVLINK20"), mavutil.current_dialect, mavutil.mavlink)
    port = free_port()
    cfg = LinkConfig(f"udpin:{LOCALHOST}:{port}")
    endpoint = UdpEndpoint(remote=(LOCALHOST, port))
    with (
        Link(cfg) as link,
        AutopilotPeer(endpoint, attitude_hz=40.0, alternate_versions=True) as peer,
    ):
        got, _ = run_link(link, 0.6)
    sent = {a.time_boot_ms: a for a in peer.sent_attitudes}
    versions = []
    for y in got:
        if y.type != "ATTITUDE":
            continue
        a = sent[y.msg.time_boot_ms]
        wire = 2 if y.msg.get_msgbuf()[0] == 0xFD else 1
        assert wire == a.version
        assert y.msg.roll == pytest.approx(a.roll, abs=1e-6)
        versions.append(wire)
    assert versions.count(1) >= 5 and versions.count(2) >= 5
    assert link.stats.bad_frames == 0
    # pymavlink's process-wide dialect and version were left alone
    assert (os.environ.get("MAVLINK20"), mavutil.current_dialect, mavutil.mavlink) == before


def test_bad_bytes_are_counted_not_yielded():
    port = free_port()
    cfg = LinkConfig(f"udpin:{LOCALHOST}:{port}")
    endpoint = UdpEndpoint(remote=(LOCALHOST, port))
    mav = apm.MAVLink(None, srcSystem=1, srcComponent=1)
    hb = mav.heartbeat_encode(apm.MAV_TYPE_FIXED_WING, apm.MAV_AUTOPILOT_ARDUPILOTMEGA, 0, 0, 4)
    good_hb = hb.pack(mav)
    good_att = apm.MAVLink_attitude_message(1000, 0.1, 0.2, 0.3, 0, 0, 0).pack(mav)
    bad_crc = bytearray(apm.MAVLink_attitude_message(2000, 0.5, 0.5, 0.5, 0, 0, 0).pack(mav))
    bad_crc[-1] ^= 0xFF
    junk = b"\x00\x01\x02not mavlink\x10"
    good_v1 = apm.MAVLink_attitude_message(3000, -0.1, 0.0, 0.0, 0, 0, 0).pack(
        mav, force_mavlink1=True
    )
    with Link(cfg) as link:
        for datagram in (good_hb, junk, bytes(bad_crc), good_att, junk + good_v1):
            endpoint.send(datagram)
        got, _ = run_link(link, 0.3)
    endpoint.close()
    assert [(y.type, getattr(y.msg, "time_boot_ms", None)) for y in got] == [
        ("HEARTBEAT", None),
        ("ATTITUDE", 1000),
        ("ATTITUDE", 3000),
    ]
    assert link.stats.bad_frames == 3  # junk, the frame with the broken CRC, junk again
    assert link.stats.bad_bytes == 2 * len(junk) + len(bad_crc)
    assert link.stats.received == 3


def test_udpout_link_is_answered_by_the_peer():
    endpoint = UdpEndpoint()  # bound; answers whoever sends first
    cfg = LinkConfig(f"udpout:{LOCALHOST}:{endpoint.port}", heartbeat_hz=5.0)
    with Link(cfg) as link, AutopilotPeer(endpoint, sysid=4, heartbeat_hz=5.0) as peer:
        got, _ = run_link(link, 0.8)
    assert len(peer.of_type("HEARTBEAT")) >= 3
    assert len(peer.of_type("REQUEST_DATA_STREAM")) == len(DEFAULT_GROUPS)
    assert sum(y.type == "ATTITUDE" and y.msg.get_srcSystem() == 4 for y in got) >= 5


def test_silence_gap_is_recorded_logged_and_followed_by_new_requests(caplog):
    caplog.set_level(logging.INFO, logger="mavframes.ingest.link")
    port = free_port()
    cfg = LinkConfig(f"udpin:{LOCALHOST}:{port}", silence_gap_s=0.3, heartbeat_hz=5.0)
    endpoint = UdpEndpoint(remote=(LOCALHOST, port))
    with Link(cfg) as link, AutopilotPeer(endpoint, heartbeat_hz=5.0, attitude_hz=20.0) as peer:
        got, done = run_link(link, 1.8, ((0.4, peer.pause), (1.2, peer.resume)))
        time.sleep(0.05)
    assert len(link.gaps) == 1
    gap = link.gaps[0]
    assert gap.kind == "silence" and "0.3 s" in gap.reason
    last_before = max(y.t_recv_unix_s for y in got if y.t_recv_unix_s < done["resume"])
    first_after = min(y.t_recv_unix_s for y in got if y.t_recv_unix_s > done["resume"])
    assert gap.start_unix_s == last_before
    assert gap.end_unix_s == first_after
    assert done["pause"] - 0.1 < gap.start_unix_s <= done["pause"] + 0.01
    assert done["resume"] < gap.end_unix_s < done["resume"] + 0.1
    assert gap.duration_s == pytest.approx(0.8, abs=0.12)
    text = caplog.text
    assert "silence gap started" in text and "silence gap ended" in text
    # the autopilot may have rebooted during the silence: it is asked again
    rds = peer.of_type("REQUEST_DATA_STREAM")
    assert len(rds) == 2 * len(DEFAULT_GROUPS)
    assert sum(r.t_unix_s > done["resume"] for r in rds) == len(DEFAULT_GROUPS)


def test_requests_are_repeated_while_no_requested_message_arrives():
    port = free_port()
    cfg = LinkConfig(f"udpin:{LOCALHOST}:{port}", request_retry_s=0.3)
    endpoint = UdpEndpoint(remote=(LOCALHOST, port))
    # heartbeats only: the autopilot never starts streaming
    with Link(cfg) as link, AutopilotPeer(endpoint, heartbeat_hz=5.0, attitude_hz=0.0) as peer:
        run_link(link, 1.1)
        time.sleep(0.05)
    sets = len(peer.of_type("REQUEST_DATA_STREAM")) / len(DEFAULT_GROUPS)
    assert sets in (3.0, 4.0)  # at ~0, 0.3, 0.6, 0.9 s after the first heartbeat
    requested = [n for n in DEFAULT_IDS if DEFAULT_STREAM_RATES_HZ[n] > 0]
    assert len(peer.of_type("COMMAND_LONG")) == sets * len(requested)


def test_each_autopilot_is_asked_with_its_own_ids_and_ground_stations_are_not():
    port = free_port()
    cfg = LinkConfig(f"udpin:{LOCALHOST}:{port}", stream_rates_hz={"ATTITUDE": 10.0})
    other_gcs = UdpEndpoint(remote=(LOCALHOST, port))
    mav = apm.MAVLink(None, srcSystem=254, srcComponent=190)
    gcs_hb = mav.heartbeat_encode(apm.MAV_TYPE_GCS, apm.MAV_AUTOPILOT_INVALID, 0, 0, 4).pack(mav)
    with (
        Link(cfg) as link,
        AutopilotPeer(UdpEndpoint(remote=(LOCALHOST, port)), sysid=1, compid=1) as a,
        AutopilotPeer(UdpEndpoint(remote=(LOCALHOST, port)), sysid=2, compid=1) as b,
    ):
        for _ in range(3):
            other_gcs.send(gcs_hb)
        run_link(link, 0.6)
        time.sleep(0.05)
    other_gcs.close()
    seen = set()
    for peer, own in ((a, (1, 1)), (b, (2, 1))):
        targets = {
            (r.msg.target_system, r.msg.target_component)
            for r in peer.of_type("REQUEST_DATA_STREAM") + peer.of_type("COMMAND_LONG")
        }
        assert own in targets  # (udpin also sends it what was meant for the other)
        seen |= targets
    assert seen == {(1, 1), (2, 1)}  # nothing for the other ground station (254)
    assert set(link.autopilots) == {(1, 1), (2, 1)}
    assert link.stats.requests_sent == 2 * (1 + 1)  # EXTRA1 + one interval, per autopilot
