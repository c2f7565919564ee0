"""Damaged copies of telemetry logs whose every intact record is known by construction.

A log is split into its records (8-byte timestamp + frame); :func:`damaged_copy` writes them
again one by one, damaging some on purpose: bytes of the frame changed (every changed byte
really differs), the frame cut short, random bytes inserted in front of a record (plain or
full of magic bytes), the timestamp overwritten (the frame stays intact). The copy says, per
original record, whether its frame went out intact and with which timestamp.
"""

from __future__ import annotations

import random
import struct
from dataclasses import dataclass

import numpy as np

from mavframes.ingest.dialect import layouts, load_dialect
from mavframes.ingest.logs import tlog_frames as tf

SIGNATURE_LEN = 13


def records_of(data: bytes) -> list[bytes]:
    """The records of an intact log (every byte in a valid record; asserted)."""
    mod = load_dialect()
    scanner = tf.FrameScanner(tf.Wire.from_module(mod), layouts(), mod.x25crc)
    buf = np.frombuffer(data + bytes(600), dtype=np.uint8)
    win = scanner.scan(buf, 0, len(data) - 9, len(data))
    kept = win.kept
    assert win.damaged.n == 0 and int(kept.mlen.sum()) == len(data), "not an intact log"
    return [data[o : o + n] for o, n in zip(kept.offset.tolist(), kept.mlen.tolist(), strict=True)]


def _frame_body_len(frame: bytes) -> int:
    """Bytes of the frame the checksum protects or is (the signature excluded)."""
    signed = frame[0] == 0xFD and frame[2] & 0x01
    return len(frame) - (SIGNATURE_LEN if signed else 0)


@dataclass
class DamagedCopy:
    data: bytes
    intact: list[bool]  # per original record: its frame is in the copy unchanged
    t_us: list[int]  # per original record: the timestamp written in front of it
    garbage_bytes: int  # bytes inserted between records
    damaged_records: int


def damaged_copy(records: list[bytes], seed: int, rate: float = 0.03) -> DamagedCopy:
    """Write ``records`` again with about ``rate`` of them damaged in each way (module doc)."""
    rnd = random.Random(seed)
    out = bytearray()
    intact, stamps = [], []
    garbage = damaged = 0
    for rec in records:
        ts, frame = bytearray(rec[:8]), bytearray(rec[8:])
        ok = True
        r = rnd.random()
        if r < rate:  # change 1..4 bytes of the frame
            body = _frame_body_len(frame)
            for i in rnd.sample(range(body), min(body, rnd.randint(1, 4))):
                frame[i] ^= rnd.randint(1, 255)
            ok = False
        elif r < 2 * rate:  # cut the frame short (inside what its checksum protects)
            frame = frame[: rnd.randrange(1, _frame_body_len(frame))]
            ok = False
        elif r < 3 * rate:  # random bytes in front of the record
            junk = bytes(rnd.randrange(256) for _ in range(rnd.randint(1, 60)))
            out += junk
            garbage += len(junk)
        elif r < 3.5 * rate:  # bytes that look like frame starts
            junk = bytes(
                rnd.choice([0xFE, 0xFD, 0, 9, 33, 0xFF]) for _ in range(rnd.randint(1, 30))
            )
            out += junk
            garbage += len(junk)
        elif r < 4 * rate:  # a damaged timestamp: the frame is intact
            ts = bytearray(rnd.randrange(256) for _ in range(8))
        damaged += not ok
        intact.append(ok)
        stamps.append(struct.unpack(">Q", bytes(ts))[0])
        out += ts + frame
    return DamagedCopy(bytes(out), intact, stamps, garbage, damaged)
