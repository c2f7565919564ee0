"""A recording written only to a file is cut into few chunks (rerun-sdk's file sink keeps an
index entry per chunk in memory until the close), read back from the .rrd."""

from __future__ import annotations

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


def test_a_file_only_live_recording_is_one_chunk_per_entity_until_the_tick(tmp_path, flight1):
    opened = open_recording("mavframes-test", rrd_path=tmp_path / "f.rrd")
    logger = LiveLogger(opened.rec)
    d = flight1[0]
    for i in range(100, 400):  # about a second of logging (the default tick: 0.2 s); boot clock
        logger.log(take_rows(d, slice(i, i + 1)))
    opened.close()
    assert logger.rows_logged == 300
    assert _temporal_chunks(tmp_path / "f.rrd", BODY) == 1  # cut once, at the close


def test_a_viewer_or_the_environment_keeps_rerun_s_own_tick(monkeypatch):
    monkeypatch.delenv("RERUN_FLUSH_TICK_SECS", raising=False)
    assert batcher_config(viewer=False).flush_tick == timedelta(seconds=FILE_FLUSH_TICK_S)
    assert batcher_config(viewer=True) is None
    monkeypatch.setenv("RERUN_FLUSH_TICK_SECS", "0.5")
    assert batcher_config(viewer=False) is None
