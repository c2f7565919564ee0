"""Asking an autopilot for the messages mavframes needs, at the rates the caller configured.

Two ways, both sent, because autopilots differ in which they honour:

* ArduPilot's stream groups, ``REQUEST_DATA_STREAM`` (one rate in whole Hz per group);
* the standard ``COMMAND_LONG(MAV_CMD_SET_MESSAGE_INTERVAL)``: param1 = message id,
  param2 = interval in microseconds (per message, exact).

The groups come first: ArduPilot's ``GCS_MAVLINK::handle_request_data_stream``
(``libraries/GCS_MAVLink/GCS_Common.cpp``) stores the group rate and then calls
``initialise_message_intervals_for_stream``, resetting the interval of every message of the group,
so the per-message intervals sent afterwards are the ones that stay.

Rates are ``{message name: Hz}``. A rate of 0 means "not requested"; negative, NaN or infinite
rates are refused.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType, ModuleType
from typing import Any

from mavframes.ingest import inputs
from mavframes.ingest.stream_groups import ARDUPLANE_STREAM_GROUP_OF

#: The rates [Hz] asked for by default (the input registry's; the config layer reads this).
DEFAULT_STREAM_RATES_HZ: Mapping[str, float] = MappingProxyType(dict(inputs.DEFAULT_RATES_HZ))

#: ArduPilot stream group (``MAV_DATA_STREAM_<group>``) of each message it sends in one: the
#: table of :mod:`mavframes.ingest.stream_groups`.
ARDUPILOT_STREAM_GROUP: Mapping[str, str] = ARDUPLANE_STREAM_GROUP_OF

_US_PER_S = 1_000_000.0
_UINT16_MAX = 65535


@dataclass(frozen=True)
class StreamPlan:
    """What to ask for, computed once from the configured rates.

    ``groups``: ``(MAV_DATA_STREAM id, rate in whole Hz)``, the fastest member's rate rounded up;
    ``intervals``: ``(message id, interval in us)`` for every requested message.
    """

    groups: tuple[tuple[int, int], ...]
    intervals: tuple[tuple[int, float], ...]
    names: frozenset[str]
    set_message_interval: int  # MAV_CMD_SET_MESSAGE_INTERVAL of the dialect


class FrozenRates(dict):
    """A read-only ``{message name: Hz}``; a ``dict``, so ``dataclasses.asdict`` and pickle work."""

    def _read_only(self, *args: object, **kwargs: object) -> None:
        raise TypeError("stream rates are read-only; make a new LinkConfig instead")

    __setitem__ = __delitem__ = __ior__ = _read_only  # type: ignore[assignment]
    clear = pop = popitem = setdefault = update = _read_only  # type: ignore[assignment]

    def __reduce__(self) -> tuple[type, tuple[dict[str, float]]]:
        return (type(self), (dict(self),))


def normalise_rates(rates_hz: Mapping[str, float], dialect: ModuleType) -> FrozenRates:
    """Upper-case names checked against the dialect, rates checked as finite and >= 0 [Hz]."""
    out: dict[str, float] = {}
    for name, rate in rates_hz.items():
        key = str(name).strip().upper()
        if not hasattr(dialect, f"MAVLINK_MSG_ID_{key}"):
            raise ValueError(
                f"stream rate for unknown message {name!r} (not in dialect {dialect.__name__})"
            )
        try:
            hz = float(rate)
        except (TypeError, ValueError):
            raise ValueError(f"stream rate of {key} is not a number: {rate!r}") from None
        if not math.isfinite(hz) or hz < 0.0:
            raise ValueError(f"stream rate of {key} must be a finite number >= 0 Hz, got {rate!r}")
        out[key] = hz
    return FrozenRates(out)


def plan_requests(rates_hz: Mapping[str, float], dialect: ModuleType) -> StreamPlan:
    """The group and interval requests for normalised ``rates_hz`` (see :func:`normalise_rates`)."""
    group_hz: dict[int, float] = {}
    intervals: list[tuple[int, float]] = []
    for name, hz in rates_hz.items():
        if hz <= 0.0:
            continue
        intervals.append((int(getattr(dialect, f"MAVLINK_MSG_ID_{name}")), _US_PER_S / hz))
        group = ARDUPILOT_STREAM_GROUP.get(name)
        if group is not None:
            stream_id = int(getattr(dialect, f"MAV_DATA_STREAM_{group}"))
            group_hz[stream_id] = max(group_hz.get(stream_id, 0.0), hz)
    groups = tuple(
        (sid, min(_UINT16_MAX, max(1, math.ceil(hz)))) for sid, hz in sorted(group_hz.items())
    )
    names = frozenset(n for n, hz in rates_hz.items() if hz > 0.0)
    return StreamPlan(
        groups=groups,
        intervals=tuple(intervals),
        names=names,
        set_message_interval=int(dialect.MAV_CMD_SET_MESSAGE_INTERVAL),
    )


def request_messages(
    mav: Any, plan: StreamPlan, target_system: int, target_component: int
) -> list[Any]:
    """The pymavlink messages (built by the parser ``mav``) carrying ``plan`` to one autopilot.

    REQUEST_DATA_STREAM messages first, then one SET_MESSAGE_INTERVAL command per message.
    """
    msgs = [
        mav.request_data_stream_encode(target_system, target_component, sid, hz, 1)
        for sid, hz in plan.groups
    ]
    command = plan.set_message_interval
    for msg_id, interval_us in plan.intervals:
        # param7 = 0: the reply goes to the address of the requester.
        msgs.append(
            mav.command_long_encode(
                target_system,
                target_component,
                command,
                0,
                float(msg_id),
                float(interval_us),
                0.0,
                0.0,
                0.0,
                0.0,
                0.0,
            )
        )
    return msgs
