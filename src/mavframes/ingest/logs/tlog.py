"""Vectorised decoder of ``.tlog`` telemetry logs into raw NumPy columns per message type.

A ``.tlog`` is a sequence of records: an 8-byte big-endian unix timestamp [us] followed by one
raw MAVLink 1 or MAVLink 2 frame. :func:`decode_tlog` reads the file in windows of
:data:`SCAN_WINDOW_BYTES` and keeps, as the MAVLink specification says, every frame whose
checksum (with the message's CRC_EXTRA from pymavlink's dialect classes) is valid; after damage
it resynchronises on the next magic byte that starts a valid frame
(:mod:`mavframes.ingest.logs.tlog_frames`). **Every intact frame is returned.** What is not kept is
counted in :class:`DecodeStats`: bytes skipped, frames with a bad checksum, frames of ids the
dialect lacks, frames with unsupported incompatibility flags, a cut last record; per sender (the
``sysid`` / ``compid`` the damaged header claims) in :attr:`DecodeStats.damaged`, and the
sequence-number loss per sender (as pymavlink's ``mavloss`` counts it) in
:attr:`DecodeStats.sequence`.

Per requested message type, equal-length columns in file order:

* ``file_order`` (int64): increases with the record's position in the file, across types
  (twice its byte offset), so messages of different types can be put back in file order;
* ``t_unix_s`` (float64): the record timestamp [s since the unix epoch], ``tusec * 1e-6``
  exactly as pymavlink's ``msg._timestamp`` (as recorded, however implausible; see
  :func:`source_log` for how a log is placed in time);
* ``sysid``, ``compid`` (uint8): the frame's source system and component;
* every payload field under its pymavlink name, with pymavlink's values: raw wire values in the
  wire type (``GLOBAL_POSITION_INT.vx`` stays int16 cm/s; float32 / float64 as sent); array fields
  ``(N, k)``; ``char[n]`` fields (e.g. STATUSTEXT.text) as numpy ``U<n>`` strings cut at the
  first NUL and decoded as ASCII with U+FFFD for bytes above 0x7F, which is what pymavlink 2.4.50
  gives (older pymavlink releases gave ``bytes`` with trailing NULs stripped; then the column is
  ``S<n>``, whose elements are exactly those bytes). Scaling to SI is done elsewhere.

Every requested type that the dialect has is a key of :attr:`DecodedLog.messages`; a type with no
frames has columns of zero rows.

Bad input raises :class:`TlogError` with a one-line message naming the problem and the byte
offset: an empty file, a file too short to hold a record, a file with no valid MAVLink frame (random
bytes, text, a dataflash ``.bin`` log), a log whose record timestamps cannot place it in time.
A last record cut short by the end of the file is not an error: it is counted in
:attr:`DecodeStats.truncated_bytes`, reported in :attr:`DecodeStats.warnings`, and every frame
before it is kept.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from mavframes.ingest.dialect import (
    DEFAULT_DIALECT,
    WANTED,
    MessageLayout,
    layouts,
    layouts_by_name,
    load_dialect,
)
from mavframes.ingest.logs import tlog_frames as tf
from mavframes.ingest.logs.sources import (
    PLAUSIBLE_UNIX_S,
    Damage,
    DamageCount,
    SequenceLoss,
    SourceError,
    SourceLog,
)

#: Bytes of record positions examined per vectorised step (sized for the CPU caches: larger
#: windows are slower, not faster).
SCAN_WINDOW_BYTES = 2 << 20

#: Below this fraction of the file in valid frames, the file is not taken for a telemetry log.
MIN_VALID_FRACTION = 0.01

#: The sender pymavlink's loss count leaves out: a SiK radio's own RADIO_STATUS ('3', 'D').
RADIO_SENDER = (ord("3"), ord("D"))

_DAMAGE_KINDS = {
    tf.BAD_CRC: "bad_crc",
    tf.UNKNOWN: "unknown_id",
    tf.BAD_FLAGS: "bad_flags",
    tf.TRUNCATED: "bad_length",  # a frame claiming more bytes than the file has, not at its end
    tf.SHORT: "bad_length",  # a payload shorter than the specification allows
}


class TlogError(SourceError):
    """The file is not a readable telemetry log; the message says why and at which byte offset."""


@dataclass
class DecodeStats:
    """Counts of one decode.

    ``frames_kept`` are valid frames (``per_type`` splits them by type, every known type, for
    rates); ``frames_wanted`` the rows returned; ``bad_crc`` frames of a known type whose
    checksum fails; ``bad_flags`` MAVLink 2 frames with unsupported incompat flags;
    ``unknown_id`` frames of ids the dialect lacks; ``bad_length`` frames claiming more bytes
    than the file has (not at its end) or a payload shorter than the specification allows;
    ``frames_seen`` all of these;
    ``skipped_bytes`` bytes in no frame found; ``truncated_bytes`` the bytes of a last record cut
    short by the end of the file. ``signed_frames``, ``mavlink1_frames``, ``mavlink2_frames``
    count kept frames. ``damaged`` counts the frames not kept per (kind, message id, sysid,
    compid) as their header claims; ``sequence`` the sequence loss per sender. ``t_first_unix_s``
    / ``t_last_unix_s`` are the timestamps of the first and last kept frame (NaN if none).
    """

    bytes_total: int = 0
    frames_seen: int = 0
    frames_kept: int = 0
    frames_wanted: int = 0
    bad_crc: int = 0
    bad_flags: int = 0
    unknown_id: int = 0
    bad_length: int = 0
    skipped_bytes: int = 0
    truncated_bytes: int = 0
    signed_frames: int = 0
    mavlink1_frames: int = 0
    mavlink2_frames: int = 0
    per_type: dict[str, int] = field(default_factory=dict)
    damaged: dict[tuple[str, int, int, int], int] = field(default_factory=dict)
    sequence: list[SequenceLoss] = field(default_factory=list)
    t_first_unix_s: float = math.nan
    t_last_unix_s: float = math.nan
    warnings: list[str] = field(default_factory=list)

    def summary(self) -> str:
        """One line: sizes, counts, span and warnings."""
        span = self.t_last_unix_s - self.t_first_unix_s
        text = (
            f"{self.bytes_total} bytes, {self.frames_seen} frames: {self.frames_kept} kept "
            f"({self.mavlink1_frames} MAVLink 1, {self.mavlink2_frames} MAVLink 2, "
            f"{self.signed_frames} signed, {self.frames_kept - self.signed_frames} unsigned), "
            f"{self.frames_wanted} wanted, {self.bad_crc} bad CRC, "
            f"{self.unknown_id} unknown id, {self.skipped_bytes} bytes skipped"
        )
        if self.bad_flags:
            text += f", {self.bad_flags} bad incompat flags"
        if not math.isnan(span):
            text += f", {span:.1f} s"
        if self.warnings:
            text += "; " + "; ".join(self.warnings)
        return text


@dataclass
class DecodedLog:
    """Decoded columns per message name (see the module docstring) and the decode counts."""

    path: Path
    messages: dict[str, dict[str, np.ndarray]]
    stats: DecodeStats


def _resolve_types(types: Iterable[str] | str, by_name: Mapping[str, MessageLayout], dialect: str):
    if isinstance(types, str):
        types = [types]
    names: list[str] = []
    for t in types:
        if t in by_name:
            if t not in names:
                names.append(t)
        elif t not in WANTED:
            raise ValueError(f"dialect {dialect!r} has no message type {t!r}")
    return names


class _WindowReader:
    """Reads windows of the file into one reusable buffer, zero-padded past the end of file."""

    def __init__(self, f, size: int, capacity: int) -> None:
        self.f, self.size = f, size
        self.buf = np.empty(capacity, dtype=np.uint8)

    def read(self, base: int, n: int) -> np.ndarray:
        buf = self.buf[:n]
        self.f.seek(base)
        got = self.f.readinto(memoryview(buf)) if base < self.size else 0
        buf[got:] = 0
        return buf


def _not_a_tlog(path: Path, head: bytes, detail: str) -> TlogError:
    hint = ""
    if head[:2] == b"\xa3\x95":
        hint = " (it starts like an ArduPilot dataflash .bin log)"
    elif head and all(32 <= b < 127 or b in (9, 10, 13) for b in head):
        hint = " (it starts like a text file)"
    return TlogError(f"{path}: not a MAVLink telemetry log: {detail}{hint}")


def decode_tlog(
    path: str | Path,
    types: Iterable[str] = WANTED,
    dialect: str = DEFAULT_DIALECT,
    chunk_bytes: int = 16 << 20,
    progress: Callable[[int, int], None] | None = None,
) -> DecodedLog:
    """Decode the frames of ``types`` in a ``.tlog`` into raw columns.

    Parameters
    ----------
    path
        The log file.
    types
        Message names; names of :data:`~mavframes.ingest.dialect.WANTED` the dialect lacks are
        dropped, any other unknown name raises ``ValueError``.
    dialect
        pymavlink MAVLink 2 dialect name.
    chunk_bytes
        Bytes of the file read between two ``progress`` calls; the vectorised windows are
        at most this long (and at most :data:`SCAN_WINDOW_BYTES`).
    progress
        Called as ``progress(bytes_done, bytes_total)`` after every chunk and once at the end
        with ``bytes_done == bytes_total``.

    Returns
    -------
    DecodedLog
        ``messages[name]`` maps column names to equal-length arrays (module docstring).

    Raises
    ------
    TlogError
        The file cannot be read, is empty, or holds no valid MAVLink frames.
    """
    path = Path(path)
    mod = load_dialect(dialect)
    lays = layouts(dialect)
    by_name = layouts_by_name(dialect)
    names = _resolve_types(types, by_name, dialect)
    want_ids = frozenset(by_name[n].msgid for n in names)
    wire = tf.Wire.from_module(mod)
    scanner = tf.FrameScanner(wire, lays, mod.x25crc)

    try:
        size = path.stat().st_size
    except OSError as exc:
        raise TlogError(f"{path}: cannot read the file: {exc.strerror}") from exc
    if size == 0:
        raise TlogError(f"{path}: empty file (0 bytes at offset 0), not a telemetry log")
    min_record = tf.TIMESTAMP_LEN + wire.header_v1 + 2
    if size < min_record:
        raise TlogError(
            f"{path}: {size} bytes, too short for one record ({min_record} bytes) at offset 0"
        )
    stats = DecodeStats(bytes_total=size)
    try:
        with open(path, "rb", buffering=0) as f:
            head = f.read(64)
            walk = _walk(f, size, scanner, want_ids, chunk_bytes, progress, stats)
    except OSError as exc:
        raise TlogError(f"{path}: cannot read the file: {exc.strerror}") from exc
    if stats.frames_kept == 0 and stats.unknown_id and stats.skipped_bytes < 0.1 * size:
        raise TlogError(
            f"{path}: {stats.unknown_id} frames from offset 0, none of a message type the "
            f"{dialect!r} dialect knows (another dialect?)"
        )
    if stats.frames_kept == 0:
        detail = f"no MAVLink frame with a valid checksum in {size} bytes from offset 0"
        raise _not_a_tlog(path, head, detail)
    if walk.kept_bytes < MIN_VALID_FRACTION * size:
        detail = (
            f"only {stats.frames_kept} valid frames ({walk.kept_bytes} of {size} bytes) "
            "from offset 0"
        )
        raise _not_a_tlog(path, head, detail)
    messages = _assemble(names, by_name, walk)
    stats.frames_wanted = sum(len(cols["t_unix_s"]) for cols in messages.values())
    if progress is not None:
        progress(size, size)
    return DecodedLog(path=path, messages=messages, stats=stats)


@dataclass
class _Walk:
    """What the columns need of the kept records."""

    pieces: dict[int, list[tuple[tf.Chain, np.ndarray]]]  # msgid -> (kept records, payloads)
    kept_bytes: int


def _walk(f, size, scanner, want_ids, chunk_bytes, progress, stats) -> _Walk:
    """Read the file window by window, counting into ``stats`` as it goes.

    Per-record data is kept only for the requested types (and the three bytes per frame the
    sequence count needs), so memory grows with the output, not with the file.
    """
    wire = scanner.wire
    over = wire.max_record + 8
    limit = size - tf.TIMESTAMP_LEN - 1  # a record needs its magic byte inside the file
    pieces: dict[int, list[tuple[tf.Chain, np.ndarray]]] = {mid: [] for mid in want_ids}
    counts = np.zeros(len(scanner.known_ids), dtype=np.int64)
    damaged: list[tf.Chain] = []
    seq_parts: list[tuple[np.ndarray, ...]] = []
    kept_bytes = 0
    last_end = 0  # end of the last kept record
    base = 0
    chunk = max(int(chunk_bytes), 4096)
    step = min(chunk, SCAN_WINDOW_BYTES)
    reader = _WindowReader(f, size, step + over)
    next_report = chunk
    while base < limit:
        end = min(base + step, limit)
        win = scanner.scan(reader.read(base, end - base + over), base, end, size, want_ids)
        kept = win.kept
        kept_bytes += _span_bytes(kept)
        _count(kept, stats, scanner, counts)
        if win.damaged.n:
            damaged.append(win.damaged)
        clean = win.damaged.take(np.flatnonzero(win.clean_unknown)) if win.damaged.n else None
        seq_parts.append(_seq_part(kept, clean))
        for mid, (sel, recs) in win.payloads.items():
            pieces[mid].append((kept.take(sel), recs))
        if kept.n:
            last_end = int(kept.offset[-1] + kept.mlen[-1])
        base = win.carry
        if progress is not None and base >= next_report:
            progress(min(base, size), size)
            next_report = (base // chunk + 1) * chunk
    stats.per_type = {
        scanner.layouts.name_of(int(scanner.known_ids[i])): int(counts[i])
        for i in np.flatnonzero(counts)
    }
    _count_damage(tf.Chain.concat(damaged), size, last_end, kept_bytes, stats)
    stats.sequence = sequence_loss(*(np.concatenate(a) for a in zip(*seq_parts, strict=True)))
    return _Walk(pieces=pieces, kept_bytes=kept_bytes)


def _span_bytes(kept: tf.Chain) -> int:
    """Bytes of the file in kept records (a record whose cut signature the next one overlaps
    counts up to where the next one starts)."""
    if not kept.n:
        return 0
    span = np.minimum(kept.mlen[:-1], np.diff(kept.offset))
    return int(span.sum(dtype=np.int64)) + int(kept.mlen[-1])


def _seq_part(kept: tf.Chain, clean: tf.Chain | None) -> tuple[np.ndarray, ...]:
    """(offset, sysid, compid, seq) of the frames the sequence count follows: kept ones and
    well-formed frames of unknown ids (pymavlink counts those too)."""
    parts = [kept] if clean is None or not clean.n else [kept, clean]
    ch = tf.Chain.concat(parts) if len(parts) > 1 else kept
    return ch.offset, ch.sysid, ch.compid, ch.seq


def sequence_loss(
    offset: np.ndarray, sysid: np.ndarray, compid: np.ndarray, seq: np.ndarray
) -> list[SequenceLoss]:
    """Loss per sender from MAVLink's 8-bit sequence numbers, as ``mavutil.post_message`` counts.

    Frames are taken in file order; for each sender, a frame whose ``seq`` is not the previous
    one's plus one (mod 256) adds ``(seq - previous - 1) mod 256`` lost frames. A SiK radio's
    own sender (``RADIO_SENDER``) is left out, as pymavlink leaves it out.
    """
    if len(offset) > 1 and np.any(np.diff(offset) < 0):
        order = np.argsort(offset, kind="stable")
        sysid, compid, seq = sysid[order], compid[order], seq[order]
    key = (sysid.astype(np.uint16) << 8) | compid.astype(np.uint16)
    keep = key != ((RADIO_SENDER[0] << 8) | RADIO_SENDER[1])
    key, s = key[keep], seq[keep].astype(np.int16)
    by = np.argsort(key, kind="stable")  # radix sort of 16-bit keys
    key, s = key[by], s[by]
    out = []
    if not len(key):
        return out
    cuts = np.flatnonzero(np.diff(key)) + 1
    gaps = (np.diff(s) - 1) % 256  # across senders too; those are dropped below
    bounds = np.r_[0, cuts, len(s)]
    for i, k in enumerate(key[bounds[:-1]].tolist()):
        a, b = bounds[i], bounds[i + 1]
        lost = int(gaps[a : b - 1].sum(dtype=np.int64))
        part = s[a:b]
        out.append(SequenceLoss(k >> 8, k & 0xFF, len(part), lost))
    return sorted(out, key=lambda x: (-x.received, x.sysid, x.compid))


def _count(ch: tf.Chain, stats: DecodeStats, scanner: tf.FrameScanner, counts) -> None:
    """Add one window's kept records to ``stats`` and ``counts``."""
    if not ch.n:
        return
    stats.frames_seen += ch.n
    stats.frames_kept += ch.n
    stats.signed_frames += int(ch.signed.sum())
    n_v2 = int(ch.v2.sum())
    stats.mavlink2_frames += n_v2
    stats.mavlink1_frames += ch.n - n_v2
    kidx, _ = scanner.known_index(ch.msgid.astype(np.int64))
    counts += np.bincount(kidx, minlength=len(counts))
    if math.isnan(stats.t_first_unix_s):
        stats.t_first_unix_s = float(ch.t_s(0))
    stats.t_last_unix_s = float(ch.t_s(ch.n - 1))


