"""The flight's story: flight modes, arming and the autopilot's messages as one events table.

Input is a log's SI columns (message name -> :data:`~mavframes.ingest.columns.Columns`, as
:func:`~mavframes.ingest.inputs.to_si` gives them): ``HEARTBEAT`` (``type``, ``autopilot``,
``base_mode``, ``custom_mode``) and ``STATUSTEXT`` (``text``, ``severity``, ``id``,
``chunk_seq``). Output is an :class:`~mavframes.tables.Events` table, one row per event, in the
order the log has them:

* ``mode``: the flight mode of an autopilot changed (or was first seen); ``text`` is its name;
* ``arm`` / ``disarm``: ``MAV_MODE_FLAG_SAFETY_ARMED`` of ``base_mode`` changed (an autopilot
  already armed at its first heartbeat gives an ``arm`` there);
* ``text``: a STATUSTEXT, its chunks (``id`` != 0) joined into one line: chunks of one sender
  and ``id`` join while ``chunk_seq`` counts up by one, until a chunk shorter than the 50-char
  field (it held a NUL: MAVLink's last chunk); the line has its first chunk's time.

The rules live in one place, :class:`StoryTracker`, which takes one message at a time:
:func:`flight_events` runs a whole log through it (the heartbeats that change something and
every STATUSTEXT, in log order), and the live monitor feeds it as messages arrive.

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
clock within :data:`~mavframes.tables.BOOT_CLOCK_REACH_S` of the event (the rule is
:func:`boot_from_references`, which the live path applies to the ATTITUDE samples around an
event as they arrive). A format whose events carry a boot
clock (e.g. DataFlash's ``TimeUS``) keeps its own.

Mode, arm and disarm rows have severity :data:`~mavframes.tables.SEVERITY_NOTICE` (5, "normal but
significant"); text rows the severity the autopilot sent (``MAV_SEVERITY``, 0 emergency .. 7 debug).
"""

from __future__ import annotations

import functools
from collections.abc import Mapping
from dataclasses import dataclass, field, fields

import numpy as np
from numpy.typing import NDArray
from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink  # the decoder's; common's superset

from mavframes.ingest.columns import Columns
from mavframes.ingest.vehicles import is_autopilot
from mavframes.tables import (
    BOOT_CLOCK_REACH_S,
    SEVERITY_NOTICE,
    Events,
    empty_events,
)

F64 = NDArray[np.float64]

_ARMED = mavlink.MAV_MODE_FLAG_SAFETY_ARMED
_CUSTOM = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED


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
    return boot_from_references(
        r_order[sort],
        np.concatenate(ref_unix)[sort],
        np.concatenate(ref_boot)[sort],
        t_unix_s,
        np.asarray(order, dtype=np.float64),
    )


def boot_from_references(
    ref_order: F64, ref_unix_s: F64, ref_boot_s: F64, t_unix_s: F64, order: F64
) -> F64:
    """The boot-clock rule of events (module docstring), from a sender's reference messages.

    Parameters
    ----------
    ref_order, ref_unix_s, ref_boot_s
        ``(M,)`` the references (messages with a boot clock), sorted by ``ref_order``: their
        position in the log (or arrival count, live), wall clock [s since 1970], boot clock [s].
    t_unix_s, order
        ``(N,)`` wall clock [s] and position of the moments.

    Returns
    -------
    ndarray
        ``(N,)`` boot clock [s]: the last reference before plus the wall time since (at least
        0), at most the next reference's if that is of the same boot; from the next one alone
        when none before is within :data:`BOOT_CLOCK_REACH_S`; NaN when neither is.
    """
    r_order, r_unix, r_boot = ref_order, ref_unix_s, ref_boot_s
    t_unix_s = np.asarray(t_unix_s, dtype=np.float64)
    n = len(r_order)
    if n == 0:
        return np.full(t_unix_s.shape, np.nan)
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


#: Characters in one STATUSTEXT chunk (``text`` is ``char[50]``, from the dialect): a chunk
#: shorter than that held a NUL, which ends a chunked message (MAVLink's STATUSTEXT ``chunk_seq``).
CHUNK_CHARS: int = mavlink.MAVLink_statustext_message.array_lengths[
    mavlink.MAVLink_statustext_message.ordered_fieldnames.index("text")
]
#: Chunked STATUSTEXT messages one sender may have open at once (distinct ``id``); one more
#: closes its oldest as it stands.
OPEN_MESSAGES = 4

