"""The flight's story: flight modes, arming and the autopilot's messages as one events table.

Input is a log's SI columns (message name -> :data:`~mavframes.ingest.columns.Columns`, as
:func:`~mavframes.ingest.columns.to_si` gives them): ``HEARTBEAT`` (``type``, ``autopilot``,
``base_mode``, ``custom_mode``) and ``STATUSTEXT`` (``text``, ``severity``, ``id``,
``chunk_seq``). Output is an :class:`Events` table, one row per event, in the order the log
has them:

* ``mode``: the flight mode of an autopilot changed (or was first seen); ``text`` is its name;
* ``arm`` / ``disarm``: ``MAV_MODE_FLAG_SAFETY_ARMED`` of ``base_mode`` changed (an autopilot
  already armed at its first heartbeat gives an ``arm`` there);
* ``text``: a STATUSTEXT, its chunks (``id`` != 0) joined into one line.

Mode names come from pymavlink's mode tables (``mavutil``), never from a table of our own:
for ArduPilot (``MAV_AUTOPILOT_ARDUPILOTMEGA``) the vehicle's map by ``MAV_TYPE`` (plane,
copter, rover and boat, sub, tracker, blimp), for PX4 (``MAV_AUTOPILOT_PX4``) the main and sub
mode packed in ``custom_mode``; a mode they do not know is ``Mode(<custom_mode>)``, a heartbeat
without ``MAV_MODE_FLAG_CUSTOM_MODE_ENABLED`` ``Mode(0x<base_mode>)`` (pymavlink's spelling),
and autopilots without a map (MatrixPilot, generic) ``Mode(<custom_mode>)``. Only autopilots
make mode and arming events: senders whose HEARTBEAT says ``MAV_AUTOPILOT_INVALID`` (cameras,
gimbals, companions) or ``MAV_TYPE_GCS`` (ground stations) do not.

Both clocks: ``t_unix_s`` is the log's (receive) wall clock. HEARTBEAT and STATUSTEXT carry no
boot clock, so ``t_boot_s`` is read off the same sender's messages that do (its ATTITUDE, else
any): the boot time of the message before it in the log plus the wall time since, never beyond
the boot time of the message after it; NaN where the sender has no boot
clock within :data:`BOOT_CLOCK_REACH_S` of the event. A format whose events carry a boot
clock (e.g. DataFlash's ``TimeUS``) keeps its own.

Mode, arm and disarm rows have severity :data:`NOTICE` (5, "normal but significant"); text rows
the severity the autopilot sent (``MAV_SEVERITY``, 0 emergency .. 7 debug).
"""

from __future__ import annotations

import functools
from collections.abc import Mapping
from dataclasses import dataclass, fields

import numpy as np
from numpy.typing import NDArray
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mavlink

from mavframes.ingest.columns import Columns

F64 = NDArray[np.float64]

KINDS: tuple[str, ...] = ("mode", "arm", "disarm", "text")
#: MAV_SEVERITY of the mode and arming rows: "normal but significant".
NOTICE = mavlink.MAV_SEVERITY_NOTICE
#: MAV_SEVERITY names, 0..7 (``EMERGENCY`` .. ``DEBUG``), from the dialect.
SEVERITY_NAMES: tuple[str, ...] = tuple(
    mavlink.enums["MAV_SEVERITY"][i].name.removeprefix("MAV_SEVERITY_") for i in range(8)
)
#: How far [s, wall clock] an event may be from the sender's nearest boot-clock message.
BOOT_CLOCK_REACH_S = 5.0

_ARMED = mavlink.MAV_MODE_FLAG_SAFETY_ARMED
_CUSTOM = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED


