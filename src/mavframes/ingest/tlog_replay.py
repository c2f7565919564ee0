"""pymavlink's sequential tlog reader, reproduced byte for byte, for the places the data is broken.

The vectorised decoder (:mod:`mavframes.ingest.tlog_frames`) is exact wherever pymavlink's reader
starts a message on an empty parser buffer at a record boundary and takes the record's own
timestamp. Where that is not so (after a message pymavlink rejected, when the next timestamp is
implausible; after a garbage prefix that leaves bytes in its buffer; in the stretch it reads
sequentially after the last wanted message), :class:`ReaderModel` replays what pymavlink does,
one message at a time, from the same state:

* ``mavlogfile.pre_message``: read 8 bytes as the timestamp. If the previous message was
  ``BAD_DATA`` and the timestamp is more than three days from the last good message's, call
  ``scan_timestamp``: slide forward one byte at a time until 8 bytes read as a timestamp within
  three days (or the file ends), and start parsing after them.
* ``MAVLink.parse_char`` / ``__parse_char_legacy`` with ``robust_parsing``:

  - after a frame the parser first asks for ``header length + 2`` bytes of the next one: 12
    after a MAVLink 2 frame, so a MAVLink 1 frame shorter than 12 bytes (payload under 4 bytes,
    e.g. an old MISSION_ACK) that follows is over-read into the next record's timestamp, and the
    extra bytes stay in the buffer;
  - bytes before a magic byte become one ``BAD_DATA`` ("bad prefix"), and the bytes from the
    magic byte on *stay in the buffer* for the next call, which first reads the next 8 file
    bytes as its timestamp;
  - a frame whose checksum fails, or with unknown incompat flags, is dropped whole (its length
    byte decides how much); an unknown message id gives ``UNKNOWN_<id>``, a good message.

The buffer is not emptied when ``recv_match`` seeks, so leftover bytes are parsed together with
the record at the next visited offset. Only per-message Python here, and only where the state
differs from a clean one: a handful of messages per broken region.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from mavframes.ingest import tlog_frames as tf
from mavframes.ingest.dialect import MessageLayout
from mavframes.ingest.tlog_frames import TIMESTAMP_LEN, Wire

#: pymavlink's limit for a plausible timestamp after a bad message [s] (``3*24*60*60``).
TIMESTAMP_JUMP_S = 3 * 24 * 60 * 60

# kinds of a parsed message
GOOD = "good"
UNKNOWN = "unknown"
BAD = "bad"


@dataclass(frozen=True)
class Parsed:
    """One message as pymavlink's reader returns it."""

    kind: str  # GOOD, UNKNOWN or BAD (pymavlink's BAD_DATA)
    msgid: int  # -1 for BAD
    msgbuf: bytes  # the frame bytes (for BAD, the rejected bytes)
    t_unix_s: float  # the timestamp pymavlink gives it (``msg._timestamp``)
    clean_start: bool  # the parser buffer was empty when the message began
    scanned: bool  # the timestamp came from ``scan_timestamp``


