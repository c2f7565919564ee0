"""Vectorised frame finding in a window of ``.tlog`` bytes.

A ``.tlog`` record is an 8-byte big-endian unix timestamp [us] followed by one raw MAVLink frame:

* MAVLink 1: ``FE len seq sys comp msgid payload[len] crc[2]``
* MAVLink 2: ``FD len incompat compat seq sys comp msgid[3] payload[len] crc[2] (signature[13])``,
  the signature present when ``incompat & 0x01``; trailing zero bytes of the payload truncated.

Records are found the way pymavlink's tlog index (``mavmmaplog.init_arrays``) walks the file:
from a record position ``p``, if the byte at ``p + 8`` is a magic byte the record spans
``8 + frame length`` bytes (taken from the length byte, with no checksum test), otherwise the walk
moves on by one byte. The walk is a chain ``p -> next(p)``; it is followed here for a whole window
at once with pointer doubling over the candidate positions (every byte ``0xFE`` / ``0xFD``), so the
Python work is per window and per doubling step, never per frame.

The X.25 checksum (CRC-16/MCRF4XX seeded with 0xFFFF, over the frame from its length byte to the
end of the payload plus the message's CRC_EXTRA byte) is checked for every frame of a known type:
frames are grouped by checksummed length and the loop runs over 16-bit words of the group's byte
matrix with a 65,536-entry table derived from pymavlink's own ``x25crc``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from mavframes.ingest.dialect import MessageLayout

#: Bytes of the record timestamp in front of every frame.
TIMESTAMP_LEN = 8

# Status of a frame on the chain.
GOOD = 0  # known type, checksum right (and valid incompat flags)
BAD_CRC = 1  # known type, checksum wrong
BAD_FLAGS = 2  # known type, checksum right, unsupported MAVLink 2 incompat flags
UNKNOWN = 3  # message id not in the dialect (pymavlink returns UNKNOWN_<id>, no checksum test)
TRUNCATED = 4  # the file ends inside the frame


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
    """Records of the index walk, in file order (a window's, or a selection of them)."""

    offset: NDArray[np.int64]  # record start (its timestamp) in the file
    mlen: NDArray[np.int32]  # record length: timestamp + frame (+ signature)
    msgid: NDArray[np.int32]
    status: NDArray[np.uint8]  # GOOD, BAD_CRC, BAD_FLAGS, UNKNOWN, TRUNCATED
    v2: NDArray[np.bool_]
    signed: NDArray[np.bool_]
    sysid: NDArray[np.uint8]
    compid: NDArray[np.uint8]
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
    "t_us": np.uint64,
}


@dataclass
class Window:
    """What the walk found over one window of record positions."""

    chain: Chain
    carry: int  # where the walk continues (may exceed the file size: last record cut short)
    stopped_at: int | None  # the walk ended here (a MAVLink 2 header cut by the end of file)
    skipped: int  # bytes stepped over one at a time (no magic byte where a frame should start)
    # decoded payloads of GOOD frames of the requested ids: msgid -> (index in chain, records)
    payloads: dict[int, tuple[NDArray[np.intp], np.ndarray]] = field(default_factory=dict)


