"""The replay pipeline, one way: read (any format) -> SI columns -> align -> derive.

:func:`read_log` is what ``replay``, ``export`` and ``info`` share: it reads a log of any
registered format through :func:`mavframes.ingest.logs.sources.read_source`, then aligns and
derives; sinks receive its :class:`Flight` and only present it.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mavframes.config import Config
from mavframes.derive import derive
from mavframes.ingest.align import align
from mavframes.ingest.columns import Columns
from mavframes.ingest.dialect import load_dialect
from mavframes.ingest.logs.sources import SourceLog, read_source
from mavframes.ingest.story import flight_events, mode_at
from mavframes.tables import Derived, Events


@dataclass
class Flight:
    """Everything read from one log: per-vehicle derived tables and what the reader gave."""

    path: Path
    source: SourceLog  # the reader's SI columns, damage and provenance
    vehicles: list[Derived]

    @property
    def messages(self) -> dict[str, Columns]:
        """SI columns of every message type read, all senders."""
        return self.source.messages

    @functools.cached_property
    def events(self) -> Events:
        """Modes, arming and messages: :func:`~mavframes.ingest.story.flight_events`."""
        return flight_events(self.source.messages)

    def modes(self) -> list[np.ndarray]:
        """The flight mode at every attitude sample of each vehicle (``""`` before the first)."""
        return [
            mode_at(self.events, d.vehicle.sysid, d.vehicle.compid, d.aligned.t_unix_s)
            for d in self.vehicles
        ]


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


def read_log(
    path: str | Path,
    config: Config | None = None,
    start_s: float | None = None,
    end_s: float | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> Flight:
    """Read (any registered format, by content), align and derive one log.

    ``start_s`` / ``end_s`` cut it to seconds from the log's start. Raises
    :class:`~mavframes.ingest.logs.sources.SourceError` for a file that cannot be read.
    """
    config = config or Config()
    log = read_source(path, config.link.dialect, start_s=start_s, end_s=end_s, progress=progress)
    aligned = align(
        log.messages,
        names=enum_names(config.link.dialect),
        stale_s=config.align.stale_s,
        wind_source=config.align.wind_source,
    )
    return Flight(Path(path), log, [derive(a, config.derive) for a in aligned])
