"""One interface for every log format: content sniffing -> reader -> :class:`SourceLog`.

A log file of any supported format becomes one :class:`SourceLog`: SI columns in MAVLink's
vocabulary (``messages``: message name -> exactly the dict :func:`mavframes.ingest.inputs.to_si`
produces for that message: same keys, SI units, ``t_unix_s``, ``t_boot_s``, ``sysid``,
``compid``), so :func:`mavframes.ingest.align.align` and everything downstream run unchanged on
it; the reader's damage statistics in a format-neutral form (:class:`Damage`); and where each
message came from (``provenance``). Quantities MAVLink has no message for (a simulator's truth,
modes, text messages) are extra entries of ``messages`` under names that are not MAVLink message
names (e.g. ``"SIM_TRUTH"``), each documented by its reader.

:func:`read_source` picks the reader by the file's content (its first :data:`SNIFF_BYTES`), never
by its name; a file no format claims raises :class:`UnknownFormat` (a :class:`SourceError`: one
line, the command exits 2). ``start_s`` / ``end_s`` cut every message to a time range, in seconds
from the log's start (:func:`clip`), the same for every format.

Registering a format (one entry in :data:`FORMATS`)
---------------------------------------------------
Write one module, e.g. ``mavframes/ingest/logs/dataflash.py``, with

* ``sniff(head: bytes) -> bool``: whether ``head`` (the file's first :data:`SNIFF_BYTES`, fewer
  for a short file) starts like this format. It must be cheap and exact enough not to claim
  another format's files (the tests sniff every shared log against every format);
* ``read(path: Path, dialect: str, progress) -> SourceLog``: the whole file (``dialect`` names
  the MAVLink dialect of ``pymavlink.dialects.v20`` to decode MAVLink frames with), with
  ``progress(done, total)`` called now and then (any unit; ``done == total`` at the end). Raise a
  :class:`SourceError` subclass with a one-line message (file, byte offset, what is wrong) for a
  file that cannot be read.

and add ``Format("dataflash", "mavframes.ingest.logs.dataflash:sniff",
"mavframes.ingest.logs.dataflash:read", "ArduPilot DataFlash log", (".bin",))`` to
:data:`FORMATS`. The suffixes are what its files are usually named (:data:`SUFFIXES`): the
readers never go by them, but a batch does not pass over a file so named, and a live link
refuses such a file as a connection.
The sniffer's module is imported to sniff, so it must not import numpy, pymavlink, pyulog or
rerun at module level (a test checks this in a fresh interpreter: a Rerun data loader rejects an
unsupported file before any of them loads). Either keep those imports inside ``read`` or point
``sniff`` at a light module of its own. The reader is imported only when its format is chosen.

This module itself imports only the standard library.
"""

from __future__ import annotations

import importlib
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from mavframes.errors import UserError

if TYPE_CHECKING:  # pragma: no cover
    from mavframes.ingest.columns import Columns

#: Bytes of the file's start given to every sniffer.
SNIFF_BYTES = 4096

#: Unix times [s] a log's wall clock can plausibly show (2000-01-01 .. 2100-01-01); outside
#: them a record's time is damaged or was never set.
PLAUSIBLE_UNIX_S = (946_684_800.0, 4_102_444_800.0)

Progress = Callable[[int, int], None]

#: How each :class:`DamageCount` kind reads in a report.
DAMAGE_LABELS = {
    "bad_crc": "bad CRC",
    "unknown_id": "unknown id",
    "bad_flags": "bad incompat flags",
    "bad_length": "bad length",
}


class SourceError(UserError, ValueError):
    """A file that cannot be read as a log; the message says which, why and where (one line)."""


class UnknownFormat(SourceError):
    """No registered format recognises the file's content."""


@dataclass(frozen=True)
class DamageCount:
    """Damaged records of one kind, record type and sender.

    ``kind`` is ``"bad_crc"`` (checksum wrong), ``"unknown_id"`` (a record type the reader does
    not know), ``"bad_flags"`` (MAVLink 2 incompatibility flags the reader cannot honour) or a
    format's own kind (its docstring says). ``record`` names the record type as the damaged
    header claims it (``"ATTITUDE"``, ``"id 142"``); ``sysid`` / ``compid`` the sender the
    header claims, or ``None`` where the format has no sender or the header is unreadable.
    """

    kind: str
    record: str
    count: int
    sysid: int | None = None
    compid: int | None = None