#: One event as :class:`StoryTracker` gives it: ``(when, kind, text, severity)``; ``when`` is
#: whatever the caller passed with the message that began it (a row, an arrival count).
Event = tuple[object, str, str, int]


@dataclass
class _Open:
    """A chunked STATUSTEXT being joined: its first chunk's ``when`` and severity."""

    when: object
    severity: int
    parts: list[str]
    next_seq: int


@dataclass
class _Sender:
    mode: str | None = None  # the last mode name (None before the first heartbeat)
    armed: bool | None = None
    open: dict[int, _Open] = field(default_factory=dict)  # by STATUSTEXT id, oldest first


class StoryTracker:
    """The rules of the story (module docstring), one message at a time, per sender.

    :func:`flight_events` runs a whole log through it; the live monitor feeds it as messages
    arrive: the same rules either way. State per sender: its last mode and armed flag, and at
    most :data:`OPEN_MESSAGES` chunked messages of at most 256 chunks being joined.
    """

    def __init__(self) -> None:
        self._senders: dict[tuple[int, int], _Sender] = {}

    def _sender(self, sysid: int, compid: int) -> _Sender:
        s = self._senders.get((sysid, compid))
        if s is None:
            s = self._senders[(sysid, compid)] = _Sender()
        return s

    def heartbeat(
        self,
        when: object,
        sysid: int,
        compid: int,
        autopilot: int,
        mav_type: int,
        base_mode: int,
        custom_mode: int,
    ) -> list[Event]:
        """The events of one HEARTBEAT: a mode change, then an arming or disarming (a sender
        already armed at its first heartbeat: ``arm`` there); none from a non-autopilot."""
        if not is_autopilot(autopilot, mav_type):
            return []
        s = self._sender(sysid, compid)
        out: list[Event] = []
        mode = mode_name(autopilot, mav_type, base_mode, custom_mode)
        if mode != s.mode:
            out.append((when, "mode", mode, SEVERITY_NOTICE))
            s.mode = mode
        armed = bool(base_mode & _ARMED)
        if armed != s.armed and (s.armed is not None or armed):
            out.append(
                (when, "arm", "ARMED", SEVERITY_NOTICE)
                if armed
                else (when, "disarm", "DISARMED", SEVERITY_NOTICE)
            )
        s.armed = armed
        return out

    def statustext(
        self,
        when: object,
        sysid: int,
        compid: int,
        text: str,
        severity: int,
        id: int,
        chunk_seq: int,
    ) -> list[Event]:
        """The messages one STATUSTEXT completes (MAVLink's chunking: ``id`` 0 is a whole
        message; chunks of one ``id`` join while ``chunk_seq`` counts up by one, until a chunk
        shorter than :data:`CHUNK_CHARS`; a break in the count starts a new message). A joined
        message has its first chunk's ``when`` and severity."""
        if id == 0:
            return [(when, "text", text, int(severity))]
        s = self._sender(sysid, compid)
        out: list[Event] = []
        m = s.open.get(id)
        if m is not None and chunk_seq == m.next_seq:
            m.parts.append(text)
            m.next_seq += 1
        else:
            if m is not None:
                out.append(self._close(s, id))
            elif len(s.open) >= OPEN_MESSAGES:
                out.append(self._close(s, next(iter(s.open))))
            m = s.open[id] = _Open(when, int(severity), [text], chunk_seq + 1)
        if len(text) < CHUNK_CHARS:
            out.append(self._close(s, id))
        return out

    @staticmethod
    def _close(s: _Sender, id: int) -> Event:
        m = s.open.pop(id)
        return (m.when, "text", "".join(m.parts), m.severity)

    def flush(self, sysid: int | None = None, compid: int | None = None) -> list[Event]:
        """Close the chunked messages still open (of one sender, or of all): the end of a log."""
        out: list[Event] = []
        for key, s in self._senders.items():
            if sysid is None or key == (sysid, compid):
                out += [self._close(s, id) for id in list(s.open)]
        return out

    def has_open(self, sysid: int, compid: int) -> bool:
        """Whether a sender has a chunked message being joined."""
        s = self._senders.get((sysid, compid))
        return s is not None and bool(s.open)

    def forget(self, sysid: int, compid: int) -> None:
        """Drop a sender's state (a vehicle that went away)."""
        self._senders.pop((sysid, compid), None)


