"""PX4 ULog (``.ulg``) onboard logs -> SI columns in MAVLink's vocabulary.

The file is parsed by pyulog (the field's reader); this module maps PX4's uORB topics onto the
per-message-type columns :func:`mavframes.ingest.inputs.to_si` gives for a tlog (same keys, SI
units, ``t_unix_s``, ``t_boot_s``, ``sysid``, ``compid``), so alignment, derivation and every sink
run unchanged. Only the first instance (``multi_id`` 0) of each topic is read: PX4's primary
estimator and sensor selection.

* ``vehicle_attitude.q`` -> ATTITUDE and ATTITUDE_QUATERNION: q is (w, x, y, z), rotating body
  to NED, as MAVLink's q1..q4; the body rates from ``vehicle_angular_velocity.xyz`` (or the old
  rollspeed/pitchspeed/yawspeed fields of vehicle_attitude).
* ``vehicle_local_position`` -> LOCAL_POSITION_NED: x, y, z [m] and vx, vy, vz [m/s], NED. x/y
  (z) are NaN where PX4 flags them invalid (``xy_valid``, ``z_valid``: no position reference);
  the velocities are kept as the estimator logged them, with its flags as ``v_xy_valid`` /
  ``v_z_valid``.
* ``vehicle_global_position`` -> GLOBAL_POSITION_INT: lat/lon [deg], alt AMSL [m], velocity and
  heading from the local position (or the old vel_n/e/d and yaw fields); without that topic,
  from the local position's reference (``ref_lat``/``ref_lon``/``ref_alt`` where ``xy_global``,
  with PX4's own projection).
* ``airspeed_validated`` -> VFR_HUD: ``airspeed_mps`` is the **CAS** (``calibrated_airspeed_m_s``;
  before PX4 v1.12 the same quantity was called ``equivalent_airspeed_m_s``; else the indicated);
  the TAS PX4 logged is kept as ``tas_autopilot_mps`` and the IAS as ``ias_autopilot_mps``.
* ``wind`` / ``wind_estimate`` -> WIND_COV: windspeed_north/east, NED, toward which the air
  moves; PX4 estimates no vertical wind, so ``wind_z`` is 0, as PX4's own WIND_COV stream sends.
* ``vehicle_status`` -> HEARTBEAT: nav_state -> PX4's custom mode (``main << 16 | sub << 24``, as
  PX4's HEARTBEAT sends it), arming -> MAV_MODE_FLAG_SAFETY_ARMED and MAV_STATE_ACTIVE /
  STANDBY; ``custom_mode``, ``nav_state`` and ``armed`` are extra columns.
* ``vehicle_air_data`` -> SCALED_PRESSURE: baro_pressure_pa [Pa], baro_temp_celcius -> [K].
* ``vehicle_gps_position`` (or ``sensor_gps``) -> GPS_RAW_INT: ground speed, course, fix type.
* ``vehicle_attitude_groundtruth`` (and ``vehicle_global_position_groundtruth``) -> SIMSTATE:
  the simulator's true attitude (and position), in SITL logs.
* the info messages ``ver_sw_release`` / ``ver_sw`` -> AUTOPILOT_VERSION (one row at the log's
  start), as PX4 sends it over MAVLink: ``flight_sw_version`` (the same packing) and
  ``flight_custom_version`` (the git hash's first 16 hex digits as a little-endian number),
  decoded like a tlog's by :mod:`mavframes.ingest.firmware` (``"PX4 1.11.2-dev (8583f1da)"``).
* PX4's logged strings -> STATUSTEXT: ``severity`` (MAV_SEVERITY: PX4's log levels are the same
  syslog numbers, written as ASCII digits), ``text``, and ``id`` / ``chunk_seq`` 0 (a ULog string
  is whole, never chunked).

Time: the ULog timestamp (microseconds since boot) becomes ``t_boot_s`` of every entry (also of
VFR_HUD and WIND_COV, which carry no boot time in MAVLink, so they align on the boot clock).
``t_unix_s`` is ``t_boot_s`` plus the GPS clock offset, the median of ``time_utc_usec -
timestamp`` over the GPS samples that have a UTC time; NaN when the log has none.

Damage: ULog has no checksums. What pyulog reports (corruption, unknown message ids) becomes
warnings; a sample whose timestamp is far out of its topic's time order is dropped and counted
(:func:`out_of_order`, damage kind ``bad_timestamp``); a file with no readable data at all is a
:class:`UlogError`. Damaged values other than timestamps cannot be detected.

``sysid``/``compid`` are the parameters MAV_SYS_ID / MAV_COMP_ID (1, 1 by default); HEARTBEAT
``type`` is the MAV_TYPE parameter (else vehicle_status.system_type) and ``autopilot`` is
MAV_AUTOPILOT_PX4, so derive reads PX4's airspeed as CAS.
"""

