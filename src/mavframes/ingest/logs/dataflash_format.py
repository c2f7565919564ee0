"""The DataFlash ``.bin`` format in the source registry (:mod:`mavframes.ingest.logs.sources`).

:func:`sniff` recognises an ArduPilot onboard log by its first records: the header ``A3 95``
with FMT's type id ``0x80``, and the next record ``FMT_LENGTH`` bytes on starting with ``A3 95``
too (ArduPilot writes the FMT records first). :func:`read` decodes the file with
:func:`mavframes.ingest.logs.dataflash.read_dataflash` and maps it with
:func:`mavframes.ingest.logs.dataflash_si.messages_from_dataflash`. Only the standard library is
imported at module level; the reader (numpy) loads in :func:`read`.

Damage: the format has no checksum, so no record is known to be bad; ``bytes_skipped`` are the
bytes stepped over to resynchronise (and before the first record), ``truncated_bytes`` those
after the last whole record, and ``counts`` has one :class:`DamageCount` of kind ``"resync"`` per
record type that preceded a resynchronisation (no sender: DataFlash has none).
"""

from __future__ import annotations

from pathlib import Path

from mavframes.ingest.logs.sources import (
    Damage,
    DamageCount,
    Progress,
    SourceError,
    SourceLog,
    time_span,
)

FORMAT = "dataflash"
_HEAD = b"\xa3\x95\x80"
_FMT_LENGTH = 89


def sniff(head: bytes) -> bool:
    """Whether ``head`` starts like a DataFlash log: an FMT record, then another record.

    The FMT record may follow a little garbage (a log downloaded over MAVLink can start with
    padding): the first ``A3 95 80`` within the head counts, if the next record's header is
    where FMT's length puts it (or the file ends there).
    """
    at = head.find(_HEAD)
    if at < 0:
        return False
    nxt = head[at + _FMT_LENGTH : at + _FMT_LENGTH + 2]
    return nxt == _HEAD[:2] or len(head) == at + _FMT_LENGTH


def read(path: Path, dialect: str, progress: Progress | None = None) -> SourceLog:
    """Read a ``.bin`` into SI columns in MAVLink's vocabulary (see the module docstring)."""
    import math

    from mavframes.ingest.logs.dataflash import DataFlashError, read_dataflash
    from mavframes.ingest.logs.dataflash_si import TYPES, messages_from_dataflash

    size = max(path.stat().st_size, 1)
    if progress is not None:
        progress(0, size)
    try:
        log = read_dataflash(path, types=TYPES)
    except DataFlashError as exc:
        raise SourceError(str(exc)) from exc
    messages, provenance = messages_from_dataflash(log)
    if "ATTITUDE" not in messages:
        raise SourceError(f"{path}: a DataFlash log without ATT records (nothing to align)")
    s = log.stats
    damage = Damage(
        bytes_total=s.bytes_total,
        records_kept=s.records,
        bytes_skipped=s.skipped_bytes + s.leading_bytes,
        truncated_bytes=s.tail_bytes,
        counts=[DamageCount("resync", name, n) for name, n in sorted(s.resyncs_after.items())],
        warnings=list(s.warnings),
    )
    offset = log.unix_offset_s()
    clock = "t_unix_s" if math.isfinite(offset) else "t_boot_s"
    first, last = time_span(messages, clock)
    if progress is not None:
        progress(size, size)
    return SourceLog(
        path=path,
        format=FORMAT,
        messages=messages,
        damage=damage,
        provenance=provenance,
        records={k: v for k, v in s.per_type.items() if v},
        clock=clock,
        clock_note="" if clock == "t_unix_s" else "no GPS time in the log",
        t_first_s=first,
        t_last_s=last,
    )
