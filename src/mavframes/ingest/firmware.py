"""The autopilot's firmware and version from AUTOPILOT_VERSION, decoded as MAVLink specifies.

* ``flight_sw_version`` is four bytes, from the most significant: major, minor, patch and the
  release type (``FIRMWARE_VERSION_TYPE``: DEV 0, ALPHA 64, BETA 128, RC 192, OFFICIAL 255; the
  specification counts releases of a type up from its value, the second alpha being 65).
  Written ``4.5.7`` (official), ``4.7.0-dev``, ``4.1.1-beta``, and ``1.14.0-rc2`` for type 193.
  ArduPilot sends the type's own value for every release of it (ArduSub 4.1.1 BETA5 sends 128),
  so a number is added only above it.
* ``flight_custom_version`` is eight bytes of the git hash: ArduPilot sends the hash's first
  characters as ASCII (NUL-padded), PX4 the first 16 hex digits as a little-endian 64-bit number
  (its bytes in reverse order); both are written as the hash's first 8 hex digits. Which one it
  is comes from the bytes themselves: eight (or NUL-terminated) ASCII hex digits are text.
* The firmware's name: for ArduPilot (``MAV_AUTOPILOT_ARDUPILOTMEGA``) the vehicle's firmware by
  its HEARTBEAT type (ArduPlane, ArduCopter, ArduRover, ArduSub, AntennaTracker, Blimp), for the
  others the autopilot's MAV_AUTOPILOT name (``PX4``).

The columns are those of :func:`mavframes.ingest.inputs.to_si` for AUTOPILOT_VERSION:
``flight_sw_version`` ``(N,)`` uint32 and ``flight_custom_version`` ``(N, 8)`` uint8.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink  # the decoder's; common's superset

#: FIRMWARE_VERSION_TYPE values (pymavlink's enum) -> the suffix of the version ("" official).
RELEASE_TYPES: dict[int, str] = {
    value: ("" if value == mavlink.FIRMWARE_VERSION_TYPE_OFFICIAL else entry.name.rsplit("_")[-1])
    for value, entry in mavlink.enums["FIRMWARE_VERSION_TYPE"].items()
    if value <= 0xFF  # not the generated ENUM_END
}

#: ArduPilot's firmware by the MAV_TYPE its HEARTBEAT reports (the vehicle classes of
#: pymavlink's mode tables; a quadplane reports a VTOL type).
_ARDUPILOT_BY_TYPE: dict[int, str] = {
    **{getattr(mavlink, n): "ArduPlane" for n in dir(mavlink) if n.startswith("MAV_TYPE_VTOL_")},
    mavlink.MAV_TYPE_FIXED_WING: "ArduPlane",
    **dict.fromkeys(
        (
            mavlink.MAV_TYPE_HELICOPTER,
            mavlink.MAV_TYPE_TRICOPTER,
            mavlink.MAV_TYPE_QUADROTOR,
            mavlink.MAV_TYPE_HEXAROTOR,
            mavlink.MAV_TYPE_OCTOROTOR,
            mavlink.MAV_TYPE_DECAROTOR,
            mavlink.MAV_TYPE_DODECAROTOR,
            mavlink.MAV_TYPE_COAXIAL,
        ),
        "ArduCopter",
    ),  # fmt: skip
    mavlink.MAV_TYPE_GROUND_ROVER: "ArduRover",
    mavlink.MAV_TYPE_SURFACE_BOAT: "ArduRover",
    mavlink.MAV_TYPE_SUBMARINE: "ArduSub",
    mavlink.MAV_TYPE_ANTENNA_TRACKER: "AntennaTracker",
    mavlink.MAV_TYPE_AIRSHIP: "Blimp",
}

_HEX = frozenset(b"0123456789abcdefABCDEF")


def sw_version(flight_sw_version: int) -> str | None:
    """``"4.5.7"``, ``"4.7.0-dev"``, ``"1.14.0-rc2"`` from a packed version; None for 0 (unset)."""
    v = int(flight_sw_version) & 0xFFFFFFFF
    if v == 0:
        return None
    kind = v & 0xFF
    base = max(t for t in RELEASE_TYPES if t <= kind)
    suffix = RELEASE_TYPES[base]
    if suffix:
        suffix = f"-{suffix.lower()}" + (str(kind - base + 1) if kind > base else "")
    return f"{v >> 24}.{(v >> 16) & 0xFF}.{(v >> 8) & 0xFF}{suffix}"


def git_hash(custom_version: Iterable[int]) -> str | None:
    """The first 8 hex digits of the git hash in ``flight_custom_version``; None when all zero."""
    raw = bytes(int(b) & 0xFF for b in custom_version)
    if not any(raw):
        return None
    text = raw.split(b"\0", 1)[0]
    if text and set(text) <= _HEX and (len(text) == len(raw) or not raw[len(text) :].strip(b"\0")):
        return text.decode("ascii").lower()[:8]  # ArduPilot: the characters themselves
    return raw[::-1].hex()[:8]  # PX4: a little-endian number


def autopilot_name(autopilot: int, mav_type: int) -> str:
    """``"ArduPlane"``, ``"PX4"``, ...: the firmware's name by a HEARTBEAT's autopilot and type."""
    if autopilot == mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA:
        return _ARDUPILOT_BY_TYPE.get(int(mav_type), "ArduPilot")
    entry = mavlink.enums["MAV_AUTOPILOT"].get(int(autopilot))
    if entry is None:
        return f"autopilot {int(autopilot)}"
    return entry.name.removeprefix("MAV_AUTOPILOT_")


@dataclass(frozen=True)
class Firmware:
    """A sender's firmware: name, version, git hash, and where it was read."""

    name: str
    version: str
    git: str | None
    sysid: int
    compid: int
    source: str  # e.g. "AUTOPILOT_VERSION"

    @property
    def text(self) -> str:
        """``"ArduPlane 4.5.7 (1b2c3d4e)"``."""
        return f"{self.name} {self.version}" + (f" ({self.git})" if self.git else "")