from __future__ import annotations

import contextlib
import io
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from mavframes import frames
from mavframes.ingest.columns import Columns
from mavframes.ingest.logs.sources import (
    Damage,
    DamageCount,
    Progress,
    SourceError,
    SourceLog,
    time_span,
)
from mavframes.ingest.logs.ulog_format import sniff

MAV_AUTOPILOT_PX4 = mavlink.MAV_AUTOPILOT_PX4
MAV_TYPE_FIXED_WING = mavlink.MAV_TYPE_FIXED_WING
MAV_MODE_FLAG_CUSTOM_MODE_ENABLED = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
MAV_MODE_FLAG_SAFETY_ARMED = mavlink.MAV_MODE_FLAG_SAFETY_ARMED
MAV_STATE_STANDBY, MAV_STATE_ACTIVE = mavlink.MAV_STATE_STANDBY, mavlink.MAV_STATE_ACTIVE
US_PER_S = 1e6
#: vehicle_status.arming_state when armed (the same value in every PX4 release).
ARMING_STATE_ARMED = 2

#: The topics read (pyulog is asked for these only).
TOPICS: tuple[str, ...] = (
    "vehicle_attitude",
    "vehicle_angular_velocity",
    "vehicle_local_position",
    "vehicle_global_position",
    "airspeed_validated",
    "wind",
    "wind_estimate",
    "vehicle_status",
    "vehicle_air_data",
    "vehicle_gps_position",
    "sensor_gps",
    "vehicle_attitude_groundtruth",
    "vehicle_global_position_groundtruth",
)

#: PX4 custom main modes and AUTO / POSCTL sub modes (``px4_custom_mode.h``).
_MAIN = {"MANUAL": 1, "ALTCTL": 2, "POSCTL": 3, "AUTO": 4, "ACRO": 5, "OFFBOARD": 6, "STAB": 7}
_AUTO = {"TAKEOFF": 2, "LOITER": 3, "MISSION": 4, "RTL": 5, "LAND": 6, "FOLLOW": 8, "PRECLAND": 9}
#: vehicle_status.nav_state -> (main mode, sub mode), as PX4's ``get_px4_custom_mode``.
NAV_STATE_CUSTOM_MODE: dict[int, tuple[int, int]] = {
    0: (_MAIN["MANUAL"], 0),
    1: (_MAIN["ALTCTL"], 0),
    2: (_MAIN["POSCTL"], 0),
    3: (_MAIN["AUTO"], _AUTO["MISSION"]),
    4: (_MAIN["AUTO"], _AUTO["LOITER"]),
    5: (_MAIN["AUTO"], _AUTO["RTL"]),
    10: (_MAIN["ACRO"], 0),
    12: (_MAIN["AUTO"], _AUTO["LAND"]),  # DESCEND
    13: (_MAIN["MANUAL"], 0),  # TERMINATION
    14: (_MAIN["OFFBOARD"], 0),
    15: (_MAIN["STAB"], 0),
    17: (_MAIN["AUTO"], _AUTO["TAKEOFF"]),
    18: (_MAIN["AUTO"], _AUTO["LAND"]),
    19: (_MAIN["AUTO"], _AUTO["FOLLOW"]),
    20: (_MAIN["AUTO"], _AUTO["PRECLAND"]),
    21: (_MAIN["POSCTL"], 1),  # ORBIT
    22: (_MAIN["AUTO"], 10),  # AUTO_VTOL_TAKEOFF
}


class UlogError(SourceError):
    """The file is not a readable ULog; the message says why."""


@dataclass
class UlogLog:
    """One ``.ulg`` read: its MAVLink-vocabulary columns and what the file holds.

    ``messages`` has an entry only for the MAVLink types the log could fill; ``topics`` gives
    ``"name"`` (or ``"name/multi_id"`` beyond the first instance) -> samples of every topic of
    :data:`TOPICS` in the file; ``info`` the ULog info messages (``sys_name``, ``ver_sw``,
    ``ver_hw``, ...).
    """

    path: Path
    messages: dict[str, Columns]
    topics: dict[str, int]
    topics_read: dict[str, str]  # MAVLink entry -> the topic it came from
    info: dict[str, Any]
    parameters: dict[str, float]
    unix_offset_s: float  # t_unix_s - t_boot_s (NaN without a GPS time)
    dropouts: int
    dropout_ms: int  # their total duration
    bytes_total: int
    out_of_order: dict[str, int]  # topic -> samples dropped for a timestamp out of order
    corrupt: bool
    warnings: list[str] = field(default_factory=list)


