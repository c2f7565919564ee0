"""Vectorised frame finding in a window of ``.tlog`` bytes, to the MAVLink specification.

A ``.tlog`` record is an 8-byte big-endian unix timestamp [us] followed by one raw MAVLink frame:

* MAVLink 1: ``FE len seq sys comp msgid payload[len] crc[2]``
* MAVLink 2: ``FD len incompat compat seq sys comp msgid[3] payload[len] crc[2] (signature[13])``,
  the signature present when ``incompat & 0x01``; trailing zero bytes of the payload truncated.

A frame is *valid* when its message id is in the dialect, its X.25 checksum (CRC-16/MCRF4XX
seeded with 0xFFFF, over the frame from its length byte to the end of the payload plus the
message's CRC_EXTRA byte, both from pymavlink's dialect classes) matches, its payload is as
long as the specification requires (a MAVLink 1 payload is never truncated, so it holds at least
the message's base fields; a MAVLink 2 payload keeps at least one byte), and (MAVLink 2) it sets
no incompatibility flag but signing. Records are read as the specification lays them out:
from a record position ``p`` the record whose frame starts at ``p + 8`` is kept if that frame is
valid, and the next record is expected right after it. After damage (the frame at ``p + 8`` is
not valid) the reader resynchronises on the next magic byte (``0xFE`` / ``0xFD``) that starts a
valid frame at or after ``p + 8``. So the kept records are the chain ``g -> the valid frame at
g + length(g) + 8 if there is one, else the first valid frame after the bytes g's checksum
protects`` over the valid frames (a signed frame's 13-byte signature is not checked: the key is
not known; a record cut inside it still holds an intact frame, and the next record may start
there), followed here for a whole window at once by pointer doubling; the Python work is per
window and per doubling step, never per frame.

Where nothing is damaged the chain is simply the records laid end to end, and only they are
checksummed. Only a window holding damage checksums every magic byte in it. The damage itself is
described by walking the damaged stretches record by record by their length bytes (without
checksums): a frame of a known type whose checksum fails is *bad CRC*, one of an unknown id is
*unknown id*, one with unsupported flags *bad flags*, one cut by the end of the file *truncated*;
bytes where no magic byte starts a record are *skipped*.

The checksums run over frames grouped by checksummed length: the loop runs over 16-bit words of
the group's byte matrix with a 65,536-entry table derived from pymavlink's own ``x25crc``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from mavframes.ingest.dialect import Layouts, MessageLayout

#: Bytes of the record timestamp in front of every frame.
TIMESTAMP_LEN = 8
#: The shortest frame: a MAVLink 1 header, an empty payload and the checksum.
MIN_FRAME_LEN = 6 + 2

# Status of a frame on the chain.
GOOD = 0  # known type, checksum right (and valid incompat flags)
BAD_CRC = 1  # known type, checksum wrong
BAD_FLAGS = 2  # known type, checksum right, unsupported MAVLink 2 incompat flags
UNKNOWN = 3  # message id not in the dialect (pymavlink returns UNKNOWN_<id>, no checksum test)
TRUNCATED = 4  # the file ends inside the frame
SHORT = 5  # payload shorter than the spec allows (MAVLink 1 never truncates; MAVLink 2 keeps 1)


@dataclass(frozen=True)
class Wire:
    """Protocol constants, read from the pymavlink dialect module."""

    magic_v1: int
    magic_v2: int
    header_v1: int  # bytes from the magic to the payload, MAVLink 1
    header_v2: int
    signature_len: int
    iflag_signed: int

    @classmethod
    def from_module(cls, mod) -> Wire:
        return cls(
            magic_v1=int(mod.PROTOCOL_MARKER_V1),
            magic_v2=int(mod.PROTOCOL_MARKER_V2),
            header_v1=int(mod.HEADER_LEN_V1),
            header_v2=int(mod.HEADER_LEN_V2),
            signature_len=int(mod.MAVLINK_SIGNATURE_BLOCK_LEN),
            iflag_signed=int(mod.MAVLINK_IFLAG_SIGNED),
        )

    @property
    def max_record(self) -> int:
        """Longest possible record: timestamp + MAVLink 2 header + 255 + CRC + signature."""
        return TIMESTAMP_LEN + self.header_v2 + 255 + 2 + self.signature_len


def x25_tables(x25crc: type) -> tuple[NDArray[np.uint16], NDArray[np.uint16]]:
    """Byte and 16-bit-word tables of the X.25 CRC, derived from a pymavlink ``x25crc`` class.

    With ``T1[i]`` the register after feeding byte ``i`` to a zero register, one byte ``b`` updates
    the register ``c`` to ``(c >> 8) ^ T1[(c ^ b) & 0xFF]``; two bytes ``w = b0 | b1 << 8`` update
    it to ``T2[c ^ w]`` (16 bits are shifted out, so the result depends on ``c ^ w`` only).
    """
    t1 = np.empty(256, dtype=np.uint16)
    for i in range(256):
        c = x25crc()
        c.crc = 0
        c.accumulate(bytes([i]))
        t1[i] = c.crc
    x = np.arange(1 << 16, dtype=np.uint32)
    c1 = t1[x & 0xFF].astype(np.uint32)
    t2 = ((c1 >> 8) ^ t1[(c1 ^ (x >> 8)) & 0xFF]).astype(np.uint16)
    return t1, t2


def x25_rows(
    rows: NDArray[np.uint8], n_bytes: int, t1: NDArray[np.uint16], t2: NDArray[np.uint16]
) -> NDArray[np.uint16]:
    """X.25 CRC (seed 0xFFFF) of the first ``n_bytes`` of every row of a ``(n, m)`` byte matrix.

    ``rows`` must be C-contiguous with an even number of columns ``m >= n_bytes``.
    """
    crc = np.full(rows.shape[0], 0xFFFF, dtype=np.uint16)
    n_words = n_bytes // 2
    if n_words:
        words = np.ascontiguousarray(rows.view("<u2")[:, :n_words].T)
        tmp = np.empty_like(crc)
        for w in words:
            np.bitwise_xor(crc, w, out=tmp)
            np.take(t2, tmp, out=crc)
    if n_bytes % 2:
        crc = (crc >> 8) ^ t1[(crc ^ rows[:, n_bytes - 1]) & 0xFF]
    return crc


def byte_rows(buf: NDArray[np.uint8], start: NDArray[np.int64], width: int) -> NDArray[np.uint8]:
    """Copy of the ``width`` bytes at each ``start`` of a contiguous byte array: ``(n, width)``."""
    if width == 0:
        return np.zeros((len(start), 0), dtype=np.uint8)
    # one opaque item of ``width`` bytes at every byte offset: a 1-D gather copies whole rows
    view = np.ndarray((len(buf) - width + 1,), dtype=(np.void, width), buffer=buf, strides=(1,))
    return view[start].view(np.uint8).reshape(len(start), width)


def chain_path(succ: NDArray[np.intp]) -> NDArray[np.intp]:
    """Nodes visited from node 0 of a forward functional graph, by pointer doubling.

    ``succ[i] > i`` is the next node of node ``i``; ``len(succ)`` is the terminal sentinel.
    Returns the increasing node indices ``0, succ[0], succ[succ[0]], ...`` before the sentinel.
    """
    m = len(succ)
    if m == 0:
        return np.zeros(0, dtype=np.intp)
    jump = np.append(succ, m).astype(np.intp)  # sentinel -> itself
    path = np.zeros(1, dtype=np.intp)
    while path[-1] != m:
        path = np.concatenate([path, jump[path]])
        jump = jump[jump]
    return path[: np.searchsorted(path, m)]


@dataclass
class Chain:
    """Records in file order (a window's kept records, a selection of them, or damaged ones)."""

    offset: NDArray[np.int64]  # record start (its timestamp) in the file
    mlen: NDArray[np.int32]  # record length: timestamp + frame (+ signature)
    msgid: NDArray[np.int32]
    status: NDArray[np.uint8]  # GOOD, BAD_CRC, BAD_FLAGS, UNKNOWN, TRUNCATED
    v2: NDArray[np.bool_]
    signed: NDArray[np.bool_]
    sysid: NDArray[np.uint8]
    compid: NDArray[np.uint8]
    seq: NDArray[np.uint8]
    t_us: NDArray[np.uint64]  # record timestamp [us since the unix epoch]

    @property
    def n(self) -> int:
        return len(self.offset)

    def t_s(self, idx) -> NDArray[np.float64]:
        """Record timestamps [s], ``tusec * 1e-6`` as pymavlink computes them."""
        return self.t_us[idx].astype(np.float64) * 1.0e-6

    def take(self, idx) -> Chain:
        return Chain(**{k: v[idx] for k, v in self.__dict__.items()})

    @classmethod
    def concat(cls, parts: list[Chain]) -> Chain:
        if not parts:
            return cls.empty()
        return cls(**{k: np.concatenate([getattr(p, k) for p in parts]) for k in _CHAIN_DTYPES})

    @classmethod
    def empty(cls) -> Chain:
        return cls(**{k: np.zeros(0, dtype=dt) for k, dt in _CHAIN_DTYPES.items()})


_CHAIN_DTYPES = {
    "offset": np.int64,
    "mlen": np.int32,
    "msgid": np.int32,
    "status": np.uint8,
    "v2": np.bool_,
    "signed": np.bool_,
    "sysid": np.uint8,
    "compid": np.uint8,
    "seq": np.uint8,
    "t_us": np.uint64,
}


@dataclass
class Window:
    """What one window of record positions held."""

    kept: Chain  # valid records, in file order
    damaged: Chain  # records of the damaged stretches that were not kept (status != GOOD)
    carry: int  # where the next window starts: the end of the last kept record, or the window's
    # well-formed frames of unknown ids: exactly fill the gap between two kept records
    clean_unknown: NDArray[np.bool_] = field(default_factory=lambda: np.zeros(0, np.bool_))
    # decoded payloads of kept frames of the requested ids: msgid -> (index in kept, records)
    payloads: dict[int, tuple[NDArray[np.intp], np.ndarray]] = field(default_factory=dict)


@dataclass
class _Candidates:
    """Every magic byte of a window, read as the frame of a record 8 bytes before it."""

    r: NDArray[np.int64]  # record start, relative to the window
    v2: NDArray[np.bool_]
    plen: NDArray[np.int64]
    flags: NDArray[np.uint8]
    hdr: NDArray[np.int64]
    signed: NDArray[np.bool_]
    mlen: NDArray[np.int64]
    complete: NDArray[np.bool_]


class FrameScanner:
    """Finds, checks and decodes frames in windows of a tlog (see the module docstring)."""

    def __init__(self, wire: Wire, layouts: Layouts, x25crc: type) -> None:
        self.wire = wire
        self.layouts = layouts
        self.known_ids = np.array(sorted(layouts), dtype=np.int64)
        self._max_id = int(self.known_ids[-1])
        self._id_index = np.full(self._max_id + 1, -1, dtype=np.int16)
        self._id_index[self.known_ids] = np.arange(len(self.known_ids))
        ids = self.known_ids.tolist()  # per-frame checks from the classes, not full layouts
        self.crc_extra = np.array([layouts.crc_extra(i) for i in ids], dtype=np.uint8)
        self.min_len_v1 = np.array([layouts.wire_length(i) for i in ids], dtype=np.int64)
        self.t1, self.t2 = x25_tables(x25crc)

    def known_index(self, msgid: NDArray[np.int64]) -> tuple[NDArray[np.intp], NDArray[np.bool_]]:
        """Index into :attr:`known_ids` of each id, and whether the id is known at all."""
        idx = self._id_index[np.minimum(msgid, self._max_id)]
        known = (idx >= 0) & (msgid <= self._max_id)
        return np.where(known, idx, 0).astype(np.intp), known

    def _candidates(self, buf: NDArray[np.uint8], n_pos: int, room: int) -> _Candidates:
        w = self.wire
        head = buf[TIMESTAMP_LEN : TIMESTAMP_LEN + n_pos]
        r = np.flatnonzero((head == w.magic_v2) | (head == w.magic_v1)).astype(np.int64)
        v2 = head[r] == w.magic_v2
        plen = buf[r + TIMESTAMP_LEN + 1].astype(np.int64)
        flags = buf[r + TIMESTAMP_LEN + 2]
        hdr = np.where(v2, w.header_v2, w.header_v1)
        signed = v2 & ((flags & w.iflag_signed) != 0)
        mlen = TIMESTAMP_LEN + hdr + plen + 2 + w.signature_len * signed
        return _Candidates(r, v2, plen, flags, hdr, signed, mlen, r + mlen <= room)

    def _records(self, buf, base: int, c: _Candidates, idx) -> Chain:
        """The records of candidates ``idx``, with their status (checksums computed here)."""
        w = self.wire
        r, v2, hdr, plen = c.r[idx], c.v2[idx], c.hdr[idx], c.plen[idx]
        f0 = r + TIMESTAMP_LEN
        msgid = np.where(
            v2,
            buf[f0 + 7].astype(np.int64)
            | (buf[f0 + 8].astype(np.int64) << 8)
            | (buf[f0 + 9].astype(np.int64) << 16),
            buf[f0 + 5].astype(np.int64),
        )
        kidx, known = self.known_index(msgid)
        complete = c.complete[idx]
        status = np.full(len(r), UNKNOWN, dtype=np.uint8)
        status[~complete] = TRUNCATED
        check = np.flatnonzero(known & complete)
        ok = self._crc_ok(buf, f0[check], hdr[check], plen[check], self.crc_extra[kidx[check]])
        flags = c.flags[idx][check]
        bad_flags = v2[check] & ((flags & (0xFF ^ w.iflag_signed)) != 0)
        status[check] = np.where(ok, np.where(bad_flags, BAD_FLAGS, GOOD), BAD_CRC)
        short = np.where(v2[check], plen[check] < 1, plen[check] < self.min_len_v1[kidx[check]])
        status[check[short & ok]] = SHORT
        be64 = np.ndarray((len(buf) - 7,), dtype=">u8", buffer=buf, strides=(1,))
        return Chain(
            offset=(base + r).astype(np.int64),
            mlen=c.mlen[idx].astype(np.int32),
            msgid=msgid.astype(np.int32),
            status=status,
            v2=v2,
            signed=c.signed[idx],
            sysid=np.where(v2, buf[f0 + 5], buf[f0 + 3]).astype(np.uint8),
            compid=np.where(v2, buf[f0 + 6], buf[f0 + 4]).astype(np.uint8),
            seq=np.where(v2, buf[f0 + 4], buf[f0 + 2]).astype(np.uint8),
            t_us=be64[r].astype(np.uint64),
        )

    def scan(
        self,
        buf: NDArray[np.uint8],
        base: int,
        end: int,
        file_size: int,
        decode_ids: frozenset[int] = frozenset(),
    ) -> Window:
        """Read the records starting at positions ``[base, end)`` of the file.

        ``buf`` holds the file from ``base`` on, at least ``end - base + wire.max_record`` bytes
        (zero-padded past the end of the file). ``base`` is where a record is expected (the end
        of the last kept record, or the start of the file or of a damaged stretch).
        """
        n_pos = end - base
        c = self._candidates(buf, n_pos, file_size - base)
        m = len(c.r)
        # records laid end to end from ``base``: the chain if nothing is damaged
        walk = chain_path(np.searchsorted(c.r, c.r + c.mlen))
        recs = self._records(buf, base, c, walk)
        contiguous = (
            len(walk) > 0
            and c.r[walk[0]] == 0
            and bool(np.all(c.r[walk[1:]] == c.r[walk[:-1]] + c.mlen[walk[:-1]]))
        )
        if contiguous and bool(np.all(recs.status == GOOD)):
            kept, damaged = recs, Chain.empty()
            clean_unknown = np.zeros(0, np.bool_)
        else:
            kept, damaged, clean_unknown = self._resync(buf, base, c, walk, recs, m)
        carry = max(end, int(kept.offset[-1] + kept.mlen[-1])) if kept.n else end
        win = Window(kept=kept, damaged=damaged, carry=carry, clean_unknown=clean_unknown)
        f0 = kept.offset - base + TIMESTAMP_LEN
        hdr = np.where(kept.v2, self.wire.header_v2, self.wire.header_v1)
        plen = kept.mlen - TIMESTAMP_LEN - hdr - 2 - self.wire.signature_len * kept.signed
        for mid in decode_ids:
            sel = np.flatnonzero(kept.msgid == mid)
            if len(sel):
                recs_ = decode_payloads(buf, f0[sel] + hdr[sel], plen[sel], self.layouts[mid])
                win.payloads[mid] = (sel, recs_)
        return win

    def _crc_ok(
        self,
        buf: NDArray[np.uint8],
        f0: NDArray[np.int64],
        hdr: NDArray[np.int64],
        plen: NDArray[np.int64],
        extra: NDArray[np.uint8],
    ) -> NDArray[np.bool_]:
        """Whether each frame's checksum matches (frames start at ``f0`` in ``buf``)."""
        ok = np.zeros(len(f0), dtype=bool)
        if not len(f0):
            return ok
        end = f0 + hdr + plen  # first CRC byte
        crc_wire = buf[end].astype(np.uint16) | (buf[end + 1].astype(np.uint16) << 8)
        n_body = hdr - 1 + plen  # length byte .. end of payload
        order = np.argsort(n_body.astype(np.uint16), kind="stable")  # radix sort
        sorted_n = n_body[order]
        cuts = np.flatnonzero(np.diff(sorted_n)) + 1
        for grp in np.split(order, cuts):
            nb = int(n_body[grp[0]])
            n_bytes = nb + 1  # with CRC_EXTRA
            rows = byte_rows(buf, f0[grp] + 1, n_bytes + (n_bytes % 2))  # even: 16-bit words
            rows[:, nb] = extra[grp]
            ok[grp] = x25_rows(rows, n_bytes, self.t1, self.t2) == crc_wire[grp]
        return ok

    @staticmethod
    def _plausible(c: _Candidates, good: NDArray[np.intp]) -> NDArray[np.bool_]:
        """Valid frames, less those that are most likely checksums matched by chance.

        A valid frame *continues* when a valid record starts exactly where its record ends. A
        valid frame that does not continue and overlaps a later one that does is dropped: a
        checksum matched by chance (1 in 65,536) in damaged bytes, reaching into the intact
        record after them, must not hide that record.
        """
        if len(good) < 2:
            return np.ones(len(good), bool)
        r = c.r[good]
        end = r + c.mlen[good]
        nxt = np.searchsorted(r, end)
        continues = r[np.minimum(nxt, len(r) - 1)] == end
        c_pos = r[continues]
        if not len(c_pos):
            return np.ones(len(good), bool)
        k = np.searchsorted(c_pos, r, side="right")  # the first continuing frame after each
        next_c = np.where(
            k < len(c_pos), c_pos[np.minimum(k, len(c_pos) - 1)], np.iinfo(np.int64).max
        )
        return continues | (end <= next_c)

    def _resync(self, buf, base, c: _Candidates, walk, walk_recs: Chain, m: int):
        """Kept and damaged records of a window with damage (see the module docstring)."""
        rest = np.setdiff1d(np.arange(m), walk, assume_unique=True)
        rest_recs = self._records(buf, base, c, rest)
        status = np.empty(m, dtype=np.uint8)
        status[walk], status[rest] = walk_recs.status, rest_recs.status
        good = np.flatnonzero(status == GOOD)
        good = good[self._plausible(c, good)]
        # the chain over valid frames: next = the valid frame right after this record, else the
        # first valid frame after the bytes its checksum protects (a cut signature is no damage
        # to the frame, and the next record may start inside where the signature should be)
        rg = c.r[good]
        end = rg + c.mlen[good]
        succ = np.searchsorted(rg, end)
        exact = rg[np.minimum(succ, len(rg) - 1)] == end if len(rg) else np.zeros(0, bool)
        protected_end = end - self.wire.signature_len * c.signed[good]
        succ = np.where(exact, succ, np.searchsorted(rg, protected_end))
        kept_idx = good[chain_path(succ)]
        pos = np.empty(m, dtype=np.intp)
        pos[walk], pos[rest] = np.arange(len(walk)), len(walk) + np.arange(len(rest))
        both = Chain.concat([walk_recs, rest_recs])
        kept = both.take(pos[kept_idx])
        # damage: the length walk's records outside every kept record
        start, stop = kept.offset, kept.offset + kept.mlen
        off = walk_recs.offset
        stop_or = np.append(stop, base)  # index -1: no kept record before
        k = np.searchsorted(start, off, side="right") - 1
        inside = (k >= 0) & (off < stop_or[k])
        dmg = walk_recs.take(np.flatnonzero(~inside & (walk_recs.status != GOOD)))
        # an unknown-id frame that exactly fills the gap between two kept records is well formed
        k = np.searchsorted(start, dmg.offset, side="right") - 1
        prev_end = stop_or[k]
        nxt = np.searchsorted(start, dmg.offset)
        if kept.n:
            next_start = np.where(nxt < kept.n, start[np.minimum(nxt, kept.n - 1)], -1)
        else:
            next_start = np.full(dmg.n, -1, dtype=np.int64)
        clean = (
            (dmg.status == UNKNOWN)
            & (dmg.offset == prev_end)
            & (dmg.offset + dmg.mlen == next_start)
        )
        # a damaged record's bytes end at the next kept record at the latest
        cut = next_start >= 0
        dmg.mlen[cut] = np.minimum(dmg.mlen[cut], next_start[cut] - dmg.offset[cut])
        return kept, dmg, clean


def text_column(raw: np.ndarray) -> np.ndarray:
    """``char[n]`` values ``S<n>`` as pymavlink 2.4.50 gives them: ``U<n>`` str, cut at the first
    NUL, bytes 0x80..0xFF replaced by U+FFFD (``split(b"\\0", 1)[0].decode("ascii", "replace")``).
    """
    n = raw.dtype.itemsize
    mat = np.ascontiguousarray(raw).view(np.uint8).reshape(len(raw), n)
    after_nul = np.logical_or.accumulate(mat == 0, axis=1)
    code = mat.astype("<u4")
    code[mat >= 0x80] = 0xFFFD
    code[after_nul] = 0
    return code.view(f"<U{n}").reshape(len(raw))


def decode_payloads(
    buf: NDArray[np.uint8], start: NDArray[np.int64], plen: NDArray[np.int64], lay: MessageLayout
) -> np.ndarray:
    """Structured records ``(n,)`` of payloads at ``start`` in ``buf`` with wire lengths ``plen``.

    Bytes past a payload's wire length are taken as zero (MAVLink 2 truncation, MAVLink 1 frames
    without extensions); bytes past the full length are ignored, as pymavlink does.
    ``buf`` must extend ``lay.wire_length_v2`` bytes past every start (pad it with zeros).
    """
    size = lay.wire_length_v2
    if size == 0:
        return np.zeros(len(start), dtype=lay.dtype)
    rows = byte_rows(buf, start, size)
    short = plen < size
    if short.any():
        rows[np.arange(size)[None, :] >= plen[:, None]] = 0
    return rows.view(lay.dtype).reshape(len(start))
