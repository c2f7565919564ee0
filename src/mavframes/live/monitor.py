"""The live path: one message at a time -> per-vehicle rows of :class:`~mavframes.tables.Derived`.

Who is a vehicle is replay's rule (:func:`~mavframes.ingest.align.split_vehicles`), as far as a
live link can know it: a sender becomes one with its first ATTITUDE or its first HEARTBEAT that
is not a ground station's (type GCS), whichever comes first, if one of the ``max_vehicles``
places is free; it is of unknown type (``Vehicle(sysid, compid)``) until its HEARTBEAT names it.
A sender known only by its ATTITUDE that says it is a ground station is one from then on. What a
sender sends before it is a vehicle, and all a refused one sends, is counted and ignored.

Each message becomes 1-row SI columns (:mod:`mavframes.ingest.columns`) and joins its vehicle's
short history. An attitude sample waits until the messages that bracket it have arrived: it is
*ready* once every source it waits for (:data:`COVERING`, the candidates of the inputs marked
``live_waits`` in the input registry: the attitude quaternion and the ground velocity, i.e.
ATTITUDE_QUATERNION, LOCAL_POSITION_NED and GLOBAL_POSITION_INT) that the vehicle sends has sent a
sample at or after its boot time, or once it has waited ``max_wait_s`` (default :data:`MAX_WAIT_S`;
a source that is late or went quiet): such a row is *unbracketed*, it holds the latest sample
(counted in :attr:`LiveMonitor.unbracketed`, with the age of that sample at the row). A ready row is
aligned exactly as replay aligns it (:func:`~mavframes.ingest.align.align_vehicle`: linear between
neighbours on the boot clock, else the one within the staleness limit). Only data already received
is used, so the path is causal at the moment of emission; a source with nothing newer (the slow wind
and pressure messages, or one that stopped) is simply held - the latest value - and older than the
staleness limit it is NaN. :meth:`LiveMonitor.flush` emits what is pending at the end, holding what
it must.

Rows ready together are aligned and derived together: with ``batch_s > 0`` the monitor lets
ready rows gather until the oldest has waited that long (by the messages' arrival times, at
most :data:`BATCH_ROWS` rows), which costs about what one row costs; the sinks still log every
row on its own. No row waits longer than ``max_wait_s`` after its arrival (``batch_s`` is at
most that): the caller's loop calls :meth:`LiveMonitor.tick` on a timer, so a row is emitted in
time even when no further message of its vehicle arrives.
Rows are derived with the causal, online wind estimate (replay smooths it instead).

The flight's story comes out beside the rows (:meth:`LiveMonitor.take_events`): each
vehicle's HEARTBEATs and STATUSTEXTs go through :class:`~mavframes.ingest.story.StoryTracker`,
the rules replay's :func:`~mavframes.ingest.story.flight_events` runs, and an event gets its
boot time by the same rule (:func:`~mavframes.ingest.story.boot_from_references`) from the
vehicle's ATTITUDE samples around it, in order of arrival: it waits for the next one (at most
:data:`~mavframes.tables.BOOT_CLOCK_REACH_S` of receive time). A vehicle's events are
limited to :data:`EVENT_BURST` at once and :data:`EVENT_RATE_HZ` after that (a flooding
sender), messages and mode changes apart (a flood of one does not hide the other); the others
are counted (:attr:`LiveMonitor.events_not_shown`), and a warning in the story says how many,
at most once every :data:`FLOOD_NOTE_S` and at the end.
"""

from __future__ import annotations

import dataclasses
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from mavframes.config import Config
from mavframes.derive import DeriveConfig, derive, online_estimate, online_estimator
from mavframes.frames import wind_filter as wf
from mavframes.frames.wind_filter import WindFilterEstimate
from mavframes.ingest import inputs
from mavframes.ingest.align import align_vehicle, local_origin
from mavframes.ingest.columns import Columns, boot_time_s, raw_from_messages
from mavframes.ingest.inputs import to_si
from mavframes.ingest.story import StoryTracker, boot_from_references
from mavframes.ingest.vehicles import MAV_TYPE_GCS, MAX_VEHICLES, identify
from mavframes.tables import (
    BOOT_CLOCK_REACH_S,
    Derived,
    Events,
    Vehicle,
    concat_rows,
    events_of_rows,
)

