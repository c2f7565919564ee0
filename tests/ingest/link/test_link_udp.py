"""The link over real UDP sockets on 127.0.0.1 against a real pymavlink autopilot stand-in.

The link runs until what a test needs has happened (counts of messages, requests, heartbeats),
never for a fixed time; what it sent is compared with what the peer got once the peer has read
everything (:meth:`support.peers.AutopilotPeer.settle`).
"""

from __future__ import annotations

import logging
import os
import socket
import time

import pytest
from pymavlink.dialects.v20 import ardupilotmega as apm

from mavframes.ingest.link.link import DEFAULT_STREAM_RATES_HZ, Link, LinkConfig

from support.peers import (
    LOCALHOST,
    AutopilotPeer,
    TcpServerEndpoint,
    UdpEndpoint,
    attitudes,
    pump,
    wait_for,
)
from support.ports import free_udp_port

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


N_GROUPS = len(DEFAULT_GROUPS)
N_INTERVALS = sum(hz > 0 for hz in DEFAULT_STREAM_RATES_HZ.values())


@pytest.fixture(scope="module")
def session():
    """A default ground-station link (udpin) and a peer, until 3 GCS heartbeats reached it."""
    port = free_udp_port()
    link = Link(LinkConfig(f"udpin:{LOCALHOST}:{port}"))
    got: list = []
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
            pump(
                link,
                lambda: (
                    len(peer.of_type("HEARTBEAT")) >= 3
                    and len(peer.of_type("COMMAND_LONG")) >= N_INTERVALS
                    and attitudes(got) >= 10
                ),
                "3 heartbeats, the requests and 10 attitudes",
                got,
            )
            peer.settle()  # the link is not running now: it sends nothing more
            sent = (link.stats.heartbeats_sent, link.stats.requests_sent)
        # the peer has stopped: what it sent is all in the link's socket, and arrives
        pump(
            link,
            lambda: (
                attitudes(got) >= len(peer.sent_attitudes)
                and sum(y.type == "HEARTBEAT" for y in got) >= len(peer.heartbeat_times)
            ),
            "every attitude and heartbeat",
            got,
        )
        t_end = time.time()
    return {"link": link, "peer": peer, "got": got, "t": (t_start, t_end), "sent": sent}


def test_gcs_heartbeats_at_1hz_with_gcs_ids(session):
    hbs = session["peer"].of_type("HEARTBEAT")
    heartbeats_sent, _ = session["sent"]
    assert len(hbs) == heartbeats_sent >= 3  # every one sent arrived
    # udpin: the first goes out when the peer is first heard from (sooner than one period: it
    # does not wait for the next tick; a failure bound), then one a second on a fixed grid: the
    # k-th never sooner than k periods after the peer's first heartbeat made the link attach
    t_heard = session["peer"].heartbeat_times[0]
    assert t_heard <= hbs[0].t_unix_s < t_heard + 1.0
    for k, hb in enumerate(hbs):
        assert hb.t_unix_s >= t_heard + k * 1.0 - 0.01, (k, hb.t_unix_s - t_heard)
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
    assert session["sent"][1] == len(rds) + len(cmds)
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
    # loopback loses nothing: every attitude the peer sent arrived, once
    assert len(atts) == len(peer.sent_attitudes) >= 10
    for m in atts:
        a = sent[m.time_boot_ms]
        assert (m.roll, m.pitch, m.yaw) == pytest.approx((a.roll, a.pitch, a.yaw), abs=1e-6)
        assert (m.get_srcSystem(), m.get_srcComponent()) == (PEER_SYSID, PEER_COMPID)
    assert sum(y.type == "HEARTBEAT" for y in got) == len(peer.heartbeat_times) >= 3
    stats = session["link"].stats
    assert stats.received == len(got) and stats.bad_frames == 0
    assert session["link"].gaps == []
    assert session["link"].autopilots == ((PEER_SYSID, PEER_COMPID),)


@pytest.mark.parametrize("transport", ["udpin", "tcp"])
def test_passive_link_sends_nothing(transport):
    if transport == "udpin":
        port = free_udp_port()
        endpoint = UdpEndpoint(remote=(LOCALHOST, port))
    else:
        endpoint = TcpServerEndpoint()
        port = endpoint.port
    cfg = LinkConfig(
        f"{transport}:{LOCALHOST}:{port}", passive=True, heartbeat_hz=20.0, request_retry_s=0.1
    )
    got: list = []
    with Link(cfg) as link, AutopilotPeer(endpoint, heartbeat_hz=5.0, attitude_hz=20.0) as peer:
        # the peer is heard ... (for many of the link's heartbeat periods and request retries)
        pump(
            link,
            lambda: sum(y.type == "HEARTBEAT" for y in got) >= 3 and attitudes(got) >= 10,
            "3 heartbeats and 10 attitudes",
            got,
        )
        peer.settle()
    assert peer.raw_bytes == 0  # ... and not one byte went back
    assert link.stats.bytes_sent == 0 and link.stats.heartbeats_sent == 0
    assert link.stats.requests_sent == 0