@dataclass(frozen=True)
class Events:
    """The events of a log, one row each (see the module docstring); all arrays ``(N,)``."""

    t_unix_s: F64  # log wall clock [s since 1970]
    t_boot_s: F64  # sender's boot clock [s]; NaN where unknown
    sysid: NDArray[np.uint8]
    compid: NDArray[np.uint8]
    kind: NDArray[np.str_]  # one of KINDS
    text: NDArray[np.str_]  # mode name, "ARMED" / "DISARMED", or the STATUSTEXT
    severity: NDArray[np.uint8]  # MAV_SEVERITY

    def __len__(self) -> int:
        return int(self.t_unix_s.shape[0])

    def take(self, index: NDArray[np.intp] | NDArray[np.bool_] | slice) -> Events:
        """The same table restricted to some rows."""
        return Events(**{f.name: getattr(self, f.name)[index] for f in fields(self)})

    def of(self, sysid: int, compid: int, kinds: tuple[str, ...] = KINDS) -> Events:
        """The rows of one sender (and of some kinds)."""
        return self.take(
            (self.sysid == sysid) & (self.compid == compid) & np.isin(self.kind, kinds)
        )

    def level(self) -> list[str]:
        """The severity names of the rows (``"NOTICE"``, ``"WARNING"``, ...)."""
        return [SEVERITY_NAMES[s] if s < len(SEVERITY_NAMES) else "DEBUG" for s in self.severity]


def empty_events() -> Events:
    """An events table without rows."""
    return Events(
        np.empty(0),
        np.empty(0),
        np.empty(0, np.uint8),
        np.empty(0, np.uint8),
        np.empty(0, "<U6"),
        np.empty(0, "<U1"),
        np.empty(0, np.uint8),
    )


# --------------------------------------------------------------------------------------------
# Mode names


@functools.lru_cache(maxsize=1024)
def mode_name(autopilot: int, mav_type: int, base_mode: int, custom_mode: int) -> str:
    """The flight mode of one HEARTBEAT, named by pymavlink's mode tables.

    Parameters
    ----------
    autopilot, mav_type, base_mode, custom_mode
        The HEARTBEAT fields (MAV_AUTOPILOT, MAV_TYPE, MAV_MODE_FLAG bits, the autopilot's
        own mode number).

    Returns
    -------
    str
        E.g. ``"AUTO"`` (ArduPlane 10), ``"LOITER"`` (ArduCopter 5), ``"MISSION"`` (PX4 main 4,
        sub 4); ``Mode(<n>)`` for a number the table lacks (see the module docstring).
    """
    if autopilot == mavlink.MAV_AUTOPILOT_PX4:
        name = mavutil.interpret_px4_mode(base_mode, custom_mode)
        if name == "UNKNOWN":
            return f"Mode({custom_mode})"
        return name
    if autopilot != mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA:
        return f"Mode({custom_mode})"
    if not base_mode & _CUSTOM:
        return f"Mode(0x{base_mode:08x})"
    table = mavutil.mode_mapping_bynumber(mav_type) or {}
    return table.get(custom_mode, f"Mode({custom_mode})")


def mode_names(heartbeat: Columns) -> NDArray[np.str_]:
    """The mode name of every row of HEARTBEAT SI columns (one lookup per distinct mode)."""
    keys = np.stack(
        [np.asarray(heartbeat[k], dtype=np.int64) for k in ("autopilot", "type", "base_mode")]
        + [np.asarray(heartbeat["custom_mode"], dtype=np.int64)],
        axis=-1,
    )
    if len(keys) == 0:
        return np.empty(0, "<U1")
    unique, inverse = np.unique(keys, axis=0, return_inverse=True)
    names = np.array([mode_name(*(int(v) for v in row)) for row in unique])
    return names[inverse.reshape(-1)]


def is_autopilot(heartbeat: Columns) -> NDArray[np.bool_]:
    """Rows of HEARTBEAT SI columns sent by an autopilot: not ``MAV_AUTOPILOT_INVALID`` and not
    ``MAV_TYPE_GCS`` (some ground stations say ``ARDUPILOTMEGA``)."""
    return (np.asarray(heartbeat["autopilot"]) != mavlink.MAV_AUTOPILOT_INVALID) & (
        np.asarray(heartbeat["type"]) != mavlink.MAV_TYPE_GCS
    )