def from_autopilot_version(
    av: Mapping[str, np.ndarray],
    heartbeat: Mapping[str, np.ndarray] | None,
    vehicles: Iterable[tuple[int, int]],
) -> Firmware | None:
    """The firmware in AUTOPILOT_VERSION columns: of the first of ``vehicles`` (in order) that
    sent a version, else of the first other sender whose HEARTBEAT says it is an autopilot (a
    camera or ground station may send one too); named by that sender's HEARTBEAT (its most
    common autopilot and type, as the vehicle's identity is worked out everywhere)."""
    from mavframes.ingest.vehicles import is_autopilot, vehicle_of

    def identity(s: int, c: int):
        beats = None
        if heartbeat is not None:
            mine = (np.asarray(heartbeat["sysid"]) == s) & (np.asarray(heartbeat["compid"]) == c)
            beats = {k: np.asarray(v)[mine] for k, v in heartbeat.items()}
        return vehicle_of(s, c, beats, lambda mav_type, autopilot: ("", ""))

    sysid, compid = np.asarray(av["sysid"]), np.asarray(av["compid"])
    listed = list(vehicles)
    others = [
        (s, c)
        for s, c in dict.fromkeys(zip(sysid.tolist(), compid.tolist(), strict=True))
        if (s, c) not in listed
        and (who := identity(s, c)).autopilot is not None
        and is_autopilot(who.autopilot, who.mav_type or 0)
    ]
    for s, c in listed + others:
        for i in np.flatnonzero((sysid == s) & (compid == c)).tolist():
            version = sw_version(int(av["flight_sw_version"][i]))
            if version is None:
                continue
            who = identity(s, c)
            name = (
                "unknown autopilot"
                if who.autopilot is None
                else autopilot_name(who.autopilot, who.mav_type or 0)
            )
            git = git_hash(av["flight_custom_version"][i])
            return Firmware(name, version, git, int(s), int(c), "AUTOPILOT_VERSION")
    return None
