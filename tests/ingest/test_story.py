"""The flight's story (modes, arming, STATUSTEXT) on real logs and on logs built to order.

Truth: the mode numbers of the firmware's own sources (ArduPlane ``mode.h``: MANUAL 0, CIRCLE 1,
FBWA 5, AUTO 10, RTL 11, TAKEOFF 13, GUIDED 15, INITIALISING 16, QLOITER 19, QLAND 20;
ArduCopter ``mode.h``: STABILIZE 0, AUTO 3, LOITER 5, RTL 6; Rover: MANUAL 0, AUTO 10; ArduSub:
MANUAL 19; PX4 ``px4_custom_mode.h``: main POSCTL 3, AUTO 4 with sub MISSION 4 and RTL 5, packed
as ``main << 16 | sub << 24``), what the manifests say was flown, and pymavlink's message-by-
message reader with its own ``mode_string_v10`` as an independent path through the file.
"""

from __future__ import annotations

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav2

from mavframes.ingest.dialect import wanted_types
from mavframes.ingest.inputs import to_si
from mavframes.ingest.logs.tlog import decode_tlog
from mavframes.ingest.story import (
    CHUNK_CHARS,
    OPEN_MESSAGES,
    StoryTracker,
    armed_at,
    boot_clock,
    flight_events,
    mode_at,
    mode_name,
)
from mavframes.tables import SEVERITY_NOTICE as NOTICE

from support.tlog import TlogBuilder, pymavlink_read

ARDUPILOT, PX4, INVALID = 3, 12, 8
FIXED_WING, QUAD, GCS, ROVER, SUB, VTOL_TILT = 1, 2, 6, 10, 12, 21
CUSTOM, ARMED = 1, 128


def _si(path):
    log = decode_tlog(path, types=wanted_types("ardupilotmega"))
    return {n: to_si(n, c) for n, c in log.messages.items() if len(c["t_unix_s"])}


def _modes(ev, sysid=1, compid=1):
    m = ev.of(sysid, compid, ("mode",))
    return m.text.tolist()


# -- mode names ---------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("autopilot", "mav_type", "custom_mode", "name"),
    [
        (ARDUPILOT, FIXED_WING, 0, "MANUAL"),
        (ARDUPILOT, FIXED_WING, 10, "AUTO"),
        (ARDUPILOT, FIXED_WING, 13, "TAKEOFF"),
        (ARDUPILOT, VTOL_TILT, 19, "QLOITER"),
        (ARDUPILOT, QUAD, 0, "STABILIZE"),
        (ARDUPILOT, QUAD, 5, "LOITER"),
        (ARDUPILOT, QUAD, 6, "RTL"),
        (ARDUPILOT, ROVER, 10, "AUTO"),
        (ARDUPILOT, SUB, 19, "MANUAL"),
        (PX4, FIXED_WING, 3 << 16, "POSCTL"),
        (PX4, QUAD, 4 << 16 | 4 << 24, "MISSION"),
        (PX4, QUAD, 4 << 16 | 5 << 24, "RTL"),
    ],
)
def test_mode_names_follow_the_firmware(autopilot, mav_type, custom_mode, name):
    assert mode_name(autopilot, mav_type, CUSTOM | ARMED, custom_mode) == name


def test_unknown_modes_say_their_number():
    assert mode_name(ARDUPILOT, FIXED_WING, CUSTOM, 250) == "Mode(250)"
    assert mode_name(ARDUPILOT, FIXED_WING, 0, 10) == "Mode(0x00000000)"  # no custom mode flag
    assert mode_name(10, FIXED_WING, CUSTOM, 4) == "Mode(4)"  # MatrixPilot: no table
    assert mode_name(PX4, QUAD, CUSTOM, 99 << 16) == f"Mode({99 << 16})"


# -- built logs ----------------------------------------------------------------------------------


def _heartbeat(mav_type, custom_mode, armed, autopilot=ARDUPILOT):
    return mav2.MAVLink_heartbeat_message(
        mav_type, autopilot, CUSTOM | (ARMED if armed else 0), custom_mode, 4, 3
    )


