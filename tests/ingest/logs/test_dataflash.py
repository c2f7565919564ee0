"""The DataFlash reader against pymavlink's DFReader on the real logs, and on damaged copies."""

from __future__ import annotations

import numpy as np
import pytest

from mavframes.ingest.logs import sources
from mavframes.ingest.logs.dataflash import DataFlashError, looks_like_dataflash, read_dataflash

from support.dataflash import dfreader_columns, same_values, shared_bin
from support.shared import PLANE45_BIN, PLANE47_WIND_BIN

#: What a frame monitor reads from the long log (all of DFReader on 43 MB takes too long here).
MONITOR_TYPES = ["ATT", "XKF1", "XKF2", "XKQ", "XKF4", "ARSP", "AOA", "GPS", "POS", "BARO",
                 "SIM", "SIM2", "CTUN", "MODE", "MSG", "PARM"]  # fmt: skip


def _mismatches(log, reference: dict[str, dict[str, list]]) -> list:
    bad = []
    for name, cols in reference.items():
        n_ref = len(next(iter(cols.values())))
        if log.count(name) != n_ref:
            bad.append((name, "count", log.count(name), n_ref))
            continue
        bad += [(name, f) for f, v in cols.items() if not same_values(log.column(name, f), v)]
    return bad


def test_every_type_and_value_matches_dfreader_on_the_autotest_log():
    path = shared_bin(PLANE45_BIN)
    log = read_dataflash(path)
    reference = dfreader_columns(path)
    assert len(reference) > 60  # every type the log holds, not a handful
    assert _mismatches(log, reference) == []
    present = {k for k, v in log.stats.per_type.items() if v}
    assert present == set(reference) | {"FMT"}
    assert log.stats.skipped_bytes == 0 and log.stats.resyncs == 0
    # the manifest's counts (DFReader's)
    assert (log.count("ATT"), log.count("XKQ"), log.count("ARSP"), log.count("PARM")) == (
        654, 1307, 262, 1397,
    )  # fmt: skip


def test_monitor_types_match_dfreader_on_the_wind_log():
    path = shared_bin(PLANE47_WIND_BIN)
    log = read_dataflash(path, types=MONITOR_TYPES)
    reference = dfreader_columns(path, MONITOR_TYPES)
    assert set(reference) == set(MONITOR_TYPES)
    assert _mismatches(log, reference) == []
    assert (log.count("ATT"), log.count("XKF1"), log.count("SIM2"), log.count("GPS")) == (
        15_863, 31_726, 31_725, 3_172,
    )  # fmt: skip
    assert "IMU" not in log.records and log.stats.per_type["IMU"] == 63_450
    # every type's count against DFReader's index (this log ends on a whole record)
    from pymavlink import DFReader

    index = DFReader.DFReader_binary(str(path))
    theirs = {index.id_to_name.get(i, "FMT"): c for i, c in enumerate(index.counts) if c}
    ours = {k: v for k, v in log.stats.per_type.items() if v}
    assert ours == theirs and len(ours) > 60


def _damage(data: bytes, rng: np.random.Generator, n: int) -> tuple[bytearray, list[int]]:
    """``n`` bytes overwritten at random places past the formats; returns the copy and places."""
    out = bytearray(data)
    places = sorted(rng.choice(np.arange(len(data) // 4, len(data)), n, replace=False).tolist())
    for p in places:
        out[p] ^= 0xFF
    return out, places


def test_damaged_copy_resynchronises_and_keeps_what_dfreader_keeps(tmp_path):
    path = shared_bin(PLANE45_BIN)
    data, places = _damage(path.read_bytes(), np.random.default_rng(9), 40)
    bad = tmp_path / "damaged.bin"
    bad.write_bytes(bytes(data))
    log = read_dataflash(bad)
    clean = read_dataflash(path)
    assert log.stats.resyncs > 0 and log.stats.skipped_bytes > 0
    # every record none of whose bytes was touched is still read, in the same order
    for name in ("ATT", "XKF1", "GPS", "PARM"):
        pos, length = clean.file_order[name], clean.formats[name].length
        hit = np.zeros(len(pos), bool)
        for p in places:
            hit |= (pos <= p) & (p < pos + length)
        intact = set(pos[~hit].tolist())
        assert intact <= set(log.file_order[name].tolist()), name
    reference = dfreader_columns(bad, ["ATT", "XKF1", "GPS", "PARM", "MSG"])
    assert _mismatches(log, reference) == []
    assert sum(log.stats.resyncs_after.values()) == log.stats.resyncs
    damage = sources.read_source(bad).damage
    assert damage.total("resync") == log.stats.resyncs
    assert damage.bytes_skipped == log.stats.skipped_bytes


def test_truncated_tail_is_counted_and_every_whole_record_kept(tmp_path):
    path = shared_bin(PLANE45_BIN)
    data = path.read_bytes()
    clean = read_dataflash(path)
    last_att = int(clean.file_order["ATT"][-1])
    cut = tmp_path / "cut.bin"
    cut.write_bytes(data[: last_att + 10])  # the last ATT record cut in its body
    log = read_dataflash(cut)
    assert log.count("ATT") == clean.count("ATT") - 1
    assert log.stats.tail_bytes == 10
    assert np.array_equal(log.column("ATT", "Roll"), clean.column("ATT", "Roll")[:-1])


def test_not_a_dataflash_log(tmp_path):
    empty = tmp_path / "empty.bin"
    empty.write_bytes(b"")
    with pytest.raises(DataFlashError, match="empty"):
        read_dataflash(empty)
    noise = tmp_path / "noise.bin"
    noise.write_bytes(np.random.default_rng(0).bytes(50_000))
    with pytest.raises(DataFlashError, match="no DataFlash FMT"):
        read_dataflash(noise)
    assert not looks_like_dataflash(noise.read_bytes()[:3])
    assert looks_like_dataflash(shared_bin(PLANE45_BIN).read_bytes()[:3])


def test_units_and_multipliers_from_fmtu():
    log = read_dataflash(shared_bin(PLANE47_WIND_BIN), types=["GPS", "ATT", "XKF1"])
    gms, unit = log.physical("GPS", "GMS")  # uint32 ms with MULT C (1e-3) on unit s
    assert unit == "s"
    assert np.allclose(gms, log.records["GPS"]["GMS"] * 1e-3)
    roll, unit = log.physical("ATT", "Roll")
    assert unit == "deg" and np.array_equal(roll, log.column("ATT", "Roll"))
    assert log.formats["XKF1"].instance_field == "C"
    assert set(np.unique(log.instance("XKF1")).tolist()) == {0, 1}


def test_garbage_before_the_first_record(tmp_path):
    path = shared_bin(PLANE45_BIN)
    prefix = np.random.default_rng(3).bytes(300).replace(b"\xa3", b"\x00")
    padded = tmp_path / "padded.bin"
    padded.write_bytes(prefix + path.read_bytes())
    log, clean = read_dataflash(padded), read_dataflash(path)
    assert log.stats.leading_bytes == 300 and log.stats.records == clean.stats.records
    assert np.array_equal(log.file_order["ATT"], clean.file_order["ATT"] + 300)
    assert sources.sniff(padded).name == "dataflash"
