"""The story of one flight, as ``info`` tells it: when, which firmware, modes, arming, messages,
time in the air and distance flown.

Everything comes from a log's SI columns (:class:`~mavframes.ingest.logs.sources.SourceLog`, any
format) and the events of :func:`mavframes.ingest.story.flight_events`; nothing here depends on
the format. Times are on the log's clock (:attr:`~mavframes.ingest.logs.sources.SourceLog.clock`:
the wall clock ``t_unix_s``, or the boot clock ``t_boot_s`` in a log without one) and given in
seconds from the log's start (:attr:`~mavframes.ingest.logs.sources.SourceLog.t_first_s`).

* Start date and time: the log's first record, in UTC (``"2015-07-05 00:26:43 UTC"``; ``None``
  when the log has no wall clock: its times are then seconds since boot).
* Firmware: the vehicle's AUTOPILOT_VERSION, decoded to the specification
  (:mod:`mavframes.ingest.firmware`: ``ArduSub 4.1.1-beta (66c674c1)``; a PX4 ULog's version
  info comes as one), else the first message naming a firmware and version
  (:data:`FIRMWARE_PATTERN`: ``ArduPlane V4.5.7 (1b2c3d4e)``, ``PX4 v1.14.0``, ...);
  ``firmware_source`` says which (``"AUTOPILOT_VERSION of 1:1"``, ``"STATUSTEXT of 1:1"``).
* Airborne: GLOBAL_POSITION_INT's height above home (``relative_alt``) above
  :data:`AIRBORNE_HEIGHT_M`, between consecutive fixes of one vehicle no more than
  :data:`MAX_FIX_GAP_S` apart; the airborne time is the sum of those intervals and the distance
  flown the horizontal length of the track over them (flat-earth steps between fixes).
"""

from __future__ import annotations

import math
import re
from dataclasses import asdict, dataclass, field
from datetime import UTC, datetime

import numpy as np

from mavframes.frames.geodetic import EARTH_RADIUS_M
from mavframes.ingest import firmware as fw
from mavframes.ingest.logs.sources import PLAUSIBLE_UNIX_S, SourceLog
from mavframes.ingest.story import flight_events
from mavframes.tables import SEVERITY_NAMES, Events

#: Height above home [m] above which a vehicle counts as airborne.
AIRBORNE_HEIGHT_M = 3.0
#: Longest gap [s] between two position fixes that still counts as time in the air.
MAX_FIX_GAP_S = 5.0
#: An autopilot's message naming its firmware and version.
FIRMWARE_PATTERN = re.compile(
    r"\b(Ardu(?:Plane|Copter|Rover|Sub|Tracker|Blimp)|APM:\w+|PX4|MatrixPilot|INAV|Betaflight)"
    r"\s*:?\s*[vV]?(\d+\.\d+[\w.\-]*)(?:\s*\(([0-9a-fA-F]{6,})\))?"
)


@dataclass(frozen=True)
class Event:
    """One row of the story: seconds from the log's start, sender, kind, text, severity."""

    t_s: float
    sysid: int
    compid: int
    kind: str
    text: str
    severity: str


@dataclass(frozen=True)
class VehicleStory:
    """Time in the air and distance flown of one vehicle."""

    sysid: int
    compid: int
    airborne_s: float
    distance_m: float
    max_height_m: float


@dataclass
class FlightStory:
    """The story of one log (see the module docstring)."""

    start_utc: str | None
    duration_s: float
    firmware: str | None
    firmware_source: str | None = None  # the message (and sender) the firmware was read from
    modes: list[Event] = field(default_factory=list)
    arming: list[Event] = field(default_factory=list)
    messages: list[Event] = field(default_factory=list)
    vehicles: list[VehicleStory] = field(default_factory=list)

    def as_dict(self) -> dict:
        """Plain JSON-ready form."""
        return asdict(self)


def _rows(ev: Events, kinds: tuple[str, ...], t0: float, clock: str = "t_unix_s") -> list[Event]:
    sel = np.flatnonzero(np.isin(ev.kind, kinds))
    t = getattr(ev, clock)
    return [
        Event(
            t_s=float(t[i] - t0),
            sysid=int(ev.sysid[i]),
            compid=int(ev.compid[i]),
            kind=str(ev.kind[i]),
            text=str(ev.text[i]),
            severity=SEVERITY_NAMES[int(ev.severity[i])] if ev.severity[i] < 8 else "?",
        )
        for i in sel.tolist()
    ]