@dataclass(frozen=True)
class SequenceLoss:
    """Sequence-number loss of one sender (MAVLink's 8-bit ``seq``, as pymavlink's mavloss).

    ``received`` intact frames; ``lost`` is the sum of the gaps ``(seq - previous - 1) mod 256``
    between consecutive intact frames of this sender.
    """

    sysid: int
    compid: int
    received: int
    lost: int

    @property
    def lost_fraction(self) -> float:
        total = self.received + self.lost
        return self.lost / total if total else 0.0


@dataclass
class Damage:
    """What a reader could not use, format-neutral (zeros where a format has no such thing).

    ``records_kept`` intact records of known types; ``records_damaged`` records found but not
    kept (their kinds and senders in ``counts``); ``bytes_skipped`` bytes between records that
    belong to no record found; ``truncated_bytes`` a last record cut short by the end of the file;
    ``sequence`` the sequence loss per sender (formats with sequence numbers: tlog);
    ``signed_records`` the intact records that carry a MAVLink 2 signature (None for formats
    without signing).
    """

    bytes_total: int = 0
    records_kept: int = 0
    records_damaged: int = 0
    bytes_skipped: int = 0
    truncated_bytes: int = 0
    counts: list[DamageCount] = field(default_factory=list)
    sequence: list[SequenceLoss] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    signed_records: int | None = None

    def total(self, kind: str) -> int:
        """Damaged records of one kind, over every record type and sender."""
        return sum(c.count for c in self.counts if c.kind == kind)

    def by_sender(self) -> dict[tuple[int | None, int | None], dict[tuple[str, str], int]]:
        """``{(sysid, compid): {(kind, record): count}}``."""
        out: dict[tuple[int | None, int | None], dict[tuple[str, str], int]] = {}
        for c in self.counts:
            per = out.setdefault((c.sysid, c.compid), {})
            per[(c.kind, c.record)] = per.get((c.kind, c.record), 0) + c.count
        return out

    def summary(self) -> str:
        """One line: kept, damaged by kind, skipped and truncated bytes, warnings."""
        kinds: dict[str, int] = {}
        for c in self.counts:
            kinds[c.kind] = kinds.get(c.kind, 0) + c.count
        text = f"{self.bytes_total} bytes, {self.records_kept} intact records"
        if self.signed_records is not None:
            unsigned = self.records_kept - self.signed_records
            text += f" ({self.signed_records} signed, {unsigned} unsigned)"
        if kinds:
            text += ", damaged: " + ", ".join(
                f"{n} {DAMAGE_LABELS.get(k, k)}" for k, n in sorted(kinds.items())
            )
        text += f", {self.bytes_skipped} bytes skipped"
        if self.truncated_bytes:
            text += f", {self.truncated_bytes} bytes of a cut last record"
        if self.warnings:
            text += "; " + "; ".join(self.warnings)
        return text

    def as_dict(self) -> dict[str, Any]:
        """Plain JSON-ready form."""
        return {
            "bytes_total": self.bytes_total,
            "records_kept": self.records_kept,
            "records_damaged": self.records_damaged,
            "bytes_skipped": self.bytes_skipped,
            "truncated_bytes": self.truncated_bytes,
            "signed_records": self.signed_records,
            "damaged": [c.__dict__ for c in self.counts],
            "sequence": [{**s.__dict__, "lost_fraction": s.lost_fraction} for s in self.sequence],
            "warnings": list(self.warnings),
        }