def _count_damage(dmg: tf.Chain, size: int, last_end: int, kept_bytes: int, stats) -> None:
    """Damaged frames per kind and sender, the cut last record, and the bytes in no frame."""
    if dmg.n:  # a damaged record ends where the next one starts at the latest
        nxt = np.append(dmg.offset[1:], size)
        dmg.mlen[:] = np.minimum(dmg.mlen, nxt - dmg.offset)
    trunc = dmg.status == tf.TRUNCATED
    tail = size - last_end
    cut_at = None
    if trunc.any() and int(dmg.offset[trunc][-1]) >= last_end:
        cut_at = int(dmg.offset[trunc][-1])
    elif 0 < tail < tf.TIMESTAMP_LEN + tf.MIN_FRAME_LEN:
        cut_at = last_end  # too short for a record: cut in its timestamp or header
    if cut_at is not None:
        stats.truncated_bytes = size - cut_at
        stats.warnings.append(
            f"last record cut short: {stats.truncated_bytes} bytes at offset {cut_at} ignored"
        )
    real = dmg.offset < (cut_at if cut_at is not None else size)
    d = dmg.take(np.flatnonzero(real))
    stats.skipped_bytes = size - kept_bytes - stats.truncated_bytes - int(d.mlen.sum())
    stats.bad_crc = int((d.status == tf.BAD_CRC).sum())
    stats.unknown_id = int((d.status == tf.UNKNOWN).sum())
    stats.bad_flags = int((d.status == tf.BAD_FLAGS).sum())
    stats.bad_length = int(((d.status == tf.TRUNCATED) | (d.status == tf.SHORT)).sum())
    stats.frames_seen += d.n
    if not d.n:
        return
    key = (
        (d.status.astype(np.int64) << 48)
        | (d.msgid.astype(np.int64) << 16)
        | (d.sysid.astype(np.int64) << 8)
        | d.compid.astype(np.int64)
    )
    keys, n = np.unique(key, return_counts=True)
    for k, c in zip(keys.tolist(), n.tolist(), strict=True):
        kind = _DAMAGE_KINDS[k >> 48]
        stats.damaged[(kind, (k >> 16) & 0xFFFFFF, (k >> 8) & 0xFF, k & 0xFF)] = c