def _flight_log(tmp_path, mav_type, script, autopilot=ARDUPILOT):
    """A 10 Hz ATTITUDE stream (boot clock = wall clock - t0) with a heartbeat per second
    following ``script`` [(seconds, custom_mode, armed)], and a ground station beside it."""
    b = TlogBuilder()
    t0_s = b.t_us * 1e-6
    for i in range(10 * int(script[-1][0] + 3)):
        t = i * 0.1
        b.add(
            mav2.MAVLink_attitude_message(int(round(t * 1000)), 0, 0, 0, 0, 0, 0),
            dt_us=0 if i == 0 else 100_000,
        )
        if i % 10 == 5:
            mode, armed = next((m, a) for s, m, a in reversed(script) if s <= t)
            b.add(_heartbeat(mav_type, mode, armed, autopilot), dt_us=0)
            b.add(mav2.MAVLink_heartbeat_message(GCS, INVALID, 0, 0, 0, 3), sysid=255, dt_us=0)
    return b.write(tmp_path / "built.tlog"), t0_s


@pytest.mark.parametrize(
    ("mav_type", "autopilot", "modes", "names"),
    [
        (FIXED_WING, ARDUPILOT, (0, 13, 10, 11), ["MANUAL", "TAKEOFF", "AUTO", "RTL"]),
        (QUAD, ARDUPILOT, (0, 5, 3, 6), ["STABILIZE", "LOITER", "AUTO", "RTL"]),
        (ROVER, ARDUPILOT, (0, 10, 0, 10), ["MANUAL", "AUTO", "MANUAL", "AUTO"]),
        (SUB, ARDUPILOT, (19, 0, 19, 0), ["MANUAL", "STABILIZE", "MANUAL", "STABILIZE"]),
        (
            QUAD,
            PX4,
            (3 << 16, 4 << 16 | 4 << 24, 4 << 16 | 5 << 24, 3 << 16),
            ["POSCTL", "MISSION", "RTL", "POSCTL"],
        ),
    ],
)
def test_built_log_modes_arming_and_both_clocks(tmp_path, mav_type, autopilot, modes, names):
    script = [(0.0, modes[0], False), (3.0, modes[1], True), (6.0, modes[2], True)]
    script += [(9.0, modes[3], True), (12.0, modes[3], False)]
    path, t0_s = _flight_log(tmp_path, mav_type, script, autopilot)
    ev = flight_events(_si(path))
    assert set(zip(ev.sysid.tolist(), ev.compid.tolist(), strict=True)) == {(1, 1)}  # no GCS
    assert _modes(ev) == names
    # The first heartbeat after each change is at .5 s: 0.5, 3.5, 6.5, 9.5 s of boot clock.
    mode_rows = ev.of(1, 1, ("mode",))
    np.testing.assert_allclose(mode_rows.t_boot_s, [0.5, 3.5, 6.5, 9.5], atol=1e-6)
    np.testing.assert_allclose(mode_rows.t_unix_s - t0_s, [0.5, 3.5, 6.5, 9.5], atol=1e-6)
    assert (mode_rows.severity == NOTICE).all()
    arming = ev.of(1, 1, ("arm", "disarm"))
    assert arming.kind.tolist() == ["arm", "disarm"]
    np.testing.assert_allclose(arming.t_boot_s, [3.5, 12.5], atol=1e-6)
    # Per-sample lookups between the heartbeats: the mode set by the last heartbeat before.
    x = np.arange(0.05, 14.0, 0.1)
    got = mode_at(ev, 1, 1, t0_s + x)
    want = ["" if v < 0.5 else names[min(int((v - 0.5) // 3), 3)] for v in x]
    assert got.tolist() == want
    assert armed_at(ev, 1, 1, t0_s + x).tolist() == [3.5 < v < 12.5 for v in x]


def test_chunked_statustext_is_joined(tmp_path):
    b = TlogBuilder()
    long_a = "A" * 50 + "B" * 50 + "the end"
    long_b = "second message, " * 4
    chunks_a = [long_a[i : i + 50] for i in range(0, len(long_a), 50)]
    chunks_b = [long_b[i : i + 50] for i in range(0, len(long_b), 50)]
    b.add(mav2.MAVLink_attitude_message(0, 0, 0, 0, 0, 0, 0), dt_us=0)
    b.add(mav2.MAVLink_statustext_message(6, b"single line", 0, 0))
    # The chunks of two long messages interleaved, then the first id reused by a new message.
    for k in range(3):
        b.add(mav2.MAVLink_statustext_message(4, chunks_a[k].encode(), 7, k))
        if k < len(chunks_b):
            b.add(mav2.MAVLink_statustext_message(2, chunks_b[k].encode(), 8, k))
    b.add(mav2.MAVLink_statustext_message(3, b"reused id", 7, 0))
    b.add(mav2.MAVLink_attitude_message(1000, 0, 0, 0, 0, 0, 0))
    ev = flight_events(_si(b.write(tmp_path / "st.tlog")))
    assert ev.kind.tolist() == ["text"] * 4
    assert ev.text.tolist() == ["single line", long_a, long_b, "reused id"]
    assert ev.severity.tolist() == [6, 4, 2, 3]
    assert ev.level() == ["INFO", "WARNING", "CRITICAL", "ERROR"]


def test_a_short_chunk_ends_a_message_and_open_ones_are_bounded():
    """MAVLink's STATUSTEXT chunking, one message at a time (the rules replay and live share):
    a chunk shorter than the field held its NUL and ends the message; a sender keeps at most
    OPEN_MESSAGES messages open, the oldest closed as it stands when one more begins."""
    assert CHUNK_CHARS == 50
    tr = StoryTracker()
    full = "x" * CHUNK_CHARS
    assert tr.statustext("a0", 1, 1, full, 6, 5, 0) == []
    assert tr.has_open(1, 1)
    assert tr.statustext("a1", 1, 1, "end", 6, 5, 1) == [("a0", "text", full + "end", 6)]
    # counting on after the end: a new message, not a continuation
    assert tr.statustext("b", 1, 1, "later", 3, 5, 2) == [("b", "text", "later", 3)]
    assert not tr.has_open(1, 1)
    # a hostile sender opening ever new ids never holds more than OPEN_MESSAGES of them
    closed = []
    for i in range(1, 2001):
        closed += tr.statustext(i, 2, 1, full, 6, i, 0)
    closed += tr.flush(2, 1)
    assert [c[0] for c in closed] == list(range(1, 2001))
    assert all(c[2] == full for c in closed)
    tr2 = StoryTracker()
    for i in range(1, OPEN_MESSAGES + 1):
        assert tr2.statustext(i, 2, 1, full, 6, i, 0) == []
    assert tr2.statustext(99, 2, 1, full, 6, 99, 0) == [(1, "text", full, 6)]
    # a non-autopilot's heartbeats make no events; an autopilot's first, armed: mode and arm
    assert tr.heartbeat(0, 9, 1, INVALID, FIXED_WING, CUSTOM | ARMED, 10) == []
    assert tr.heartbeat(0, 9, 2, ARDUPILOT, GCS, CUSTOM | ARMED, 10) == []
    assert tr.heartbeat(0, 9, 3, ARDUPILOT, FIXED_WING, CUSTOM | ARMED, 10) == [
        (0, "mode", "AUTO", NOTICE),
        (0, "arm", "ARMED", NOTICE),
    ]
    assert tr.heartbeat(1, 9, 3, ARDUPILOT, FIXED_WING, CUSTOM | ARMED, 10) == []


def test_boot_clock_never_runs_past_the_next_message():
    # A sped-up log: the wall clock moves 1 s while the boot clock moves 10 s.
    si = {
        "ATTITUDE": {
            "t_unix_s": np.array([100.0, 101.0]),
            "t_boot_s": np.array([50.0, 60.0]),
            "sysid": np.array([1, 1]),
            "compid": np.array([1, 1]),
            "file_order": np.array([0, 10]),
        }
    }
    got = boot_clock(si, 1, 1, np.array([100.5, 101.5, 99.0, 200.0]), np.array([5, 11, -1, 12]))
    np.testing.assert_allclose(got[:3], [50.5, 60.5, 49.0])
    assert np.isnan(got[3])  # 99 s of wall clock after the last boot-clock message
    assert np.isnan(boot_clock(si, 2, 1, np.array([100.0]), np.array([1]))).all()


# -- real logs -----------------------------------------------------------------------------------

FLOWN = {
    # log: (sysid, modes in order) - what the manifests say was flown, named after the firmware.
    "ap_plane47_sitl_wind8_from270.tlog": (1, ["INITIALISING", "MANUAL", "AUTO"]),
    "ap_plane45_sitl_arspd.tlog": (1, ["INITIALISING", "MANUAL", "TAKEOFF", "RTL"]),
    "ap_quadplane310_sitl_uavlogviewer.tlog": (1, ["QLOITER", "CIRCLE", "GUIDED", "QLAND"]),
    "ap_tiltrotor46_sitl_ground.tlog": (2, ["INITIALISING", "MANUAL", "FBWA", "GUIDED"]),
    "real_copter_dronekit_flight.tlog": (
        1,
        [
            "STABILIZE",
            "LOITER",
            "AUTO",
            "LOITER",
            "STABILIZE",
            "LOITER",
            "STABILIZE",
            "RTL",
            "STABILIZE",
        ],
    ),  # fmt: skip
    "real_sub_small.tlog": (1, ["MANUAL"]),
}


@pytest.mark.parametrize("name", sorted(FLOWN))
def test_real_log_modes_match_pymavlink_message_by_message(shared_tlog, name):
    path = shared_tlog(name)
    sysid, flown = FLOWN[name]
    ev = flight_events(_si(path))
    assert _modes(ev, sysid) == flown
    # pymavlink's own reader and mode names, one heartbeat at a time.
    beats = [
        m
        for m in pymavlink_read(path, ["HEARTBEAT"])["HEARTBEAT"]
        if m.autopilot == ARDUPILOT and m.type != GCS and m.get_srcSystem() == sysid
    ]
    from pymavlink import mavutil

    changes, last, arming, was_armed = [], None, [], False
    for m in beats:
        mode = mavutil.mode_string_v10(m)
        if mode != last:
            changes.append((m._timestamp, mode))
            last = mode
        armed = bool(m.base_mode & ARMED)
        if armed != was_armed:
            arming.append((m._timestamp, "arm" if armed else "disarm"))
            was_armed = armed
    mode_rows = ev.of(sysid, 1, ("mode",))
    assert mode_rows.text.tolist() == [c[1] for c in changes]
    np.testing.assert_allclose(mode_rows.t_unix_s, [c[0] for c in changes], atol=1e-6)
    arm_rows = ev.of(sysid, 1, ("arm", "disarm"))
    assert arm_rows.kind.tolist() == [a[1] for a in arming]
    np.testing.assert_allclose(arm_rows.t_unix_s, [a[0] for a in arming], atol=1e-6)


def test_real_log_story_plane47(shared_tlog):
    """Armed for the flight, disarmed after landing, in both clocks; its messages in order."""
    si = _si(shared_tlog("ap_plane47_sitl_wind8_from270.tlog"))
    ev = flight_events(si)
    arm = ev.of(1, 1, ("arm", "disarm"))
    assert arm.kind.tolist() == ["arm", "disarm"]
    att = si["ATTITUDE"]
    # The boot clock of each event lies between the ATTITUDE samples around it in the log.
    for t_unix, t_boot in zip(ev.t_unix_s, ev.t_boot_s, strict=True):
        i = np.searchsorted(att["t_unix_s"], t_unix)
        low = att["t_boot_s"][i - 1] if i > 0 else 0.0  # before the first sample: earlier
        assert low - 1e-9 <= t_boot <= att["t_boot_s"][i] + 1e-9
    # The flight lasts from arming to disarming: about the manifest's 656 s minus ground time.
    assert 560.0 < float(np.diff(arm.t_boot_s)[0]) < 656.0
    texts = ev.of(1, 1, ("text",))
    pymav = pymavlink_read(shared_tlog("ap_plane47_sitl_wind8_from270.tlog"), ["STATUSTEXT"])
    assert texts.text.tolist() == [m.text for m in pymav["STATUSTEXT"]]
    assert texts.severity.tolist() == [m.severity for m in pymav["STATUSTEXT"]]
    modes = mode_at(ev, 1, 1, att["t_unix_s"])
    assert set(modes.tolist()) <= {"", "INITIALISING", "MANUAL", "AUTO"}
    assert (modes[att["t_unix_s"] > arm.t_unix_s[0]] == "AUTO").all()


def test_real_log_chunked_statustext(shared_tlog):
    """The rover autotest sends long STATUSTEXTs in chunks: joined, none longer line lost."""
    path = shared_tlog("rover_sitl_wind3_speedup.tlog")
    ev = flight_events(_si(path))
    pymav = pymavlink_read(path, ["STATUSTEXT"])["STATUSTEXT"]
    # Every chunk's text is in exactly one joined line of the same sender, in order.
    joined = "".join(
        ev.of(250, 250, ("text",)).text.tolist() + ev.of(1, 1, ("text",)).text.tolist()
    )
    chunks = "".join(
        m.text for m in pymav if (m.get_srcSystem(), m.get_srcComponent()) == (250, 250)
    )
    chunks += "".join(m.text for m in pymav if (m.get_srcSystem(), m.get_srcComponent()) == (1, 1))
    assert joined == chunks
    assert sum(1 for m in pymav if m.id == 0 or m.chunk_seq == 0) == int((ev.kind == "text").sum())
    assert max(len(t) for t in ev.text) > 50