#: Whether the first bytes of a file are the ULog magic (cheap: no import, no parse).
is_ulog = sniff


def _topic(ulog: Any, *names: str) -> tuple[str, dict[str, np.ndarray]] | None:
    """(name, field -> array) of the first of ``names`` the log has (instance 0), else None."""
    by_name = {(d.name, d.multi_id): d for d in ulog.data_list}
    for name in names:
        d = by_name.get((name, 0))
        if d is not None and len(d.data["timestamp"]):
            return name, d.data
    return None


#: A topic's first or last sample this far [us] from its neighbour is taken for damage.
END_GAP_US = 3_600_000_000


def out_of_order(timestamp_us: np.ndarray) -> np.ndarray:
    """Samples whose timestamp breaks the topic's time order (True = drop).

    PX4 publishes each of these topics in time order and ULog has no checksums, so a damaged
    timestamp shows as a sample far out of that order. In an ordered series every sample is the
    median of the five centred on it; a damaged one lies further from that median than ten
    typical sample spacings (and more than 1 ms). Damage within a spacing is not detected (nor
    harmful: alignment sorts by time).
    """
    t = np.asarray(timestamp_us, dtype=np.int64)
    if len(t) < 3:
        return np.zeros(len(t), dtype=bool)
    windows = np.lib.stride_tricks.sliding_window_view(np.pad(t, 2, mode="edge"), 5)
    off = np.abs(t - np.median(windows, axis=-1))
    limit = max(10.0 * float(np.median(np.abs(np.diff(t)))), 1000.0)
    bad = off > limit
    # The padded ends are their own medians: check the first and last against their neighbour
    # (out of order, or an hour away from it, which no topic read here is silent for).
    for end, neighbour, sign in ((0, 1, 1), (-1, -2, -1)):
        step = sign * (t[neighbour] - t[end])
        bad[end] |= step < -limit or step > END_GAP_US
    return bad


def drop_out_of_order(ulog: Any) -> dict[str, int]:
    """Remove the :func:`out_of_order` samples of every topic read; topic -> samples removed."""
    dropped = {}
    for d in ulog.data_list:
        bad = out_of_order(d.data["timestamp"])
        if bad.any():
            d.data = {k: v[~bad] for k, v in d.data.items()}
            key = d.name if d.multi_id == 0 else f"{d.name}/{d.multi_id}"
            dropped[key] = int(bad.sum())
    return dropped


def _vec(data: Mapping[str, np.ndarray], name: str, n: int) -> np.ndarray:
    """An array field ``name[0] .. name[n-1]`` as one ``(N, n)`` float64 array."""
    return np.stack([np.asarray(data[f"{name}[{k}]"], dtype=np.float64) for k in range(n)], -1)


def _f(a: np.ndarray) -> np.ndarray:
    return np.asarray(a, dtype=np.float64)


def _first_field(data: Mapping[str, np.ndarray], *names: str) -> tuple[str, np.ndarray] | None:
    for name in names:
        if name in data:
            return name, _f(data[name])
    return None


def _boot_s(data: Mapping[str, np.ndarray]) -> np.ndarray:
    # Divided (not multiplied by 1e-6): the nearest double to the exact time in seconds.
    return np.asarray(data["timestamp"], dtype=np.uint64).astype(np.float64) / US_PER_S


def _at(t_src: np.ndarray, values: np.ndarray, t_dst: np.ndarray) -> np.ndarray:
    """``values`` (N,) or (N, k) linearly interpolated at ``t_dst`` (held beyond the ends)."""
    if values.ndim == 1:
        return np.interp(t_dst, t_src, values)
    return np.stack([np.interp(t_dst, t_src, values[:, k]) for k in range(values.shape[1])], -1)


class _Builder:
    """Adds the identity columns (clocks, sysid, compid) to the quantities of one entry."""

    def __init__(self, unix_offset_s: float, sysid: int, compid: int):
        self.offset, self.sysid, self.compid = unix_offset_s, sysid, compid

    def __call__(self, t_boot_s: np.ndarray, cols: Columns) -> Columns:
        n = len(t_boot_s)
        out: Columns = {
            "t_unix_s": t_boot_s + self.offset,
            "sysid": np.full(n, self.sysid, dtype=np.uint8),
            "compid": np.full(n, self.compid, dtype=np.uint8),
            "t_boot_s": t_boot_s,
        }
        out.update(cols)
        return out


