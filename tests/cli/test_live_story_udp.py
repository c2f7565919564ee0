"""The flight's story over a real link: ``mavframes live`` on UDP 127.0.0.1, fed HEARTBEATs with
mode changes and arming and STATUSTEXTs encoded by pymavlink; the same frames written as a
tlog and replayed by ``mavframes replay``. Both recordings are read back with rerun-sdk.

Truth: the flight is built here, so every event, its text, the ATTITUDE samples around it and
their heading are known before anything runs. Receive times over the link are the machine's,
so the live times are held to the samples around each event, which the link keeps in order (one
sender, loopback): the event's ``log_time`` between their receive times, its ``boot_time``
between their boot times; replay's, from the tlog's stamps, exactly.
"""

from __future__ import annotations

import signal
import socket
import struct

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as apm

from mavframes.sinks.rerun_events import PANELS, marker_path

from support.cli import mavframes, start
from support.ports import free_udp_port
from support.rrd import Recording

KEY = "sys1_comp1"
T0_US = 1_700_000_000_000_000
N = 200  # ATTITUDE samples at 25 Hz
YAW0, YAW_STEP = -2.0, 0.02
LONG = "B" * 50 + "and the rest of a long message"
#: After sample k (at k * 40 ms): (dt after it [ms], what is sent, the entry it makes or None)
SCRIPT = {
    12: (10, ("hb", 0, False), None),  # MANUAL again: nothing
    37: (10, ("hb", 5, True), ["mode FBWA", "ARMED"]),
    60: (30, ("text", "Ready to fly", 6, 0, 0), ["Ready to fly"]),
    87: (10, ("hb", 10, True), ["mode AUTO"]),
    110: (25, ("text", LONG[:50], 4, 9, 0), [LONG]),
    111: (5, ("text", LONG[50:], 4, 9, 1), None),  # its last chunk, after the next sample
    137: (15, ("hb", 11, True), ["mode RTL"]),
    187: (10, ("hb", 11, False), ["DISARMED"]),
}


def _pack(mav, msg) -> bytes:
    frame = msg.pack(mav)
    mav.seq = (mav.seq + 1) % 256
    return frame


def _frames() -> list[tuple[int, bytes, int | None]]:
    """(t_us, frame, k) of the flight in send order; k: for a frame that makes entries, the
    sample it follows (-1: before the first)."""
    plane = apm.MAVLink(None, srcSystem=1, srcComponent=1)
    camera = apm.MAVLink(None, srcSystem=1, srcComponent=100)
    gcs = apm.MAVLink(None, srcSystem=255, srcComponent=190)

    def hb(mode: int, armed: bool) -> bytes:
        base = 1 | (128 if armed else 0)
        return _pack(plane, apm.MAVLink_heartbeat_message(1, 3, base, mode, 4, 3))

    out = [(T0_US - 20_000, hb(0, False), -1)]  # MANUAL, before any sample
    for k in range(N):
        t_us = T0_US + 40_000 * k
        att = apm.MAVLink_attitude_message(40 * k, 0.1, 0, YAW0 + YAW_STEP * k, 0, 0, 0)
        out.append((t_us, _pack(plane, att), None))
        if k % 25 == 0:  # a ground station and a camera beside the autopilot: no events
            out.append(
                (t_us + 1000, _pack(gcs, apm.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3)), None)
            )
            cam = apm.MAVLink_heartbeat_message(30, 8, 0, 0, 4, 3)
            out.append((t_us + 2000, _pack(camera, cam), None))
        if k in SCRIPT:
            dt_ms, what, entries = SCRIPT[k]
            if what[0] == "hb":
                frame = hb(what[1], what[2])
            else:
                _, text, sev, id_, seq = what
                frame = _pack(plane, apm.MAVLink_statustext_message(sev, text.encode(), id_, seq))
            out.append((t_us + 1000 * dt_ms, frame, k if entries else None))
    return out


WANT = ["mode MANUAL"] + [e for k in sorted(SCRIPT) for e in (SCRIPT[k][2] or [])]


