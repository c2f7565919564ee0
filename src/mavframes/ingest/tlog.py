"""Vectorised decoder of ``.tlog`` telemetry logs into raw NumPy columns per message type.

A ``.tlog`` is a sequence of records: an 8-byte big-endian unix timestamp [us] followed by one
raw MAVLink 1 or MAVLink 2 frame. :func:`decode_tlog` memory-maps the file and walks it in
windows of :data:`SCAN_WINDOW_BYTES` (vectorised; the walk carries over from one window into the
next), keeping per-record data only for the records it needs, and returns, per requested message
type, equal-length columns in the order pymavlink returns the messages:

* ``file_order`` (int64): increases with the record's position in the file, across types
  (twice its byte offset), so messages of different types can be put back in file order;
* ``t_unix_s`` (float64): the record timestamp [s since the unix epoch], ``tusec * 1e-6``
  exactly as pymavlink's ``msg._timestamp``;
* ``sysid``, ``compid`` (uint8): the frame's source system and component;
* every payload field under its pymavlink name, with pymavlink's values: raw wire values in the
  wire type (``GLOBAL_POSITION_INT.vx`` stays int16 cm/s; float32 / float64 as sent); array fields
  ``(N, k)``; ``char[n]`` fields (e.g. STATUSTEXT.text) as numpy ``U<n>`` strings cut at the
  first NUL and decoded as ASCII with U+FFFD for bytes above 0x7F, which is what pymavlink 2.4.50
  gives (older pymavlink releases gave ``bytes`` with trailing NULs stripped; then the column is
  ``S<n>``, whose elements are exactly those bytes). Scaling to SI is done elsewhere.

Every requested type that the dialect has is a key of :attr:`DecodedLog.messages`; a type with no
frames has columns of zero rows.

Parity with pymavlink. The frames returned are exactly those that
``mavutil.mavlink_connection(path, dialect=...)`` followed by a ``recv_match(type=[...])`` loop
returns (for a ``.tlog``, pymavlink's memory-mapped reader ``mavmmaplog``): the same count, order,
values and timestamps, including on corrupt logs. That reader first indexes the file by walking
record lengths without checking checksums (see :mod:`mavframes.ingest.tlog_frames`), then for each
indexed frame of the requested types, plus HEARTBEAT and PARAM_VALUE which it always adds, seeks
there and parses with its sequential parser, and finally parses on sequentially after the last
one. The walk, the checksums and the decoding are vectorised here; the few places where the
sequential parser's state makes a difference (after a rejected frame followed by an implausible
timestamp, leftover bytes of a garbage prefix, the sequential stretch at the end) are replayed
message by message by :class:`mavframes.ingest.tlog_replay.ReaderModel`.

Bad input raises :class:`TlogError` with a one-line message naming the problem and the byte
offset: an empty file, a file too short to hold a record, a file with no valid MAVLink frame (random
bytes, text, a dataflash ``.bin`` log). A last record cut short by the end of the file is not an
error: it is counted in :attr:`DecodeStats.truncated_bytes`, reported in
:attr:`DecodeStats.warnings`, and every frame before it is kept. Frames with a wrong checksum,
unknown message ids and garbage between records are counted and skipped.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from mavframes.ingest import tlog_frames as tf
from mavframes.ingest.dialect import (
    DEFAULT_DIALECT,
    WANTED,
    MessageLayout,
    layouts,
    load_dialect,
)
from mavframes.ingest.sources import Damage, DamageCount, SourceError, SourceLog
from mavframes.ingest.tlog_replay import Parsed, ReaderModel, Replayed, replay

#: Message types pymavlink's ``mavmmaplog.recv_match`` always visits besides the requested ones.
ALWAYS_VISITED: tuple[str, ...] = ("HEARTBEAT", "PARAM_VALUE")

#: Bytes of record positions examined per vectorised step (sized for the CPU caches: larger
#: windows are slower, not faster).
SCAN_WINDOW_BYTES = 2 << 20

#: Below this fraction of the file in valid frames, the file is not taken for a telemetry log.
MIN_VALID_FRACTION = 0.01


class TlogError(SourceError):
    """The file is not a readable telemetry log; the message says why and at which byte offset."""


@dataclass
class DecodeStats:
    """Counts of one decode. Frame counts are over the records pymavlink's index walks.

    ``frames_kept`` are frames of a known type with a valid checksum (``per_type`` splits them by
    type, every known type, for rates); ``frames_wanted`` the rows returned; ``bad_crc`` frames
    of a known type whose checksum fails; ``bad_flags`` MAVLink 2 frames with unknown incompat
    flags; ``unknown_id`` frames of ids the dialect lacks; ``skipped_bytes`` garbage stepped over
    between records; ``truncated_bytes`` the bytes of a last record cut short by the end of the
    file. ``signed_frames``, ``mavlink1_frames``, ``mavlink2_frames`` count kept frames.
    ``replayed_messages`` is how many messages were replayed one at a time around broken data.
    ``t_first_unix_s`` / ``t_last_unix_s`` are the timestamps of the first and last kept frame
    (NaN if none).
    """

    bytes_total: int = 0
    frames_seen: int = 0
    frames_kept: int = 0
    frames_wanted: int = 0
    bad_crc: int = 0
    bad_flags: int = 0
    unknown_id: int = 0
    skipped_bytes: int = 0
    truncated_bytes: int = 0
    signed_frames: int = 0
    mavlink1_frames: int = 0
    mavlink2_frames: int = 0
    replayed_messages: int = 0
    per_type: dict[str, int] = field(default_factory=dict)
    t_first_unix_s: float = math.nan
    t_last_unix_s: float = math.nan
    warnings: list[str] = field(default_factory=list)

    def summary(self) -> str:
        """One line: sizes, counts, span and warnings."""
        span = self.t_last_unix_s - self.t_first_unix_s
        text = (
            f"{self.bytes_total} bytes, {self.frames_seen} frames: {self.frames_kept} kept "
            f"({self.mavlink1_frames} MAVLink 1, {self.mavlink2_frames} MAVLink 2, "
            f"{self.signed_frames} signed), {self.frames_wanted} wanted, {self.bad_crc} bad CRC, "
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


def _resolve_types(types: Iterable[str] | str, by_name: dict[str, MessageLayout], dialect: str):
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
    """Reads windows of the file into one reusable buffer, zero-padded past the end of file.

    Plain reads rather than the memory map, so the walk does not leave the whole file resident
    in the process (the memory map is only touched where the reader model replays).
    """

    def __init__(self, f, size: int, capacity: int) -> None:
        self.f, self.size = f, size
        self.buf = np.empty(capacity, dtype=np.uint8)

    def read(self, base: int, n: int) -> np.ndarray:
        buf = self.buf[:n]
        self.f.seek(base)
        got = self.f.readinto(memoryview(buf)) if base < self.size else 0
        buf[got:] = 0
        return buf


def _not_a_tlog(path: Path, mm: np.ndarray, size: int, detail: str) -> TlogError:
    head = mm[: min(size, 64)].tobytes()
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
        Bytes of the file walked between two ``progress`` calls; the vectorised windows are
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
    by_name = {lay.name: lay for lay in lays.values()}
    names = _resolve_types(types, by_name, dialect)
    want_ids = frozenset(by_name[n].msgid for n in names)
    visit_ids = want_ids | {by_name[n].msgid for n in ALWAYS_VISITED if n in by_name}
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
    try:
        mm = np.memmap(path, dtype=np.uint8, mode="r")
    except OSError as exc:
        raise TlogError(f"{path}: cannot read the file: {exc.strerror}") from exc
    data = np.asarray(mm)

    stats = DecodeStats(bytes_total=size)
    try:
        with open(path, "rb", buffering=0) as f:
            index = _walk(f, size, scanner, want_ids, visit_ids, chunk_bytes, progress, stats)
    except OSError as exc:
        raise TlogError(f"{path}: cannot read the file: {exc.strerror}") from exc
    if stats.frames_kept == 0 and stats.unknown_id and stats.skipped_bytes < 0.1 * size:
        raise TlogError(
            f"{path}: {stats.unknown_id} frames from offset 0, none of a message type the "
            f"{dialect!r} dialect knows (another dialect?)"
        )
    if stats.frames_kept == 0:
        detail = f"no MAVLink frame with a valid checksum in {size} bytes from offset 0"
        raise _not_a_tlog(path, data, size, detail)
    if index.kept_bytes < MIN_VALID_FRACTION * size:
        detail = (
            f"only {stats.frames_kept} valid frames ({index.kept_bytes} of {size} bytes) "
            "from offset 0"
        )
        raise _not_a_tlog(path, data, size, detail)
    if index.end_of_records < size:
        stats.truncated_bytes = size - index.end_of_records
        stats.warnings.append(
            f"last record cut short: {stats.truncated_bytes} bytes at offset "
            f"{index.end_of_records} ignored"
        )

    model = ReaderModel(data, wire, lays, mod.x25crc)
    replayed = replay(index.visited, index.tail, index.first_offsets, model, want_ids)
    stats.replayed_messages = replayed.count
    messages = _assemble(names, by_name, index, replayed, wire)
    stats.frames_wanted = sum(len(cols["t_unix_s"]) for cols in messages.values())
    if progress is not None:
        progress(size, size)
    return DecodedLog(path=path, messages=messages, stats=stats)


@dataclass
class _Index:
    """What the walk keeps of pymavlink's index: only what the replay and the columns need."""

    visited: tf.Chain  # records of the types recv_match seeks to, in file order
    tail: tf.Chain  # the records after the last visited one (read sequentially)
    first_offsets: NDArray[np.int64]  # first record of every known type (init_arrays parses it)
    pieces: dict[int, list[tuple[NDArray[np.intp], np.ndarray]]]  # msgid -> (visited idx, recs)
    kept_bytes: int  # bytes in frames with a valid checksum
    end_of_records: int  # where the last whole record ends