def test_active_link_over_same_setup_does_send():
    """The counter-check of the passive test: the same peer hears an active link."""
    port = free_udp_port()
    cfg = LinkConfig(f"udpin:{LOCALHOST}:{port}", heartbeat_hz=20.0)
    endpoint = UdpEndpoint(remote=(LOCALHOST, port))
    with Link(cfg) as link, AutopilotPeer(endpoint, heartbeat_hz=5.0, attitude_hz=20.0) as peer:
        pump(link, lambda: len(peer.of_type("HEARTBEAT")) >= 5, "5 GCS heartbeats")
    assert peer.raw_bytes > 0 and link.stats.heartbeats_sent >= 5


def test_mavlink1_switch_sends_version1_frames():
    port = free_udp_port()
    cfg = LinkConfig(f"udpin:{LOCALHOST}:{port}", mavlink2=False, heartbeat_hz=10.0)
    endpoint = UdpEndpoint(remote=(LOCALHOST, port))
    got: list = []

    def enough() -> bool:
        return (
            len(peer.of_type("HEARTBEAT")) >= 3
            and len(peer.of_type("COMMAND_LONG")) >= N_INTERVALS
            and attitudes(got) >= 5
        )

    with Link(cfg) as link, AutopilotPeer(endpoint, heartbeat_hz=5.0, mavlink1=True) as peer:
        pump(link, enough, "3 heartbeats, the requests and 5 attitudes", got)
        peer.settle()
    mine = peer.of_type("HEARTBEAT") + peer.of_type("REQUEST_DATA_STREAM")
    mine += peer.of_type("COMMAND_LONG")
    assert len(mine) >= 3 + N_GROUPS + N_INTERVALS
    assert {r.version for r in mine} == {1}
    assert sum(y.type == "ATTITUDE" for y in got) >= 5  # MAVLink 1 from the peer parses too


def test_mavlink1_and_2_frames_both_parse():
    from pymavlink import mavutil

    before = (os.environ.get("MAVLINK20"), mavutil.current_dialect, mavutil.mavlink)
    port = free_udp_port()
    cfg = LinkConfig(f"udpin:{LOCALHOST}:{port}")
    endpoint = UdpEndpoint(remote=(LOCALHOST, port))
    got: list = []

    def both(version: int) -> int:
        return sum(y.type == "ATTITUDE" and y.msg.get_msgbuf()[0] == version for y in got)

    with (
        Link(cfg) as link,
        AutopilotPeer(endpoint, attitude_hz=40.0, alternate_versions=True) as peer,
    ):
        pump(link, lambda: both(0xFD) >= 5 and both(0xFE) >= 5, "5 of each version", got)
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
    port = free_udp_port()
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
        got = pump(link, lambda: link.stats.datagrams == 5, "the 5 datagrams")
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
    got: list = []
    with Link(cfg) as link, AutopilotPeer(endpoint, sysid=4, heartbeat_hz=5.0) as peer:
        pump(
            link,
            lambda: (
                len(peer.of_type("HEARTBEAT")) >= 3
                and len(peer.of_type("REQUEST_DATA_STREAM")) >= N_GROUPS
                and attitudes(got) >= 5
            ),
            "3 heartbeats, the requests and 5 attitudes",
            got,
        )
        peer.settle()
    assert len(peer.of_type("HEARTBEAT")) >= 3
    assert len(peer.of_type("REQUEST_DATA_STREAM")) == len(DEFAULT_GROUPS)
    assert sum(y.type == "ATTITUDE" and y.msg.get_srcSystem() == 4 for y in got) >= 5


