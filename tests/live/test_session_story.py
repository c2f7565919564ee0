"""The flight's story on the live path: modes, arming and STATUSTEXT from messages as they come,
drawn as replay draws them; read back from real ``.rrd`` files.

Truth: replay of the same log (``flight_events`` and ``log_events``, themselves held to
pymavlink's reader in ``tests/ingest/test_story.py``), and flights built here message by message
with pymavlink whose events, times and plot values are known before anything runs. Receive
times are the messages' own (as ``replay --speed`` gives them), so nothing depends on the speed
of the machine.
"""

from __future__ import annotations

import dataclasses
import threading

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as apm

from mavframes.checks import check_vehicles
from mavframes.config import Config
from mavframes.ingest.logs.playback import paced_messages
from mavframes.live.monitor import EVENT_BURST, EVENT_RATE_HZ, FLOOD_NOTE_S
from mavframes.live.session import LiveSession
from mavframes.pipeline import read_log
from mavframes.sinks.rerun_events import PANELS, marker_path
from mavframes.sinks.rerun_flight import log_flight
from mavframes.sinks.rerun_live import EVENT_WAIT_S
from mavframes.sinks.rerun_open import open_recording

from support.rrd import Recording

KEY = "sys1_comp1"
T0 = 1_700_000_000.0
PLANE, ARDUPILOT, CUSTOM, ARMED = 1, 3, 1, 128


def _entries(rec: Recording, key: str = KEY) -> list[tuple[int, int, str, str]]:
    """The story's event-log entries: (log_time ns, boot_time ns or -1, text, level)."""
    texts = rec.column(f"/events/{key}", "TextLog:text")
    levels = rec.column(f"/events/{key}", "TextLog:level")
    return [
        (int(lt), int(bt), t[0], lv[0])
        for t, lv, lt, bt in zip(
            texts.cells, levels.cells, texts.log_time_ns, texts.boot_time_ns, strict=True
        )
        if "wind source" not in t[0]  # the rows' own entries, not the story
    ]


def _markers(rec: Recording, plot: str, group: str) -> dict[int, float]:
    col = rec.column(marker_path(plot, KEY, group), "Scalars:scalars")
    return dict(zip(col.log_time_ns.tolist(), col.values().tolist(), strict=True))


def _live(messages, path, cfg: Config | None = None) -> LiveSession:
    opened = open_recording("mavframes-test", rrd_path=path)
    session = LiveSession(opened, cfg or Config())
    for t, msg in messages:
        session.feed(t, msg)
    session.finish()
    opened.close()
    return session


# -- a real log, live and replayed ---------------------------------------------------------------

LOG = "ap_plane36_sitl_mavlink1.tlog"


@pytest.fixture(scope="module")
def both(shared_tlog, tmp_path_factory):
    path = shared_tlog(LOG)
    tmp = tmp_path_factory.mktemp("events")
    cfg = Config()
    played = paced_messages(path, cfg.link.dialect, 1e9, threading.Event())  # replay --speed
    _live(played, tmp / "live.rrd", cfg)
    flight = read_log(path, cfg)
    opened = open_recording("mavframes-test", rrd_path=tmp / "whole.rrd")
    log_flight(opened.rec, flight.vehicles, {}, cfg.view, flight.events)
    opened.close()
    return flight, Recording(tmp / "live.rrd"), Recording(tmp / "whole.rrd")


def test_live_events_are_replays_entries_on_both_clocks(both):
    flight, live, whole = both
    replayed, got = _entries(whole), _entries(live)
    assert len(replayed) == len(flight.events.of(1, 1)) > 20
    # A vehicle exists live only once its HEARTBEAT is heard: what it said before is not shown.
    first_hb = flight.messages["HEARTBEAT"]["t_unix_s"][
        (flight.messages["HEARTBEAT"]["sysid"] == 1) & (flight.messages["HEARTBEAT"]["type"] == 1)
    ].min()
    before = [e for e in replayed if e[0] < round(first_hb * 1e9)]
    assert 0 < len(before) <= 3 and all("mode" not in e[2] for e in before)
    # Everything else: the same lines, levels and times, to the nanosecond, on both clocks.
    assert got == [e for e in replayed if e not in before]
    assert all(e[1] >= 0 for e in got)  # every event had a boot clock near it
    assert {"sys1_comp1: ARMED", "sys1_comp1: mode AUTO"} <= {e[2] for e in got}