def _story(rec: Recording) -> list[tuple[int, int, str]]:
    texts = rec.column(f"/events/{KEY}", "TextLog:text")
    return [
        (int(lt), int(bt), t[0].removeprefix(f"{KEY}: "))
        for t, lt, bt in zip(texts.cells, texts.log_time_ns, texts.boot_time_ns, strict=True)
        if "wind source" not in t[0] and " for " not in t[0]  # rows' entries and flags: not story
    ]


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("story")
    frames = _frames()
    tlog = tmp / "story.tlog"
    tlog.write_bytes(b"".join(struct.pack(">Q", t) + f for t, f, _ in frames))
    cfg = tmp / "unbatched.toml"
    cfg.write_text("[align]\nlive_batch_s = 0.0\n")  # rows as soon as they can be derived
    port = free_udp_port()
    mon = start("live", f"udpin:127.0.0.1:{port}", "--rrd", tmp / "live.rrd", "--passive",
                "--config", cfg)  # fmt: skip
    mon.wait_for("listening on")
    # a second vehicle after the flight: its first row says everything before it was read
    marker = apm.MAVLink(None, srcSystem=2, srcComponent=1)
    after = [_pack(marker, apm.MAVLink_heartbeat_message(1, 3, 1, 0, 4, 3))]
    after += [
        _pack(marker, apm.MAVLink_attitude_message(40 * i, 0, 0, 0, 0, 0, 0)) for i in range(3)
    ]
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        for frame in [f for _, f, _ in frames] + after:
            s.sendto(frame, ("127.0.0.1", port))
        mon.wait_for("receiving sys2_comp1")
    mon.signal(signal.SIGINT)
    _, err = mon.finish()
    assert mon.returncode == 0, err
    r = mavframes("replay", tlog, "--rrd", tmp / "replay.rrd", timeout=180)
    assert r.returncode == 0, r.stderr
    return frames, Recording(tmp / "live.rrd", footer=False), Recording(tmp / "replay.rrd")


def test_the_story_of_the_link_is_the_flights(recorded):
    _, live, replay = recorded
    assert [e[2] for e in _story(live)] == WANT
    assert [e[2] for e in _story(replay)] == WANT

    # the same entities: the event log and the markers on every plot, for this vehicle only
    def story_entities(rec):
        return {e for e in rec.entities if "/events" in e and KEY in e}

    assert story_entities(live) == story_entities(replay)
    assert {marker_path(p, KEY, g) for p in PANELS for g in ("modes", "messages")} <= (
        story_entities(live)
    )
    assert not any("comp100" in e or "sys255" in e for e in live.entities if "/events" in e)


def test_live_events_are_at_the_samples_around_them_on_both_clocks(recorded):
    frames, live, replay = recorded
    body = live.column(f"/world/{KEY}/vehicle/v1", "Transform3D:quaternion")
    assert len(body) == N  # every sample a row (the heartbeat came first)
    row_log_ns, row_boot_ns = body.log_time_ns, body.boot_time_ns
    np.testing.assert_array_equal(row_boot_ns, np.arange(N) * 40_000_000)
    # one entry per event frame (two for FBWA + ARMED), in order
    at = [(t, k) for t, _, k in frames if k is not None for _ in range(2 if k == 37 else 1)]
    got_live, got_replay = _story(live), _story(replay)
    for (t_us, k), (lt, bt, text), (rlt, rbt, _) in zip(at, got_live, got_replay, strict=True):
        # replay: the tlog's stamp; boot = the sample before + the wall time since
        assert rlt == pytest.approx(t_us * 1000, abs=1e3), text  # float64 s: ~0.2 us
        if k < 0:
            assert bt == rbt == -1, text  # before the boot clock's first sample: none
            continue
        assert rbt == pytest.approx(k * 40e6 + (t_us - T0_US - 40_000 * k) * 1e3, abs=1e3), text
        # live: between the receive times and the boot times of the samples around it
        assert row_log_ns[k] <= lt <= row_log_ns[k + 1], text
        assert row_boot_ns[k] <= bt <= row_boot_ns[k + 1], text


def _psi_deg(k: int) -> float:
    return float(np.rad2deg(np.float64(np.float32(YAW0 + YAW_STEP * k))))


def test_markers_sit_on_the_heading_of_a_sample_around_the_event(recorded):
    _, live, replay = recorded
    for rec, exact in ((live, False), (replay, True)):
        modes = rec.column(marker_path("heading", KEY, "modes"), "Scalars:scalars").values()
        texts = rec.column(marker_path("heading", KEY, "messages"), "Scalars:scalars").values()
        # MANUAL (on the first sample), FBWA + ARMED, AUTO, RTL, DISARMED; the two messages
        assert len(modes) == 6 and len(texts) == 2
        ks = [-1, 37, 37, 87, 137, 187]
        for value, k in zip(modes, ks, strict=True):
            if k < 0:
                assert value == pytest.approx(_psi_deg(0), abs=1e-6)
            elif exact:  # the nearer sample: these events are 10-15 ms after theirs
                assert value == pytest.approx(_psi_deg(k), abs=1e-6)
            else:
                assert min(abs(value - _psi_deg(k)), abs(value - _psi_deg(k + 1))) < 1e-6
        for value, k in zip(texts, [60, 110], strict=True):
            near = k + 1 if exact else None  # 30 and 25 ms after: the next sample is nearer
            if near is not None:
                assert value == pytest.approx(_psi_deg(near), abs=1e-6)
            else:
                assert min(abs(value - _psi_deg(k)), abs(value - _psi_deg(k + 1))) < 1e-6