# --------------------------------------------------------------------------------------------
# The boot clock of events


def _order(cols: Columns) -> F64:
    """The position of rows in the log: ``file_order`` where the decoder gave it, else time."""
    if "file_order" in cols:
        return np.asarray(cols["file_order"], dtype=np.float64)
    return np.asarray(cols["t_unix_s"], dtype=np.float64)


def boot_clock(
    si: Mapping[str, Columns], sysid: int, compid: int, t_unix_s: F64, order: F64
) -> F64:
    """Boot-clock time [s] of moments of one sender, from its messages that carry it.

    ``t_unix_s`` and ``order`` (positions in the log, see ``file_order``) of the moments. The
    reference is the sender's ATTITUDE (the rows the tables are aligned on), else every message
    of it with a boot clock. The time is the boot time of the last reference before plus the
    wall time since (at least 0), at most the boot time of the next one if that is of the same
    boot; NaN where there is none within :data:`BOOT_CLOCK_REACH_S` (module docstring).
    """
    t_unix_s = np.asarray(t_unix_s, dtype=np.float64)
    out = np.full(t_unix_s.shape, np.nan)
    ref_order, ref_unix, ref_boot = [], [], []
    att = si.get("ATTITUDE")
    own = att is not None and bool(
        ((np.asarray(att["sysid"]) == sysid) & (np.asarray(att["compid"]) == compid)).any()
    )
    for cols in [att] if own else si.values():
        if "t_boot_s" not in cols or len(cols["t_boot_s"]) == 0:
            continue
        m = (
            (np.asarray(cols["sysid"]) == sysid)
            & (np.asarray(cols["compid"]) == compid)
            & np.isfinite(cols["t_boot_s"])
        )
        if m.any():
            ref_order.append(_order(cols)[m])
            ref_unix.append(np.asarray(cols["t_unix_s"], dtype=np.float64)[m])
            ref_boot.append(np.asarray(cols["t_boot_s"], dtype=np.float64)[m])
    if not ref_order or t_unix_s.size == 0:
        return out
    r_order = np.concatenate(ref_order)
    sort = np.argsort(r_order, kind="stable")
    r_order = r_order[sort]
    r_unix, r_boot = np.concatenate(ref_unix)[sort], np.concatenate(ref_boot)[sort]
    n = len(r_order)
    after = np.searchsorted(r_order, order, side="right")  # first reference after the moment
    before = after - 1
    has_before, has_after = before >= 0, after < n
    b, a = np.clip(before, 0, n - 1), np.clip(after, 0, n - 1)
    with np.errstate(invalid="ignore"):
        from_before = r_boot[b] + np.maximum(t_unix_s - r_unix[b], 0.0)
        same_boot = has_after & (r_boot[a] >= r_boot[b])
        from_before = np.where(same_boot, np.minimum(from_before, r_boot[a]), from_before)
        from_after = r_boot[a] - np.maximum(r_unix[a] - t_unix_s, 0.0)
        near_before = has_before & (np.abs(t_unix_s - r_unix[b]) <= BOOT_CLOCK_REACH_S)
        near_after = has_after & (np.abs(r_unix[a] - t_unix_s) <= BOOT_CLOCK_REACH_S)
    out = np.where(near_before, from_before, np.where(near_after, from_after, np.nan))
    return np.where(out >= 0.0, out, np.nan)


# --------------------------------------------------------------------------------------------
# Events