def unix_offset_s(gps: Mapping[str, np.ndarray] | None) -> float:
    """``t_unix_s - t_boot_s`` [s] from GPS samples with a UTC time; NaN without any."""
    if gps is None or "time_utc_usec" not in gps:
        return float("nan")
    utc = np.asarray(gps["time_utc_usec"], dtype=np.int64)
    boot = np.asarray(gps["timestamp"], dtype=np.int64)
    ok = utc > 0
    if not ok.any():
        return float("nan")
    return float(np.median(utc[ok] - boot[ok])) / US_PER_S


def custom_mode_of(nav_state: np.ndarray) -> np.ndarray:
    """PX4's HEARTBEAT ``custom_mode`` of vehicle_status.nav_state values (0 where unmapped)."""
    out = np.zeros(len(nav_state), dtype=np.uint32)
    for state, (main, sub) in NAV_STATE_CUSTOM_MODE.items():
        out[np.asarray(nav_state) == state] = (main << 16) | (sub << 24)
    return out


def _attitude(ulog: Any, build: _Builder, out: dict, read: dict) -> tuple[np.ndarray, np.ndarray]:
    name, att = _topic(ulog, "vehicle_attitude") or (None, None)
    if att is None:
        return np.zeros(0), np.zeros((0, 4))
    t = _boot_s(att)
    q = _vec(att, "q", 4)
    if "rollspeed" in att:  # before PX4 v1.10 the rates were in vehicle_attitude
        omega = np.stack([_f(att[k]) for k in ("rollspeed", "pitchspeed", "yawspeed")], -1)
    else:
        rates = _topic(ulog, "vehicle_angular_velocity")
        if rates is not None:
            omega = _at(_boot_s(rates[1]), _vec(rates[1], "xyz", 3), t)
        else:
            omega = np.full((len(t), 3), np.nan)
    roll, pitch, yaw = frames.euler_from_quat(q)
    out["ATTITUDE"] = build(t, {"roll": roll, "pitch": pitch, "yaw": yaw, "omega_body": omega})
    out["ATTITUDE_QUATERNION"] = build(t, {"q_wxyz": q, "omega_body": omega.copy()})
    read["ATTITUDE"] = read["ATTITUDE_QUATERNION"] = name
    return t, q


def _local_position(ulog: Any, build: _Builder, out: dict, read: dict) -> dict | None:
    found = _topic(ulog, "vehicle_local_position")
    if found is None:
        return None
    lp = found[1]
    t = _boot_s(lp)
    pos = np.stack([_f(lp[k]) for k in ("x", "y", "z")], -1)
    vel = np.stack([_f(lp[k]) for k in ("vx", "vy", "vz")], -1)
    if "xy_valid" in lp:
        pos[np.asarray(lp["xy_valid"]) == 0, :2] = np.nan
    if "z_valid" in lp:
        pos[np.asarray(lp["z_valid"]) == 0, 2] = np.nan
    cols: Columns = {"position_ned": pos, "v_ground_ned": vel}
    for k in ("v_xy_valid", "v_z_valid"):
        if k in lp:
            cols[k] = np.asarray(lp[k]) != 0
    out["LOCAL_POSITION_NED"] = build(t, cols)
    read["LOCAL_POSITION_NED"] = found[0]
    heading = _first_field(lp, "heading", "yaw")  # "yaw" before PX4 v1.10
    heading_rad = heading[1] if heading else np.full(len(t), np.nan)
    return {"t": t, "pos": pos, "vel": vel, "heading": heading_rad, "raw": lp}


#: PX4's earth radius [m] (``CONSTANTS_RADIUS_OF_EARTH``) of its local-frame projection.
PX4_EARTH_RADIUS_M = 6_371_000.0


