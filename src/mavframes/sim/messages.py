"""The MAVLink messages of the simulated autopilot, filled the way ArduPlane fills them.

Each message type has a builder that turns a :class:`~mavframes.sim.flight.Truth` (N samples, the
times the message is sent) into the constructor arguments of pymavlink's own message class
(``pymavlink.dialects.v20.ardupilotmega``): one Python list (or a repeated constant) per field,
vectorised with NumPy and converted once with ``tolist()``.

Units and senses sent (as ArduPlane does, see ``ArduPlane/GCS_MAVLink_Plane.cpp`` and
``libraries/GCS_MAVLink/GCS_Common.cpp`` of ArduPilot):

* ATTITUDE: 3-2-1 Euler angles [rad], yaw in (-pi, pi]; body rates [rad/s].
* VFR_HUD: ``airspeed`` is the **EAS** (ArduPlane's airspeed estimate is equivalent airspeed),
  ``groundspeed`` horizontal, ``heading`` integer degrees 0..359 of the yaw, ``alt`` AMSL [m],
  ``climb`` up positive [m/s].
* GLOBAL_POSITION_INT: lat/lon [1e-7 deg], alt AMSL [mm], relative_alt above home [mm], NED
  ground velocity [cm/s], hdg = yaw [cdeg 0..35999].
* WIND: ArduPlane's ``send_wind()`` sends ``degrees(atan2f(-wind.y, -wind.x))`` (the direction
  the wind comes **from**, in -180..180, e.g. -90 for a westerly), ``wind.length()`` (the length
  of the 3-D NED wind vector: the horizontal speed when there is no vertical wind) and
  ``wind.z`` (the NED **down** component, positive when the air sinks).
* AOA_SSA: alpha and beta [deg]; SCALED_PRESSURE: ISA static pressure [hPa], dynamic pressure
  ``0.5 rho0 EAS^2`` [hPa], ISA temperature [cdegC].

The other messages of ArduPlane's streams carry plausible values (IMU specific force and
magnetic field rotated into body axes, a battery draining with the throttle, servo outputs
following the manoeuvre) with small seeded noise.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from mavframes import frames
from mavframes.frames.atmosphere import G0, RHO0_KGPM3
from mavframes.ingest.stream_groups import ARDUPLANE_STREAM_GROUPS
from mavframes.sim.config import SimConfig
from mavframes.sim.flight import Truth

#: The messages the frames monitor reads (always sent unless their rate is 0).
PRIMARY_MESSAGES: tuple[str, ...] = (
    "HEARTBEAT",
    "ATTITUDE",
    "ATTITUDE_QUATERNION",
    "AOA_SSA",
    "VFR_HUD",
    "GLOBAL_POSITION_INT",
    "LOCAL_POSITION_NED",
    "GPS_RAW_INT",
    "SCALED_PRESSURE",
    "WIND",
    "SYSTEM_TIME",
)

#: ArduPlane's AUTO mode, armed.
CUSTOM_MODE = mavlink2.PLANE_MODE_AUTO
BASE_MODE = (
    mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    | mavlink2.MAV_MODE_FLAG_STABILIZE_ENABLED
    | mavlink2.MAV_MODE_FLAG_GUIDED_ENABLED
    | mavlink2.MAV_MODE_FLAG_SAFETY_ARMED
)
#: Earth magnetic field at the default home [mGauss], NED (from a real ArduPlane log there).
MAG_NED_MGAUSS = np.array([238.0, -2.0, -528.0])
#: Battery of the simulated aircraft.
BATTERY_CAPACITY_MAH = 16000.0
BATTERY_FULL_MV = 12600.0
#: SYS_STATUS sensor bitmasks of a real ArduPlane 4.7 (present, enabled; all enabled healthy).
SENSORS_PRESENT = 325188639
SENSORS_ENABLED = 306282527

Columns = list[Iterable]


@dataclass
class BuildContext:
    """What a builder needs besides the truth: config, boot clock and the noise generator."""

    config: SimConfig
    t_boot_ms: NDArray[np.int64]  # (N,) the sample times on the boot clock [ms]
    rng: np.random.Generator
    n_segments: int


def _i(x: NDArray | float, lo: int, hi: int) -> list[int]:
    """Round to integers clipped into a field's range, as Python ints."""
    return np.clip(np.rint(np.asarray(x, dtype=np.float64)), lo, hi).astype(np.int64).tolist()


def _fl(x: NDArray) -> list[float]:
    return np.asarray(x, dtype=np.float64).tolist()


