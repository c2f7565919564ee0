"""The simulated autopilot: which message is due when, encoded with pymavlink, and how it answers.

Times: every message is sent at a whole millisecond of flight time ``t``; its ``time_boot_ms``
is ``boot_offset_ms + t`` and the wall clock it is logged at is ``start_unix_us + 1000
time_boot_ms``. A message at rate ``f`` is due at ``anchor + round(1000 k / f)`` ms (k = 0, 1,
...); each type has its own anchor (a few ms apart, in :data:`~mavframes.sim.messages.MESSAGES`
order) so the messages of one burst come out in a fixed order, as ArduPilot sends them.

Requests it honours, as ArduPilot does:

* REQUEST_DATA_STREAM: sets the rate of an ArduPlane stream group (or of all, for
  MAV_DATA_STREAM_ALL); ``start_stop = 0`` stops it;
* COMMAND_LONG MAV_CMD_SET_MESSAGE_INTERVAL: param1 the message id, param2 the interval [us]
  (-1 stops it, 0 restores the default rate), answered with COMMAND_ACK MAV_RESULT_ACCEPTED
  (MAV_RESULT_FAILED for a message it cannot send); other commands get MAV_RESULT_UNSUPPORTED.
"""

from __future__ import annotations

import math
from collections import Counter

import numpy as np
from numpy.typing import NDArray
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from mavframes.sim.config import SimConfig
from mavframes.sim.flight import Flight
from mavframes.sim.messages import (
    DEFAULT_RATES_HZ,
    MESSAGES,
    MESSAGES_BY_ID,
    STREAM_GROUPS,
    BuildContext,
    effective_rates,
)

_ORDER = {name: k for k, name in enumerate(MESSAGES)}


def due_times_ms(rate_hz: float, anchor_ms: int, t0_ms: int, t1_ms: int) -> NDArray[np.int64]:
    """Flight times [ms] in ``[t0_ms, t1_ms)`` when a message at ``rate_hz`` anchored at
    ``anchor_ms`` is due: ``anchor_ms + round(1000 k / rate_hz)``, k >= 0. Empty at rate 0."""
    if rate_hz <= 0 or t1_ms <= t0_ms:
        return np.zeros(0, dtype=np.int64)
    period = 1000.0 / rate_hz
    k0 = max(0, math.floor((t0_ms - anchor_ms) / period) - 1)
    k1 = max(0, math.ceil((t1_ms - anchor_ms) / period) + 1)
    t = anchor_ms + np.rint(np.arange(k0, k1 + 1) * period).astype(np.int64)
    return t[(t >= t0_ms) & (t < t1_ms)]


