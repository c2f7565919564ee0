"""ArduPlane's stream groups: the messages whose rate one ``REQUEST_DATA_STREAM`` sets.

From ArduPilot/ardupilot ``ArduPlane/GCS_Mavlink.cpp`` (commit 00a0ec74), the tables
``STREAM_<group>_msgs[]``, restricted to the messages mavframes reads, asks for or simulates
(ArduPlane's groups hold more: RPM, PID_TUNING, RANGEFINDER, ...), in ArduPlane's order. A
group is named as its ``MAV_DATA_STREAM_<group>``. ATTITUDE_QUATERNION and WIND_COV are in no
ArduPlane group: only ``MAV_CMD_SET_MESSAGE_INTERVAL`` can ask for them.

The one table: the link's requests (:mod:`mavframes.ingest.link.requests`) and the simulated
autopilot (:data:`mavframes.sim.messages.STREAM_GROUPS`) read it. Pure data, standard library
only.
"""

from __future__ import annotations

from collections.abc import Mapping
from types import MappingProxyType

#: Group name -> its messages, in ArduPlane's order.
ARDUPLANE_STREAM_GROUPS: Mapping[str, tuple[str, ...]] = MappingProxyType(
    {
        "RAW_SENSORS": (
            "RAW_IMU", "SCALED_IMU2", "SCALED_IMU3", "SCALED_PRESSURE", "SCALED_PRESSURE2",
            "SCALED_PRESSURE3",
        ),
        "EXTENDED_STATUS": (
            "SYS_STATUS", "POWER_STATUS", "MEMINFO", "MISSION_CURRENT", "GPS_RAW_INT",
            "NAV_CONTROLLER_OUTPUT", "POSITION_TARGET_GLOBAL_INT",
        ),
        "POSITION": ("GLOBAL_POSITION_INT", "LOCAL_POSITION_NED"),
        "RC_CHANNELS": ("SERVO_OUTPUT_RAW", "RC_CHANNELS"),
        "EXTRA1": ("ATTITUDE", "SIMSTATE", "AHRS2", "AOA_SSA"),
        "EXTRA2": ("VFR_HUD",),
        "EXTRA3": (
            "AHRS", "HWSTATUS", "WIND", "SYSTEM_TIME", "TERRAIN_REPORT", "BATTERY_STATUS",
            "EKF_STATUS_REPORT", "VIBRATION",
        ),
    }
)  # fmt: skip

#: Message name -> the ArduPlane group that carries it (messages in none are absent).
ARDUPLANE_STREAM_GROUP_OF: Mapping[str, str] = MappingProxyType(
    {name: group for group, names in ARDUPLANE_STREAM_GROUPS.items() for name in names}
)