@dataclass
class SourceLog:
    """One log file read into SI columns (see the module docstring).

    ``format`` is the :class:`Format` name; ``messages`` the SI columns per message name;
    ``damage`` the reader's counts; ``provenance`` message name -> the record it was made from
    (``"MAVLink ATTITUDE (30)"``, ``"DataFlash ATT"``, ``"ULog vehicle_attitude"``);
    ``records`` intact records per record type of the file (for rates); ``clock`` which time
    column places the log in time, ``"t_unix_s"`` or ``"t_boot_s"`` (when the file's wall clock
    is missing or unusable: ``clock_note`` says why); ``t_first_s`` / ``t_last_s`` the first and
    last time on that clock [s] (NaN when nothing was read); ``range_s`` the ``(start_s, end_s)``
    cut applied, in seconds from the log's start; ``boot_seconds``: ``t_unix_s`` holds seconds
    since boot, not a wall clock (a tlog whose record timestamps are unusable and which has no
    SYSTEM_TIME to offset its boot clock).
    """

    path: Path
    format: str
    messages: dict[str, Columns]
    damage: Damage
    provenance: dict[str, str] = field(default_factory=dict)
    records: dict[str, int] = field(default_factory=dict)
    clock: str = "t_unix_s"
    clock_note: str = ""
    t_first_s: float = math.nan
    t_last_s: float = math.nan
    range_s: tuple[float | None, float | None] = (None, None)
    boot_seconds: bool = False

    @property
    def wall_clock(self) -> bool:
        """Whether the log's times are on a wall clock (unix time), not the boot clock."""
        return self.clock == "t_unix_s" and not self.boot_seconds

    @property
    def duration_s(self) -> float:
        return self.t_last_s - self.t_first_s

    def summary(self) -> str:
        """One line: format, damage, span."""
        text = f"{self.format}, {self.damage.summary()}"
        if math.isfinite(self.duration_s):
            text += f", {self.duration_s:.1f} s"
        if self.range_s != (None, None):
            a, b = self.range_s
            text += f" (cut to {a or 0:g}-" + (f"{b:g} s)" if b is not None else "end)")
        return text


@dataclass(frozen=True)
class Format:
    """A registered log format: ``sniff`` and ``read`` are ``"module:function"`` references;
    ``title`` says what it is in words, ``suffixes`` how its files are usually named (lower
    case, with the dot)."""

    name: str
    sniff: str
    read: str
    title: str
    suffixes: tuple[str, ...]

    @property
    def description(self) -> str:
        """The title with the suffixes: ``"PX4 ULog (.ulg)"``."""
        return f"{self.title} ({', '.join(self.suffixes)})"

    def sniffer(self) -> Callable[[bytes], bool]:
        return _resolve(self.sniff)

    def reader(self) -> Callable[..., SourceLog]:
        return _resolve(self.read)


#: Every format, tried in this order; the first whose sniffer accepts the file's head reads it.
FORMATS: tuple[Format, ...] = (
    Format(
        "ulog",
        "mavframes.ingest.logs.ulog_format:sniff",
        "mavframes.ingest.logs.ulog_format:read",
        "PX4 ULog",
        (".ulg",),
    ),
    Format(
        "dataflash",
        "mavframes.ingest.logs.dataflash_format:sniff",
        "mavframes.ingest.logs.dataflash_format:read",
        "ArduPilot DataFlash log",
        (".bin",),
    ),
    Format(
        "tlog",
        "mavframes.ingest.logs.tlog_format:sniff",
        "mavframes.ingest.logs.tlog_format:read",
        "MAVLink telemetry log",
        (".tlog",),
    ),
)

#: Every registered format's file name suffixes, in :data:`FORMATS` order.
SUFFIXES: tuple[str, ...] = tuple(s for fmt in FORMATS for s in fmt.suffixes)


def _resolve(ref: str) -> Callable[..., Any]:
    module, _, attr = ref.partition(":")
    return getattr(importlib.import_module(module), attr)


def _head(path: Path) -> bytes:
    try:
        with open(path, "rb") as f:
            return f.read(SNIFF_BYTES)
    except IsADirectoryError as exc:
        raise SourceError(f"{path}: is a directory, not a log file") from exc
    except FileNotFoundError as exc:
        raise SourceError(f"{path}: no such file") from exc
    except OSError as exc:
        raise SourceError(f"{path}: cannot read the file: {exc.strerror}") from exc


def sniff(path: str | Path) -> Format | None:
    """The format whose sniffer accepts the file's first bytes, or ``None``.

    Imports only the sniffers (no numpy, pymavlink or rerun): cheap enough for a viewer's data
    loader to reject an unsupported file at once. Raises :class:`SourceError` if the file
    cannot be opened.
    """
    head = _head(Path(path))
    for fmt in FORMATS:
        if fmt.sniffer()(head):
            return fmt
    return None


