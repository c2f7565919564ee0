"""What the tlog decoder tests share (its own tests: ``tests/support/test_tlog.py``).

* :class:`TlogBuilder` writes ``.tlog`` files with pymavlink's own encoder (``MAVLink.send``):
  MAVLink 1 and 2, signed frames, several sources, garbage and corruption placed on purpose, and
  a record of what went in intact.
* :func:`pymavlink_read` is the reference reader the decoder must agree with:
  ``mavutil.mavlink_connection(path, robust_parsing=True, dialect="ardupilotmega")`` and a
  ``recv_match(type=[...])`` loop, with pymavlink's MAVLink 2 dialect selected (and pymavlink's
  process-wide dialect restored afterwards).
* :func:`differences` compares decoded columns to pymavlink's messages exactly.
"""

from __future__ import annotations

import contextlib
import os
import random
import struct
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mav2

from mavframes.ingest.dialect import layouts_by_name

T0_US = 1_700_000_000_000_000


class _LastFrame:
    """File-like sink for ``MAVLink.send``: keeps the frame just sent."""

    last = b""

    def write(self, buf: bytes) -> None:
        self.last = bytes(buf)


@dataclass
class Sent:
    """One record written intact: the message object (its attributes are the truth)."""

    msg: object
    t_us: int
    sysid: int
    compid: int
    v2: bool
    signed: bool
    frame: bytes


@dataclass
class TlogBuilder:
    """Builds a tlog record by record with pymavlink's encoder."""

    data: bytearray = field(default_factory=bytearray)
    sent: list[Sent] = field(default_factory=list)
    t_us: int = T0_US
    garbage_bytes: int = 0
    _sinks: dict = field(default_factory=dict)

    def source(self, sysid: int, compid: int = 1, signing_key: bytes | None = None):
        key = (sysid, compid, signing_key)
        if key not in self._sinks:
            sink = _LastFrame()
            mav = mav2.MAVLink(sink, srcSystem=sysid, srcComponent=compid)
            if signing_key is not None:
                mav.signing.secret_key = signing_key
                mav.signing.sign_outgoing = True
                mav.signing.link_id = 1
                mav.signing.timestamp = 1_000_000
            self._sinks[key] = (mav, sink)
        return self._sinks[key]

    def frame(
        self, msg, sysid: int = 1, compid: int = 1, v1: bool = False, key: bytes | None = None
    ) -> bytes:
        """Encode ``msg`` (pymavlink ``mav.send``) and return the frame bytes."""
        mav, sink = self.source(sysid, compid, key)
        mav.send(msg, force_mavlink1=v1)
        return sink.last

    def add(
        self,
        msg,
        sysid: int = 1,
        compid: int = 1,
        v1: bool = False,
        key: bytes | None = None,
        dt_us: int = 20_000,
    ) -> Sent:
        """Append an intact record; returns what was written."""
        self.t_us += dt_us
        frame = self.frame(msg, sysid, compid, v1, key)
        self.data += struct.pack(">Q", self.t_us) + frame
        s = Sent(msg, self.t_us, sysid, compid, frame[0] == 0xFD, key is not None, frame)
        self.sent.append(s)
        return s

    def add_v1_base(self, msg, sysid: int = 1, compid: int = 1, dt_us: int = 20_000) -> Sent:
        """Append a MAVLink 1 frame of the base fields only, as a MAVLink 1 sender writes it.

        (pymavlink's MAVLink 2 dialect, told to send MAVLink 1, keeps the extension fields.)
        """
        lay = layouts_by_name()[msg.get_type()]
        full = self.frame(msg, sysid, compid, v1=True)
        head = bytes([0xFE, lay.wire_length]) + full[2:6]
        payload = full[6 : 6 + lay.wire_length]
        crc = mav2.x25crc(head[1:] + payload + bytes([lay.crc_extra])).crc
        frame = head + payload + struct.pack("<H", crc)
        self.t_us += dt_us
        self.data += struct.pack(">Q", self.t_us) + frame
        s = Sent(msg, self.t_us, sysid, compid, False, False, frame)
        self.sent.append(s)
        return s

    def add_corrupt(self, msg, flip_at: int = -3, sysid: int = 1, v1: bool = False) -> None:
        """Append a record whose frame has one payload byte flipped (its CRC fails)."""
        self.t_us += 20_000
        frame = bytearray(self.frame(msg, sysid, 1, v1))
        frame[flip_at] ^= 0x40
        self.data += struct.pack(">Q", self.t_us) + bytes(frame)

    def add_garbage(self, data: bytes) -> None:
        self.data += data
        self.garbage_bytes += len(data)

    def write(self, path: Path) -> Path:
        path.write_bytes(bytes(self.data))
        return path