class FrameScanner:
    """Finds, checks and decodes frames in windows of a tlog (see the module docstring)."""

    def __init__(self, wire: Wire, layouts: dict[int, MessageLayout], x25crc: type) -> None:
        self.wire = wire
        self.layouts = layouts
        self.known_ids = np.array(sorted(layouts), dtype=np.int64)
        self._max_id = int(self.known_ids[-1])
        self._id_index = np.full(self._max_id + 1, -1, dtype=np.int16)
        self._id_index[self.known_ids] = np.arange(len(self.known_ids))
        self.crc_extra = np.array([layouts[i].crc_extra for i in self.known_ids], dtype=np.uint8)
        self.has_instance = np.array(
            [layouts[i].instance_field is not None for i in self.known_ids], dtype=bool
        )
        self.t1, self.t2 = x25_tables(x25crc)

    def known_index(self, msgid: NDArray[np.int64]) -> tuple[NDArray[np.intp], NDArray[np.bool_]]:
        """Index into :attr:`known_ids` of each id, and whether the id is known at all."""
        idx = self._id_index[np.minimum(msgid, self._max_id)]
        known = (idx >= 0) & (msgid <= self._max_id)
        return np.where(known, idx, 0).astype(np.intp), known

    def scan(
        self,
        buf: NDArray[np.uint8],
        base: int,
        end: int,
        file_size: int,
        decode_ids: frozenset[int] = frozenset(),
    ) -> Window:
        """Walk the chain over record positions ``[base, end)``.

        ``buf`` holds the file from ``base`` on, at least ``end - base + wire.max_record`` bytes
        (zero-padded past the end of the file). The walk starts at ``base``, which must be a
        chain position. ``end`` must not exceed ``file_size - 14`` (8 + 6: pymavlink's index
        stops there).
        """
        w = self.wire
        n_pos = end - base
        head = buf[TIMESTAMP_LEN : TIMESTAMP_LEN + n_pos]
        cand = np.flatnonzero((head == w.magic_v2) | (head == w.magic_v1))
        magic = head[cand]
        v2 = magic == w.magic_v2
        plen = buf[cand + TIMESTAMP_LEN + 1].astype(np.int64)
        flags = buf[cand + TIMESTAMP_LEN + 2]
        hdr = np.where(v2, w.header_v2, w.header_v1)
        signed = v2 & ((flags & w.iflag_signed) != 0)
        mlen = TIMESTAMP_LEN + hdr + plen + 2 + w.signature_len * signed
        # pymavlink's index gives up on a MAVLink 2 header cut by the end of the file
        stop = v2 & (base + cand + TIMESTAMP_LEN + w.header_v2 > file_size)
        nxt = cand + mlen
        succ = np.searchsorted(cand, nxt)
        succ[stop] = len(cand)
        path = chain_path(succ)

        stopped_at = None
        if len(path) and stop[path[-1]]:
            stopped_at = base + int(cand[path[-1]])
            path = path[:-1]
        r = cand[path]
        v2, plen, flags, hdr, signed, mlen = (a[path] for a in (v2, plen, flags, hdr, signed, mlen))
        if stopped_at is not None:
            carry = stopped_at
        elif len(r):
            carry = max(base + int(r[-1] + mlen[-1]), end)
        else:
            carry = end
        # every position the walk passed that did not start a record was stepped over
        skipped = carry - base - int(mlen.sum())

        f0 = r + TIMESTAMP_LEN  # frame start in buf
        msgid = np.where(
            v2,
            buf[f0 + 7].astype(np.int64)
            | (buf[f0 + 8].astype(np.int64) << 8)
            | (buf[f0 + 9].astype(np.int64) << 16),
            buf[f0 + 5].astype(np.int64),
        )
        sysid = np.where(v2, buf[f0 + 5], buf[f0 + 3])
        compid = np.where(v2, buf[f0 + 6], buf[f0 + 4])
        be64 = np.ndarray((len(buf) - 7,), dtype=">u8", buffer=buf, strides=(1,))
        t_us = be64[r].astype(np.uint64)
        complete = base + r + mlen <= file_size
        kidx, known = self.known_index(msgid)

        status = np.full(len(r), UNKNOWN, dtype=np.uint8)
        status[~complete] = TRUNCATED
        check = np.flatnonzero(known & complete)
        ok = self._crc_ok(buf, f0[check], hdr[check], plen[check], self.crc_extra[kidx[check]])
        bad_flags = v2[check] & ((flags[check] & (0xFF ^ w.iflag_signed)) != 0)
        status[check] = np.where(ok, np.where(bad_flags, BAD_FLAGS, GOOD), BAD_CRC)

        chain = Chain(
            offset=(base + r).astype(np.int64),
            mlen=mlen.astype(np.int32),
            msgid=msgid.astype(np.int32),
            status=status,
            v2=v2,
            signed=signed,
            sysid=sysid.astype(np.uint8),
            compid=compid.astype(np.uint8),
            t_us=t_us,
        )
        win = Window(chain, carry=carry, stopped_at=stopped_at, skipped=skipped)
        for mid in decode_ids:
            sel = np.flatnonzero((msgid == mid) & (status == GOOD))
            if len(sel):
                lay = self.layouts[mid]
                recs = decode_payloads(buf, f0[sel] + hdr[sel], plen[sel], lay)
                win.payloads[mid] = (sel, recs)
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
