"""The input registry: which messages mavframes reads, asks for, and aligns into which column.

:data:`MESSAGES` is every message type read, with its converter to SI columns (:func:`to_si`)
and the rate ``live`` asks for by default: decoding (``dialect.WANTED``), the conversion, the
stream requests (``link_requests.DEFAULT_STREAM_RATES_HZ``; the ArduPlane stream group of each
is :mod:`mavframes.ingest.stream_groups`) and the default settings come from it. :data:`INPUTS`
is every :class:`~mavframes.tables.Aligned` column ``align`` resamples at the attitude rows: its
candidate sources in order of preference (message and SI field, as :func:`to_si` names it, or a
formula of :mod:`mavframes.ingest.input_formulas`), how the preference is applied (the first
message sent, or row by row the first that is fresh), the interpolation, the staleness limit,
the :class:`~mavframes.tables.Undefined` flags of rows without it, and the
:class:`~mavframes.tables.Sources` field that records which messages fed it.
:func:`mavframes.ingest.align.align_vehicle` runs these entries and knows no message by name but
ATTITUDE (the rows).

Adding a message that feeds an aligned column: its converter in ``ingest/columns.py`` (the
units boundary), one :class:`Message` here naming it (:func:`to_si` runs it), and one
:class:`Candidate` in the :class:`Input` it feeds (a new column: a new :class:`Input` and its
field in :class:`~mavframes.tables.Aligned`).
A new velocity or wind source is one ``Candidate`` in :data:`INPUTS` (a wind message also gets
its entry in :data:`mavframes.tables.WIND_SOURCE_ENTRIES`).

No pymavlink import (the dialect, the link and the config read it).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Literal

import numpy as np

from mavframes.ingest import columns as si
from mavframes.ingest.columns import Columns, Converter
from mavframes.ingest.input_formulas import Formula, position_ned_from_fix, where_fixed
from mavframes.tables import WIND_SOURCE_CODE, Aligned, Sources, Undefined


@dataclass(frozen=True)
class Message:
    """A message type mavframes reads.

    ``convert``: its raw columns -> its SI columns (:mod:`mavframes.ingest.columns`).
    ``rate_hz``: what ``live`` asks for by default (``[link.stream_rates_hz]``); None: never
    asked for (sent on its own, or not a stream); 0: asked for only when configured.
    """

    name: str
    convert: Converter
    rate_hz: float | None = None
    why: str = ""


@dataclass(frozen=True)
class Candidate:
    """One source of an :class:`Input`: ``message.field``, or ``formula(message's columns)``.

    ``formula`` (see :mod:`mavframes.ingest.input_formulas`) computes the quantity from the
    message's SI columns, in the column's frame and unit; ``field`` then only names it.
    """

    message: str
    field: str
    formula: Formula | None = None


@dataclass(frozen=True)
class Input:
    """An :class:`~mavframes.tables.Aligned` column and how ``align`` fills it.

    ``pick``: ``"message"`` takes the first candidate that was sent (all its rows, fresh or
    not); ``"row"`` takes, row by row, the first candidate whose value there is finite.
    ``kind``: ``"linear"`` interpolates between fresh neighbours (else holds the one fresh
    neighbour); ``"angle"`` does so continuously across +-pi and wraps to (-pi, pi].
    ``max_gap_s``: a source sample older than this [s] is stale there (None: ``[align]
    stale_s``). ``absent``: the flag of every row when no candidate was sent; ``stale``: of the
    rows where the value is not finite. ``shape``: per-row shape (NaN-filled when absent).
    ``provenance``: the :class:`~mavframes.tables.Sources` field recording the message used
    (``pick="message"``: its name, else ``otherwise``) or the messages that fed it (``"row"``: a
    tuple). ``code``: an Aligned field set row by row to the feeding message's code
    (:data:`~mavframes.tables.WIND_SOURCE_CODE`, 0: none). ``choice``: the align option
    (``wind_source``) that may name one candidate (only that one is used), ``auto`` (all), or
    anything else (the column is still filled, for the cross-checks, but every row is flagged
    ``absent``). ``finish``: applied to the aligned column (after NaN-filling). ``live_waits``:
    live holds an attitude row until each candidate the vehicle sends has a sample at or after
    it (what changes fastest and matters most: it is then interpolated, not held; see
    :data:`mavframes.live.monitor.COVERING`).
    """

    column: str
    candidates: tuple[Candidate, ...]
    pick: Literal["message", "row"] = "message"
    kind: Literal["linear", "angle"] = "linear"
    max_gap_s: float | None = None
    absent: Undefined | None = None
    stale: Undefined | None = None
    shape: tuple[int, ...] = ()
    provenance: str | None = None
    otherwise: str = "none"
    code: str | None = None
    choice: str | None = None
    finish: Callable[[np.ndarray], np.ndarray] | None = None
    live_waits: bool = False


def _as_is(
    column: str,
    message: str,
    field: str,
    undefined: Undefined | None = None,
    *,
    kind: Literal["linear", "angle"] = "linear",
    provenance: str | None = None,
) -> Input:
    """An input resampled as it is from one message, ``undefined`` where absent or stale."""
    return Input(
        column, (Candidate(message, field),), kind=kind, absent=undefined, stale=undefined,
        provenance=provenance,
    )  # fmt: skip


def _unit_quaternion(q: np.ndarray) -> np.ndarray:
    with np.errstate(invalid="ignore", divide="ignore"):
        return q / np.linalg.norm(q, axis=-1, keepdims=True)


def _body_y(a: np.ndarray) -> np.ndarray:
    return a[:, 1].copy()


MESSAGES: tuple[Message, ...] = (
    Message("HEARTBEAT", si.heartbeat, why="vehicle identity and modes"),
    Message("ATTITUDE", si.attitude, 25.0, "the rows: one per attitude sample"),
    Message("ATTITUDE_QUATERNION", si.attitude_quaternion, 0.0, "the attitude matrix where sent"),
    Message("VFR_HUD", si.vfr_hud, 10.0, "reported airspeed and ground speed"),
    Message("GLOBAL_POSITION_INT", si.global_position_int, 10.0, "velocity, position, altitude"),
    Message("LOCAL_POSITION_NED", si.local_position_ned, 10.0,
            "velocity and position (preferred)"),
    Message("GPS_RAW_INT", si.gps_raw_int, 5.0, "the GPS's own course, for a cross-check"),
    Message("WIND", si.wind, 5.0, "the autopilot's wind (ArduPilot)"),
    Message("WIND_COV", si.wind_cov, 5.0, "the autopilot's wind (PX4 and others)"),
    Message("AOA_SSA", si.aoa_ssa, 10.0, "the autopilot's alpha and beta"),
    Message("SCALED_PRESSURE", si.scaled_pressure, 5.0, "air density for TAS"),
    Message("SYSTEM_TIME", si.system_time, 1.0, "the log's unix time"),
    Message("SIMSTATE", si.simstate, None, "a simulator's true attitude"),
    Message("STATUSTEXT", si.statustext, why="the flight's events"),
    Message("PARAM_VALUE", si.param_value, why="airspeed calibration parameters"),
    Message("AUTOPILOT_VERSION", si.autopilot_version, why="the firmware and its version"),
    Message("SCALED_IMU", si.imu, why="lateral specific force for the wind filter"),
    Message("RAW_IMU", si.imu, None, "lateral specific force (else)"),
)  # fmt: skip

#: Every aligned input but the attitude rows themselves, in Aligned's order.
INPUTS: tuple[Input, ...] = (
    Input(
        "q_wxyz", (Candidate("ATTITUDE_QUATERNION", "q_wxyz"),), shape=(4,),
        provenance="attitude", otherwise="ATTITUDE", finish=_unit_quaternion, live_waits=True,
    ),
    # The local frame: LOCAL_POSITION_NED's own, else GLOBAL_POSITION_INT from the origin.
    Input(
        "position_ned",
        (
            Candidate("LOCAL_POSITION_NED", "position_ned"),
            Candidate("GLOBAL_POSITION_INT", "position_ned", position_ned_from_fix),
        ),
        absent=Undefined.NO_POSITION, stale=Undefined.NO_POSITION, shape=(3,),
        provenance="position",
    ),
    # Row by row the first fresh ground velocity.
    Input(
        "v_ground_ned",
        (
            Candidate("LOCAL_POSITION_NED", "v_ground_ned"),
            Candidate("GLOBAL_POSITION_INT", "v_ground_ned"),
        ),
        pick="row", absent=Undefined.NO_VELOCITY, stale=Undefined.STALE_VELOCITY, shape=(3,),
        provenance="velocity", live_waits=True,
    ),
    # The autopilot's wind (NED, toward), row by row the first fresh; recorded whether or not
    # it is used (``[align] wind_source``), for the cross-check.
    Input(
        "wind_autopilot_ned",
        (Candidate("WIND", "wind_ned"), Candidate("WIND_COV", "wind_ned")),
        pick="row", absent=Undefined.NO_WIND, stale=Undefined.STALE_WIND, shape=(3,),
        provenance="wind", code="wind_autopilot_source", choice="wind_source",
    ),
    _as_is("airspeed_reported", "VFR_HUD", "airspeed_mps", Undefined.NO_AIRSPEED_REPORT,
           provenance="airspeed"),
    _as_is("groundspeed_reported", "VFR_HUD", "groundspeed_mps"),
    _as_is("aoa_autopilot", "AOA_SSA", "aoa", Undefined.NO_AOA_SSA, provenance="aoa_ssa"),
    _as_is("ssa_autopilot", "AOA_SSA", "ssa"),
    _as_is("press_abs_pa", "SCALED_PRESSURE", "press_abs_pa"),
    _as_is("temperature_k", "SCALED_PRESSURE", "temperature_k"),
    _as_is("alt_amsl_m", "GLOBAL_POSITION_INT", "alt_amsl_m"),
    # For maps: NaN without a fix.
    Input("lat_deg", (Candidate("GLOBAL_POSITION_INT", "lat_deg", where_fixed("lat_deg")),)),
    Input("lon_deg", (Candidate("GLOBAL_POSITION_INT", "lon_deg", where_fixed("lon_deg")),)),
    _as_is("gps_groundspeed_mps", "GPS_RAW_INT", "groundspeed_mps"),
    _as_is("gps_course_rad", "GPS_RAW_INT", "course", kind="angle", provenance="gps"),
    _as_is("sim_roll", "SIMSTATE", "roll", kind="angle", provenance="truth"),
    _as_is("sim_pitch", "SIMSTATE", "pitch", kind="angle"),
    _as_is("sim_yaw", "SIMSTATE", "yaw", kind="angle"),
    Input(
        "lateral_accel_mps2",
        (Candidate("SCALED_IMU", "accel_body_mps2"), Candidate("RAW_IMU", "accel_body_mps2")),
        shape=(3,), provenance="imu", finish=_body_y,
    ),
)  # fmt: skip

#: The message types read, in order.
WANTED: tuple[str, ...] = tuple(m.name for m in MESSAGES)
#: The entry of each message type read.
BY_NAME: Mapping[str, Message] = MappingProxyType({m.name: m for m in MESSAGES})
#: The rates [Hz] asked for by default.
DEFAULT_RATES_HZ: dict[str, float] = {m.name: m.rate_hz for m in MESSAGES if m.rate_hz is not None}


def to_si(msg_type: str, raw: Mapping[str, np.ndarray]) -> Columns:
    """SI columns of one message type read (its entry's converter); the identity columns are
    passed through.

    ``t_unix_s``, ``sysid``, ``compid`` (and ``file_order``, the tlog decoder's, or ``seq``, a
    receive counter, when present) are kept; ``t_boot_s`` is always present (NaN where the
    message has no boot clock).
    """
    out: Columns = {k: np.asarray(raw[k]) for k in ("t_unix_s", "sysid", "compid") if k in raw}
    for k in ("file_order", "seq"):
        if k in raw:
            out[k] = np.asarray(raw[k])
    n = len(out["t_unix_s"])
    out["t_boot_s"] = np.full(n, np.nan)
    out.update(BY_NAME[msg_type].convert(raw))
    return out


def input_of(column: str, inputs: tuple[Input, ...] = INPUTS) -> Input:
    """The entry of one aligned column."""
    return next(i for i in inputs if i.column == column)


def check(inputs: tuple[Input, ...], messages: tuple[Message, ...] = MESSAGES) -> None:
    """Raise ValueError where the entries do not fit together (run at import on the defaults)."""
    names = {m.name for m in messages}
    if len(names) != len(messages):
        raise ValueError("a message is listed twice")
    aligned = {f.name for f in dataclasses.fields(Aligned)}
    sources = {f.name for f in dataclasses.fields(Sources)}
    if len({i.column for i in inputs}) != len(inputs):
        raise ValueError("an aligned column is listed twice")
    for i in inputs:
        if i.column not in aligned or (i.code is not None and i.code not in aligned):
            raise ValueError(f"input {i.column}: not a field of Aligned")
        if i.provenance is not None and i.provenance not in sources:
            raise ValueError(f"input {i.column}: {i.provenance} is not a field of Sources")
        if not i.candidates:
            raise ValueError(f"input {i.column}: no candidate")
        for c in i.candidates:
            if c.message not in names:
                raise ValueError(f"input {i.column}: {c.message} is not in MESSAGES")
            if i.code is not None and c.message not in WIND_SOURCE_CODE:
                raise ValueError(f"input {i.column}: {c.message} has no code in WIND_SOURCES")


check(INPUTS)
