"""One log's work, run in a worker process (local pool or Dask): read, tabulate, commit.

:func:`process_log` never raises for a bad log: every failure becomes the log's error part with
a one-line reason, so the batch goes on. The tables it writes:

* row files: the ``mavframes export`` table of each vehicle
  (:func:`mavframes.sinks.export.to_table`, the same columns and values), with ``log_id`` and
  ``log_path`` in front; ``sysid`` and the UTC ``date`` of each row's wall clock are the Hive
  partition keys (in the folder names, not in the files), so ``rows/sysid=S/`` holds one
  aircraft and ``rows/*/date=D/`` one day;
* the flights part: one row per vehicle, :data:`FLIGHT_COLUMNS` (the statistics from
  :mod:`mavframes.flight_stats`, the log's identity and the decoder's damage counts);
* the error part: one row, :data:`ERROR_COLUMNS`.
"""

from __future__ import annotations

import math
import os
import traceback
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import pyarrow as pa

from mavframes import __version__
from mavframes.fleet.store import Dataset, content_id, path_id
from mavframes.flight_stats import STAT_COLUMNS, stat_values, vehicle_stats

if TYPE_CHECKING:  # pragma: no cover
    from mavframes.config import Config

_ARROW = {str(t): t for t in (pa.int32(), pa.int64(), pa.float64(), pa.string(), pa.bool_())}
_ARROW["timestamp[us, tz=UTC]"] = pa.timestamp("us", tz="UTC")


def _stats(*names: str) -> list[tuple[str, pa.DataType, str]]:
    """The flights columns of these statistics (fields of
    :class:`~mavframes.flight_stats.VehicleStats`), as their definitions give them."""
    return [(c.name, _ARROW[c.arrow], c.doc) for n in names for c in STAT_COLUMNS[n]]


#: ``flights.parquet``: name, type, meaning. Null where a value is undefined (a statistic over no
#: rows, a wind "from" direction of a calm) or cannot be known yet (see README), never NaN. The
#: vehicle's statistics (:func:`_stats`) are defined with them, in :mod:`mavframes.flight_stats`.
FLIGHT_COLUMNS: tuple[tuple[str, pa.DataType, str], ...] = (
    ("log_id", pa.string(), "first 16 hex digits of the SHA-256 of the log's bytes"),
    ("log_path", pa.string(), "absolute path the log was read from"),
    ("log_bytes", pa.int64(), "size of the log [bytes]"),
    ("log_format", pa.string(), "format the log was read as (tlog, ...)"),
    ("mavframes_version", pa.string(), "version of mavframes that read it"),
    *_stats("sysid", "compid", "vehicle_type", "autopilot", "flies"),
    ("firmware", pa.string(), "firmware and version from the autopilot's messages (null: none)"),
    *_stats("start_unix_s", "duration_s"),
    ("airborne_s", pa.float64(), "time above 3 m over home [s] (null: no GLOBAL_POSITION_INT)"),
    ("distance_m", pa.float64(), "horizontal distance flown while airborne [m] (null: idem)"),
    *_stats(
        "rows", "wind_mean_n_mps", "wind_mean_e_mps", "wind_mean_speed_mps", "wind_mean_from_deg",
        "wind_max_mps", "wind_source",
    ),
    ("airspeed_scale", pa.float64(), "the wind filter's airspeed scale k, V_a = k TAS_reported"),
    ("airspeed_scale_sigma", pa.float64(), "1 sigma of k"),
    *_stats("airspeed_scale_samples"),
    ("airspeed_calibration", pa.string(), "what to do about k, one line as info prints it"),
    ("airspeed_param", pa.string(), "the parameter it calibrates: ARSPD_RATIO, ASPD_SCALE_1"),
    ("airspeed_param_old", pa.float64(), "its value in the log (PARAM_VALUE)"),
    ("airspeed_param_new", pa.float64(), "the value suggested (null: no change suggested)"),
    *_stats(
        "alpha_minus_aoa_deg", "beta_minus_ssa_deg", "airspeed_residual_mps",
        "wind_estimate_minus_autopilot_mps", "flags",
    ),
    ("records_kept", pa.int64(), "reader: intact records of known types (all senders)"),
    ("records_damaged", pa.int64(), "reader: records found but not kept (all senders)"),
    ("bad_crc", pa.int64(), "reader: records with a wrong checksum"),
    ("bad_flags", pa.int64(), "reader: MAVLink 2 frames with incompat flags it cannot honour"),
    ("unknown_id", pa.int64(), "reader: records of types it does not know"),
    ("bytes_skipped", pa.int64(), "reader: bytes between records that belong to none"),
    ("truncated_bytes", pa.int64(), "reader: bytes of a last record cut short"),
    (
        "sender_damaged",
        pa.int64(),
        "reader: damaged records whose header names this vehicle"
        " (null: the reader does not tell senders apart)",
    ),
    ("sender_lost", pa.int64(), "frames of this vehicle lost by sequence number (tlog)"),
    ("note", pa.string(), "why a log has no vehicle row, else null"),
)  # fmt: skip
_NAMES = [n for n, _, _ in FLIGHT_COLUMNS]
_STAT_NAMES = {c.name for columns in STAT_COLUMNS.values() for c in columns}
if len(set(_NAMES)) != len(_NAMES) or not _STAT_NAMES.issubset(_NAMES):
    raise ValueError("FLIGHT_COLUMNS must hold every statistic's columns, each column once")