def _rep(value: object) -> Iterable:
    return itertools.repeat(value)


def _cdeg(angle_rad: NDArray) -> NDArray[np.int64]:
    """ArduPilot's ``yaw_sensor``: centidegrees 0..35999 (truncated, as the firmware's int cast)."""
    c = np.trunc(np.rad2deg(angle_rad) * 100.0).astype(np.int64)
    return np.mod(c, 36000)


def _boot_us(ctx: BuildContext) -> list[int]:
    return (ctx.t_boot_ms * 1000).tolist()


def _unix_us(ctx: BuildContext) -> NDArray[np.int64]:
    return ctx.config.start_unix_us + ctx.t_boot_ms * 1000


def _lat_lon_e7(tr: Truth) -> tuple[list[int], list[int]]:
    return (
        _i(tr.lat_deg * 1e7, -900_000_000, 900_000_000),
        _i(tr.lon_deg * 1e7, -1_800_000_000, 1_800_000_000),
    )


def throttle_pct(tr: Truth) -> NDArray[np.float64]:
    """A plausible throttle [%]: cruise 45 %, more to climb and to pull g, less to descend."""
    return np.clip(
        45.0 + 300.0 * np.sin(tr.air_flight_path) + 25.0 * (tr.load_factor - 1.0), 0.0, 100.0
    )


def _horizontal_speed(tr: Truth) -> NDArray[np.float64]:
    return np.hypot(tr.v_ground_ned[:, 0], tr.v_ground_ned[:, 1])


def _specific_force_body(tr: Truth) -> NDArray[np.float64]:
    """What an accelerometer measures [m/s^2], body axes: R_body_from_ned (a - g)."""
    g_ned = np.array([0.0, 0.0, G0])
    return frames.ned_to_body(tr.R_body_from_ned, tr.accel_ned - g_ned)


def _imu(tr: Truth, ctx: BuildContext, noise: float) -> tuple[list[int], ...]:
    n = len(tr)
    acc = _specific_force_body(tr) / G0 * 1000.0 + ctx.rng.normal(0.0, 4.0 * noise, (n, 3))
    gyr = tr.omega_body * 1000.0 + ctx.rng.normal(0.0, 1.5 * noise, (n, 3))
    mag = frames.ned_to_body(tr.R_body_from_ned, MAG_NED_MGAUSS) + ctx.rng.normal(
        0.0, 2.0 * noise, (n, 3)
    )
    lim = 32767
    return tuple(_i(a[:, k], -lim, lim) for a in (acc, gyr, mag) for k in range(3))


def _battery(tr: Truth) -> tuple[NDArray, NDArray, NDArray, NDArray]:
    """Current [A], consumed [mAh], voltage [mV] and remaining [%] of the battery."""
    current_a = 3.0 + 0.25 * throttle_pct(tr)
    consumed_mah = (3.0 + 0.25 * 45.0) * 1000.0 * tr.t_boot_s / 3600.0
    frac = np.clip(consumed_mah / BATTERY_CAPACITY_MAH, 0.0, 1.0)
    voltage_mv = BATTERY_FULL_MV - 1800.0 * frac - 20.0 * current_a
    return current_a, consumed_mah, voltage_mv, 100.0 * (1.0 - frac)


# -- builders, one per message type ------------------------------------------------------------


def _heartbeat(tr: Truth, ctx: BuildContext) -> Columns:
    n = len(tr)
    return [
        [mavlink2.MAV_TYPE_FIXED_WING] * n,
        _rep(mavlink2.MAV_AUTOPILOT_ARDUPILOTMEGA),
        _rep(BASE_MODE),
        _rep(CUSTOM_MODE),
        _rep(mavlink2.MAV_STATE_ACTIVE),
        _rep(3),
    ]


def _attitude(tr: Truth, ctx: BuildContext) -> Columns:
    w = tr.omega_body
    return [
        ctx.t_boot_ms.tolist(),
        _fl(tr.roll),
        _fl(tr.pitch),
        _fl(tr.yaw),
        _fl(w[:, 0]),
        _fl(w[:, 1]),
        _fl(w[:, 2]),
    ]


def _attitude_quaternion(tr: Truth, ctx: BuildContext) -> Columns:
    q, w = tr.q_wxyz, tr.omega_body
    return [
        ctx.t_boot_ms.tolist(),
        _fl(q[:, 0]),
        _fl(q[:, 1]),
        _fl(q[:, 2]),
        _fl(q[:, 3]),
        _fl(w[:, 0]),
        _fl(w[:, 1]),
        _fl(w[:, 2]),
        _rep((0.0, 0.0, 0.0, 0.0)),
    ]


