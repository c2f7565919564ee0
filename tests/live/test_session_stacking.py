"""Vehicles whose chunks fill in the same call (the timer emits every vehicle's batch at once)
are stacked one per call, after the rows due are logged, and none of their rows is lost: fed
real MAVLink 2 frames of several vehicles that started together."""

from __future__ import annotations

import time

from mavframes.config import Config
from mavframes.live.monitor import BATCH_ROWS
from mavframes.live.session import LiveSession
from mavframes.sinks.rerun_open import open_recording

from support.vehicle_frames import ARDUPILOT, FIXED_WING, Sender, flight, heartbeat

VEHICLES = 4
ROWS = BATCH_ROWS - 2  # fewer than a batch: held until the batch is due, for every vehicle


def _stacked(session: LiveSession) -> int:
    return sum(len(kept) > 0 for kept in session.kept.values())


def test_vehicles_full_in_one_call_are_stacked_one_per_call(tmp_path):
    opened = open_recording("mavframes-test", rrd_path=tmp_path / "live.rrd")
    session = LiveSession(opened, Config(), chunk_rows=ROWS)
    senders = [Sender(sysid, 1) for sysid in range(1, VEHICLES + 1)]
    t0 = time.time()
    for s in senders:
        session.feed(t0, s(heartbeat(FIXED_WING, ARDUPILOT)))
    for s in senders:  # every vehicle's rows arrive now: none is due before the batch time
        for _, msg in flight(s, 1_000, ROWS):
            session.feed(t0, msg)
    assert _stacked(session) == 0 and not session.logger.rows_logged
    # The timer's calls: the first that finds the batches due emits them all (every vehicle's
    # chunk is full at once); each call from then on stacks one vehicle.
    stacked, deadline = [], time.monotonic() + 60
    while _stacked(session) < VEHICLES and time.monotonic() < deadline:
        before = _stacked(session)
        session.tick()
        if _stacked(session) != before:
            stacked.append(_stacked(session) - before)
    assert stacked == [1] * VEHICLES  # never two vehicles in one call
    tables = session.tables()
    opened.close()
    assert [t.vehicle.sysid for t in tables] == list(range(1, VEHICLES + 1))
    assert [len(t) for t in tables] == [ROWS] * VEHICLES  # no row lost while waiting
