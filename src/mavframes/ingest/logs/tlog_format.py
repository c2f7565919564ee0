"""The ``.tlog`` format in the source registry (:mod:`mavframes.ingest.logs.sources`).

:func:`sniff` recognises a telemetry log by its structure: records of an 8-byte timestamp and a
MAVLink frame (magic ``0xFE`` or ``0xFD``, length byte), chained back to back, within the first
bytes. :func:`read` decodes the whole file with :func:`mavframes.ingest.logs.tlog.decode_tlog` and
turns every wanted message type into SI columns. Only the standard library is imported at module
level; the decoder (numpy, pymavlink) loads in :func:`read`.
"""

from __future__ import annotations

from pathlib import Path

from mavframes.ingest.logs.sources import Progress, SourceLog

FORMAT = "tlog"

_TIMESTAMP_LEN = 8
_MAGIC_V1, _MAGIC_V2 = 0xFE, 0xFD
_HEADER_V1, _HEADER_V2 = 6, 10  # magic .. payload, MAVLink 1 / 2
_SIGNATURE_LEN, _IFLAG_SIGNED = 13, 0x01
#: Records chained back to back that make a file a telemetry log (random bytes chain three
#: records by chance with a probability of about (2/256)^2 per magic byte).
_CHAIN_NEEDED = 3


def _next_record(head: bytes, frame: int) -> int:
    """Where the record after the frame starting at ``head[frame]`` has its frame."""
    v2 = head[frame] == _MAGIC_V2
    plen = head[frame + 1]
    signed = v2 and bool(head[frame + 2] & _IFLAG_SIGNED)
    length = (_HEADER_V2 if v2 else _HEADER_V1) + plen + 2 + (_SIGNATURE_LEN if signed else 0)
    return frame + length + _TIMESTAMP_LEN


def sniff(head: bytes) -> bool:
    """Whether ``head`` starts like a ``.tlog``: records chained back to back.

    Three records in a row (a garbage prefix before them is allowed), or, for a file shorter than
    the head, records that chain from the first byte to the end.
    """
    n = len(head)
    frame = _TIMESTAMP_LEN - 1
    while True:
        frame = min(
            (i for i in (head.find(b"\xfe", frame + 1), head.find(b"\xfd", frame + 1)) if i >= 0),
            default=-1,
        )
        if frame < 0 or frame + _HEADER_V2 > n:
            return False
        pos, count = frame, 0
        while pos + 3 <= n and head[pos] in (_MAGIC_V1, _MAGIC_V2):
            count += 1
            pos = _next_record(head, pos)
            if count >= _CHAIN_NEEDED:
                return True
        if frame == _TIMESTAMP_LEN and pos - _TIMESTAMP_LEN == n and count:
            return True  # a short file whose records end exactly at its end


def read(path: Path, dialect: str, progress: Progress | None = None) -> SourceLog:
    """Decode a ``.tlog`` into SI columns of every wanted type (see the module docstring)."""
    from mavframes.ingest.logs.tlog import source_log

    return source_log(path, dialect, progress)