def _aoa_ssa(tr: Truth, ctx: BuildContext) -> Columns:
    return [_boot_us(ctx), _fl(np.rad2deg(tr.alpha)), _fl(np.rad2deg(tr.beta))]


def _vfr_hud(tr: Truth, ctx: BuildContext) -> Columns:
    return [
        _fl(tr.eas),
        _fl(_horizontal_speed(tr)),
        (_cdeg(tr.yaw) // 100 % 360).tolist(),
        _i(throttle_pct(tr), 0, 100),
        _fl(tr.alt_amsl_m),
        _fl(-tr.v_ground_ned[:, 2]),
    ]


def _global_position_int(tr: Truth, ctx: BuildContext) -> Columns:
    lat, lon = _lat_lon_e7(tr)
    v = tr.v_ground_ned * 100.0
    rel = (tr.alt_amsl_m - ctx.config.home_alt_amsl_m) * 1000.0
    big = 2**31 - 1
    return [
        ctx.t_boot_ms.tolist(),
        lat,
        lon,
        _i(tr.alt_amsl_m * 1000.0, -big, big),
        _i(rel, -big, big),
        _i(v[:, 0], -32768, 32767),
        _i(v[:, 1], -32768, 32767),
        _i(v[:, 2], -32768, 32767),
        _cdeg(tr.yaw).tolist(),
    ]


def _local_position_ned(tr: Truth, ctx: BuildContext) -> Columns:
    p, v = tr.position_ned, tr.v_ground_ned
    return [
        ctx.t_boot_ms.tolist(),
        _fl(p[:, 0]),
        _fl(p[:, 1]),
        _fl(p[:, 2]),
        _fl(v[:, 0]),
        _fl(v[:, 1]),
        _fl(v[:, 2]),
    ]


def _gps_raw_int(tr: Truth, ctx: BuildContext) -> Columns:
    lat, lon = _lat_lon_e7(tr)
    vel = _horizontal_speed(tr) * 100.0
    cog = np.where(vel >= 100.0 * frames.MIN_GROUNDSPEED_MPS, _cdeg(tr.course), 65535)
    alt_mm = _i(tr.alt_amsl_m * 1000.0, -(2**31), 2**31 - 1)
    return [
        _unix_us(ctx).tolist(),
        _rep(mavlink2.GPS_FIX_TYPE_3D_FIX),
        lat,
        lon,
        alt_mm,
        _rep(121),
        _rep(200),
        _i(vel, 0, 65534),
        cog.tolist(),
        _rep(12),
        alt_mm,
        _rep(800),
        _rep(1200),
        _rep(300),
        _rep(0),
        _rep(0),
    ]


def _wind(tr: Truth, ctx: BuildContext) -> Columns:
    w = tr.wind_ned
    # ArduPlane GCS_MAVLINK_Plane::send_wind(): degrees(atan2f(-wind.y, -wind.x)), wind.length(),
    # wind.z -- "use negative, to give direction wind is coming from"; wind is the NED estimate.
    direction = np.rad2deg(np.arctan2(-w[:, 1], -w[:, 0]))
    return [_fl(direction), _fl(np.linalg.norm(w, axis=-1)), _fl(w[:, 2])]


def _scaled_pressure(
    tr: Truth, ctx: BuildContext, offset_pa: float = 0.0, pitot: bool = True
) -> Columns:
    q_pa = 0.5 * RHO0_KGPM3 * tr.eas**2 if pitot else np.zeros(len(tr))
    return [
        ctx.t_boot_ms.tolist(),
        _fl((tr.pressure_pa + offset_pa) / 100.0),
        _fl(q_pa / 100.0),
        _i((tr.temperature_k - 273.15) * 100.0, -32768, 32767),
        _rep(0),
    ]


def _scaled_pressure2(tr: Truth, ctx: BuildContext) -> Columns:
    return _scaled_pressure(tr, ctx, offset_pa=1.2, pitot=False)


def _system_time(tr: Truth, ctx: BuildContext) -> Columns:
    return [_unix_us(ctx).tolist(), ctx.t_boot_ms.tolist()]


def _sys_status(tr: Truth, ctx: BuildContext) -> Columns:
    current_a, _, voltage_mv, remaining = _battery(tr)
    return [
        _rep(SENSORS_PRESENT),
        _rep(SENSORS_ENABLED),
        _rep(SENSORS_ENABLED),
        _i(180.0 + 20.0 * ctx.rng.random(len(tr)), 0, 1000),
        _i(voltage_mv, 0, 65535),
        _i(current_a * 100.0, -1, 32767),
        _i(remaining, 0, 100),
        _rep(0),
        _rep(0),
        _rep(0),
        _rep(0),
        _rep(0),
        _rep(0),
    ]


def _raw_imu(tr: Truth, ctx: BuildContext) -> Columns:
    return [_boot_us(ctx), *_imu(tr, ctx, 1.0), _rep(0), _rep(4500)]


def _scaled_imu2(tr: Truth, ctx: BuildContext) -> Columns:
    return [ctx.t_boot_ms.tolist(), *_imu(tr, ctx, 1.3), _rep(4400)]


def _scaled_imu3(tr: Truth, ctx: BuildContext) -> Columns:
    # no third IMU fitted (as on the ArduPlane SITL board): zeros, the compass only
    mag = _imu(tr, ctx, 1.0)[6:]
    return [ctx.t_boot_ms.tolist(), *([_rep(0)] * 6), *mag, _rep(0)]


def _pwm(x: NDArray) -> list[int]:
    return _i(1500.0 + x, 1000, 2000)


def _servo_output_raw(tr: Truth, ctx: BuildContext) -> Columns:
    us32 = (ctx.t_boot_ms * 1000) & 0xFFFFFFFF  # uint32 microseconds, wrapping like micros()
    aileron = 250.0 * tr.omega_body[:, 0] + 300.0 * np.sin(tr.roll) * 0.2
    elevator = -400.0 * (tr.load_factor - 1.0) - 300.0 * tr.omega_body[:, 1]
    rudder = -2500.0 * tr.beta
    throttle = _i(1000.0 + 10.0 * throttle_pct(tr), 1000, 2000)
    return [
        us32.tolist(),
        _rep(0),
        _pwm(aileron),
        _pwm(elevator),
        throttle,
        _pwm(rudder),
        _rep(0),
        _rep(0),
        _rep(0),
        _rep(0),
    ]


def _rc_channels(tr: Truth, ctx: BuildContext) -> Columns:
    sticks = [1500, 1500, 1000, 1500, 1800, 1000, 1000, 1800] + [0] * 10
    return [ctx.t_boot_ms.tolist(), _rep(8), *[_rep(v) for v in sticks], _rep(255)]


def _nav_controller_output(tr: Truth, ctx: BuildContext) -> Columns:
    course = np.where(np.isfinite(tr.course), tr.course, tr.yaw)
    return [
        _fl(np.rad2deg(tr.roll)),
        _fl(np.rad2deg(tr.pitch)),
        _i(np.rad2deg(tr.yaw), -180, 180),
        _i(np.rad2deg(course), -180, 180),
        _rep(350),
        _rep(0.0),
        _rep(0.0),
        _rep(0.0),
    ]


def _mission_current(tr: Truth, ctx: BuildContext) -> Columns:
    return [
        (tr.segment + 1).tolist(),
        _rep(ctx.n_segments + 1),
        _rep(mavlink2.MISSION_STATE_ACTIVE),
        _rep(1),
    ]


def _power_status(tr: Truth, ctx: BuildContext) -> Columns:
    flags = mavlink2.MAV_POWER_STATUS_BRICK_VALID | mavlink2.MAV_POWER_STATUS_SERVO_VALID
    return [_i(5010.0 + 10.0 * ctx.rng.random(len(tr)), 0, 65535), _rep(5200), _rep(flags)]


def _meminfo(tr: Truth, ctx: BuildContext) -> Columns:
    return [[0] * len(tr), _rep(65535), _rep(196608)]


def _ahrs(tr: Truth, ctx: BuildContext) -> Columns:
    n = len(tr)
    err = 0.002 + 0.001 * ctx.rng.random((n, 2))
    return [
        [1.0e-4] * n,
        _rep(-2.0e-4),
        _rep(5.0e-5),
        _rep(0.0),
        _rep(0.0),
        _fl(err[:, 0]),
        _fl(err[:, 1]),
    ]


def _ahrs2(tr: Truth, ctx: BuildContext) -> Columns:
    # the secondary estimator: the attitude with a few tenths of a degree of its own error
    lat, lon = _lat_lon_e7(tr)
    e = np.deg2rad(0.3) * np.sin(0.05 * tr.t_boot_s)
    return [
        _fl(tr.roll + e),
        _fl(tr.pitch - 0.5 * e),
        _fl(frames.wrap_pi(tr.yaw + e)),
        _fl(tr.alt_amsl_m),
        lat,
        lon,
    ]


def _hwstatus(tr: Truth, ctx: BuildContext) -> Columns:
    return [[5010] * len(tr), _rep(0)]


def _ekf_status_report(tr: Truth, ctx: BuildContext) -> Columns:
    flags = (
        mavlink2.EKF_ATTITUDE
        | mavlink2.EKF_VELOCITY_HORIZ
        | mavlink2.EKF_VELOCITY_VERT
        | mavlink2.EKF_POS_HORIZ_REL
        | mavlink2.EKF_POS_HORIZ_ABS
        | mavlink2.EKF_POS_VERT_ABS
        | mavlink2.EKF_PRED_POS_HORIZ_REL
        | mavlink2.EKF_PRED_POS_HORIZ_ABS
    )
    var = 0.02 + 0.03 * ctx.rng.random((len(tr), 5))
    return [
        _rep(flags),
        *[_fl(var[:, k]) for k in range(4)],
        _rep(0.0),
        _fl(var[:, 4]),
    ]


def _vibration(tr: Truth, ctx: BuildContext) -> Columns:
    vib = np.abs(ctx.rng.normal(1.5, 0.4, (len(tr), 3)))
    return [
        _boot_us(ctx),
        _fl(vib[:, 0]),
        _fl(vib[:, 1]),
        _fl(vib[:, 2]),
        _rep(0),
        _rep(0),
        _rep(0),
    ]


def _battery_status(tr: Truth, ctx: BuildContext) -> Columns:
    current_a, consumed, voltage_mv, remaining = _battery(tr)
    volts = _i(voltage_mv, 0, 65534)
    cells = [(v, *([65535] * 9)) for v in volts]
    energy_hj = consumed * 11.5 * 3.6 / 100.0  # mAh * V -> hJ
    return [
        _rep(0),
        _rep(0),
        _rep(mavlink2.MAV_BATTERY_TYPE_LIPO),
        _rep(32767),
        cells,
        _i(current_a * 100.0, -1, 32767),
        _i(consumed, 0, 2**31 - 1),
        _i(energy_hj, 0, 2**31 - 1),
        _i(remaining, 0, 100),
        _rep(0),
        _rep(mavlink2.MAV_BATTERY_CHARGE_STATE_OK),
    ]


def _terrain_report(tr: Truth, ctx: BuildContext) -> Columns:
    lat, lon = _lat_lon_e7(tr)
    home = ctx.config.home_alt_amsl_m
    return [lat, lon, _rep(100), _rep(home), _fl(tr.alt_amsl_m - home), _rep(0), _rep(504)]


def _position_target_global_int(tr: Truth, ctx: BuildContext) -> Columns:
    # the navigation target: 300 m ahead along the air course, at the current altitude
    ahead = np.stack([np.cos(tr.air_course), np.sin(tr.air_course)], axis=-1) * 300.0
    lat = tr.lat_deg + ahead[:, 0] * 1e-7 / 0.011131884502145034
    lon = tr.lon_deg + ahead[:, 1] * 1e-7 / (
        0.011131884502145034 * math.cos(math.radians(ctx.config.home_lat_deg))
    )
    z = _rep(0.0)
    return [
        ctx.t_boot_ms.tolist(),
        _rep(mavlink2.MAV_FRAME_GLOBAL),
        _rep(65016),
        _i(lat * 1e7, -900_000_000, 900_000_000),
        _i(lon * 1e7, -1_800_000_000, 1_800_000_000),
        _fl(tr.alt_amsl_m),
        z,
        z,
        z,
        z,
        z,
        z,
        z,
        z,
    ]


@dataclass(frozen=True)
class MessageSpec:
    """One message type the simulator sends: its pymavlink class and its field builder."""

    name: str
    msg_class: type
    build: Callable[[Truth, BuildContext], Columns]

    @property
    def msg_id(self) -> int:
        return int(self.msg_class.id)


def _spec(name: str, build: Callable[[Truth, BuildContext], Columns]) -> MessageSpec:
    cls = mavlink2.mavlink_map[getattr(mavlink2, f"MAVLINK_MSG_ID_{name}")]
    return MessageSpec(name, cls, build)


#: Every message type the simulator can send, in the order it sends those due at the same time.
MESSAGES: dict[str, MessageSpec] = {
    s.name: s
    for s in (
        _spec("HEARTBEAT", _heartbeat),
        _spec("ATTITUDE", _attitude),
        _spec("ATTITUDE_QUATERNION", _attitude_quaternion),
        _spec("AHRS2", _ahrs2),
        _spec("AOA_SSA", _aoa_ssa),
        _spec("VFR_HUD", _vfr_hud),
        _spec("GLOBAL_POSITION_INT", _global_position_int),
        _spec("LOCAL_POSITION_NED", _local_position_ned),
        _spec("SYS_STATUS", _sys_status),
        _spec("POWER_STATUS", _power_status),
        _spec("MEMINFO", _meminfo),
        _spec("MISSION_CURRENT", _mission_current),
        _spec("GPS_RAW_INT", _gps_raw_int),
        _spec("NAV_CONTROLLER_OUTPUT", _nav_controller_output),
        _spec("POSITION_TARGET_GLOBAL_INT", _position_target_global_int),
        _spec("RAW_IMU", _raw_imu),
        _spec("SCALED_IMU2", _scaled_imu2),
        _spec("SCALED_IMU3", _scaled_imu3),
        _spec("SCALED_PRESSURE", _scaled_pressure),
        _spec("SCALED_PRESSURE2", _scaled_pressure2),
        _spec("SERVO_OUTPUT_RAW", _servo_output_raw),
        _spec("RC_CHANNELS", _rc_channels),
        _spec("AHRS", _ahrs),
        _spec("HWSTATUS", _hwstatus),
        _spec("WIND", _wind),
        _spec("SYSTEM_TIME", _system_time),
        _spec("TERRAIN_REPORT", _terrain_report),
        _spec("BATTERY_STATUS", _battery_status),
        _spec("EKF_STATUS_REPORT", _ekf_status_report),
        _spec("VIBRATION", _vibration),
    )
}
MESSAGES_BY_ID: dict[int, MessageSpec] = {s.msg_id: s for s in MESSAGES.values()}

#: ArduPlane's stream groups (:data:`~mavframes.ingest.stream_groups.ARDUPLANE_STREAM_GROUPS`),
#: by MAV_DATA_STREAM id, restricted to the messages this simulator sends. REQUEST_DATA_STREAM
#: sets a group's rate.
STREAM_GROUPS: dict[int, tuple[str, ...]] = {
    getattr(mavlink2, f"MAV_DATA_STREAM_{group}"): tuple(n for n in names if n in MESSAGES)
    for group, names in ARDUPLANE_STREAM_GROUPS.items()
}

#: Default rates [Hz], as a GCS usually asks ArduPlane for them: EXTRA1, EXTRA2 and POSITION at
#: 10 Hz, the other streams at 4 Hz, HEARTBEAT at 1 Hz. ATTITUDE_QUATERNION is in no ArduPlane
#: stream: off unless asked for (SET_MESSAGE_INTERVAL or ``SimConfig.rates_hz``).
DEFAULT_RATES_HZ: dict[str, float] = {"HEARTBEAT": 1.0, "ATTITUDE_QUATERNION": 0.0}
for _group, _names in STREAM_GROUPS.items():
    _fast = _group in (
        mavlink2.MAV_DATA_STREAM_EXTRA1,
        mavlink2.MAV_DATA_STREAM_EXTRA2,
        mavlink2.MAV_DATA_STREAM_POSITION,
    )
    for _name in _names:
        DEFAULT_RATES_HZ[_name] = 10.0 if _fast else 4.0


def effective_rates(
    overrides: Mapping[str, float] | None = None, extra_streams: bool = True
) -> dict[str, float]:
    """Message name -> rate [Hz]: the defaults, without the extra streams unless asked, then
    ``overrides`` (which may switch any known message on or off).

    Raises ``ValueError`` naming an unknown message or a negative or non-finite rate.
    """
    rates = {n: r for n, r in DEFAULT_RATES_HZ.items() if extra_streams or n in PRIMARY_MESSAGES}
    for name, hz in (overrides or {}).items():
        if name not in MESSAGES:
            raise ValueError(f"unknown message {name!r} in rates_hz; known: {sorted(MESSAGES)}")
        if not (math.isfinite(hz) and hz >= 0):
            raise ValueError(f"rate of {name} must be a finite number >= 0 Hz, got {hz}")
        rates[name] = float(hz)
    return rates