class ReaderModel:
    """The state of pymavlink's tlog reader over a byte array (see the module docstring).

    State: file position ``pos``; parser buffer; ``last_bad`` (the previous message was
    ``BAD_DATA``); ``last_ts`` (timestamp of the last message that was not, or None).
    """

    def __init__(
        self, data: NDArray[np.uint8], wire: Wire, layouts: dict[int, MessageLayout], x25crc: type
    ) -> None:
        self.data = data
        self.size = len(data)
        self.w = wire
        self.crc_extra = {mid: lay.crc_extra for mid, lay in layouts.items()}
        self.x25crc = x25crc
        self.pos = 0
        self.buf = bytearray()
        self.buf_index = 0
        self.expected_length = wire.header_v1 + 2
        self.last_bad = False
        self.last_ts: float | None = None
        self.ts = float("nan")
        self._scan_cache: dict[float, tuple[int, int]] = {}

    # -- file --------------------------------------------------------------------------------
    def seek(self, pos: int) -> None:
        self.pos = pos

    def _read(self, n: int) -> bytes:
        chunk = self.data[self.pos : self.pos + n].tobytes()
        self.pos += len(chunk)
        return chunk

    @property
    def buffered(self) -> int:
        """Bytes waiting in the parser buffer."""
        return len(self.buf) - self.buf_index

    # -- mavlogfile ---------------------------------------------------------------------------
    def _scan_timestamp(self) -> float:
        """``scan_timestamp``, vectorised: the first 8-byte window from ``pos - 8`` on whose
        timestamp is within three days of ``last_ts`` (parsing goes on after it); at the end of
        the file, the last window's timestamp with nothing left to parse."""
        assert self.last_ts is not None
        start, last_start = self.pos - TIMESTAMP_LEN, self.size - TIMESTAMP_LEN
        hit = self._scan_cache.get(self.last_ts)
        if hit is None or not hit[0] <= start <= hit[1]:
            hit = (start, self._first_near(start, last_start, self.last_ts))
            self._scan_cache[self.last_ts] = hit  # [start, found) holds no near timestamp
        found = hit[1]
        if found > last_start:  # none before the end: pymavlink reads the file to its end
            self.pos = self.size
            return float(self._timestamps(last_start, last_start + 1)[0])
        self.pos = found + TIMESTAMP_LEN
        return float(self._timestamps(found, found + 1)[0])

    def _first_near(self, q: int, last_start: int, t_ref: float) -> int:
        """First window start ``>= q`` within three days of ``t_ref`` (``last_start + 1``: none)."""
        block = 4096
        while q <= last_start:
            hi = min(last_start + 1, q + block)
            ok = np.flatnonzero(np.abs(self._timestamps(q, hi) - t_ref) <= TIMESTAMP_JUMP_S)
            if len(ok):
                return q + int(ok[0])
            q, block = hi, block * 4
        return last_start + 1

    def _timestamps(self, lo: int, hi: int) -> NDArray[np.float64]:
        """Timestamps [s] of the 8-byte windows starting at ``lo .. hi - 1``."""
        n = hi - lo
        raw = self.data[lo : hi + TIMESTAMP_LEN - 1].tobytes()
        us = np.empty(n, dtype=np.float64)
        for r in range(min(TIMESTAMP_LEN, n)):  # windows lo + r + 8k: contiguous 8-byte items
            us[r::TIMESTAMP_LEN] = np.frombuffer(raw, ">u8", (n - r + 7) // 8, offset=r)
        return us * 1.0e-6

    def recv_msg(self) -> Parsed | None:
        """One ``mavfile.recv_msg`` call: the next message, or None at the end of the file."""
        clean = self.buffered == 0
        scanned = False
        tbuf = self._read(TIMESTAMP_LEN)
        if len(tbuf) == TIMESTAMP_LEN:
            t = int.from_bytes(tbuf, "big") * 1.0e-6
            if (
                self.last_ts is not None
                and self.last_bad
                and abs(t - self.last_ts) > TIMESTAMP_JUMP_S
            ):
                t = self._scan_timestamp()
                scanned = True
            self.ts = t
        while True:
            s = self._read(self._bytes_needed())
            got = self._parse_char(s)
            if got is not None:
                kind, msgid, msgbuf = got
                self.last_bad = kind == BAD
                if kind != BAD:
                    self.last_ts = self.ts
                return Parsed(kind, msgid, msgbuf, self.ts, clean, scanned)
            if not s:
                return None

    # -- MAVLink parser -----------------------------------------------------------------------
    def _bytes_needed(self) -> int:
        ret = self.expected_length - self.buffered
        return 1 if ret <= 0 else ret

    def _parse_char(self, s: bytes) -> tuple[str, int, bytes] | None:
        self.buf.extend(s)
        m = self._parse_legacy()
        if self.buf_index != 0 and self.buffered == 0:
            self.buf = bytearray()
            self.buf_index = 0
        return m

    def _parse_legacy(self) -> tuple[str, int, bytes] | None:
        w, buf = self.w, self.buf
        magics = (w.magic_v1, w.magic_v2)
        header_len = w.header_v1
        if self.buffered >= 1 and buf[self.buf_index] == w.magic_v2:
            header_len = w.header_v2
        if self.buffered >= 1 and buf[self.buf_index] not in magics:
            start = self.buf_index
            self.buf_index += 1
            while self.buffered >= 1 and buf[self.buf_index] not in magics:
                self.buf_index += 1
            self.expected_length = header_len + 2
            return BAD, -1, bytes(buf[start : self.buf_index])
        magic = flags = 0
        if self.buffered >= 3:
            magic, length, flags = buf[self.buf_index : self.buf_index + 3]
            if magic == w.magic_v2 and flags & w.iflag_signed:
                length += w.signature_len
            self.expected_length = length + header_len + 2
        if self.expected_length >= header_len + 2 and self.buffered >= self.expected_length:
            mbuf = bytes(buf[self.buf_index : self.buf_index + self.expected_length])
            self.buf_index += self.expected_length
            self.expected_length = header_len + 2  # stays 12 after a MAVLink 2 frame
            if magic == w.magic_v2 and (flags & ~w.iflag_signed) != 0:
                return BAD, -1, mbuf
            return self._decode(mbuf)
        return None

    def _decode(self, mbuf: bytes) -> tuple[str, int, bytes]:
        w = self.w
        if mbuf[0] != w.magic_v1:
            hdr = w.header_v2
            msgid = mbuf[7] | (mbuf[8] << 8) | (mbuf[9] << 16)
            flags = mbuf[2]
        else:
            hdr = w.header_v1
            msgid = mbuf[5]
            flags = 0
        sig = w.signature_len if flags & w.iflag_signed else 0
        if mbuf[1] != len(mbuf) - (hdr + 2 + sig):
            return BAD, -1, mbuf
        if msgid not in self.crc_extra:
            return UNKNOWN, msgid, mbuf
        end = len(mbuf) - 2 - sig
        crc = mbuf[end] | (mbuf[end + 1] << 8)
        c = self.x25crc(mbuf[1:end] + bytes([self.crc_extra[msgid]]))
        if crc != c.crc:
            return BAD, -1, mbuf
        return GOOD, msgid, mbuf


# --- where the replay is needed ----------------------------------------------------------------


@dataclass
class Replayed:
    """What pymavlink's ``recv_match`` loop returns, split by how it was found.

    ``keep[i]``: visited record ``i`` is returned as the vectorised path decoded it.
    ``extra``: ``(order key, message)`` replayed by the model and returned; the key orders them
    among the visited records (``2 * offset`` for a visited record, above ``2 * file size`` for
    the sequential stretch at the end).
    """

    keep: NDArray[np.bool_]
    extra: list[tuple[int, Parsed]]
    count: int  # messages replayed one at a time


def _last_nonbad_ts(nonbad: NDArray[np.bool_], ts: NDArray[np.float64], init: float | None):
    """For each i, the timestamp of the last ``nonbad`` element before i (else ``init`` or NaN)."""
    if not len(nonbad):
        return ts.copy()
    idx = np.maximum.accumulate(np.where(nonbad, np.arange(len(nonbad)), -1))
    prev = np.concatenate([[-1], idx[:-1]])
    first = np.nan if init is None else init
    return np.where(prev >= 0, ts[np.maximum(prev, 0)], first)


@dataclass
class _SeqState:
    """The reader state in front of each record of a sequence, if every record read cleanly."""

    nonbad: NDArray[np.bool_]
    ts: NDArray[np.float64]
    last_ts: NDArray[np.float64]  # ``_last_timestamp`` before each record (NaN: none)
    expected: NDArray[np.int64]  # parser's ``expected_length`` before each record
    irregular: NDArray[np.bool_]  # the clean reading does not hold at this record


def _seq_state(
    chain: tf.Chain,
    seq: NDArray[np.intp] | slice,
    wire: Wire,
    last_bad: bool,
    last_ts: float | None,
    expected: int,
    contiguous: bool,
) -> _SeqState:
    st = chain.status[seq]
    ts = chain.t_s(seq)
    nonbad = (st == tf.GOOD) | (st == tf.UNKNOWN)
    prev_bad = np.concatenate([[last_bad], ~nonbad[:-1]]) if len(st) else nonbad
    lts = _last_nonbad_ts(nonbad, ts, last_ts)
    v2 = chain.v2[seq]
    after = np.where(v2, wire.header_v2 + 2, wire.header_v1 + 2)
    exp = np.concatenate([[expected], after[:-1]]) if len(st) else after
    frame_len = chain.mlen[seq] - TIMESTAMP_LEN
    with np.errstate(invalid="ignore"):
        jump = prev_bad & np.isfinite(lts) & (np.abs(ts - lts) > TIMESTAMP_JUMP_S)
    irr = jump | (st == tf.TRUNCATED) | (exp > frame_len)
    if contiguous and len(st) > 1:
        off, ml = chain.offset[seq], chain.mlen[seq]
        irr[1:] |= off[1:] != off[:-1] + ml[:-1]
    return _SeqState(nonbad, ts, lts, exp, irr)


def _set_state(model: ReaderModel, pos: int, last_bad: bool, last_ts: float, expected: int):
    model.pos = pos
    model.buf, model.buf_index = bytearray(), 0
    model.last_bad = bool(last_bad)
    model.last_ts = None if np.isnan(last_ts) else float(last_ts)
    model.expected_length = int(expected)


def replay(
    visited: tf.Chain,
    tail: tf.Chain,
    first_offsets: NDArray[np.int64],
    model: ReaderModel,
    want_ids: frozenset[int],
) -> Replayed:
    """Follow pymavlink's ``mavmmaplog``; replay with ``model`` only where it is needed.

    1. ``init_arrays`` parses the first indexed record of every known type once
       (``first_offsets``); the parser state it leaves (the last message, leftover bytes)
       carries over into the loop.
    2. ``recv_match`` seeks to every ``visited`` record in file order and parses one message
       there: vectorised wherever :func:`_seq_state` says the clean reading holds, replayed from
       the first record where it does not until a record reads cleanly again.
    3. After the last one it reads on sequentially to the end of the file (``tail``).
    """
    wire = model.w
    count = 0
    for off in first_offsets.tolist():
        model.seek(off)
        model.recv_msg()
        count += 1

    ns = visited.n
    seq = _seq_state(
        visited, slice(None), wire, model.last_bad, model.last_ts, model.expected_length, False
    )
    if ns and model.buffered:
        seq.irregular[0] = True
    suspects = np.flatnonzero(seq.irregular)
    want_arr = np.array(sorted(want_ids), dtype=np.int64)
    keep = (visited.status == tf.GOOD) & np.isin(visited.msgid, want_arr)
    extra: list[tuple[int, Parsed]] = []

    i, last_replayed = 0, False
    while True:
        p = int(np.searchsorted(suspects, i))
        if p >= len(suspects):
            break
        k = int(suspects[p])
        if k > 0:
            _set_state(model, 0, not seq.nonbad[k - 1], seq.last_ts[k], seq.expected[k])
        j, resumed = k, False
        while j < ns:
            off = int(visited.offset[j])
            keep[j] = False
            model.seek(off)
            m = model.recv_msg()
            count += 1
            if m is None:  # the file ended (a cut record, or a timestamp scan ran off the end)
                keep[j:] = False
                return Replayed(keep, extra, count)
            if m.kind == GOOD and m.msgid in want_ids:
                extra.append((2 * off, m))
            if m.clean_start and not m.scanned and m.kind == GOOD and model.buffered == 0:
                resumed = True
                break
            j += 1
        if not resumed:
            last_replayed = True
            break
        i = j + 1

    if ns and not last_replayed:
        after = wire.header_v2 + 2 if visited.v2[-1] else wire.header_v1 + 2
        lts = seq.ts[-1] if seq.nonbad[-1] else seq.last_ts[-1]
        pos = int(visited.offset[-1] + visited.mlen[-1])
        _set_state(model, pos, not seq.nonbad[-1], lts, after)
        model.ts = float(seq.ts[-1])
    elif not ns:
        model.seek(0)  # nothing visited: the sequential read starts at the rewound file
    got = _replay_tail(tail, model, want_ids)
    count += got.count
    extra.extend((2 * model.size + 2 + q, m) for q, m in enumerate(got.extra))
    return Replayed(keep, extra, count)


@dataclass
class _Tail:
    extra: list[Parsed]
    count: int


def _replay_tail(chain: tf.Chain, model: ReaderModel, want_ids: frozenset[int]) -> _Tail:
    """The messages of ``want_ids`` a sequential read from ``model``'s state returns to the end.

    Where the reader is at a chain record with an empty buffer, the chain records up to the next
    irregular one are taken as read cleanly (vectorised); from there the model reads.
    """
    out: list[Parsed] = []
    count = 0
    n = chain.n
    wire = model.w
    want_arr = np.array(sorted(want_ids), dtype=np.int64)
    while True:
        c = int(np.searchsorted(chain.offset, model.pos))
        if model.buffered == 0 and c < n and chain.offset[c] == model.pos:
            q, seq = _next_irregular(chain, c, model, wire)
            if q > c:
                wanted = (chain.status[c:q] == tf.GOOD) & np.isin(chain.msgid[c:q], want_arr)
                out.extend(
                    _parsed_from_chain(chain, model, c + int(r)) for r in np.flatnonzero(wanted)
                )
                last = q - 1 - c
                lts = seq.ts[last] if seq.nonbad[last] else seq.last_ts[last]
                after = wire.header_v2 + 2 if chain.v2[q - 1] else wire.header_v1 + 2
                pos = int(chain.offset[q - 1] + chain.mlen[q - 1])
                _set_state(model, pos, not seq.nonbad[last], lts, after)
                model.ts = float(seq.ts[last])
                continue
        m = model.recv_msg()
        if m is None:
            return _Tail(out, count)
        count += 1
        if m.kind == GOOD and m.msgid in want_ids:
            out.append(m)


def _next_irregular(chain: tf.Chain, c: int, model: ReaderModel, wire: Wire):
    """First irregular chain index ``q >= c`` reading on from ``c``, and the states up to it."""
    n = chain.n
    span = 256
    while True:
        hi = min(n, c + span)
        seq = _seq_state(
            chain,
            slice(c, hi),
            wire,
            model.last_bad,
            model.last_ts,
            model.expected_length,
            True,
        )
        hit = np.flatnonzero(seq.irregular)
        if len(hit):
            return c + int(hit[0]), seq
        if hi == n:
            return n, seq
        span *= 4


def _parsed_from_chain(chain: tf.Chain, model: ReaderModel, r: int) -> Parsed:
    o = int(chain.offset[r])
    buf = model.data[o + TIMESTAMP_LEN : o + int(chain.mlen[r])].tobytes()
    return Parsed(GOOD, int(chain.msgid[r]), buf, float(chain.t_s(r)), True, False)