def geodetic_from_px4_local(
    pos_ned: np.ndarray, ref_lat_deg: np.ndarray, ref_lon_deg: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Latitude, longitude [deg] of PX4 local NED positions [m] from their reference.

    The inverse of PX4's azimuthal equidistant projection (``MapProjection::reproject`` of its
    geo library) on a sphere of :data:`PX4_EARTH_RADIUS_M`, the projection PX4's estimator uses
    between ``vehicle_local_position`` x/y and ``ref_lat``/``ref_lon``.
    """
    x = pos_ned[:, 0] / PX4_EARTH_RADIUS_M
    y = pos_ned[:, 1] / PX4_EARTH_RADIUS_M
    lat0, lon0 = np.deg2rad(ref_lat_deg), np.deg2rad(ref_lon_deg)
    c = np.hypot(x, y)
    sin_c, cos_c = np.sin(c), np.cos(c)
    with np.errstate(invalid="ignore", divide="ignore"):
        lat = np.where(
            c > 0,
            np.arcsin(np.clip(cos_c * np.sin(lat0) + x * sin_c * np.cos(lat0) / c, -1, 1)),
            lat0,
        )
    lon = lon0 + np.arctan2(y * sin_c, c * np.cos(lat0) * cos_c - x * np.sin(lat0) * sin_c)
    lon = np.where(c > 0, lon, lon0)
    return np.rad2deg(lat), np.rad2deg(lon)


def _global_position(ulog: Any, build: _Builder, out: dict, read: dict, local: dict | None):
    found = _topic(ulog, "vehicle_global_position")
    if found is not None:
        gp = found[1]
        t = _boot_s(gp)
        lat, lon, alt = _f(gp["lat"]), _f(gp["lon"]), _f(gp["alt"])
        if "vel_n" in gp:  # before PX4 v1.11
            vel = np.stack([_f(gp[k]) for k in ("vel_n", "vel_e", "vel_d")], -1)
        elif local is not None:
            vel = _at(local["t"], local["vel"], t)
        else:
            vel = np.full((len(t), 3), np.nan)
        if "yaw" in gp:
            heading = _f(gp["yaw"])
        elif local is not None:
            heading = _at(local["t"], np.unwrap(local["heading"]), t)
        else:
            heading = np.full(len(t), np.nan)
        if local is not None and "ref_alt" in local["raw"]:  # above the local origin (home)
            rel = alt - _at(local["t"], _f(local["raw"]["ref_alt"]), t)
        else:
            rel = np.full(len(t), np.nan)
        source = found[0]
    elif local is not None and "xy_global" in local["raw"]:
        lp = local["raw"]
        ok = (np.asarray(lp["xy_global"]) != 0) & np.isfinite(local["pos"][:, 0])
        if "z_global" in lp:
            ok &= np.asarray(lp["z_global"]) != 0
        if not ok.any():
            return
        t, pos = local["t"][ok], local["pos"][ok]
        lat, lon = geodetic_from_px4_local(pos, _f(lp["ref_lat"])[ok], _f(lp["ref_lon"])[ok])
        alt = _f(lp["ref_alt"])[ok] - pos[:, 2]
        vel, heading, rel = local["vel"][ok], local["heading"][ok], -pos[:, 2]
        source = "vehicle_local_position (ref_lat/ref_lon)"
    else:
        return
    out["GLOBAL_POSITION_INT"] = build(
        t,
        {
            "lat_deg": lat,
            "lon_deg": lon,
            "alt_amsl_m": alt,
            "alt_rel_m": rel,
            "v_ground_ned": vel,
            "heading": frames.wrap_2pi(heading),
        },
    )
    read["GLOBAL_POSITION_INT"] = source


def _airspeed(ulog: Any, build: _Builder, out: dict, read: dict, local: dict | None) -> None:
    found = _topic(ulog, "airspeed_validated")
    if found is None:
        return
    asp = found[1]
    t = _boot_s(asp)
    cas = _first_field(asp, "calibrated_airspeed_m_s", "equivalent_airspeed_m_s")
    ias = _first_field(asp, "indicated_airspeed_m_s")
    tas = _first_field(asp, "true_airspeed_m_s")
    nan = np.full(len(t), np.nan)
    chosen = cas or ias
    if local is not None:
        v = _at(local["t"], local["vel"], t)
        ground, climb = np.hypot(v[:, 0], v[:, 1]), -v[:, 2]
        heading = frames.wrap_2pi(_at(local["t"], np.unwrap(local["heading"]), t))
        alt = nan
    else:
        ground = climb = heading = alt = nan
    gpi = out.get("GLOBAL_POSITION_INT")
    if gpi is not None and len(gpi["t_boot_s"]):
        alt = np.interp(t, gpi["t_boot_s"], gpi["alt_amsl_m"])
    out["VFR_HUD"] = build(
        t,
        {
            "airspeed_mps": chosen[1] if chosen else nan,
            "groundspeed_mps": ground,
            "heading": heading,
            "alt_m": alt,
            "climb_mps": climb,
            "tas_autopilot_mps": tas[1] if tas else nan.copy(),
            "ias_autopilot_mps": ias[1] if ias else nan.copy(),
        },
    )
    read["VFR_HUD"] = f"{found[0]}.{chosen[0]}" if chosen else found[0]


def _wind(ulog: Any, build: _Builder, out: dict, read: dict) -> None:
    found = _topic(ulog, "wind", "wind_estimate")
    if found is None:
        return
    w = found[1]
    t = _boot_s(w)
    north, east = _f(w["windspeed_north"]), _f(w["windspeed_east"])
    var = _f(w.get("variance_north", np.nan * t)) + _f(w.get("variance_east", np.nan * t))
    out["WIND_COV"] = build(
        t,
        {
            # NED, toward; PX4 estimates no vertical wind (its WIND_COV stream sends 0).
            "wind_ned": np.stack([north, east, np.zeros(len(t))], -1),
            "var_horiz": var,
            "var_vert": np.full(len(t), np.nan),
        },
    )
    read["WIND_COV"] = found[0]


def _heartbeat(ulog: Any, build: _Builder, out: dict, read: dict, mav_type: int | None) -> None:
    found = _topic(ulog, "vehicle_status")
    if found is None:
        return
    st = found[1]
    t = _boot_s(st)
    n = len(t)
    if mav_type is None:
        mav_type = int(st["system_type"][0]) if "system_type" in st else MAV_TYPE_FIXED_WING
    armed = np.asarray(st["arming_state"]) == ARMING_STATE_ARMED
    nav = np.asarray(st["nav_state"]).astype(np.uint8)
    base = np.where(armed, MAV_MODE_FLAG_SAFETY_ARMED, 0) | MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    out["HEARTBEAT"] = build(
        t,
        {
            "type": np.full(n, mav_type, dtype=np.uint8),
            "autopilot": np.full(n, MAV_AUTOPILOT_PX4, dtype=np.uint8),
            "base_mode": base.astype(np.uint8),
            "system_status": np.where(armed, MAV_STATE_ACTIVE, MAV_STATE_STANDBY).astype(np.uint8),
            "custom_mode": custom_mode_of(nav),
            "nav_state": nav,
            "armed": armed,
        },
    )
    read["HEARTBEAT"] = found[0]


def _air_data(ulog: Any, build: _Builder, out: dict, read: dict) -> None:
    found = _topic(ulog, "vehicle_air_data")
    if found is None:
        return
    ad = found[1]
    t = _boot_s(ad)
    temp = _first_field(ad, "baro_temp_celcius", "ambient_temperature")
    out["SCALED_PRESSURE"] = build(
        t,
        {
            "press_abs_pa": _f(ad["baro_pressure_pa"]),
            "temperature_k": temp[1] + 273.15 if temp else np.full(len(t), np.nan),
            "press_diff_pa": np.full(len(t), np.nan),
        },
    )
    read["SCALED_PRESSURE"] = found[0]


def _gps(ulog: Any, build: _Builder, out: dict, read: dict) -> None:
    found = _topic(ulog, "vehicle_gps_position", "sensor_gps")
    if found is None:
        return
    g = found[1]
    t = _boot_s(g)
    out["GPS_RAW_INT"] = build(
        t,
        {
            "groundspeed_mps": _f(g["vel_m_s"]),
            "course": frames.wrap_2pi(_f(g["cog_rad"])),
            "fix_type": np.asarray(g["fix_type"]),
        },
    )
    read["GPS_RAW_INT"] = found[0]


def _truth(ulog: Any, build: _Builder, out: dict, read: dict) -> None:
    found = _topic(ulog, "vehicle_attitude_groundtruth")
    if found is None:
        return
    t = _boot_s(found[1])
    roll, pitch, yaw = frames.euler_from_quat(_vec(found[1], "q", 4))
    cols: Columns = {"roll": roll, "pitch": pitch, "yaw": yaw}
    gp = _topic(ulog, "vehicle_global_position_groundtruth")
    nan = np.full(len(t), np.nan)
    if gp is not None:
        tg = _boot_s(gp[1])
        cols["lat_deg"] = np.interp(t, tg, _f(gp[1]["lat"]), left=np.nan, right=np.nan)
        cols["lon_deg"] = np.interp(t, tg, _f(gp[1]["lon"]), left=np.nan, right=np.nan)
    else:
        cols["lat_deg"], cols["lon_deg"] = nan, nan.copy()
    out["SIMSTATE"] = build(t, cols)
    read["SIMSTATE"] = found[0]


def _statustext(ulog: Any, build: _Builder, out: dict, read: dict) -> None:
    msgs = list(ulog.logged_messages)
    for tagged in ulog.logged_messages_tagged.values():
        msgs.extend(tagged)
    if not msgs:
        return
    msgs.sort(key=lambda m: m.timestamp)
    t = np.array([m.timestamp for m in msgs], dtype=np.float64) / US_PER_S
    level = np.array([m.log_level for m in msgs], dtype=np.int64)
    # PX4 writes the syslog level as an ASCII digit ('0' EMERGENCY .. '7' DEBUG), MAV_SEVERITY.
    severity = np.where((level >= 0x30) & (level <= 0x37), level - 0x30, np.minimum(level, 7))
    out["STATUSTEXT"] = build(
        t,
        {
            "text": np.array([m.message for m in msgs], dtype=str),
            "severity": severity.astype(np.uint8),
            "id": np.zeros(len(t), dtype=np.uint16),  # ULog strings are whole, never chunked
            "chunk_seq": np.zeros(len(t), dtype=np.uint8),
        },
    )
    read["STATUSTEXT"] = "logged messages"


def autopilot_version_of(info: Mapping[str, Any]) -> tuple[int, bytes] | None:
    """``flight_sw_version`` and ``flight_custom_version`` as PX4's AUTOPILOT_VERSION carries
    them, from the ULog info messages; None without a version.

    ``ver_sw_release`` packs the version as ``flight_sw_version`` does (major, minor, patch,
    release type, one byte each from the top); ``ver_sw`` is the git hash in hex, of which PX4
    sends the first 16 digits as a little-endian 64-bit number.
    """
    release = info.get("ver_sw_release")
    if not isinstance(release, int) or release <= 0:
        return None
    digits = str(info.get("ver_sw", ""))[:16]
    try:
        custom = int(digits.ljust(16, "0"), 16).to_bytes(8, "little") if digits else bytes(8)
    except ValueError:  # not a hex hash
        custom = bytes(8)
    return release & 0xFFFFFFFF, custom


def _autopilot_version(ulog: Any, build: _Builder, out: dict, read: dict) -> None:
    found = autopilot_version_of(ulog.msg_info_dict)
    if found is None:
        return
    release, custom = found
    t = np.array([ulog.start_timestamp / US_PER_S])
    out["AUTOPILOT_VERSION"] = build(
        t,
        {
            "flight_sw_version": np.array([release], np.uint32),
            "flight_custom_version": np.frombuffer(custom, np.uint8).reshape(1, 8).copy(),
        },
    )
    read["AUTOPILOT_VERSION"] = "info ver_sw_release, ver_sw"


def _parameters(ulog: Any, build: _Builder, out: dict, read: dict) -> None:
    """The log's parameters as a ground station reads them (PARAM_VALUE): the initial values at
    the log's start, then each change at its time."""
    initial = dict(ulog.initial_parameters)
    changed = list(getattr(ulog, "changed_parameters", []) or [])  # (timestamp us, name, value)
    if not initial and not changed:
        return
    t0 = ulog.start_timestamp / US_PER_S
    t = [t0] * len(initial) + [ts / US_PER_S for ts, _, _ in changed]
    names = list(initial) + [name for _, name, _ in changed]
    values = list(initial.values()) + [value for _, _, value in changed]
    out["PARAM_VALUE"] = build(
        np.asarray(t, dtype=np.float64),
        {"param_id": np.asarray(names, dtype=str), "param_value": np.asarray(values, float)},
    )
    read["PARAM_VALUE"] = "parameters (initial and changed)"