#: Samples of each source kept per vehicle: enough to bracket every pending attitude sample.
HISTORY = 8
#: Default wait before pending rows are emitted together [s] (0: each row as soon as it can),
#: and the most rows one batch holds (so the history always brackets them).
BATCH_S = 0.2
BATCH_ROWS = 8


#: The sources an attitude sample waits for (what changes fastest and matters most: the
#: candidates of the inputs that ``live_waits``), and how long it waits at most [s] for a
#: source that went quiet.
def covering(entries: tuple[inputs.Input, ...] = inputs.INPUTS) -> frozenset[str]:
    """The messages an attitude sample waits for: the candidates of the ``live_waits`` inputs."""
    return frozenset(c.message for i in entries if i.live_waits for c in i.candidates)


COVERING: frozenset[str] = covering()
MAX_WAIT_S = 0.3
#: How long a vehicle that sends neither HEARTBEAT nor ATTITUDE keeps its place [s] (of
#: :data:`~mavframes.ingest.vehicles.MAX_VEHICLES` handled at once).
VEHICLE_TTL_S = 30.0
#: Events of one vehicle: at most this many at once, then this many a second, for its messages
#: and, apart, for its mode and arming changes (the rest are counted, not shown); ATTITUDE
#: samples kept to give events their boot time.
EVENT_BURST = 100
EVENT_RATE_HZ = 10.0
EVENT_REFERENCES = 32
#: A chunked STATUSTEXT whose last chunk has not come this long after its first [s] is shown
#: as it stands.
CHUNKS_WAIT_S = 2.0
#: The line that says how many of a flood's events were not shown: MAV_SEVERITY (WARNING),
#: and at most one per this many seconds [s, receive clock].
FLOOD_SEVERITY = 4
FLOOD_NOTE_S = 1.0


class _History:
    """The latest messages of one source; their SI columns are made when asked, then cached."""

    def __init__(self, mtype: str) -> None:
        self.mtype = mtype
        self.rows: deque[tuple[float, int, Any]] = deque(maxlen=HISTORY)  # (t_recv, seq, msg)
        self._stacked: Columns | None = None
        self.last_boot_s = -np.inf  # boot time of the newest message (-inf without a boot clock)

    def append(self, t_recv_unix_s: float, seq: int, msg: Any) -> None:
        self.rows.append((t_recv_unix_s, seq, msg))
        self._stacked = None
        t = boot_time_s(msg)
        if t == t:  # not NaN
            self.last_boot_s = t

    def stacked(self) -> Columns:
        if self._stacked is None:
            t, seq, msgs = zip(*self.rows, strict=True)
            self._stacked = to_si(self.mtype, raw_from_messages(msgs, t, seq))
        return self._stacked


@dataclass
class _Budget:
    """A token bucket of events (:data:`EVENT_BURST`, :data:`EVENT_RATE_HZ`) and its count of
    the events it did not let through."""

    tokens: float = EVENT_BURST
    tokens_s: float = -np.inf  # receive time the budget was last topped up
    not_shown: int = 0  # events over the budget since the last line that said so
    noted_s: float = -np.inf  # receive time of that line


#: Which budget an event kind draws on.
_BUDGET_OF = {"mode": "modes", "arm": "modes", "disarm": "modes", "text": "messages"}


@dataclass
class _VehicleState:
    vehicle: Vehicle
    history: dict[str, _History] = field(default_factory=dict)
    pending: list[Columns] = field(default_factory=list)  # attitude samples not yet emitted
    segment: int = 0
    origin: tuple[float, float, float] | None = None
    estimator: wf.OnlineWindFilter | None = None
    #: (arrival, t_recv_unix_s, t_boot_s) of the latest ATTITUDE samples: the events' clock
    references: deque[tuple[float, float, float]] = field(
        default_factory=lambda: deque(maxlen=EVENT_REFERENCES)
    )
    #: events waiting for the next ATTITUDE: (arrival, t_recv_unix_s, kind, text, severity)
    events: list[tuple[float, float, str, str, int]] = field(default_factory=list)
    #: the event budgets (see EVENT_BURST): messages, and mode and arming changes
    budgets: dict[str, _Budget] = field(
        default_factory=lambda: {"messages": _Budget(), "modes": _Budget()}
    )
    chunks_since_s: float = np.inf  # receive time of the oldest open STATUSTEXT chunk


