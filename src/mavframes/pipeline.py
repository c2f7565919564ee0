"""The replay pipeline, one way: decode -> SI columns -> align -> derive.

:func:`read_tlog` is what ``replay``, ``export`` and ``info`` share; sinks receive its
:class:`Flight` and only present it.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from mavframes.config import Config
from mavframes.derive import DeriveConfig, derive
from mavframes.ingest.align import align
from mavframes.ingest.columns import Columns, to_si
from mavframes.ingest.dialect import load_dialect, wanted_types
from mavframes.ingest.tlog import DecodeStats, decode_tlog
from mavframes.tables import Derived


@dataclass
class Flight:
    """Everything read from one log: per-vehicle derived tables and the decoder's counts."""

    path: Path
    stats: DecodeStats
    messages: dict[str, Columns]  # SI columns of every wanted type, all senders
    vehicles: list[Derived]


@functools.lru_cache(maxsize=8)
def enum_names(dialect: str) -> Callable[[int, int], tuple[str, str]]:
    """``names(mav_type, autopilot)`` -> ("FIXED_WING", "ARDUPILOTMEGA"), from the dialect."""
    enums = load_dialect(dialect).enums

    def name(enum: str, value: int) -> str:
        entry = enums[enum].get(value)
        return entry.name.removeprefix(enum + "_") if entry is not None else f"{enum}({value})"

    def names(mav_type: int, autopilot: int) -> tuple[str, str]:
        return name("MAV_TYPE", mav_type), name("MAV_AUTOPILOT", autopilot)

    return names


def derive_config(config: Config) -> DeriveConfig:
    """The derive settings of a :class:`Config`."""
    d = config.derive
    return DeriveConfig(
        min_airspeed_mps=d.min_airspeed_mps,
        min_groundspeed_mps=d.min_groundspeed_mps,
        airspeed_kind=d.airspeed_kind,
        wind_source=config.align.wind_source,
        estimate_window_s=d.estimate_window_s,
        estimate_trim_alpha_deg=d.estimate_trim_alpha_deg,
        estimate_min_heading_spread_deg=d.estimate_min_heading_spread_deg,
        estimate_hold_s=d.estimate_hold_s,
    )


def read_tlog(
    path: str | Path,
    config: Config | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> Flight:
    """Decode, align and derive a ``.tlog``; raises ``TlogError`` for a file that is not one."""
    config = config or Config()
    dialect = config.link.dialect
    log = decode_tlog(path, types=wanted_types(dialect), dialect=dialect, progress=progress)
    si = {name: to_si(name, cols) for name, cols in log.messages.items() if len(cols["t_unix_s"])}
    aligned = align(
        si,
        names=enum_names(dialect),
        stale_s=config.align.stale_s,
        wind_source=config.align.wind_source,
    )
    dcfg = derive_config(config)
    return Flight(Path(path), log.stats, si, [derive(a, dcfg) for a in aligned])