def to_mavlink(ulog: Any) -> tuple[dict[str, Columns], dict[str, str], float]:
    """MAVLink-vocabulary SI columns of a parsed pyulog ``ULog``.

    Returns (message name -> columns, message name -> the topic read, the GPS clock offset [s]).
    """
    params = ulog.initial_parameters
    gps = _topic(ulog, "vehicle_gps_position", "sensor_gps")
    offset = unix_offset_s(gps[1] if gps else None)
    build = _Builder(offset, int(params.get("MAV_SYS_ID", 1)), int(params.get("MAV_COMP_ID", 1)))
    out: dict[str, Columns] = {}
    read: dict[str, str] = {}
    mav_type = int(params["MAV_TYPE"]) if "MAV_TYPE" in params else None
    _heartbeat(ulog, build, out, read, mav_type)
    _attitude(ulog, build, out, read)
    local = _local_position(ulog, build, out, read)
    _global_position(ulog, build, out, read, local)
    _airspeed(ulog, build, out, read, local)
    _wind(ulog, build, out, read)
    _air_data(ulog, build, out, read)
    _gps(ulog, build, out, read)
    _truth(ulog, build, out, read)
    _autopilot_version(ulog, build, out, read)
    _statustext(ulog, build, out, read)
    _parameters(ulog, build, out, read)
    return out, read, offset