@dataclass
class _Rows:
    t_unix_s: list[F64]
    t_boot_s: list[F64]
    order: list[F64]
    sysid: list[np.ndarray]
    compid: list[np.ndarray]
    kind: list[np.ndarray]
    text: list[np.ndarray]
    severity: list[np.ndarray]

    def add(self, cols: Columns, rows: np.ndarray, kind, text, severity) -> None:
        n = len(rows)
        self.t_unix_s.append(np.asarray(cols["t_unix_s"], dtype=np.float64)[rows])
        self.t_boot_s.append(np.asarray(cols["t_boot_s"], dtype=np.float64)[rows])
        self.order.append(_order(cols)[rows])
        self.sysid.append(np.asarray(cols["sysid"], dtype=np.uint8)[rows])
        self.compid.append(np.asarray(cols["compid"], dtype=np.uint8)[rows])
        self.kind.append(np.broadcast_to(np.asarray(kind, dtype="<U6"), (n,)))
        self.text.append(np.asarray(text, dtype=str).reshape(-1))
        self.severity.append(np.broadcast_to(np.asarray(severity, dtype=np.uint8), (n,)))


def _sender_runs(cols: Columns, keep: NDArray[np.bool_]) -> tuple[NDArray[np.intp], np.ndarray]:
    """Rows ``keep`` grouped by sender, each group in log order: (row index, sender key)."""
    rows = np.flatnonzero(keep)
    key = (
        np.asarray(cols["sysid"], np.int64)[rows] * 256 + np.asarray(cols["compid"], np.int64)[rows]
    )
    sort = np.lexsort((_order(cols)[rows], key))
    return rows[sort], key[sort]


def _changes(values: np.ndarray, key: np.ndarray) -> NDArray[np.bool_]:
    """Rows whose value differs from the previous row of the same sender (or that start one)."""
    first = np.ones(len(values), bool)
    if len(values) > 1:
        first[1:] = (key[1:] != key[:-1]) | (values[1:] != values[:-1])
    return first


def _heartbeat_events(hb: Columns, out: _Rows) -> None:
    rows, key = _sender_runs(hb, is_autopilot(hb))
    if rows.size == 0:
        return
    names = mode_names(
        {k: np.asarray(hb[k])[rows] for k in ("autopilot", "type", "base_mode", "custom_mode")}
    )
    changed = _changes(names, key)
    out.add(hb, rows[changed], "mode", names[changed], NOTICE)
    armed = (np.asarray(hb["base_mode"])[rows] & _ARMED) != 0
    toggled = _changes(armed, key)
    starts = np.ones(len(key), bool)
    starts[1:] = key[1:] != key[:-1]
    toggled &= ~starts | armed  # at a sender's first heartbeat only "arm", and only if armed
    arm = toggled & armed
    disarm = toggled & ~armed
    out.add(hb, rows[arm], "arm", np.full(int(arm.sum()), "ARMED"), NOTICE)
    out.add(hb, rows[disarm], "disarm", np.full(int(disarm.sum()), "DISARMED"), NOTICE)


def _statustext_events(st: Columns, out: _Rows) -> None:
    """One row per STATUSTEXT; chunks (``id`` != 0) joined, at the first chunk's time."""
    n = len(st["t_unix_s"])
    text = np.asarray(st["text"], dtype=str)
    severity = np.asarray(st["severity"], dtype=np.uint8)
    ids = np.asarray(st["id"], dtype=np.int64) if "id" in st else np.zeros(n, np.int64)
    seq = (
        np.asarray(st["chunk_seq"], dtype=np.int64) if "chunk_seq" in st else np.zeros(n, np.int64)
    )
    single = ids == 0
    out.add(st, np.flatnonzero(single), "text", text[single], severity[single])
    if single.all():
        return
    rows, key = _sender_runs(st, ~single)
    key = key * 65536 + ids[rows]
    # Rows sharing (sender, id) are one message while chunk_seq counts up from 0 in log order.
    order = np.lexsort((_order(st)[rows], key))
    rows, key = rows[order], key[order]
    s = seq[rows]
    start = np.ones(len(rows), bool)
    start[1:] = (key[1:] != key[:-1]) | (s[1:] != s[:-1] + 1)
    joined = ["".join(parts) for parts in np.split(text[rows], np.flatnonzero(start)[1:])]
    first = rows[start]
    out.add(st, first, "text", np.array(joined, dtype=str), severity[first])