def test_silence_gap_is_recorded_logged_and_followed_by_new_requests(caplog):
    caplog.set_level(logging.INFO, logger="mavframes.ingest.link.link")
    port = free_udp_port()
    cfg = LinkConfig(f"udpin:{LOCALHOST}:{port}", silence_gap_s=0.3, heartbeat_hz=5.0)
    endpoint = UdpEndpoint(remote=(LOCALHOST, port))
    got: list = []
    with Link(cfg) as link, AutopilotPeer(endpoint, heartbeat_hz=5.0, attitude_hz=20.0) as peer:
        pump(link, lambda: len(peer.of_type("REQUEST_DATA_STREAM")) >= N_GROUPS
             and attitudes(got) >= 5, "5 attitudes", got)  # fmt: skip
        pause_t = time.time()
        peer.pause()  # returns once the peer sends nothing more
        pump(link, lambda: len(link.gaps) == 1, "the silence to be noticed", got)
        assert link.gaps[0].end_unix_s is None  # noticed while the silence lasts
        resume_t = time.time()
        peer.resume()
        pump(
            link,
            lambda: (
                len(peer.of_type("REQUEST_DATA_STREAM")) >= 2 * N_GROUPS
                and attitudes(got, resume_t) >= 5
            ),
            "5 attitudes and the requests again",
            got,
        )
        peer.settle()
    assert len(link.gaps) == 1
    gap = link.gaps[0]
    assert gap.kind == "silence" and "0.3 s" in gap.reason
    last_before = max(y.t_recv_unix_s for y in got if y.t_recv_unix_s < resume_t)
    first_after = min(y.t_recv_unix_s for y in got if y.t_recv_unix_s > resume_t)
    # the gap runs from the last message before the silence to the first after it
    assert gap.start_unix_s == last_before and gap.end_unix_s == first_after
    assert pause_t - 1.0 < gap.start_unix_s  # (the peer had been sending until the pause)
    assert gap.duration_s >= 0.3
    text = caplog.text
    assert "silence gap started" in text and "silence gap ended" in text
    # the autopilot may have rebooted during the silence: it is asked again
    rds = peer.of_type("REQUEST_DATA_STREAM")
    assert len(rds) == 2 * len(DEFAULT_GROUPS)
    assert sum(r.t_unix_s > resume_t for r in rds) == len(DEFAULT_GROUPS)


def test_requests_are_repeated_while_no_requested_message_arrives():
    port = free_udp_port()
    cfg = LinkConfig(f"udpin:{LOCALHOST}:{port}", request_retry_s=0.3)
    endpoint = UdpEndpoint(remote=(LOCALHOST, port))
    # heartbeats only: the autopilot never starts streaming
    per_set = N_GROUPS + N_INTERVALS
    with Link(cfg) as link, AutopilotPeer(endpoint, heartbeat_hz=5.0, attitude_hz=0.0) as peer:
        pump(link, lambda: link.stats.requests_sent >= 3 * per_set, "3 sets of requests")
        requests_sent = link.stats.requests_sent
        wait_for(
            lambda: (
                len(peer.of_type("REQUEST_DATA_STREAM") + peer.of_type("COMMAND_LONG"))
                == requests_sent
            ),
            "the requests to reach the peer",
        )
    rds = peer.of_type("REQUEST_DATA_STREAM")
    sets = requests_sent // per_set
    assert requests_sent == sets * per_set and sets >= 3  # whole sets, each complete
    assert len(rds) == sets * N_GROUPS
    assert len(peer.of_type("COMMAND_LONG")) == sets * N_INTERVALS
    # set k is sent no sooner than k retry periods after the peer's first heartbeat
    t_heard = peer.heartbeat_times[0]
    for k in range(sets):
        assert rds[k * N_GROUPS].t_unix_s >= t_heard + k * 0.3 - 0.01


def test_each_autopilot_is_asked_with_its_own_ids_and_ground_stations_are_not():
    port = free_udp_port()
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

        def asked(peer, own) -> bool:
            return any(
                (r.msg.target_system, r.msg.target_component) == own
                for r in peer.of_type("COMMAND_LONG")
            )

        pump(link, lambda: asked(a, (1, 1)) and asked(b, (2, 1)), "both autopilots asked")
        for peer in (a, b):
            peer.settle()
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


def test_a_udpin_link_listens_on_the_socket_it_is_given_and_closes_it():
    """A socket bound to port 0 beforehand: the port is held from the bind on (nothing else can
    take it), the link receives on that very socket, and closing the link closes it."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind((LOCALHOST, 0))
    port = sock.getsockname()[1]
    with pytest.raises(ValueError, match="not bound to the port"):
        Link(LinkConfig(f"udpin:{LOCALHOST}:{port + 1 if port < 65535 else port - 1}"), sock)
    link = Link(LinkConfig(f"udpin:{LOCALHOST}:{port}"), bound=sock)
    with link, AutopilotPeer(UdpEndpoint(remote=(LOCALHOST, port)), sysid=3, compid=1) as peer:
        got = pump(link, lambda: len(peer.of_type("HEARTBEAT")) >= 1, "a GCS heartbeat")
        got = pump(link, lambda: attitudes(got) >= 3, "3 attitudes", got)
    assert {(y.msg.get_srcSystem(), y.msg.get_srcComponent()) for y in got} == {(3, 1)}
    assert sock.fileno() == -1  # closed with the link


def test_a_link_never_opened_closes_the_socket_it_was_given():
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind((LOCALHOST, 0))
    Link(LinkConfig(f"udpin:{LOCALHOST}:{sock.getsockname()[1]}"), bound=sock).close()
    assert sock.fileno() == -1
