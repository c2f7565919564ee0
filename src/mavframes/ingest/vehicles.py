"""Who a sender is: a vehicle's identity from its HEARTBEAT (type, autopilot, whether it flies).

The one place identity is worked out: replay (the most common HEARTBEAT of a sender,
:func:`vehicle_of`), live (the latest) and the report's senders call :func:`identify`. MAV_TYPE
and MAV_AUTOPILOT are MAVLink's enum values (common.xml).
"""

from __future__ import annotations

import numpy as np

from mavframes.ingest.columns import Columns
from mavframes.tables import Vehicle

#: MAV_TYPE of a ground station.
MAV_TYPE_GCS = 6
#: MAV_TYPE values of vehicles that do not fly, so air data is not derived for them.
NON_FLYING_TYPES = frozenset(
    {
        5,  # ANTENNA_TRACKER
        6,  # GCS
        10,  # GROUND_ROVER
        11,  # SURFACE_BOAT
        12,  # SUBMARINE
        18,  # ONBOARD_CONTROLLER
        26,  # GIMBAL
        27,  # ADSB
        30,  # CAMERA
        31,  # CHARGING_STATION
        32,  # FLARM
        33,  # SERVO
        34,  # ODID
        37,  # BATTERY
        42,  # WINCH
    }
)
#: MAV_AUTOPILOT of a sender that is no autopilot (a camera, a gimbal, a companion computer).
MAV_AUTOPILOT_INVALID = 8
#: Vehicles handled at once by default: those the live monitor shows (``--max-vehicles``) and
#: the autopilots the link serves with stream requests (``[link] max_targets``).
MAX_VEHICLES = 8


def identify(
    sysid: int, compid: int, mav_type: int | None, autopilot: int | None, names
) -> Vehicle:
    """The :class:`Vehicle` a sender is, from its HEARTBEAT's type and autopilot (None: unseen).

    The one place a vehicle's identity is worked out: replay (from the most common HEARTBEAT,
    :func:`vehicle_of`), live (from the latest) and the report's senders all call it.
    ``names(mav_type, autopilot)`` gives the enums' display names.
    """
    if mav_type is None or autopilot is None:
        return Vehicle(sysid, compid)
    type_name, ap_name = names(mav_type, autopilot)
    return Vehicle(
        sysid, compid, int(mav_type), int(autopilot), type_name, ap_name,
        flies=int(mav_type) not in NON_FLYING_TYPES,
    )  # fmt: skip


def vehicle_of(sysid: int, compid: int, heartbeat: Columns | None, names) -> Vehicle:
    """:func:`identify` from a sender's HEARTBEAT columns: its most common type and autopilot."""
    if heartbeat is None or len(heartbeat["type"]) == 0:
        return Vehicle(sysid, compid)
    types, counts = np.unique(heartbeat["type"], return_counts=True)
    mav_type = int(types[np.argmax(counts)])
    aps, counts = np.unique(heartbeat["autopilot"], return_counts=True)
    return identify(sysid, compid, mav_type, int(aps[np.argmax(counts)]), names)


def is_ground_station(vehicle: Vehicle) -> bool:
    return vehicle.mav_type == MAV_TYPE_GCS


def is_autopilot(autopilot: int, mav_type: int) -> bool:
    """Whether a HEARTBEAT's sender makes mode and arming events: not ``MAV_AUTOPILOT_INVALID``
    (cameras, gimbals, companions) and not ``MAV_TYPE_GCS`` (some ground stations say
    ``ARDUPILOTMEGA``)."""
    return autopilot != MAV_AUTOPILOT_INVALID and mav_type != MAV_TYPE_GCS