def _walk(f, size, scanner, want_ids, visit_ids, chunk_bytes, progress, stats) -> _Index:
    """Run the index walk window by window, counting into ``stats`` as it goes.

    Per-record data is kept only for the visited types and the stretch after the last of them,
    so memory grows with the output, not with the file. ``progress`` is called once per
    ``chunk_bytes`` walked; the vectorised work runs on windows of at most
    :data:`SCAN_WINDOW_BYTES`, whose temporaries stay in the CPU caches.
    """
    wire = scanner.wire
    over = wire.max_record + 8
    limit = size - tf.TIMESTAMP_LEN - wire.header_v1  # pymavlink: while ofs + 8 + 6 < size
    visit_arr = np.array(sorted(visit_ids), dtype=np.int32)
    visited: list[tf.Chain] = []
    tail: list[tf.Chain] = []
    first: dict[int, int] = {}
    pieces: dict = {mid: [] for mid in want_ids}
    counts = np.zeros(len(scanner.known_ids), dtype=np.int64)
    kept_bytes = n_visited = 0
    last = tf.Chain.empty()
    base, stopped_at = 0, None
    chunk = max(int(chunk_bytes), 4096)
    step = min(chunk, SCAN_WINDOW_BYTES)
    reader = _WindowReader(f, size, step + over)
    next_report = chunk
    while base < limit:
        end = min(base + step, limit)
        win = scanner.scan(reader.read(base, end - base + over), base, end, size, want_ids)
        ch = win.chain
        stats.skipped_bytes += win.skipped
        kept_bytes += _count(ch, stats, scanner, counts)
        kidx, known = scanner.known_index(ch.msgid.astype(np.int64))
        kn = np.flatnonzero(known)
        by_type = kn[np.argsort(kidx[kn].astype(np.int16), kind="stable")]  # radix sort
        heads = by_type[np.concatenate([[True], np.diff(kidx[by_type]) != 0])] if len(kn) else kn
        for k, off in zip(kidx[heads].tolist(), ch.offset[heads].tolist(), strict=True):
            first.setdefault(k, off)  # one per type and window
        vis = np.flatnonzero(np.isin(ch.msgid, visit_arr))
        visited.append(ch.take(vis))
        if len(vis):
            tail = [ch.take(slice(int(vis[-1]) + 1, None))]
        else:
            tail.append(ch)
        for mid, (sel, recs) in win.payloads.items():
            pieces[mid].append((n_visited + np.searchsorted(vis, sel), recs))
        n_visited += len(vis)
        if ch.n:
            last = ch.take(slice(-1, None))
        base = win.carry
        if progress is not None and base >= next_report:
            progress(min(base, size), size)
            next_report = (base // chunk + 1) * chunk
        if win.stopped_at is not None:
            stopped_at = win.stopped_at
            break
    stats.per_type = {
        scanner.layouts[int(scanner.known_ids[i])].name: int(counts[i])
        for i in np.flatnonzero(counts)
    }
    vis_chain, tail_chain = tf.Chain.concat(visited), tf.Chain.concat(tail)
    end_of_records = stopped_at if stopped_at is not None else min(base, size)
    if last.n and last.status[0] == tf.TRUNCATED:
        end_of_records = int(last.offset[0])
        kidx, known = scanner.known_index(last.msgid.astype(np.int64))
        sig = wire.signature_len if last.signed[0] else 0
        payload_end = int(last.offset[0] + last.mlen[0]) - 2 - sig
        cut_instance = known[0] and scanner.has_instance[kidx[0]] and payload_end > size
        if cut_instance and vis_chain.n and vis_chain.offset[-1] == last.offset[0]:
            # pymavlink's index stops in front of an instance field cut by the end of the file
            vis_chain, tail_chain = vis_chain.take(slice(0, -1)), last
    return _Index(
        visited=vis_chain,
        tail=tail_chain,
        first_offsets=np.array(sorted(first.values()), dtype=np.int64),
        pieces=pieces,
        kept_bytes=kept_bytes,
        end_of_records=end_of_records,
    )


def _count(ch: tf.Chain, stats: DecodeStats, scanner: tf.FrameScanner, counts) -> int:
    """Add one window's records to ``stats`` and ``counts``; returns the bytes of good frames."""
    st = ch.status
    good = st == tf.GOOD
    stats.frames_seen += ch.n
    stats.frames_kept += int(good.sum())
    stats.bad_crc += int((st == tf.BAD_CRC).sum())
    stats.bad_flags += int((st == tf.BAD_FLAGS).sum())
    stats.unknown_id += int((st == tf.UNKNOWN).sum())
    stats.signed_frames += int((good & ch.signed).sum())
    n_v2 = int((good & ch.v2).sum())
    stats.mavlink2_frames += n_v2
    stats.mavlink1_frames += int(good.sum()) - n_v2
    kidx, _ = scanner.known_index(ch.msgid[good].astype(np.int64))
    counts += np.bincount(kidx, minlength=len(counts))
    gi = np.flatnonzero(good)
    if len(gi):
        if math.isnan(stats.t_first_unix_s):
            stats.t_first_unix_s = float(ch.t_s(gi[0]))
        stats.t_last_unix_s = float(ch.t_s(gi[-1]))
    return int(ch.mlen[good].sum())


# --- columns -----------------------------------------------------------------------------------


def _decode_parsed(msgs: list[Parsed], lay: MessageLayout, wire: tf.Wire):
    """Records, sysid, compid and timestamps of replayed messages of one type."""
    size = lay.wire_length_v2
    raw = np.zeros((len(msgs), size), dtype=np.uint8)
    sysid = np.empty(len(msgs), dtype=np.uint8)
    compid = np.empty(len(msgs), dtype=np.uint8)
    for i, m in enumerate(msgs):
        b = m.msgbuf
        hdr = wire.header_v1 if b[0] == wire.magic_v1 else wire.header_v2
        sysid[i], compid[i] = (b[3], b[4]) if hdr == wire.header_v1 else (b[5], b[6])
        payload = b[hdr : hdr + b[1]][:size]
        raw[i, : len(payload)] = np.frombuffer(payload, dtype=np.uint8)
    recs = raw.view(lay.dtype).reshape(len(msgs)) if size else np.zeros(len(msgs), lay.dtype)
    ts = np.array([m.t_unix_s for m in msgs], dtype=np.float64)
    return recs, sysid, compid, ts


def _assemble(names, by_name, index: _Index, replayed: Replayed, wire: tf.Wire):
    vis = index.visited
    messages: dict[str, dict[str, np.ndarray]] = {}
    extra_by_id: dict[int, list[tuple[int, Parsed]]] = {}
    for key, m in replayed.extra:
        extra_by_id.setdefault(m.msgid, []).append((key, m))
    for name in names:
        lay = by_name[name]
        got = index.pieces.get(lay.msgid, [])
        if got:
            idx = np.concatenate([g[0] for g in got])
            recs = np.concatenate([g[1] for g in got])
            keep = replayed.keep[idx]
            idx, recs = idx[keep], recs[keep]
        else:
            idx, recs = np.zeros(0, dtype=np.intp), np.zeros(0, dtype=lay.dtype)
        t = vis.t_s(idx)
        sysid, compid = vis.sysid[idx], vis.compid[idx]
        keys = 2 * vis.offset[idx].astype(np.int64)
        ex = extra_by_id.get(lay.msgid)
        if ex:
            r2, s2, c2, t2 = _decode_parsed([m for _, m in ex], lay, wire)
            keys = np.concatenate([keys, np.array([k for k, _ in ex], np.int64)])
            order = np.argsort(keys, kind="stable")
            recs = np.concatenate([recs, r2])[order]
            t = np.concatenate([t, t2])[order]
            sysid = np.concatenate([sysid, s2])[order]
            compid = np.concatenate([compid, c2])[order]
            keys = keys[order]
        cols: dict[str, np.ndarray] = {
            "t_unix_s": t, "sysid": sysid, "compid": compid, "file_order": keys,
        }  # fmt: skip
        for f in lay.fields:
            col = np.ascontiguousarray(recs[f.name])
            cols[f.name] = tf.text_column(col) if f.dtype.kind == "S" and lay.chars_as_str else col
        messages[name] = cols
    return messages


# --- the source interface ---------------------------------------------------------------------


def damage_of(stats: DecodeStats) -> Damage:
    """The decode counts in the format-neutral form of :class:`~mavframes.ingest.sources.Damage`."""
    counts = [
        DamageCount(kind, "any", n)
        for kind, n in (
            ("bad_crc", stats.bad_crc),
            ("unknown_id", stats.unknown_id),
            ("bad_flags", stats.bad_flags),
        )
        if n
    ]
    return Damage(
        bytes_total=stats.bytes_total,
        records_kept=stats.frames_kept,
        records_damaged=stats.bad_crc + stats.unknown_id + stats.bad_flags,
        bytes_skipped=stats.skipped_bytes,
        truncated_bytes=stats.truncated_bytes,
        counts=counts,
        warnings=list(stats.warnings),
    )


def source_log(
    path: str | Path,
    dialect: str = DEFAULT_DIALECT,
    progress: Callable[[int, int], None] | None = None,
) -> SourceLog:
    """A ``.tlog`` as a :class:`~mavframes.ingest.sources.SourceLog`: SI columns of every wanted
    type that has frames, placed in time by the record timestamps (``t_unix_s``)."""
    from mavframes.ingest.columns import to_si
    from mavframes.ingest.dialect import layouts_by_name, wanted_types

    log = decode_tlog(path, types=wanted_types(dialect), dialect=dialect, progress=progress)
    by_name = layouts_by_name(dialect)
    si = {name: to_si(name, cols) for name, cols in log.messages.items() if len(cols["t_unix_s"])}
    s = log.stats
    return SourceLog(
        path=Path(path),
        format="tlog",
        messages=si,
        damage=damage_of(s),
        provenance={name: f"MAVLink {name} ({by_name[name].msgid})" for name in si},
        records=dict(s.per_type),
        clock="t_unix_s",
        t_first_s=s.t_first_unix_s,
        t_last_s=s.t_last_unix_s,
    )
