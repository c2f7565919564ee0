"""The cross-check flags in the recording: warnings in the event log and markers on the plots.

Each :class:`~mavframes.tables.Flag` (spans of one kind close together are already one, see
:attr:`~mavframes.checks.CheckConfig.merge_gap_s`) becomes a ``WARN`` text entry at its start,
with its span on both clocks (:func:`span_clocks`) and its detail, in the vehicle's event log,
and two markers (start, end) on the plot it concerns, ``/plots/<plot>/<vehicle>/flags/<KIND>``,
drawn on the value of that plot's series at those times (the plot and the value are the kind's
entry, :data:`~mavframes.tables.FLAG_KIND_ENTRIES`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
import rerun as rr

from mavframes.sinks.rerun_rows import ns_from_s
from mavframes.sinks.rerun_scene import PLOTS, TIMELINE_BOOT, TIMELINE_LOG, paths
from mavframes.tables import FLAG_KIND, Derived, Flag

FLAG_RGB = (255, 80, 80)


def flag_path(kind: str, vehicle_key: str) -> str:
    """Entity of one kind of flag's markers for one vehicle."""
    return f"{PLOTS}/{FLAG_KIND[kind].plot}/{vehicle_key}/flags/{kind}"


def span_clocks(d: Derived, f: Flag) -> str:
    """A flag's span on both clocks: ``boot 28.8-35.6 s, log 10:02:31.2-10:02:38.0 UTC``."""
    a = d.aligned
    first, last = f.start_row, f.stop_row - 1
    parts = []
    if np.isfinite(a.t_boot_s[first]) and np.isfinite(a.t_boot_s[last]):
        parts.append(f"boot {a.t_boot_s[first]:.1f}-{a.t_boot_s[last]:.1f} s")

    def utc(t: float) -> str:
        return str(np.datetime64(int(round(t * 1e3)), "ms")).split("T")[1][:10]

    parts.append(f"log {utc(a.t_unix_s[first])}-{utc(a.t_unix_s[last])} UTC")
    return ", ".join(parts)


def _set_times(rec: rr.RecordingStream, d: Derived, row: int) -> None:
    a = d.aligned
    rec.set_time(TIMELINE_LOG, timestamp=np.datetime64(int(ns_from_s(a.t_unix_s[row])), "ns"))
    if np.isfinite(a.t_boot_s[row]):
        rec.set_time(TIMELINE_BOOT, duration=np.timedelta64(int(ns_from_s(a.t_boot_s[row])), "ns"))
    else:
        rec.disable_timeline(TIMELINE_BOOT)


def log_flags(
    rec: rr.RecordingStream, derived: Sequence[Derived], flags: Mapping[str, Sequence[Flag]]
) -> int:
    """Log every vehicle's flags; returns how many were logged."""
    n = 0
    for d in derived:
        key = d.vehicle.key
        vehicle_flags = flags.get(key, ())
        for kind in sorted({f.kind for f in vehicle_flags}):
            rec.log(
                flag_path(kind, key),
                rr.SeriesPoints(
                    colors=[FLAG_RGB],
                    names=[f"{key} {kind}"],
                    markers=["cross"],
                    marker_sizes=[6.0],
                ),
                static=True,
            )
        for f in vehicle_flags:
            y = FLAG_KIND[f.kind].value(d)
            for row in (f.start_row, f.stop_row - 1):
                _set_times(rec, d, row)
                v = float(y[row]) if np.isfinite(y[row]) else 0.0
                rec.log(flag_path(f.kind, key), rr.Scalars(v))
            _set_times(rec, d, f.start_row)
            rec.log(
                paths(d.vehicle).events,
                rr.TextLog(
                    f"{key}: {f.kind} for {f.duration_s:.1f} s ({span_clocks(d, f)}): {f.detail}",
                    level=rr.TextLogLevel.WARN,
                ),
            )
            n += 1
    rec.reset_time()
    return n