# --- columns -----------------------------------------------------------------------------------


def _assemble(names, by_name, walk: _Walk):
    messages: dict[str, dict[str, np.ndarray]] = {}
    for name in names:
        lay = by_name[name]
        got = walk.pieces.get(lay.msgid, [])
        recs_ch = tf.Chain.concat([g[0] for g in got])
        recs = np.concatenate([g[1] for g in got]) if got else np.zeros(0, dtype=lay.dtype)
        cols: dict[str, np.ndarray] = {
            "t_unix_s": recs_ch.t_s(slice(None)),
            "sysid": recs_ch.sysid,
            "compid": recs_ch.compid,
            "file_order": 2 * recs_ch.offset.astype(np.int64),
        }
        for f in lay.fields:
            col = np.ascontiguousarray(recs[f.name])
            cols[f.name] = tf.text_column(col) if f.dtype.kind == "S" and lay.chars_as_str else col
        messages[name] = cols
    return messages


# --- the source interface ---------------------------------------------------------------------


def damage_of(stats: DecodeStats, dialect: str = DEFAULT_DIALECT) -> Damage:
    """The decode counts in the format-neutral form of
    :class:`~mavframes.ingest.logs.sources.Damage`."""
    lays = layouts(dialect)
    counts = [
        DamageCount(
            kind,
            lays.name_of(msgid) if msgid in lays else f"id {msgid}",
            n,
            sysid=sysid,
            compid=compid,
        )
        for (kind, msgid, sysid, compid), n in sorted(
            stats.damaged.items(), key=lambda kv: (-kv[1], kv[0])
        )
    ]
    return Damage(
        bytes_total=stats.bytes_total,
        records_kept=stats.frames_kept,
        records_damaged=sum(c.count for c in counts),
        bytes_skipped=stats.skipped_bytes,
        truncated_bytes=stats.truncated_bytes,
        counts=counts,
        sequence=list(stats.sequence),
        warnings=list(stats.warnings),
        signed_records=stats.signed_frames,
    )


