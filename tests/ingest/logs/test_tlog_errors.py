"""Bad input: one-line TlogError naming the problem and the offset; a cut last record is a
warning, not an error, and loses nothing before it."""

from __future__ import annotations

import struct

import numpy as np
import pytest
from pymavlink import DFReader

from mavframes.ingest.logs.tlog import TlogError, decode_tlog

from support.tlog import T0_US, TlogBuilder, attitude, standard_mix


def _one_line(exc: pytest.ExceptionInfo, *words: str) -> str:
    text = str(exc.value)
    assert "\n" not in text
    for w in words:
        assert w in text, (w, text)
    return text


def test_empty_file(tmp_path):
    p = tmp_path / "empty.tlog"
    p.write_bytes(b"")
    with pytest.raises(TlogError) as exc:
        decode_tlog(p)
    _one_line(exc, "empty.tlog", "empty file", "offset 0")


def test_too_short_for_a_record(tmp_path):
    p = tmp_path / "short.tlog"
    p.write_bytes(bytes(10))
    with pytest.raises(TlogError) as exc:
        decode_tlog(p)
    _one_line(exc, "10 bytes", "too short", "offset 0")


def test_missing_file_and_directory(tmp_path):
    with pytest.raises(TlogError) as exc:
        decode_tlog(tmp_path / "nope.tlog")
    _one_line(exc, "nope.tlog", "cannot read")
    with pytest.raises(TlogError) as exc:
        decode_tlog(tmp_path)
    _one_line(exc, "cannot read")


def test_random_bytes(tmp_path):
    p = tmp_path / "random.tlog"
    p.write_bytes(np.random.default_rng(1).integers(0, 256, 200_000, dtype=np.uint8).tobytes())
    with pytest.raises(TlogError) as exc:
        decode_tlog(p)
    _one_line(exc, "random.tlog", "not a MAVLink telemetry log", "offset 0")


def test_text_file(tmp_path):
    p = tmp_path / "notes.tlog"
    p.write_text("time,roll,pitch\n" + "".join(f"{i},0.1,0.2\n" for i in range(2000)))
    with pytest.raises(TlogError) as exc:
        decode_tlog(p)
    _one_line(exc, "not a MAVLink telemetry log", "text file", "offset 0")


def _dataflash_log() -> bytes:
    """A small ArduPilot dataflash (.bin) log: the FMT of FMT, a FMT for ATT, ATT records."""

    def fmt(msg_type: int, length: int, name: bytes, form: bytes, cols: bytes) -> bytes:
        return b"\xa3\x95\x80" + struct.pack("<BB4s16s64s", msg_type, length, name, form, cols)

    out = fmt(0x80, 89, b"FMT", b"BBnNZ", b"Type,Length,Name,Format,Columns")
    out += fmt(0x81, 3 + 8 + 12, b"ATT", b"Qfff", b"TimeUS,Roll,Pitch,Yaw")
    for i in range(3000):
        out += b"\xa3\x95\x81" + struct.pack("<Qfff", 1000 * i, 0.1, 0.2, 0.3)
    return out


def test_dataflash_bin_log(tmp_path):
    p = tmp_path / "flight.bin"
    p.write_bytes(_dataflash_log())
    df = DFReader.DFReader_binary(str(p))  # pymavlink itself reads it as a dataflash log
    assert df.recv_match(type="ATT").Roll == pytest.approx(0.1)
    with pytest.raises(TlogError) as exc:
        decode_tlog(p)
    _one_line(exc, "flight.bin", "not a MAVLink telemetry log", "dataflash", "offset 0")


def test_frames_of_another_dialect(tmp_path):
    b = TlogBuilder()
    for i in range(100):
        frame = bytearray(b.frame(attitude(i)))
        frame[7:10] = b"\x10\x27\x01"  # message id 75536: not in ardupilotmega
        b.data += struct.pack(">Q", T0_US + i) + bytes(frame)
    with pytest.raises(TlogError) as exc:
        decode_tlog(b.write(tmp_path / "other.tlog"))
    _one_line(exc, "100 frames from offset 0", "'ardupilotmega' dialect knows")


def _good_log(tmp_path):
    b = TlogBuilder()
    for msg, kw in standard_mix(200):
        b.add(msg, **kw)
    return b, b.write(tmp_path / "good.tlog")


@pytest.mark.parametrize("keep", [5, 8, 8 + 3, 8 + 12, -3])
def test_cut_last_record_keeps_everything_before_it(tmp_path, keep):
    """Cut inside the timestamp, right after it, in the header, in the payload, in the CRC."""
    b, path = _good_log(tmp_path)
    whole = decode_tlog(path)
    last = b.sent[-1]
    start = len(b.data) - 8 - len(last.frame)
    cut = start + keep if keep > 0 else len(b.data) + keep
    path.write_bytes(bytes(b.data[:cut]))
    log = decode_tlog(path)
    assert log.stats.truncated_bytes == cut - start
    assert log.stats.warnings == [
        f"last record cut short: {cut - start} bytes at offset {start} ignored"
    ]
    assert "cut short" in log.stats.summary()
    assert log.stats.frames_kept == len(b.sent) - 1
    name = last.msg.get_type()
    for t, cols in whole.messages.items():
        n = len(cols["t_unix_s"]) - (t == name)
        for c, arr in cols.items():
            assert np.array_equal(log.messages[t][c], arr[:n], equal_nan=arr.dtype.kind == "f")


def test_garbage_prefix_is_skipped(tmp_path):
    b, path = _good_log(tmp_path)
    junk = bytes(range(0x20, 0x7F)) * 3  # no magic byte in it
    path.write_bytes(junk + bytes(b.data))
    log = decode_tlog(path)
    assert log.stats.frames_kept == len(b.sent)
    assert log.stats.skipped_bytes == len(junk)


def test_a_tlog_stamped_from_zero_is_on_the_boot_clock_unless_system_time_gives_unix_time(
    tmp_path,
):
    """Record stamps counted from 0 (a capture tool's relative clock): the boot clock places the
    rows; SYSTEM_TIME then gives the wall clock, without it there is none (no made-up 1970)."""
    from pymavlink.dialects.v20 import ardupilotmega as mav2

    from mavframes.ingest.logs.sources import read_source

    def log(name: str, system_time: bool):
        b = TlogBuilder()
        b.t_us = 0
        for i in range(100):
            b.add(attitude(i))
            if system_time and i % 10 == 0:
                unix_us = 1_700_000_000_000_000 + i * 100_000
                b.add(mav2.MAVLink_system_time_message(unix_us, i * 100))
        return read_source(b.write(tmp_path / name))

    relative = log("relative.tlog", system_time=False)
    assert not relative.wall_clock and relative.boot_seconds
    assert relative.t_first_s == pytest.approx(0.0) and relative.t_last_s == pytest.approx(9.9)
    timed = log("timed.tlog", system_time=True)
    assert timed.wall_clock and not timed.boot_seconds
    assert timed.t_first_s == pytest.approx(1_700_000_000.0)
