"""A log played back like a live link, with its own dialect's parser."""

from __future__ import annotations

import threading

from pymavlink import mavutil

from mavframes.ingest.dialect import load_dialect
from mavframes.ingest.logs.playback import paced_messages

from support.shared import PROJECT_ROOT

CALM = PROJECT_ROOT / "replay_logs" / "calm.tlog"


def test_playback_leaves_pymavlinks_global_dialect_alone():
    before = (mavutil.current_dialect, mavutil.mavlink)
    msgs = [m for _, m in paced_messages(CALM, "common", 1e9, threading.Event())]
    assert (mavutil.current_dialect, mavutil.mavlink) == before
    # Parsed with the common dialect's classes: ArduPilot's WIND is not in it, ATTITUDE is.
    common = load_dialect("common")
    att = [m for m in msgs if m.get_type() == "ATTITUDE"]
    assert att and all(isinstance(m, common.MAVLink_attitude_message) for m in att)
    assert not any(m.get_type() == "WIND" for m in msgs)
    full = [m for _, m in paced_messages(CALM, "ardupilotmega", 1e9, threading.Event())]
    assert any(m.get_type() == "WIND" for m in full)