def test_live_markers_are_replays_on_every_plot(both):
    _, live, whole = both
    for plot in PANELS:
        for group in ("modes", "messages"):
            lm, wm = _markers(live, plot, group), _markers(whole, plot, group)
            assert set(lm) <= set(wm), (plot, group)
            if plot in ("heading", "groundspeed", "airspeed"):  # series the same live and replayed
                assert len(lm) >= 3, (plot, group)
                assert lm == pytest.approx({t: wm[t] for t in lm}, abs=1e-9), (plot, group)
    # Same entities, same look (the static marker styles).
    events = {e for e in whole.entities if "/events" in e and KEY in e}
    assert events == {e for e in live.entities if "/events" in e and KEY in e}
    for e in events - {f"/events/{KEY}"}:
        assert live.static[e] == whole.static[e], e


# -- built flights ---------------------------------------------------------------------------------


class Plane:
    """One autopilot's messages, encoded and parsed back with pymavlink, at chosen receive
    times: ATTITUDE at 25 Hz with psi = YAW0 + k * YAW_STEP (so every row's heading is known)."""

    YAW0, YAW_STEP = -1.0, 0.01

    def __init__(self, sysid: int = 1) -> None:
        self.mav = apm.MAVLink(None, srcSystem=sysid, srcComponent=1)
        self.rx = apm.MAVLink(None)
        self.out: list[tuple[float, object]] = []

    def send(self, t: float, msg) -> None:
        (parsed,) = self.rx.parse_buffer(msg.pack(self.mav))
        self.mav.seq = (self.mav.seq + 1) & 0xFF
        self.out.append((t, parsed))

    def attitude(self, k: int) -> None:
        yaw = self.YAW0 + k * self.YAW_STEP
        self.send(T0 + 0.04 * k, apm.MAVLink_attitude_message(40 * k, 0.1, 0.0, yaw, 0, 0, 0))

    def heartbeat(self, t: float, custom_mode: int, armed: bool) -> None:
        base = CUSTOM | (ARMED if armed else 0)
        self.send(t, apm.MAVLink_heartbeat_message(PLANE, ARDUPILOT, base, custom_mode, 4, 3))

    def text(self, t: float, text: str, severity: int = 6, id: int = 0, seq: int = 0) -> None:
        self.send(t, apm.MAVLink_statustext_message(severity, text.encode(), id, seq))


def _psi_deg(k: int) -> float:
    yaw = np.float32(Plane.YAW0 + k * Plane.YAW_STEP)  # as ATTITUDE carries it
    return float(np.rad2deg(np.float64(yaw)))


def test_a_flood_of_statustext_is_capped_and_counted(tmp_path):
    """20,000 STATUSTEXT in 4 s: at most the burst and the rate are shown, the rest counted,
    and the lines that say how many add up; a mode change in the flood is still shown."""
    p = Plane()
    p.heartbeat(T0 - 0.01, 0, False)
    sent = 0
    for k in range(100):
        p.attitude(k)
        if k == 50:
            p.heartbeat(T0 + 0.04 * k + 0.01, 10, True)  # AUTO, armed: in the middle of it
        for j in range(200):
            p.text(T0 + 0.04 * k + 1e-4 * (j + 2), f"flood {sent}")
            sent += 1
    session = _live(p.out, tmp_path / "flood.rrd")
    entries = _entries(Recording(tmp_path / "flood.rrd"))
    flood = [e[2] for e in entries if "flood" in e[2]]
    notes = [e for e in entries if "messages not shown" in e[2]]
    assert notes and all(e[3] == "WARN" for e in notes)
    counted = sum(int(e[2].split(": ")[1].split()[0]) for e in notes)
    assert counted == session.monitor.events_not_shown
    assert len(flood) + counted == sent
    # the budget: the burst, then the rate over the 4 s; a note at most once a second and at
    # the end
    assert EVENT_BURST + EVENT_RATE_HZ * 3.9 <= len(flood) <= EVENT_BURST + EVENT_RATE_HZ * 4 + 1
    assert len(notes) <= 4 / FLOOD_NOTE_S + 1
    assert flood[:3] == ["sys1_comp1: flood 0", "sys1_comp1: flood 1", "sys1_comp1: flood 2"]
    modes = [e[2] for e in entries if "flood" not in e[2] and "not shown" not in e[2]]
    assert modes == ["sys1_comp1: mode MANUAL", "sys1_comp1: mode AUTO", "sys1_comp1: ARMED"]
    # nothing left waiting anywhere
    assert session.logger.events_unplaced == 0
    assert not any(v.events for v in session.monitor.vehicles.values())


