"""The .rrd copier keeps every whole message written when a write fails part-way through a
block of many (the copier reads up to 1 MiB from the pipe at once when it falls behind)."""

from __future__ import annotations

import json
import struct
import subprocess
import sys
import textwrap

from mavframes.sinks.rerun_open import RrdFrames

HEADER = b"RRF2" + bytes(8)  # the stream header: magic, version, options (12 bytes)


def _stream(sizes: list[int]) -> tuple[bytes, list[int]]:
    """An .rrd-framed byte stream of messages with payloads of ``sizes``, and where each ends."""
    out, ends = bytearray(HEADER), []
    for k, n in enumerate(sizes):
        out += struct.pack("<QQ", 1, n) + bytes([k % 251]) * n
        ends.append(len(out))
    return bytes(out), ends


def test_frames_know_where_each_message_ends():
    data, ends = _stream([100, 5000, 7, 30_000])
    frames = RrdFrames()
    for k in range(0, len(data), 777):  # fed in pieces that cut through messages
        frames.feed(data[k : k + 777])
    assert frames.end == ends[-1]
    assert frames.last_end(ends[2] + 10) == ends[2]
    assert frames.last_end(ends[0] - 1) == len(HEADER)
    frames.forget(ends[1])
    assert frames.last_end(ends[1] + 1) == ends[1]  # the last before is kept


def test_a_write_that_fails_in_a_block_keeps_the_whole_messages_before(tmp_path):
    sizes = [20_000] * 40  # about 800 kB in one block, a limit at 300 kB
    data, ends = _stream(sizes)
    limit = 300_000
    path = tmp_path / "r.rrd"
    script = textwrap.dedent(f"""
        import resource, signal, sys
        from pathlib import Path
        from mavframes.sinks.rerun_open import RrdWriter
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # EFBIG, not a signal
        w = RrdWriter(Path({str(path)!r}))
        data = sys.stdin.buffer.read()
        resource.setrlimit(resource.RLIMIT_FSIZE, ({limit}, {limit}))
        w._frames.feed(data)
        w._write(data)  # what the copier does with a block of whole messages
        print(w.written, w.error.errno if w.error else None)
    """)
    r = subprocess.run([sys.executable, "-c", script], input=data, capture_output=True, timeout=60)
    assert r.returncode == 0, r.stderr.decode()
    written, errno = map(json.loads, r.stdout.decode().split())
    want = max(e for e in ends if e <= limit)  # the last whole message under the limit
    assert errno is not None  # the write failed (EFBIG)
    assert written == path.stat().st_size == want
    assert path.read_bytes() == data[:want]