class LiveMonitor:
    """Feeds on ``(t_recv_unix_s, pymavlink message)``; returns rows as they become ready."""

    def __init__(
        self,
        config: Config,
        derive_config: DeriveConfig,
        names: Callable[[int, int], tuple[str, str]],
        batch_s: float = BATCH_S,
        max_vehicles: int = MAX_VEHICLES,
        max_wait_s: float = MAX_WAIT_S,
        vehicle_ttl_s: float = VEHICLE_TTL_S,
    ) -> None:
        self.config = config
        self.max_vehicles = int(max_vehicles)
        self.vehicle_ttl_s = float(vehicle_ttl_s)
        #: Messages of senders that are not (yet) vehicles: neither ATTITUDE nor HEARTBEAT
        #: heard, or ``max_vehicles`` already present (their ATTITUDEs and heartbeats too).
        self.ignored_messages = 0
        self.refused_vehicles: set[tuple[int, int]] = set()
        self.expired_vehicles = 0
        self._last_heard: dict[tuple[int, int], float] = {}
        self.dcfg = dataclasses.replace(derive_config, workers=1, estimate_centred=False)
        self.names = names
        #: the longest a row waits after its arrival [s], and the batch (never longer)
        self.max_wait_s = max(float(max_wait_s), 0.0)
        self.batch_s = min(float(batch_s), self.max_wait_s)
        #: rows emitted at ``max_wait_s`` before every velocity source bracketed them (they hold
        #: the latest sample), and the oldest such held sample at its row [s, boot clock]
        self.unbracketed = 0
        self.unbracketed_age_max_s = 0.0
        self.vehicles: dict[tuple[int, int], _VehicleState] = {}
        self.ground_stations: set[tuple[int, int]] = set()
        self.seq = 0
        #: messages of the types rows are made of, their senders, and the ATTITUDEs that made
        #: no row: of ground stations, of senders refused for room (see :meth:`why_no_rows`)
        self.received = 0
        self.senders: set[tuple[int, int]] = set()
        self.attitudes_ignored = {"ground station": 0, "refused": 0}
        self.story = StoryTracker()
        #: events of flooding vehicles over their budget (see EVENT_BURST), in all
        self.events_not_shown = 0
        self._events_out: list[tuple[int, int, float, float, str, str, int]] = []

    def feed(self, t_recv_unix_s: float, msg: Any) -> list[Derived]:
        """Take one message; the rows it completes (often none, one table when a batch is due)."""
        mtype = msg.get_type()
        if mtype not in inputs.BY_NAME:
            return []
        self.received += 1
        key = (msg.get_srcSystem(), msg.get_srcComponent())
        self.senders.add(key)
        if mtype == "HEARTBEAT":
            return self._heartbeat(key, msg, t_recv_unix_s)
        if key in self.ground_stations:
            self.attitudes_ignored["ground station"] += mtype == "ATTITUDE"
            return []
        state = self.vehicles.get(key)
        out: list[Derived] = []
        if state is None:  # a vehicle exists once it sends ATTITUDE or its HEARTBEAT
            if mtype == "ATTITUDE":
                out, state = self._admit(key, t_recv_unix_s)
                self.attitudes_ignored["refused"] += state is None
            if state is None:
                self.ignored_messages += 1
                return out
        self.seq += 1
        if mtype == "ATTITUDE":
            self._last_heard[key] = t_recv_unix_s
            row = to_si(mtype, raw_from_messages([msg], [t_recv_unix_s], [self.seq]))
            if state.pending and row["t_boot_s"][0] < state.pending[-1]["t_boot_s"][0]:
                out += self._emit(state, len(state.pending))  # a reboot: the old boot ends
                state.history.clear()
                state.segment += 1
                state.origin = None
            state.pending.append(row)
            state.references.append((self.seq, t_recv_unix_s, float(row["t_boot_s"][0])))
            if state.events:
                self._place_events(state)
        else:
            state.history.setdefault(mtype, _History(mtype)).append(t_recv_unix_s, self.seq, msg)
            if mtype not in COVERING:
                if mtype == "STATUSTEXT":
                    self._statustext(state, msg, t_recv_unix_s)
                return out
        return out + self._due(state, t_recv_unix_s)

    def tick(self, now_unix_s: float, key: tuple[int, int] | None = None) -> list[Derived]:
        """The rows due by ``now_unix_s`` [s, on the clock of :meth:`feed`'s arrival times],
        whether or not a message arrived: call it on a timer. ``key``: of that vehicle only."""
        if key is not None:
            state = self.vehicles.get(key)
            return self._due(state, now_unix_s) if state is not None else []
        out: list[Derived] = []
        for state in list(self.vehicles.values()):
            out += self._due(state, now_unix_s)
        return out

    def _due(self, state: _VehicleState, now_s: float) -> list[Derived]:
        """Emit the ready rows of ``state`` if the batch is due (see the module doc)."""
        if not state.pending:
            return []
        ready, ages = self._ready(state, now_s)
        waited = now_s - float(state.pending[0]["t_unix_s"][0])
        if not ready or (waited < self.batch_s and ready < BATCH_ROWS):
            return []
        if ages:
            self.unbracketed += len(ages)
            self.unbracketed_age_max_s = float(np.nanmax([self.unbracketed_age_max_s, *ages]))
        return self._emit(state, ready)

    def _ready(self, state: _VehicleState, now_s: float) -> tuple[int, list[float]]:
        """How many of the oldest pending attitude samples are ready (see the module doc), and
        for each unbracketed one the age of the oldest latest sample it holds [s]."""
        covers = [h.last_boot_s for name, h in state.history.items() if name in COVERING]
        ready, ages = 0, []
        for row in state.pending:
            t_boot = float(row["t_boot_s"][0])
            if all(c >= t_boot for c in covers):
                ready += 1
            elif now_s - float(row["t_unix_s"][0]) >= self.max_wait_s:
                ready += 1
                latest = [c for c in covers if np.isfinite(c)]
                ages.append(t_boot - min(latest) if latest else np.nan)
            else:
                break
        return ready, ages

    def why_no_rows(self) -> str:
        """What arrived and why no row came of it (for a run that derived nothing)."""
        if not self.received:
            return "no message rows are made of arrived: nothing to derive"
        gcs, refused = self.attitudes_ignored["ground station"], self.attitudes_ignored["refused"]
        why = []
        if gcs:
            why.append(f"{gcs} ATTITUDE of ground stations ignored")
        if refused:
            why.append(
                f"{refused} ATTITUDE of senders refused (--max-vehicles {self.max_vehicles})"
            )
        n = len(self.senders)
        return (
            f"{self.received} messages from {n} sender{'s' if n != 1 else ''},"
            f" {', '.join(why) or 'none an ATTITUDE'}: nothing to derive"
        )

    def flush(self) -> list[Derived]:
        """Emit every pending attitude sample (at the end of a run)."""
        out: list[Derived] = []
        for state in self.vehicles.values():
            if state.pending:
                out += self._emit(state, len(state.pending))
            self._add_events(state, self.story.flush(state.vehicle.sysid, state.vehicle.compid))
            self._end_flood(state)
            self._place_events(state, final=True)
        return out

    def _end_flood(self, state: _VehicleState) -> None:
        """At the end: the lines that say how many events were not shown, if any were not."""
        for group, budget in state.budgets.items():
            if budget.not_shown:
                note = self._flood_note(budget, group)
                state.events.append((self.seq + 0.5, budget.tokens_s, "text", *note))

    def _state(self, key: tuple[int, int]) -> _VehicleState:
        state = _VehicleState(Vehicle(*key), estimator=online_estimator(self.dcfg))
        self.vehicles[key] = state
        return state

    def _heartbeat(self, key: tuple[int, int], msg: Any, t_recv_unix_s: float) -> list[Derived]:
        out: list[Derived] = []
        if msg.type == MAV_TYPE_GCS:
            state = self.vehicles.get(key)
            if state is not None and state.vehicle.mav_type is not None:
                # a vehicle's own id claiming to be a ground station (spoofed, or a GCS set to
                # the vehicle's id): the vehicle and what it has sent stay; the claim is counted
                self.ignored_messages += 1
                return out
            if state is not None:  # known by its ATTITUDE only: a ground station after all
                self.attitudes_ignored["ground station"] += len(state.pending)
                del self.vehicles[key]
                self._last_heard.pop(key, None)
                self.story.forget(*key)
            self.ground_stations.add(key)
            return out
        self.ground_stations.discard(key)  # a sender that now says it is a vehicle
        state = self.vehicles.get(key)
        if state is None:
            out, state = self._admit(key, t_recv_unix_s)
            if state is None:
                self.ignored_messages += 1
                return out
        self._last_heard[key] = t_recv_unix_s
        if state.vehicle.mav_type != msg.type or state.vehicle.autopilot != msg.autopilot:
            state.vehicle = identify(key[0], key[1], msg.type, msg.autopilot, self.names)
        when = (self.seq + 0.5, t_recv_unix_s)  # after the message before it, before the next
        self._add_events(
            state,
            self.story.heartbeat(
                when, key[0], key[1], msg.autopilot, msg.type, msg.base_mode, msg.custom_mode
            ),
        )
        self._age_events(state, t_recv_unix_s)
        return out

    def _admit(
        self, key: tuple[int, int], t_recv_unix_s: float
    ) -> tuple[list[Derived], _VehicleState | None]:
        """Make a new sender a vehicle if there is room (after forgetting the silent ones):
        the rows the expired ones leave, and its state (None: refused)."""
        out = self._expire(t_recv_unix_s)
        if len(self.vehicles) >= self.max_vehicles:
            self.refused_vehicles.add(key)
            return out, None
        self.refused_vehicles.discard(key)
        self._last_heard[key] = t_recv_unix_s
        return out, self._state(key)

    def _expire(self, now_unix_s: float) -> list[Derived]:
        """Forget vehicles that sent neither HEARTBEAT nor ATTITUDE for ``vehicle_ttl_s``."""
        out: list[Derived] = []
        horizon = now_unix_s - self.vehicle_ttl_s
        for key in [k for k, t in self._last_heard.items() if t < horizon]:
            state = self.vehicles.pop(key, None)
            del self._last_heard[key]
            if state is not None:
                if state.pending:
                    out += self._emit(state, len(state.pending))
                self._add_events(state, self.story.flush(*key))
                self._end_flood(state)
                self._place_events(state, final=True)
                self.story.forget(*key)
                self.expired_vehicles += 1
        return out

    # -- the flight's story ----------------------------------------------------------------

    def _statustext(self, state: _VehicleState, msg: Any, t_recv_unix_s: float) -> None:
        v, chunked = state.vehicle, getattr(msg, "id", 0)
        found = self.story.statustext(
            (self.seq, t_recv_unix_s), v.sysid, v.compid, msg.text, msg.severity,
            chunked, getattr(msg, "chunk_seq", 0),
        )  # fmt: skip
        if chunked:  # when the sender's open chunked messages began, if it has any
            is_open = self.story.has_open(v.sysid, v.compid)
            if not is_open:
                state.chunks_since_s = np.inf
            elif state.chunks_since_s == np.inf:
                state.chunks_since_s = t_recv_unix_s
        self._add_events(state, found)
        self._age_events(state, t_recv_unix_s)

    def _add_events(self, state: _VehicleState, found: list) -> None:
        """Queue the tracker's events, within the vehicle's budgets, for their boot time."""
        for (arrival, t_unix), kind, text, severity in found:
            group = _BUDGET_OF[kind]
            b = state.budgets[group]
            if t_unix > b.tokens_s:
                gained = (t_unix - b.tokens_s) * EVENT_RATE_HZ
                b.tokens, b.tokens_s = min(EVENT_BURST, b.tokens + gained), t_unix
            if b.not_shown and t_unix - b.noted_s >= FLOOD_NOTE_S:
                state.events.append((arrival - 0.25, t_unix, "text", *self._flood_note(b, group)))
            if b.tokens < 1.0:
                b.not_shown += 1
                self.events_not_shown += 1
                continue
            b.tokens -= 1.0
            state.events.append((arrival, t_unix, kind, text, severity))

    @staticmethod
    def _flood_note(b: _Budget, group: str) -> tuple[str, int]:
        """The line that says how many events were not shown since the last such line."""
        n, b.not_shown, b.noted_s = b.not_shown, 0, b.tokens_s
        what = "messages" if group == "messages" else "mode and arming changes"
        text = f"{n} {what} not shown (more than {EVENT_BURST} at once, {EVENT_RATE_HZ:g} a second)"
        return text, FLOOD_SEVERITY

    def _age_events(self, state: _VehicleState, now_s: float) -> None:
        """Close chunked messages left open too long; place events whose next ATTITUDE did
        not come within reach."""
        if now_s - state.chunks_since_s > CHUNKS_WAIT_S:
            state.chunks_since_s = np.inf
            self._add_events(state, self.story.flush(state.vehicle.sysid, state.vehicle.compid))
        if state.events and now_s - state.events[0][1] > BOOT_CLOCK_REACH_S:
            self._place_events(state, final=True)

    def _place_events(self, state: _VehicleState, final: bool = False) -> None:
        """Give the waiting events after the latest ATTITUDE (all, when ``final``) their boot
        time and hand them out."""
        refs = state.references
        last = refs[-1][0] if refs else -np.inf
        ready = [e for e in state.events if final or e[0] < last]
        if not ready:
            return
        state.events = [e for e in state.events if not (final or e[0] < last)]
        r = np.asarray(refs, dtype=np.float64).reshape(-1, 3)
        t_boot = boot_from_references(
            r[:, 0], r[:, 1], r[:, 2],
            np.array([e[1] for e in ready]), np.array([e[0] for e in ready]),
        )  # fmt: skip
        v = state.vehicle
        for (_, t_unix, kind, text, severity), boot in zip(ready, t_boot.tolist(), strict=True):
            self._events_out.append((v.sysid, v.compid, t_unix, boot, kind, text, severity))

    @property
    def has_events(self) -> bool:
        """Whether :meth:`take_events` has events to give."""
        return bool(self._events_out)

    def take_events(self) -> Events:
        """The events placed since the last call (modes, arming, STATUSTEXT; see the module
        docstring), in the order they were placed."""
        out, self._events_out = self._events_out, []
        return events_of_rows(out)

    def _emit(self, state: _VehicleState, n: int) -> list[Derived]:
        """Align and derive the ``n`` oldest pending attitude samples as one table."""
        rows, state.pending = state.pending[:n], state.pending[n:]
        att = rows[0] if n == 1 else {k: np.concatenate([r[k] for r in rows]) for k in rows[0]}
        msgs = {"ATTITUDE": att}
        msgs.update({name: h.stacked() for name, h in state.history.items() if h.rows})
        if state.origin is None:  # the first fix fixes the local frame for the whole boot
            state.origin = local_origin(msgs.get("GLOBAL_POSITION_INT"))
        aligned = align_vehicle(
            state.vehicle,
            msgs,
            stale_s=self.config.align.stale_s,
            wind_source=self.config.align.wind_source,
            origin=state.origin,
            segment_offset=state.segment,
        )

        def estimate(a, tas: np.ndarray) -> WindFilterEstimate:
            return self._estimate(state, a, tas)

        return [derive(aligned, self.dcfg, wind_estimate=estimate)]

    def _estimate(self, state: _VehicleState, aligned, tas: np.ndarray) -> WindFilterEstimate:
        """The online (causal) wind estimate of the rows, in order."""
        return online_estimate(state.estimator, aligned, tas)


def collect(rows: list[Derived]) -> list[Derived]:
    """Per-vehicle tables from live rows (in arrival order), e.g. for the export."""
    by_vehicle: dict[tuple[int, int], list[Derived]] = {}
    for r in rows:
        by_vehicle.setdefault((r.vehicle.sysid, r.vehicle.compid), []).append(r)
    return [concat_rows(v) for v in by_vehicle.values()]
