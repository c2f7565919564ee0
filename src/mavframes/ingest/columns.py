"""MAVLink fields -> SI columns: the one place where wire units and sentinels are converted.

One converter per message type read (a :data:`Converter`; the message's entry in
:data:`mavframes.ingest.inputs.MESSAGES` names it, :func:`mavframes.ingest.inputs.to_si` runs
it). Input is the raw columns of one message type (as the tlog decoder gives them, or live
messages turned into columns by :func:`raw_from_messages`): field name -> array, plus
``t_unix_s`` (the tlog / receive wall clock), ``sysid`` and ``compid``. Output is a dict of
SI columns named by frame and unit (see :mod:`mavframes.tables`): ``t_boot_s`` where the
message has a boot clock, and the message's quantities. Unknown-value sentinels (65535 for an
unknown heading, course or speed; 0x7FFF... for WIND_COV's NaN) become NaN. See CONVENTIONS.md
for every field's sense.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from mavframes import frames
from mavframes.frames.atmosphere import G0

Columns = dict[str, np.ndarray]
#: A message type's converter: its raw columns -> its SI columns.
Converter = Callable[[Mapping[str, np.ndarray]], Columns]

UINT16_UNKNOWN = 65535
#: ``time_usec`` fields carry either time since boot or UNIX time; MAVLink's rule of thumb is
#: that values beyond this (about 31.7 years in microseconds) are UNIX epoch times.
UNIX_USEC_THRESHOLD = 10**15


def _f(a: np.ndarray) -> np.ndarray:
    return np.asarray(a, dtype=np.float64)


def _stack(raw: Mapping[str, np.ndarray], names: tuple[str, ...], scale: float = 1.0) -> np.ndarray:
    return np.stack([_f(raw[n]) * scale for n in names], axis=-1)


def _boot_ms(raw: Mapping[str, np.ndarray]) -> np.ndarray:
    return _f(raw["time_boot_ms"]) * 1e-3


def _boot_usec(raw: Mapping[str, np.ndarray]) -> np.ndarray:
    """Boot seconds from a ``time_usec`` field; NaN where the value is a UNIX time instead."""
    usec = np.asarray(raw["time_usec"], dtype=np.uint64)
    return np.where(usec < UNIX_USEC_THRESHOLD, usec.astype(np.float64) * 1e-6, np.nan)


def _sentinel(a: np.ndarray, scale: float, unknown: int = UINT16_UNKNOWN) -> np.ndarray:
    a = np.asarray(a)
    return np.where(a == unknown, np.nan, _f(a) * scale)


def heartbeat(raw: Mapping[str, np.ndarray]) -> Columns:
    # custom_mode: the autopilot's own mode number (named in mavframes.ingest.story).
    keys = ("type", "autopilot", "base_mode", "custom_mode", "system_status")
    return {k: np.asarray(raw[k]) for k in keys}


def statustext(raw: Mapping[str, np.ndarray]) -> Columns:
    """STATUSTEXT: ``text`` as str (cut at the first NUL), ``severity`` (MAV_SEVERITY), and the
    chunking extension fields ``id`` / ``chunk_seq`` (0 when absent, as in MAVLink 1)."""
    text = np.asarray(raw["text"])
    if text.dtype.kind == "S":  # older pymavlink: bytes with trailing NULs stripped
        text = np.char.decode(text, "ascii", errors="replace")
    n = len(text)
    zeros = np.zeros(n, dtype=np.uint16)
    return {
        "text": text.astype(str),
        "severity": np.asarray(raw["severity"], dtype=np.uint8),
        "id": np.asarray(raw["id"], dtype=np.uint16) if "id" in raw else zeros,
        "chunk_seq": np.asarray(raw["chunk_seq"], dtype=np.uint8) if "chunk_seq" in raw else zeros,
    }


def param_value(raw: Mapping[str, np.ndarray]) -> Columns:
    """PARAM_VALUE: ``param_id`` as str (cut at the first NUL) and ``param_value`` (float; the
    autopilot's parameters as a ground station reads them, e.g. ARSPD_RATIO)."""
    pid = np.asarray(raw["param_id"])
    if pid.dtype.kind == "S":
        pid = np.char.decode(pid, "ascii", errors="replace")
    return {"param_id": pid.astype(str), "param_value": _f(raw["param_value"])}


def autopilot_version(raw: Mapping[str, np.ndarray]) -> Columns:
    """AUTOPILOT_VERSION: ``flight_sw_version`` (packed major.minor.patch.type) and the 8 bytes
    of ``flight_custom_version`` ``(N, 8)``, as sent (decoded by :mod:`~mavframes.ingest.firmware`).
    """
    custom = np.asarray(raw["flight_custom_version"], dtype=np.uint8)
    return {
        "flight_sw_version": np.asarray(raw["flight_sw_version"], dtype=np.uint32),
        "flight_custom_version": custom.reshape(len(custom), 8),
    }


def imu(raw: Mapping[str, np.ndarray]) -> Columns:
    """SCALED_IMU / RAW_IMU: ``accel_body_mps2`` (N, 3), the specific force in body axes from
    ``xacc, yacc, zacc`` [mG] (ArduPilot sends RAW_IMU in mG too). All three 0 (an IMU that is
    not fitted) is NaN."""
    acc = np.stack([_f(raw[k]) for k in ("xacc", "yacc", "zacc")], axis=-1) * (G0 / 1000.0)
    acc[(acc == 0.0).all(axis=-1)] = np.nan
    return {"accel_body_mps2": acc}


def attitude(raw: Mapping[str, np.ndarray]) -> Columns:
    return {
        "t_boot_s": _boot_ms(raw),
        "roll": _f(raw["roll"]),
        "pitch": _f(raw["pitch"]),
        "yaw": _f(raw["yaw"]),
        "omega_body": _stack(raw, ("rollspeed", "pitchspeed", "yawspeed")),
    }


def attitude_quaternion(raw: Mapping[str, np.ndarray]) -> Columns:
    return {
        "t_boot_s": _boot_ms(raw),
        "q_wxyz": _stack(raw, ("q1", "q2", "q3", "q4")),
        "omega_body": _stack(raw, ("rollspeed", "pitchspeed", "yawspeed")),
    }


def vfr_hud(raw: Mapping[str, np.ndarray]) -> Columns:
    return {
        "airspeed_mps": _f(raw["airspeed"]),
        "groundspeed_mps": _f(raw["groundspeed"]),
        "heading": np.deg2rad(_f(raw["heading"])),
        "alt_m": _f(raw["alt"]),
        "climb_mps": _f(raw["climb"]),
    }


def global_position_int(raw: Mapping[str, np.ndarray]) -> Columns:
    return {
        "t_boot_s": _boot_ms(raw),
        "lat_deg": _f(raw["lat"]) * 1e-7,
        "lon_deg": _f(raw["lon"]) * 1e-7,
        "alt_amsl_m": _f(raw["alt"]) * 1e-3,
        "alt_rel_m": _f(raw["relative_alt"]) * 1e-3,
        "v_ground_ned": _stack(raw, ("vx", "vy", "vz"), 1e-2),
        "heading": np.deg2rad(_sentinel(raw["hdg"], 1e-2)),
    }


def local_position_ned(raw: Mapping[str, np.ndarray]) -> Columns:
    return {
        "t_boot_s": _boot_ms(raw),
        "position_ned": _stack(raw, ("x", "y", "z")),
        "v_ground_ned": _stack(raw, ("vx", "vy", "vz")),
    }


def gps_raw_int(raw: Mapping[str, np.ndarray]) -> Columns:
    return {
        "t_boot_s": _boot_usec(raw),
        "groundspeed_mps": _sentinel(raw["vel"], 1e-2),
        "course": np.deg2rad(_sentinel(raw["cog"], 1e-2)),
        "fix_type": np.asarray(raw["fix_type"]),
    }


def wind(raw: Mapping[str, np.ndarray]) -> Columns:
    """WIND (ardupilotmega): direction the wind comes FROM [deg], speed, speed_z [m/s].

    ArduPilot fills it as ``degrees(atan2(-wind.y, -wind.x))`` (so -180..180),
    ``wind.length()`` and ``wind.z`` (GCS_MAVLink_Plane.cpp ``send_wind``): ``speed`` is the
    3D length and ``speed_z`` the NED down component, although the message definition calls
    ``speed`` the speed "in ground plane". The horizontal speed is therefore
    ``sqrt(speed^2 - speed_z^2)``, which is the same number whenever ``speed_z`` is 0 (ArduPilot's
    EKF estimates only a horizontal wind).
    """
    speed, down = _f(raw["speed"]), _f(raw["speed_z"])
    horizontal = np.sqrt(np.maximum(speed * speed - down * down, 0.0))
    return {"wind_ned": frames.wind_ned_from_meteo(horizontal, raw["direction"], down)}


def wind_cov(raw: Mapping[str, np.ndarray]) -> Columns:
    # WIND_COV.wind_x/y/z: NED, toward which the air moves; NaN when unknown.
    return {
        "t_boot_s": _boot_usec(raw),
        "wind_ned": _stack(raw, ("wind_x", "wind_y", "wind_z")),
        "var_horiz": _f(raw["var_horiz"]),
        "var_vert": _f(raw["var_vert"]),
    }


def aoa_ssa(raw: Mapping[str, np.ndarray]) -> Columns:
    return {
        "t_boot_s": _boot_usec(raw),
        "aoa": np.deg2rad(_f(raw["AOA"])),
        "ssa": np.deg2rad(_f(raw["SSA"])),
    }


def scaled_pressure(raw: Mapping[str, np.ndarray]) -> Columns:
    return {
        "t_boot_s": _boot_ms(raw),
        "press_abs_pa": _f(raw["press_abs"]) * 100.0,
        "temperature_k": _f(raw["temperature"]) * 1e-2 + 273.15,
        "press_diff_pa": _f(raw["press_diff"]) * 100.0,
    }


def system_time(raw: Mapping[str, np.ndarray]) -> Columns:
    return {"t_boot_s": _boot_ms(raw), "time_unix_s": _f(raw["time_unix_usec"]) * 1e-6}


def simstate(raw: Mapping[str, np.ndarray]) -> Columns:
    # ardupilotmega SIMSTATE: the simulator's true attitude [rad] and position [degE7].
    return {
        "roll": _f(raw["roll"]),
        "pitch": _f(raw["pitch"]),
        "yaw": _f(raw["yaw"]),
        "lat_deg": _f(raw["lat"]) * 1e-7,
        "lon_deg": _f(raw["lng"]) * 1e-7,
    }


def raw_from_messages(
    msgs: Sequence[Any], t_unix_s: Sequence[float], seq: Sequence[int]
) -> dict[str, np.ndarray]:
    """Raw columns of live pymavlink messages of one type (the tlog decoder's names)."""
    raw: dict[str, np.ndarray] = {
        "t_unix_s": np.asarray(t_unix_s, dtype=np.float64),
        "sysid": np.array([m.get_srcSystem() for m in msgs], dtype=np.uint8),
        "compid": np.array([m.get_srcComponent() for m in msgs], dtype=np.uint8),
        "seq": np.asarray(seq, dtype=np.int64),
    }
    for name in msgs[0].get_fieldnames():
        raw[name] = np.array([getattr(m, name) for m in msgs])
    return raw


def boot_time_s(msg: Any) -> float:
    """The boot-clock time [s] of one live message, as :func:`~mavframes.ingest.inputs.to_si`
    gives it (NaN if none)."""
    ms = getattr(msg, "time_boot_ms", None)
    if ms is not None:
        return ms * 1e-3
    us = getattr(msg, "time_usec", None)
    if us is not None and us < UNIX_USEC_THRESHOLD:
        return us * 1e-6
    return float("nan")
