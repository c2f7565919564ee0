"""The decoder reads to the MAVLink specification: every intact frame back, damage counted.

Ground truth comes from construction: logs built with pymavlink's encoder (or real logs split
into their records) are written again with damage at known places (:mod:`support.tlog_damage`), so
every intact frame is known. pymavlink is the reference only where its reader is: on intact
logs (identical) and, on damaged logs, as a floor (mavframes keeps at least as many frames of
every type from every sender).
"""

from __future__ import annotations

import functools
import re
import struct
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav2

from mavframes.ingest.dialect import WANTED
from mavframes.ingest.logs.sources import read_source
from mavframes.ingest.logs.tlog import TlogError, decode_tlog

from support.shared import shared_tlog_names
from support.tlog import (
    TlogBuilder,
    attitude,
    differences,
    fuzzed_log,
    pymavlink_read,
    pymavlink_v2,
    standard_mix,
)
from support.tlog_damage import damaged_copy, records_of

SHARED = shared_tlog_names()
#: Shared logs in which every byte is in a valid record (pymavlink must agree exactly). Not
#: ap_plane36: intact too, but pymavlink's reader drops one of its HEARTBEATs.
INTACT = [
    "ap_plane45_sitl_arspd.tlog",
    "ap_plane47_sitl_wind8_from270.tlog",
    "ap_quadplane310_sitl_uavlogviewer.tlog",
    "ap_tiltrotor46_sitl_ground.tlog",
]
TYPES = (*WANTED, "STATUSTEXT", "SYS_STATUS")


def test_all_manifest_logs_are_present(tlog_dir):
    manifest = (tlog_dir / "MANIFEST.md").read_text()
    names = re.findall(r"^\| (\S+\.tlog) \|", manifest, flags=re.M)
    assert len(set(names)) == 12
    assert set(names) <= set(SHARED) and set(INTACT) <= set(names)