FLIGHTS_SCHEMA = pa.schema([pa.field(n, t) for n, t, _ in FLIGHT_COLUMNS])

#: ``errors.parquet``: name, type, meaning.
ERROR_COLUMNS: tuple[tuple[str, pa.DataType, str], ...] = (
    ("log_id", pa.string(), "content id as in flights (path-...: the file could not be read)"),
    ("log_path", pa.string(), "absolute path"),
    ("log_bytes", pa.int64(), "size [bytes] (null: unknown)"),
    ("error", pa.string(), "exception class"),
    ("reason", pa.string(), "one line: why the log could not be read"),
    ("mavframes_version", pa.string(), "version of mavframes that tried"),
)

ERRORS_SCHEMA = pa.schema([pa.field(n, t) for n, t, _ in ERROR_COLUMNS])


@dataclass(frozen=True)
class Outcome:
    """What became of one log: ``status`` is ``done``, ``error`` or ``skipped`` (committed
    before)."""

    status: str
    path: str
    log_id: str | None = None
    size: int = 0
    mtime_ns: int = 0
    vehicles: int = 0
    rows: int = 0
    reason: str = ""


def one_line(e: BaseException) -> str:
    """The exception as one line (its message, else its class with where it was raised)."""
    text = " ".join(str(e).split())
    if text:
        return text
    tb = traceback.extract_tb(e.__traceback__)
    where = f" at {tb[-1].filename}:{tb[-1].lineno}" if tb else ""
    return f"{type(e).__name__}{where}"


def _flight_rows(flight, flags, log_id: str, path: str, size: int) -> pa.Table:
    from mavframes.calibration import airspeed_calibration, vehicle_params
    from mavframes.flight_story import flight_story

    dmg = flight.source.damage
    common = {
        "log_id": log_id, "log_path": path, "log_bytes": size, "log_format": flight.source.format,
        "mavframes_version": __version__, "records_kept": dmg.records_kept,
        "records_damaged": dmg.records_damaged, "bad_crc": dmg.total("bad_crc"),
        "bad_flags": dmg.total("bad_flags"), "unknown_id": dmg.total("unknown_id"),
        "bytes_skipped": dmg.bytes_skipped, "truncated_bytes": dmg.truncated_bytes,
    }  # fmt: skip
    by_sender = dmg.by_sender()
    lost = {(q.sysid, q.compid): q.lost for q in dmg.sequence}
    story = flight_story(
        flight.source, [(d.vehicle.sysid, d.vehicle.compid) for d in flight.vehicles]
    )
    air = {(v.sysid, v.compid): v for v in story.vehicles}  # none without GLOBAL_POSITION_INT
    common["firmware"] = story.firmware
    params = vehicle_params(flight.messages)
    rows = []
    for d in flight.vehicles:
        st = vehicle_stats(d, flags[d.vehicle.key])
        key = (st.sysid, st.compid)
        row = dict(common)
        if all(c.sysid is not None for c in dmg.counts):  # else the reader names no senders
            row["sender_damaged"] = sum(by_sender.get(key, {}).values())
        row["sender_lost"] = lost.get(key) if dmg.sequence else None
        if key in air:
            row.update(airborne_s=air[key].airborne_s, distance_m=air[key].distance_m)
        row.update(stat_values(st))
        cal = airspeed_calibration(d, params.get(key))
        if cal is not None:
            row.update(
                airspeed_scale=cal.scale, airspeed_scale_sigma=cal.scale_sigma,
                airspeed_calibration=cal.text, airspeed_param=cal.param,
                airspeed_param_old=cal.old_value, airspeed_param_new=cal.new_value,
            )  # fmt: skip
        rows.append(
            {k: None if isinstance(v, float) and math.isnan(v) else v for k, v in row.items()}
        )
    if not rows:
        rows.append({**common, "note": "no vehicle sent attitude messages: nothing to derive"})
    return pa.Table.from_pylist(rows, schema=FLIGHTS_SCHEMA)