def firmware(messages: list[Event]) -> tuple[str, str] | None:
    """The first message's firmware and version (``"ArduPlane 4.5.7 (1b2c3d4e)"``) and where it
    was read (``"STATUSTEXT of 1:1"``), or None."""
    for m in messages:
        hit = FIRMWARE_PATTERN.search(m.text)
        if hit:
            name, version, git = hit.groups()
            text = f"{name} {version}" + (f" ({git})" if git else "")
            return text, f"STATUSTEXT of {m.sysid}:{m.compid}"
    return None


def _reported_firmware(
    source: SourceLog, vehicles: list[tuple[int, int]]
) -> tuple[str, str] | None:
    """The firmware in the log's AUTOPILOT_VERSION (decoded to the specification), if any."""
    av = source.messages.get("AUTOPILOT_VERSION")
    if av is None or not len(av["t_unix_s"]):
        return None
    found = fw.from_autopilot_version(av, source.messages.get("HEARTBEAT"), vehicles)
    if found is None:
        return None
    return found.text, f"{found.source} of {found.sysid}:{found.compid}"


def _made_from(source: SourceLog, where: str) -> str:
    """``where`` with the record the message was made from when it was not MAVLink's own
    (``"STATUSTEXT of 1:1 (DataFlash MSG)"``, a ULog's version info)."""
    made_from = source.provenance.get(where.split(" ", 1)[0], "")
    return f"{where} ({made_from})" if made_from and not made_from.startswith("MAVLink") else where


def airborne(gpi: dict, sysid: int, compid: int, clock: str = "t_unix_s") -> VehicleStory:
    """Time in the air, distance flown and highest height above home of one sender (timed on
    ``clock``, ``"t_unix_s"`` or ``"t_boot_s"``); the height is NaN without a fix."""
    sel = (gpi["sysid"] == sysid) & (gpi["compid"] == compid)
    t = np.asarray(gpi[clock], dtype=np.float64)[sel]
    lat = np.deg2rad(np.asarray(gpi["lat_deg"])[sel])
    lon = np.deg2rad(np.asarray(gpi["lon_deg"])[sel])
    h = np.asarray(gpi["alt_rel_m"], dtype=np.float64)[sel]
    fix = (lat != 0) | (lon != 0)  # 0, 0: no fix yet
    t, lat, lon, h = t[fix], lat[fix], lon[fix], h[fix]
    order = np.argsort(t, kind="stable")
    t, lat, lon, h = t[order], lat[order], lon[order], h[order]
    if len(t) < 2:
        return VehicleStory(sysid, compid, 0.0, 0.0, float(h.max()) if len(h) else math.nan)
    up = h > AIRBORNE_HEIGHT_M
    dt = np.diff(t)
    step = up[1:] & up[:-1] & (dt <= MAX_FIX_GAP_S)
    north = np.diff(lat) * EARTH_RADIUS_M
    east = np.diff(lon) * EARTH_RADIUS_M * np.cos(0.5 * (lat[1:] + lat[:-1]))
    return VehicleStory(
        sysid,
        compid,
        airborne_s=float(dt[step].sum()),
        distance_m=float(np.hypot(north, east)[step].sum()),
        max_height_m=float(h.max()),
    )


def flight_story(source: SourceLog, vehicles: list[tuple[int, int]]) -> FlightStory:
    """The story of a log read through the source interface, for the given vehicles."""
    ev = flight_events(source.messages)
    t0, clock = source.t_first_s, source.clock
    lo, hi = PLAUSIBLE_UNIX_S
    start = None
    if source.wall_clock and math.isfinite(t0) and lo <= t0 <= hi:
        start = datetime.fromtimestamp(t0, UTC).strftime("%Y-%m-%d %H:%M:%S UTC")
    messages = _rows(ev, ("text",), t0, clock)
    gpi = source.messages.get("GLOBAL_POSITION_INT")
    per = []
    if gpi is not None and len(gpi["t_unix_s"]):
        per = [airborne(gpi, s, c, clock) for s, c in vehicles]
    text, where = _reported_firmware(source, vehicles) or firmware(messages) or (None, None)
    if where is not None:
        where = _made_from(source, where)
    return FlightStory(
        start_utc=start,
        duration_s=float(source.duration_s),
        firmware=text,
        firmware_source=where,
        modes=_rows(ev, ("mode",), t0, clock),
        arming=_rows(ev, ("arm", "disarm"), t0, clock),
        messages=messages,
        vehicles=per,
    )
