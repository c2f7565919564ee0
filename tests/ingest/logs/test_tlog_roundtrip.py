"""Round trips: frames encoded by pymavlink, written into tlogs with damage, decoded, compared
field by field with the values that went into the encoder."""

from __future__ import annotations

import struct

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav2

from mavframes.ingest.dialect import WANTED, layouts_by_name
from mavframes.ingest.logs.tlog import decode_tlog

from support.tlog import TlogBuilder, attitude, standard_mix

TYPES = (*WANTED, "STATUSTEXT")
KEY = bytes(range(32))


def _clean_ts(b: TlogBuilder) -> None:
    """Move the clock on until no timestamp byte is a magic byte (so garbage is countable)."""
    while any(x in (0xFD, 0xFE) for x in struct.pack(">Q", b.t_us + 20_000)):
        b.t_us += 1


def _expected(value, f) -> np.ndarray:
    if f.dtype.kind == "S":  # pymavlink 2.4.50: str up to the first NUL
        return np.asarray(value.split(b"\0", 1)[0].decode("ascii", "replace"))
    return np.asarray(value, dtype=f.dtype)


def assert_rows_are_sent(log, sent, name: str) -> None:
    """The decoded rows of ``name`` are exactly the intact records of that type, in order."""
    lay = layouts_by_name()[name]
    rows = [s for s in sent if s.msg.get_type() == name]
    cols = log.messages[name]
    assert len(cols["t_unix_s"]) == len(rows), name
    assert np.array_equal(cols["t_unix_s"], [s.t_us * 1e-6 for s in rows]), name
    assert np.array_equal(cols["sysid"], [s.sysid for s in rows]), name
    assert np.array_equal(cols["compid"], [s.compid for s in rows]), name
    for f in lay.fields:
        col = cols[f.name]
        assert col.shape[1:] == ((f.count,) if f.count else ()), (name, f.name)
        for i, s in enumerate(rows):
            want = _expected(getattr(s.msg, "_" + f.name + "_raw", getattr(s.msg, f.name)), f)
            assert np.array_equal(col[i], want, equal_nan=f.dtype.kind == "f"), (name, f.name, i)


def _damaged_log(tmp_path, n: int = 400):
    """Intact records of every kind plus garbage, bad CRCs and an unknown message id."""
    b = TlogBuilder()
    bad = 0
    for i, (msg, kw) in enumerate(standard_mix(n, seed=3)):
        _clean_ts(b)
        if i % 37 == 5:
            b.add_garbage(bytes([0x55, 0xAA, 0x00, 0x10, 0x33][: 1 + i % 5]))
        if i % 53 == 7:
            b.add_corrupt(attitude(i))
            bad += 1
            _clean_ts(b)
        if i % 29 == 11:
            b.add(mav2.MAVLink_wind_message(120.0, 3.0, -0.5), sysid=3, key=KEY)
            _clean_ts(b)
        b.add(msg, **kw)
    _clean_ts(b)
    frame = bytearray(b.frame(attitude(0)))
    frame[7:10] = (0x77, 0x77, 0x00)  # msgid 30583: not in the dialect
    b.data += struct.pack(">Q", b.t_us + 20_000) + bytes(frame)
    b.t_us += 20_000
    _clean_ts(b)
    b.add(attitude(n))
    return b, bad, b.write(tmp_path / "damaged.tlog")


@pytest.mark.parametrize("chunk_bytes", [4096, 16 << 20])
def test_damaged_log_gives_back_every_intact_frame(tmp_path, chunk_bytes):
    b, bad, path = _damaged_log(tmp_path)
    log = decode_tlog(path, types=TYPES, chunk_bytes=chunk_bytes)
    for name in TYPES:
        assert_rows_are_sent(log, b.sent, name)
    st = log.stats
    assert st.frames_kept == len(b.sent)
    assert st.bad_crc == bad > 0
    assert st.unknown_id == 1
    assert st.skipped_bytes == b.garbage_bytes > 0
    assert st.frames_seen == len(b.sent) + bad + 1
    assert st.signed_frames == sum(s.signed for s in b.sent) > 0
    assert st.mavlink1_frames == sum(not s.v2 for s in b.sent) > 0
    assert st.mavlink2_frames == sum(s.v2 for s in b.sent) > 0
    assert st.frames_wanted == sum(s.msg.get_type() in TYPES for s in b.sent)
    assert st.per_type["SYS_STATUS"] == sum(s.msg.get_type() == "SYS_STATUS" for s in b.sent)
    assert st.t_first_unix_s == b.sent[0].t_us * 1e-6
    assert st.t_last_unix_s == b.sent[-1].t_us * 1e-6
    assert st.truncated_bytes == 0 and st.warnings == []
    assert "bad CRC" in st.summary() and "\n" not in st.summary()


def test_small_chunks_give_the_same_columns(tmp_path):
    _, _, path = _damaged_log(tmp_path, n=1500)
    calls = []
    small = decode_tlog(path, chunk_bytes=4096, progress=lambda done, total: calls.append(done))
    big = decode_tlog(path)
    for name in WANTED:
        for col, arr in big.messages[name].items():
            assert np.array_equal(small.messages[name][col], arr, equal_nan=arr.dtype.kind == "f")
    size = path.stat().st_size
    assert len(calls) > 5 and calls == sorted(calls) and calls[-1] == size


