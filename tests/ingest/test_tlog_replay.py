"""The reader model against pymavlink's own sequential tlog reader (``mavutil.mavlogfile``),
message by message over whole damaged files."""

from __future__ import annotations

import numpy as np
import pytest

from mavframes.ingest import tlog_frames as tf
from mavframes.ingest import tlog_replay as tr
from mavframes.ingest.dialect import layouts, load_dialect

from test_tlog_support import TlogBuilder, attitude, fuzzed_log, pymavlink_v2


def _pymavlink_sequence(path) -> list[tuple]:
    """Every message pymavlink's sequential reader returns: (kind, id, bytes, timestamp)."""
    out = []
    with pymavlink_v2() as mavutil:
        mavutil.set_dialect("ardupilotmega")
        conn = mavutil.mavlogfile(str(path), robust_parsing=True)
        try:
            while (m := conn.recv_msg()) is not None:
                name = m.get_type()
                if name == "BAD_DATA":
                    out.append((tr.BAD, -1, bytes(m.data), m._timestamp))
                elif name.startswith("UNKNOWN_"):
                    out.append((tr.UNKNOWN, int(name[8:]), bytes(m.get_msgbuf()), m._timestamp))
                else:
                    out.append((tr.GOOD, m.get_msgId(), bytes(m.get_msgbuf()), m._timestamp))
        finally:
            conn.close()
    return out


def _model_sequence(path) -> list[tuple]:
    mod = load_dialect()
    data = np.fromfile(path, dtype=np.uint8)
    model = tr.ReaderModel(data, tf.Wire.from_module(mod), layouts(), mod.x25crc)
    out = []
    while (m := model.recv_msg()) is not None:
        out.append((m.kind, m.msgid, m.msgbuf, m.t_unix_s))
    return out


@pytest.mark.parametrize(("seed", "damage"), [(1, 1.0), (2, 4.0), (7, 8.0)])
def test_model_reads_a_damaged_file_as_pymavlink_does(tmp_path, seed, damage):
    path = tmp_path / "fuzz.tlog"
    path.write_bytes(fuzzed_log(seed, n=800, damage=damage))
    ref = _pymavlink_sequence(path)
    got = _model_sequence(path)
    assert len(got) == len(ref)
    for i, (a, b) in enumerate(zip(got, ref, strict=True)):
        assert a[:3] == b[:3], i
        assert a[3] == b[3] or (np.isnan(a[3]) and i == len(ref) - 1), i
    kinds = {k for k, *_ in ref}
    assert kinds == {tr.BAD, tr.UNKNOWN, tr.GOOD}  # all three paths were taken


def test_scan_timestamp_skips_to_a_plausible_time(tmp_path):
    """After a bad frame, a wild timestamp makes pymavlink slide to the next plausible one."""
    b = TlogBuilder()
    for i in range(10):
        b.add(attitude(i))
    b.add_corrupt(attitude(10))
    b.data += bytes(8) + b.frame(attitude(11))  # timestamp 0: implausible
    for i in range(12, 20):
        b.add(attitude(i))
    path = b.write(tmp_path / "scan.tlog")
    ref = _pymavlink_sequence(path)
    got = _model_sequence(path)
    assert got == ref
    # the corrupt frame is BAD_DATA; the scan then slides over the whole next record (its
    # timestamp 0 is implausible) to the one after: that record is not returned at all
    assert [k for k, *_ in ref] == [tr.GOOD] * 10 + [tr.BAD] + [tr.GOOD] * 8
    assert ref[10 + 1][3] == b.sent[10].t_us * 1e-6