# --- a reference message mix -------------------------------------------------------------------


def attitude(i: int) -> object:
    return mav2.MAVLink_attitude_message(
        i * 100, 0.1 * i % 1.0, -0.2, 3.0 - 0.01 * i, 0.01, -0.02, float("nan") if i % 7 else 0.5
    )


def standard_mix(n: int, seed: int = 0) -> list[tuple[object, dict]]:
    """``n`` (message, add() keyword) pairs: the wanted types and others, MAVLink 1 and 2."""
    rnd = random.Random(seed)
    out = []
    for i in range(n):
        k = i % 10
        if k == 0:
            out.append((mav2.MAVLink_heartbeat_message(1, 3, 81, 10, 4, 3), {}))
        elif k == 1:
            out.append((attitude(i), {}))
        elif k == 2:
            vx = rnd.randint(-30000, 30000)
            m = mav2.MAVLink_global_position_int_message(
                i, -353_000_000, 1_490_000_000, 684_000, 10_000, vx, -vx // 3, 12, 65535
            )
            out.append((m, {"v1": i % 3 == 0}))
        elif k == 3:
            m = mav2.MAVLink_vfr_hud_message(rnd.uniform(0, 40), 21.0, i % 360, 45, 100.0, -0.5)
            out.append((m, {}))
        elif k == 4:
            q = [0.5, 0.5, -0.5, 0.5] if i % 20 == 4 else [0.0, 0.0, 0.0, 0.0]
            m = mav2.MAVLink_attitude_quaternion_message(i, 1, 0, 0, 0, 0.1, 0.2, 0.3, q)
            out.append((m, {}))
        elif k == 5:
            out.append((mav2.MAVLink_wind_message(-90.0, 7.5, 0.25), {"sysid": 2}))
        elif k == 6:
            m = mav2.MAVLink_statustext_message(6, b"mode %d" % i, i, 0)
            out.append((m, {}))
        elif k == 7:
            m = mav2.MAVLink_system_time_message(1_700_000_000_000_000 + i, i * 10)
            out.append((m, {"v1": True}))
        elif k == 8:
            m = mav2.MAVLink_sys_status_message(1, 1, 1, 500, 12000, -1, 50, 0, 0, 0, 0, 0, 0)
            out.append((m, {}))
        else:
            m = mav2.MAVLink_gps_raw_int_message(i * 1000, 3, 1, 2, 3, 4, 5, 2200, 9000, 10)
            out.append((m, {}))
    return out


