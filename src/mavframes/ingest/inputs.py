"""The input registry: which messages mavframes reads, asks for, and aligns into which column.

:data:`MESSAGES` is every message type read, with the rate ``live`` asks for by default and its
ArduPilot stream group: decoding (``dialect.WANTED``), the stream requests
(``link_requests.DEFAULT_STREAM_RATES_HZ`` and the group of each) and the default settings
come from it. :data:`INPUTS` is every quantity ``align`` resamples as it is: message and SI
field (as :func:`mavframes.ingest.columns.to_si` names it) -> :class:`~mavframes.tables.Aligned`
column, with the :class:`~mavframes.tables.Undefined` flag of rows without it. The inputs with
a rule of their own (ground velocity and position by preference, the autopilot's wind, the
attitude, the map position, the IMU) are listed in :data:`MESSAGES` and aligned by name in
:func:`mavframes.ingest.align.align_vehicle`.

Adding a message that feeds a new aligned column: its converter in ``ingest/columns.py`` (the
units boundary), one :class:`Message` and one :class:`Input` entry here, and the column in
:class:`~mavframes.tables.Aligned`.

Pure data: no pymavlink import (the dialect, the link and the config read it).
"""

from __future__ import annotations

from dataclasses import dataclass

from mavframes.tables import Undefined


@dataclass(frozen=True)
class Message:
    """A message type mavframes reads.

    ``rate_hz``: what ``live`` asks for by default (``[link.stream_rates_hz]``); None: never
    asked for (sent on its own, or not a stream); 0: asked for only when configured.
    ``group``: the ArduPlane stream group that carries it (``REQUEST_DATA_STREAM``), None when
    it is in none (then only ``MAV_CMD_SET_MESSAGE_INTERVAL`` can ask for it).
    """

    name: str
    rate_hz: float | None = None
    group: str | None = None
    why: str = ""


@dataclass(frozen=True)
class Input:
    """A quantity resampled at the attitude rows as it is: ``message.field`` -> ``column``."""

    column: str  # the Aligned field
    message: str
    field: str  # the SI column of to_si(message)
    undefined: Undefined | None = None  # the flag of rows where it is absent or stale
    angle: bool = False  # radians, resampled continuously across +-pi


#: Groups from ArduPilot/ardupilot ``ArduPlane/GCS_Mavlink.cpp`` (commit 00a0ec74), the tables
#: ``STREAM_<group>_msgs[]``; see :mod:`mavframes.ingest.link_requests`.
MESSAGES: tuple[Message, ...] = (
    Message("HEARTBEAT", why="vehicle identity and modes"),
    Message("ATTITUDE", 25.0, "EXTRA1", "the rows: one per attitude sample"),
    Message("ATTITUDE_QUATERNION", 0.0, None, "the attitude matrix where sent"),
    Message("VFR_HUD", 10.0, "EXTRA2", "reported airspeed and ground speed"),
    Message("GLOBAL_POSITION_INT", 10.0, "POSITION", "velocity, position, altitude"),
    Message("LOCAL_POSITION_NED", 10.0, "POSITION", "velocity and position (preferred)"),
    Message("GPS_RAW_INT", 5.0, "EXTENDED_STATUS", "the GPS's own course, for a cross-check"),
    Message("WIND", 5.0, "EXTRA3", "the autopilot's wind (ArduPilot)"),
    Message("WIND_COV", 5.0, None, "the autopilot's wind (PX4 and others)"),
    Message("AOA_SSA", 10.0, "EXTRA1", "the autopilot's alpha and beta"),
    Message("SCALED_PRESSURE", 5.0, "RAW_SENSORS", "air density for TAS"),
    Message("SYSTEM_TIME", 1.0, "EXTRA3", "the log's unix time"),
    Message("SIMSTATE", None, "EXTRA1", "a simulator's true attitude"),
    Message("STATUSTEXT", why="the flight's events"),
    Message("PARAM_VALUE", why="airspeed calibration parameters"),
    Message("AUTOPILOT_VERSION", why="the firmware and its version"),
    Message("SCALED_IMU", why="lateral specific force for the wind filter"),
    Message("RAW_IMU", None, "RAW_SENSORS", "lateral specific force (else)"),
)

#: The inputs resampled as they are, in Aligned's order.
INPUTS: tuple[Input, ...] = (
    Input("airspeed_reported", "VFR_HUD", "airspeed_mps", Undefined.NO_AIRSPEED_REPORT),
    Input("groundspeed_reported", "VFR_HUD", "groundspeed_mps"),
    Input("aoa_autopilot", "AOA_SSA", "aoa", Undefined.NO_AOA_SSA),
    Input("ssa_autopilot", "AOA_SSA", "ssa"),
    Input("press_abs_pa", "SCALED_PRESSURE", "press_abs_pa"),
    Input("temperature_k", "SCALED_PRESSURE", "temperature_k"),
    Input("alt_amsl_m", "GLOBAL_POSITION_INT", "alt_amsl_m"),
    Input("gps_groundspeed_mps", "GPS_RAW_INT", "groundspeed_mps"),
    Input("gps_course_rad", "GPS_RAW_INT", "course", angle=True),
    Input("sim_roll", "SIMSTATE", "roll", angle=True),
    Input("sim_pitch", "SIMSTATE", "pitch", angle=True),
    Input("sim_yaw", "SIMSTATE", "yaw", angle=True),
)

#: The message types read, in order.
WANTED: tuple[str, ...] = tuple(m.name for m in MESSAGES)
#: The rates [Hz] asked for by default.
DEFAULT_RATES_HZ: dict[str, float] = {m.name: m.rate_hz for m in MESSAGES if m.rate_hz is not None}
#: The ArduPlane stream group of each message read that is in one.
STREAM_GROUP: dict[str, str] = {m.name: m.group for m in MESSAGES if m.group is not None}


def _check() -> None:
    names = {m.name for m in MESSAGES}
    if len(names) != len(MESSAGES):
        raise ValueError("a message is listed twice")
    for i in INPUTS:
        if i.message not in names:
            raise ValueError(f"input {i.column}: {i.message} is not in MESSAGES")


_check()