def _place_in_time(path: Path, si: dict[str, dict[str, np.ndarray]]) -> tuple[str, bool]:
    """Make every row's ``t_unix_s`` usable, in place; returns a note ("" when untouched) and
    whether ``t_unix_s`` then holds seconds since boot (no wall clock to offset it by).

    Record timestamps outside :data:`PLAUSIBLE_UNIX_S` are damaged or unset. A few of them
    (under half the rows) are placed between their plausible neighbours in file order. When
    most are out of range the log is placed by the boot clock instead: every row takes the boot
    time of its neighbours in file order (messages with ``time_boot_ms`` / ``time_usec``), offset
    to unix time by SYSTEM_TIME when it has a plausible ``time_unix_usec``. A log with neither
    raises :class:`TlogError` (it cannot be placed in time).
    """
    names = [n for n, c in si.items() if len(c["t_unix_s"])]
    if not names:
        return ""
    order = np.concatenate([si[n]["file_order"] for n in names])
    t = np.concatenate([si[n]["t_unix_s"] for n in names])
    lo, hi = PLAUSIBLE_UNIX_S
    ok = (t >= lo) & (t <= hi)
    if ok.all():
        return "", False
    n_bad = int((~ok).sum())
    example = f"{t[~ok][0]:.6g} s"
    if ok.sum() >= 0.5 * len(t):
        xs = np.argsort(order[ok], kind="stable")
        fo, tt = order[ok][xs], t[ok][xs]
        for n in names:
            c = si[n]
            bad = ~((c["t_unix_s"] >= lo) & (c["t_unix_s"] <= hi))
            if bad.any():
                c["t_unix_s"] = c["t_unix_s"].copy()
                c["t_unix_s"][bad] = np.interp(c["file_order"][bad], fo, tt)
        return (
            f"{n_bad} record timestamps out of range (e.g. {example}) placed between neighbours",
            False,
        )
    boot = np.concatenate([si[n]["t_boot_s"] for n in names])
    has = np.isfinite(boot)
    if not has.any():
        raise TlogError(
            f"{path}: {n_bad} of {len(t)} record timestamps are out of range (e.g. {example}, "
            "offset 0) and no message carries a boot clock: the log cannot be placed in time"
        )
    xs = np.argsort(order[has], kind="stable")
    fo, tb = order[has][xs], boot[has][xs]
    offset_s, how, wall = 0.0, "seconds since boot (no SYSTEM_TIME with a unix time)", False
    st = si.get("SYSTEM_TIME")
    if st is not None and "time_unix_s" in st:
        diff = st["time_unix_s"] - st["t_boot_s"]
        good = np.isfinite(diff) & (st["time_unix_s"] >= lo) & (st["time_unix_s"] <= hi)
        if good.any():
            offset_s, how, wall = float(np.median(diff[good])), "unix time from SYSTEM_TIME", True
    for n in names:
        c = si[n]
        c["t_unix_s"] = np.interp(c["file_order"], fo, tb) + offset_s
    note = f"record timestamps out of range (e.g. {example}): placed by the boot clock, {how}"
    return note, not wall


