"""The live path: one message at a time -> per-vehicle rows of :class:`~mavframes.tables.Derived`.

Each message becomes 1-row SI columns (:mod:`mavframes.ingest.columns`) and joins its vehicle's
short history. A vehicle's attitude sample is emitted when the **next** attitude sample arrives
(one attitude period of latency, 40 ms at 25 Hz): by then the velocity, wind and pressure
messages of the same autopilot cycle have arrived too, and the row is aligned exactly as replay
aligns it (:func:`~mavframes.ingest.align.align_vehicle`: linear between neighbours on the boot
clock, else the one within the staleness limit). Only data already received is used, so the
path is causal at the moment of emission; a source with nothing newer is simply held, and older
than the staleness limit it is NaN. :meth:`LiveMonitor.flush` emits what is pending at the end.

Rows are derived with the causal, online wind estimate (replay centres its window instead).
"""

from __future__ import annotations

import dataclasses
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from mavframes import frames
from mavframes.config import Config
from mavframes.derive import DeriveConfig, airspeed_kind, derive, online_estimator, true_airspeed
from mavframes.frames import wind_estimate as we
from mavframes.ingest.align import MAV_TYPE_GCS, NON_FLYING_TYPES, align_vehicle
from mavframes.ingest.columns import CONVERTERS, Columns, raw_from_message, to_si
from mavframes.tables import Derived, Vehicle, concat_rows

#: Samples of each source kept per vehicle: enough to bracket an attitude sample.
HISTORY = 4


@dataclass
class _VehicleState:
    vehicle: Vehicle
    history: dict[str, deque[Columns]] = field(default_factory=dict)
    pending: Columns | None = None  # the attitude sample waiting for its successor
    segment: int = 0
    origin: tuple[float, float, float] | None = None
    estimator: we.OnlineWindEstimator | None = None


def _stack(rows: deque[Columns]) -> Columns:
    if len(rows) == 1:
        return rows[0]
    return {k: np.concatenate([r[k] for r in rows]) for k in rows[0]}


class LiveMonitor:
    """Feeds on ``(t_recv_unix_s, pymavlink message)``; returns rows as they become ready."""

    def __init__(
        self,
        config: Config,
        derive_config: DeriveConfig,
        names: Callable[[int, int], tuple[str, str]],
    ) -> None:
        self.config = config
        self.dcfg = dataclasses.replace(derive_config, workers=1, estimate_centred=False)
        self.names = names
        self.vehicles: dict[tuple[int, int], _VehicleState] = {}
        self.ground_stations: set[tuple[int, int]] = set()
        self.seq = 0
        self.received = 0

    def feed(self, t_recv_unix_s: float, msg: Any) -> list[Derived]:
        """Take one message; the rows it completes (usually 0 or 1)."""
        mtype = msg.get_type()
        if mtype not in CONVERTERS:
            return []
        self.received += 1
        key = (msg.get_srcSystem(), msg.get_srcComponent())
        if key in self.ground_stations:
            return []
        if mtype == "HEARTBEAT":
            return self._heartbeat(key, msg)
        self.seq += 1
        row = to_si(mtype, raw_from_message(msg, t_recv_unix_s, self.seq))
        state = self.vehicles.get(key)
        if mtype != "ATTITUDE":
            if state is None:  # a sender is a vehicle once it sends attitude
                state = self._state(key)
            state.history.setdefault(mtype, deque(maxlen=HISTORY)).append(row)
            return []
        state = state or self._state(key)
        out: list[Derived] = []
        if state.pending is not None:
            if row["t_boot_s"][0] < state.pending["t_boot_s"][0]:  # a reboot
                out += self._emit(state)
                state.history.clear()
                state.segment += 1
                state.origin = None
            else:
                out += self._emit(state)
        state.pending = row
        return out

    def flush(self) -> list[Derived]:
        """Emit every pending attitude sample (at the end of a run)."""
        out: list[Derived] = []
        for state in self.vehicles.values():
            if state.pending is not None:
                out += self._emit(state)
        return out

    def _state(self, key: tuple[int, int]) -> _VehicleState:
        state = _VehicleState(Vehicle(*key), estimator=online_estimator(self.dcfg))
        self.vehicles[key] = state
        return state

    def _heartbeat(self, key: tuple[int, int], msg: Any) -> list[Derived]:
        if msg.type == MAV_TYPE_GCS:
            self.ground_stations.add(key)
            self.vehicles.pop(key, None)
            return []
        state = self.vehicles.get(key) or self._state(key)
        if state.vehicle.mav_type != msg.type or state.vehicle.autopilot != msg.autopilot:
            type_name, ap_name = self.names(msg.type, msg.autopilot)
            state.vehicle = Vehicle(
                key[0], key[1], msg.type, msg.autopilot, type_name, ap_name,
                flies=msg.type not in NON_FLYING_TYPES,
            )  # fmt: skip
        return []

    def _emit(self, state: _VehicleState) -> list[Derived]:
        att = state.pending
        state.pending = None
        msgs = {"ATTITUDE": att}
        msgs.update({name: _stack(rows) for name, rows in state.history.items() if rows})
        gpi = msgs.get("GLOBAL_POSITION_INT")
        if state.origin is None and gpi is not None:
            fixed = (gpi["lat_deg"] != 0) | (gpi["lon_deg"] != 0)
            if fixed.any():
                k = int(np.argmax(fixed))
                state.origin = (gpi["lat_deg"][k], gpi["lon_deg"][k], gpi["alt_amsl_m"][k])
        aligned = align_vehicle(
            state.vehicle,
            msgs,
            stale_s=self.config.align.stale_s,
            wind_source=self.config.align.wind_source,
            origin=state.origin,
        )
        aligned.segment[:] = state.segment
        est = None
        if state.vehicle.flies:
            tas = true_airspeed(aligned, airspeed_kind(aligned, self.dcfg))
            est = state.estimator.update(
                aligned.t_boot_s[0],
                aligned.v_ground_ned[0],
                tas[0],
                frames.rot_body_from_ned(aligned.roll[0], aligned.pitch[0], aligned.yaw[0]),
                alpha=np.deg2rad(self.dcfg.estimate_trim_alpha_deg),
            )
        return [derive(aligned, self.dcfg, wind_estimate=est)]


def collect(rows: list[Derived]) -> list[Derived]:
    """Per-vehicle tables from live rows (in arrival order), e.g. for the export."""
    by_vehicle: dict[tuple[int, int], list[Derived]] = {}
    for r in rows:
        by_vehicle.setdefault((r.vehicle.sysid, r.vehicle.compid), []).append(r)
    return [concat_rows(v) for v in by_vehicle.values()]