def _rows_by_record(data: bytes, types=TYPES):
    """Columns of an intact log and, per row, the index of its record."""
    recs = records_of(data)
    starts = np.cumsum([0] + [len(r) for r in recs[:-1]])
    index = {int(s): i for i, s in enumerate(starts)}
    path = Path("/dev/shm" if Path("/dev/shm").is_dir() else "/tmp") / f"intact-{id(data)}.tlog"
    path.write_bytes(data)
    try:
        cols = decode_tlog(path, types=types).messages
    finally:
        path.unlink()
    rec_of = {
        n: np.array([index[int(k) // 2] for k in c["file_order"]], dtype=np.intp)
        for n, c in cols.items()
    }
    return recs, cols, rec_of


def assert_every_intact_frame_back(tmp_path, data: bytes, seed: int, rate: float, chunk=16 << 20):
    recs, cols, rec_of = _rows_by_record(data)
    copy = damaged_copy(recs, seed, rate)
    path = tmp_path / f"damaged{seed}.tlog"
    path.write_bytes(copy.data)
    log = decode_tlog(path, types=TYPES, chunk_bytes=chunk)
    intact = np.array(copy.intact)
    stamps = np.array(copy.t_us, dtype=np.uint64)
    for name, want in cols.items():
        sel = intact[rec_of[name]]
        got = log.messages[name]
        assert len(got["t_unix_s"]) == int(sel.sum()), (name, seed)
        t_want = stamps[rec_of[name][sel]].astype(np.float64) * 1e-6
        assert np.array_equal(got["t_unix_s"], t_want), name
        for k, v in want.items():
            if k not in ("file_order", "t_unix_s"):
                kind = v.dtype.kind
                assert np.array_equal(got[k], v[sel], equal_nan=kind == "f"), (name, k)
    st = log.stats
    assert st.frames_kept == int(intact.sum())
    assert st.bad_crc + st.unknown_id + st.bad_flags + st.bad_length >= 1
    return copy, log


@pytest.mark.parametrize("seed", range(6))
def test_every_intact_frame_of_a_built_log_comes_back(tmp_path, seed):
    b = TlogBuilder()
    key = bytes(range(32))
    for i, (msg, kw) in enumerate(standard_mix(3000, seed=seed)):
        b.add(msg, **kw)
        if i % 41 == 3:
            b.add(mav2.MAVLink_wind_message(30.0, 2.0, 0.0), sysid=3, key=key)  # signed
    assert_every_intact_frame_back(tmp_path, bytes(b.data), seed, rate=0.03, chunk=4096 + seed)


@pytest.mark.parametrize(
    "name", ["ap_plane47_sitl_wind8_from270.tlog", "ap_plane36_sitl_mavlink1.tlog"]
)
@pytest.mark.parametrize("seed", [0, 1])
def test_every_intact_frame_of_a_damaged_real_log_comes_back(tmp_path, shared_tlog, name, seed):
    data = shared_tlog(name).read_bytes()
    copy, log = assert_every_intact_frame_back(tmp_path, data, seed, rate=0.01, chunk=1 << 20)
    assert copy.damaged_records > 50


def test_damage_is_counted_per_kind_and_sender(tmp_path):
    b = TlogBuilder()
    junk = bytes(range(0x20, 0x7F))  # no magic byte in it
    for i in range(300):
        b.add(attitude(i))
        if i % 30 == 7:  # a ground station's frames with a bad CRC
            b.add_corrupt(mav2.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3), sysid=255)
        if i % 50 == 9:
            b.add_garbage(junk)
        if i == 100:
            frame = bytearray(b.frame(attitude(i), sysid=7, compid=3))
            frame[7:10] = (0x77, 0x77, 0x00)  # msgid 30583: not in the dialect
            b.data += struct.pack(">Q", b.t_us) + bytes(frame)
    cut = bytes(b.frame(attitude(999)))[:9]
    b.data += struct.pack(">Q", b.t_us + 1) + cut
    path = b.write(tmp_path / "counted.tlog")
    src = read_source(path)
    dmg = src.damage
    assert dmg.records_kept == 300
    assert dmg.by_sender() == {
        (255, 1): {("bad_crc", "HEARTBEAT"): 10},
        (7, 3): {("unknown_id", "id 30583"): 1},
    }
    assert dmg.bytes_skipped == 6 * len(junk)
    assert dmg.truncated_bytes == 8 + 9
    assert "10 bad CRC" in dmg.summary() and "1 unknown id" in dmg.summary()


def test_sequence_loss_per_sender_is_the_frames_never_written(tmp_path):
    """pymavlink's encoder numbers every frame it sends; frames encoded but not written are lost."""
    b = TlogBuilder()
    lost = Counter()
    for i in range(1000):
        sysid = 1 if i % 3 else 2
        if i % 17 == 5:
            b.frame(attitude(i), sysid=sysid)  # sent, never logged
            lost[sysid] += 1
            continue
        b.add(attitude(i), sysid=sysid)
    got = {
        (s.sysid, s.compid): (s.received, s.lost)
        for s in read_source(b.write(tmp_path / "l.tlog")).damage.sequence
    }
    sent = Counter(s.sysid for s in b.sent)
    assert got == {(k, 1): (sent[k], lost[k]) for k in (1, 2)}


def _mavloss(path: Path) -> dict[tuple[int, int], tuple[int, int]]:
    """pymavlink's own loss count per sender (mavutil.post_message's rule), over every message."""
    out: dict[tuple[int, int], list[int]] = {}
    last: dict[tuple[int, int], int] = {}
    with pymavlink_v2() as mavutil:
        conn = mavutil.mavlink_connection(str(path), robust_parsing=True, dialect="ardupilotmega")
        while (m := conn.recv_msg()) is not None:
            if m.get_type() == "BAD_DATA":
                continue
            src = (m.get_srcSystem(), m.get_srcComponent())
            if src == (ord("3"), ord("D")):
                continue
            acc = out.setdefault(src, [0, 0])
            if src in last and m.get_seq() != (last[src] + 1) % 256:
                acc[1] += (m.get_seq() - last[src] - 1) % 256
            last[src] = m.get_seq()
            acc[0] += 1
        conn.close()
    return {k: tuple(v) for k, v in out.items()}


@pytest.mark.parametrize(
    "name", ["ap_quadplane310_sitl_uavlogviewer.tlog", "ap_plane45_sitl_arspd.tlog"]
)
def test_sequence_loss_is_mavloss_on_intact_logs(shared_tlog, name):
    path = shared_tlog(name)
    got = {(s.sysid, s.compid): (s.received, s.lost) for s in read_source(path).damage.sequence}
    assert got == _mavloss(path)
    assert sum(lost for _, lost in got.values()) > 0  # there is loss to count


@functools.lru_cache(maxsize=2)
def _both(path: Path, types: tuple[str, ...]):
    return decode_tlog(path, types=types), pymavlink_read(path, types)


@pytest.mark.parametrize("log_name", INTACT)
def test_intact_shared_logs_are_identical_to_pymavlink(shared_tlog, log_name):
    log, ref = _both(shared_tlog(log_name), WANTED)
    assert log.stats.skipped_bytes == log.stats.bad_crc == log.stats.truncated_bytes == 0
    for name in WANTED:
        assert differences(log.messages[name], ref[name]) == [], name


def _per_sender(cols) -> Counter:
    return Counter(zip(cols["sysid"].tolist(), cols["compid"].tolist(), strict=True))


def _per_sender_ref(msgs) -> Counter:
    return Counter((m.get_srcSystem(), m.get_srcComponent()) for m in msgs)


def assert_at_least_pymavlink(log, ref, types) -> int:
    """Per type and sender, mavframes keeps at least pymavlink's count; returns the surplus."""
    surplus = 0
    for name in types:
        ours, theirs = _per_sender(log.messages[name]), _per_sender_ref(ref[name])
        for sender, n in theirs.items():
            assert ours[sender] >= n, (name, sender, ours[sender], n)
        surplus += sum(ours.values()) - sum(theirs.values())
    return surplus


@pytest.mark.parametrize("log_name", [n for n in SHARED if n not in INTACT])
def test_damaged_shared_logs_keep_at_least_what_pymavlink_keeps(shared_tlog, log_name):
    log, ref = _both(shared_tlog(log_name), WANTED)
    assert_at_least_pymavlink(log, ref, WANTED)


@pytest.mark.parametrize(("seed", "damage"), [(0, 1.0), (1, 1.0), (2, 3.0), (100, 6.0)])
def test_fuzzed_logs_keep_at_least_what_pymavlink_keeps(tmp_path, seed, damage):
    path = tmp_path / f"fuzz{seed}.tlog"
    path.write_bytes(fuzzed_log(seed, damage=damage))
    types = (*WANTED, "STATUSTEXT", "MISSION_ACK")
    log = decode_tlog(path, types=types, chunk_bytes=8192)
    try:
        ref = pymavlink_read(path, types)
    except AttributeError:  # pymavlink's own index crashes on some damaged files
        pytest.fail(f"seed {seed}: pymavlink cannot read this file; choose another seed")
    assert_at_least_pymavlink(log, ref, types)


def test_damaged_real_log_beats_pymavlink(tmp_path, shared_tlog):
    """On a damaged copy of a real log pymavlink loses intact frames; mavframes loses none."""
    recs, cols, rec_of = _rows_by_record(
        shared_tlog("ap_plane47_sitl_wind8_from270.tlog").read_bytes()
    )
    copy = damaged_copy(recs[:20000], seed=4, rate=0.01)
    path = tmp_path / "copy.tlog"
    path.write_bytes(copy.data)
    log = decode_tlog(path, types=WANTED)
    ref = pymavlink_read(path, WANTED)
    intact = np.array(copy.intact)
    n_intact = int(intact[rec_of["ATTITUDE"][rec_of["ATTITUDE"] < 20000]].sum())
    assert len(log.messages["ATTITUDE"]["t_unix_s"]) == n_intact  # mavframes loses none
    assert len(ref["ATTITUDE"]) < n_intact  # pymavlink loses some
    # and over every type read, per sender never fewer and in all more
    assert assert_at_least_pymavlink(log, ref, WANTED) > 0


# --- placing a log in time ------------------------------------------------------------------


def _log_with_stamps(tmp_path, stamp, n=300, boot_clock=True):
    b = TlogBuilder()
    for i in range(n):
        msg = (
            attitude(i)
            if boot_clock
            else mav2.MAVLink_vfr_hud_message(20.0, 21.0, 90, 45, 100.0, 0)
        )
        frame = b.frame(msg)
        b.data += struct.pack(">Q", stamp(i)) + frame
        if i % 10 == 0:
            frame = b.frame(mav2.MAVLink_vfr_hud_message(20.0, 21.0, 90, 45, 100.0, 0))
            b.data += struct.pack(">Q", stamp(i)) + frame
        if i == 5 and boot_clock:
            st = mav2.MAVLink_system_time_message(1_700_000_000_000_000, attitude(i).time_boot_ms)
            b.data += struct.pack(">Q", stamp(i)) + b.frame(st)
    return b.write(tmp_path / "stamps.tlog")


def test_out_of_range_timestamps_fall_back_to_the_boot_clock(tmp_path):
    path = _log_with_stamps(tmp_path, lambda i: 10**19)
    src = read_source(path)
    att = src.messages["ATTITUDE"]
    assert len(att["t_unix_s"]) == 300
    # placed by time_boot_ms (i * 100 ms), offset to unix time by SYSTEM_TIME
    boot0 = attitude(5).time_boot_ms * 1e-3
    np.testing.assert_allclose(att["t_unix_s"], 1_700_000_000.0 + att["t_boot_s"] - boot0)
    hud = src.messages["VFR_HUD"]["t_unix_s"]
    assert np.all(np.isfinite(hud)) and 1.7e9 - boot0 <= hud.min() and hud.max() < 1.7e9 + 30
    assert "boot clock" in src.clock_note and "SYSTEM_TIME" in src.clock_note
    assert src.duration_s == pytest.approx(29.9)


def test_a_few_damaged_timestamps_are_placed_between_neighbours(tmp_path):
    t0 = 1_700_000_000_000_000
    path = _log_with_stamps(tmp_path, lambda i: 2**63 if i in (50, 51) else t0 + i * 100_000)
    att = read_source(path).messages["ATTITUDE"]
    np.testing.assert_allclose(att["t_unix_s"], t0 * 1e-6 + np.arange(300) * 0.1, atol=1e-6)


def test_a_log_that_cannot_be_placed_in_time_is_an_error(tmp_path):
    path = _log_with_stamps(tmp_path, lambda i: 10**19, boot_clock=False)
    with pytest.raises(
        TlogError, match="no message carries a boot clock: the log cannot be placed"
    ):
        read_source(path)


def test_paced_playback_gives_every_intact_frame_too(tmp_path):
    import threading

    from mavframes.ingest.logs.playback import paced_messages

    b = TlogBuilder()
    for msg, kw in standard_mix(1500, seed=2):
        b.add(msg, **kw)
    recs, cols, rec_of = _rows_by_record(bytes(b.data))
    copy = damaged_copy(recs, 3, 0.03)
    path = tmp_path / "paced.tlog"
    path.write_bytes(copy.data)
    got = [(t, m) for t, m in paced_messages(path, "ardupilotmega", 1e9, threading.Event())]
    log = decode_tlog(path, types=TYPES)
    for name in ("ATTITUDE", "GLOBAL_POSITION_INT", "HEARTBEAT"):
        mine = [(t, m) for t, m in got if m.get_type() == name]
        assert [t for t, _ in mine] == log.messages[name]["t_unix_s"].tolist(), name
        assert len(mine) == int(np.array(copy.intact)[rec_of[name]].sum()), name
    att = [m for _, m in got if m.get_type() == "ATTITUDE"]
    assert [m.time_boot_ms for m in att] == log.messages["ATTITUDE"]["time_boot_ms"].tolist()
    clean = b.write(tmp_path / "clean.tlog")  # 20 ms apart
    few = list(paced_messages(clean, "ardupilotmega", 1e9, threading.Event(), 5.0, 10.0))
    t = np.array([x for x, _ in few]) - b.sent[0].t_us * 1e-6
    assert t.min() == pytest.approx(5.0) and t.max() == pytest.approx(10.0)
    assert len(few) == 251


def test_the_shared_logs_are_the_manifests(tlog_dir):
    """The list the tests are parametrized over is the folder's content, log for log."""
    assert sorted(p.name for p in tlog_dir.glob("*.tlog")) == sorted(SHARED)