def _row_files(flight, log_id: str, path: str) -> list[tuple[str, pa.Table]]:
    """``(path under rows/, table)`` per vehicle and UTC day of its rows."""
    from mavframes.sinks.export import to_table

    out = []
    for d, mode in zip(flight.vehicles, flight.modes(), strict=True):
        table = to_table([d], [mode])
        n = table.num_rows
        table = table.drop_columns(["sysid"])
        table = table.add_column(0, "log_path", pa.array([path] * n, pa.string()))
        table = table.add_column(0, "log_id", pa.array([log_id] * n, pa.string()))
        t = d.aligned.t_unix_s
        day = np.floor(t / 86400.0)
        name = f"{log_id}-c{d.vehicle.compid}.parquet"
        for value in np.unique(day):  # NaN sorts last and is unique once
            if np.isnan(value):
                sel, date = np.isnan(day), "__HIVE_DEFAULT_PARTITION__"
            else:
                sel = day == value
                date = str(np.datetime64(int(value), "D"))
            part = table if sel.all() else table.filter(pa.array(sel))
            out.append((f"sysid={d.vehicle.sysid}/date={date}/{name}", part))
            if np.isnan(value):
                break
    return out


def error_row(log_id: str, path: str, size: int | None, e: BaseException) -> pa.Table:
    row = {
        "log_id": log_id, "log_path": path, "log_bytes": size, "error": type(e).__name__,
        "reason": one_line(e), "mavframes_version": __version__,
    }  # fmt: skip
    return pa.Table.from_pylist([row], schema=ERRORS_SCHEMA)


def read_log(path: str, config: Config):
    """Read (any registered format), align, derive and check one log, as ``export`` does."""
    from mavframes.checks import check
    from mavframes.pipeline import read_log as read

    flight = read(path, config)
    flags = {d.vehicle.key: check(d, config.checks) for d in flight.vehicles}
    return flight, flags


def process_log(path: str, root: str, config: Config, retry_errors: bool = False) -> Outcome:
    """Read one log into the dataset at ``root`` unless it is committed already.

    Safe to run for the same content twice at once (both write the same files).
    """
    ds = Dataset(root)
    try:
        st = os.stat(path)
        log_id = content_id(path)
    except OSError as e:
        pid = path_id(path)
        ds.commit(pid, [], "error", error_row(pid, path, None, e))
        return Outcome("error", path, pid, reason=one_line(e))
    ds.part(path_id(path), "error").unlink(missing_ok=True)  # it can be read now
    size, mtime = st.st_size, st.st_mtime_ns
    done = ds.part(log_id, "flights").exists() or (
        not retry_errors and ds.part(log_id, "error").exists()
    )
    if done:
        return Outcome("skipped", path, log_id, size, mtime)
    try:
        flight, flags = read_log(path, config)
        rows = _row_files(flight, log_id, path)
        part = _flight_rows(flight, flags, log_id, path, size)
    except Exception as e:  # a bad log, or a bug: either way one line, and the batch goes on
        ds.commit(log_id, [], "error", error_row(log_id, path, size, e))
        return Outcome("error", path, log_id, size, mtime, reason=one_line(e))
    ds.commit(log_id, rows, "flights", part)
    n_rows = int(sum(len(d) for d in flight.vehicles))
    return Outcome("done", path, log_id, size, mtime, len(flight.vehicles), n_rows)