def source_log(
    path: str | Path,
    dialect: str = DEFAULT_DIALECT,
    progress: Callable[[int, int], None] | None = None,
) -> SourceLog:
    """A ``.tlog`` as a :class:`~mavframes.ingest.logs.sources.SourceLog`.

    SI columns of every wanted type that has frames, placed in time by the record timestamps
    (``t_unix_s``; out-of-range ones are handled by :func:`_place_in_time`, whose note becomes
    :attr:`SourceLog.clock_note`), the damage per sender and the sequence loss per sender.
    """
    from mavframes.ingest.dialect import wanted_types
    from mavframes.ingest.inputs import to_si
    from mavframes.ingest.logs.sources import time_span

    path = Path(path)
    log = decode_tlog(path, types=wanted_types(dialect), dialect=dialect, progress=progress)
    by_name = layouts_by_name(dialect)
    si = {name: to_si(name, cols) for name, cols in log.messages.items() if len(cols["t_unix_s"])}
    s = log.stats
    note, boot_seconds = _place_in_time(path, si)
    first, last = (s.t_first_unix_s, s.t_last_unix_s) if not note else time_span(si)
    damage = damage_of(s, dialect)
    if note:
        damage.warnings.append(note)
    return SourceLog(
        path=path,
        format="tlog",
        messages=si,
        damage=damage,
        provenance={name: f"MAVLink {name} ({by_name[name].msgid})" for name in si},
        records=dict(s.per_type),
        clock="t_unix_s",
        clock_note=note,
        boot_seconds=boot_seconds,
        t_first_s=first,
        t_last_s=last,
    )