def format_of(path: str | Path) -> Format:
    """:func:`sniff`, raising :class:`UnknownFormat` with one line when no format matches."""
    path = Path(path)
    fmt = sniff(path)
    if fmt is not None:
        return fmt
    head = _head(path)
    if not head:
        detail = "empty file (0 bytes)"
    elif all(32 <= b < 127 or b in (9, 10, 13) for b in head[:256]):
        detail = "it starts like a text file, at offset 0"
    else:
        detail = f"first bytes {head[:8].hex(' ')} at offset 0"
    known = ", ".join(f.description for f in FORMATS)
    raise UnknownFormat(f"{path}: not a log this program reads ({detail}); it reads {known}")


def read_source(
    path: str | Path,
    dialect: str | None = None,
    start_s: float | None = None,
    end_s: float | None = None,
    progress: Progress | None = None,
) -> SourceLog:
    """Read one log of any registered format, chosen by content, optionally cut in time.

    Parameters
    ----------
    path
        The log file.
    dialect
        The MAVLink dialect (a module of ``pymavlink.dialects.v20``) MAVLink frames are decoded
        with; default :data:`~mavframes.ingest.dialect.DEFAULT_DIALECT` (the settings'
        ``[link] dialect``).
    start_s, end_s
        Keep only rows from ``start_s`` to ``end_s`` seconds after the log's first record (on
        the log's clock, :attr:`SourceLog.clock`); ``None``: from the start / to the end.
    progress
        ``progress(done, total)`` as the reader goes.

    Raises
    ------
    SourceError
        Unknown format (:class:`UnknownFormat`), unreadable file, or a bad time range.
    """
    if start_s is not None and end_s is not None and end_s <= start_s:
        raise SourceError(f"--end ({end_s:g} s) must be after --start ({start_s:g} s)")
    if start_s is not None and start_s < 0:
        raise SourceError(f"--start must not be negative, not {start_s:g} s")
    path = Path(path)
    fmt = format_of(path)
    if dialect is None:
        from mavframes.ingest.dialect import DEFAULT_DIALECT as dialect
    log = fmt.reader()(path, dialect, progress)
    if start_s is not None or end_s is not None:
        log = clip(log, start_s, end_s)
    return log


def clip(log: SourceLog, start_s: float | None, end_s: float | None) -> SourceLog:
    """The rows of every message within ``[start_s, end_s]`` seconds from the log's start.

    Times are on the log's clock (:attr:`SourceLog.clock`) relative to :attr:`SourceLog.t_first_s`.
    Rows without a time on that clock (NaN, e.g. HEARTBEAT has no boot time) are kept: they place
    nothing in time. Raises :class:`SourceError` when the range holds no row at all.
    """
    import numpy as np

    t0 = log.t_first_s
    lo = -math.inf if start_s is None else t0 + start_s
    hi = math.inf if end_s is None else t0 + end_s
    out: dict[str, Columns] = {}
    kept = 0
    for name, cols in log.messages.items():
        t = np.asarray(cols.get(log.clock, cols["t_unix_s"]), dtype=np.float64)
        keep = ~((t < lo) | (t > hi))  # NaN stays
        kept += int(np.count_nonzero(keep & np.isfinite(t)))
        n = len(t)
        out[name] = {
            k: (v[keep] if isinstance(v, np.ndarray) and v.shape[:1] == (n,) else v)
            for k, v in cols.items()
        }
    if kept == 0:
        rng = f"{start_s or 0:g}-" + (f"{end_s:g}" if end_s is not None else "end")
        raise SourceError(
            f"{log.path}: no data from {rng} s (the log spans {log.duration_s:.1f} s)"
        )
    first, last = time_span(out, log.clock)
    return SourceLog(
        path=log.path,
        format=log.format,
        messages=out,
        damage=log.damage,
        provenance=log.provenance,
        records=log.records,
        clock=log.clock,
        clock_note=log.clock_note,
        boot_seconds=log.boot_seconds,
        t_first_s=first,
        t_last_s=last,
        range_s=(start_s, end_s),
    )


def time_span(messages: dict[str, Columns], clock: str = "t_unix_s") -> tuple[float, float]:
    """First and last finite time [s] on ``clock`` over every message (NaN, NaN if none)."""
    import numpy as np

    first, last = math.inf, -math.inf
    for cols in messages.values():
        t = np.asarray(cols.get(clock, cols["t_unix_s"]), dtype=np.float64)
        t = t[np.isfinite(t)]
        if len(t):
            first, last = min(first, float(t.min())), max(last, float(t.max()))
    return (first, last) if first <= last else (math.nan, math.nan)