def test_chunked_text_modes_and_arming_at_the_rows_around_them(tmp_path):
    p = Plane()
    long = "A" * 50 + "the end of a long message"
    t_manual, t_fbwa = T0 - 0.03, T0 + 0.04 * 30 + 0.01
    t_text, t_auto = T0 + 0.04 * 60 + 0.03, T0 + 0.04 * 80 + 0.025
    p.heartbeat(t_manual, 0, False)  # MANUAL, before the first attitude sample
    for k in range(100):
        p.attitude(k)
        if k == 30:
            p.heartbeat(t_fbwa, 5, True)  # FBWA, armed: nearer row 30
        if k == 60:
            p.text(t_text, long[:50], 4, id=7, seq=0)  # nearer row 61
        if k == 61:  # its last chunk after the next attitude: the message at its first chunk
            p.text(T0 + 0.04 * k + 0.005, long[50:], 4, id=7, seq=1)
        if k == 80:
            p.heartbeat(t_auto, 10, False)  # AUTO, disarmed: nearer row 81
    _live(p.out, tmp_path / "built.rrd")
    rec = Recording(tmp_path / "built.rrd")
    # (receive time, boot time: the sample before + the wall time since; row nearest)
    want = [
        (t_manual, None, "sys1_comp1: mode MANUAL", 0),
        (t_fbwa, 1.21, "sys1_comp1: mode FBWA", 30),
        (t_fbwa, 1.21, "sys1_comp1: ARMED", 30),
        (t_text, 2.43, "sys1_comp1: " + long, 61),
        (t_auto, 3.225, "sys1_comp1: mode AUTO", 81),
        (t_auto, 3.225, "sys1_comp1: DISARMED", 81),
    ]
    got = _entries(rec)
    assert [e[2] for e in got] == [w[2] for w in want]
    for (lt, bt, _, _), (t_unix, t_boot, _, _) in zip(got, want, strict=True):
        assert lt == round(t_unix * 1e9)
        if t_boot is None:  # 0.03 s before the boot clock's first sample (0 s): none
            assert bt == -1
        else:
            assert bt == pytest.approx(t_boot * 1e9, abs=1e3)
    assert got[3][3] == "WARN" and got[1][3] == "INFO"
    heading = {**_markers(rec, "heading", "modes"), **_markers(rec, "heading", "messages")}
    for t_unix, _, _, row in want:
        assert heading[round(t_unix * 1e9)] == pytest.approx(_psi_deg(row), abs=1e-6)


def test_an_event_after_the_attitude_stopped_is_shown_on_the_last_row(tmp_path):
    """The vehicle's attitude stops; its heartbeats and messages go on: the events come out
    once they have waited EVENT_WAIT_S (counted on the receive clock), before the run ends."""
    p = Plane()
    p.heartbeat(T0 - 0.01, 0, True)
    for k in range(25):
        p.attitude(k)  # the last at T0 + 0.96
    p.heartbeat(T0 + 3.0, 11, True)  # RTL, 2.04 s after the last sample: boot 0.96 + 2.04
    p.text(T0 + 7.0, "no attitude for 6 s", 2)  # beyond the boot clock's reach: log_time only
    for s in range(4, 16):
        p.heartbeat(T0 + s, 11, True)
    cfg = Config()  # each row as soon as it can be derived: the last one is logged in time
    cfg = dataclasses.replace(cfg, align=dataclasses.replace(cfg.align, live_batch_s=0.0))
    opened = open_recording("mavframes-test", rrd_path=tmp_path / "stop.rrd")
    session = LiveSession(opened, cfg)
    for t, msg in p.out:
        session.feed(t, msg)
    assert T0 + 7.0 + cfg.view.live_delay_s + EVENT_WAIT_S < p.out[-1][0]
    logged = session.logger.events_logged  # before the end of the run
    session.finish()
    opened.close()
    assert logged == 4  # MANUAL, ARMED, RTL, the message
    got = _entries(Recording(tmp_path / "stop.rrd"))
    assert [e[2] for e in got][2:] == ["sys1_comp1: mode RTL", "sys1_comp1: no attitude for 6 s"]
    assert got[2][1] == pytest.approx(3.0e9, abs=1e3)
    assert got[3][1] == -1 and got[3][3] == "ERROR"
    rec = Recording(tmp_path / "stop.rrd")
    assert _markers(rec, "heading", "modes")[round((T0 + 3.0) * 1e9)] == pytest.approx(
        _psi_deg(24), abs=1e-6
    )


def test_live_flags_are_unaffected_by_events(tmp_path):
    """The story adds entries; the rows, and the flags computed from them, stay the same."""
    p = Plane()
    p.heartbeat(T0 - 0.01, 0, False)
    for k in range(50):
        p.attitude(k)
    quiet = _live(p.out, tmp_path / "a.rrd")
    p.text(T0 + 1.001, "hello")
    p.out.sort(key=lambda m: m[0])
    told = _live(p.out, tmp_path / "b.rrd")
    assert [len(t) for t in quiet.tables()] == [len(t) for t in told.tables()] == [50]
    assert check_vehicles(quiet.tables()) == check_vehicles(told.tables())
