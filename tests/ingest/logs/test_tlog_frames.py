"""The vectorised pieces of the decoder against pymavlink's scalar code and plain loops."""

from __future__ import annotations

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav2

from mavframes.ingest.dialect import layouts, load_dialect
from mavframes.ingest.logs import tlog_frames as tf

from support.tlog import fuzzed_log


def _scanner() -> tf.FrameScanner:
    mod = load_dialect()
    return tf.FrameScanner(tf.Wire.from_module(mod), layouts(), mod.x25crc)


def test_x25_matches_pymavlink_for_every_length():
    t1, t2 = tf.x25_tables(mav2.x25crc)
    rng = np.random.default_rng(3)
    for n in range(0, 300, 7):
        rows = rng.integers(0, 256, (25, n + n % 2), dtype=np.uint8)
        got = tf.x25_rows(rows, n, t1, t2)
        want = [mav2.x25crc(bytes(r[:n])).crc for r in rows]
        assert got.tolist() == want, n


def _path_loop(succ: np.ndarray) -> list[int]:
    out, i = [], 0
    while len(succ) and i < len(succ):
        out.append(i)
        i = succ[i]
    return out


@pytest.mark.parametrize("m", [0, 1, 2, 3, 17, 1000, 4097])
def test_chain_path_is_the_walk(m):
    rng = np.random.default_rng(m)
    for _ in range(5):
        jump = np.where(rng.random(m) < 0.1, rng.integers(1, 60, m), rng.integers(1, 8, m))
        succ = np.minimum(np.arange(m) + jump, m)
        assert tf.chain_path(succ).tolist() == _path_loop(succ)


def test_text_column_is_pymavlinks_char_decoding():
    rng = np.random.default_rng(5)
    alphabet = [0, 65, 66, 0x7F, 0x80, 0xFF, 32]
    raw = [bytes(rng.choice(alphabet, rng.integers(0, 51)).tolist()) for _ in range(300)]
    col = tf.text_column(np.array(raw, dtype="S50"))
    for r, got in zip(raw, col, strict=True):
        assert got == mav2.MAVLink_statustext_message(0, r).text


def _chain_arrays(chain: tf.Chain) -> dict[str, np.ndarray]:
    return {k: getattr(chain, k) for k in ("offset", "mlen", "msgid", "status", "t_us", "sysid")}


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_windows_join_into_the_same_records(seed):
    """Reading a damaged file in windows of any size, each starting where the last one left
    off, keeps the same records as one window over the whole file."""
    data = np.frombuffer(fuzzed_log(seed, n=1500, damage=3.0), dtype=np.uint8)
    size = len(data)
    buf = np.concatenate([data, np.zeros(1024, np.uint8)])
    sc = _scanner()
    whole = sc.scan(buf, 0, size - 9, size).kept
    rng = np.random.default_rng(seed)
    wins, base = [], 0
    while base < size - 9:
        end = min(base + int(rng.integers(300, 3000)), size - 9)
        win = sc.scan(buf[base:], base, end, size)
        wins.append(win.kept)
        base = win.carry
    parts = tf.Chain.concat(wins)
    for k, arr in _chain_arrays(whole).items():
        assert np.array_equal(getattr(parts, k), arr), k


def test_scan_classifies_frames():
    sink = type("S", (), {"write": lambda self, b: setattr(self, "last", bytes(b))})()
    mav = mav2.MAVLink(sink, 4, 2)
    frames = []
    for msg in (mav2.MAVLink_attitude_message(1, 0.1, 0.2, 0.3, 0, 0, 0),) * 5:
        mav.send(msg)
        frames.append(bytearray(sink.last))
    frames[1][-3] ^= 1  # bad CRC
    frames[2][7:9] = b"\x99\x99"  # message id 39321: not in the dialect
    frames[3][2] |= 0x04  # a flipped incompat bit: the checksum covers it
    ts = (1_600_000_000_000_000).to_bytes(8, "big")
    data = b"".join(ts + bytes(f) for f in frames) + ts + bytes(frames[0][:10])
    buf = np.frombuffer(data + bytes(600), dtype=np.uint8)
    win = _scanner().scan(buf, 0, len(data) - 9, len(data))
    assert win.kept.offset.tolist() == [0, 4 * (8 + len(frames[0]))]
    dmg = win.damaged
    assert dmg.status.tolist() == [tf.BAD_CRC, tf.UNKNOWN, tf.BAD_CRC, tf.TRUNCATED]
    assert dmg.sysid.tolist() == [4] * 4 and dmg.compid.tolist() == [2] * 4
    assert win.kept.seq.tolist() == [0, 4]
    assert win.carry == len(data) - 9  # nothing kept after the cut record