def flight_events(si: Mapping[str, Columns]) -> Events:
    """The events table of a log's SI columns (see the module docstring).

    Parameters
    ----------
    si
        Message name -> SI columns; HEARTBEAT needs ``custom_mode``, ``base_mode``, ``type``,
        ``autopilot``; STATUSTEXT ``text`` and ``severity``. Either may be missing.

    Returns
    -------
    Events
        Every sender's events, ordered as in the log (``file_order``, else wall clock).
    """
    out = _Rows([], [], [], [], [], [], [], [])
    if "HEARTBEAT" in si and len(si["HEARTBEAT"]["t_unix_s"]):
        _heartbeat_events(si["HEARTBEAT"], out)
    if "STATUSTEXT" in si and len(si["STATUSTEXT"]["t_unix_s"]):
        _statustext_events(si["STATUSTEXT"], out)
    if not out.t_unix_s:
        return empty_events()
    order = np.concatenate(out.order)
    sort = np.argsort(order, kind="stable")
    ev = Events(
        t_unix_s=np.concatenate(out.t_unix_s)[sort],
        t_boot_s=np.concatenate(out.t_boot_s)[sort],
        sysid=np.concatenate(out.sysid)[sort],
        compid=np.concatenate(out.compid)[sort],
        kind=np.concatenate(out.kind)[sort],
        text=np.concatenate(out.text)[sort],
        severity=np.concatenate(out.severity)[sort],
    )
    order = order[sort]
    t_boot = ev.t_boot_s.copy()
    missing = ~np.isfinite(t_boot)
    senders = np.unique(np.stack([ev.sysid[missing], ev.compid[missing]], axis=-1), axis=0)
    for sysid, compid in senders.tolist():
        m = missing & (ev.sysid == sysid) & (ev.compid == compid)
        t_boot[m] = boot_clock(si, sysid, compid, ev.t_unix_s[m], order[m])
    return Events(**{**{f.name: getattr(ev, f.name) for f in fields(ev)}, "t_boot_s": t_boot})


# --------------------------------------------------------------------------------------------
# Per-sample lookups


def _state_at(
    events: Events, kinds: tuple[str, ...], sysid: int, compid: int, t_unix_s: F64
) -> NDArray[np.intp]:
    """Index into ``events`` of the last row of ``kinds`` at or before each time; -1 if none."""
    rows = np.flatnonzero(
        (events.sysid == sysid) & (events.compid == compid) & np.isin(events.kind, kinds)
    )
    t = events.t_unix_s[rows]
    sort = np.argsort(t, kind="stable")
    rows, t = rows[sort], t[sort]
    i = np.searchsorted(t, np.asarray(t_unix_s, dtype=np.float64), side="right") - 1
    if len(rows) == 0:
        return np.full(i.shape, -1, dtype=np.intp)
    return np.where(i >= 0, rows[np.clip(i, 0, None)], -1)


def mode_at(events: Events, sysid: int, compid: int, t_unix_s: F64) -> NDArray[np.str_]:
    """The flight mode of one autopilot at each wall-clock time [s]; ``""`` before the first.

    Vectorised (one search over the sender's mode rows), e.g. for a ``mode`` column of the
    attitude samples: ``mode_at(events, v.sysid, v.compid, aligned.t_unix_s)``.
    """
    i = _state_at(events, ("mode",), sysid, compid, t_unix_s)
    names = np.append(events.text, "")  # index -1 -> ""
    return names[i]


def armed_at(events: Events, sysid: int, compid: int, t_unix_s: F64) -> NDArray[np.bool_]:
    """Whether one autopilot was armed at each wall-clock time [s] (False before any heartbeat)."""
    i = _state_at(events, ("arm", "disarm"), sysid, compid, t_unix_s)
    kinds = np.append(events.kind, "")
    return kinds[i] == "arm"