def fuzzed_log(seed: int, n: int = 2500, damage: float = 1.0) -> bytes:
    """A log with every kind of damage at random places (rates scaled by ``damage``).

    Flipped bits (bad CRC, or a wrong length), garbage with and without magic bytes, random
    timestamps, unknown message ids, unknown incompat flags, records cut short, a cut end.
    """
    rnd = random.Random(seed)
    b = TlogBuilder()
    mix = standard_mix(n, seed=seed)
    extra = [
        (mav2.MAVLink_mission_ack_message(1, 1, 0), {"v1": True}),  # 3-byte MAVLink 1 payload
        (mav2.MAVLink_mission_item_reached_message(3), {"v1": True}),
        (mav2.MAVLink_param_value_message(b"P", 1.5, 9, 100, 1), {}),
        (mav2.MAVLink_statustext_message(4, b"caf\xe9\x00junk"), {}),
        (mav2.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3), {"sysid": 255, "compid": 190}),
        (mav2.MAVLink_wind_message(30.0, 2.0, 0.0), {"sysid": 3, "key": bytes(32)}),
    ]
    out = bytearray()
    for msg, kw in mix:
        if rnd.random() < 0.15:
            msg, kw = rnd.choice(extra)
        frame = bytearray(b.frame(msg, **kw))
        b.t_us += rnd.randint(1_000, 30_000)
        ts = struct.pack(">Q", b.t_us)
        r = rnd.random() / damage
        if r < 0.02:
            frame[rnd.randrange(1, len(frame))] ^= 1 << rnd.randrange(8)
        elif r < 0.03:
            out += bytes(rnd.randrange(256) for _ in range(rnd.randint(1, 40)))
        elif r < 0.035:
            out += bytes(rnd.choice([0xFE, 0xFD, 0, 1, 9, 0x21]) for _ in range(rnd.randint(1, 30)))
        elif r < 0.04:
            ts = bytes(rnd.randrange(256) for _ in range(8))
        elif r < 0.045 and frame[0] == 0xFD:
            frame[7:9] = b"\x77\x77"
        elif r < 0.048 and frame[0] == 0xFD:
            frame[2] |= 0x04
        elif r < 0.052:
            frame = frame[: rnd.randrange(1, len(frame))]
        out += ts + frame
    if rnd.random() < 0.5:
        del out[len(out) - rnd.randint(1, 30) :]
    return bytes(out)


# --- pymavlink as the reference ----------------------------------------------------------------


@contextlib.contextmanager
def pymavlink_v2():
    """Select pymavlink's MAVLink 2 dialects for the block; restore env and dialect after."""
    from pymavlink import mavutil

    saved_env = os.environ.get("MAVLINK20")
    saved = (mavutil.mavlink, mavutil.current_dialect)
    os.environ["MAVLINK20"] = "1"
    try:
        yield mavutil
    finally:
        if saved_env is None:
            os.environ.pop("MAVLINK20", None)
        else:
            os.environ["MAVLINK20"] = saved_env
        mavutil.mavlink, mavutil.current_dialect = saved


def pymavlink_read(path: Path, types: Iterable[str]) -> dict[str, list]:
    """Every message of ``types`` pymavlink's tlog reader returns, per type, in file order."""
    types = list(types)
    out: dict[str, list] = {t: [] for t in types}
    with pymavlink_v2() as mavutil:
        conn = mavutil.mavlink_connection(str(path), robust_parsing=True, dialect="ardupilotmega")
        try:
            while True:
                m = conn.recv_match(type=types)
                if m is None:
                    break
                out[m.get_type()].append(m)
        finally:
            conn.close()
    return out


def pymavlink_index(path: Path) -> dict[int, list[int]]:
    """pymavlink's tlog index: record offsets per message id (``mavmmaplog.offsets``)."""
    with pymavlink_v2() as mavutil:
        conn = mavutil.mavlink_connection(str(path), robust_parsing=True, dialect="ardupilotmega")
        try:
            return {k: list(v) for k, v in getattr(conn, "offsets", {}).items()}
        finally:
            conn.close()


def differences(cols: dict[str, np.ndarray], msgs: list) -> list[str]:
    """Where decoded columns differ from pymavlink's messages (empty: identical)."""
    n = len(cols["t_unix_s"])
    if n != len(msgs):
        return [f"{n} rows, pymavlink {len(msgs)}"]
    if not msgs:
        return []
    out = []
    ts = np.array([m._timestamp for m in msgs], dtype=np.float64)
    if not np.array_equal(ts, cols["t_unix_s"]):
        i = int(np.flatnonzero(ts != cols["t_unix_s"])[0])
        out.append(f"t_unix_s[{i}] {cols['t_unix_s'][i]!r} != {ts[i]!r}")
    for name, get in (("sysid", "get_srcSystem"), ("compid", "get_srcComponent")):
        ref = np.array([getattr(m, get)() for m in msgs])
        if not np.array_equal(ref, cols[name]):
            out.append(name)
    for f in msgs[0].get_fieldnames():
        ref = np.array([getattr(m, f) for m in msgs])
        got = cols[f]
        if ref.dtype.kind == "f":
            same = np.array_equal(ref, got.astype(np.float64), equal_nan=True)
        else:
            same = ref.shape == got.shape and np.array_equal(ref, got)
        if not same:
            out.append(f"field {f}")
    return out