def read_ulog(path: str | Path) -> UlogLog:
    """Parse a ``.ulg`` with pyulog and map it to MAVLink-vocabulary SI columns.

    Raises :class:`UlogError` (one line) for a file that is missing, not a ULog or unreadable.
    """
    path = Path(path)
    try:
        with open(path, "rb") as f:
            head = f.read(16)
    except OSError as e:
        raise UlogError(f"{path}: cannot read: {e.strerror or e}") from None
    if not is_ulog(head):
        raise UlogError(f"{path}: not a ULog file (no ULog magic at byte 0)")
    if len(head) < 16:
        raise UlogError(f"{path}: not a ULog file (header cut short at {len(head)} bytes)")
    from pyulog import ULog  # late: only .ulg readers pay for the import

    said = io.StringIO()  # pyulog prints what it finds wrong; keep it as warnings
    try:
        with contextlib.redirect_stdout(said):
            ulog = ULog(str(path), message_name_filter_list=list(TOPICS))
    except Exception as e:  # pyulog raises several types for a damaged file
        raise UlogError(f"{path}: unreadable ULog: {e}") from None
    pyulog_said = list(dict.fromkeys(ln.strip() for ln in said.getvalue().splitlines() if ln))
    if not ulog.data_list and ulog.file_corruption:
        detail = pyulog_said[0] if pyulog_said else "corrupt data"
        raise UlogError(f"{path}: no readable data in this ULog (pyulog: {detail})")
    dropped = drop_out_of_order(ulog)
    messages, read, offset = to_mavlink(ulog)
    topics = {
        d.name if d.multi_id == 0 else f"{d.name}/{d.multi_id}": len(d.data["timestamp"])
        for d in ulog.data_list
    }
    warnings = [f"pyulog: {w}" for w in pyulog_said[:5]]
    if dropped:
        warnings.append(
            "dropped samples with a timestamp out of order (damage): "
            + ", ".join(f"{k} {n}" for k, n in sorted(dropped.items()))
        )
    if "ATTITUDE" not in messages:
        warnings.append("no vehicle_attitude samples: nothing to derive")
    if not np.isfinite(offset):
        warnings.append("no GPS UTC time in the log: wall-clock times are unknown (NaN)")
    return UlogLog(
        path=path,
        messages=messages,
        topics=topics,
        topics_read=read,
        info=dict(ulog.msg_info_dict),
        parameters=dict(ulog.initial_parameters),
        unix_offset_s=offset,
        dropouts=len(ulog.dropouts),
        dropout_ms=int(sum(d.duration for d in ulog.dropouts)),
        bytes_total=path.stat().st_size,
        out_of_order=dropped,
        corrupt=bool(ulog.file_corruption),
        warnings=warnings,
    )