def _log_order(cols: Columns) -> NDArray[np.intp]:
    return np.argsort(_order(cols), kind="stable")


def _changed_rows(hb: Columns) -> NDArray[np.intp]:
    """HEARTBEAT rows in log order that differ from their sender's previous one (a repeated
    heartbeat changes nothing, so only these need the tracker)."""
    rows = _log_order(hb)
    keys = np.stack(
        [np.asarray(hb[k], dtype=np.int64)[rows] for k in ("sysid", "compid")]
        + [np.asarray(hb[k], dtype=np.int64)[rows] for k in _HEARTBEAT_FIELDS],
        axis=-1,
    )
    sender = keys[:, 0] * 256 + keys[:, 1]
    by_sender = np.argsort(sender, kind="stable")
    k = keys[by_sender]
    change = np.ones(len(k), bool)
    change[1:] = (k[1:] != k[:-1]).any(axis=1)
    return np.sort(rows[by_sender[change]])


_HEARTBEAT_FIELDS = ("autopilot", "type", "base_mode", "custom_mode")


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
    tracker = StoryTracker()
    found: list[Event] = []  # when = (message name, row)
    hb = _lists(si, "HEARTBEAT", ("sysid", "compid", *_HEARTBEAT_FIELDS))
    st = _lists(si, "STATUSTEXT", ("sysid", "compid", "text", "severity", "id", "chunk_seq"))
    # In log order: the heartbeats that change something and every STATUSTEXT.
    queue: list[tuple[float, str, int]] = []
    if hb:
        order = _order(si["HEARTBEAT"])
        queue += [(float(order[r]), "HEARTBEAT", int(r)) for r in _changed_rows(si["HEARTBEAT"])]
    if st:
        order = _order(si["STATUSTEXT"])
        queue += [(float(order[r]), "STATUSTEXT", int(r)) for r in _log_order(si["STATUSTEXT"])]
    queue.sort(key=lambda q: q[0])
    for _, name, r in queue:
        if name == "HEARTBEAT":
            found += tracker.heartbeat((name, r), *(hb[k][r] for k in hb))
        else:
            found += tracker.statustext((name, r), *(st[k][r] for k in st))
    found += tracker.flush()
    if not found:
        return empty_events()
    where = [w for w, *_ in found]
    order = np.array([_order(si[n])[r] for n, r in where], dtype=np.float64)
    sort = np.argsort(order, kind="stable")

    def col(key: str, dtype) -> np.ndarray:
        return np.array([si[n][key][r] for n, r in where], dtype=dtype)[sort]

    ev = Events(
        t_unix_s=col("t_unix_s", np.float64),
        t_boot_s=col("t_boot_s", np.float64),
        sysid=col("sysid", np.uint8),
        compid=col("compid", np.uint8),
        kind=np.array([e[1] for e in found], dtype="<U6")[sort],
        text=np.array([e[2] for e in found], dtype=str)[sort],
        severity=np.array([e[3] for e in found], dtype=np.uint8)[sort],
    )
    order = order[sort]
    t_boot = ev.t_boot_s.copy()
    missing = ~np.isfinite(t_boot)
    senders = np.unique(np.stack([ev.sysid[missing], ev.compid[missing]], axis=-1), axis=0)
    for sysid, compid in senders.tolist():
        m = missing & (ev.sysid == sysid) & (ev.compid == compid)
        t_boot[m] = boot_clock(si, sysid, compid, ev.t_unix_s[m], order[m])
    return Events(**{**{f.name: getattr(ev, f.name) for f in fields(ev)}, "t_boot_s": t_boot})


def _lists(si: Mapping[str, Columns], name: str, keys: tuple[str, ...]) -> dict[str, list]:
    """Columns ``keys`` of message ``name`` as Python lists (``id`` and ``chunk_seq`` 0 when
    the log lacks them); empty when the log has no such message."""
    if name not in si or len(si[name]["t_unix_s"]) == 0:
        return {}
    cols = si[name]
    n = len(cols["t_unix_s"])
    return {k: np.asarray(cols[k] if k in cols else np.zeros(n, np.int64)).tolist() for k in keys}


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