def iter_records(
    path: str | Path, dialect: str = DEFAULT_DIALECT, window_bytes: int = 1 << 20
) -> Iterator[tuple[float, bytes]]:
    """Every kept record of a ``.tlog``, in file order: ``(t_unix_s, frame bytes)``.

    The same records :func:`decode_tlog` keeps (to the specification, window by window), for
    the paced playback, which hands each frame to pymavlink's parser one message at a time.
    """
    path = Path(path)
    mod = load_dialect(dialect)
    wire = tf.Wire.from_module(mod)
    scanner = tf.FrameScanner(wire, layouts(dialect), mod.x25crc)
    size = path.stat().st_size
    over = wire.max_record + 8
    limit = size - tf.TIMESTAMP_LEN - 1
    with open(path, "rb", buffering=0) as f:
        reader = _WindowReader(f, size, window_bytes + over)
        base = 0
        while base < limit:
            end = min(base + window_bytes, limit)
            buf = reader.read(base, end - base + over)
            win = scanner.scan(buf, base, end, size)
            kept = win.kept
            rel = (kept.offset - base).tolist()
            for t, r, n in zip(
                kept.t_s(slice(None)).tolist(), rel, kept.mlen.tolist(), strict=True
            ):
                yield t, buf[r + tf.TIMESTAMP_LEN : r + n].tobytes()
            base = win.carry