def test_mavlink2_zero_tail_is_restored(tmp_path):
    b = TlogBuilder()
    msg = mav2.MAVLink_attitude_message(1234, 0.5, 0.0, 0.0, 0.0, 0.0, 0.0)
    s = b.add(msg)
    assert s.frame[1] == 8  # time_boot_ms + roll: the zero tail was cut on the wire
    q = mav2.MAVLink_attitude_quaternion_message(5, 1.0, 0, 0, 0, 0, 0, 0, [0, 0, 0, 0])
    b.add(q)
    log = decode_tlog(b.write(tmp_path / "zeros.tlog"), types=["ATTITUDE", "ATTITUDE_QUATERNION"])
    assert_rows_are_sent(log, b.sent, "ATTITUDE")
    assert_rows_are_sent(log, b.sent, "ATTITUDE_QUATERNION")
    assert log.messages["ATTITUDE_QUATERNION"]["repr_offset_q"].shape == (1, 4)


def test_mavlink1_frame_without_extensions_reads_them_as_zero(tmp_path):
    """A MAVLink 1 sender puts only the base fields on the wire (32 of 48 bytes here)."""
    b = TlogBuilder()
    q = mav2.MAVLink_attitude_quaternion_message(9, 0.6, 0.8, 0, 0, 1, 2, 3, [1, 2, 3, 4])
    assert len(b.add_v1_base(q).frame) == 8 + 32
    cols = decode_tlog(b.write(tmp_path / "v1.tlog"), types=["ATTITUDE_QUATERNION"]).messages
    cols = cols["ATTITUDE_QUATERNION"]
    assert cols["time_boot_ms"].tolist() == [9]
    assert np.array_equal(cols["q1"], [np.float32(0.6)])
    assert cols["repr_offset_q"].tolist() == [[0.0, 0.0, 0.0, 0.0]]


def test_signed_frames_are_decoded_and_counted(tmp_path):
    b = TlogBuilder()
    for i in range(20):
        b.add(mav2.MAVLink_wind_message(10.0 * i, 1.0 + i, 0.0), sysid=7, compid=3, key=KEY)
        b.add(attitude(i))
    assert all(s.frame[2] & 0x01 and len(s.frame) == 12 + s.frame[1] + 13 for s in b.sent[::2])
    log = decode_tlog(b.write(tmp_path / "signed.tlog"), types=["WIND", "ATTITUDE"])
    assert_rows_are_sent(log, b.sent, "WIND")
    assert_rows_are_sent(log, b.sent, "ATTITUDE")
    assert log.stats.signed_frames == 20


def test_types_argument(tmp_path):
    b = TlogBuilder()
    for msg, kw in standard_mix(50):
        b.add(msg, **kw)
    path = b.write(tmp_path / "mix.tlog")
    only = decode_tlog(path, types="ATTITUDE")
    assert list(only.messages) == ["ATTITUDE"]
    assert_rows_are_sent(only, b.sent, "ATTITUDE")
    empty = decode_tlog(path, types=["AIRSPEED", "ATTITUDE"]).messages["AIRSPEED"]
    lay = layouts_by_name()["AIRSPEED"]
    assert set(empty) == {"file_order", "t_unix_s", "sysid", "compid", *lay.field_names}
    assert all(len(v) == 0 for v in empty.values())
    assert empty["t_unix_s"].dtype == np.float64 and empty["sysid"].dtype == np.uint8
    with pytest.raises(ValueError, match="no message type 'NOT_A_MESSAGE'"):
        decode_tlog(path, types=["NOT_A_MESSAGE"])
    common = decode_tlog(path, dialect="common")  # WIND, AOA_SSA, SIMSTATE: not in common
    assert "WIND" not in common.messages and "ATTITUDE" in common.messages


def test_corrupt_length_byte_loses_nothing_else_and_invents_nothing(tmp_path):
    b = TlogBuilder()
    mix = standard_mix(300, seed=5)
    for i, (msg, kw) in enumerate(mix):
        if i in (40, 41, 150):
            frame = bytearray(b.frame(msg, **{k: v for k, v in kw.items() if k != "dt_us"}))
            frame[1] = (frame[1] + 37) % 256  # the frame claims a wrong length
            b.t_us += 20_000
            b.data += struct.pack(">Q", b.t_us) + bytes(frame)
            continue
        b.add(msg, **kw)
    log = decode_tlog(b.write(tmp_path / "badlen.tlog"), types=TYPES)
    got = sum(len(c["t_unix_s"]) for c in log.messages.values())
    want = sum(s.msg.get_type() in TYPES for s in b.sent)
    assert want - 8 <= got <= want
    for name in TYPES:  # every row is a record that was sent, in the order sent
        cols = log.messages[name]
        sent_t = [s.t_us * 1e-6 for s in b.sent if s.msg.get_type() == name]
        assert set(cols["t_unix_s"].tolist()) <= set(sent_t)
        assert np.all(np.diff(cols["t_unix_s"]) > 0)


def test_file_order_puts_the_types_back_in_the_order_written(tmp_path):
    # A clock that runs backwards half-way: file order, not the timestamps, gives the sequence.
    b = TlogBuilder()
    for i, (msg, kw) in enumerate(standard_mix(120, seed=9)):
        if i == 60:
            b.t_us -= 50_000_000
        b.add(msg, **kw)
    log = decode_tlog(b.write(tmp_path / "order.tlog"), types=TYPES)
    keyed = sorted(
        (int(k), name, j)
        for name, cols in log.messages.items()
        for j, k in enumerate(cols["file_order"])
    )
    decoded = [(name, log.messages[name]["t_unix_s"][j]) for _, name, j in keyed]
    written = [(s.msg.get_type(), s.t_us * 1e-6) for s in b.sent if s.msg.get_type() in TYPES]
    assert decoded == written
    for cols in log.messages.values():
        assert np.all(np.diff(cols["file_order"]) > 0)
