"""Parity with pymavlink: the decoder keeps exactly the frames pymavlink's tlog reader returns
(same count, order, values, timestamps, source ids), on the real shared logs and on synthetic
logs damaged in every way the reader reacts to."""

from __future__ import annotations

import functools
import re
import struct
from pathlib import Path

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav2

from mavframes.ingest import tlog_frames as tf
from mavframes.ingest.dialect import WANTED, layouts, load_dialect
from mavframes.ingest.tlog import decode_tlog

from support.shared import shared_tlog_names
from test_tlog_support import (
    TlogBuilder,
    attitude,
    differences,
    fuzzed_log,
    pymavlink_index,
    pymavlink_read,
)

SHARED = shared_tlog_names()  # collected at import: an empty folder gives no parity cases...


def test_all_manifest_logs_are_present(tlog_dir):
    """...so this one fails in CI (the tlog_dir fixture) when the logs are missing."""
    manifest = (tlog_dir / "MANIFEST.md").read_text()
    names = re.findall(r"^\| (\S+\.tlog) \|", manifest, flags=re.M)
    assert len(set(names)) == 12
    assert set(names) <= {p.name for p in tlog_dir.glob("*.tlog")}
    assert set(names) <= set(SHARED)  # every one of them has its parity cases


@functools.lru_cache(maxsize=2)
def _both(path: Path, types: tuple[str, ...]):
    return decode_tlog(path, types=types), pymavlink_read(path, types)


@pytest.mark.parametrize("msg_type", WANTED)
@pytest.mark.parametrize("log_name", SHARED)
def test_shared_log_parity(shared_tlog, log_name, msg_type):
    log, ref = _both(shared_tlog(log_name), WANTED)
    assert differences(log.messages[msg_type], ref[msg_type]) == []


def _walk(path: Path) -> tf.Chain:
    """The vectorised index walk over a whole file in one window."""
    mod = load_dialect()
    scanner = tf.FrameScanner(tf.Wire.from_module(mod), layouts(), mod.x25crc)
    data = np.fromfile(path, dtype=np.uint8)
    buf = np.concatenate([data, np.zeros(512, np.uint8)])
    return scanner.scan(buf, 0, len(data) - 14, len(data)).chain


def _index_of(chain: tf.Chain) -> dict[int, list[int]]:
    known = np.isin(chain.msgid, list(layouts()))
    return {
        int(i): chain.offset[known & (chain.msgid == i)].tolist()
        for i in np.unique(chain.msgid[known])
    }


@pytest.mark.parametrize("log_name", SHARED)
def test_shared_log_index_walk_is_pymavlinks(shared_tlog, log_name):
    path = shared_tlog(log_name)
    assert _index_of(_walk(path)) == pymavlink_index(path)


# seeds where pymavlink itself gets through init_arrays (102 makes it raise AttributeError)
FUZZ = [(seed, 1.0) for seed in range(6)] + [(seed, 6.0) for seed in (100, 101, 103)]


@pytest.mark.parametrize(("seed", "damage"), FUZZ)
def test_damaged_log_parity(tmp_path, seed, damage):
    path = tmp_path / f"fuzz{seed}.tlog"
    path.write_bytes(fuzzed_log(seed, damage=damage))
    assert _index_of(_walk(path)) == pymavlink_index(path)
    for types in ((*WANTED, "STATUSTEXT", "MISSION_ACK"), ("ATTITUDE",)):
        log = decode_tlog(path, types=types, chunk_bytes=8192)
        ref = pymavlink_read(path, types)
        for name in types:
            assert differences(log.messages[name], ref[name]) == [], (types, name)


def test_short_mavlink1_frame_after_mavlink2_is_replayed(tmp_path):
    """pymavlink asks for 12 bytes after a MAVLink 2 frame: a MAVLink 1 MISSION_ACK (11 bytes)
    is over-read into the next record's timestamp, and the leftover spoils a later parse."""
    b = TlogBuilder()
    b.add(mav2.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3), sysid=255, compid=190)
    for i in range(30):
        b.add(attitude(i))
        if i == 20:
            ack = b.add_v1_base(mav2.MAVLink_mission_ack_message(1, 1, 0))
            assert len(ack.frame) == 11
    path = b.write(tmp_path / "ack.tlog")
    log = decode_tlog(path)
    ref = pymavlink_read(path, WANTED)
    for name in WANTED:
        assert differences(log.messages[name], ref[name]) == []
    # the first HEARTBEAT is intact, but pymavlink does not return it
    assert len(ref["HEARTBEAT"]) == 0 and log.stats.per_type["HEARTBEAT"] == 1
    assert log.stats.replayed_messages > len(log.stats.per_type)


def test_implausible_timestamp_after_a_bad_frame_ends_pymavlinks_read(tmp_path):
    """A good frame with a wild timestamp, then a bad frame: pymavlink's scan_timestamp looks
    for a time near the wild one, runs off the end of the file, and returns nothing more."""
    b = TlogBuilder()
    for i in range(50):
        if i == 20:
            frame = b.frame(attitude(i))
            b.data += struct.pack(">Q", 2**60) + frame
            b.add_corrupt(attitude(i))
            continue
        b.add(attitude(i))
    path = b.write(tmp_path / "wild.tlog")
    log = decode_tlog(path, types=["ATTITUDE"])
    ref = pymavlink_read(path, ["ATTITUDE"])
    assert differences(log.messages["ATTITUDE"], ref["ATTITUDE"]) == []
    assert len(ref["ATTITUDE"]) == 21 and log.stats.per_type["ATTITUDE"] == 50


@pytest.mark.parametrize("where", ["middle", "after the last visited record"])
def test_random_garbage_block_parity(tmp_path, where):
    """16 kB of random bytes: spurious frames of many types in pymavlink's index, timestamp
    scans, and (late in the file) the sequential read after the last visited record."""
    junk = np.random.default_rng(11).integers(0, 256, 16384, np.uint8).tobytes()
    b = TlogBuilder()
    for i in range(400):
        b.add(attitude(i))
        if i == 200 and where == "middle":
            b.add_garbage(junk)
    if where != "middle":
        b.add_garbage(junk)
        for _ in range(50):  # not visited: read only by the sequential stretch
            b.add(mav2.MAVLink_sys_status_message(1, 1, 1, 500, 12000, -1, 50, 0, 0, 0, 0, 0, 0))
    path = b.write(tmp_path / "garbage.tlog")
    types = (*WANTED, "STATUSTEXT")
    log = decode_tlog(path, types=types)
    ref = pymavlink_read(path, types)
    for name in types:
        assert differences(log.messages[name], ref[name]) == [], name
    assert log.stats.per_type["ATTITUDE"] >= 400
