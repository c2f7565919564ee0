"""A live session keeps bounded memory: rows become compact NumPy chunks and the export is
streamed to disk as Parquet row groups, equal to the export written at once from every row.

The flight is the simulator's (a box with slips, so the flags have spans to find), encoded to a
.tlog by pymavlink and parsed back message by message, as a link delivers them.
"""

from __future__ import annotations

import dataclasses
import io

import numpy as np
import pyarrow.parquet as pq
import pytest
from pymavlink import mavutil
from rich.console import Console

from mavframes.checks import check_vehicles
from mavframes.config import Config
from mavframes.live import LiveMonitor, LiveSession
from mavframes.live.monitor import collect
from mavframes.pipeline import enum_names
from mavframes.report import summary
from mavframes.sim import SimConfig, write_tlog
from mavframes.sinks.export import ExportStream, write_table
from mavframes.sinks.rerun_open import open_recording

CHUNK = 100  # rows per vehicle before a chunk is stacked (small: many chunks in a short flight)
PARTS = 4  # row groups per part file of the streamed export (small: many parts)


def _messages(path):
    log = mavutil.mavlink_connection(str(path), dialect="ardupilotmega")
    while (msg := log.recv_match()) is not None:
        yield msg._timestamp, msg


def _stored_bytes(table) -> int:
    """Bytes the table's arrays really hold (broadcast fills hold none)."""
    n = 0
    for f in dataclasses.fields(table):
        v = getattr(table, f.name)
        if isinstance(v, np.ndarray):
            n += v.nbytes if any(v.strides) else 0
        elif dataclasses.is_dataclass(v) and hasattr(v, "__len__"):
            n += _stored_bytes(v)
    return n


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("livemem")
    path = tmp / "flight.tlog"
    write_tlog(path, config=SimConfig(duration_s=240.0, plan="box_slips", wind_speed_mps=9.0))
    cfg = Config()
    # The reference: every row kept, as the replay of the same stream through the monitor.
    mon = LiveMonitor(cfg, cfg.derive, enum_names(cfg.link.dialect), batch_s=cfg.align.live_batch_s)
    rows = []
    for t, msg in _messages(path):
        rows += mon.feed(t, msg)
    rows += mon.flush()
    full = collect(rows)
    opened = open_recording("mavframes-test", rrd_path=tmp / "live.rrd")
    session = LiveSession(opened, cfg, export=tmp / "live.parquet", chunk_rows=CHUNK)
    # a part file closed every PARTS row groups (its writer's metadata leaves memory with it)
    session.export = ExportStream(tmp / "live.parquet", part_groups=PARTS)
    most_pending = 0
    for t, msg in _messages(path):
        session.feed(t, msg)
        most_pending = max(most_pending, sum(len(r) for r, _ in session.pending.values()))
    session.finish()
    opened.close()
    parts = [pq.ParquetFile(p).num_row_groups for p in session.export._dir.glob("*.parquet")]
    tables, flags = session.tables(), session.flags()  # as `live` does: the summary, then
    written = session.write_export({"mavframes.test": "streamed"})  # the export
    return dict(tmp=tmp, path=path, full=full, session=session, most_pending=most_pending,
                written=written, cfg=cfg, parts=parts, tables=tables, flags=flags)  # fmt: skip


def test_retained_row_objects_stay_under_one_chunk(run):
    n = sum(len(d) for d in run["full"])
    assert n > 20 * CHUNK  # many chunks were stacked
    assert 0 < run["most_pending"] <= CHUNK  # row objects: at most a chunk's, whatever n is
    assert not run["session"].pending


def test_kept_columns_cost_a_fraction_of_the_full_rows(run):
    (kept,) = run["tables"]
    (full,) = run["full"]
    assert len(kept) == len(full)
    assert _stored_bytes(kept) / len(kept) < 300  # bytes a row kept for the whole flight
    assert _stored_bytes(full) / len(full) > 600


def test_summary_and_flags_equal_those_of_every_row(run):
    full, cfg = run["full"], run["cfg"]
    flags = run["flags"]
    assert flags == check_vehicles(full, cfg.checks)
    assert sum(len(f) for f in flags.values()) > 0  # the slips raise flags to compare
    texts = []
    for tables, fl in ((run["tables"], flags), (full, check_vehicles(full, cfg.checks))):
        console = Console(file=io.StringIO(), width=200)
        summary(console, tables, fl, "run")
        texts.append(console.file.getvalue())
    assert texts[0] == texts[1]
    assert "attitude samples" in texts[0]


def test_the_export_lets_the_kept_rows_go_first(run):
    """The export is the run's last step: the summary's kept columns are let go before its
    parts are copied (their memory maps are closed once nothing holds them)."""
    session = run["session"]
    assert not session.kept
    with pytest.raises(RuntimeError, match="let go"):
        session.tables()
    (kept,) = run["tables"]  # views taken before stay valid while held
    assert len(kept) == sum(len(d) for d in run["full"])
    assert np.isfinite(kept.aligned.t_unix_s).all()


def test_streamed_export_equals_the_export_written_at_once(run):
    tmp = run["tmp"]
    meta = {"mavframes.test": "streamed"}
    reference = write_table(run["full"], tmp / "all.parquet", metadata=meta)
    streamed = pq.ParquetFile(tmp / "live.parquet")
    # row groups written as the flight went, PARTS to a part file; one row group per part
    assert len(run["parts"]) > 3 and max(run["parts"]) == PARTS
    assert streamed.num_row_groups == len(run["parts"])
    got = streamed.read()
    want = pq.read_table(tmp / "all.parquet")
    assert got.schema.equals(want.schema, check_metadata=True)
    assert got.num_rows == want.num_rows
    for name in want.column_names:  # NaN equal to NaN: array_equal, not Table.equals
        np.testing.assert_array_equal(
            got[name].to_numpy(zero_copy_only=False), want[name].to_numpy(zero_copy_only=False)
        )
    assert run["written"] == (reference.num_rows, reference.num_columns)
    assert not [p for p in tmp.iterdir() if p.name.startswith(".")]  # no part files left


def test_streamed_csv_equals_the_csv_written_at_once(run, tmp_path):
    cfg = run["cfg"]
    opened = open_recording("mavframes-test", rrd_path=tmp_path / "csv.rrd")
    session = LiveSession(opened, cfg, export=tmp_path / "live.csv", chunk_rows=CHUNK)
    for t, msg in _messages(run["path"]):
        session.feed(t, msg)
    session.finish()
    opened.close()
    session.write_export()
    write_table(run["full"], tmp_path / "all.csv")
    assert (tmp_path / "live.csv").read_bytes() == (tmp_path / "all.csv").read_bytes()