class Autopilot:
    """One simulated vehicle: its flight, message rates, MAVLink encoder and counters.

    ``records(t0_ms, t1_ms)`` gives the messages due in a window of flight time, packed in send
    order with the vehicle's own sequence numbers.
    """

    def __init__(self, config: SimConfig | None = None, extra_streams: bool = True):
        self.config = config if config is not None else SimConfig()
        self.flight = Flight(self.config)
        self.extra_streams = extra_streams
        self.mav = mavlink2.MAVLink(
            None, srcSystem=self.config.sysid, srcComponent=self.config.compid
        )
        self.default_rates = effective_rates(self.config.rates_hz, extra_streams)
        self.rates: dict[str, float] = dict(self.default_rates)
        self.anchors: dict[str, int] = {name: _ORDER[name] for name in MESSAGES}
        self.rng = np.random.default_rng(self.config.seed)
        self.sent: Counter[str] = Counter()
        self.gcs_heartbeats = 0
        self.gcs_sysid: int | None = None

    # -- sending ------------------------------------------------------------------------------
    def due(self, t0_ms: int, t1_ms: int) -> tuple[list[str], list[NDArray[np.int64]]]:
        """Messages due in flight time ``[t0_ms, t1_ms)``: their names and due times [ms]."""
        names, times = [], []
        for name, hz in self.rates.items():
            t = due_times_ms(hz, self.anchors[name], t0_ms, t1_ms)
            if t.size:
                names.append(name)
                times.append(t)
        return names, times

    def messages(self, t0_ms: int, t1_ms: int) -> tuple[NDArray[np.int64], list]:
        """Messages due in flight time ``[t0_ms, t1_ms)``, not yet packed: times [ms], messages.

        Sorted by time, then by the fixed send order (:data:`~mavframes.sim.messages.MESSAGES`).
        """
        names, times = self.due(t0_ms, t1_ms)
        if not names:
            return np.zeros(0, dtype=np.int64), []
        all_t = np.concatenate(times)
        truth = self.flight.truth(all_t / 1000.0)
        c = self.config
        msgs: list = []
        start = 0
        for name, t in zip(names, times, strict=True):
            n = t.size
            spec = MESSAGES[name]
            sub = truth.take(slice(start, start + n))
            ctx = BuildContext(c, c.boot_offset_ms + t, self.rng, len(self.flight.segments))
            msgs.extend(map(spec.msg_class, *spec.build(sub, ctx)))
            start += n
        order_key = np.concatenate(
            [
                np.full(t.size, _ORDER[name], dtype=np.int64)
                for name, t in zip(names, times, strict=True)
            ]
        )
        order = np.lexsort((order_key, all_t))
        return all_t[order], [msgs[i] for i in order.tolist()]

    def pack(self, msg) -> bytes:
        """Encode one message as the vehicle's next MAVLink 2 frame (and count it as sent)."""
        buf = msg.pack(self.mav)
        self.mav.seq = (self.mav.seq + 1) & 0xFF
        self.sent[msg.msgname] += 1
        return buf

    def wall_us(self, t_ms: NDArray[np.int64] | int) -> NDArray[np.int64] | int:
        """Wall clock [us since 1970] of flight time(s) ``t_ms``."""
        c = self.config
        return c.start_unix_us + (c.boot_offset_ms + t_ms) * 1000

    def records(
        self, t0_ms: int, t1_ms: int
    ) -> tuple[NDArray[np.int64], NDArray[np.int64], list[bytes]]:
        """Messages due in ``[t0_ms, t1_ms)`` packed in send order: flight times [ms],
        wall-clock times [us], frames."""
        t_ms, msgs = self.messages(t0_ms, t1_ms)
        return t_ms, self.wall_us(t_ms), [self.pack(m) for m in msgs]

    # -- answering ----------------------------------------------------------------------------
    def set_rate(self, name: str, rate_hz: float, now_ms: int) -> None:
        """Change one message's rate from flight time ``now_ms`` on (0 stops it)."""
        self.rates[name] = max(0.0, float(rate_hz))
        self.anchors[name] = int(now_ms) + 1

    def handle(self, msg, now_ms: int) -> list:
        """React to a message from a GCS at flight time ``now_ms``; returns messages to send back.

        Notes GCS heartbeats, honours REQUEST_DATA_STREAM and MAV_CMD_SET_MESSAGE_INTERVAL
        addressed to this vehicle (target system 0 or its sysid).
        """
        kind = msg.get_type()
        sysid = self.config.sysid
        if kind == "HEARTBEAT":
            if msg.type == mavlink2.MAV_TYPE_GCS:
                self.gcs_heartbeats += 1
                self.gcs_sysid = msg.get_srcSystem()
            return []
        if getattr(msg, "target_system", 0) not in (0, sysid):
            return []
        if kind == "REQUEST_DATA_STREAM":
            if msg.start_stop not in (0, 1):
                return []
            hz = float(msg.req_message_rate) if msg.start_stop == 1 else 0.0
            if msg.req_stream_id == mavlink2.MAV_DATA_STREAM_ALL:
                groups = list(STREAM_GROUPS.values())
            else:
                groups = [STREAM_GROUPS.get(msg.req_stream_id, ())]
            for names in groups:
                for name in names:
                    if name in self.rates or self.extra_streams:
                        self.set_rate(name, hz, now_ms)
            return []
        if kind == "COMMAND_LONG":
            if msg.command == mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL:
                result = self._set_message_interval(msg.param1, msg.param2, now_ms)
            else:
                result = mavlink2.MAV_RESULT_UNSUPPORTED
            return [
                mavlink2.MAVLink_command_ack_message(
                    msg.command, result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent()
                )
            ]
        return []

    def _set_message_interval(self, msg_id: float, interval_us: float, now_ms: int) -> int:
        spec = MESSAGES_BY_ID.get(int(msg_id)) if math.isfinite(msg_id) else None
        if spec is None or not math.isfinite(interval_us):
            return mavlink2.MAV_RESULT_FAILED
        if interval_us < 0:
            hz = 0.0
        elif interval_us == 0:
            hz = self.default_rates.get(spec.name, DEFAULT_RATES_HZ.get(spec.name, 0.0))
        else:
            hz = 1e6 / interval_us
        self.set_rate(spec.name, hz, now_ms)
        return mavlink2.MAV_RESULT_ACCEPTED
