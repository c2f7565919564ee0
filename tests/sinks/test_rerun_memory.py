"""A recording written only to a file is cut into fewer chunks than rerun-sdk's default (a
smaller file), read back from the .rrd."""

from __future__ import annotations

import time
from datetime import timedelta

from mavframes.sinks.rerun_live import LiveLogger
from mavframes.sinks.rerun_memory import FILE_FLUSH_TICK_S, batcher_config
from mavframes.sinks.rerun_open import open_recording
from mavframes.tables import take_rows

BODY = "/world/sys1_comp1/vehicle/v1/v2/body"


def _temporal_chunks(path, entity: str) -> int:
    from rerun.chunk import RrdReader

    reader = RrdReader(str(path))
    return sum(1 for c in reader.stream() if c.entity_path == entity and not c.is_static)


def test_a_file_only_live_recording_is_one_chunk_per_entity_per_tick(tmp_path, flight1):
    start, i = time.monotonic(), 100  # before the recording: its batcher ticks from then
    opened = open_recording("mavframes-test", rrd_path=tmp_path / "f.rrd")
    logger = LiveLogger(opened.rec)
    d = flight1[0]
    # rows for at least 1.6 s of the wall clock: eight ticks of rerun's own batcher (0.2 s)
    while (elapsed := time.monotonic() - start) < 1.6:
        logger.log(take_rows(d, slice(i, i + 1)))
        i = 100 + (i - 99) % 1000
    opened.close()
    elapsed = time.monotonic() - start
    assert logger.rows_logged > 0
    # cut at each tick that passed while logging (one more, were the tick's phase to differ)
    # and once at the close: 3 at most, where rerun's own 0.2 s tick gives 6 or more
    assert _temporal_chunks(tmp_path / "f.rrd", BODY) <= elapsed / FILE_FLUSH_TICK_S + 2


def test_a_viewer_or_the_environment_keeps_rerun_s_own_tick(monkeypatch):
    monkeypatch.delenv("RERUN_FLUSH_TICK_SECS", raising=False)
    assert batcher_config(viewer=False).flush_tick == timedelta(seconds=FILE_FLUSH_TICK_S)
    assert batcher_config(viewer=True) is None
    monkeypatch.setenv("RERUN_FLUSH_TICK_SECS", "0.5")
    assert batcher_config(viewer=False) is None