def source_log(path: str | Path, progress: Progress | None = None) -> SourceLog:
    """A ``.ulg`` as a :class:`~mavframes.ingest.logs.sources.SourceLog`.

    Placed in time by ``t_unix_s`` when the log has a GPS UTC time, else by ``t_boot_s``
    (``clock_note`` says so). ``records`` counts the samples of every topic read; the damage
    reports pyulog's corruption flag and the logger's dropouts as warnings.
    """
    log = read_ulog(path)
    if progress is not None:
        progress(log.bytes_total, log.bytes_total)
    warnings = list(log.warnings)
    if log.dropouts:
        warnings.append(f"{log.dropouts} logger dropouts, {log.dropout_ms} ms in all")
    if log.corrupt:
        warnings.append("pyulog found corrupt data and skipped it")
    clock = "t_unix_s" if np.isfinite(log.unix_offset_s) else "t_boot_s"
    first, last = time_span(log.messages, clock)
    return SourceLog(
        path=log.path,
        format="ulog",
        messages=log.messages,
        damage=Damage(
            bytes_total=log.bytes_total,
            records_kept=sum(log.topics.values()),
            records_damaged=sum(log.out_of_order.values()),
            counts=[
                DamageCount("bad_timestamp", topic, n) for topic, n in log.out_of_order.items()
            ],
            warnings=warnings,
        ),
        provenance={name: f"ULog {topic}" for name, topic in log.topics_read.items()},
        records=dict(log.topics),
        clock=clock,
        clock_note="" if clock == "t_unix_s" else "no GPS UTC time in the log",
        t_first_s=first,
        t_last_s=last,
    )
